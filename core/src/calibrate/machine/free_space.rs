//! The free space (docs/design.md §11): the noise, then still averages at
//! four orientations; back to the start; the gravity fit and its checks.

use super::{CalibrationInput, CalibrationStep, FreeSpace, NOT_FREE, at_orientation};
use crate::calibrate::gravity::{self, StaticMean};
use crate::calibrate::{CheckFailure, Phase};
use crate::noise::{self, NoiseMeter};
use crate::types::{Twist, Wrench};
use nalgebra::{Matrix6, Unit, UnitQuaternion, Vector3};

impl super::Calibration {
    /// The free-space orientations: the start; turned about the tool's
    /// angle axis, about `k` the way that lifts the tip, and about the axis
    /// the other way (the order of the shortest path).
    pub(super) fn orientations(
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

    /// [`Phase::FreeSpace`]: turn to the orientation `index` of `of`, settle,
    /// average (the first also measures the noise).
    pub(super) fn free_space_phase(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: Vector3<f64>,
        index: usize,
        of: usize,
        holding: bool,
    ) -> CalibrationStep {
        let still = Twist::default();
        let target = self.targets[index];
        if !holding {
            let tw = self.servo(&i.ee, &grasp, &target);
            if at_orientation(&target, &i.ee) {
                let holding = Phase::FreeSpace {
                    index,
                    of,
                    holding: true,
                };
                self.start_hold(holding, now);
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
        self.still_average(i, now, index, of)
    }

    /// Still at the orientation `index` of `of`: the sample into its average
    /// (and the noise's, at the first); at the average's end, its mean, then
    /// the next orientation or [`Phase::Return`].
    fn still_average(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        index: usize,
        of: usize,
    ) -> CalibrationStep {
        let still = Twist::default();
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
                    let sigma = noise::long_run(&n.covariance, &n.correlation_time, n.period);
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

    /// [`Phase::Return`]: back to the start orientation, then the gravity fit.
    pub(super) fn return_phase(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        grasp: Vector3<f64>,
        q0: UnitQuaternion<f64>,
    ) -> CalibrationStep {
        let still = Twist::default();
        let tw = self.servo(&i.ee, &grasp, &q0);
        if !at_orientation(&q0, &i.ee) {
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
}
