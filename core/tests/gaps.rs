//! Gaps in the sample stream (issue "Geometry true to a real gripper, and an
//! estimator that knows when it is wrong", point 4): a sample after a gap is
//! one sample (the measurement noise is scaled by the stream's nominal period,
//! not by the interval); the motion during a gap is predicted; a gap over
//! `estimator.max_dt` re-initialises the estimator.

mod common;

use common::Plant;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::Config;
use compliant_pivot_core::status::UpdateStatus;
use nalgebra::Isometry3;

const DT: f64 = 0.001;

/// An engine at steady state on a still plant with PR2 sensor noise (seed > 0)
/// or none (seed 0).
fn settled(seed: u64) -> (Engine, Plant, f64) {
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    if seed > 0 {
        plant.force_noise = 0.13;
        plant.torque_noise = 0.007;
    }
    plant.rng = common::Rng::new(seed);
    let mut e = Engine::new(Config::default());
    let mut t = 0.0;
    for _ in 0..3000 {
        e.step(&plant.sample(t));
        t += DT;
    }
    assert!(e.report().initialised, "{:?}", e.report().update);
    (e, plant, t)
}

/// How far one sample moves the `x_c` estimate: each of `n` regular samples,
/// and one sample after a gap of `gap` intervals.
fn jumps(seed: u64, gap: usize) -> (Vec<f64>, f64) {
    let (mut e, mut plant, mut t) = settled(seed);
    let mut regular = Vec::new();
    for _ in 0..500 {
        let before = e.report().x_c;
        e.step(&plant.sample(t));
        regular.push((e.report().x_c - before).abs());
        t += DT;
    }
    // The stream stalls for `gap` intervals (the samples are lost), then one arrives.
    for _ in 0..gap {
        plant.sample(t);
        t += DT;
    }
    let before = e.report().x_c;
    let out = e.step(&plant.sample(t));
    assert_eq!(out.report.update, UpdateStatus::Applied);
    (regular, (e.report().x_c - before).abs())
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * p) as usize]
}

#[test]
fn a_sample_after_a_gap_counts_as_one_sample() {
    // Over several noise draws, the jump after a 50 ms gap is of the size of
    // a regular sample's (trusting it as 50 samples made it ~7x, sqrt(50), larger).
    let mut after_gap = Vec::new();
    let mut regular = Vec::new();
    for seed in 1..=8 {
        let (r, g) = jumps(seed, 49);
        regular.extend(r);
        after_gap.push(g);
    }
    let r99 = percentile(regular, 0.99);
    let g_med = percentile(after_gap.clone(), 0.5);
    assert!(
        g_med <= r99,
        "median jump after a gap {g_med:.2e} m > 99th percentile of regular jumps {r99:.2e} m"
    );
}

#[test]
fn the_period_is_measured_and_a_gap_barely_moves_it() {
    use compliant_pivot_core::estimator::Estimator;
    use compliant_pivot_core::measurement::Planar;
    use nalgebra::{Matrix4, Vector3, Vector4};
    let c = Config::default().estimator;
    let mv = c.measurement_variance;
    let q = Matrix4::from_diagonal(&Vector4::new(
        c.torque_variance,
        mv[1],
        mv[2],
        c.height_variance,
    ));
    let mut est = Estimator::new(Config::default().estimator);
    let m = Planar {
        xe: 0.26,
        ye: 0.08,
        theta_e: 1.1,
        fey: -1.0,
        fex: 0.0,
        tau_e: -0.1,
    };
    let mut t = 0.0;
    for _ in 0..1000 {
        t += 0.002;
        est.step(
            t,
            &Vector3::zeros(),
            &m,
            Some(0.002),
            (&q, &nalgebra::Matrix4x6::zeros()),
        );
    }
    assert!((est.period().unwrap() - 0.002).abs() < 1e-12);
    est.step(
        t + 0.1,
        &Vector3::zeros(),
        &m,
        Some(0.1),
        (&q, &nalgebra::Matrix4x6::zeros()),
    );
    let p = est.period().unwrap();
    assert!(p > 0.002 && p <= 0.002 * 1.011, "{p}");
}

#[test]
fn a_gap_longer_than_max_dt_reinitialises_the_estimator() {
    let (mut e, mut plant, t) = settled(0);
    let gap = Config::default().estimator.max_dt + 0.05;
    let out = e.step(&plant.sample(t + gap));
    assert!(!out.report.initialised, "{:?}", out.report.update);
    assert!(matches!(
        out.report.update,
        UpdateStatus::Initialising { .. } | UpdateStatus::WaitingForContact
    ));
    // It initialises again from the next in-contact samples.
    let mut t = t + gap;
    let mut seen = Vec::new();
    for _ in 0..300 {
        t += DT;
        seen.push(e.step(&plant.sample(t)).report.update);
    }
    assert!(e.report().initialised, "{:?}", seen.last());
}
