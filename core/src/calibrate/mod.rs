//! Calibrating a new grasp (docs/design.md §11): the tool's mass and centre
//! of mass, the sensor's bias and noise in free space; the grasp's rest
//! offset `theta_0` and stiffness `K_s`, and a check of the
//! sensor-to-grasp lever, in contact. Sans-IO like the engine: a
//! [`Calibration`] takes one sample at a time and returns the grasp point's
//! twist, its feedback and, at the end, a [`CalibrationResult`] or a
//! [`CalibrationFailure`].
//!
//! Run by the [`Engine`](crate::engine::Engine) as a goal
//! ([`Engine::start_calibration`](crate::engine::Engine::start_calibration)):
//! its twist goes through the same envelope, final limiter and fault checks
//! as any goal's, and `cancel_goal` / `stop` end it with a zero twist at
//! once. A calibration that fails its own checks changes nothing.
//!
//! The solvers are pure functions: [`gravity`] (the tool's weight) and
//! [`grasp`] (spring, rest offset, lever).

pub mod grasp;
pub mod gravity;
mod machine;

pub use machine::{Calibration, CalibrationInput, CalibrationStep};

use crate::noise::{MeasuredNoise, NoiseError};
use crate::params::{ParamType, ParamValue};
use crate::status::AbortReason;
use grasp::GraspError;
use gravity::GravityError;
use nalgebra::Vector3;
use std::fmt;

/// How to calibrate; the defaults suit the mock PR2 (a bar of about 0.12 m
/// in a grasp of about 0.17 N m/rad, a 1 kHz sensor). Every motion stays
/// inside the `safety.*` envelope whatever these say: the engine's final
/// limiter bounds it.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRequest {
    /// Free space: each turn of the hand away from the start [rad], about
    /// the tool axis (both ways) and about `k` (away from the surface).
    pub rotation_angle: f64,
    /// Largest angular speed of those turns [rad/s].
    pub rotation_speed: f64,
    /// Still time before each average, for the arm to settle [s].
    pub settle_time: f64,
    /// Length of each average [s].
    pub dwell_time: f64,
    /// The first average, at the start orientation, also measures the noise [s].
    pub noise_time: f64,
    /// Speed of the guarded approach along `-n` [m/s].
    pub approach_speed: f64,
    /// The approach fails after this much descent without contact [m].
    pub max_descent: f64,
    /// Contact: the push `-f_ey` (with the tool's weight and the bias just
    /// measured removed) above this for `settle_time` / 4 [N].
    pub contact_force: f64,
    /// The pushes the excitation holds, in order [N]; at least three. Held
    /// twice: rising at the start orientation, then falling with the hand
    /// turned by `contact_turn`.
    pub force_levels: Vec<f64>,
    /// The turn of the hand about `k` between the two sets of levels, the
    /// way that lowers the tip [rad]; 0 holds one set. With the hand's
    /// angle changed, the deflection varies apart from the height: what
    /// tells a lever error from the spring (design §11, "Lever").
    pub contact_turn: f64,
    /// The push of the goals to come: the working point of `K_s` [N].
    pub working_force: f64,
    /// Pressing: `ye_dot = -gain (level - push)`, at most `press_speed`.
    pub press_gain: f64,
    pub press_speed: f64,
    /// A level is reached within this [N]; `press_timeout` [s] to reach it.
    pub force_tolerance: f64,
    pub press_timeout: f64,
    /// Smallest [`gravity::spread`] of the gravity directions.
    pub min_spread: f64,
    /// A lever error is corrected when beyond this many standard deviations.
    pub lever_sigmas: f64,
    /// The whole calibration fails after this long [s].
    pub timeout: f64,
}

impl Default for CalibrationRequest {
    fn default() -> CalibrationRequest {
        CalibrationRequest {
            rotation_angle: 0.3,
            rotation_speed: 0.19,
            settle_time: 0.3,
            dwell_time: 1.0,
            noise_time: 2.0,
            approach_speed: 0.01,
            max_descent: 0.15,
            contact_force: 0.3,
            force_levels: vec![0.4, 0.7, 1.0, 1.3],
            contact_turn: 0.1,
            working_force: 1.25,
            press_gain: 0.03,
            press_speed: 0.01,
            force_tolerance: 0.08,
            press_timeout: 10.0,
            min_spread: 0.05,
            lever_sigmas: 3.0,
            timeout: 60.0,
        }
    }
}

/// The largest [`CalibrationRequest::contact_turn`] [rad]: a turn in
/// contact, well inside a grasp's angles.
pub const MAX_CONTACT_TURN: f64 = 0.3;

impl CalibrationRequest {
    /// The request's own sense: positive lengths, speeds and times, at
    /// least three increasing levels above the contact force.
    pub fn check(&self) -> Result<(), CalibrationRefusal> {
        let positive = [
            ("rotation_angle", self.rotation_angle),
            ("rotation_speed", self.rotation_speed),
            ("dwell_time", self.dwell_time),
            ("noise_time", self.noise_time),
            ("approach_speed", self.approach_speed),
            ("max_descent", self.max_descent),
            ("contact_force", self.contact_force),
            ("working_force", self.working_force),
            ("press_gain", self.press_gain),
            ("press_speed", self.press_speed),
            ("force_tolerance", self.force_tolerance),
            ("press_timeout", self.press_timeout),
            ("timeout", self.timeout),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(CalibrationRefusal::BadRequest(name));
            }
        }
        if !(self.settle_time >= 0.0 && self.min_spread >= 0.0 && self.lever_sigmas > 0.0) {
            return Err(CalibrationRefusal::BadRequest("settle_time"));
        }
        if !(0.0..=MAX_CONTACT_TURN).contains(&self.contact_turn) {
            return Err(CalibrationRefusal::BadRequest("contact_turn"));
        }
        let l = &self.force_levels;
        let increasing = l.windows(2).all(|w| w[1] > w[0] + self.force_tolerance);
        if l.len() < 3 || !increasing || l[0].is_nan() || l[0] <= self.contact_force {
            return Err(CalibrationRefusal::BadRequest("force_levels"));
        }
        Ok(())
    }
}

/// Why a calibration was not started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationRefusal {
    /// A fault stands.
    Faulted(crate::status::FaultKind),
    /// A goal (or a calibration) is active.
    Busy,
    /// No sample yet.
    NoMeasurement,
    /// A tare is being averaged.
    Taring,
    /// A field of the request is out of range.
    BadRequest(&'static str),
}

impl fmt::Display for CalibrationRefusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CalibrationRefusal::Faulted(k) => write!(f, "faulted: {k}"),
            CalibrationRefusal::Busy => write!(f, "a goal is active"),
            CalibrationRefusal::NoMeasurement => write!(f, "no sample yet"),
            CalibrationRefusal::Taring => write!(f, "a tare is in progress"),
            CalibrationRefusal::BadRequest(n) => write!(f, "request: {n} out of range"),
        }
    }
}

/// Where the calibration is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Free space, orientation `index` of `of` (0: the start, also the
    /// noise); turning to it, or holding it still.
    FreeSpace {
        index: usize,
        of: usize,
        holding: bool,
    },
    /// Back to the start orientation.
    Return,
    /// The guarded approach.
    Approach,
    /// Pressing to force level `index` of `of`, or holding it.
    Excite {
        index: usize,
        of: usize,
        holding: bool,
    },
    /// The fits passed: up and off the surface (the result is out at its end).
    Release,
    /// Ended.
    Done,
}

/// What each step reports (the action's feedback).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationFeedback {
    pub phase: Phase,
    /// Since the start [s].
    pub elapsed: f64,
    /// The push `-f_ey` with the calibrated compensation (0 before the free-space fit) [N].
    pub push: f64,
}

/// The frame a value is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// The F/T sensor frame (at its origin).
    Sensor,
    /// The end-effector frame.
    EndEffector,
    /// The grasp, about `k` (the planar model of design §3).
    Grasp,
    /// A scalar with no frame (a mass).
    None,
}

/// A value with its standard deviation and frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub std: f64,
    pub frame: Frame,
}

impl Estimate {
    pub fn new(value: f64, std: f64, frame: Frame) -> Estimate {
        Estimate { value, std, frame }
    }
}

/// The lever check (design §11, "Lever").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeverCheck {
    /// Error of the configured lever along `t` at the grasp (`dx` measured
    /// minus true) [m].
    pub delta: Estimate,
    /// The object's length `L` the plateaus imply [m].
    pub length: f64,
    /// `sensor.translation` corrected along the end-effector angle axis
    /// (end-effector frame), when `delta` is beyond `lever_sigmas`.
    pub corrected_translation: Option<Vector3<f64>>,
}

/// What a calibration measured. Applied by the engine when it ends well.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationResult {
    /// `sensor.tool_mass` [kg].
    pub tool_mass: Estimate,
    /// `sensor.tool_com` [m], sensor frame; `None` when the mass is not
    /// beyond three standard deviations (no tool worth compensating).
    pub tool_com: Option<[Estimate; 3]>,
    /// The reading's bias `[fx fy fz tx ty tz]` (what a tare removes), sensor frame.
    pub bias: [Estimate; 6],
    /// The noise of the free-space average at the start (as a tare measures it).
    pub noise: MeasuredNoise,
    /// The largest torque the constant-weight model does not explain in
    /// free space [N m], and the turn of the object in the grasp it bounds
    /// (over `estimator.ks_initial`) [rad].
    pub free_space_residual: f64,
    pub free_space_pivot_bound: f64,
    /// `estimator.theta_0` [rad], about `k`.
    pub theta_0: Estimate,
    /// `K_s` at the working point: secant `s(d_w)/d_w` (what
    /// `estimator.ks_initial` becomes) and tangent `s'(d_w)` [N m/rad].
    pub ks_secant: Estimate,
    pub ks_tangent: Estimate,
    /// The spring's cubic term was significant.
    pub stiffening: bool,
    /// The working point's deflection `d_w` [rad], and where it was held:
    /// `(y_e [m], theta_e [rad], push -f_ey [N])`.
    pub working_deflection: f64,
    pub working_point: (f64, f64, f64),
    pub lever: Option<LeverCheck>,
    /// Simulated (stamp) time from the first sample to the end [s].
    pub duration: f64,
}

impl CalibrationResult {
    /// The parameters to set at run time (what the engine applied; the
    /// node publishes them as parameter events). `sensor.translation` is
    /// read-only: it is in [`CalibrationResult::file_parameters`] only.
    pub fn runtime_parameters(&self) -> Vec<(&'static str, ParamValue)> {
        // No significant mass: no tool compensated (the bias was measured so).
        let (mass, com) = match self.tool_com {
            Some(c) => (
                self.tool_mass.value,
                Vector3::new(c[0].value, c[1].value, c[2].value),
            ),
            None => (0.0, Vector3::zeros()),
        };
        let mut v = vec![("sensor.tool_mass", mass.to_value())];
        v.push(("sensor.tool_com", com.to_value()));
        v.extend(self.noise.parameters());
        v.push(("estimator.theta_0", self.theta_0.value.to_value()));
        v.push(("estimator.ks_initial", self.ks_secant.value.to_value()));
        v
    }

    /// The parameters to write to the parameter file for the next start:
    /// the run-time ones and a corrected `sensor.translation`. (The bias is
    /// not a parameter: it drifts, and the next start tares.)
    pub fn file_parameters(&self) -> Vec<(&'static str, ParamValue)> {
        let mut v = self.runtime_parameters();
        if let Some(t) = self.lever.and_then(|l| l.corrected_translation) {
            v.push(("sensor.translation", t.to_value()));
        }
        v
    }
}

/// A check of the calibration's own that failed: nothing is changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CheckFailure {
    /// The free-space noise measurement (too few samples...).
    Noise(NoiseError),
    /// The gravity least squares refused (coplanar directions...).
    Gravity(GravityError),
    /// The free-space means do not fit one constant weight (`chi2/dof` of
    /// the forces): something touched the tool, or it moved.
    NotFree(f64),
    /// The tool mass came out negative beyond its noise: `sensor.sign` wrong?
    NegativeMass(f64),
    /// No contact within `max_descent` [m].
    NoContact(f64),
    /// Force level `index` not reached within `press_timeout` (the push then) [N].
    LevelNotReached { index: usize, push: f64 },
    /// The contact was lost while pressing or holding.
    ContactLost,
    /// The grasp fit refused.
    Grasp(GraspError),
    /// A stiffening spring and a lever error explain the plateaus equally
    /// well and give different rest offsets (the chosen form's, the other's).
    Ambiguous { theta_0: f64, other: f64 },
    /// The chosen form keeps the configured lever, yet the same spring with
    /// the lever's error fitted finds it beyond `lever_sigmas` standard
    /// deviations (`delta` [m] at the working point, `sigmas` its z): the
    /// two tests disagree, and the chosen form's stds would not cover the
    /// lever it leaves out.
    LeverUnresolved { delta: f64, sigmas: f64 },
    /// A calibrated value outside its parameter's range.
    OutOfRange(&'static str),
    /// Longer than the request's timeout [s].
    Timeout(f64),
}

impl fmt::Display for CheckFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckFailure::Noise(e) => write!(f, "noise: {e}"),
            CheckFailure::Gravity(e) => write!(f, "tool weight: {e}"),
            CheckFailure::NotFree(x) => write!(
                f,
                "free space: the readings do not fit a constant tool weight \
                 (chi2/dof {x:.1}): keep the object clear of everything"
            ),
            CheckFailure::NegativeMass(m) => {
                write!(
                    f,
                    "tool weight: negative mass {m:.3} kg (check sensor.sign)"
                )
            }
            CheckFailure::NoContact(d) => write!(f, "approach: no contact within {d:.3} m"),
            CheckFailure::LevelNotReached { index, push } => {
                write!(
                    f,
                    "excitation: level {index} not reached (push {push:.2} N)"
                )
            }
            CheckFailure::ContactLost => write!(f, "excitation: contact lost"),
            CheckFailure::Grasp(e) => write!(f, "grasp: {e}"),
            CheckFailure::Ambiguous { theta_0, other } => write!(
                f,
                "grasp: a stiffening spring or a sensor lever error (sensor.translation) \
                 explain the plateaus alike (theta_0 {theta_0:.3} or {other:.3} rad): check the \
                 mount, or excite more"
            ),
            CheckFailure::LeverUnresolved { delta, sigmas } => write!(
                f,
                "grasp: with a lever error fitted it is {delta:.4} m ({sigmas:.1} sigma), yet \
                 that fit is not better by the margin: the lever is not resolved; check \
                 sensor.translation, or excite more (contact_turn)"
            ),
            CheckFailure::OutOfRange(n) => write!(f, "{n}: calibrated value out of range"),
            CheckFailure::Timeout(t) => write!(f, "not done within {t} s"),
        }
    }
}

/// How a calibration ended without a result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationFailure {
    /// One of its own checks failed.
    Check(CheckFailure),
    /// Ended from outside: a fault, a cancel, `~/stop`...
    Aborted(AbortReason),
}

impl fmt::Display for CalibrationFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CalibrationFailure::Check(c) => write!(f, "calibration failed: {c}; nothing changed"),
            CalibrationFailure::Aborted(r) => write!(
                f,
                "calibration aborted: {}; nothing changed",
                crate::status::GoalOutcome::Aborted(*r)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Config;
    use crate::types::Wrench;
    use nalgebra::Matrix6;

    fn result(com: bool, lever: bool) -> CalibrationResult {
        let e = |v| Estimate::new(v, 0.001, Frame::Grasp);
        let s = |v| Estimate::new(v, 0.001, Frame::Sensor);
        CalibrationResult {
            tool_mass: Estimate::new(if com { 0.5 } else { 0.0004 }, 0.001, Frame::None),
            tool_com: com.then(|| [s(0.2), s(0.01), s(-0.02)]),
            bias: [s(0.1); 6],
            noise: MeasuredNoise {
                bias: Wrench::default(),
                covariance: Matrix6::identity() * 0.017,
                correlation_time: [0.001; 6],
                period: 0.001,
                samples: 2000,
                rejected: 0,
                drift: None,
            },
            free_space_residual: 1e-4,
            free_space_pivot_bound: 6e-4,
            theta_0: e(0.08),
            ks_secant: e(0.3),
            ks_tangent: e(0.3),
            stiffening: false,
            working_deflection: -0.4,
            working_point: (0.02, 0.75, 1.2),
            lever: Some(LeverCheck {
                delta: e(0.03),
                length: 0.12,
                corrected_translation: lever.then(|| Vector3::new(-0.22, 0.0, 0.0)),
            }),
            duration: 40.0,
        }
    }

    /// What a node applies and writes are parameters the configuration takes.
    #[test]
    fn the_parameter_lists_are_the_configurations_own() {
        let r = result(true, true);
        let run = r.runtime_parameters();
        let file = r.file_parameters();
        let names: Vec<&str> = run.iter().map(|p| p.0).collect();
        for n in [
            "sensor.tool_mass",
            "sensor.tool_com",
            "sensor.noise_covariance",
            "sensor.noise_correlation_time",
            "estimator.theta_0",
            "estimator.ks_initial",
        ] {
            assert!(names.contains(&n), "{n} in {names:?}");
        }
        assert!(
            !names.contains(&"sensor.translation"),
            "read-only at run time"
        );
        assert_eq!(file.len(), run.len() + 1);
        assert_eq!(file.last().unwrap().0, "sensor.translation");
        let mut cfg = Config::default();
        for (k, v) in &run {
            cfg.set_at_runtime(k, v)
                .unwrap_or_else(|e| panic!("{k}: {e}"));
        }
        let mut cfg = Config::default();
        for (k, v) in &file {
            cfg.set(k, v).unwrap_or_else(|e| panic!("{k}: {e}"));
        }
        assert_eq!(cfg.sensor.translation, Vector3::new(-0.22, 0.0, 0.0));
        assert_eq!(cfg.estimator.ks_initial, 0.3);
        // No significant mass: no tool at all, whatever the fit's mass.
        let r = result(false, false);
        let run = r.runtime_parameters();
        assert_eq!(run[0], ("sensor.tool_mass", ParamValue::Double(0.0)));
        assert_eq!(r.file_parameters().len(), run.len());
    }

    #[test]
    fn a_request_out_of_range_is_refused_by_name() {
        assert_eq!(CalibrationRequest::default().check(), Ok(()));
        let bad = |f: fn(&mut CalibrationRequest)| {
            let mut r = CalibrationRequest::default();
            f(&mut r);
            r.check()
        };
        assert_eq!(
            bad(|r| r.rotation_angle = 0.0),
            Err(CalibrationRefusal::BadRequest("rotation_angle"))
        );
        assert_eq!(
            bad(|r| r.timeout = f64::NAN),
            Err(CalibrationRefusal::BadRequest("timeout"))
        );
        assert_eq!(
            bad(|r| r.force_levels = vec![0.4, 0.6]),
            Err(CalibrationRefusal::BadRequest("force_levels"))
        );
        assert_eq!(
            bad(|r| r.force_levels = vec![0.8, 0.6, 1.0]),
            Err(CalibrationRefusal::BadRequest("force_levels"))
        );
        assert_eq!(
            bad(|r| r.force_levels = vec![0.2, 0.6, 1.0]),
            Err(CalibrationRefusal::BadRequest("force_levels"))
        );
        for turn in [-0.1, 0.5, 1e300, f64::NAN, f64::INFINITY] {
            assert_eq!(
                bad_turn(turn),
                Err(CalibrationRefusal::BadRequest("contact_turn"))
            );
        }
        assert_eq!(bad_turn(0.0), Ok(()));
    }

    fn bad_turn(turn: f64) -> Result<(), CalibrationRefusal> {
        CalibrationRequest {
            contact_turn: turn,
            ..CalibrationRequest::default()
        }
        .check()
    }
}
