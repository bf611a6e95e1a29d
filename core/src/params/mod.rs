//! The node's configuration: every parameter declared once, below, with its
//! type, default, documentation, run-time flag and check ([`declare_params!`]);
//! the typed [`Config`] and the [`PARAMS`] table both come from that one
//! declaration. Values arrive from ROS 2 parameter files (the node matches
//! their sections as rcl does; the core reads a plain nested [`map`]),
//! `-p key:=value` overrides and `ros2 param set`, always through
//! [`Config::set`]: kind checked as rcl checks it (no implicit type
//! change), then the declared check, then the checks across parameters
//! ([`Config::validate`]). The setting is in `setting.rs`, those checks in
//! `validate.rs`, the declaration's macro in `declare.rs`.
//!
//! Defaults are the paper's Table I for the controller, the authors'
//! controller settings (§5) and, for the estimator, the one that works across
//! grasps with noise in physical units (§4; the paper's: config/paper.yaml). No ROS types here: the node maps [`ParamValue`]
//! to and from `rcl_interfaces`.

mod declare;
pub mod map;
mod setting;
mod validate;
mod value;
mod vocab;

pub use declare::ParamDef;
pub use value::{Check, ParamError, ParamKind, ParamType, ParamValue};
pub use vocab::{Axis, PoseSource, TwistFrame, TwistPoint, WrenchNoise};

use crate::declare_params;
pub use crate::model::MeasurementForm;
use Check::{Any, NonEmpty, OneOf, Range};
use nalgebra::{Matrix6, Vector3, Vector4};
use std::f64::consts::TAU;

/// Variances and spectral densities: positive, and not absurd.
const VARIANCE: Check = Range(1e-12, 1e12);

/// A datasheet's noise: 0.13 N and 0.007 N m per sample, white and
/// independent per axis at the sensor origin (the PR2's magnitudes, §6).
fn default_noise_covariance() -> Matrix6<f64> {
    // (0.13 N)^2 and (0.007 N m)^2, written as the YAML writes them.
    let (f, t) = (0.0169, 4.9e-5);
    Matrix6::from_diagonal(&nalgebra::Vector6::new(f, f, f, t, t, t))
}

// The noise defaults are physical (docs/design.md §4, "Noise"): the
// measurement variances are the PR2 sensor's noise at the grasp point
// ((0.13 N)^2, (0.007 N m)^2) and the tag's, which theta_e and y_e are
// measured against (2 mrad, 1 mm at 20 Hz, as each 1 kHz sample carries it);
// the process densities stand for what the frictionless, linear-spring
// model leaves out (a stiffening grasp, the bar's motion), set on the plant
// of `core/examples/simulate.rs` at 3x the smallest values that held every
// run there, and checked on the mock PR2 (README, "Results").

declare_params! {
    /// Node-wide settings.
    general: General "" {
        /// Where poses come from: 'topics' (~/ee_pose, ~/surface_pose) or 'tf' (/tf, /tf_static).
        pose_source: PoseSource = PoseSource::Topics, fixed, Any;
        /// Use the time of /clock instead of the system clock (every ROS 2 node
        /// has it); settable at run time, except during a goal or a tare.
        use_sim_time: bool = false, runtime, Any;
    }
    /// Frame names.
    frames: Frames "frames." {
        /// Base frame: poses and the twist command are expressed in it.
        base: String = "base_link", fixed, NonEmpty;
        /// End-effector (tool) frame; the twist is the velocity of its origin.
        end_effector: String = "l_gripper_tool_frame", fixed, NonEmpty;
        /// F/T sensor frame (the wrench header frame_id is checked against it).
        sensor: String = "l_force_torque_link", fixed, NonEmpty;
        /// Surface (tag) frame, followed live.
        surface: String = "table_tag", fixed, NonEmpty;
        /// History kept per dynamic transform (/tf) and of ~/ee_pose, behind
        /// its newest stamp [s] (at most 1024 samples); tf2's cache_time.
        tf_cache_time: f64 = 1.0, runtime, Range(1e-3, 10.0);
        /// How far a wrench stamp may lie beyond the end-effector pose history
        /// [s]: the nearest sample is held; farther, the sample waits (tf2: 0).
        tf_tolerance: f64 = 0.05, runtime, Range(0.0, 1.0);
    }
    /// The surface frame from the tag pose.
    surface: SurfaceConfig "surface." {
        /// Surface-frame axis used as the tangent t.
        tangent_axis: Axis = Axis::X, fixed, Any;
        /// Surface-frame axis used as the normal n, pointing out of the surface.
        normal_axis: Axis = Axis::Z, fixed, Any;
        /// Time constant of the low-pass filter on the surface (tag) pose [s];
        /// 0 disables (tag jitter then reaches the estimate).
        filter_time: f64 = 0.2, runtime, Range(0.0, 5.0);
    }
    /// The grasp on the end-effector.
    end_effector: EndEffectorConfig "end_effector." {
        /// End-effector axis whose planar angle to t is theta_e: the one
        /// along r = pe - pc, from the tip to the grasp point. On a parallel
        /// gripper whose tool x points through the fingertips at the object, -x.
        angle_axis: Axis = Axis::NEG_X, fixed, Any;
        /// Grasp point (on the fingertip axis) in the end-effector frame [m].
        grasp_offset: Vector3<f64> = Vector3::zeros(), fixed, Range(-1.0, 1.0);
    }
    /// The F/T sensor's mount and the tool's weight.
    sensor: SensorConfig "sensor." {
        /// F/T sensor origin in the end-effector frame [m].
        translation: Vector3<f64> = Vector3::new(-0.18, 0.0, 0.0), fixed, Range(-1.0, 1.0);
        /// F/T sensor orientation in the end-effector frame, roll pitch yaw [rad].
        rotation_rpy: Vector3<f64> = Vector3::zeros(), fixed, Range(-TAU, TAU);
        /// +1: the sensor reports the wrench on the robot; -1: the wrench the robot applies.
        sign: f64 = 1.0, fixed, OneOf(&[1.0, -1.0]);
        /// Mass below the sensor for gravity compensation [kg]; 0 relies on the tare.
        tool_mass: f64 = 0.0, runtime, Range(0.0, 50.0);
        /// Tool centre of mass in the sensor frame [m].
        tool_com: Vector3<f64> = Vector3::zeros(), runtime, Range(-1.0, 1.0);
        /// Gravity in the base frame [m/s^2].
        gravity: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81), fixed, Range(-20.0, 20.0);
        /// Shortest tare [s]: the bias and the noise covariance are measured
        /// over it (longer if `tare_samples` asks for it). The bias's error is
        /// the contact point's: through a 0.18 m lever at 1.25 N, 2 s of a
        /// 0.13 N, 1 kHz sensor leave x_c some 1.3 mm off, 10 s 0.6 mm.
        tare_time: f64 = 10.0, runtime, Range(1e-3, 60.0);
        /// Independent samples the tare's bias is the mean of, at least: a
        /// tare whose `tare_time` holds fewer (a slow or low-passed sensor)
        /// lengthens once to hold them, up to `tare_time_max`.
        tare_samples: f64 = 2000.0, runtime, Range(0.0, 1e6);
        /// Longest tare [s] (at least `tare_time`): 2000 independent samples
        /// of a 50 Hz sensor take 40 s; behind a 10 Hz firmware low-pass (a
        /// correlation time of 32 ms), the slowest supported, 64 s.
        tare_time_max: f64 = 90.0, runtime, Range(1e-3, 600.0);
        /// How far the bias wanders from a tare in a minute, one sigma on
        /// every axis [N, N m] (a random walk): the filter counts it, beside
        /// the tare's own error, in its covariance (docs/design.md §4, "The
        /// bias the filter considers"). 0: a sensor that does not drift; a
        /// drifting one told 0 gets a covariance too small for its x_c. A
        /// tare sets it when the bias moved since the previous tare (the
        /// same pose and tool, 10 s or more before) beyond both tares'
        /// errors, and slower than 0.2 N, 0.02 N m a minute (faster: a jump).
        bias_drift: [f64; 2] = [0.0, 0.0], runtime, Range(0.0, 100.0);
        /// Tare once at start-up, at the second sample (the arm must then be
        /// in free space, the object clear of the surface).
        tare_at_start: bool = false, fixed, Any;
        /// Covariance of one sample of the reading in the sensor frame, row-major
        /// over [fx, fy, fz, tx, ty, tz] [N^2, N^2 m, (N m)^2]. Every tare measures
        /// it and sets it; the default is a datasheet's: 0.13 N and 0.007 N m,
        /// white and independent per axis at the sensor origin.
        noise_covariance: Matrix6<f64> = default_noise_covariance(), runtime, Range(-1e6, 1e6);
        /// Integrated autocorrelation time of each channel [s] (a firmware
        /// low-pass makes successive samples correlated); 0: white. Every tare
        /// measures it; the filter counts one sample as sample_period/time
        /// independent samples.
        noise_correlation_time: [f64; 6] = [0.0; 6], runtime, Range(0.0, 10.0);
    }
    /// The EKF (docs/design.md §4).
    estimator: EstimatorConfig "estimator." {
        /// Expected wrench rate [Hz]: the step of the acceleration bound
        /// before the stream's rate has been seen (the first sample, after a gap).
        nominal_rate: f64 = 1000.0, fixed, Range(1.0, 100_000.0);
        /// Grasp rest offset theta_0 [rad] (0 for a grasp taken at rest):
        /// tau_e = Ks (theta_c - theta_e + theta_0).
        theta_0: f64 = 0.0, runtime, Range(-1.5, 1.5);
        /// 'ratio' (y1 = tau_e/fey, the paper; config/paper.yaml) or 'torque'
        /// (y1 = tau_e: no division by the measured force; the default).
        measurement_form: MeasurementForm = MeasurementForm::Torque, runtime, Any;
        /// Where the noise of the wrench rows (tau_e or tau_e/fey, and fey)
        /// comes from: 'sensor' (sensor.noise_covariance, measured at each
        /// tare, mapped to the grasp point) or 'parameters' (the values below;
        /// the paper's, config/paper.yaml).
        wrench_noise: WrenchNoise = WrenchNoise::Sensor, runtime, Any;
        /// Variances of one sample at estimator.nominal_rate of [tau_e/fey,
        /// theta_e, fey] [m^2, rad^2, N^2]; a stream at another rate has them
        /// scaled by nominal_rate / rate (design.md §4). The first and last are
        /// used only with wrench_noise 'parameters'. theta_e's is the tag's
        /// (2 mrad at 20 Hz: (2e-3)^2 x 1000/20).
        measurement_variance: Vector3<f64> = Vector3::new(1.5e-4, 2e-4, 0.0169), runtime, VARIANCE;
        /// With wrench_noise 'parameters': variance of one sample of tau_e
        /// in the 'torque' form at nominal_rate [(N m)^2].
        torque_variance: f64 = 4.9e-5, runtime, VARIANCE;
        /// Add the grasp height ye as a fourth measurement (h4 = dx tan theta_c):
        /// theta_c and x_c from geometry, so that Ks can be learnt (the
        /// default; the paper does without: config/paper.yaml).
        use_height: bool = true, runtime, Any;
        /// Variance of one sample at nominal_rate of the height measurement
        /// [m^2]: the tag's (1 mm at 20 Hz: (1e-3)^2 x 1000/20).
        height_variance: f64 = 5e-5, runtime, VARIANCE;
        /// Largest factor by which the online adaptation (covariance matching
        /// on the innovations, design.md §4 "Adaptation") may scale the
        /// measurement noise above its base (measured at tare, or the
        /// parameters); 1 turns the adaptation off.
        noise_scale_max: f64 = 20.0, runtime, Range(1.0, 1e6);
        /// Time constant of that adaptation [s].
        noise_adapt_time: f64 = 2.0, runtime, Range(0.01, 600.0);
        /// Window of the innovation-bias test [s] (design.md §4 "Fading
        /// memory"): a running mean of the whitened innovations beyond its
        /// chi-square bound fades the filter's memory; 0: off (the paper's).
        bias_window_time: f64 = 2.0, runtime, Range(0.0, 600.0);
        /// While the bias test fails, P grows e-fold in this long [s] (never
        /// past initial_covariance).
        fade_time: f64 = 0.1, runtime, Range(1e-3, 600.0);
        /// Process noise spectral densities of [xc, theta_c, fcy] [m^2/s, rad^2/s, N^2/s]:
        /// what the model leaves out (the paper's Table I: 1e-2, 1e-2, 1e-3 per 1 ms step).
        process_noise_density: Vector3<f64> = Vector3::new(1e-7, 1e-7, 3e-4), runtime, Range(0.0, 1e9);
        /// Adapt Ks online (a random walk with stiffness_noise_density): the default,
        /// so that a grasp stiffer or softer than ks_initial is learnt.
        adapt_stiffness: bool = true, runtime, Any;
        /// Process noise spectral density of Ks when adapting [(N m/rad)^2/s]
        /// (Ks settles in about 4 s; the paper's Table I: 3e-5 per 1 ms step).
        stiffness_noise_density: f64 = 3e-5, runtime, Range(0.0, 1e6);
        /// Initial covariance diagonal of [xc, theta_c, fcy, Ks]
        /// [m^2, rad^2, N^2, (N m/rad)^2]: (1 cm)^2, (0.3 rad)^2 for a Ks off
        /// by half, (0.1 N)^2, (0.1 N m/rad)^2 (authors: 0.1, 0.1, 0.1, 1e-5).
        initial_covariance: Vector4<f64> = Vector4::new(1e-4, 0.09, 0.01, 0.01), runtime, VARIANCE;
        /// Initial grasp stiffness Ks [N m/rad] (Table I: 0.17).
        ks_initial: f64 = 0.17, runtime, Range(1e-4, 1e3);
        /// Keep the learnt Ks when the filter re-initialises at a new contact
        /// (same grasp); false starts every contact from ks_initial.
        keep_ks: bool = false, runtime, Any;
        /// Lower bound of the Ks estimate [N m/rad].
        ks_min: f64 = 0.01, runtime, Range(1e-4, 1e3);
        /// Upper bound of the Ks estimate [N m/rad].
        ks_max: f64 = 10.0, runtime, Range(1e-4, 1e3);
        /// |fey| below which there is no contact and the update is skipped [N].
        contact_force_min: f64 = 0.2, runtime, Range(1e-3, 100.0);
        /// Least mean |fey| of the samples averaged to initialise the filter [N].
        init_force: f64 = 0.5, runtime, Range(1e-3, 100.0);
        /// In-contact samples averaged to initialise the filter, as a time [s] (§4).
        init_time: f64 = 0.2, runtime, Range(1e-4, 10.0);
        /// Contact lost for longer than this [s] aborts the goal and re-initialises the filter.
        contact_loss_time: f64 = 0.1, runtime, Range(1e-3, 10.0);
        /// |dx| below which the update is skipped (singularity) [m].
        dx_min: f64 = 0.005, runtime, Range(1e-4, 0.5);
        /// Reject updates whose normalised innovation squared exceeds this; 0 disables.
        nis_gate: f64 = 0.0, runtime, Range(0.0, 1e6);
        /// Longest interval between samples [s] the estimator predicts over (with the
        /// measured motion, the sample then counting as one); a longer gap
        /// re-initialises the estimator.
        max_dt: f64 = 0.1, runtime, Range(1e-4, 1.0);
    }
    /// Estimator health (docs/design.md §4, "Health"): plausibility bounds
    /// for gross errors; a failed first-contact check ends the goal, a
    /// problem that persists is a fault.
    health: HealthConfig "health." {
        /// How long a problem must stand to abort the goal [s].
        persist_time: f64 = 0.2, runtime, Range(0.0, 10.0);
        /// Updates skipped in a row for this long [s] re-initialise the filter
        /// from the measurement, every time; skipping again for as long right
        /// after a re-initialisation is a problem (it ends a goal).
        skip_time: f64 = 0.2, runtime, Range(1e-3, 60.0);
        /// |f_c - f_ey| (f_ey low-passed 0.05 s) above force_margin +
        /// force_sigmas sqrt(P[f_c]) is a problem [N].
        force_margin: f64 = 1.0, runtime, Range(0.0, 1000.0);
        /// See force_margin.
        force_sigmas: f64 = 5.0, runtime, Range(0.0, 1000.0);
        /// |y_e - dx tan(theta_c)| above this is a problem [m].
        height_tolerance: f64 = 0.05, runtime, Range(1e-4, 1.0);
        /// Time constant of the running mean of the NIS [s], judged against
        /// its chi-square 99.9 % bound: above it the noise adapts, then a
        /// warning; an abort only with the adaptation at its ceiling. 0 turns
        /// the check off.
        nis_window_time: f64 = 0.5, runtime, Range(0.0, 600.0);
        /// Time after an initialisation left out of the NIS check and the
        /// adaptation [s]: the filter's convergence (a Ks far from ks_initial
        /// being learnt takes 1-5 s) has large innovations by design.
        nis_warmup_time: f64 = 5.0, runtime, Range(0.0, 600.0);
        /// Largest friction coefficient |f_ex| / |f_ey| the model's
        /// frictionless contact tolerates; above it (plus tangential_margin)
        /// the tangential force is a problem (friction or an untared bias).
        /// 0 turns the check off.
        max_friction: f64 = 0.3, runtime, Range(0.0, 10.0);
        /// See max_friction [N].
        tangential_margin: f64 = 0.1, runtime, Range(0.0, 100.0);
        /// Start of an approach: the planar force is averaged over this long [s];
        /// 0 turns the free-space check off.
        free_space_time: f64 = 0.1, runtime, Range(0.0, 10.0);
        /// Start of an approach, in free air: a mean planar force above this
        /// (or five standard deviations of the mean, if more) is an untared
        /// bias and ends the goal [N].
        free_space_force: f64 = 0.2, runtime, Range(0.0, 100.0);
        /// A force above direction_force further than this from the surface
        /// normal, for persist_time, is a sensor rotation not told: the goal
        /// ends [rad] (friction of 0.3 is 0.29 rad).
        max_force_angle: f64 = 0.7, runtime, Range(0.0, 3.2);
        /// The force (low-passed 0.05 s) above which its direction is judged
        /// [N]: ten times a datasheet's 0.13 N of noise after that filter.
        direction_force: f64 = 0.3, runtime, Range(0.0, 100.0);
        /// Lifecycle: "converged" needs sqrt(P[x_c]) below this [m]...
        converged_x_c: f64 = 0.002, runtime, Range(1e-6, 1.0);
        /// ... and sqrt(P[theta_c]) below this [rad] (docs/design.md §4, "Lifecycle").
        converged_theta_c: f64 = 0.01, runtime, Range(1e-6, 1.0);
        /// First contact: largest distance from the grasp point to the contact [m].
        max_lever: f64 = 0.5, runtime, Range(1e-3, 10.0);
        /// First contact: largest turn of the object in the grasp,
        /// |atan2(y_e, tau_e/f_ey) - (theta_e - theta_0)| [rad].
        max_deflection: f64 = 1.2, runtime, Range(1e-3, 3.2);
    }
    /// The controller (docs/design.md §5).
    controller: ControllerConfig "controller." {
        /// Gamma for regulation, [xc, theta_c, fcy] [1/s] (paper: 1.0, 1.0, 0.7).
        regulation_gains: Vector3<f64> = Vector3::new(1.0, 1.0, 0.7), runtime, Range(0.0, 100.0);
        /// Gamma for pivoting [1/s] (paper: 0.7, 0.7, 0); the force gain is used only by the guard.
        pivot_gains: Vector3<f64> = Vector3::new(0.7, 0.7, 0.0), runtime, Range(0.0, 100.0);
        /// [f_lower, f_upper] [N]: pivoting uses the full controller while the force estimate is outside.
        force_guard: [f64; 2] = [-3.0, -0.5], runtime, Range(-100.0, 100.0);
        /// Limits of [xe_dot, ye_dot, theta_e_dot] [m/s, m/s, rad/s]; the command is scaled as a whole.
        max_twist: Vector3<f64> = Vector3::new(0.1, 0.1, 0.05), runtime, Range(1e-6, 1.0);
        /// Task errors below these give no command on that axis [m, rad, N].
        deadband: Vector3<f64> = Vector3::zeros(), runtime, Range(0.0, 10.0);
        /// Singularity guard: Jt^-1 is evaluated with |dx| at least this [m].
        dx_min: f64 = 0.01, runtime, Range(1e-4, 0.5);
        /// Gain holding the position along k [1/s].
        out_of_plane_position_gain: f64 = 1.0, runtime, Range(0.0, 100.0);
        /// Gain holding the orientation about t and n [1/s].
        out_of_plane_orientation_gain: f64 = 1.0, runtime, Range(0.0, 100.0);
    }
    /// The approach along the surface normal (§5).
    approach: ApproachConfig "approach." {
        /// Approach speed along -n [m/s].
        speed: f64 = 0.01, runtime, Range(1e-4, 0.1);
        /// Normal force that means contact [N] (paper: 1).
        force_threshold: f64 = 1.0, runtime, Range(1e-2, 100.0);
        /// Time the force must stay above the threshold [s] (authors: 0.1).
        dwell: f64 = 0.1, runtime, Range(0.0, 10.0);
        /// Give up the approach after this long [s].
        timeout: f64 = 30.0, runtime, Range(0.1, 600.0);
    }
    /// Input watchdogs: an input older than this stops the robot.
    timeouts: Timeouts "timeouts." {
        /// Wrench older than this [s] stops the robot (zero twist, goal aborted).
        wrench: f64 = 0.05, runtime, Range(1e-3, 1.0);
        /// End-effector pose older than this [s] stops the robot.
        ee_pose: f64 = 0.1, runtime, Range(1e-3, 2.0);
        /// Surface pose older than this [s] stops the robot.
        surface_pose: f64 = 0.5, runtime, Range(1e-3, 5.0);
        /// Under use_sim_time: longest wait [s, wall clock] of a wrench for the
        /// /clock tick and poses of its own stamp when they are due (DDS orders
        /// per topic only); 0 turns the wait off.
        sim_sync: f64 = 0.1, runtime, Range(0.0, 1.0);
    }
    /// The safety envelope (docs/design.md §5, "Safety"): bounds on every
    /// command and plausibility bounds on every input.
    safety: SafetyConfig "safety." {
        /// Bound of the linear speed of the published twist, whole 6D command [m/s].
        max_linear_speed: f64 = 0.1, runtime, Range(1e-4, 1.0);
        /// Bound of the angular speed of the published twist [rad/s].
        max_angular_speed: f64 = 0.2, runtime, Range(1e-4, 2.0);
        /// Largest change of the linear velocity command per second [m/s^2];
        /// a drop to zero is never delayed.
        max_linear_acceleration: f64 = 2.0, runtime, Range(1e-3, 50.0);
        /// Largest change of the angular velocity command per second [rad/s^2].
        max_angular_acceleration: f64 = 4.0, runtime, Range(1e-3, 100.0);
        /// Force magnitude at the sensor (compensated) above which the robot stops [N].
        max_force: f64 = 30.0, runtime, Range(0.1, 1000.0);
        /// Torque magnitude at the sensor (compensated) above which the robot stops [N m].
        max_torque: f64 = 5.0, runtime, Range(0.01, 100.0);
        /// Largest coordinate of the end-effector and of the surface in the
        /// base frame [m]: a pose farther is absurd and the sample is refused.
        max_distance: f64 = 10.0, runtime, Range(0.1, 1e4);
        /// Largest end-effector translation between two samples [m]; more rejects the sample.
        max_ee_jump: f64 = 0.02, runtime, Range(1e-4, 0.5);
        /// Largest end-effector rotation between two samples [rad].
        max_ee_rotation_jump: f64 = 0.2, runtime, Range(1e-4, 3.2);
        /// Largest surface (tag) translation between two samples [m].
        max_surface_jump: f64 = 0.05, runtime, Range(1e-4, 1.0);
        /// Largest surface (tag) rotation between two samples [rad].
        max_surface_rotation_jump: f64 = 0.3, runtime, Range(1e-4, 3.2);
        /// Allowed tangent coordinate of the grasp point and of x_d, from the tag origin [m].
        x_range: [f64; 2] = [-1.0, 1.0], runtime, Range(-10.0, 10.0);
        /// Allowed height of the grasp point above the surface [m].
        height_range: [f64; 2] = [0.01, 1.0], runtime, Range(-1.0, 10.0);
        /// Bound of |theta_e| during a goal and of |theta_d| [rad].
        max_angle: f64 = 1.4, runtime, Range(0.1, 1.55);
        /// Longest goal duration [s].
        max_duration: f64 = 600.0, runtime, Range(1.0, 86_400.0);
        /// How far a wrench stamp may lie ahead of the node's clock [s].
        max_stamp_lead: f64 = 0.5, runtime, Range(1e-3, 10.0);
    }
    /// What the node publishes, where and how often.
    output: OutputConfig "output." {
        /// Frame of the twist command: 'base' or 'end_effector'.
        twist_frame: TwistFrame = TwistFrame::Base, fixed, Any;
        /// Point whose velocity the twist gives: 'end_effector' (frame origin) or 'grasp'.
        twist_point: TwistPoint = TwistPoint::EndEffector, fixed, Any;
        /// Twist publishing rate [Hz]; 0 publishes with every wrench sample.
        twist_rate: f64 = 0.0, fixed, Range(0.0, 10_000.0);
        /// ~/state, ~/object_pose and ~/contact_wrench rate [Hz]; 0: every sample.
        state_rate: f64 = 100.0, fixed, Range(0.0, 10_000.0);
        /// Action feedback rate [Hz].
        feedback_rate: f64 = 50.0, fixed, Range(0.1, 1000.0);
        /// ~/markers rate [Hz].
        markers_rate: f64 = 10.0, fixed, Range(0.1, 1000.0);
        /// /diagnostics rate [Hz].
        diagnostics_rate: f64 = 1.0, fixed, Range(0.1, 100.0);
    }
}

/// The declaration of `name`, if there is one.
pub fn find(name: &str) -> Option<&'static ParamDef<Config>> {
    PARAMS.iter().find(|p| p.name == name)
}

/// Edit distance, for "did you mean" hints.
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

pub(crate) fn unknown(key: &str) -> ParamError {
    let hint = PARAMS
        .iter()
        .map(|p| (levenshtein(key, p.name), p.name))
        .min()
        .filter(|(d, _)| *d <= 3.max(key.len() / 4))
        .map(|(_, name)| format!(" (did you mean '{name}'?)"))
        .unwrap_or_default();
    ParamError::Unknown {
        key: key.to_string(),
        hint,
    }
}

/// A Markdown table of every parameter: name, default, values, run-time settable, meaning.
pub fn reference_table() -> String {
    let d = Config::default();
    let mut out = String::from(
        "| parameter | default | values | runtime | meaning |\n|---|---|---|---|---|\n",
    );
    for p in PARAMS {
        out.push_str(&format!(
            "| `{}` | `{}` | {} | {} | {} |\n",
            p.name,
            p.get(&d),
            p.domain(),
            if p.runtime { "yes" } else { "no" },
            p.doc()
        ));
    }
    out
}

#[cfg(test)]
mod tests;
