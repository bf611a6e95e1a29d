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

use crate::params::{ParamType, ParamValue};
use crate::types::Wrench;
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
}

impl MeasuredNoise {
    /// The parameters that keep it: `sensor.noise_covariance` and
    /// `sensor.noise_correlation_time`.
    pub fn parameters(&self) -> [(&'static str, ParamValue); 2] {
        [
            ("sensor.noise_covariance", self.covariance.to_value()),
            (
                "sensor.noise_correlation_time",
                self.correlation_time.to_value(),
            ),
        ]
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

fn vec6(w: &Wrench) -> Vector6<f64> {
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
mod tests {
    use super::*;

    /// xorshift64* with Box-Muller, as the tests' plant.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
        }
    }

    /// `n` samples at 1 kHz of noise `L z` (z white), through an AR(1) of `rho`
    /// (marginal covariance kept), plus `bias`.
    fn tare(n: usize, l: &Matrix6<f64>, rho: f64, bias: &Vector6<f64>, seed: u64) -> NoiseMeter {
        let mut rng = Rng(seed | 1);
        let mut m = NoiseMeter::start(n as f64 * 1e-3, 1e-3);
        let mut state = Vector6::zeros();
        let g = (1.0 - rho * rho).sqrt();
        for i in 0..n {
            let z = Vector6::from_fn(|_, _| rng.normal());
            state = rho * state + g * (l * z);
            m.add(i as f64 * 1e-3, &wrench(&(bias + state)));
        }
        m
    }

    fn correlated() -> Matrix6<f64> {
        // White at a sensor origin 0.1 m from the point the torque is read at:
        // the torque about y carries 0.1 x the force along z.
        let mut l = Matrix6::from_diagonal(&Vector6::new(0.13, 0.13, 0.13, 0.007, 0.007, 0.007));
        l[(4, 2)] = 0.1 * 0.13;
        l
    }

    #[test]
    fn a_known_covariance_and_bias_are_recovered_within_their_tolerance() {
        let l = correlated();
        let truth = l * l.transpose();
        let bias = Vector6::new(3.0, -1.0, 9.0, 0.1, 0.2, -0.3);
        let n = 4000;
        let got = tare(n, &l, 0.0, &bias, 7).finish().unwrap();
        // Each entry's estimate has a standard deviation of
        // sqrt((S_ii S_jj + S_ij^2) / n); 4.5 of them: a false failure in 1e5.
        for i in 0..6 {
            for j in 0..6 {
                let sd =
                    ((truth[(i, i)] * truth[(j, j)] + truth[(i, j)].powi(2)) / n as f64).sqrt();
                assert!(
                    (got.covariance[(i, j)] - truth[(i, j)]).abs() < 4.5 * sd,
                    "({i},{j}): {} vs {}",
                    got.covariance[(i, j)],
                    truth[(i, j)]
                );
            }
            let sd = (truth[(i, i)] / n as f64).sqrt();
            assert!((vec6(&got.bias)[i] - bias[i]).abs() < 4.5 * sd);
        }
        // The cross term is there: correlation 0.88.
        let rho = got.covariance[(2, 4)] / (got.covariance[(2, 2)] * got.covariance[(4, 4)]).sqrt();
        assert!((rho - 0.88).abs() < 0.03, "{rho}");
        // White: one sample is one sample.
        for t in got.correlation_time {
            assert!((t / got.period - 1.0).abs() < 0.3, "{t}");
        }
        assert_eq!((got.samples, got.rejected), (n, 0));
        assert!((got.period - 1e-3).abs() < 1e-12);
    }

    #[test]
    fn coloured_noise_gets_its_integrated_autocorrelation_time() {
        // AR(1) of rho: tau_int = (1 + rho) / (1 - rho) = 19 samples at 0.9.
        let l = correlated();
        let got = tare(20_000, &l, 0.9, &Vector6::zeros(), 3)
            .finish()
            .unwrap();
        for (c, t) in got.correlation_time.iter().enumerate() {
            let samples = t / got.period;
            // Its estimate's relative error is about sqrt(2 (2M + 1) / n) = 0.1.
            assert!((samples / 19.0 - 1.0).abs() < 0.3, "channel {c}: {samples}");
        }
        for (i, f) in got.inflation().iter().enumerate() {
            assert!(*f > 12.0, "{i}: {f}");
        }
        // The per-sample covariance is still the marginal one.
        let truth = l * l.transpose();
        assert!((got.covariance[(0, 0)] / truth[(0, 0)] - 1.0).abs() < 0.25);
    }

    #[test]
    fn a_knock_is_left_out_of_the_statistics() {
        let l = correlated();
        let mut m = tare(2000, &l, 0.0, &Vector6::zeros(), 11);
        // Replace 3 samples by a 20 N knock.
        for i in [100, 900, 1500] {
            m.samples[i][2] += 20.0;
        }
        let got = m.finish().unwrap();
        assert_eq!(got.rejected, 3);
        assert!(got.bias.force.z.abs() < 0.02, "{}", got.bias.force.z);
        assert!((got.covariance[(2, 2)] / 0.0169 - 1.0).abs() < 0.2);
    }

    #[test]
    fn too_few_samples_or_a_frozen_clock_measure_nothing() {
        let mut m = NoiseMeter::start(1.0, 1e-3);
        for i in 0..(MIN_SAMPLES - 1) {
            m.add(i as f64, &Wrench::default());
        }
        assert_eq!(m.finish(), Err(NoiseError::TooFewSamples(MIN_SAMPLES - 1)));
        m.add(0.0, &Wrench::default());
        let mut frozen = NoiseMeter::start(1.0, 1e-3);
        for _ in 0..50 {
            assert!(!frozen.add(5.0, &Wrench::default()) || frozen.length == 0.0);
        }
        assert_eq!(frozen.finish(), Err(NoiseError::NoPeriod));
    }

    #[test]
    fn the_tare_is_done_once_its_length_is_covered() {
        let mut m = NoiseMeter::start(0.01, 1e-3);
        let done: Vec<bool> = (0..12)
            .map(|i| m.add(i as f64 * 1e-3, &Wrench::default()))
            .collect();
        assert_eq!(done.iter().position(|d| *d), Some(10));
    }

    #[test]
    fn the_long_run_covariance_scales_each_channel_by_its_inflation() {
        let l = correlated();
        let s = l * l.transpose();
        let mut tc = [1e-3; 6];
        tc[2] = 4e-3; // four samples count as one on fz
        let lr = long_run(&s, &tc, 1e-3);
        assert!((lr[(2, 2)] - 4.0 * s[(2, 2)]).abs() < 1e-15);
        assert!((lr[(2, 4)] - 2.0 * s[(2, 4)]).abs() < 1e-15);
        assert!((lr[(0, 0)] - s[(0, 0)]).abs() < 1e-18);
        // White (0) counts as one sample.
        assert_eq!(inflation(&[0.0; 6], 1e-3), [1.0; 6]);
    }

    /// A meter fed `samples`, the `i`-th at `t0 + i dt`.
    fn fed(samples: &[Vector6<f64>], t0: f64, dt: f64) -> NoiseMeter {
        let mut m = NoiseMeter::start(samples.len() as f64 * dt, dt);
        for (i, s) in samples.iter().enumerate() {
            m.add(t0 + i as f64 * dt, &wrench(s));
        }
        m
    }

    #[test]
    fn twenty_samples_give_the_exact_unbiased_statistics() {
        // fx a ramp 0..19, fy alternating +-1, the rest still; 1/4 s apart.
        let xs: Vec<Vector6<f64>> = (0..MIN_SAMPLES)
            .map(|i| {
                let alt = if i % 2 == 0 { 1.0 } else { -1.0 };
                Vector6::new(i as f64, alt, 0.0, 0.0, 0.0, 0.0)
            })
            .collect();
        let got = fed(&xs, 2.0, 0.25).finish().unwrap();
        assert_eq!((got.samples, got.rejected), (20, 0));
        assert_eq!(got.period, 0.25);
        assert_eq!(got.bias.force, Vector3::new(9.5, 0.0, 0.0));
        assert_eq!(got.bias.torque, Vector3::zeros());
        // Divided by n - 1: n (n + 1) / 12 for the ramp, n / (n - 1) for +-1,
        // sum (i - 9.5) (+-1) = -10 across.
        assert!((got.covariance[(0, 0)] - 35.0).abs() < 1e-12);
        assert!((got.covariance[(1, 1)] - 20.0 / 19.0).abs() < 1e-12);
        assert!((got.covariance[(0, 1)] + 10.0 / 19.0).abs() < 1e-12);
        assert_eq!(got.covariance[(1, 0)], got.covariance[(0, 1)]);
        // The still channels: the floor.
        assert_eq!(got.covariance[(2, 2)], 1e-12);
        assert_eq!(got.covariance[(2, 3)], 0.0);
        // 0.2 s is less than one period: one lag. The ramp's
        // rho_1 = 28.2625 / 33.25; the alternation's is negative: one sample.
        assert!((got.correlation_time[0] - 2.7 * 0.25).abs() < 1e-12);
        assert_eq!(got.correlation_time[1], 0.25);
        assert_eq!(got.correlation_time[2], 0.25);
    }

    #[test]
    fn the_lags_stop_at_a_quarter_of_the_samples() {
        // 40 samples 1 ms apart, fx a square wave of 20 and 20: rho_k = 1 -
        // 3 k / 40; 0.2 s would be 200 lags, a quarter is 10: tau_int =
        // 1 + 2 sum_{k=1}^{10} rho_k = 12.75 samples.
        let xs: Vec<Vector6<f64>> = (0..40)
            .map(|i| Vector6::new(if i < 20 { 1.0 } else { -1.0 }, 0.0, 0.0, 0.0, 0.0, 0.0))
            .collect();
        let got = fed(&xs, 0.0, 1e-3).finish().unwrap();
        let samples = got.correlation_time[0] / got.period;
        assert!((samples - 12.75).abs() < 1e-9, "{samples}");
        assert_eq!(got.bias.force.x, 0.0);
    }

    #[test]
    fn sokals_window_closes_at_five_times_the_running_tau() {
        // rho_1..rho_5 zero: tau stays 1 and the sum stops at lag 5 = 5 tau,
        // before the correlation at lag 6.
        let x = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        assert_eq!(integrated_autocorrelation(&x, 6), 1.0);
        // rho_1 = 1/3 makes tau 5/3, the window 8.3: lags 8 and 9 (1/3
        // each) are inside it.
        let x = [1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let tau = integrated_autocorrelation(&x, 9);
        assert!((tau - 3.0).abs() < 1e-12, "{tau}");
        // ... and not beyond max_lag.
        let tau = integrated_autocorrelation(&x, 7);
        assert!((tau - 5.0 / 3.0).abs() < 1e-12, "{tau}");
        // A still or empty series: one sample.
        assert_eq!(integrated_autocorrelation(&[0.0; 8], 4), 1.0);
        assert_eq!(integrated_autocorrelation(&[], 4), 1.0);
    }

    #[test]
    fn a_knock_is_found_beside_a_channel_that_never_moves() {
        // The torque about z exactly still (a singular covariance but for the
        // floor), the other channels white.
        let mut l = correlated();
        l[(5, 5)] = 0.0;
        let mut m = tare(2000, &l, 0.0, &Vector6::zeros(), 5);
        m.samples[700][2] += 20.0;
        let got = m.finish().unwrap();
        assert_eq!(got.rejected, 1);
        assert_eq!(got.covariance[(5, 5)], 1e-12);
    }

    #[test]
    fn an_empty_tare_or_a_stamp_that_is_not_a_number_measure_nothing() {
        assert_eq!(
            NoiseMeter::start(1.0, 1e-3).finish(),
            Err(NoiseError::TooFewSamples(0))
        );
        assert_eq!(
            NoiseMeter::default().finish(),
            Err(NoiseError::TooFewSamples(0))
        );
        let mut m = NoiseMeter::start(1.0, 1e-3);
        m.add(f64::NAN, &Wrench::default());
        for i in 1..50 {
            m.add(i as f64 * 1e-3, &Wrench::default());
        }
        assert_eq!(m.finish(), Err(NoiseError::NoPeriod));
    }

    #[test]
    fn the_tare_ends_exactly_at_its_length_from_its_first_stamp() {
        // 1/2 s at 1/8 s from t = 1: done at the fifth sample (exactly 1/2 s).
        let mut m = NoiseMeter::start(0.5, 0.125);
        let done: Vec<bool> = (0..7)
            .map(|k| m.add(1.0 + k as f64 * 0.125, &Wrench::default()))
            .collect();
        assert_eq!(done, [false, false, false, false, true, true, true]);
    }

    #[test]
    fn the_meter_allocates_once_for_the_whole_tare() {
        // 1/2 s at 1/8 s: 5 samples, stamps 0 to 1/2 s.
        let mut m = NoiseMeter::start(0.5, 0.125);
        let capacity = m.samples.capacity();
        assert!(capacity >= 5, "{capacity}");
        for k in 0..5 {
            m.add(k as f64 * 0.125, &Wrench::default());
        }
        assert_eq!(m.samples.capacity(), capacity, "reallocated");
    }

    #[test]
    fn the_length_for_a_count_of_independent_samples_follows_the_slowest_channel() {
        let mut n = NoiseMeter::start(1.0, 1e-3);
        for k in 0..=1000 {
            n.add(k as f64 * 1e-3, &Wrench::default());
        }
        let mut m = n.finish().unwrap();
        m.correlation_time = [1e-3, 1e-3, 4e-3, 1e-3, 0.0, 1e-3];
        assert!((m.independent_samples() - 1001.0 / 4.0).abs() < 1e-9);
        assert!((m.length_for(500.0) - 2.0).abs() < 1e-12);
        // White on every channel: one sample counts as one.
        m.correlation_time = [0.0; 6];
        assert!((m.length_for(500.0) - 0.5).abs() < 1e-12);
        assert!((m.independent_samples() - 1001.0).abs() < 1e-9);
    }

    #[test]
    fn an_extended_tare_ends_at_its_new_length_after_one_allocation() {
        let mut m = NoiseMeter::start(0.5, 0.125);
        for k in 0..5 {
            m.add(k as f64 * 0.125, &Wrench::default());
        }
        m.extend(1.0);
        assert_eq!(m.length(), 1.0);
        let capacity = m.samples.capacity();
        assert!(capacity >= 9, "{capacity}");
        let done: Vec<bool> = (5..10)
            .map(|k| m.add(k as f64 * 0.125, &Wrench::default()))
            .collect();
        assert_eq!(done, [false, false, false, true, true]);
        assert_eq!(m.samples.capacity(), capacity, "reallocated");
        // Never shortened.
        m.extend(0.25);
        assert_eq!(m.length(), 1.0);
    }

    #[test]
    fn the_measured_noise_is_kept_as_its_two_parameters() {
        let mut covariance = Matrix6::from_diagonal_element(2.0);
        covariance[(0, 5)] = 0.5;
        let got = MeasuredNoise {
            bias: Wrench::default(),
            covariance,
            correlation_time: [1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3],
            period: 1e-3,
            samples: 100,
            rejected: 0,
        };
        let [(k0, v0), (k1, v1)] = got.parameters();
        assert_eq!(k0, "sensor.noise_covariance");
        let ParamValue::DoubleArray(c) = v0 else {
            panic!("{v0:?}");
        };
        // Row-major: the first row ends with (0, 5).
        assert_eq!(c.len(), 36);
        assert_eq!((c[0], c[5], c[30], c[35]), (2.0, 0.5, 0.0, 2.0));
        assert_eq!(k1, "sensor.noise_correlation_time");
        assert_eq!(
            v1,
            ParamValue::DoubleArray(vec![1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3])
        );
        let f = got.inflation();
        assert!((f[5] - 6.0).abs() < 1e-12 && f[0] == 1.0, "{f:?}");
        // Without a period every sample counts as one.
        assert_eq!(inflation(&[1e-3; 6], 0.0), [1.0; 6]);
    }

    #[test]
    fn each_error_says_what_to_do() {
        assert_eq!(
            NoiseError::TooFewSamples(7).to_string(),
            "7 usable samples, at least 20 needed: lengthen sensor.tare_time"
        );
        assert_eq!(
            NoiseError::NoPeriod.to_string(),
            "the wrench stamps do not advance"
        );
    }

    #[test]
    fn the_covariance_beside_a_large_bias_is_that_of_the_noise_alone() {
        // A bias a million times the noise: the deviations from the mean are
        // taken first, so the covariance loses nothing to it.
        let l = correlated();
        let bias = Vector6::from_element(1e5);
        let biased = tare(500, &l, 0.0, &bias, 13);
        let mut centred = biased.clone();
        for s in &mut centred.samples {
            *s -= bias;
        }
        let (a, b) = (biased.finish().unwrap(), centred.finish().unwrap());
        for i in 0..6 {
            for j in 0..6 {
                let scale = (b.covariance[(i, i)] * b.covariance[(j, j)]).sqrt();
                let d = (a.covariance[(i, j)] - b.covariance[(i, j)]).abs() / scale;
                assert!(d < 1e-6, "({i},{j}): {d}");
            }
        }
    }
}
