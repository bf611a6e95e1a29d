//! compliant_pivot: in-hand pivoting with a compliant grasp against a surface,
//! estimated from a wrist force/torque sensor (Almeida & Karayiannidis, IROS 2017).
//!
//! The math is in plain modules, free of ROS types, one equation in one place:
//! [`model`] (section 3 of DESIGN.md), [`ekf`] (section 4), [`controller`]
//! (section 5), [`measurement`] (section 2), [`params`]; [`engine`] chains them
//! per sample and runs the mode machine. The ROS 2 node does only I/O.

pub mod controller;
pub mod ekf;
pub mod engine;
pub mod measurement;
pub mod model;
pub mod node;
pub mod params;
pub mod supervisor;
