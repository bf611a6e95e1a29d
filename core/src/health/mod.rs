//! Estimator health (docs/design.md §4, "Health"): the check at first
//! contact that the configured geometry can produce the wrench felt, and the
//! checks on every sample that say when the estimate cannot be trusted. The
//! engine acts on them: a failed first-contact check ends the goal, a problem
//! that lasts `health.persist_time` is a fault.
//!
//! The bounds are plausibility bounds, for gross errors (a tool axis off by
//! pi, an untold sensor roll, an untared bias, a filter stuck on skipped
//! updates), not a test of the filter's tuning.

use crate::ekf::THETA_LIMIT;
use crate::filter::LowPass;
use crate::measurement::{Planar, angle_diff};
use crate::model::{FCY as FC, KS, State, THETA, XC};
use crate::params::{EstimatorConfig, HealthConfig};
use nalgebra::Matrix4;
use std::fmt;

pub mod force;
pub use force::{Direction, ForceProblem, FreeSpace};

/// Time constant of the low-pass on `f_ey` and `f_ex` the force checks use [s].
const FORCE_FILTER_TIME: f64 = 0.05;
/// Below this deflection [rad] its sign is not judged (noise).
const DEFLECTION_SIGN_FLOOR: f64 = 0.02;
/// How many kinds of [`Problem`] there are (bits of [`Flags`]).
const PROBLEMS: usize = 7;
/// The standard normal quantile of the NIS window's one-sided bound (99.9 %).
const NIS_Z: f64 = 3.090;

/// Why the configured geometry cannot produce the wrench felt at first
/// contact (the mean of the samples the filter is initialised from).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeometryProblem {
    /// `f_ey >= 0`: the surface does not push on the object.
    ForceSign(f64),
    /// The grasp point is not above the surface [m].
    BelowSurface(f64),
    /// The lever `tau_e / f_ey` [m] puts the contact behind the grasp point,
    /// or farther from it than `health.max_lever`.
    Lever(f64),
    /// The object angle the contact implies, `atan2(y_e, lever)`, and the
    /// tool's `theta_e - theta_0` are further apart than
    /// `health.max_deflection`, or the spring would twist against the torque.
    Deflection { theta_c: f64, deflection: f64 },
}

impl fmt::Display for GeometryProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GeometryProblem::ForceSign(fey) => write!(
                f,
                "first contact: the surface does not push on the object (f_e {fey:.3} N, must be negative): check sensor.rotation_rpy, the tare (~/tare) and surface.normal_axis"
            ),
            GeometryProblem::BelowSurface(ye) => write!(
                f,
                "first contact: the grasp point is {ye:.4} m from the surface, not above it: check the surface pose, surface.normal_axis and end_effector.grasp_offset"
            ),
            GeometryProblem::Lever(l) => write!(
                f,
                "first contact: the lever tau_e/f_e = {l:.4} m puts the contact behind the grasp point or beyond health.max_lever: check end_effector.angle_axis, sensor.translation, sensor.rotation_rpy and the tare"
            ),
            GeometryProblem::Deflection {
                theta_c,
                deflection,
            } => write!(
                f,
                "first contact: the object angle {theta_c:.3} rad the contact implies is {deflection:.3} rad from the tool's (beyond health.max_deflection, or against the torque): check end_effector.angle_axis, estimator.theta_0 and sensor.rotation_rpy"
            ),
        }
    }
}

/// First contact (docs/design.md §4, "Health"): with the contact on the
/// surface (`y_c = 0`) the mean measurement `m` fixes where it is: at the
/// lever `dx = tau_e / f_ey` behind the grasp point, the object at
/// `theta_c = atan2(y_e, dx)`; the grasp spring then turns it by
/// `theta_c - (theta_e - theta_0)`, the sign of `tau_e` (`tau_e = Ks (theta_c - theta_e + theta_0)`, `Ks > 0`).
///
/// `tau_sd` is the standard deviation of the mean `tau_e` (its noise over
/// the samples averaged, colour included): the sign of a deflection is
/// judged only beyond four of its standard deviations, so that a sensor's
/// coloured noise cannot fake a spring twisted against the torque.
pub fn check_first_contact(
    m: &Planar,
    theta_0: f64,
    tau_sd: f64,
    cfg: &HealthConfig,
) -> Result<(), GeometryProblem> {
    if m.fey >= 0.0 {
        return Err(GeometryProblem::ForceSign(m.fey));
    }
    if m.ye <= 0.0 {
        return Err(GeometryProblem::BelowSurface(m.ye));
    }
    let lever = m.tau_e / m.fey;
    if lever <= 0.0 || lever.hypot(m.ye) > cfg.max_lever {
        return Err(GeometryProblem::Lever(lever));
    }
    let theta_c = m.ye.atan2(lever);
    let deflection = angle_diff(theta_c, m.theta_e - theta_0);
    // d theta_c / d lever = -y_e / (lever^2 + y_e^2), d lever = d tau_e / f_ey.
    let theta_sd = m.ye / (lever * lever + m.ye * m.ye) * tau_sd / m.fey.abs();
    let floor = DEFLECTION_SIGN_FLOOR.max(4.0 * theta_sd);
    let against = deflection.abs() > floor && deflection * m.tau_e < 0.0;
    if deflection.abs() > cfg.max_deflection || against {
        return Err(GeometryProblem::Deflection {
            theta_c,
            deflection,
        });
    }
    Ok(())
}

/// A problem of the running estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Problem {
    /// The running mean NIS (`health.nis_window_time`) above its bound;
    /// `scale` the measurement noise's `[wrench, geometry]` adaptive scales.
    /// A warning while the adaptation has room; a fault with it `saturated`
    /// at `estimator.noise_scale_max`.
    Nis {
        mean: f64,
        bound: f64,
        scale: [f64; 2],
        saturated: bool,
    },
    /// `theta_c` held at its clamp [rad].
    ThetaPinned(f64),
    /// `Ks` held at `estimator.ks_min` or `ks_max` while adapting [N m/rad].
    KsPinned(f64),
    /// `|f_c - f_ey|` (f_ey low-passed) above `bound` [N].
    Force { f_c: f64, f_ey: f64, bound: f64 },
    /// The measured grasp height and `dx tan(theta_c)` differ by more than
    /// `health.height_tolerance` [m].
    Height { y_e: f64, predicted: f64 },
    /// `health.max_skips` updates skipped in a row again right after a
    /// re-initialisation.
    Skipping(u64),
    /// The tangential force `|f_ex|` (low-passed) above `bound` =
    /// `health.max_friction |f_ey| + health.tangential_margin` [N]: the model
    /// has no tangential contact force, so this is friction beyond what it
    /// tolerates or a force bias (an untared sensor).
    Tangential { f_ex: f64, bound: f64 },
}

impl Problem {
    fn flag(&self) -> u8 {
        match self {
            Problem::Nis { .. } => Flags::NIS,
            Problem::ThetaPinned(_) => Flags::THETA_PINNED,
            Problem::KsPinned(_) => Flags::KS_PINNED,
            Problem::Force { .. } => Flags::FORCE,
            Problem::Height { .. } => Flags::HEIGHT,
            Problem::Skipping(_) => Flags::SKIPPING,
            Problem::Tangential { .. } => Flags::TANGENTIAL,
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Nis {
                mean,
                bound,
                scale,
                saturated,
            } => {
                write!(
                    f,
                    "estimator inconsistent: mean NIS {mean:.2} over health.nis_window_time above its bound {bound:.2}, the noise scaled x{:.1} (wrench) and x{:.1} (poses)",
                    scale[0], scale[1]
                )?;
                if *saturated {
                    write!(
                        f,
                        ", at estimator.noise_scale_max: the measurements contradict the model (check sensor.translation, sensor.rotation_rpy, end_effector.*)"
                    )
                } else {
                    write!(f, ": adapting the measurement noise")
                }
            }
            Problem::ThetaPinned(t) => write!(
                f,
                "estimator: theta_c {t:.3} rad pinned at its bound {THETA_LIMIT} rad (for health.persist_time): check end_effector.angle_axis and surface.normal_axis"
            ),
            Problem::KsPinned(k) => write!(
                f,
                "estimator: Ks {k:.4} N m/rad pinned at a bound (estimator.ks_min / estimator.ks_max, for health.persist_time): the grasp's stiffness is outside them, or the model does not fit"
            ),
            Problem::Force { f_c, f_ey, bound } => write!(
                f,
                "estimator: f_c {f_c:.3} N is {:.3} N from the measured f_e {f_ey:.3} N, beyond its bound {bound:.3} N (health.force_margin + health.force_sigmas sqrt(P[f_c])): check the tare and sensor.rotation_rpy",
                (f_c - f_ey).abs()
            ),
            Problem::Height { y_e, predicted } => write!(
                f,
                "estimator: grasp height {y_e:.4} m, the estimate says {predicted:.4} m: {:.4} m apart, beyond health.height_tolerance: check end_effector.angle_axis, sensor.* and the tare",
                (y_e - predicted).abs()
            ),
            Problem::Skipping(n) => write!(
                f,
                "estimator: {n} updates skipped in a row for health.skip_time right after a re-initialisation (|dx| below estimator.dx_min, or no contact)"
            ),
            Problem::Tangential { f_ex, bound } => write!(
                f,
                "estimator: tangential force f_ex {f_ex:.3} N beyond {bound:.3} N (health.max_friction, health.tangential_margin): friction the model neglects, or a force bias: check the tare and sensor.rotation_rpy"
            ),
        }
    }
}

/// The problems standing at the last sample, one bit each (`~/state`'s `health`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Flags(pub u8);

impl Flags {
    pub const NIS: u8 = 1;
    pub const THETA_PINNED: u8 = 2;
    pub const KS_PINNED: u8 = 4;
    pub const FORCE: u8 = 8;
    pub const HEIGHT: u8 = 16;
    pub const SKIPPING: u8 = 32;
    pub const TANGENTIAL: u8 = 64;

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    pub fn contains(self, bit: u8) -> bool {
        self.0 & bit != 0
    }

    /// The names of the standing problems, for `/diagnostics`.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        [
            (Self::NIS, "NIS"),
            (Self::THETA_PINNED, "theta_c pinned"),
            (Self::KS_PINNED, "Ks pinned"),
            (Self::FORCE, "force mismatch"),
            (Self::HEIGHT, "height mismatch"),
            (Self::SKIPPING, "updates skipped"),
            (Self::TANGENTIAL, "tangential force"),
        ]
        .into_iter()
        .filter(move |(bit, _)| self.contains(*bit))
        .map(|(_, name)| name)
    }
}

/// What the monitor sees of one sample.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    pub now: f64,
    pub x: &'a State,
    pub p: &'a Matrix4<f64>,
    pub m: &'a Planar,
    /// The NIS of an update applied at this sample.
    pub nis: Option<f64>,
    /// Updates skipped in a row since a re-initialisation made for skipping.
    pub skipping: Option<u64>,
    /// Past the warm-up after the last initialisation (`health.nis_warmup_time`).
    pub settled: bool,
    /// The measurement noise's adaptive scales, and whether one is at its ceiling.
    pub scale: [f64; 2],
    pub saturated: bool,
}

/// The running checks and how long each problem has stood.
#[derive(Debug, Clone)]
pub struct Monitor {
    /// The NIS's running mean (time constant `health.nis_window_time`), from
    /// the first applied update after the warm-up, and since when.
    nis_mean: Option<(f64, f64)>,
    last_nis: Option<f64>,
    f_ey: LowPass,
    f_ex: LowPass,
    /// When each flag's problem began (index: bit position).
    since: [Option<f64>; PROBLEMS],
    flags: Flags,
}

impl Monitor {
    pub fn new(_cfg: &HealthConfig) -> Monitor {
        Monitor {
            nis_mean: None,
            last_nis: None,
            f_ey: LowPass::new(FORCE_FILTER_TIME),
            f_ex: LowPass::new(FORCE_FILTER_TIME),
            since: [None; PROBLEMS],
            flags: Flags::default(),
        }
    }

    /// New settings take effect at the next sample.
    pub fn set_config(&mut self, _cfg: &HealthConfig) {}

    /// Forget everything (a new contact, a new goal).
    pub fn reset(&mut self) {
        self.nis_mean = None;
        self.last_nis = None;
        self.f_ey = LowPass::new(FORCE_FILTER_TIME);
        self.f_ex = LowPass::new(FORCE_FILTER_TIME);
        self.since = [None; PROBLEMS];
        self.flags = Flags::default();
    }

    /// Forget the NIS's running mean (a new goal judges its own innovations).
    pub fn reset_nis(&mut self) {
        self.nis_mean = None;
        self.last_nis = None;
    }

    /// Forget only how long problems have stood: a new goal gets
    /// `persist_time` before a standing problem aborts it.
    pub fn restart_timers(&mut self) {
        self.since = [None; PROBLEMS];
    }

    /// Just after the last sample's time seen by the NIS check (for tests
    /// that continue a series).
    #[cfg(test)]
    pub(crate) fn clock(&self) -> f64 {
        self.last_nis.map_or(0.0, |t| t + 1e-3)
    }

    pub fn flags(&self) -> Flags {
        self.flags
    }

    /// The one-sided bound of the mean of `n` NIS values of an `dim`-row
    /// measurement: `chi2(n dim) / n` at 99.9 % (Wilson–Hilferty).
    pub fn nis_bound(n: f64, dim: usize) -> f64 {
        let k = n * dim as f64;
        let a = 2.0 / (9.0 * k);
        k * (1.0 - a + NIS_Z * a.sqrt()).powi(3) / n
    }

    /// The running mean of the NIS of applied updates after the warm-up, and
    /// its bound: a running mean of time constant `tau` over samples `h`
    /// apart has the variance of a mean of `2 tau / h - 1` samples. `None`
    /// until it has run for `tau`.
    fn nis_check(&mut self, o: &Observation, dim: usize, tau: f64) -> Option<(f64, f64)> {
        if tau <= 0.0 || !o.settled {
            self.nis_mean = None;
            return None;
        }
        let nis = o.nis?;
        let h = self.last_nis.map_or(0.0, |t| o.now - t);
        self.last_nis = Some(o.now);
        let (since, mean) = match self.nis_mean {
            None => (o.now, nis),
            Some((since, m)) => (since, m + (h / tau).min(1.0) * (nis - m)),
        };
        self.nis_mean = Some((since, mean));
        if o.now - since < tau || h <= 0.0 {
            return None;
        }
        let n = (2.0 * tau / h - 1.0).max(1.0);
        Some((mean, Self::nis_bound(n, dim)))
    }

    /// One sample of an initialised filter: the problem that has stood for
    /// `health.persist_time`, if any.
    pub fn observe(
        &mut self,
        o: &Observation,
        est: &EstimatorConfig,
        cfg: &HealthConfig,
    ) -> Option<Problem> {
        let x = o.x;
        let mut found: [Option<Problem>; PROBLEMS] = [None; PROBLEMS];
        let mut note = |p: Problem| found[p.flag().trailing_zeros() as usize] = Some(p);

        let dim = if est.use_height { 4 } else { 3 };
        if let Some((mean, bound)) = self.nis_check(o, dim, cfg.nis_window_time)
            && mean > bound
        {
            note(Problem::Nis {
                mean,
                bound,
                scale: o.scale,
                saturated: o.saturated,
            });
        }
        if x[THETA].abs() >= THETA_LIMIT {
            note(Problem::ThetaPinned(x[THETA]));
        }
        if est.adapt_stiffness && (x[KS] <= est.ks_min || x[KS] >= est.ks_max) {
            note(Problem::KsPinned(x[KS]));
        }
        let f_ey = self.f_ey.update(o.now, o.m.fey);
        let bound = cfg.force_margin + cfg.force_sigmas * o.p[(FC, FC)].max(0.0).sqrt();
        if (x[FC] - f_ey).abs() > bound {
            note(Problem::Force {
                f_c: x[FC],
                f_ey,
                bound,
            });
        }
        let predicted = (o.m.xe - x[XC]) * x[THETA].tan();
        if (o.m.ye - predicted).abs() > cfg.height_tolerance {
            note(Problem::Height {
                y_e: o.m.ye,
                predicted,
            });
        }
        if let Some(n) = o.skipping {
            note(Problem::Skipping(n));
        }
        let f_ex = self.f_ex.update(o.now, o.m.fex);
        let bound = cfg.max_friction * f_ey.abs() + cfg.tangential_margin;
        if cfg.max_friction > 0.0 && f_ex.abs() > bound {
            note(Problem::Tangential { f_ex, bound });
        }

        let mut flags = 0;
        let mut standing = None;
        for (i, p) in found.iter().enumerate() {
            match p {
                Some(p) => {
                    flags |= 1 << i;
                    let since = *self.since[i].get_or_insert(o.now);
                    // Skipping is persistent by construction (skip_time twice);
                    // an inconsistency the adaptation still absorbs only warns.
                    let lasted = o.now - since >= cfg.persist_time;
                    let fatal = !matches!(
                        p,
                        Problem::Nis {
                            saturated: false,
                            ..
                        }
                    );
                    if standing.is_none() && fatal && (lasted || matches!(p, Problem::Skipping(_)))
                    {
                        standing = Some(*p);
                    }
                }
                None => self.since[i] = None,
            }
        }
        self.flags = Flags(flags);
        standing
    }
}

#[cfg(test)]
mod tests;
