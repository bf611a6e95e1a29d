//! Issue "an estimator that knows when it is wrong": each misconfiguration
//! on a plant with a real parallel gripper's geometry (the tool frame's x
//! axis from the wrist through the fingertips towards the bar's tip, the
//! sensor 0.18 m behind the grasp point on the wrist side) ends in a refused
//! or aborted goal with its reason and a zero twist, never in "succeeded";
//! the same plant correctly configured succeeds. docs/design.md §4, "Health".

mod common;

use common::{Plant, Rng};
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::estimator::Estimator;
use compliant_pivot_core::measurement::Planar;
use compliant_pivot_core::modes::{Goal, GoalKind};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::status::UpdateStatus;
use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3, Vector4};
use std::f64::consts::PI;

const DT: f64 = 0.001;

/// The plant of closed_loop.rs (bar 0.12 m, tip 1 cm above the surface at
/// theta_e 1.1, PR2 noise) with the sensor 0.18 m behind the grasp point on
/// the wrist side of the tool frame (common::Plant: its x axis towards the
/// tip), rolled by `roll` about its x axis.
fn realistic(seed: u64, roll: f64) -> Plant {
    let l = 0.12;
    let theta_e: f64 = 1.1;
    let mut p = Plant::new(
        Isometry3::identity(),
        0.26,
        l * theta_e.sin() + 0.01,
        theta_e,
    );
    p.l = l;
    p.rng = Rng::new(seed);
    // The PR2's noise, independent at the sensor origin: as the defaults now
    // say (sensor.noise_covariance; it was at the grasp point before).
    p.force_noise = 0.13;
    p.torque_noise = 0.007;
    p.noise_at_grasp = false;
    p.sensor_in_ee = Isometry3::from_parts(
        Translation3::new(-0.18, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll),
    );
    p
}

/// The configuration true to that plant: the defaults (angle axis -x).
fn configured() -> Config {
    Config::default()
}

/// The paper's estimator: config/paper.yaml over the defaults. The file is
/// the node's (a ROS 2 parameter file); its one section, `/**`, holds a plain
/// nested map of our parameters.
fn papers() -> Config {
    let mut c = Config::default();
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/paper.yaml");
    let doc: serde_yaml::Value =
        serde_yaml::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
    c.set_map(&doc["/**"]["ros__parameters"]).unwrap();
    assert!(!c.estimator.use_height && !c.estimator.adapt_stiffness);
    c
}

fn goal() -> Goal {
    Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.21,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 10.0,
    }
}

struct Ended {
    success: bool,
    message: String,
    /// The largest twist after the goal ended (0.5 s more of samples).
    twist_after: f64,
}

/// Run `goal` on `plant` with `cfg`; `bias` is added to every force reading
/// (sensor frame). A refused goal is an end too.
fn run(cfg: Config, plant: &mut Plant, bias: Vector3<f64>) -> Ended {
    run_goal(cfg, plant, bias, goal())
}

fn run_goal(cfg: Config, plant: &mut Plant, bias: Vector3<f64>, goal: Goal) -> Ended {
    let mut engine = Engine::new(cfg);
    let mut t = 0.0;
    let sample = |p: &mut Plant, t: f64| {
        let s = p.sample(t);
        Sample {
            wrench: compliant_pivot_core::types::Wrench {
                force: s.wrench.force + bias,
                torque: s.wrench.torque,
            },
            ..s
        }
    };
    for _ in 0..10 {
        engine.step(&sample(plant, t));
        t += DT;
    }
    if let Err(refusal) = engine.start_goal(goal) {
        return Ended {
            success: false,
            message: refusal.to_string(),
            twist_after: 0.0,
        };
    }
    let mut ended = None;
    while t < 60.0 && ended.is_none() {
        let out = engine.step(&sample(plant, t));
        plant.apply(&out.twist, DT);
        if let Some((_, o)) = out.events.ended {
            ended = Some(o);
        }
        t += DT;
    }
    let o = ended.expect("the goal ended within 60 s");
    let mut twist_after: f64 = 0.0;
    for _ in 0..500 {
        let out = engine.step(&sample(plant, t));
        twist_after = twist_after
            .max(out.twist.linear.norm())
            .max(out.twist.angular.norm());
        plant.apply(&out.twist, DT);
        t += DT;
    }
    Ended {
        success: o.success(),
        message: o.to_string(),
        twist_after,
    }
}

fn assert_stopped(e: &Ended, names: &[&str]) {
    assert!(!e.success, "succeeded: {}", e.message);
    assert_eq!(e.twist_after, 0.0, "{}", e.message);
    assert!(
        names.iter().any(|n| e.message.contains(n)),
        "the reason names none of {names:?}: {}",
        e.message
    );
}

#[test]
fn the_real_gripper_geometry_correctly_configured_succeeds() {
    let e = run(configured(), &mut realistic(1, 0.0), Vector3::zeros());
    assert!(e.success, "{}", e.message);
}

#[test]
fn the_old_default_angle_axis_on_a_real_gripper_is_refused_at_first_contact() {
    // An earlier default was 'x': the bar's tip through the gripper.
    let mut cfg = Config::default();
    cfg.set("end_effector.angle_axis", &ParamValue::String("x".into()))
        .unwrap();
    let e = run(cfg, &mut realistic(2, 0.0), Vector3::zeros());
    // theta_e off by pi: beyond the envelope's angle at once, or at first
    // contact a deflection no grasp has; either way the axis is named.
    assert_stopped(&e, &["end_effector.angle_axis"]);
}

#[test]
fn an_untold_sensor_roll_is_caught() {
    for roll in [PI / 2.0, PI] {
        let e = run(configured(), &mut realistic(3, roll), Vector3::zeros());
        eprintln!("roll {roll}: {}", e.message);
        assert_stopped(
            &e,
            &[
                "sensor.rotation_rpy",
                "force limit",
                "workspace",
                "approach",
            ],
        );
    }
}

#[test]
fn an_untared_force_bias_is_caught_or_harmless() {
    // 0.5 N along each sensor axis in turn.
    for axis in 0..3 {
        let mut bias = Vector3::zeros();
        bias[axis] = 0.5;
        let mut plant = realistic(4, 0.0);
        let e = run(configured(), &mut plant, bias);
        eprintln!("bias on axis {axis}: {}", e.message);
        if e.success {
            // Then the estimate must be right: the task reached on the true plant.
            let tr = plant.truth();
            assert!(tr.in_contact, "axis {axis}");
            assert!(
                (tr.theta_c - 0.3).abs() < 0.05,
                "axis {axis}: theta_c {}",
                tr.theta_c
            );
            assert!((tr.x_c - 0.21).abs() < 0.01, "axis {axis}: x_c {}", tr.x_c);
        } else {
            assert_stopped(&e, &["tare", "sensor", "workspace", "force"]);
        }
    }
}

#[test]
fn the_papers_estimator_on_a_soft_grasp_never_succeeds_on_nonsense() {
    let mut plant = realistic(5, 0.0);
    plant.k0 = 0.08;
    let e = run(papers(), &mut plant, Vector3::zeros());
    eprintln!("soft grasp: {}", e.message);
    if e.success {
        let tr = plant.truth();
        assert!(tr.in_contact && tr.y_e > 0.0);
        assert!((tr.theta_c - 0.3).abs() < 0.05, "theta_c {}", tr.theta_c);
    } else {
        assert_stopped(&e, &["estimator", "workspace", "first contact"]);
    }
}

#[test]
fn the_default_estimator_learns_a_grasp_softer_or_stiffer_than_ks_initial() {
    // A linear grasp of k0 holds a force f at the lever dx only with the
    // deflection dx f / k0: the force target and the approach's threshold
    // scale with k0 / 0.17 (the paper's grasp), so a soft grasp's task stays
    // feasible (|theta_e| under safety.max_angle).
    for (seed, k0) in [(7, 0.08), (8, 0.5)] {
        let mut plant = realistic(seed, 0.0);
        plant.k0 = k0;
        let scale = (k0 / 0.17_f64).min(1.0);
        let mut cfg = configured();
        cfg.approach.force_threshold *= scale;
        cfg.estimator.init_force *= scale;
        cfg.estimator.contact_force_min *= scale;
        cfg.validate().unwrap();
        let g = Goal {
            f_d: goal().f_d * scale,
            duration: 20.0,
            ..goal()
        };
        let e = run_goal(cfg, &mut plant, Vector3::zeros(), g);
        eprintln!(
            "k0 {k0}: {} (true theta_c {:.4}, x_c {:.4})",
            e.message,
            plant.truth().theta_c,
            plant.truth().x_c
        );
        assert!(e.success, "k0 {k0}: {}", e.message);
        let tr = plant.truth();
        assert!(tr.in_contact, "k0 {k0}");
        assert!(
            (tr.theta_c - 0.3).abs() < 0.01,
            "k0 {k0}: theta_c {}",
            tr.theta_c
        );
        assert!((tr.x_c - 0.21).abs() < 0.002, "k0 {k0}: x_c {}", tr.x_c);
    }
}

#[test]
fn updates_skipped_for_good_are_a_fault_after_one_re_initialisation() {
    // |dx| (about 0.1 m) always under dx_min: every update is skipped.
    let mut cfg = configured();
    cfg.set("estimator.dx_min", &ParamValue::Double(0.3))
        .unwrap();
    let e = run(cfg, &mut realistic(6, 0.0), Vector3::zeros());
    assert_stopped(&e, &["updates skipped in a row"]);
}

/// The lock-up of the issue: an initialisation with a tiny `tau_e / f_ey`
/// puts `|dx|` under `dx_min`, and every update after is skipped. After
/// `health.skip_time` of them the filter starts again from the measurement
/// and updates again.
#[test]
fn a_locked_up_filter_re_initialises_from_the_measurement() {
    let cfg = configured();
    let mut est = Estimator::new(cfg.estimator.clone());
    est.set_health(&cfg.health);
    // skip_time (0.2 s) of skips 1 ms apart: 201 of them (the first at 0),
    // give or take one for the stamps' rounding (was max_skips = 200).
    let max_skips = (cfg.health.skip_time / DT).round() as usize + 1;
    // The parameters' diagonal noise (the estimator takes it as given).
    let e = &cfg.estimator;
    let mv = e.measurement_variance;
    let q = Matrix4::from_diagonal(&Vector4::new(
        e.torque_variance,
        mv[1],
        mv[2],
        e.height_variance,
    ));
    let good = Planar {
        xe: 0.3,
        ye: 0.03,
        theta_e: 0.75,
        fey: -1.0,
        fex: 0.0,
        tau_e: -0.1,
    };
    // The first contact's samples with almost no torque: dx = 1 mm.
    let bad = Planar {
        tau_e: -0.001,
        ..good
    };
    let mut t = 0.0;
    let mut status = UpdateStatus::NoSample;
    for _ in 0..est.init_samples() {
        status = est
            .step(
                t,
                &Vector3::zeros(),
                &bad,
                Some(DT),
                (&q, &nalgebra::Matrix4x6::zeros()),
            )
            .0;
        t += DT;
    }
    assert_eq!(status, UpdateStatus::Initialised);
    // Now the true torque: |dx| of the state is still 1 mm, the updates skip.
    let mut reinit_at = None;
    for k in 1..=max_skips + 5 {
        let (s, _) = est.step(
            t,
            &Vector3::zeros(),
            &good,
            Some(DT),
            (&q, &nalgebra::Matrix4x6::zeros()),
        );
        t += DT;
        if let UpdateStatus::Reinitialised(n) = s {
            reinit_at = Some((k, n));
            break;
        }
        assert!(matches!(s, UpdateStatus::Skipped(_)), "sample {k}: {s:?}");
    }
    let (k, n) = reinit_at.expect("re-initialised");
    assert!(
        k.abs_diff(max_skips) <= 1,
        "after {k} skips, {max_skips} expected"
    );
    assert_eq!(n, k as u64);
    assert!((est.state()[0] - (good.xe - good.tau_e / good.fey)).abs() < 1e-12);
    assert_eq!(est.counters().reinitialisations, 1);
    let (s, _) = est.step(
        t,
        &Vector3::zeros(),
        &good,
        Some(DT),
        (&q, &nalgebra::Matrix4x6::zeros()),
    );
    assert_eq!(s, UpdateStatus::Applied);
    assert_eq!(est.stuck(), None);
}
