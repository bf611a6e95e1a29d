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
