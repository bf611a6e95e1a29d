//! The checks on the measured force that need no estimate (docs/design.md
//! §4, "Health"): the reading in free air at the start of an approach (an
//! untared bias), and the direction of a contact-sized force (an untold
//! sensor rotation). Both end the goal; neither depends on the noise being
//! right.

use crate::filter::LowPass;
use crate::params::HealthConfig;
use std::fmt;

/// Time constant of the low-pass on the force's components for the
/// direction check [s]: a tenth of the noise of one 1 kHz sample.
pub const DIRECTION_FILTER_TIME: f64 = 0.05;

/// Why the measured force contradicts the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForceProblem {
    /// At the start of an approach, in free air, the mean planar force
    /// `|(f_ex, f_ey)|` [N] over `health.free_space_time` was above `bound`.
    FreeSpace { force: f64, bound: f64 },
    /// A force above `health.direction_force` `angle`
    /// [rad] from the surface normal, beyond `health.max_force_angle`, for
    /// `health.persist_time`.
    Direction { angle: f64, force: f64 },
}

impl fmt::Display for ForceProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ForceProblem::FreeSpace { force, bound } => write!(
                f,
                "free space: the sensor reads {force:.3} N before any contact (bound {bound:.3} N, health.free_space_force and the measured noise): an untared bias or the tool's weight; tare again (~/tare) clear of the surface, or set sensor.tool_mass"
            ),
            ForceProblem::Direction { angle, force } => write!(
                f,
                "contact force {force:.2} N points {angle:.2} rad from the surface normal (health.max_force_angle): check sensor.rotation_rpy, sensor.sign and surface.normal_axis"
            ),
        }
    }
}

/// The mean planar force over the first `health.free_space_time` of an
/// approach.
#[derive(Debug, Clone, Copy, Default)]
pub struct FreeSpace {
    sum: [f64; 2],
    n: usize,
    start: Option<f64>,
    done: bool,
}

impl FreeSpace {
    /// One sample `(f_ex, f_ey)` at `now`, with `var` the variance of one
    /// sample of `f_ey` (colour included): a problem once the window is
    /// over. A mean push `-f_ey` of `contact` or more is a contact (the
    /// approach's own threshold), not judged here.
    pub fn add(
        &mut self,
        now: f64,
        (fex, fey): (f64, f64),
        var: f64,
        contact: f64,
        cfg: &HealthConfig,
    ) -> Option<ForceProblem> {
        if self.done {
            return None;
        }
        let start = *self.start.get_or_insert(now);
        self.sum[0] += fex;
        self.sum[1] += fey;
        self.n += 1;
        if now - start < cfg.free_space_time {
            return None;
        }
        self.done = true;
        let n = self.n as f64;
        let (fex, fey) = (self.sum[0] / n, self.sum[1] / n);
        let force = fex.hypot(fey);
        // Five standard deviations of the mean's norm (two channels).
        let bound = cfg.free_space_force.max(5.0 * (2.0 * var / n).sqrt());
        (force > bound && -fey < contact).then_some(ForceProblem::FreeSpace { force, bound })
    }
}

/// The angle between the contact force `F_env` and the surface's push
/// along `n`: `f_ey = -F·n` (negative when pushing, §2), `total = |F|`.
pub fn force_angle(fey: f64, total: f64) -> f64 {
    (total * total - fey * fey).max(0.0).sqrt().atan2(-fey)
}

/// The force's components, low-passed, and since when a force above
/// `health.direction_force` has pointed away from the normal.
#[derive(Debug, Clone, Copy, Default)]
pub struct Direction {
    since: Option<f64>,
    f: [LowPass; 3],
}

impl Direction {
    /// One sample of the force `(f_ex, f_ey, f_ek)` (`f_ek` out of the
    /// plane) and the force above which its direction counts; the problem
    /// once it has stood `health.persist_time`.
    pub fn check(
        &mut self,
        now: f64,
        force: [f64; 3],
        threshold: f64,
        cfg: &HealthConfig,
    ) -> Option<ForceProblem> {
        let [fex, fey, fek] = std::array::from_fn(|i| {
            self.f[i].tau = DIRECTION_FILTER_TIME;
            self.f[i].update(now, force[i])
        });
        let total = (fex * fex + fey * fey + fek * fek).sqrt();
        let angle = force_angle(fey, total);
        if total <= threshold || angle <= cfg.max_force_angle {
            self.since = None;
            return None;
        }
        let since = *self.since.get_or_insert(now);
        (now - since >= cfg.persist_time).then_some(ForceProblem::Direction {
            angle,
            force: total,
        })
    }

    pub fn reset(&mut self) {
        *self = Direction::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mean_force_in_free_air_beyond_its_bound_is_a_bias() {
        let cfg = HealthConfig::default();
        let run = |f: (f64, f64), var: f64| {
            let mut fs = FreeSpace::default();
            (0..200).find_map(|k| fs.add(k as f64 * 1e-3, f, var, 1.0, &cfg))
        };
        // 0.5 N across the tool: caught once the window (0.1 s) is over.
        let p = run((0.3, -0.4), 0.0169);
        let Some(ForceProblem::FreeSpace { force, bound }) = p else {
            panic!("not caught: {p:?}");
        };
        assert!(
            (force - 0.5).abs() < 1e-9 && bound == 0.2,
            "{force} {bound}"
        );
        // The bound is the parameter, or five standard deviations of the mean.
        assert_eq!(run((0.0, -0.199), 0.0169), None);
        let noisy = run((0.0, -0.4), 0.5);
        assert_eq!(
            noisy, None,
            "a noise of 0.7 N per sample: 0.4 N is within 5 sigma"
        );
        // Judged once.
        let mut fs = FreeSpace::default();
        let n = (0..=100)
            .filter_map(|k| fs.add(k as f64 * 1e-3, (1.0, 0.0), 0.01, 1.0, &cfg))
            .count();
        assert_eq!(n, 1);
        assert_eq!(fs.add(1.0, (1.0, 0.0), 0.01, 1.0, &cfg), None);
        // A push of the approach's contact force is a contact, not a bias.
        assert_eq!(run((0.0, -1.0), 0.0169), None);
        assert!(run((0.0, -0.99), 0.0169).is_some());
    }

    #[test]
    fn a_contact_force_off_the_normal_for_persist_time_is_a_rotation() {
        let cfg = HealthConfig::default();
        // Pushing (f_ey < 0) along n is 0; pulling is pi.
        assert!(force_angle(-1.0, 1.0).abs() < 1e-12);
        assert!((force_angle(1.0, 1.0) - std::f64::consts::PI).abs() < 1e-12);
        assert!((force_angle(-1.0, 2.0f64.sqrt()) - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // A constant force through the low-pass, 1 ms apart, from `t0` for `s` seconds.
        let hold = |d: &mut Direction, t0: f64, s: f64, f: [f64; 3]| {
            (0..=(s * 1e3).round() as usize)
                .filter_map(|k| d.check(t0 + k as f64 * 1e-3, f, 1.0, &cfg))
                .next()
        };
        let mut d = Direction::default();
        // 2 N, half of it along the normal (the rest out of the plane): 1.05 rad off.
        let off = [0.0, -1.0, 3.0f64.sqrt()];
        let p = hold(&mut d, 0.0, cfg.persist_time + 0.01, off);
        assert!(
            matches!(p, Some(ForceProblem::Direction { force, angle }) if (force - 2.0).abs() < 1e-9 && (angle - 1.047).abs() < 1e-3),
            "{p:?}"
        );
        // Not before persist_time.
        let mut d = Direction::default();
        assert_eq!(hold(&mut d, 0.0, cfg.persist_time - 0.01, off), None);
        // Along the normal, or below the threshold: nothing, and the timer restarts.
        let mut d = Direction::default();
        assert_eq!(hold(&mut d, 0.0, 1.0, [0.0, -2.0, 0.0]), None);
        assert_eq!(hold(&mut d, 2.0, 1.0, [0.0, -0.5, 0.8]), None);
        // Friction within 0.3 |f|: 0.29 rad, well inside the bound.
        assert_eq!(hold(&mut d, 4.0, 1.0, [0.3, -1.0, 0.0]), None);
        // The direction of a filtered force: one sample off is nothing.
        let mut d = Direction::default();
        assert_eq!(hold(&mut d, 0.0, 0.5, [0.0, -2.0, 0.0]), None);
        assert_eq!(d.check(0.501, [0.0, 0.0, 50.0], 1.0, &cfg), None);
        assert_eq!(hold(&mut d, 0.502, 1.0, [0.0, -2.0, 0.0]), None);
    }

    #[test]
    fn each_problem_says_what_it_measured_and_what_to_check() {
        let fs = ForceProblem::FreeSpace {
            force: 0.5,
            bound: 0.2,
        }
        .to_string();
        assert!(
            fs.starts_with(
                "free space: the sensor reads 0.500 N before any contact (bound 0.200 N"
            ),
            "{fs}"
        );
        assert!(fs.contains("tare again (~/tare)"), "{fs}");
        let d = ForceProblem::Direction {
            angle: 1.047,
            force: 2.0,
        }
        .to_string();
        assert!(
            d.starts_with("contact force 2.00 N points 1.05 rad from the surface normal"),
            "{d}"
        );
        assert!(d.contains("sensor.rotation_rpy"), "{d}");
    }

    /// `cfg` with a window and a persistence of 1/8 s, for stamps 1/128 s
    /// apart from 1 s: every time below is exact.
    fn dyadic() -> HealthConfig {
        HealthConfig {
            free_space_time: 0.125,
            persist_time: 0.125,
            ..HealthConfig::default()
        }
    }

    fn stamp(k: usize) -> f64 {
        1.0 + k as f64 / 128.0
    }

    #[test]
    fn the_free_space_window_ends_at_its_length_and_averages_every_sample() {
        let cfg = dyadic();
        let mut fs = FreeSpace::default();
        // f_ex = k / 16 over k = 0..=16: a mean of 0.5 N, judged at k = 16.
        let judged: Vec<(usize, ForceProblem)> = (0..40)
            .filter_map(|k| {
                fs.add(stamp(k), (k as f64 / 16.0, 0.0), 0.0, 1.0, &cfg)
                    .map(|p| (k, p))
            })
            .collect();
        assert_eq!(
            judged,
            [(
                16,
                ForceProblem::FreeSpace {
                    force: 0.5,
                    bound: 0.2
                }
            )]
        );
    }

    #[test]
    fn the_free_space_bound_is_five_sigmas_of_the_mean_when_above_the_parameter() {
        let cfg = dyadic();
        let mut fs = FreeSpace::default();
        // 17 samples of variance 0.1 on each channel.
        let p = (0..40).find_map(|k| fs.add(stamp(k), (0.0, -0.9), 0.1, 1.0, &cfg));
        let Some(ForceProblem::FreeSpace { force, bound }) = p else {
            panic!("not caught: {p:?}");
        };
        let expect = 5.0 * (2.0 * 0.1 / 17.0_f64).sqrt();
        assert!((bound - expect).abs() < 1e-12, "{bound} vs {expect}");
        assert!((force - 0.9).abs() < 1e-12, "{force}");
        // A mean force exactly at the bound is within it.
        let cfg = HealthConfig {
            free_space_force: 0.25,
            ..dyadic()
        };
        let mut fs = FreeSpace::default();
        assert_eq!(
            (0..40).find_map(|k| fs.add(stamp(k), (0.0, -0.25), 0.0, 1.0, &cfg)),
            None
        );
    }

    #[test]
    fn the_force_angle_takes_the_push_and_the_rest_of_the_force() {
        // 3 N along the normal of 5 N: the rest is 4 N.
        assert!((force_angle(-3.0, 5.0) - 4.0f64.atan2(3.0)).abs() < 1e-15);
        assert!((force_angle(3.0, 5.0) - 4.0f64.atan2(-3.0)).abs() < 1e-15);
        assert!((force_angle(0.5, 0.5) - std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn the_direction_check_persists_from_its_first_sample_off_the_normal() {
        let cfg = dyadic();
        let hold = |d: &mut Direction, k0: usize, k1: usize, f: [f64; 3], threshold: f64| {
            (k0..k1).find_map(|k| d.check(stamp(k), f, threshold, &cfg).map(|p| (k, p)))
        };
        // 2 N in the plane, 1 N of it along the normal: 1.05 rad off, judged
        // exactly persist_time after the first sample.
        let off = [3.0f64.sqrt(), -1.0, 0.0];
        let mut d = Direction::default();
        let p = hold(&mut d, 0, 40, off, 1.0);
        assert!(
            matches!(p, Some((16, ForceProblem::Direction { force, angle }))
                if (force - 2.0).abs() < 1e-9 && (angle - std::f64::consts::FRAC_PI_3).abs() < 1e-9),
            "{p:?}"
        );
        // A reset forgets when it began: another persist_time from the next sample.
        let mut d = Direction::default();
        assert_eq!(hold(&mut d, 0, 10, off, 1.0), None);
        d.reset();
        let p = hold(&mut d, 10, 40, off, 1.0);
        assert!(matches!(p, Some((26, _))), "{p:?}");
        // Exactly the threshold, or exactly the angle bound: within them.
        let bound = [0.0, -3.0, 4.0];
        let mut d = Direction::default();
        assert_eq!(hold(&mut d, 0, 40, bound, 5.0), None);
        assert!(hold(&mut d, 40, 80, bound, 4.99).is_some());
        let at = HealthConfig {
            max_force_angle: force_angle(-3.0, 5.0),
            ..dyadic()
        };
        let mut d = Direction::default();
        assert_eq!(
            (0..40).find_map(|k| d.check(stamp(k), bound, 1.0, &at)),
            None
        );
    }
}
