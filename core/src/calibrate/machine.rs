//! The calibration's state machine (docs/design.md §11): free space (the
//! noise, then still averages at four orientations), back to the start,
//! a guarded approach, then pressing to each force level and holding it,
//! the levels rising at the start orientation, then falling with the hand
//! turned in contact.
//! One call per sample; the output is the grasp point's twist in the base
//! frame, which the engine passes through the envelope and the final limiter.
//!
//! Here the machine's state and its step, which hands each phase to its
//! file under `machine/`: `free_space.rs` (and the return to the start),
//! `approach.rs`, `excite.rs`, `release.rs` (and the final bias), and
//! `finish.rs`, the fits that make the result.

use super::grasp::Plateau;
use super::gravity::{self, StaticMean};
use super::{CalibrationFeedback, CalibrationRequest, CalibrationResult, CheckFailure, Phase};
use crate::measurement::{SurfaceFrame, ToolGeometry};
use crate::noise::{MeasuredNoise, NoiseMeter};
use crate::types::{Twist, Wrench};
use nalgebra::{Isometry3, Matrix2, Matrix6, UnitQuaternion, Vector3};

mod approach;
mod excite;
mod finish;
mod free_space;
mod release;

/// Gains of the calibration's own servos: orientation [1/s], position [1/s],
/// and the largest linear speed of the position hold [m/s].
const ORIENTATION_GAIN: f64 = 3.0;
const POSITION_GAIN: f64 = 3.0;
const HOLD_SPEED: f64 = 0.02;
/// An orientation is reached within this [rad].
const ORIENTATION_TOLERANCE: f64 = 0.01;
/// Time constant of the push's low-pass [s], and how long a contact must
/// stand before the excitation starts [s].
const PUSH_FILTER: f64 = 0.05;
const CONTACT_DWELL: f64 = 0.05;
/// `chi2/dof` of the free-space forces above which something touched the tool.
const NOT_FREE: f64 = 25.0;
/// How far above the height where the contact was left the release ends [m].
const RELEASE_CLEARANCE: f64 = 0.01;
/// Levels held that make a fit when the floor stops the pressing (the cubic needs four).
const MIN_LEVELS: usize = 4;

/// One sample as the calibration needs it.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationInput<'a> {
    pub stamp: f64,
    /// The raw reading, sensor frame.
    pub raw: Wrench,
    pub ee: Isometry3<f64>,
    pub surface: SurfaceFrame,
    /// The configured geometry (mount, axes, sign, gravity); its tool mass
    /// and centre of mass are not used.
    pub geom: &'a ToolGeometry,
    /// `estimator.ks_initial`, for the free-space pivot bound.
    pub ks_prior: f64,
    /// The expected sample period [s] (for the noise meter's allocation).
    pub period: f64,
    /// The lowest grasp height the approach and the pressing go to [m]
    /// (the envelope's floor, `safety.height_range[0]`, and a margin).
    pub floor: f64,
    /// The tag's noise of `y_e` and `theta_e` as densities [m^2 s, rad^2 s]:
    /// a mean over `T` seconds has the variance `density / T`
    /// (`estimator.height_variance` and `measurement_variance[1]` over
    /// `estimator.nominal_rate`: their per-sample values at that rate).
    pub tag_noise: [f64; 2],
}

/// What one step commands and reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationStep {
    /// The grasp point's twist, base frame.
    pub twist: Twist,
    pub feedback: CalibrationFeedback,
    /// At the end: the result, or the check that failed.
    pub end: Option<Result<CalibrationResult, CheckFailure>>,
}

/// Sums of a still average.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    n: f64,
    first: Option<f64>,
    force: Vector3<f64>,
    torque: Vector3<f64>,
    gravity: Vector3<f64>,
    tau: f64,
    fey: f64,
    ye: f64,
    theta_e: f64,
    /// Sum of each sample's `[tau_e, f_ey]` covariance (J Sigma J^T).
    q: Matrix2<f64>,
}

/// One level of the excitation: the push to hold [N], the hand's
/// orientation meanwhile, and its set (0 at the start orientation, 1 turned).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Level {
    force: f64,
    target: UnitQuaternion<f64>,
    set: usize,
}

/// The free-space results the contact phase needs.
#[derive(Debug, Clone, Copy)]
struct FreeSpace {
    fit: gravity::GravityFit,
    noise: MeasuredNoise,
    /// The long-run covariance of one sample.
    sigma: Matrix6<f64>,
    /// The configured geometry (its tool terms unused: [`contact_wrench`]).
    geom: ToolGeometry,
}

/// The state machine. Create with [`Calibration::new`], then [`Calibration::step`]
/// once per sample until its `end` is `Some`.
#[derive(Debug, Clone)]
pub struct Calibration {
    req: CalibrationRequest,
    phase: Phase,
    start: Option<f64>,
    last: Option<f64>,
    home: Option<(UnitQuaternion<f64>, Vector3<f64>)>,
    targets: Vec<UnitQuaternion<f64>>,
    /// Where the current servo holds the grasp point.
    anchor: Vector3<f64>,
    since: f64,
    sums: Sums,
    meter: Option<NoiseMeter>,
    noise: Option<(MeasuredNoise, Matrix6<f64>)>,
    means: Vec<StaticMean>,
    free: Option<FreeSpace>,
    push: f64,
    approach_from: f64,
    contact_since: Option<f64>,
    /// The excitation's levels in order (made at the contact).
    schedule: Vec<Level>,
    plateaus: Vec<Plateau>,
    /// The covariance of the plateaus' `(tau_e, f_ey)` error they share: the
    /// compensation's, measured once in free space.
    common: Matrix2<f64>,
    /// The end was reported.
    ended: bool,
    /// The result, while the release runs, and the height the contact was left at.
    pending: Option<CalibrationResult>,
    released_at: Option<f64>,
    final_since: Option<f64>,
}

/// The reading less what the free-space fit says it reads without contact
/// (bias and weight, `q x g` for the weight's moment, so a mass too small to
/// give a centre of mass still counts): the wrench on the robot, sensor frame.
fn contact_wrench(fs: &FreeSpace, i: &CalibrationInput) -> Wrench {
    let g = (i.ee * i.geom.sensor_in_ee).rotation.inverse() * i.geom.gravity;
    i.geom.sign * i.raw - fs.fit.free_reading(&g)
}

/// The hand at `target`, within [`ORIENTATION_TOLERANCE`].
fn at_orientation(target: &UnitQuaternion<f64>, ee: &Isometry3<f64>) -> bool {
    (target * ee.rotation.inverse()).angle() < ORIENTATION_TOLERANCE
}

fn saturate(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

impl Calibration {
    pub fn new(req: CalibrationRequest) -> Calibration {
        Calibration {
            req,
            phase: Phase::FreeSpace {
                index: 0,
                of: 4,
                holding: false,
            },
            start: None,
            last: None,
            home: None,
            targets: Vec::new(),
            anchor: Vector3::zeros(),
            since: 0.0,
            sums: Sums::default(),
            meter: None,
            noise: None,
            means: Vec::new(),
            free: None,
            push: 0.0,
            approach_from: 0.0,
            contact_since: None,
            schedule: Vec::new(),
            plateaus: Vec::new(),
            common: Matrix2::zeros(),
            ended: false,
            pending: None,
            released_at: None,
            final_since: None,
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn request(&self) -> &CalibrationRequest {
        &self.req
    }

    /// The twist that turns the hand to `target` and holds the grasp point at `anchor`.
    fn servo(
        &self,
        ee: &Isometry3<f64>,
        grasp: &Vector3<f64>,
        target: &UnitQuaternion<f64>,
    ) -> Twist {
        let e = (target * ee.rotation.inverse()).scaled_axis();
        Twist::new(
            saturate(POSITION_GAIN * (self.anchor - grasp), HOLD_SPEED),
            saturate(ORIENTATION_GAIN * e, self.req.rotation_speed),
        )
    }

    /// Holding still from `now` in `phase` (a holding one): the settling
    /// clock and the plateau's sums start again.
    fn start_hold(&mut self, phase: Phase, now: f64) {
        self.phase = phase;
        self.since = now;
        self.sums = Sums::default();
    }

    fn feedback(&self, now: f64) -> CalibrationFeedback {
        CalibrationFeedback {
            phase: self.phase,
            elapsed: now - self.start.unwrap_or(now),
            push: self.push,
        }
    }

    fn out(
        &mut self,
        now: f64,
        twist: Twist,
        end: Option<Result<CalibrationResult, CheckFailure>>,
    ) -> CalibrationStep {
        if end.is_some() {
            self.phase = Phase::Done;
            self.ended = true;
        }
        CalibrationStep {
            twist: if end.is_some() {
                Twist::default()
            } else {
                twist
            },
            feedback: self.feedback(now),
            end,
        }
    }

    /// One sample; after the end, a zero twist and the end again.
    pub fn step(&mut self, i: &CalibrationInput) -> CalibrationStep {
        let now = i.stamp;
        if self.ended {
            return self.out(now, Twist::default(), None);
        }
        let t0 = *self.start.get_or_insert(now);
        let dt = self.last.map_or(0.0, |l| (now - l).max(0.0));
        self.last = Some(now);
        let grasp = i.geom.grasp_point(&i.ee);
        let (q0, p0) = *self.home.get_or_insert((i.ee.rotation, grasp));
        if self.targets.is_empty() {
            self.targets = self.orientations(i, q0);
            self.anchor = p0;
        }
        // The push with the weight and bias just measured.
        let planar = self.free.map(|fs| {
            let w = contact_wrench(&fs, i);
            fs.geom.planar_at(&w, &i.ee, &i.surface, &grasp)
        });
        if let Some(m) = planar {
            let a = if dt > 0.0 {
                1.0 - (-dt / PUSH_FILTER).exp()
            } else {
                1.0
            };
            self.push += a * (-m.fey - self.push);
        }
        if now - t0 > self.req.timeout {
            return self.out(
                now,
                Twist::default(),
                Some(Err(CheckFailure::Timeout(self.req.timeout))),
            );
        }
        let still = Twist::default();
        match self.phase {
            Phase::FreeSpace { index, of, holding } => {
                self.free_space_phase(i, now, grasp, index, of, holding)
            }
            Phase::Return => self.return_phase(i, now, grasp, q0),
            Phase::Approach => self.approach_phase(i, now, dt, grasp, q0),
            Phase::Excite { index, of, holding } => self.excite(i, now, &grasp, index, of, holding),
            Phase::Release => self.release_phase(i, now, t0, grasp, q0),
            Phase::Done => self.out(now, still, None),
        }
    }
}
