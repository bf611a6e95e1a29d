//! The guarded approach (docs/design.md §11): down along `-n` until the push
//! has stood for a moment, or the descent's limit or the floor is reached.

use super::{CONTACT_DWELL, CalibrationInput, CalibrationStep};
use crate::calibrate::{CheckFailure, Phase};
use crate::types::Twist;
use nalgebra::{UnitQuaternion, Vector3};

impl super::Calibration {
    /// [`Phase::Approach`], one sample.
    pub(super) fn approach_phase(
        &mut self,
        i: &CalibrationInput,
        now: f64,
        dt: f64,
        grasp: Vector3<f64>,
        q0: UnitQuaternion<f64>,
    ) -> CalibrationStep {
        let still = Twist::default();
        let (_, ye) = i.surface.planar(&grasp);
        if self.push > self.req.contact_force {
            let since = *self.contact_since.get_or_insert(now);
            if now - since >= CONTACT_DWELL {
                self.schedule = self.schedule(i, q0);
                let of = self.schedule.len();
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
}
