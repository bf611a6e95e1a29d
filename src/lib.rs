//! compliant_pivot: in-hand pivoting with a compliant grasp against a surface,
//! estimated from a wrist force/torque sensor (Almeida & Karayiannidis, IROS 2017).
//!
//! The library is the math, free of ROS types; `src/bin/compliant_pivot.rs`
//! and `src/node/` do the ROS 2 I/O.

pub mod engine;
pub mod params;
pub mod supervisor;
