//! The mock PR2's physics in Rust: `MockPR2Physics` of
//! scripts/mock_pr2/physics.py, written from its equations (docs/design.md
//! §10 says why there are two and how they are kept equal). A gripper holds
//! a bar in a sprung grasp, the bar's tip on a flat surface; quasi-static
//! (no inertia, the spring settles at once); an arm with a first-order
//! velocity lag and a finite stiffness; a wrist F/T sensor with bias,
//! gravity, sign and the noise of real sensors. Independent of the
//! estimator: it never evaluates the EKF's `G(x) u` or `h(x)`.

pub mod noise;
pub mod params;
pub mod physics;
pub mod rng;
pub mod rot;

pub use params::PhysicsParams;
pub use physics::{Physics, TrueState, TwistFrame};
