//! The tare (docs/design.md §4, "Noise"): `~/tare` and `sensor.tare_at_start`
//! start it, the samples of `sensor.tare_time` are averaged (longer, once,
//! when they hold fewer than `sensor.tare_samples` independent ones), and
//! at its end the bias and the measured noise replace the old ones, and the
//! bias's move since the previous tare, beyond both tares' errors, sets its
//! drift (`sensor.bias_drift`).

use super::{Engine, Sample};
use crate::modes::Events;
use crate::noise::{MeasuredNoise, NoiseError, NoiseMeter, TareMark, drift};
use crate::status::TareRefusal;
use crate::types::Wrench;

impl Engine {
    /// `~/tare`: measure the bias and the noise over the next
    /// `sensor.tare_time` seconds. Refused during a goal, before any sample,
    /// and on evidence of contact that an untared sensor cannot fake: the
    /// estimator in contact since a tare, with a contact whose geometry
    /// passed the first-contact check. Never on the size of the reading: a
    /// fresh sensor's offset and the tool's weight are what a tare removes.
    pub fn tare(&mut self) -> Result<(), TareRefusal> {
        if self.sup.goal_active() {
            return Err(TareRefusal::GoalActive);
        }
        if self.prev.is_none() {
            return Err(TareRefusal::NoSample);
        }
        if self.tared && self.est.in_contact() && self.geometry.is_none() {
            return Err(TareRefusal::InContact(self.last_fey));
        }
        let period = self.est.sample_period();
        self.tare = Some(NoiseMeter::start(self.cfg.sensor.tare_time, period));
        Ok(())
    }

    /// How the last tare ended: what it measured, or why it measured nothing.
    pub fn last_tare(&self) -> Option<&Result<MeasuredNoise, NoiseError>> {
        self.last_tare.as_ref()
    }

    /// A tare is being averaged.
    pub fn taring(&self) -> bool {
        self.tare.is_some()
    }

    /// A tare in progress takes the raw sample, less the tool's weight; at
    /// its end the bias and the measured noise replace the old ones (the
    /// noise as parameters, `sensor.noise_covariance` and
    /// `sensor.noise_correlation_time`), and the contact estimate, formed
    /// with the old bias, starts again. A tare that measures nothing
    /// changes nothing.
    pub(super) fn add_to_tare(&mut self, s: &Sample) -> Events {
        let Some(t) = self.tare.as_mut() else {
            return Events::default();
        };
        let g = if self.geom.tool_mass > 0.0 {
            self.geom.gravity_wrench(&s.ee_pose)
        } else {
            Wrench::default()
        };
        if !t.add(s.stamp, &(s.wrench - self.geom.sign * g)) {
            return Events::default();
        }
        let mut result = t.finish();
        if let Ok(n) = &result {
            let sensor = &self.cfg.sensor;
            let wanted = n
                .length_for(sensor.tare_samples)
                .min(sensor.tare_time_max.max(sensor.tare_time));
            // Once only: the tare's length stays predictable.
            if t.length() <= sensor.tare_time && wanted > t.length() {
                t.extend(wanted);
                return Events::default();
            }
        }
        self.tare = None;
        if let Ok(n) = &mut result {
            let mark = self.tare_mark_of(n, s);
            n.drift = self
                .tare_mark
                .and_then(|before| drift::between(&before, &mark, &self.cfg.sensor.bias_drift));
            let mut next = self.cfg.clone();
            let applied = n.parameters().iter().try_for_each(|(k, v)| next.set(k, v));
            if applied.is_ok() {
                self.cfg = next;
                self.bias = n.bias;
                self.tared = true;
                self.tare_mark = Some(mark);
                self.est.tared(&mark.covariance);
                self.est.set_bias_drift(&self.cfg.sensor.bias_drift);
                self.est.reset_noise_scale();
                self.est.reset();
                self.health.reset();
            }
        }
        self.last_tare = Some(result);
        Events {
            tare_done: true,
            ..Events::default()
        }
    }

    /// Where the tare `n`, ended at sample `s`, leaves the bias.
    fn tare_mark_of(&self, n: &MeasuredNoise, s: &Sample) -> TareMark {
        let span = n.samples.saturating_sub(1) as f64 * n.period;
        TareMark {
            time: s.stamp - 0.5 * span,
            bias: n.bias,
            covariance: n.bias_covariance(),
            rotation: s.ee_pose.rotation,
            tool: (self.cfg.sensor.tool_mass, self.cfg.sensor.tool_com),
        }
    }
}
