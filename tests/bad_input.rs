//! Bad input to the library: each gives the documented error or a safe output
//! (zero twist), never a panic or a NaN.

mod common;

use common::Plant;
use compliant_pivot::ekf::{Ekf, EkfError, Skip};
use compliant_pivot::engine::{Engine, Goal, GoalKind, Mode, Output, Sample};
use compliant_pivot::measurement::Planar;
use compliant_pivot::model::Input;
use compliant_pivot::params::Config;
use nalgebra::Isometry3;

const DT: f64 = 0.001;

fn in_contact_plant() -> Plant {
    Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1)
}

/// An engine regulating on `plant`, 0.5 s into the goal.
fn regulating(plant: &mut Plant) -> (Engine, f64) {
    let mut e = Engine::new(Config::default());
    let mut t = 0.0;
    for _ in 0..100 {
        e.step(&plant.sample(t));
        t += DT;
    }
    assert!(e.report().initialised, "{:?}", e.report());
    let g = Goal {
        kind: GoalKind::Regulate,
        approach: false,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 10.0,
    };
    e.start_goal(g).unwrap();
    for _ in 0..500 {
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        t += DT;
    }
    assert_eq!(e.mode(), Mode::Regulate);
    (e, t)
}

/// An EKF initialised from one in-contact measurement, and that measurement.
fn initialised_ekf(cfg: compliant_pivot::params::EstimatorConfig) -> (Ekf, Planar) {
    let mut ekf = Ekf::new(cfg);
    let m = Planar {
        xe: 0.26,
        ye: 0.08,
        theta_e: 1.1,
        fey: -1.0,
        fex: 0.0,
        tau_e: -0.1,
    };
    ekf.initialise(&m).unwrap();
    (ekf, m)
}

fn all_finite(out: &Output) -> bool {
    let r = &out.report;
    [
        r.x_c, r.theta_c, r.f_c, r.k_s, r.x_e, r.y_e, r.theta_e, r.f_e, r.tau_e, r.nis,
    ]
    .iter()
    .chain(r.covariance.iter())
    .chain(r.innovation.iter())
    .chain(r.command.iter())
    .chain(out.twist.linear.iter())
    .chain(out.twist.angular.iter())
    .all(|c| c.is_finite())
}

#[test]
fn nan_or_inf_wrench_faults_with_zero_twist_and_no_nan_out() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut plant = in_contact_plant();
        let (mut e, mut t) = regulating(&mut plant);
        let mut s = plant.sample(t);
        s.wrench.force.z = bad;
        let out = e.step(&s);
        assert!(out.twist.is_zero());
        assert!(all_finite(&out), "{:?}", out.report);
        assert_eq!(out.report.mode, Mode::Fault);
        assert!(
            out.report.fault.contains("non-finite"),
            "{}",
            out.report.fault
        );
        let o = e.take_outcome().expect("goal aborted");
        assert!(!o.success && o.message.contains("non-finite"));
        // The next good sample clears the input fault, and the engine is idle.
        t += DT;
        let out = e.step(&plant.sample(t));
        assert_eq!(out.report.mode, Mode::Idle);
        assert!(out.twist.is_zero() && out.report.fault.is_empty());
    }
}

#[test]
fn nan_pose_and_stamp_are_faults_too() {
    let mut plant = in_contact_plant();
    let (mut e, t) = regulating(&mut plant);
    let mut s = plant.sample(t);
    s.ee_pose.translation.vector.x = f64::NAN;
    let out = e.step(&s);
    assert!(out.twist.is_zero() && all_finite(&out) && out.report.mode == Mode::Fault);
    let mut s: Sample = plant.sample(t + DT);
    s.stamp = f64::NAN;
    let out = e.step(&s);
    assert!(out.twist.is_zero() && all_finite(&out));
}

#[test]
fn zero_normal_force_skips_the_update_instead_of_dividing_by_it() {
    let (mut ekf, m) = initialised_ekf(Config::default().estimator);
    let before = *ekf.state();
    let zero = Planar {
        fey: 0.0,
        tau_e: 0.0,
        ..m
    };
    let info = ekf.update(&zero, DT).unwrap();
    assert_eq!(info.skipped, Some(Skip::NoContact));
    assert_eq!(*ekf.state(), before);
    assert_eq!(ekf.initialise(&zero), Err(Skip::NoContact));
}

#[test]
fn dx_near_zero_is_skipped_and_prediction_stays_finite() {
    let (mut ekf, m) = initialised_ekf(Config::default().estimator);
    let xc = ekf.state()[0];
    // The grasp point right above the contact point: dx = 0.
    let at = Planar { xe: xc, ..m };
    assert_eq!(
        ekf.update(&at, DT).unwrap().skipped,
        Some(Skip::NearSingularity)
    );
    ekf.predict(&Input::new(0.0, 0.1, 0.05), xc, DT).unwrap();
    assert!(ekf.state().iter().all(|c| c.is_finite()));
    assert!(ekf.covariance().cholesky().is_some());
}

#[test]
fn the_ekf_rejects_non_finite_values_with_an_error() {
    let (mut ekf, m) = initialised_ekf(Config::default().estimator);
    let before = *ekf.state();
    assert_eq!(
        ekf.update(
            &Planar {
                tau_e: f64::NAN,
                ..m
            },
            DT
        ),
        Err(EkfError::NonFinite("measurement"))
    );
    assert_eq!(
        ekf.predict(&Input::new(f64::NAN, 0.0, 0.0), 0.26, DT),
        Err(EkfError::NonFinite("input"))
    );
    assert_eq!(
        ekf.predict(&Input::zeros(), 0.26, 0.0),
        Err(EkfError::BadStep(0.0))
    );
    assert_eq!(
        ekf.predict(&Input::zeros(), 0.26, -DT),
        Err(EkfError::BadStep(-DT))
    );
    assert_eq!(*ekf.state(), before);
}

#[test]
fn goals_are_refused_with_a_reason() {
    let mut e = Engine::new(Config::default());
    let g = Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 5.0,
    };
    assert!(e.start_goal(g).unwrap_err().contains("no measurement yet"));
    // Out of contact, no approach asked.
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.2, 1.1);
    e.step(&plant.sample(0.0));
    let no_approach = Goal {
        approach: false,
        ..g
    };
    assert!(
        e.start_goal(no_approach)
            .unwrap_err()
            .contains("not in contact")
    );
    assert!(
        e.start_goal(Goal { duration: 0.0, ..g })
            .unwrap_err()
            .contains("duration")
    );
    assert!(
        e.start_goal(Goal { f_d: 0.5, ..g })
            .unwrap_err()
            .contains("f_d")
    );
    assert!(
        e.start_goal(Goal { theta_d: 1.6, ..g })
            .unwrap_err()
            .contains("theta_d")
    );
    assert!(
        e.start_goal(Goal { x_d: f64::NAN, ..g })
            .unwrap_err()
            .contains("finite")
    );
    e.start_goal(g).unwrap();
    assert!(e.start_goal(g).unwrap_err().contains("already active"));
    e.fault("wrench stale (0.2 s)");
    assert_eq!(
        e.take_outcome().unwrap().message,
        "aborted: wrench stale (0.2 s)"
    );
    assert!(e.start_goal(g).unwrap_err().contains("faulted"));
    let out = e.step(&plant.sample(0.001));
    assert!(out.twist.is_zero() && out.report.mode == Mode::Fault);
    e.clear_fault();
    e.start_goal(g).unwrap();
}

#[test]
fn stop_cancel_and_tare_rules() {
    let mut plant = in_contact_plant();
    let (mut e, t) = regulating(&mut plant);
    assert!(e.tare().unwrap_err().contains("goal is active"));
    e.stop();
    assert_eq!(e.take_outcome().unwrap().message, "stopped by ~/stop");
    let out = e.step(&plant.sample(t));
    assert!(out.twist.is_zero() && e.mode() == Mode::Idle);
    assert!(e.tare().unwrap_err().contains("in contact"));
    assert!(e.cancel_goal().is_none());
    // Lifted clear, a tare is accepted and completes after tare_samples.
    let (xe, _, th) = plant.planar();
    plant.set_planar(xe, 0.3, th);
    let mut t = t;
    for _ in 0..200 {
        t += DT;
        e.step(&plant.sample(t));
    }
    e.tare().unwrap();
    assert!(e.taring());
    for _ in 0..Config::default().sensor.tare_samples {
        t += DT;
        e.step(&plant.sample(t));
    }
    assert!(!e.taring() && e.health().tared);
}

#[test]
fn repeated_stamps_do_not_move_the_robot() {
    let mut plant = in_contact_plant();
    let (mut e, t) = regulating(&mut plant);
    let s = plant.sample(t - DT);
    let out = e.step(&s);
    assert!(out.twist.is_zero());
    assert!(out.report.update.contains("stamp"));
}

#[test]
fn an_approach_that_finds_nothing_times_out_with_zero_twist() {
    let mut cfg = Config::default();
    cfg.approach.timeout = 0.5;
    let mut e = Engine::new(cfg);
    // Far above the table: 0.5 s at 1 cm/s cannot reach it.
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.4, 1.1);
    let mut t = 0.0;
    e.step(&plant.sample(t));
    let g = Goal {
        kind: GoalKind::Pivot,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 5.0,
    };
    e.start_goal(g).unwrap();
    let mut moved = false;
    let mut outcome = None;
    for _ in 0..1000 {
        t += DT;
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        if let Some(o) = e.take_outcome() {
            outcome = Some(o);
        }
        if outcome.is_some() {
            assert!(out.twist.is_zero());
        } else {
            moved |= out.twist.linear.z < 0.0;
        }
    }
    assert!(moved, "the approach never moved down");
    let o = outcome.expect("approach timed out");
    assert!(
        !o.success && o.message.contains("no contact"),
        "{}",
        o.message
    );
    assert_eq!(e.mode(), Mode::Idle);
}

/// A new contact starts from `ks_initial` (the paper's protocol, and safe for a
/// new grasp) unless `keep_ks` says the grasp is the same.
#[test]
fn ks_restarts_at_a_new_contact_unless_kept() {
    for keep in [false, true] {
        let mut cfg = Config::default().estimator;
        cfg.adapt_stiffness = true;
        cfg.keep_ks = keep;
        cfg.stiffness_noise = 1e-3;
        let (mut ekf, m) = initialised_ekf(cfg.clone());
        // Measurements that pull Ks away (a stiffer spring than assumed).
        let stiff = Planar { theta_e: 0.9, ..m };
        for _ in 0..3000 {
            ekf.predict(&Input::zeros(), stiff.xe, DT).unwrap();
            ekf.update(&stiff, DT).unwrap();
        }
        let learnt = ekf.state()[3];
        assert!(
            (learnt - cfg.ks_initial).abs() > 0.005,
            "Ks did not move: {learnt}"
        );
        ekf.reset();
        ekf.initialise(&m).unwrap();
        let expected = if keep { learnt } else { cfg.ks_initial };
        assert_eq!(ekf.state()[3], expected, "keep_ks = {keep}");
    }
}

/// A goal sent right after `~/tare` is accepted and waits, still, until the
/// bias is in; then the approach starts (no race between the two).
#[test]
fn a_goal_during_a_tare_waits_for_it() {
    let mut e = Engine::new(Config::default());
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.2, 1.1);
    let mut t = 0.0;
    e.step(&plant.sample(t));
    e.tare().unwrap();
    let g = Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 5.0,
    };
    e.start_goal(g).unwrap();
    let n = Config::default().sensor.tare_samples;
    for i in 0..n + 50 {
        t += DT;
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        if i + 1 < n {
            assert!(e.taring());
            assert!(out.twist.linear.z.abs() < 1e-9, "moved during the tare");
        }
    }
    assert!(!e.taring() && e.health().tared);
    let out = e.step(&plant.sample(t + DT));
    assert!(
        out.twist.linear.z < -0.005,
        "the approach did not start: {:?}",
        out.twist
    );
}
