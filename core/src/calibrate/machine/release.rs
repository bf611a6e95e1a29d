//! The release (docs/design.md §11): up and off the surface with a
//! clearance, then the bias measured again, and the end.

use super::{CalibrationInput, CalibrationStep, RELEASE_CLEARANCE, Sums};
use crate::calibrate::{Estimate, Frame};
use crate::types::Twist;
use nalgebra::{UnitQuaternion, Vector3};

impl super::Calibration {
    /// [`Phase::Release`](crate::calibrate::Phase::Release), one sample.
    pub(super) fn release_phase(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        t0: f64,
        grasp: Vector3<f64>,
        q0: UnitQuaternion<f64>,
    ) -> CalibrationStep {
        let still = Twist::default();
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
        // The hand kept as the last level held it.
        let q = self.schedule.last().map_or(q0, |l| l.target);
        let n = i.surface.n;
        self.anchor += (grasp - self.anchor).dot(&n) * n;
        let mut tw = self.servo(&i.ee, &grasp, &q);
        tw.linear = tw.linear - tw.linear.dot(&n) * n + self.req.press_speed * n;
        self.out(now, tw, None)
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
}
