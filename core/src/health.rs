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

/// Time constant of the low-pass on `f_ey` the force check compares with [s].
const FORCE_FILTER_TIME: f64 = 0.05;
/// Below this deflection [rad] its sign is not judged (noise).
const DEFLECTION_SIGN_FLOOR: f64 = 0.02;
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
pub fn check_first_contact(
    m: &Planar,
    theta_0: f64,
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
    let against = deflection.abs() > DEFLECTION_SIGN_FLOOR && deflection * m.tau_e < 0.0;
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
    /// The mean NIS over `health.nis_window` updates above its bound.
    Nis { mean: f64, bound: f64 },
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
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Nis { mean, bound } => write!(
                f,
                "estimator inconsistent: mean NIS {mean:.2} over health.nis_window above its bound {bound:.2}"
            ),
            Problem::ThetaPinned(t) => {
                write!(f, "estimator: theta_c pinned at its bound {t:.3} rad")
            }
            Problem::KsPinned(k) => write!(
                f,
                "estimator: Ks pinned at {k:.4} N m/rad (estimator.ks_min / ks_max)"
            ),
            Problem::Force { f_c, f_ey, bound } => write!(
                f,
                "estimator: f_c {f_c:.3} N is {:.3} N from the measured f_e {f_ey:.3} N (bound {bound:.3} N): check the tare and sensor.rotation_rpy",
                (f_c - f_ey).abs()
            ),
            Problem::Height { y_e, predicted } => write!(
                f,
                "estimator: grasp height {y_e:.4} m, the estimate says {predicted:.4} m (health.height_tolerance): check end_effector.angle_axis, sensor.* and the tare"
            ),
            Problem::Skipping(n) => write!(
                f,
                "estimator: {n} updates skipped in a row after a re-initialisation (|dx| near zero or no contact)"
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
    /// Updates skipped in a row since the last re-initialisation, once it
    /// reached `health.max_skips` again.
    pub skipping: Option<u64>,
}

/// The running checks and how long each problem has stood.
#[derive(Debug, Clone)]
pub struct Monitor {
    /// The last `nis_window` NIS values (a ring; allocated when configured).
    nis: Vec<f64>,
    next: usize,
    filled: bool,
    sum: f64,
    f_ey: LowPass,
    /// When each flag's problem began (index: bit position).
    since: [Option<f64>; 6],
    flags: Flags,
}

impl Monitor {
    pub fn new(cfg: &HealthConfig) -> Monitor {
        Monitor {
            nis: vec![0.0; cfg.nis_window],
            next: 0,
            filled: false,
            sum: 0.0,
            f_ey: LowPass::new(FORCE_FILTER_TIME),
            since: [None; 6],
            flags: Flags::default(),
        }
    }

    /// New settings: the window is re-made if its length changed.
    pub fn set_config(&mut self, cfg: &HealthConfig) {
        if cfg.nis_window != self.nis.len() {
            *self = Monitor::new(cfg);
        }
    }

    /// Forget everything (a new contact, a new goal).
    pub fn reset(&mut self) {
        self.next = 0;
        self.filled = false;
        self.sum = 0.0;
        self.f_ey = LowPass::new(FORCE_FILTER_TIME);
        self.since = [None; 6];
        self.flags = Flags::default();
    }

    /// Forget only how long problems have stood: a new goal gets
    /// `persist_time` before a standing problem aborts it.
    pub fn restart_timers(&mut self) {
        self.since = [None; 6];
    }

    pub fn flags(&self) -> Flags {
        self.flags
    }

    /// The one-sided bound of the mean of `n` NIS values of an `dim`-row
    /// measurement: `chi2(n dim) / n` at 99.9 % (Wilson–Hilferty).
    pub fn nis_bound(n: usize, dim: usize) -> f64 {
        let k = (n * dim) as f64;
        let a = 2.0 / (9.0 * k);
        k * (1.0 - a + NIS_Z * a.sqrt()).powi(3) / n as f64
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
        let mut found: [Option<Problem>; 6] = [None; 6];
        let mut note = |p: Problem| found[p.flag().trailing_zeros() as usize] = Some(p);

        if let Some(nis) = o.nis.filter(|_| !self.nis.is_empty()) {
            self.sum += nis - self.nis[self.next];
            self.nis[self.next] = nis;
            self.next = (self.next + 1) % self.nis.len();
            self.filled |= self.next == 0;
        }
        if self.filled {
            let n = self.nis.len();
            let dim = if est.use_height { 4 } else { 3 };
            let (mean, bound) = (self.sum / n as f64, Self::nis_bound(n, dim));
            if mean > bound {
                note(Problem::Nis { mean, bound });
            }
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

        let mut flags = 0;
        let mut standing = None;
        for (i, p) in found.iter().enumerate() {
            match p {
                Some(p) => {
                    flags |= 1 << i;
                    let since = *self.since[i].get_or_insert(o.now);
                    // Skipping is persistent by construction (max_skips twice).
                    let lasted = o.now - since >= cfg.persist_time;
                    if standing.is_none() && (lasted || matches!(p, Problem::Skipping(_))) {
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
mod tests {
    use super::*;

    fn cfg() -> HealthConfig {
        HealthConfig::default()
    }

    /// The mock's nominal first contact: grasp 0.0324 m up, the contact
    /// 0.1216 m behind it, tool at 0.749 rad, pushing 1.06 N.
    fn contact() -> Planar {
        Planar {
            xe: 0.3144,
            ye: 0.0324,
            theta_e: 0.749,
            fey: -1.0613,
            fex: 0.0,
            tau_e: -0.1291,
        }
    }

    #[test]
    fn a_plausible_first_contact_passes() {
        assert_eq!(check_first_contact(&contact(), 0.0, &cfg()), Ok(()));
    }

    #[test]
    fn each_implausible_first_contact_is_named() {
        let c = cfg();
        let m = Planar {
            fey: 0.5,
            ..contact()
        };
        assert_eq!(
            check_first_contact(&m, 0.0, &c),
            Err(GeometryProblem::ForceSign(0.5))
        );
        let m = Planar {
            ye: -0.001,
            ..contact()
        };
        assert_eq!(
            check_first_contact(&m, 0.0, &c),
            Err(GeometryProblem::BelowSurface(-0.001))
        );
        // The torque's sign flipped: the contact would be ahead of the grasp point.
        let m = Planar {
            tau_e: 0.1291,
            ..contact()
        };
        assert!(matches!(
            check_first_contact(&m, 0.0, &c),
            Err(GeometryProblem::Lever(l)) if l < 0.0
        ));
        // Too long a lever.
        let m = Planar {
            tau_e: -1.0613 * 0.6,
            ..contact()
        };
        assert!(matches!(
            check_first_contact(&m, 0.0, &c),
            Err(GeometryProblem::Lever(_))
        ));
        // The tool angle off by pi (the wrong angle axis).
        let m = Planar {
            theta_e: 0.749 - std::f64::consts::PI,
            ..contact()
        };
        assert!(matches!(
            check_first_contact(&m, 0.0, &c),
            Err(GeometryProblem::Deflection { deflection, .. }) if deflection.abs() > 2.0
        ));
        // A deflection within the bound but against the torque: the object
        // angle (0.26 rad) above the tool's while the surface pushes it down.
        let m = Planar {
            theta_e: 0.1,
            ..contact()
        };
        assert!(matches!(
            check_first_contact(&m, 0.0, &c),
            Err(GeometryProblem::Deflection { deflection, .. }) if deflection > 0.0
        ));
    }

    #[test]
    fn the_bounds_are_the_configured_ones() {
        let m = contact();
        let lever = m.tau_e / m.fey;
        let reach = lever.hypot(m.ye);
        let deflection = angle_diff(m.ye.atan2(lever), m.theta_e);
        let just = |max_lever: f64, max_deflection: f64| HealthConfig {
            max_lever,
            max_deflection,
            ..cfg()
        };
        assert_eq!(check_first_contact(&m, 0.0, &just(reach, 3.0)), Ok(()));
        assert!(check_first_contact(&m, 0.0, &just(reach * 0.999, 3.0)).is_err());
        assert_eq!(
            check_first_contact(&m, 0.0, &just(1.0, deflection.abs())),
            Ok(())
        );
        assert!(check_first_contact(&m, 0.0, &just(1.0, deflection.abs() * 0.999)).is_err());
        // theta_0 moves the tool's rest angle: the same deflection, measured from it.
        assert!(check_first_contact(&m, 0.3, &just(1.0, deflection.abs() * 0.999)).is_ok());
    }

    #[test]
    fn the_nis_bound_is_the_chi_square_quantile() {
        // chi2(3) 99.9 % = 16.27; chi2(300)/100 99.9 % = 3.8076 (tables).
        assert!((Monitor::nis_bound(1, 3) - 16.27).abs() < 0.3);
        assert!((Monitor::nis_bound(100, 3) - 3.8076).abs() < 0.01);
        assert!(Monitor::nis_bound(500, 4) > 4.0 && Monitor::nis_bound(500, 4) < 4.5);
    }

    fn state(x_c: f64, theta_c: f64, f_c: f64, k_s: f64) -> State {
        State::new(x_c, theta_c, f_c, k_s)
    }

    #[test]
    fn a_consistent_estimate_raises_nothing() {
        let est = EstimatorConfig::default();
        let c = cfg();
        let mut mon = Monitor::new(&c);
        let m = contact();
        // theta_c so that dx tan(theta_c) is the measured height.
        let dx = 0.1216;
        let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
        let p = Matrix4::identity() * 1e-4;
        for k in 0..2000 {
            let o = Observation {
                now: k as f64 * 1e-3,
                x: &x,
                p: &p,
                m: &m,
                nis: Some(2.0),
                skipping: None,
            };
            assert_eq!(mon.observe(&o, &est, &c), None, "sample {k}");
            assert!(mon.flags().is_empty());
        }
    }

    #[test]
    fn each_problem_is_flagged_at_once_and_stands_after_persist_time() {
        let est = EstimatorConfig {
            adapt_stiffness: true,
            ..EstimatorConfig::default()
        };
        let c = cfg();
        let m = contact();
        let dx = 0.1216;
        let good = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
        let p = Matrix4::identity() * 1e-4;
        let cases: [(State, u8); 4] = [
            (state(good[0], THETA_LIMIT, m.fey, 0.2), Flags::THETA_PINNED),
            (state(good[0], good[1], m.fey, est.ks_max), Flags::KS_PINNED),
            (state(good[0], good[1], m.fey - 1.5, 0.2), Flags::FORCE),
            (state(good[0], good[1] + 0.5, m.fey, 0.2), Flags::HEIGHT),
        ];
        for (x, bit) in cases {
            let mut mon = Monitor::new(&c);
            let at = |now: f64| Observation {
                now,
                x: &x,
                p: &p,
                m: &m,
                nis: None,
                skipping: None,
            };
            assert_eq!(mon.observe(&at(0.0), &est, &c), None, "bit {bit}");
            assert!(mon.flags().contains(bit), "bit {bit}: {:?}", mon.flags());
            assert_eq!(
                mon.observe(&at(c.persist_time * 0.99), &est, &c),
                None,
                "bit {bit}"
            );
            let p = mon.observe(&at(c.persist_time), &est, &c);
            assert!(p.is_some_and(|p| p.flag() == bit), "bit {bit}: {p:?}");
            // Gone for one sample: the time starts again.
            mon.observe(
                &Observation {
                    x: &good,
                    ..at(c.persist_time + 0.001)
                },
                &est,
                &c,
            );
            assert!(mon.flags().is_empty(), "bit {bit}");
            assert_eq!(mon.observe(&at(c.persist_time + 0.002), &est, &c), None);
        }
    }

    #[test]
    fn the_force_bound_widens_with_the_force_variance() {
        let est = EstimatorConfig::default();
        let c = cfg();
        let m = contact();
        let dx = 0.1216;
        let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey - 1.5, 0.2);
        let p = Matrix4::identity() * 1e-4;
        // 1.5 N off: beyond 1 N + 5 sqrt(1e-4); within 1 N + 5 sqrt(0.04).
        let mut mon = Monitor::new(&c);
        let o = Observation {
            now: 0.0,
            x: &x,
            p: &p,
            m: &m,
            nis: None,
            skipping: None,
        };
        mon.observe(&o, &est, &c);
        assert!(mon.flags().contains(Flags::FORCE));
        let mut wide = p;
        wide[(FC, FC)] = 0.04;
        let mut mon = Monitor::new(&c);
        mon.observe(&Observation { p: &wide, ..o }, &est, &c);
        assert!(!mon.flags().contains(Flags::FORCE));
    }

    #[test]
    fn a_window_of_high_nis_is_flagged_once_full() {
        let est = EstimatorConfig::default();
        let c = HealthConfig {
            nis_window: 10,
            ..cfg()
        };
        let m = contact();
        let dx = 0.1216;
        let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
        let p = Matrix4::identity() * 1e-4;
        let mut mon = Monitor::new(&c);
        let bound = Monitor::nis_bound(10, 3);
        for k in 0..10 {
            let o = Observation {
                now: k as f64 * 1e-3,
                x: &x,
                p: &p,
                m: &m,
                nis: Some(bound * 1.01),
                skipping: None,
            };
            mon.observe(&o, &est, &c);
            assert_eq!(mon.flags().contains(Flags::NIS), k == 9, "sample {k}");
        }
        // Low values push the mean back under the bound.
        for k in 10..20 {
            let o = Observation {
                now: k as f64 * 1e-3,
                x: &x,
                p: &p,
                m: &m,
                nis: Some(0.0),
                skipping: None,
            };
            mon.observe(&o, &est, &c);
        }
        assert!(!mon.flags().contains(Flags::NIS));
    }

    #[test]
    fn skipping_stands_at_once() {
        let est = EstimatorConfig::default();
        let c = cfg();
        let m = contact();
        let dx = 0.1216;
        let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
        let p = Matrix4::identity() * 1e-4;
        let mut mon = Monitor::new(&c);
        let o = Observation {
            now: 0.0,
            x: &x,
            p: &p,
            m: &m,
            nis: None,
            skipping: Some(400),
        };
        assert_eq!(mon.observe(&o, &est, &c), Some(Problem::Skipping(400)));
        assert_eq!(
            mon.flags().names().collect::<Vec<_>>(),
            vec!["updates skipped"]
        );
    }
}
