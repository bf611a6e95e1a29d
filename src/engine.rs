//! The whole per-sample pipeline behind one type, for the node: measurement
//! forming (section 2), EKF (section 4), controller and mode machine
//! (section 5), and the planar-to-3D twist. The node owns an [`Engine`],
//! feeds it samples, goals and faults, and publishes what it returns; it does
//! no math of its own.

use crate::params::{Config, ParamError, ParamValue};
use nalgebra::{Isometry3, Matrix6, Vector3};

pub use crate::supervisor::{Goal, GoalKind, GoalOutcome, Mode};

/// A wrench: force [N] and torque [N m].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

/// A twist: linear [m/s] and angular [rad/s] velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Twist {
    pub fn is_zero(&self) -> bool {
        self.linear == Vector3::zeros() && self.angular == Vector3::zeros()
    }
}

/// One wrench sample with the latest poses, all in the base frame.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Stamp of the wrench sample [s].
    pub stamp: f64,
    /// The raw reading in the sensor frame, as the sensor reports it.
    pub wrench: Wrench,
    /// End-effector pose in the base frame.
    pub ee_pose: Isometry3<f64>,
    /// Surface (tag) pose in the base frame.
    pub surface_pose: Isometry3<f64>,
}

/// Everything `~/state` (ContactState) carries, in plain numbers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    pub stamp: f64,
    pub mode: Mode,
    pub x_c: f64,
    pub theta_c: f64,
    pub f_c: f64,
    pub k_s: f64,
    /// Row-major over `[x_c, theta_c, f_c, k_s]`.
    pub covariance: [f64; 16],
    pub x_e: f64,
    pub y_e: f64,
    pub theta_e: f64,
    pub f_e: f64,
    pub tau_e: f64,
    pub innovation: [f64; 3],
    pub nis: f64,
    pub x_d: f64,
    pub theta_d: f64,
    pub f_d: f64,
    pub error: [f64; 3],
    pub command: [f64; 3],
    pub in_contact: bool,
    pub saturated: bool,
    pub force_guard: bool,
    pub adapting: bool,
    pub initialised: bool,
    pub update: String,
    pub fault: String,
}

/// What one cycle produces.
#[derive(Debug, Clone)]
pub struct Output {
    /// The command: in the configured frame and reference point
    /// (`output.twist_frame`, `output.twist_point`). Zero unless a goal is active
    /// and healthy.
    pub twist: Twist,
    pub report: Report,
    /// Estimated object pose in the base frame: origin at the contact point,
    /// x axis from the tip towards the grasp point, z axis along `k`.
    pub object_pose: Isometry3<f64>,
    /// Its covariance, `[x y z rx ry rz]` in the base frame (ROS order).
    pub object_covariance: Matrix6<f64>,
    /// Estimated force the surface applies to the object, in surface-frame axes [N].
    pub contact_force: Vector3<f64>,
    /// Target object pose in the base frame (for markers), when a goal is active.
    pub target_pose: Option<Isometry3<f64>>,
}

/// Estimator health for `/diagnostics`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Health {
    /// The covariance is symmetric positive definite.
    pub covariance_ok: bool,
    /// Normalised innovation squared of the last update (NaN-free; 0 before any).
    pub nis: f64,
    /// Updates applied and skipped since start.
    pub updates: u64,
    pub skipped: u64,
    /// Why the last update was skipped, empty if it was applied.
    pub last_skip: String,
    pub tare_bias: Wrench,
    pub tared: bool,
}

/// The pipeline. See the module documentation.
pub struct Engine {
    cfg: Config,
}

impl Engine {
    /// A new engine in [`Mode::Idle`]. `cfg` must have passed [`Config::validate`].
    pub fn new(cfg: Config) -> Engine {
        Engine { cfg }
    }

    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// A `ros2 param set`: validated; read-only parameters are refused; on error nothing changes.
    pub fn set_parameter(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        self.cfg.set_at_runtime(name, value)
    }

    /// One wrench sample through forming, EKF, controller. Never panics; a
    /// non-finite input faults the engine (goal aborted) and gives a zero twist.
    pub fn step(&mut self, _s: &Sample) -> Output {
        todo!()
    }

    /// The output while no sample can be formed (an input missing or stale): zero twist.
    pub fn idle_output(&self, _stamp: f64) -> Output {
        todo!()
    }

    /// Accept a goal, or refuse it with the reason.
    pub fn start_goal(&mut self, _goal: Goal) -> Result<(), String> {
        todo!()
    }

    /// Cancel the active goal (zero twist from the next cycle); its outcome.
    pub fn cancel_goal(&mut self) -> Option<GoalOutcome> {
        todo!()
    }

    /// `~/stop`: abort any goal, command zero, go idle.
    pub fn stop(&mut self) {}

    /// `~/tare`: start averaging `sensor.tare_samples` samples as the new bias. Refused in contact or during a goal.
    pub fn tare(&mut self) -> Result<(), String> {
        todo!()
    }

    /// A fault seen by the node (stale input, bad frame): abort the goal, zero twist, [`Mode::Fault`].
    pub fn fault(&mut self, _reason: &str) {}

    /// The node's fault cause is gone: back to [`Mode::Idle`] (a new goal is needed).
    pub fn clear_fault(&mut self) {}

    /// The outcome of a goal that ended (duration reached, failed, aborted) since the last call.
    pub fn take_outcome(&mut self) -> Option<GoalOutcome> {
        None
    }

    pub fn mode(&self) -> Mode {
        Mode::Idle
    }

    pub fn health(&self) -> Health {
        Health::default()
    }
}
