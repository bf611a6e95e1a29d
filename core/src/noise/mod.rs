//! The sensor's noise, measured while taring (docs/design.md §4, "Measured
//! noise"): the bias, the 6x6 covariance of one sample in the sensor frame,
//! and each channel's integrated autocorrelation time, from the samples of
//! one tare held in free space.
//!
//! Outliers (a knock on the table, a dropped bit) are samples whose
//! Mahalanobis distance from a first estimate exceeds [`OUTLIER_D2`]; they
//! are left out of the mean and covariance and count as the mean in the
//! autocorrelation, so the time series keeps its spacing.
//!
//! A firmware low-pass makes successive samples correlated. The integrated
//! autocorrelation time `tau_int = 1 + 2 sum_k rho_k` (in samples) says how
//! many samples are worth one independent one; it is summed up to the
//! smallest lag `M >= 5 tau_int(M)` (Sokal's automatic window, A. Sokal,
//! "Monte Carlo methods in statistical mechanics", 1997, §3), which keeps its
//! bias below `exp(-5)` for an exponential correlation.

pub mod drift;

use crate::params::{ParamType, ParamValue};
use crate::types::Wrench;
pub use drift::{Drift, TareMark};
use nalgebra::{Matrix6, Vector3, Vector6};

/// Squared Mahalanobis distance beyond which a tare sample is an outlier:
/// chi-square with 6 degrees of freedom at 1 - 1e-6 (white gaussian noise
/// loses one sample in a million).
pub const OUTLIER_D2: f64 = 40.0;
/// Longest lag of the autocorrelation, as a time [s]: five correlation
/// times of the slowest firmware filter supported (10 Hz, `tau_int` 32 ms)
/// fit in it.
pub const MAX_LAG_TIME: f64 = 0.2;
/// Sokal's window factor.
const WINDOW_FACTOR: f64 = 5.0;
/// Fewest samples a measurement is made from.
pub const MIN_SAMPLES: usize = 20;

/// What a tare measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredNoise {
    /// The mean reading: the bias the tare removes (sensor frame).
    pub bias: Wrench,
    /// Covariance of one sample, row-major over `[fx, fy, fz, tx, ty, tz]`.
    pub covariance: Matrix6<f64>,
    /// Integrated autocorrelation time of each channel [s] (one sample
    /// period for white noise).
    pub correlation_time: [f64; 6],
    /// The mean sample period [s].
    pub period: f64,
    pub samples: usize,
    pub rejected: usize,
    /// The bias's move since the previous tare, when the two compare
    /// ([`drift::between`]; the engine fills it).
    pub drift: Option<Drift>,
}

impl MeasuredNoise {
    /// The parameters that keep it: `sensor.noise_covariance` and
    /// `sensor.noise_correlation_time`, and `sensor.bias_drift` when a
    /// drift was learnt against the previous tare.
    pub fn parameters(&self) -> Vec<(&'static str, ParamValue)> {
        let mut p = vec![
            ("sensor.noise_covariance", self.covariance.to_value()),
            (
                "sensor.noise_correlation_time",
                self.correlation_time.to_value(),
            ),
        ];
        if let Some(set) = self.drift.and_then(|d| d.set) {
            p.push(("sensor.bias_drift", set.to_value()));
        }
        p
    }

    /// Independent samples each channel's noise is worth, per sample.
    pub fn inflation(&self) -> [f64; 6] {
        inflation(&self.correlation_time, self.period)
    }

    /// The covariance of the bias, the samples' mean: the long-run
    /// covariance of one sample over their number.
    pub fn bias_covariance(&self) -> Matrix6<f64> {
        long_run(&self.covariance, &self.correlation_time, self.period) / self.samples.max(1) as f64
    }

    /// The independent samples behind the bias on its most correlated
    /// channel: the tare's span over that channel's correlation time.
    pub fn independent_samples(&self) -> f64 {
        let worth = self.inflation().into_iter().fold(1.0, f64::max);
        self.samples as f64 / worth
    }

    /// The tare length that leaves `independent` samples on every channel at
    /// this noise's rate and correlation (docs/design.md §4, "Measured
    /// noise"): the bias is their mean, so its error falls as one over the
    /// square root of their number.
    pub fn length_for(&self, independent: f64) -> f64 {
        let worth = self.inflation().into_iter().fold(1.0, f64::max);
        independent * worth * self.period
    }
}

/// `max(1, tau / T_s)` per channel: how many samples count as one.
pub fn inflation(correlation_time: &[f64; 6], period: f64) -> [f64; 6] {
    correlation_time.map(|t| {
        if period > 0.0 {
            (t / period).max(1.0)
        } else {
            1.0
        }
    })
}

/// The covariance of one sample as the filter must take it, each sample
/// counted as independent: `D Sigma D` with `D = diag(sqrt(inflation))`
/// (the long-run covariance for a common correlation shape per channel).
pub fn long_run(
    covariance: &Matrix6<f64>,
    correlation_time: &[f64; 6],
    period: f64,
) -> Matrix6<f64> {
    let d = Vector6::from(inflation(correlation_time, period).map(f64::sqrt));
    let m = Matrix6::from_diagonal(&d) * covariance * Matrix6::from_diagonal(&d);
    0.5 * (m + m.transpose())
}

pub(crate) fn vec6(w: &Wrench) -> Vector6<f64> {
    Vector6::new(
        w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
    )
}

fn wrench(v: &Vector6<f64>) -> Wrench {
    Wrench {
        force: Vector3::new(v[0], v[1], v[2]),
        torque: Vector3::new(v[3], v[4], v[5]),
    }
}

/// Why a tare measured no noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseError {
    /// Fewer than [`MIN_SAMPLES`] samples.
    TooFewSamples(usize),
    /// The stamps do not advance.
    NoPeriod,
}

impl std::fmt::Display for NoiseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NoiseError::TooFewSamples(n) => write!(
                f,
                "{n} usable samples, at least {MIN_SAMPLES} needed: lengthen sensor.tare_time"
            ),
            NoiseError::NoPeriod => write!(f, "the wrench stamps do not advance"),
        }
    }
}

/// The samples of one tare and their statistics. Allocates once, at
/// [`NoiseMeter::start`].
#[derive(Debug, Clone, Default)]
pub struct NoiseMeter {
    samples: Vec<Vector6<f64>>,
    first: Option<f64>,
    last: f64,
    length: f64,
}

impl NoiseMeter {
    /// A tare of `length` seconds at about `period` per sample.
    pub fn start(length: f64, period: f64) -> NoiseMeter {
        let expected = (length / period.max(1e-6)).ceil().min(1e6) as usize + 1;
        NoiseMeter {
            samples: Vec::with_capacity(expected),
            first: None,
            last: 0.0,
            length,
        }
    }

    /// The length it measures over [s].
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Measure on to `length` seconds from the first stamp (the one
    /// reallocation of a tare that found its noise slow or coloured).
    pub fn extend(&mut self, length: f64) {
        if length > self.length {
            let more = ((length - self.length) * self.samples.len() as f64 / self.length.max(1e-9))
                .ceil()
                .min(1e7) as usize;
            self.samples.reserve_exact(more + 1);
            self.length = length;
        }
    }

    /// Add one compensated sample (sensor frame) at `stamp`; `true` once the
    /// tare's length is covered.
    pub fn add(&mut self, stamp: f64, w: &Wrench) -> bool {
        let first = *self.first.get_or_insert(stamp);
        self.last = stamp;
        self.samples.push(vec6(w));
        stamp - first >= self.length
    }

    /// The statistics of the samples taken.
    pub fn finish(&self) -> Result<MeasuredNoise, NoiseError> {
        let n = self.samples.len();
        if n < MIN_SAMPLES {
            return Err(NoiseError::TooFewSamples(n));
        }
        let span = self.last - self.first.unwrap_or(self.last);
        if span <= 0.0 || span.is_nan() {
            return Err(NoiseError::NoPeriod);
        }
        let period = span / (n - 1) as f64;
        let all = vec![true; n];
        let (mean0, cov0) = mean_cov(&self.samples, &all);
        let keep = inliers(&self.samples, &mean0, &cov0);
        // Fewer than 15 % of the samples can be outliers (their squared
        // distances sum to at most 6 (n - 1)), so enough are left.
        let used = keep.iter().filter(|k| **k).count();
        let (mean, mut covariance) = mean_cov(&self.samples, &keep);
        // A channel that never moved (a quantised, noise-free one) still
        // gets a positive variance, far below any sensor's.
        for i in 0..6 {
            covariance[(i, i)] = covariance[(i, i)].max(1e-12);
        }
        let max_lag = ((MAX_LAG_TIME / period) as usize).clamp(1, n / 4);
        let correlation_time = std::array::from_fn(|c| {
            let x: Vec<f64> = self
                .samples
                .iter()
                .zip(&keep)
                .map(|(s, k)| if *k { s[c] - mean[c] } else { 0.0 })
                .collect();
            integrated_autocorrelation(&x, max_lag) * period
        });
        Ok(MeasuredNoise {
            bias: wrench(&mean),
            covariance,
            correlation_time,
            period,
            samples: n,
            rejected: n - used,
            drift: None,
        })
    }
}

/// Mean and (unbiased) covariance of the kept samples.
fn mean_cov(xs: &[Vector6<f64>], keep: &[bool]) -> (Vector6<f64>, Matrix6<f64>) {
    let kept = || xs.iter().zip(keep).filter(|(_, k)| **k).map(|(x, _)| x);
    let n = kept().count().max(1) as f64;
    let mean = kept().sum::<Vector6<f64>>() / n;
    let cov = kept()
        .map(|x| (x - mean) * (x - mean).transpose())
        .sum::<Matrix6<f64>>()
        / (n - 1.0).max(1.0);
    (mean, cov)
}

/// Samples within [`OUTLIER_D2`] of the mean; all of them when the
/// covariance is singular (a quantised, noise-free channel).
fn inliers(xs: &[Vector6<f64>], mean: &Vector6<f64>, cov: &Matrix6<f64>) -> Vec<bool> {
    let floor = Matrix6::identity() * 1e-18;
    match (cov + floor).cholesky() {
        Some(chol) => xs
            .iter()
            .map(|x| {
                let d = x - mean;
                d.dot(&chol.solve(&d)) <= OUTLIER_D2
            })
            .collect(),
        None => vec![true; xs.len()],
    }
}

/// `tau_int` in samples of the zero-mean series `x`, with Sokal's window,
/// lags up to `max_lag`; at least 1 (a negative sum is noise, not
/// anti-correlation worth more than independent samples).
pub fn integrated_autocorrelation(x: &[f64], max_lag: usize) -> f64 {
    let n = x.len();
    let c0 = x.iter().map(|v| v * v).sum::<f64>() / n as f64;
    if c0 <= 0.0 || c0.is_nan() {
        return 1.0;
    }
    let mut tau = 1.0;
    for k in 1..=max_lag.min(n.saturating_sub(1)) {
        let ck = x[k..].iter().zip(x).map(|(a, b)| a * b).sum::<f64>() / n as f64;
        tau += 2.0 * ck / c0;
        if k as f64 >= WINDOW_FACTOR * tau {
            break;
        }
    }
    tau.max(1.0)
}

#[cfg(test)]
mod tests;
