//! Fading memory when the innovations are biased (docs/design.md §4,
//! "Fading memory").
//!
//! A linearisation far from the truth (a first contact's `Ks` prior, few
//! samples at a low rate, a coloured sensor) can leave the EKF with a `P`
//! far smaller than its error. Each sample's innovation then stays within
//! its noise, so the NIS sees nothing; their *mean* does not. The whitened
//! innovation `w = L^-1 nu` (`S = L L^T`) of a consistent filter has unit
//! covariance; its running mean `w_bar` over `estimator.bias_window_time`
//! (weight `a = dt / T` per sample) has covariance `a / (2 - a) I` (Y.
//! Bar-Shalom, X. R. Li and T. Kirubarajan, *Estimation with Applications
//! to Tracking and Navigation*, 2001, §5.4: the time-average innovation
//! test). A coloured channel, its variance inflated by `tau_int / T_s`
//! (§4 "Coloured noise"), has about the same long-run value. When
//! `|w_bar|^2 (2 - a) / a` exceeds chi-square(4) at 99.9 % the filter's
//! memory fades: `P` grows by `exp(dt / estimator.fade_time)` at that step
//! (H. W. Sorenson and J. E. Sacks, "Recursive fading memory filtering",
//! Information Sciences 3, 1971), never beyond the prior
//! `estimator.initial_covariance`.

use nalgebra::{Matrix4, Vector4};

/// chi-square(4) at 99.9 %.
pub const BIAS_BOUND: f64 = 18.467;

/// The running mean of the whitened innovations.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fading {
    w_bar: Vector4<f64>,
}

impl Fading {
    /// Forget the mean (a new initialisation).
    pub fn reset(&mut self) {
        self.w_bar = Vector4::zeros();
    }

    /// The test statistic `|w_bar|^2 (2 - a) / a` after adding `w`, one
    /// sample `dt` after the last, over a window of `window` seconds; 0
    /// when off (`window` 0) or `dt` is not positive.
    pub fn observe(&mut self, w: &Vector4<f64>, dt: f64, window: f64) -> f64 {
        if !(window > 0.0 && dt > 0.0 && w.iter().all(|v| v.is_finite())) {
            return 0.0;
        }
        let a = (dt / window).min(1.0);
        self.w_bar = self.w_bar * (1.0 - a) + w * a;
        self.w_bar.norm_squared() * (2.0 - a) / a
    }
}

/// `P` faded over `dt` when `statistic` is above [`BIAS_BOUND`]: `P
/// exp(dt / fade_time)`, unless a diagonal entry would pass the prior's
/// (then `P` unchanged).
pub fn faded(
    p: &Matrix4<f64>,
    statistic: f64,
    dt: f64,
    fade_time: f64,
    prior: &Vector4<f64>,
) -> Option<Matrix4<f64>> {
    if statistic <= BIAS_BOUND || !(fade_time > 0.0 && dt > 0.0) {
        return None;
    }
    let grow = (dt / fade_time).exp();
    let within = (0..4).all(|i| p[(i, i)] * grow <= prior[i]);
    within.then(|| p * grow)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stand-in for unit normal draws (a sum of uniforms).
    fn draws(seed: &mut u64) -> Vector4<f64> {
        Vector4::from_fn(|_, _| {
            let mut s = 0.0;
            for _ in 0..12 {
                *seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                s += (*seed >> 11) as f64 / (1u64 << 53) as f64;
            }
            s - 6.0
        })
    }

    fn exceedances(bias: f64) -> usize {
        let (mut f, mut seed) = (Fading::default(), 7u64);
        let bias = Vector4::new(bias, 0.0, 0.0, 0.0);
        (0..20_000)
            .filter(|_| f.observe(&(draws(&mut seed) + bias), 0.001, 2.0) > BIAS_BOUND)
            .count()
    }

    #[test]
    fn unbiased_innovations_rarely_pass_the_bound_and_a_biased_mean_does() {
        // 99.9 %: about 20 of 20 000 correlated samples; allow a margin.
        assert!(exceedances(0.0) < 200, "{}", exceedances(0.0));
        // A tenth of a sigma per sample: the mean over 2 s of 1 kHz is 9 sigma.
        assert!(exceedances(0.1) > 15_000, "{}", exceedances(0.1));
    }

    #[test]
    fn p_grows_only_above_the_bound_and_never_past_the_prior() {
        let p = Matrix4::identity() * 1e-4;
        let prior = Vector4::repeat(1e-2);
        assert!(faded(&p, BIAS_BOUND, 0.01, 0.1, &prior).is_none());
        let g = faded(&p, BIAS_BOUND + 1.0, 0.01, 0.1, &prior).unwrap();
        assert!((g[(0, 0)] / 1e-4 - (0.1f64).exp()).abs() < 1e-12);
        assert!(faded(&(p * 95.0), 100.0, 0.01, 0.1, &prior).is_none());
        assert!(faded(&p, 100.0, 0.0, 0.1, &prior).is_none());
    }

    #[test]
    fn off_when_the_window_is_zero_and_reset_forgets() {
        let mut f = Fading::default();
        assert_eq!(f.observe(&Vector4::repeat(5.0), 0.001, 0.0), 0.0);
        let last = (0..1000)
            .map(|_| f.observe(&Vector4::repeat(1.0), 0.001, 1.0))
            .last();
        assert!(last.unwrap() > BIAS_BOUND);
        f.reset();
        assert!(f.observe(&Vector4::zeros(), 0.001, 1.0) < 1e-12);
    }
}
