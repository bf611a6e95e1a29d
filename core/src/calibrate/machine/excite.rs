//! The excitation (docs/design.md §11): pressing to each force level and
//! holding it, a plateau averaged at each; then the fits and the release.

use super::{CalibrationInput, CalibrationStep, FreeSpace, MIN_LEVELS, Sums, contact_wrench};
use crate::calibrate::grasp::Plateau;
use crate::calibrate::{CheckFailure, Phase};
use crate::types::Twist;
use nalgebra::{UnitQuaternion, Vector3};

impl super::Calibration {
    /// [`Phase::Excite`], one sample: the contact must hold; pressing to
    /// level `index` of `of`, or (`holding`) its plateau.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn excite(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
        q0: UnitQuaternion<f64>,
        index: usize,
        of: usize,
        holding: bool,
    ) -> CalibrationStep {
        if self.push < 0.5 * self.req.contact_force {
            return self.out(now, Twist::default(), Some(Err(CheckFailure::ContactLost)));
        }
        if holding {
            self.hold(i, now, grasp, q0, index, of)
        } else {
            self.press(i, now, grasp, q0, index, of)
        }
    }

    /// Towards level `index` along `n` at a speed proportional to the push's
    /// error; holding once within tolerance, the release at the floor when
    /// enough levels are held, a failure at the floor or the timeout otherwise.
    fn press(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
        q0: UnitQuaternion<f64>,
        index: usize,
        of: usize,
    ) -> CalibrationStep {
        let still = Twist::default();
        let level = self.req.force_levels[index];
        let n = i.surface.n;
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
        let ye_dot = -(self.req.press_gain * e).clamp(-self.req.press_speed, self.req.press_speed);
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
        self.out(now, tw, None)
    }

    /// Level `index` held still: after the settling time, its plateau
    /// averaged for the dwell time, then the next level or the release.
    fn hold(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: &Vector3<f64>,
        q0: UnitQuaternion<f64>,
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
        self.release(i, q0, now)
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
}
