//! Small signal filters: a first-order low-pass for decisions that sensor
//! noise must not flip (approach, contact loss, the surface pose), and the
//! running mean of a tare.

use crate::types::Wrench;

/// Running mean of raw sensor readings, for a tare (bias) taken out of contact.
#[derive(Debug, Clone, Default)]
pub struct Tare {
    sum: Wrench,
    count: usize,
    target: usize,
}

impl Tare {
    pub fn start(samples: usize) -> Tare {
        Tare {
            sum: Wrench::default(),
            count: 0,
            target: samples.max(1),
        }
    }

    /// Add one sample (raw minus tool gravity); the bias once enough are in.
    pub fn add(&mut self, w: &Wrench) -> Option<Wrench> {
        self.sum = self.sum + *w;
        self.count += 1;
        (self.count >= self.target).then(|| (1.0 / self.count as f64) * self.sum)
    }
}

/// First-order low-pass on irregularly spaced samples, `y += (dt / tau) (x - y)`
/// (the step clipped at 1), for decisions that sensor noise must not flip.
#[derive(Debug, Clone, Copy, Default)]
pub struct LowPass {
    pub tau: f64,
    last: Option<(f64, f64)>,
}

impl LowPass {
    pub fn new(tau: f64) -> LowPass {
        LowPass { tau, last: None }
    }

    pub fn update(&mut self, now: f64, x: f64) -> f64 {
        let y = match self.last {
            Some((t, y)) if now > t && self.tau > 0.0 => {
                y + ((now - t) / self.tau).min(1.0) * (x - y)
            }
            Some((t, y)) if now <= t => y,
            _ => x,
        };
        self.last = Some((now, y));
        y
    }

    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn w(f: f64, t: f64) -> Wrench {
        Wrench::new(Vector3::new(f, 2.0 * f, 0.0), Vector3::new(0.0, 0.0, t))
    }

    #[test]
    fn a_tare_is_the_mean_of_its_samples_once_all_are_in() {
        let mut t = Tare::start(3);
        assert_eq!(t.add(&w(1.0, 0.5)), None);
        assert_eq!(t.add(&w(2.0, 1.0)), None);
        // (1 + 2 + 6) / 3 = 3, (0.5 + 1 + 3) / 3 = 1.5
        assert_eq!(t.add(&w(6.0, 3.0)), Some(w(3.0, 1.5)));
        // Zero samples asked for: one is taken.
        let mut t = Tare::start(0);
        assert_eq!(t.add(&w(2.0, 1.0)), Some(w(2.0, 1.0)));
    }

    #[test]
    fn the_low_pass_moves_by_dt_over_tau_clipped_at_the_whole_way() {
        let mut f = LowPass::new(0.25);
        // The first sample is taken as it is.
        assert_eq!(f.update(1.0, 2.0), 2.0);
        // A quarter of tau: a quarter of the way, 2 + (6 - 2) / 4.
        assert_eq!(f.update(1.0625, 6.0), 3.0);
        // The same stamp again, or an older one: held.
        assert_eq!(f.update(1.0625, 100.0), 3.0);
        // Held whatever the input: a zero step does not weigh it by 0 (0 inf is NaN).
        assert_eq!(f.update(1.0625, f64::INFINITY), 3.0);
        assert_eq!(f.update(1.0, 100.0), 3.0);
        // More than tau later: the whole way.
        assert_eq!(f.update(2.0, 5.0), 5.0);
        // Forgotten: the next sample is taken as it is.
        f.reset();
        assert_eq!(f.update(0.5, -1.0), -1.0);
    }

    #[test]
    fn without_a_time_constant_the_low_pass_is_its_input() {
        let mut f = LowPass::new(0.0);
        assert_eq!(f.update(0.0, 1.0), 1.0);
        // Exactly the input, not y + (x - y) (which rounds to 0 here).
        assert_eq!(f.update(0.001, 1e-17), 1e-17);
    }
}
