//! The plant's sensor model (tests/common/sensor.rs) against its own
//! definition: per-sample covariance, the lag-1 autocorrelation of the
//! low-pass and of AR(1), quantisation, drift, the lever's cross term, the
//! sample clock and the YAML covariance. Statistical checks use a stated
//! tolerance of 5 standard errors of the estimate (a false failure about
//! once in 1.7 million per check), on fixed seeds.

mod common;

use common::Plant;
use common::sensor::{
    Clock, Profile, Sensor, SensorNoise, grasp_to_sensor, parse_noise, pr2_recording_path, profiles,
};
use compliant_pivot_core::types::Wrench;
use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};

const Z: f64 = 5.0;

/// `n` noise samples (rows) of `noise` at the sensor origin, lever `d`.
fn draw(noise: SensorNoise, seed: u64, n: usize, d: Vector3<f64>) -> Vec<Vector6<f64>> {
    let mut s = Sensor::new(noise, seed);
    (0..n).map(|_| s.next_noise(&d)).collect()
}

fn covariance(x: &[Vector6<f64>]) -> Matrix6<f64> {
    let n = x.len() as f64;
    let mean = x.iter().sum::<Vector6<f64>>() / n;
    x.iter()
        .map(|v| (v - mean) * (v - mean).transpose())
        .sum::<Matrix6<f64>>()
        / (n - 1.0)
}

/// Lag-1 autocorrelation of channel `c`.
fn lag1(x: &[Vector6<f64>], c: usize) -> f64 {
    let n = x.len() as f64;
    let m = x.iter().map(|v| v[c]).sum::<f64>() / n;
    let num: f64 = x.windows(2).map(|w| (w[0][c] - m) * (w[1][c] - m)).sum();
    let den: f64 = x.iter().map(|v| (v[c] - m).powi(2)).sum();
    num / den
}

/// Every entry of the sample covariance within `Z` standard errors of `c`:
/// `var(S_ij) = (C_ii C_jj + C_ij^2) / n_eff`, `n_eff = n (1 - r^2) / (1 + r^2)`
/// for AR(1) noise of coefficient `r` (Bartlett).
fn assert_covariance(x: &[Vector6<f64>], c: &Matrix6<f64>, r: f64) {
    let s = covariance(x);
    let n_eff = x.len() as f64 * (1.0 - r * r) / (1.0 + r * r);
    for i in 0..6 {
        for j in 0..6 {
            let se = ((c[(i, i)] * c[(j, j)] + c[(i, j)].powi(2)) / n_eff).sqrt();
            assert!(
                (s[(i, j)] - c[(i, j)]).abs() <= Z * se,
                "C[{i},{j}]: sample {:.4e}, configured {:.4e}, tolerance {:.4e}",
                s[(i, j)],
                c[(i, j)],
                Z * se
            );
        }
    }
}

/// A full covariance of the sensor's scale with strong correlations
/// (force-force, force-torque, torque-torque).
fn correlated() -> Matrix6<f64> {
    let scale = Matrix6::from_diagonal(&Vector6::new(0.13, 0.11, 0.2, 0.007, 0.009, 0.005));
    let a = Matrix6::from_row_slice(&[
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
        0.6, 0.8, 0.0, 0.0, 0.0, 0.0, //
        -0.3, 0.2, 0.93, 0.0, 0.0, 0.0, //
        0.5, 0.0, 0.1, 0.86, 0.0, 0.0, //
        0.0, -0.7, 0.0, 0.2, 0.68, 0.0, //
        0.1, 0.1, 0.4, -0.3, 0.2, 0.83,
    ]);
    scale * a * a.transpose() * scale
}

#[test]
fn white_noise_has_the_configured_full_covariance() {
    let c = correlated();
    let noise = SensorNoise {
        covariance: c,
        ..SensorNoise::default()
    };
    let x = draw(noise, 11, 20_000, Vector3::zeros());
    assert_covariance(&x, &c, 0.0);
    for ch in 0..6 {
        let r = lag1(&x, ch);
        assert!(
            r.abs() <= Z / (x.len() as f64).sqrt(),
            "channel {ch}: lag-1 {r}"
        );
    }
}

#[test]
fn the_default_is_white_per_axis_at_the_sensor_origin() {
    let n = SensorNoise::default();
    assert!(!n.at_grasp && n.rate == 1000.0 && n.rho() == 0.0);
    let x = draw(n.clone(), 12, 20_000, Vector3::new(0.18, 0.0, 0.0));
    assert_covariance(&x, &n.covariance, 0.0);
    assert!((n.covariance[(0, 0)] - 0.13f64.powi(2)).abs() < 1e-15);
    assert!((n.covariance[(5, 5)] - 0.007f64.powi(2)).abs() < 1e-15);
}

#[test]
fn the_low_pass_keeps_the_per_sample_covariance_and_has_lag_one_a() {
    for (fc, rate) in [(100.0, 1000.0), (10.0, 1000.0), (500.0, 7000.0)] {
        let c = correlated();
        let noise = SensorNoise {
            covariance: c,
            lowpass_hz: Some(fc),
            rate,
            ..SensorNoise::default()
        };
        let a = (-2.0 * std::f64::consts::PI * fc / rate).exp();
        assert!((noise.lowpass_pole() - a).abs() < 1e-15);
        let n = 40_000;
        let x = draw(noise, 13, n, Vector3::zeros());
        assert_covariance(&x, &c, a);
        let se = ((1.0 - a * a) / n as f64).sqrt();
        for ch in 0..6 {
            let r = lag1(&x, ch);
            assert!(
                (r - a).abs() <= Z * se,
                "fc {fc} Hz at {rate} Hz, channel {ch}: lag-1 {r:.4}, a {a:.4}"
            );
        }
    }
}

#[test]
fn the_low_pass_delays_the_signal_with_unit_gain() {
    let noise = SensorNoise {
        lowpass_hz: Some(10.0),
        ..SensorNoise::none()
    };
    let a = noise.lowpass_pole();
    let mut s = Sensor::new(noise, 1);
    let zero = Wrench::default();
    let step = Wrench {
        force: Vector3::new(0.0, 0.0, 2.0),
        torque: Vector3::new(0.1, 0.0, 0.0),
    };
    let d = Vector3::zeros();
    s.read(0.0, &zero, &d);
    for k in 1..=2000 {
        let y = s.read(k as f64 * 1e-3, &step, &d);
        let want = 1.0 - a.powi(k);
        assert!((y.force.z - 2.0 * want).abs() < 1e-12, "sample {k}");
        assert!((y.torque.x - 0.1 * want).abs() < 1e-12, "sample {k}");
    }
}

#[test]
fn ar1_noise_has_lag_one_rho_and_the_configured_variance() {
    let c = correlated();
    let rho = 0.9;
    let noise = SensorNoise {
        covariance: c,
        ar1: rho,
        ..SensorNoise::default()
    };
    let n = 60_000;
    let x = draw(noise, 14, n, Vector3::zeros());
    assert_covariance(&x, &c, rho);
    let se = ((1.0 - rho * rho) / n as f64).sqrt();
    for ch in 0..6 {
        let r = lag1(&x, ch);
        assert!((r - rho).abs() <= Z * se, "channel {ch}: lag-1 {r:.4}");
    }
}

#[test]
fn quantised_readings_are_multiples_of_the_quantum() {
    let (qf, qm) = (0.1, 0.005);
    let noise = SensorNoise {
        force_quantum: qf,
        torque_quantum: qm,
        ..SensorNoise::default()
    };
    let mut s = Sensor::new(noise, 15);
    let clean = Wrench {
        force: Vector3::new(0.3, -1.234, 0.05),
        torque: Vector3::new(0.0123, -0.0771, 0.2),
    };
    let mut levels = std::collections::BTreeSet::new();
    for k in 0..5000 {
        let y = s.read(k as f64 * 1e-3, &clean, &Vector3::zeros());
        for (v, q) in [
            (y.force.x, qf),
            (y.force.y, qf),
            (y.force.z, qf),
            (y.torque.x, qm),
            (y.torque.y, qm),
            (y.torque.z, qm),
        ] {
            let counts = v / q;
            assert!(
                (counts - counts.round()).abs() < 1e-9,
                "{v} is not a multiple of {q}"
            );
        }
        levels.insert((y.force.y / qf).round() as i64);
    }
    // The noise (1.3 quanta) spreads the readings over several counts.
    assert!(levels.len() >= 5, "{levels:?}");
}

#[test]
fn the_bias_drifts_at_its_rate_along_a_direction_of_the_seed() {
    let drift = 0.2;
    let noise = SensorNoise {
        drift,
        ..SensorNoise::none()
    };
    let mut s = Sensor::new(noise.clone(), 16);
    let dir = s.drift_direction();
    assert!((dir.norm() - 1.0).abs() < 1e-12);
    let t0 = 3.0;
    for k in 0..=1200 {
        let t = t0 + 0.1 * k as f64;
        let y = s.read(t, &Wrench::default(), &Vector3::zeros());
        let want = drift * (t - t0) / 60.0 * dir;
        assert!((y.force - want).norm() < 1e-12, "t {t}");
        assert_eq!(y.torque, Vector3::zeros());
    }
    // 2 minutes: 0.4 N.
    assert!((s.bias(t0 + 120.0).norm() - 0.4).abs() < 1e-12);
    let other = Sensor::new(noise, 17).drift_direction();
    assert!(other.dot(&dir) < 0.999, "the direction comes from the seed");
    // Under the sensor's noise the least-squares slope is the rate.
    let mut s = Sensor::new(
        SensorNoise {
            drift,
            ..SensorNoise::default()
        },
        18,
    );
    let dir = s.drift_direction();
    let (n, dt) = (60_000, 1e-3);
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            (
                t,
                s.read(t, &Wrench::default(), &Vector3::zeros())
                    .force
                    .dot(&dir),
            )
        })
        .collect();
    let tm = pts.iter().map(|p| p.0).sum::<f64>() / n as f64;
    let ym = pts.iter().map(|p| p.1).sum::<f64>() / n as f64;
    let sxx: f64 = pts.iter().map(|p| (p.0 - tm).powi(2)).sum();
    let slope = pts.iter().map(|p| (p.0 - tm) * (p.1 - ym)).sum::<f64>() / sxx;
    let se = 0.13 / sxx.sqrt();
    assert!(
        (slope * 60.0 - drift).abs() <= Z * se * 60.0,
        "slope {} N/min",
        slope * 60.0
    );
}

/// The plant in free space (tip 2 cm above the surface) with the sensor
/// `lever` m behind the grasp point; `n` readings, and the grasp point from
/// the sensor origin in the sensor frame.
fn free_readings(noise: SensorNoise, lever: f64, n: usize) -> (Vec<Vector6<f64>>, Vector3<f64>) {
    let mut plant = Plant::new(Isometry3::identity(), 0.25, 0.10, 0.75);
    assert!(!plant.truth().in_contact);
    let mut cfg = compliant_pivot_core::params::Config::default();
    Profile { noise, lever }.apply(&mut cfg, &mut plant, 19);
    let d = plant.grasp_in_sensor();
    let x = (0..n)
        .map(|k| {
            let w = plant.sample(k as f64 * 1e-3).wrench;
            Vector6::new(
                w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
            )
        })
        .collect();
    (x, d)
}

/// Readings at the sensor origin moved to the grasp point: `m_g = m_s - d x f`.
fn at_grasp(x: &[Vector6<f64>], d: &Vector3<f64>) -> Vec<Vector6<f64>> {
    let back = grasp_to_sensor(d).try_inverse().unwrap();
    x.iter().map(|v| back * v).collect()
}

#[test]
fn white_noise_at_the_sensor_carries_the_lever_cross_term_at_the_grasp_point() {
    let lever = 0.18;
    let noise = SensorNoise::default();
    let c = noise.covariance;
    let (x, d) = free_readings(noise, lever, 20_000);
    // The sensor on the tool axis, `lever` behind the grasp point.
    assert!((d - Vector3::new(lever, 0.0, 0.0)).norm() < 1e-12, "{d}");
    assert_covariance(&x, &c, 0.0);
    let g = at_grasp(&x, &d);
    let back = grasp_to_sensor(&d).try_inverse().unwrap();
    let want = back * c * back.transpose();
    // m_gz = m_sz - lever f_y, m_gy = m_sy + lever f_z.
    let (sf, sm) = (0.13f64, 0.007f64);
    assert!((want[(1, 5)] + lever * sf * sf).abs() < 1e-15);
    assert!((want[(2, 4)] - lever * sf * sf).abs() < 1e-15);
    assert!((want[(5, 5)] - (sm * sm + lever * lever * sf * sf)).abs() < 1e-15);
    assert_covariance(&g, &want, 0.0);
    // The cross term is far from zero: the correlation of f_y and m_gz.
    let s = covariance(&g);
    let corr = s[(1, 5)] / (s[(1, 1)] * s[(5, 5)]).sqrt();
    assert!(corr < -0.9, "corr(f_y, m_gz) {corr}");
}

#[test]
fn white_noise_at_the_grasp_point_has_no_cross_term_there() {
    let lever = 0.25;
    let noise = SensorNoise {
        at_grasp: true,
        ..SensorNoise::default()
    };
    let c = noise.covariance;
    let (x, d) = free_readings(noise, lever, 20_000);
    assert_covariance(&at_grasp(&x, &d), &c, 0.0);
    let t = grasp_to_sensor(&d);
    assert_covariance(&x, &(t * c * t.transpose()), 0.0);
}

#[test]
fn the_old_white_noise_of_the_plant_is_unchanged() {
    // Without a sensor model the plant reads as before (the closed-loop
    // tests' seeds): the same numbers as `wrench()`.
    let mut a = Plant::new(Isometry3::identity(), 0.25, 0.05, 0.75);
    a.force_noise = 0.13;
    a.torque_noise = 0.007;
    a.noise_at_grasp = true;
    a.rng = common::Rng::new(3);
    let mut b = Plant::new(Isometry3::identity(), 0.25, 0.05, 0.75);
    b.force_noise = 0.13;
    b.torque_noise = 0.007;
    b.noise_at_grasp = true;
    b.rng = common::Rng::new(3);
    assert!(a.truth().in_contact);
    for k in 0..10 {
        assert_eq!(a.sample(k as f64 * 1e-3).wrench, b.wrench());
    }
    // With a noiseless sensor the reading is the clean wrench.
    a.sensor = Some(Sensor::new(SensorNoise::none(), 1));
    assert_eq!(a.sample(0.5).wrench, a.clean_wrench());
    assert!(a.clean_wrench().force.norm() > 0.1);
}

#[test]
fn the_clock_delivers_samples_at_the_rate_and_ticks_at_1_khz() {
    for rate in [50.0, 100.0, 1000.0, 7000.0] {
        let mut clock = Clock::new(rate);
        let (mut samples, mut ticks, mut elapsed) = (Vec::new(), 0, 0.0);
        // The events of [0, 1) s.
        loop {
            let e = clock.advance();
            elapsed += e.dt;
            if clock.now() >= 1.0 - 1e-12 {
                break;
            }
            assert!(e.dt >= 0.0 && e.dt <= 1e-3 + 1e-12);
            assert!(e.sample.is_some() || e.tick);
            if let Some(t) = e.sample {
                samples.push(t);
            }
            ticks += usize::from(e.tick);
        }
        assert_eq!(samples.len(), rate as usize, "{rate} Hz");
        assert_eq!(ticks, 1000, "{rate} Hz");
        assert!((elapsed - clock.now()).abs() < 1e-9);
        for (k, t) in samples.iter().enumerate() {
            assert!(
                (t - k as f64 / rate).abs() < 1e-9,
                "{rate} Hz, sample {k}: {t}"
            );
        }
    }
}

#[test]
fn a_covariance_loads_from_yaml_flat_or_by_rows() {
    let c = correlated();
    let flat: Vec<String> = c.transpose().iter().map(|v| format!("{v:e}")).collect();
    let rows: Vec<String> = (0..6)
        .map(|i| {
            let r: Vec<String> = (0..6).map(|j| format!("{:e}", c[(i, j)])).collect();
            format!("    - [{}]", r.join(", "))
        })
        .collect();
    let a = parse_noise(&format!(
        "covariance: [{}]\nrate_hz: 500\n",
        flat.join(", ")
    ))
    .unwrap();
    let b = parse_noise(&format!(
        "pr2_recording:\n  channels: [fx, fy, fz, tx, ty, tz]\n  covariance:\n{}\n",
        rows.join("\n")
    ))
    .unwrap();
    for n in [&a, &b] {
        assert!((n.covariance - c).abs().max() < 1e-12 * c.abs().max());
        assert!(!n.at_grasp);
    }
    assert_eq!((a.rate, b.rate), (500.0, 1000.0));
    // Row-major: an asymmetric matrix is refused, so the order matters.
    let mut bad = c;
    bad[(0, 5)] += 1e-3;
    let flat: Vec<String> = bad.transpose().iter().map(|v| format!("{v:e}")).collect();
    assert!(parse_noise(&format!("covariance: [{}]", flat.join(", "))).is_err());
    assert!(parse_noise("covariance: [1, 2, 3]").is_err());
    // Where the covariance is: `frame`.
    let flat: Vec<String> = c.transpose().iter().map(|v| format!("{v:e}")).collect();
    let at = |frame: &str| {
        parse_noise(&format!(
            "frame: {frame}\ncovariance: [{}]",
            flat.join(", ")
        ))
    };
    assert!(at("grasp").unwrap().at_grasp);
    assert!(!at("sensor").unwrap().at_grasp);
    assert!(at("base").is_err());
    let neg = Matrix6::<f64>::from_diagonal(&Vector6::new(1.0, 1.0, -1.0, 1.0, 1.0, 1.0));
    let flat: Vec<String> = neg.iter().map(|v| format!("{v}")).collect();
    assert!(parse_noise(&format!("covariance: [{}]", flat.join(", "))).is_err());
}

#[test]
fn the_standard_profiles_are_there() {
    let names: Vec<&str> = profiles().iter().map(|(n, _)| *n).collect();
    for want in [
        "grasp_white",
        "sensor_white",
        "lever_0.05",
        "lever_0.25",
        "rate_50hz",
        "rate_100hz",
        "rate_7khz",
        "lowpass_10hz",
        "lowpass_100hz",
        "lowpass_500hz",
        "ar1_0.9",
        "quantised",
        "drift",
        "noise_x2",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let file = pr2_recording_path().exists();
    assert_eq!(names.contains(&"pr2_recording"), file);
    assert_eq!(names.contains(&"pr2_recording_48hz"), file);
    if file {
        // The fitted profile: at the grasp point, 0.13 N along x as the mock's.
        let p = common::sensor::profile("pr2_recording").unwrap();
        assert!(p.noise.at_grasp && p.noise.rate == 1000.0);
        assert!((p.noise.covariance[(0, 0)].sqrt() - 0.131).abs() < 0.002);
        assert!(p.noise.covariance.cholesky().is_some());
    }
    for (name, p) in profiles() {
        // Each one can be instantiated.
        let _ = Sensor::new(p.noise.clone(), 0);
        assert!(p.lever >= 0.05 && p.lever <= 0.25, "{name}");
    }
}
