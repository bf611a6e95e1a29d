//! compliant_pivot_core: the math of in-hand pivoting with a compliant grasp
//! against a surface, estimated from a wrist force/torque sensor (Almeida &
//! Karayiannidis, IROS 2017). No ROS type, no middleware: the node crate
//! (`compliant_pivot`) does the I/O.
//!
//! Each equation of docs/design.md lives in one place:
//! [`model`] (§3: `G(x)u`, `h(x)`, `A`, `C`, `Jt`), [`ekf`] (§4),
//! [`controller`] (§5), [`measurement`] (§2: frames, wrench transfer, twist
//! back to 3D). [`params`] declares every parameter once; [`modes`] is the
//! mode machine and the single owner of goal and fault state; [`engine`]
//! chains it all per sample; [`report`] and [`status`] are what it returns.
//! [`types`] and [`filter`] are small leaves.

pub mod adapt;
pub mod calibrate;
pub mod consider;
pub mod controller;
pub mod ekf;
pub mod engine;
pub mod estimator;
pub mod fading;
pub mod filter;
pub mod health;
pub mod lifecycle;
pub mod measurement;
pub mod model;
pub mod modes;
pub mod noise;
pub mod params;
pub mod report;
pub mod safety;
pub mod status;
pub mod types;
