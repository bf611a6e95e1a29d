//! The excitation (docs/design.md §11): pressing to each force level and
//! holding it, a plateau averaged at each, the levels rising at the start
//! orientation, then falling with the hand turned about `k` (the turn made
//! in contact, on the way to the first of them); then the fits and the
//! release.

use super::{
    CalibrationInput, CalibrationStep, FreeSpace, Level, MIN_LEVELS, at_orientation, contact_wrench,
};
use crate::calibrate::grasp::Plateau;
use crate::calibrate::{CheckFailure, Phase};
use crate::types::Twist;
use nalgebra::{Unit, UnitQuaternion, Vector3};

impl super::Calibration {
    /// The levels: `force_levels` rising at `q0`, then (with a
    /// `contact_turn`) falling with the hand turned about `k` the way that
    /// lowers the tip. That turn raises the push at a height, so the turned
    /// set holds each push higher, away from the floor; and its deflection
    /// differs from the first set's at a height by the turn: the spring is
    /// seen apart from the geometry (design §11, "Lever").
    pub(super) fn schedule(&self, i: &CalibrationInput, q0: UnitQuaternion<f64>) -> Vec<Level> {
        let levels = &self.req.force_levels;
        let mut v: Vec<Level> = levels
            .iter()
            .map(|&force| Level {
                force,
                target: q0,
                set: 0,
            })
            .collect();
        if self.req.contact_turn > 0.0 {
            let a = q0 * i.geom.angle_axis.unit();
            let theta_e = i.surface.angle_of(&a);
            // As the free space's turn that lifts the tip, the other way.
            let lowers = if theta_e.cos() >= 0.0 {
                theta_e.signum()
            } else {
                -theta_e.signum()
            };
            let k = Unit::new_normalize(i.surface.k);
            let target = UnitQuaternion::from_axis_angle(&k, lowers * self.req.contact_turn) * q0;
            v.extend(levels.iter().rev().map(|&force| Level {
                force,
                target,
                set: 1,
            }));
        }
        v
    }

    /// The next level after `index` when the floor stops the pressing to
    /// it: the next set's first, or a lower push in the same set.
    fn after_floor(&self, index: usize) -> Option<usize> {
        let here = self.schedule[index];
        (index + 1..self.schedule.len()).find(|&j| {
            let l = self.schedule[j];
            l.set != here.set || l.force < here.force
        })
    }

    /// [`Phase::Excite`], one sample: the contact must hold; pressing to
    /// level `index` of `of`, or (`holding`) its plateau.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn excite(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
        index: usize,
        of: usize,
        holding: bool,
    ) -> CalibrationStep {
        if self.push < 0.5 * self.req.contact_force {
            return self.out(now, Twist::default(), Some(Err(CheckFailure::ContactLost)));
        }
        if holding {
            self.hold(i, now, grasp, index, of)
        } else {
            self.press(i, now, grasp, index, of)
        }
    }

    /// Towards level `index` along `n` at a speed proportional to the push's
    /// error, the hand turning to the level's orientation; holding once both
    /// are within tolerance; at the floor, [`Self::at_floor`]; a failure at
    /// the timeout.
    fn press(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
        index: usize,
        of: usize,
    ) -> CalibrationStep {
        let still = Twist::default();
        let Level { force, target, .. } = self.schedule[index];
        let n = i.surface.n;
        let e = force - self.push;
        if e.abs() < self.req.force_tolerance && at_orientation(&target, &i.ee) {
            let holding = Phase::Excite {
                index,
                of,
                holding: true,
            };
            self.start_hold(holding, now);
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
        let ye_dot = -(self.req.press_gain * e).clamp(-self.req.press_speed, self.req.press_speed);
        // At the floor: a soft grasp has given all the push its height
        // allows; enough levels held already make a fit.
        if ye_dot < 0.0 && i.surface.planar(grasp).1 <= i.floor {
            return self.at_floor(i, now, index, of);
        }
        // The grasp held along t and k (the anchor follows along n), the
        // hand at the level's orientation.
        self.anchor += (grasp - self.anchor).dot(&n) * n;
        let mut tw = self.servo(&i.ee, grasp, &target);
        tw.linear = tw.linear - tw.linear.dot(&n) * n + ye_dot * n;
        self.out(now, tw, None)
    }

    /// The floor stops the pressing to level `index`: a soft grasp has given
    /// all the push its height allows. The next level it allows, else the
    /// release when enough levels are held (they make a fit), else a failure.
    fn at_floor(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        index: usize,
        of: usize,
    ) -> CalibrationStep {
        let still = Twist::default();
        if let Some(next) = self.after_floor(index) {
            self.phase = Phase::Excite {
                index: next,
                of,
                holding: false,
            };
            self.since = now;
            return self.out(now, still, None);
        }
        if self.plateaus.len() >= MIN_LEVELS {
            return self.release(i, now);
        }
        let push = self.push;
        self.out(
            now,
            still,
            Some(Err(CheckFailure::LevelNotReached { index, push })),
        )
    }

    /// Level `index` held still: after the settling time, its plateau
    /// averaged for the dwell time, then the next level or the release.
    fn hold(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
        index: usize,
        of: usize,
    ) -> CalibrationStep {
        let still = Twist::default();
        if now - self.since < self.req.settle_time {
            return self.out(now, still, None);
        }
        let Some(fs) = self.free else {
            return self.out(now, still, None);
        };
        let first = self.accumulate(&fs, i, now, grasp);
        if now - first < self.req.dwell_time {
            return self.out(now, still, None);
        }
        let s = self.sums;
        let held = (now - first).max(i.period);
        self.plateaus.push(Plateau {
            tau_e: s.tau / s.n,
            f_ey: s.fey / s.n,
            y_e: s.ye / s.n,
            theta_e: s.theta_e / s.n,
            cov: s.q / (s.n * s.n),
            var_ye: i.tag_noise[0] / held,
            var_theta_e: i.tag_noise[1] / held,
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
        self.release(i, now)
    }

    /// One sample into the plateau's sums: the contact's `(tau_e, f_ey)` and
    /// its covariance `J Sigma J^T`, `y_e`, `theta_e`; and the covariance
    /// the plateaus share, the compensation's. Returns the first sample's time.
    fn accumulate(
        &mut self,
        fs: &FreeSpace,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
    ) -> f64 {
        let w = contact_wrench(fs, i);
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
        first
    }

    /// The plateaus are in: the fits, then (when they pass) up and off the
    /// surface, so that the goals to come approach a fresh contact.
    fn release(&mut self, i: &CalibrationInput, now: f64) -> CalibrationStep {
        match self.finish(i, now) {
            Ok(r) => {
                self.pending = Some(r);
                self.phase = Phase::Release;
                self.since = now;
                self.out(now, Twist::default(), None)
            }
            Err(e) => self.out(now, Twist::default(), Some(Err(e))),
        }
    }
}

#[cfg(test)]
mod tests;
