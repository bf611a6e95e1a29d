//! The calibration's state machine (docs/design.md §11): free space (the
//! noise, then still averages at four orientations), back to the start,
//! a guarded approach, then pressing to each force level and holding it.
//! One call per sample; the output is the grasp point's twist in the base
//! frame, which the engine passes through the envelope and the final limiter.

use super::grasp::{self, Plateau};
use super::gravity::{self, StaticMean};
use super::{
    CalibrationFeedback, CalibrationRequest, CalibrationResult, CheckFailure, Estimate, Frame,
    LeverCheck, Phase,
};
use crate::measurement::{SurfaceFrame, ToolGeometry};
use crate::noise::{self, MeasuredNoise, NoiseMeter};
use crate::types::{Twist, Wrench};
use nalgebra::{Isometry3, Matrix2, Matrix6, Unit, UnitQuaternion, Vector3};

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

    /// The free-space orientations: the start; turned about the tool's
    /// angle axis, about `k` the way that lifts the tip, and about the axis
    /// the other way (the order of the shortest path).
    fn orientations(
        &self,
        i: &CalibrationInput,
        q0: UnitQuaternion<f64>,
    ) -> Vec<UnitQuaternion<f64>> {
        let beta = self.req.rotation_angle;
        let a = Unit::new_normalize(q0 * i.geom.angle_axis.unit());
        let theta_e = i.surface.angle_of(&a);
        // The tip is at p_e - L a: turning theta_e towards 0 lifts it (for cos theta_e > 0).
        let towards = if theta_e.cos() >= 0.0 {
            -theta_e.signum()
        } else {
            theta_e.signum()
        };
        let k = Unit::new_normalize(i.surface.k);
        vec![
            q0,
            UnitQuaternion::from_axis_angle(&a, beta) * q0,
            UnitQuaternion::from_axis_angle(&k, towards * beta) * q0,
            UnitQuaternion::from_axis_angle(&a, -beta) * q0,
        ]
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
                let target = self.targets[index];
                if !holding {
                    let tw = self.servo(&i.ee, &grasp, &target);
                    if (target * i.ee.rotation.inverse()).angle() < ORIENTATION_TOLERANCE {
                        self.phase = Phase::FreeSpace {
                            index,
                            of,
                            holding: true,
                        };
                        self.since = now;
                        self.sums = Sums::default();
                        if index == 0 {
                            self.meter = Some(NoiseMeter::start(self.req.noise_time, i.period));
                        }
                        return self.out(now, still, None);
                    }
                    return self.out(now, tw, None);
                }
                if now - self.since < self.req.settle_time {
                    return self.out(now, still, None);
                }
                let length = if index == 0 {
                    self.req.noise_time
                } else {
                    self.req.dwell_time
                };
                let s = &mut self.sums;
                let r_s = (i.ee * i.geom.sensor_in_ee).rotation;
                let first = *s.first.get_or_insert(now);
                s.n += 1.0;
                s.force += i.geom.sign * i.raw.force;
                s.torque += i.geom.sign * i.raw.torque;
                s.gravity += r_s.inverse() * i.geom.gravity;
                if let Some(m) = self.meter.as_mut() {
                    m.add(now, &i.raw);
                }
                if now - first < length {
                    return self.out(now, still, None);
                }
                if index == 0 {
                    let meter = self.meter.take().unwrap_or_default();
                    match meter.finish() {
                        Ok(n) => {
                            let sigma =
                                noise::long_run(&n.covariance, &n.correlation_time, n.period);
                            self.noise = Some((n, sigma));
                        }
                        Err(e) => return self.out(now, still, Some(Err(CheckFailure::Noise(e)))),
                    }
                }
                let sigma = self.noise.map_or(Matrix6::identity(), |n| n.1);
                let s = self.sums;
                self.means.push(StaticMean {
                    gravity: s.gravity / s.n,
                    force: s.force / s.n,
                    torque: s.torque / s.n,
                    var_force: (sigma[(0, 0)] + sigma[(1, 1)] + sigma[(2, 2)]) / 3.0 / s.n,
                    var_torque: (sigma[(3, 3)] + sigma[(4, 4)] + sigma[(5, 5)]) / 3.0 / s.n,
                });
                self.phase = if index + 1 < of {
                    Phase::FreeSpace {
                        index: index + 1,
                        of,
                        holding: false,
                    }
                } else {
                    Phase::Return
                };
                self.out(now, still, None)
            }
            Phase::Return => {
                let tw = self.servo(&i.ee, &grasp, &q0);
                if (q0 * i.ee.rotation.inverse()).angle() >= ORIENTATION_TOLERANCE {
                    return self.out(now, tw, None);
                }
                match self.free_space(i) {
                    Ok(fs) => {
                        self.free = Some(fs);
                        self.phase = Phase::Approach;
                        self.anchor = grasp;
                        self.approach_from = i.surface.planar(&grasp).1;
                        self.out(now, still, None)
                    }
                    Err(e) => self.out(now, still, Some(Err(e))),
                }
            }
            Phase::Approach => {
                let (_, ye) = i.surface.planar(&grasp);
                if self.push > self.req.contact_force {
                    let since = *self.contact_since.get_or_insert(now);
                    if now - since >= CONTACT_DWELL {
                        let of = self.req.force_levels.len();
                        self.phase = Phase::Excite {
                            index: 0,
                            of,
                            holding: false,
                        };
                        self.since = now;
                        return self.out(now, still, None);
                    }
                } else {
                    self.contact_since = None;
                }
                if self.approach_from - ye > self.req.max_descent || ye <= i.floor {
                    return self.out(
                        now,
                        still,
                        Some(Err(CheckFailure::NoContact(self.req.max_descent))),
                    );
                }
                // Down along -n; the grasp held along t and k, the hand still.
                self.anchor -= self.req.approach_speed * dt * i.surface.n;
                let mut tw = self.servo(&i.ee, &grasp, &q0);
                tw.linear = tw.linear
                    - tw.linear.dot(&i.surface.n) * i.surface.n
                    - self.req.approach_speed * i.surface.n;
                self.out(now, tw, None)
            }
            Phase::Excite { index, of, holding } => {
                self.excite(i, now, &grasp, q0, index, of, holding)
            }
            Phase::Release => {
                // Up along n until the contact is gone, then a clearance: the
                // goals to come approach a fresh contact, as after a tare.
                let (_, ye) = i.surface.planar(&grasp);
                if self.push < 0.5 * self.req.contact_force {
                    let from = *self.released_at.get_or_insert(ye);
                    if ye - from >= RELEASE_CLEARANCE {
                        return self.final_bias(i, now, t0);
                    }
                }
                if now - self.since > self.req.press_timeout {
                    let end = self.pending.take().map(|mut r| {
                        r.duration = now - t0;
                        r
                    });
                    return self.out(now, still, end.map(Ok));
                }
                let n = i.surface.n;
                self.anchor += (grasp - self.anchor).dot(&n) * n;
                let mut tw = self.servo(&i.ee, &grasp, &q0);
                tw.linear = tw.linear - tw.linear.dot(&n) * n + self.req.press_speed * n;
                self.out(now, tw, None)
            }
            Phase::Done => self.out(now, still, None),
        }
    }

    /// Clear of the surface after the excitation: still, then the bias
    /// measured again as a tare would, the last thing before the goals (the
    /// sensor's offset drifts; here its error is the mean's noise alone), and
    /// the end.
    fn final_bias(&mut self, i: &CalibrationInput, now: f64, t0: f64) -> CalibrationStep {
        let still = Twist::default();
        let since = *self.final_since.get_or_insert(now);
        if now - since < self.req.settle_time {
            self.sums = Sums::default();
            return self.out(now, still, None);
        }
        let r_s = (i.ee * i.geom.sensor_in_ee).rotation;
        let s = &mut self.sums;
        let first = *s.first.get_or_insert(now);
        s.n += 1.0;
        s.force += i.geom.sign * i.raw.force;
        s.torque += i.geom.sign * i.raw.torque;
        s.gravity += r_s.inverse() * i.geom.gravity;
        if now - first < self.req.dwell_time {
            return self.out(now, still, None);
        }
        let (Some(mut r), Some(fs)) = (self.pending.take(), self.free) else {
            return self.out(now, still, None);
        };
        let s = self.sums;
        let g = s.gravity / s.n;
        let fit = &fs.fit;
        // Less the weight that will be compensated (none without a significant mass).
        let (m, q) = if fit.com_identified() {
            (fit.mass, fit.moment)
        } else {
            (0.0, Vector3::zeros())
        };
        let b = [s.force / s.n - m * g, s.torque / s.n - q.cross(&g)];
        // Its error: the mean's noise, and the weight's where one is compensated.
        let weight = fit.weight_covariance(&g);
        let sigma = fs.sigma;
        r.bias = std::array::from_fn(|k| {
            let extra = if fit.com_identified() {
                weight[(k, k)]
            } else {
                0.0
            };
            Estimate::new(
                i.geom.sign * b[k / 3][k % 3],
                (sigma[(k, k)] / s.n + extra).sqrt(),
                Frame::Sensor,
            )
        });
        r.duration = now - t0;
        self.out(now, still, Some(Ok(r)))
    }

    #[allow(clippy::too_many_arguments)]
    fn excite(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
        q0: UnitQuaternion<f64>,
        index: usize,
        of: usize,
        holding: bool,
    ) -> CalibrationStep {
        let still = Twist::default();
        if self.push < 0.5 * self.req.contact_force {
            return self.out(now, still, Some(Err(CheckFailure::ContactLost)));
        }
        let level = self.req.force_levels[index];
        let n = i.surface.n;
        if !holding {
            let e = level - self.push;
            if e.abs() < self.req.force_tolerance {
                self.phase = Phase::Excite {
                    index,
                    of,
                    holding: true,
                };
                self.since = now;
                self.sums = Sums::default();
                return self.out(now, still, None);
            }
            if now - self.since > self.req.press_timeout {
                let push = self.push;
                return self.out(
                    now,
                    still,
                    Some(Err(CheckFailure::LevelNotReached { index, push })),
                );
            }
            let ye_dot =
                -(self.req.press_gain * e).clamp(-self.req.press_speed, self.req.press_speed);
            // At the floor: a soft grasp has given all the push its height
            // allows; enough levels held already make a fit.
            if ye_dot < 0.0 && i.surface.planar(grasp).1 <= i.floor {
                if self.plateaus.len() >= MIN_LEVELS {
                    return self.release(i, q0, now);
                }
                let push = self.push;
                return self.out(
                    now,
                    still,
                    Some(Err(CheckFailure::LevelNotReached { index, push })),
                );
            }
            // The grasp held along t and k (the anchor follows along n), the hand still.
            self.anchor += (grasp - self.anchor).dot(&n) * n;
            let mut tw = self.servo(&i.ee, grasp, &q0);
            tw.linear = tw.linear - tw.linear.dot(&n) * n + ye_dot * n;
            return self.out(now, tw, None);
        }
        if now - self.since < self.req.settle_time {
            return self.out(now, still, None);
        }
        let Some(fs) = self.free else {
            return self.out(now, still, None);
        };
        let w = contact_wrench(&fs, i);
        let m = fs.geom.planar_at(&w, &i.ee, &i.surface, grasp);
        let j = fs.geom.wrench_rows(&i.ee, &i.surface, grasp);
        let s = &mut self.sums;
        let first = *s.first.get_or_insert(now);
        s.n += 1.0;
        s.tau += m.tau_e;
        s.fey += m.fey;
        s.ye += m.ye;
        s.theta_e += m.theta_e;
        s.q += crate::measurement::wrench_covariance(&j, &fs.sigma);
        let g = (i.ee * i.geom.sensor_in_ee).rotation.inverse() * i.geom.gravity;
        self.common =
            crate::measurement::wrench_covariance(&j, &fs.fit.compensation_covariance(&g));
        if now - first < self.req.dwell_time {
            return self.out(now, still, None);
        }
        let s = self.sums;
        self.plateaus.push(Plateau {
            tau_e: s.tau / s.n,
            f_ey: s.fey / s.n,
            y_e: s.ye / s.n,
            theta_e: s.theta_e / s.n,
            cov: s.q / (s.n * s.n),
        });
        if index + 1 < of {
            self.phase = Phase::Excite {
                index: index + 1,
                of,
                holding: false,
            };
            self.since = now;
            return self.out(now, still, None);
        }
        self.release(i, q0, now)
    }

    /// The plateaus are in: the fits, then (when they pass) up and off the
    /// surface, so that the goals to come approach a fresh contact.
    fn release(
        &mut self,
        i: &CalibrationInput,
        q0: UnitQuaternion<f64>,
        now: f64,
    ) -> CalibrationStep {
        match self.finish(i, q0, now) {
            Ok(r) => {
                self.pending = Some(r);
                self.phase = Phase::Release;
                self.since = now;
                self.out(now, Twist::default(), None)
            }
            Err(e) => self.out(now, Twist::default(), Some(Err(e))),
        }
    }

    /// The gravity fit and its checks.
    fn free_space(&self, i: &CalibrationInput) -> Result<FreeSpace, CheckFailure> {
        let fit = gravity::fit_gravity(&self.means, self.req.min_spread)
            .map_err(CheckFailure::Gravity)?;
        if fit.force_fit > NOT_FREE {
            return Err(CheckFailure::NotFree(fit.force_fit));
        }
        if fit.mass < -3.0 * fit.mass_std {
            return Err(CheckFailure::NegativeMass(fit.mass));
        }
        let (mut noise, sigma) = self
            .noise
            .ok_or(CheckFailure::Noise(crate::noise::NoiseError::NoPeriod))?;
        // sign * raw = sign * b + weight: the bias in the reading's own sign.
        let sign = i.geom.sign;
        noise.bias = Wrench::new(sign * fit.bias_force, sign * fit.bias_torque);
        let geom = *i.geom;
        Ok(FreeSpace {
            fit,
            noise,
            sigma,
            geom,
        })
    }

    /// The grasp fits, the lever check and the result.
    fn finish(
        &self,
        i: &CalibrationInput,
        q0: UnitQuaternion<f64>,
        now: f64,
    ) -> Result<CalibrationResult, CheckFailure> {
        let fs = self
            .free
            .ok_or(CheckFailure::Grasp(grasp::GraspError::TooFew(0)))?;
        // The form chosen, the lever's error fitted when it explains the
        // plateaus better than the configured lever (design §11, "Lever").
        let wf = self.req.working_force;
        let spring = grasp::fit_grasp(&self.plateaus, &self.common, wf, true)
            .map_err(CheckFailure::Grasp)?;
        let with = match spring.delta {
            Some(_) => Some(spring),
            None => grasp::fit_form(
                &self.plateaus,
                &self.common,
                wf,
                true,
                Some((spring.stiffening, true)),
            )
            .ok(),
        };
        // The best form of the other family (with the lever's error if the
        // chosen has none, and the other way): a stiffening spring and a lever
        // error bend the plateaus alike. Fitting as well and disagreeing on
        // theta_0, the plateaus cannot tell them apart.
        let other = if spring.delta.is_some() {
            grasp::fit_grasp(&self.plateaus, &self.common, wf, false).ok()
        } else {
            [false, true]
                .iter()
                .filter_map(|&c| {
                    grasp::fit_form(&self.plateaus, &self.common, wf, true, Some((c, true))).ok()
                })
                .min_by(|a, b| a.score.total_cmp(&b.score))
        };
        if let Some(o) = other {
            let apart = (o.theta_0 - spring.theta_0).abs();
            let sd = (o.theta_0_std.powi(2) + spring.theta_0_std.powi(2)).sqrt();
            if o.score - spring.score < grasp::EXTRA_PARAMETER && apart > 3.0 * sd {
                return Err(CheckFailure::Ambiguous {
                    theta_0: spring.theta_0,
                    other: o.theta_0,
                });
            }
        }
        let a_ee = i.geom.angle_axis.unit();
        let cos = (q0 * a_ee).dot(&i.surface.t);
        let lever = with
            .and_then(|g| g.delta.map(|d| (g, d)))
            .map(|(g, (delta, sd))| {
                let significant = spring.delta.is_some()
                    && delta.abs() > self.req.lever_sigmas * sd
                    && cos.abs() > 0.1;
                // dx_measured = dx_true + eps cos(theta_e) for a sensor eps along the
                // angle axis further than told (design §11, "Lever").
                let corrected = significant
                    .then(|| i.geom.sensor_in_ee.translation.vector + (delta / cos) * a_ee);
                LeverCheck {
                    delta: Estimate::new(delta, sd, Frame::Grasp),
                    length: g.length,
                    corrected_translation: corrected,
                }
            });
        let fit = &fs.fit;
        let com = fit.com_identified().then(|| {
            std::array::from_fn(|k| {
                Estimate::new(fit.com[k], fit.com_cov[(k, k)].sqrt(), Frame::Sensor)
            })
        });
        // The fit's bias; replaced by the one measured at the end (final_bias).
        let b = [fit.bias_force, fit.bias_torque];
        let bias = std::array::from_fn(|k| {
            Estimate::new(
                i.geom.sign * b[k / 3][k % 3],
                fit.bias_std[k],
                Frame::Sensor,
            )
        });
        Ok(CalibrationResult {
            tool_mass: Estimate::new(fit.mass, fit.mass_std, Frame::None),
            tool_com: com,
            bias,
            noise: fs.noise,
            free_space_residual: fit.max_torque_residual,
            free_space_pivot_bound: fit.max_torque_residual / i.ks_prior.max(1e-9),
            theta_0: Estimate::new(spring.theta_0, spring.theta_0_std, Frame::Grasp),
            ks_secant: Estimate::new(spring.secant, spring.secant_std, Frame::Grasp),
            ks_tangent: Estimate::new(spring.tangent, spring.tangent_std, Frame::Grasp),
            stiffening: spring.stiffening,
            working_deflection: spring.working_deflection,
            working_point: spring.working_point,
            lever,
            duration: now - self.start.unwrap_or(now),
        })
    }
}
