//! Bad input to the library: each gives the documented error or a safe output
//! (zero twist), never a panic or a NaN.

mod common;

use common::Plant;
use compliant_pivot_core::ekf::{Ekf, EkfError, Skip};
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::measurement::Planar;
use compliant_pivot_core::model::Input as ModelInput;
use compliant_pivot_core::modes::{Events, Goal, GoalKind, Mode};
use compliant_pivot_core::params::Config;
use compliant_pivot_core::params::EstimatorConfig;
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::{
    AbortReason, FaultKind, GoalOutcome, GoalRefusal, Input, TareRefusal, UpdateStatus,
};
use nalgebra::{Isometry3, Matrix4, Vector4};

const DT: f64 = 0.001;

fn in_contact_plant() -> Plant {
    Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1)
}

/// An engine regulating on `plant`, 0.5 s into the goal.
fn regulating(plant: &mut Plant) -> (Engine, f64) {
    let mut e = Engine::new(Config::default());
    let t = regulate(&mut e, plant, 0.0);
    (e, t)
}

/// `e` from `t` on: 0.3 s on `plant` (past `init_time`), then 0.5 s into a regulation goal.
fn regulate(e: &mut Engine, plant: &mut Plant, mut t: f64) -> f64 {
    for _ in 0..300 {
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
    t
}

/// Steps `plant` from `t` until the tare in progress ends: the samples it
/// took and the time.
fn finish_tare(e: &mut Engine, plant: &mut Plant, mut t: f64) -> (usize, f64) {
    for n in 1..=100_000 {
        t += DT;
        if e.step(&plant.sample(t)).events.tare_done {
            return (n, t);
        }
    }
    panic!("the tare never ended");
}

/// An EKF initialised from one in-contact measurement, and that measurement.
fn initialised_ekf(cfg: compliant_pivot_core::params::EstimatorConfig) -> (Ekf, Planar) {
    let mut ekf = Ekf::new(cfg);
    let m = Planar {
        xe: 0.26,
        ye: 0.08,
        theta_e: 1.1,
        fey: -1.0,
        fex: 0.0,
        tau_e: -0.1,
    };
    ekf.initialise(
        &m,
        &nalgebra::Matrix4::zeros(),
        &nalgebra::Matrix4x6::zeros(),
    )
    .unwrap();
    (ekf, m)
}

/// The diagonal noise of one sample from the parameters (the old default of
/// `Ekf::update`).
fn noise(c: &EstimatorConfig) -> Matrix4<f64> {
    let mv = &c.measurement_variance;
    Matrix4::from_diagonal(&Vector4::new(
        c.torque_variance,
        mv[1],
        mv[2],
        c.height_variance,
    ))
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
        assert_eq!(out.report.fault, Some(FaultKind::NonFiniteInput));
        let (_, o) = out.events.ended.expect("goal aborted");
        assert_eq!(
            o,
            GoalOutcome::Aborted(AbortReason::Fault(FaultKind::NonFiniteInput))
        );
        // The next good sample clears the input fault, and the engine is idle.
        t += DT;
        let out = e.step(&plant.sample(t));
        assert_eq!(out.report.mode, Mode::Idle);
        assert!(out.twist.is_zero() && out.report.fault.is_none());
        assert_eq!(out.events.cleared, Some(FaultKind::NonFiniteInput));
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
    let c = Config::default().estimator;
    let (mut ekf, m) = initialised_ekf(c.clone());
    let before = *ekf.state();
    let zero = Planar {
        fey: 0.0,
        tau_e: 0.0,
        ..m
    };
    let info = ekf
        .update(&zero, &noise(&c), &nalgebra::Matrix4x6::zeros())
        .unwrap();
    assert_eq!(info.skipped, Some(Skip::NoContact));
    assert_eq!(*ekf.state(), before);
    assert_eq!(
        ekf.initialise(
            &zero,
            &nalgebra::Matrix4::zeros(),
            &nalgebra::Matrix4x6::zeros()
        ),
        Err(Skip::NoContact)
    );
}

#[test]
fn dx_near_zero_is_skipped_and_prediction_stays_finite() {
    let c = Config::default().estimator;
    let (mut ekf, m) = initialised_ekf(c.clone());
    let xc = ekf.state()[0];
    // The grasp point right above the contact point: dx = 0.
    let at = Planar { xe: xc, ..m };
    assert_eq!(
        ekf.update(&at, &noise(&c), &nalgebra::Matrix4x6::zeros())
            .unwrap()
            .skipped,
        Some(Skip::NearSingularity)
    );
    ekf.predict(&ModelInput::new(0.0, 0.1, 0.05), xc, DT)
        .unwrap();
    assert!(ekf.state().iter().all(|c| c.is_finite()));
    assert!(ekf.covariance().cholesky().is_some());
}

#[test]
fn the_ekf_rejects_non_finite_values_with_an_error() {
    let c = Config::default().estimator;
    let (mut ekf, m) = initialised_ekf(c.clone());
    let before = *ekf.state();
    assert_eq!(
        ekf.update(
            &Planar {
                tau_e: f64::NAN,
                ..m
            },
            &noise(&c),
            &nalgebra::Matrix4x6::zeros()
        ),
        Err(EkfError::NonFinite("measurement"))
    );
    // The noise is an input too: a non-finite one is refused the same way.
    for bad in [f64::NAN, f64::INFINITY] {
        let mut q = noise(&c);
        q[(0, 2)] = bad;
        assert_eq!(
            ekf.update(&m, &q, &nalgebra::Matrix4x6::zeros()),
            Err(EkfError::NonFinite("measurement noise"))
        );
    }
    // ... but only where an update would use it: with no contact the sample
    // is skipped first (the ratio form's noise divides by f_ey = 0).
    let mut nan = noise(&c);
    nan[(0, 0)] = f64::NAN;
    let none = Planar { fey: 0.0, ..m };
    assert_eq!(
        ekf.update(&none, &nan, &nalgebra::Matrix4x6::zeros())
            .unwrap()
            .skipped,
        Some(compliant_pivot_core::ekf::Skip::NoContact)
    );
    assert_eq!(
        ekf.predict(&ModelInput::new(f64::NAN, 0.0, 0.0), 0.26, DT),
        Err(EkfError::NonFinite("input"))
    );
    assert_eq!(
        ekf.predict(&ModelInput::zeros(), 0.26, 0.0),
        Err(EkfError::BadStep(0.0))
    );
    assert_eq!(
        ekf.predict(&ModelInput::zeros(), 0.26, -DT),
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
    assert_eq!(e.start_goal(g), Err(GoalRefusal::NoMeasurement));
    // Out of contact, no approach asked.
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.2, 1.1);
    e.step(&plant.sample(0.0));
    let no_approach = Goal {
        approach: false,
        ..g
    };
    assert_eq!(e.start_goal(no_approach), Err(GoalRefusal::NotInContact));
    assert_eq!(
        e.start_goal(Goal { duration: 0.0, ..g }),
        Err(GoalRefusal::DurationNotPositive(0.0))
    );
    assert_eq!(
        e.start_goal(Goal { f_d: 0.5, ..g }),
        Err(GoalRefusal::ForceOutOfRange(0.5))
    );
    assert_eq!(
        e.start_goal(Goal { theta_d: 1.6, ..g }),
        Err(GoalRefusal::ThetaOutOfRange(1.6))
    );
    assert_eq!(
        e.start_goal(Goal { x_d: f64::NAN, ..g }),
        Err(GoalRefusal::NonFinite)
    );
    let ticket = e.start_goal(g).unwrap();
    assert_eq!(e.active_goal(), Some(ticket));
    assert_eq!(e.start_goal(g), Err(GoalRefusal::Busy));
    let stale = FaultKind::Stale {
        input: Input::Wrench,
        age: 0.2,
        timeout: 0.05,
    };
    let ev = e.raise_fault(stale);
    assert_eq!(
        ev.ended,
        Some((ticket, GoalOutcome::Aborted(AbortReason::Fault(stale))))
    );
    assert_eq!(
        ev.ended.unwrap().1.to_string(),
        "aborted: wrench stale: last 200 ms ago (timeouts.wrench 50 ms)"
    );
    assert_eq!(e.start_goal(g), Err(GoalRefusal::Faulted(stale)));
    let out = e.step(&plant.sample(0.001));
    assert!(out.twist.is_zero() && out.report.mode == Mode::Fault);
    assert_eq!(
        out.events.cleared, None,
        "a good sample does not clear a stale input"
    );
    assert_eq!(e.inputs_fresh().cleared, Some(stale));
    e.start_goal(g).unwrap();
}

#[test]
fn stop_cancel_and_tare_rules() {
    // Never tared: the reading's size is no evidence of contact (a fresh
    // sensor's offset can fake one), so a tare is accepted even in contact
    // once the goal has stopped; only a goal refuses it.
    let mut plant = in_contact_plant();
    let (mut e, t) = regulating(&mut plant);
    assert_eq!(e.tare(), Err(TareRefusal::GoalActive));
    let (_, o) = e.stop().ended.expect("the goal ends");
    assert_eq!(o, GoalOutcome::Aborted(AbortReason::Stopped));
    assert_eq!(o.to_string(), "stopped by ~/stop");
    let out = e.step(&plant.sample(t));
    assert!(out.twist.is_zero() && e.mode() == Mode::Idle);
    assert!(!e.health().tared);
    assert_eq!(e.tare(), Ok(()));

    // Tared in free space, then in a contact that passed its first-contact
    // check: refused in contact (new: the refusal needs a tare before).
    let mut plant = in_contact_plant();
    let (xe, ye, th) = plant.planar();
    plant.set_planar(xe, 0.3, th);
    let mut e = Engine::new(Config::default());
    e.step(&plant.sample(0.0));
    e.tare().unwrap();
    let (_, t) = finish_tare(&mut e, &mut plant, 0.0);
    assert!(e.health().tared);
    plant.set_planar(xe, ye, th);
    let t = regulate(&mut e, &mut plant, t);
    assert_eq!(e.tare(), Err(TareRefusal::GoalActive));
    e.stop();
    let out = e.step(&plant.sample(t));
    assert!(out.twist.is_zero() && e.mode() == Mode::Idle);
    assert!(matches!(e.tare(), Err(TareRefusal::InContact(_))));
    assert_eq!(e.cancel_goal(), Events::default());
    // Lifted clear, a tare is accepted and completes after sensor.tare_time
    // of stamps (was sensor.tare_samples samples).
    plant.set_planar(xe, 0.3, th);
    let mut t = t;
    for _ in 0..200 {
        t += DT;
        e.step(&plant.sample(t));
    }
    e.tare().unwrap();
    assert!(e.taring());
    let (n, _) = finish_tare(&mut e, &mut plant, t);
    let expected = (Config::default().sensor.tare_time / DT).round() as usize + 1;
    assert!(
        n.abs_diff(expected) <= 1,
        "{n} samples, {expected} expected"
    );
    assert!(!e.taring() && e.health().tared);
    assert!(matches!(e.last_tare(), Some(Ok(_))), "{:?}", e.last_tare());
}

#[test]
fn repeated_stamps_do_not_move_the_robot() {
    let mut plant = in_contact_plant();
    let (mut e, t) = regulating(&mut plant);
    let s = plant.sample(t - DT);
    let out = e.step(&s);
    assert!(out.twist.is_zero());
    assert_eq!(out.report.update, UpdateStatus::StampNotAfterPrevious);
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
        if let Some((_, o)) = out.events.ended {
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
    assert_eq!(o, GoalOutcome::Aborted(AbortReason::ApproachTimeout(0.5)));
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
        cfg.stiffness_noise_density = 1e-3;
        let (mut ekf, m) = initialised_ekf(cfg.clone());
        // Measurements that pull Ks away (a stiffer spring than assumed).
        let stiff = Planar { theta_e: 0.9, ..m };
        for _ in 0..3000 {
            ekf.predict(&ModelInput::zeros(), stiff.xe, DT).unwrap();
            ekf.update(&stiff, &noise(&cfg), &nalgebra::Matrix4x6::zeros())
                .unwrap();
        }
        let learnt = ekf.state()[3];
        assert!(
            (learnt - cfg.ks_initial).abs() > 0.005,
            "Ks did not move: {learnt}"
        );
        ekf.reset();
        ekf.initialise(
            &m,
            &nalgebra::Matrix4::zeros(),
            &nalgebra::Matrix4x6::zeros(),
        )
        .unwrap();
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
    // The tare is sensor.tare_time of stamps now: that many samples at 1 kHz.
    let n = (Config::default().sensor.tare_time / DT).round() as usize;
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
