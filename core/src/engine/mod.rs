//! The whole per-sample pipeline behind one type, for the node: measurement
//! forming (docs/design.md §2), EKF (§4), controller (§5) and the planar-to-3D
//! twist, with the mode machine of [`modes`](crate::modes) deciding what is
//! commanded. The node owns an [`Engine`], feeds it samples, goals and
//! faults, and publishes what it returns; it does no math of its own.
//!
//! Here the engine's state and its construction; the pipeline of one sample
//! ([`Engine::step`]) is in `step.rs`, the checks around the estimate
//! (health, unusable samples) in `checks.rs`, the tare in `tare.rs`, the mode
//! machine's step and the planar command in `control.rs`, goals and faults in
//! `goals.rs`, the calibration as a goal in `calibration.rs`, and what the
//! node reads (accessors, the output, the poses) in `view.rs`.

use crate::controller::{Approach, Controller};
use crate::estimator::Estimator;
use crate::health::{Direction, FreeSpace, GeometryProblem, Monitor};
use crate::lifecycle::Tracker;
use crate::measurement::{Planar, SurfaceFrame, ToolGeometry};
use crate::modes::Supervisor;
use crate::noise::{MeasuredNoise, NoiseError, NoiseMeter, TareMark};
use crate::params::{Config, ParamError, ParamValue};
use crate::report::{self, Report};
use crate::types::{Twist, Wrench};
use nalgebra::{Isometry3, Matrix4, Matrix4x6, Vector3};

mod calibration;
mod checks;
mod control;
mod goals;
mod step;
mod tare;
mod view;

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

/// The previous sample, for the prediction's input and time step.
#[derive(Debug, Clone, Copy)]
struct Previous {
    stamp: f64,
    grasp: Vector3<f64>,
    theta_e: f64,
}

/// What forming (§2) made of one sample, for the later stages.
struct Formed {
    surface: SurfaceFrame,
    grasp: Vector3<f64>,
    m: Planar,
    /// The measurement noise before adaptation (§4, "Noise").
    q: Matrix4<f64>,
    /// The map of the sensor's bias into the rows ([`crate::consider`]).
    d: Matrix4x6<f64>,
}

/// The pipeline. See the module documentation.
pub struct Engine {
    cfg: Config,
    geom: ToolGeometry,
    est: Estimator,
    ctrl: Controller,
    approach: Approach,
    sup: Supervisor,
    bias: Wrench,
    tared: bool,
    tare: Option<NoiseMeter>,
    /// How the last tare ended, and where the last good one left the bias
    /// (the next one learns the drift against it).
    last_tare: Option<Result<MeasuredNoise, NoiseError>>,
    tare_mark: Option<TareMark>,
    prev: Option<Previous>,
    surface: Option<SurfaceFrame>,
    last_fey: f64,
    /// The poses of the last finite sample, for the jump checks.
    last_poses: Option<(Isometry3<f64>, Isometry3<f64>)>,
    /// The last twist commanded, for the acceleration bound.
    last_twist: Twist,
    /// The running health checks of the estimate.
    health: Monitor,
    /// The first-contact check's verdict on the current contact.
    geometry: Option<GeometryProblem>,
    /// The goal's free-air check at the start of its approach, and the
    /// direction of a contact force (health::force).
    free_space: Option<FreeSpace>,
    direction: Direction,
    /// Whether the estimate can be trusted (docs/design.md §4, "Lifecycle").
    lifecycle: Tracker,
    report: Report,
    /// The calibration being run, and how the last one ended (calibration.rs).
    calibration: calibration::Slot,
}

impl Engine {
    /// A new engine in [`Mode::Idle`](crate::modes::Mode::Idle). `cfg` must have
    /// passed [`Config::validate`].
    pub fn new(cfg: Config) -> Engine {
        let report = Report {
            k_s: cfg.estimator.ks_initial,
            adapting: cfg.estimator.adapt_stiffness,
            covariance: report::diag16(&cfg.estimator.initial_covariance),
            ..Default::default()
        };
        let health = Monitor::new(&cfg.health);
        let mut est = Estimator::new(cfg.estimator.clone());
        est.set_health(&cfg.health);
        est.set_bias_drift(&cfg.sensor.bias_drift);
        Engine {
            geom: ToolGeometry::from_config(&cfg),
            est,
            cfg,
            ctrl: Controller::default(),
            approach: Approach::default(),
            sup: Supervisor::default(),
            bias: Wrench::default(),
            tared: false,
            tare: None,
            last_tare: None,
            tare_mark: None,
            prev: None,
            surface: None,
            last_fey: 0.0,
            last_poses: None,
            last_twist: Twist::default(),
            health,
            geometry: None,
            free_space: None,
            direction: Direction::default(),
            lifecycle: Tracker::default(),
            report,
            calibration: calibration::Slot::default(),
        }
    }

    /// A `ros2 param set`: validated; read-only parameters are refused; on error nothing changes.
    pub fn set_parameter(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        self.cfg.set_at_runtime(name, value)?;
        self.geom = ToolGeometry::from_config(&self.cfg);
        self.est.set_config(self.cfg.estimator.clone());
        self.est.set_bias_drift(&self.cfg.sensor.bias_drift);
        self.health.set_config(&self.cfg.health);
        self.est.set_health(&self.cfg.health);
        Ok(())
    }
}
