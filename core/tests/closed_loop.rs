//! Closed loop through the whole library (forming, EKF, controller, mode
//! machine) on the ideal plant of `common`, which is written from geometry and
//! statics, not from the EKF's model.

mod common;

use common::{Plant, Rng, Truth, tilted};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::Report;
use compliant_pivot_core::status::{AbortReason, GoalOutcome};
use nalgebra::{Isometry3, Vector3};

const DT: f64 = 0.001;

struct Run {
    truth: Truth,
    report: Report,
    outcome_success: bool,
    message: String,
    modes: Vec<Mode>,
    max_twist: f64,
}

/// A plant hanging with its tip 1 cm above the surface, bar at `theta_e`, so
/// that after the approach the contact point is near `x_c = 0.2`.
fn start_plant(surface: Isometry3<f64>, theta_e: f64, seed: u64, noisy: bool) -> Plant {
    let l = 0.12;
    let ye = l * theta_e.sin() + 0.01;
    let mut p = Plant::new(surface, 0.2 + 0.06, ye, theta_e);
    p.l = l;
    p.rng = Rng::new(seed);
    if noisy {
        // PR2 noise (docs/design.md §6), independent at the grasp point as
        // in the recording. The defaults' prior is white at the sensor
        // instead: a noisy plant is tared first (`tared`) so that the filter
        // takes the noise the node measures.
        p.force_noise = 0.13;
        p.torque_noise = 0.007;
        p.noise_at_grasp = true;
    }
    p
}

/// A few samples so the engine has a measurement; then, for a noisy plant
/// (out of contact at the start), a tare: the bias and the noise measured
/// over `sensor.tare_time`. The time after.
fn start(engine: &mut Engine, plant: &mut Plant, mut t: f64) -> f64 {
    for _ in 0..10 {
        engine.step(&plant.sample(t));
        t += DT;
    }
    if plant.force_noise > 0.0 {
        assert!(!plant.truth().in_contact);
        engine.tare().expect("tare accepted");
        while engine.taring() {
            engine.step(&plant.sample(t));
            t += DT;
        }
        assert!(
            matches!(engine.last_tare(), Some(Ok(_))),
            "{:?}",
            engine.last_tare()
        );
    }
    t
}

fn run(cfg: Config, plant: &mut Plant, goal: Goal, seconds: f64) -> Run {
    let mut engine = Engine::new(cfg);
    let mut t = start(&mut engine, plant, 0.0);
    engine.start_goal(goal).expect("goal accepted");
    let mut modes = vec![engine.mode()];
    let mut max_twist: f64 = 0.0;
    let mut outcome = None;
    let end = t + seconds;
    while t < end {
        let out = engine.step(&plant.sample(t));
        assert!(
            out.twist
                .linear
                .iter()
                .chain(out.twist.angular.iter())
                .all(|c| c.is_finite())
        );
        max_twist = max_twist.max(out.twist.linear.norm());
        plant.apply(&out.twist, DT);
        if *modes.last().unwrap() != engine.mode() {
            modes.push(engine.mode());
        }
        if let Some((_, o)) = out.events.ended {
            outcome = Some(o);
            break;
        }
        t += DT;
    }
    let report = *engine.report();
    let o = outcome.expect("the goal ended");
    Run {
        truth: plant.truth(),
        report,
        outcome_success: o.success(),
        message: o.to_string(),
        modes,
        max_twist,
    }
}

fn targets(rng: &mut Rng) -> (f64, f64, f64) {
    (
        rng.range(0.15, 0.25),
        rng.range(0.25, 0.35),
        rng.range(-1.45, -1.05),
    )
}

#[test]
fn regulation_converges_from_targets_in_the_table_i_ranges() {
    let mut rng = Rng::new(2017);
    for seed in 0..4 {
        let (x_d, theta_d, f_d) = targets(&mut rng);
        let mut plant = start_plant(Isometry3::identity(), 1.1, seed, true);
        let goal = Goal {
            kind: GoalKind::Regulate,
            approach: true,
            x_d,
            theta_d,
            f_d,
            duration: 15.0,
        };
        let r = run(Config::default(), &mut plant, goal, 40.0);
        let (tr, est) = (&r.truth, &r.report);
        eprintln!(
            "seed {seed}: est err x {:.4} th {:.4} f {:.3}; task err x {:.4} th {:.4} f {:.3}; modes {:?}",
            est.x_c - tr.x_c,
            est.theta_c - tr.theta_c,
            est.f_c - tr.f_c,
            tr.x_c - x_d,
            tr.theta_c - theta_d,
            tr.f_c - f_d,
            r.modes
        );
        assert!(r.outcome_success, "{}", r.message);
        assert_eq!(r.modes, vec![Mode::Approach, Mode::Regulate, Mode::Hold]);
        assert!(tr.in_contact);
        assert!((est.x_c - tr.x_c).abs() < 0.002, "x_c estimate error");
        assert!(
            (est.theta_c - tr.theta_c).abs() < 0.04,
            "theta_c estimate error"
        );
        assert!((tr.x_c - x_d).abs() < 0.005, "x_c task error");
        assert!((tr.theta_c - theta_d).abs() < 0.05, "theta_c task error");
        assert!((tr.f_c - f_d).abs() < 0.2, "f_c task error");
        assert!(r.max_twist <= 0.1 * 3f64.sqrt() + 1e-9);
    }
}

#[test]
fn pivoting_converges_with_the_end_effector_orientation_held() {
    let mut rng = Rng::new(12);
    for seed in 0..3 {
        let (x_d, theta_d, f_d) = targets(&mut rng);
        let mut plant = start_plant(Isometry3::identity(), 1.1, seed, true);
        let goal = Goal {
            kind: GoalKind::Pivot,
            approach: true,
            x_d,
            theta_d,
            f_d,
            duration: 15.0,
        };
        let mut cfg = Config::default();
        cfg.controller.force_guard = [-4.0, -0.3];
        let (_, _, th_start) = plant.planar();
        let r = run(cfg, &mut plant, goal, 40.0);
        let (tr, est) = (&r.truth, &r.report);
        eprintln!(
            "seed {seed}: est err x {:.4} th {:.4} f {:.3}; task err x {:.4} th {:.4}; theta_e moved {:.4}",
            est.x_c - tr.x_c,
            est.theta_c - tr.theta_c,
            est.f_c - tr.f_c,
            tr.x_c - x_d,
            tr.theta_c - theta_d,
            tr.theta_e - th_start
        );
        assert!(r.outcome_success, "{}", r.message);
        assert!(tr.in_contact);
        assert!(
            (tr.theta_e - th_start).abs() < 0.01,
            "the end-effector rotated"
        );
        assert!((est.theta_c - tr.theta_c).abs() < 0.04);
        assert!((tr.theta_c - theta_d).abs() < 0.05);
        assert!((tr.x_c - x_d).abs() < 0.005);
    }
}

/// With `Ks` initialised 50% too high, adaptation recovers it; the angle
/// estimate, held to the geometry by the height row, is unbiased either way.
#[test]
fn stiffness_adaptation_recovers_a_wrong_initial_ks() {
    let goal = Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 15.0,
    };
    let mut errs = Vec::new();
    for adapt in [false, true] {
        let mut cfg = Config::default();
        cfg.set("estimator.ks_initial", &ParamValue::Double(0.255))
            .unwrap();
        cfg.set("estimator.adapt_stiffness", &ParamValue::Bool(adapt))
            .unwrap();
        cfg.set("estimator.use_height", &ParamValue::Bool(true))
            .unwrap();
        let mut plant = start_plant(Isometry3::identity(), 1.1, 5, false);
        let r = run(cfg, &mut plant, goal, 40.0);
        let e_th = (r.report.theta_c - r.truth.theta_c).abs();
        eprintln!(
            "adapt {adapt}: Ks {:.4} (true {:.4}), theta_c error {:.4}",
            r.report.k_s, r.truth.k_s, e_th
        );
        assert!(r.outcome_success, "{}", r.message);
        errs.push((e_th, r.report.k_s));
    }
    let (no_adapt, adapt) = (errs[0], errs[1]);
    assert!(
        (no_adapt.1 - 0.255).abs() < 1e-12,
        "Ks moved without adaptation"
    );
    assert!(
        (adapt.1 - 0.17).abs() < 0.1 * 0.17,
        "Ks not recovered: {}",
        adapt.1
    );
    // With the height row theta_c comes from the geometry: no bias even with
    // Ks held wrong (before the noise was physical, 0.05 rad and more).
    for (what, e) in [("held", no_adapt.0), ("adapted", adapt.0)] {
        assert!(e < 0.005, "theta_c error with Ks {what}: {e}");
    }
}

/// A tilted surface and an offset, rotated sensor change nothing planar.
#[test]
fn regulation_on_a_tilted_surface_with_an_offset_rotated_sensor() {
    let surface = tilted(
        Vector3::new(0.6, 0.1, 0.75),
        Vector3::new(1.0, 2.0, 0.5),
        0.3,
    );
    let mut plant = start_plant(surface, 1.1, 3, true);
    let mut cfg = Config::default();
    let rpy = [0.3, -0.2, 1.0];
    let xyz = [-0.05, 0.02, 0.1];
    common::mount_sensor(&mut cfg, &mut plant, xyz, rpy);
    let goal = Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.21,
        theta_d: 0.32,
        f_d: -1.2,
        duration: 15.0,
    };
    let r = run(cfg, &mut plant, goal, 40.0);
    let (tr, est) = (&r.truth, &r.report);
    assert!(r.outcome_success, "{}", r.message);
    assert!((est.x_c - tr.x_c).abs() < 0.002);
    assert!((est.theta_c - tr.theta_c).abs() < 0.04);
    assert!((tr.theta_c - 0.32).abs() < 0.05);
    // The out-of-plane hold kept the grasp point in its plane.
    let k = plant.k();
    let off = (plant.ee.translation.vector - surface.translation.vector).dot(&k);
    assert!(off.abs() < 1e-3, "drifted {off} m along k");
}

/// Lifting the object mid-goal: the goal aborts with "contact lost" and the
/// twist is zero from then on.
#[test]
fn contact_loss_aborts_the_goal_with_zero_twist() {
    let mut plant = start_plant(Isometry3::identity(), 1.1, 9, true);
    let mut engine = Engine::new(Config::default());
    let mut t = start(&mut engine, &mut plant, 0.0);
    let goal = Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 30.0,
    };
    engine.start_goal(goal).unwrap();
    // 8 s from the start as before, the tare's 2 s after it.
    let regulating_from = t + 8.0;
    while engine.mode() != Mode::Regulate || t < regulating_from {
        let out = engine.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        t += DT;
        if let Some((_, o)) = out.events.ended {
            panic!("goal ended early: {o:?} in mode {:?}", engine.mode());
        }
        assert!(
            t < regulating_from + 12.0,
            "never regulating: {:?} {:?}",
            engine.mode(),
            engine.report()
        );
    }
    // The fault: the arm is pulled 15 cm up in 0.1 s (1.5 mm a sample, under
    // safety.max_ee_jump), more than the bar is long.
    let (xe, ye, th) = plant.planar();
    let mut outcome = None;
    for i in 0..500 {
        if i < 100 {
            plant.set_planar(xe, ye + 0.0015 * (i + 1) as f64, th);
        }
        let out = engine.step(&plant.sample(t));
        t += DT;
        if let Some((_, o)) = out.events.ended {
            outcome = Some(o);
        }
        if outcome.is_some() {
            assert!(out.twist.is_zero());
        }
    }
    assert!(!plant.truth().in_contact);
    let o = outcome.expect("goal aborted");
    assert_eq!(o, GoalOutcome::Aborted(AbortReason::ContactLost));
    assert_eq!(engine.mode(), Mode::Idle);
}
