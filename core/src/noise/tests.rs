//! The tare's noise measurement against synthetic noise of known statistics.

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
            let sd = ((truth[(i, i)] * truth[(j, j)] + truth[(i, j)].powi(2)) / n as f64).sqrt();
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
        drift: None,
    };
    let [(k0, v0), (k1, v1)] = got.parameters().try_into().expect("two parameters");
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
    // A drift learnt against the previous tare is kept too.
    let drifted = MeasuredNoise {
        drift: Some(Drift {
            moved: Wrench::default(),
            over: 60.0,
            rate: [Some(0.02), None],
            jumped: [false, false],
            set: Some([0.02, 0.001]),
        }),
        ..got
    };
    let p = drifted.parameters();
    assert_eq!(p.len(), 3);
    assert_eq!(
        p[2],
        (
            "sensor.bias_drift",
            ParamValue::DoubleArray(vec![0.02, 0.001])
        )
    );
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
