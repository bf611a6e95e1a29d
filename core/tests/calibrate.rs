//! The calibration in closed loop on the mock PR2's physics (sim crate), in
//! simulated time: a nominal grasp calibrates within its uncertainty; a
//! cancel gives a zero twist at the next output; a calibration that fails
//! its own checks changes nothing and says why.

mod sim_plant;

use compliant_pivot_core::calibrate::{
    CalibrationFailure, CalibrationRequest, CheckFailure, Phase, gravity::GravityError,
};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::Mode;
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::status::AbortReason;
use sim_plant::{Plant, Truth};

fn tool_truth() -> Truth {
    Truth {
        theta_0: 0.08,
        k0: 0.3,
        c3: 0.0,
        tool_mass: 0.4,
        tool_com_ee: [0.02, 0.01, -0.015],
        bias_force: [0.6, -0.4, 1.1],
        bias_torque: [0.02, -0.015, 0.01],
    }
}

#[test]
fn a_nominal_grasp_calibrates_within_its_uncertainty() {
    let truth = tool_truth();
    let mut plant = Plant::new(truth.physics(1));
    let mut engine = Engine::new(Config::default());
    let c = sim_plant::calibrate(&mut engine, &mut plant, CalibrationRequest::default(), 90.0)
        .expect("the calibration ends");
    let r = match c.end {
        Ok(r) => r,
        Err(e) => panic!("{e}"),
    };
    assert!(c.time < 60.0, "{} s", c.time);
    // The estimator waits while the compensation it uses is measured: no
    // estimate from the old one, no lifecycle line at each touch.
    assert_eq!(c.estimated, 0, "samples estimated during the calibration");
    assert_eq!(c.lifecycle_changes, 0, "lifecycle transitions");
    let within = |name: &str, got: f64, std: f64, want: f64| {
        assert!(
            (got - want).abs() <= 4.0 * std && std > 0.0,
            "{name}: {got} ± {std}, truth {want}"
        );
    };
    within("theta_0", r.theta_0.value, r.theta_0.std, truth.theta_0);
    within("K_s", r.ks_secant.value, r.ks_secant.std, truth.k0);
    within(
        "tool_mass",
        r.tool_mass.value,
        r.tool_mass.std,
        truth.tool_mass,
    );
    let com = r.tool_com.expect("a tool of 0.4 kg has a centre of mass");
    let want = truth.tool_com_sensor();
    for k in 0..3 {
        within("tool_com", com[k].value, com[k].std, want[k]);
    }
    for k in 0..3 {
        within("bias", r.bias[k].value, r.bias[k].std, truth.bias_force[k]);
        within(
            "bias",
            r.bias[3 + k].value,
            r.bias[3 + k].std,
            truth.bias_torque[k],
        );
    }
    // Applied: the engine's configuration holds the values.
    let cfg = engine.config();
    assert_eq!(cfg.estimator.theta_0, r.theta_0.value);
    assert_eq!(cfg.estimator.ks_initial, r.ks_secant.value);
    assert_eq!(cfg.sensor.tool_mass, r.tool_mass.value);
    // Inside the envelope's speeds throughout.
    let s = &cfg.safety;
    assert!(
        c.max_speed.0 <= s.max_linear_speed + 1e-12 && c.max_speed.1 <= s.max_angular_speed + 1e-12
    );
}

#[test]
fn a_cancel_gives_a_zero_twist_at_the_next_output() {
    let mut plant = Plant::new(tool_truth().physics(2));
    let mut engine = Engine::new(Config::default());
    for _ in 0..20 {
        plant.tick(&mut engine);
    }
    let before = engine.config().clone();
    let ticket = engine
        .start_calibration(CalibrationRequest::default())
        .unwrap();
    assert_eq!(engine.mode(), Mode::Calibrate);
    // Into the first turn, while the hand is moving.
    let mut moving = false;
    for _ in 0..6000 {
        let out = plant.tick(&mut engine);
        if !out.twist.is_zero() && out.twist.angular.norm() > 0.05 {
            moving = true;
            break;
        }
    }
    assert!(moving, "the calibration turns the hand");
    let ev = engine.cancel_goal();
    assert_eq!(ev.ended.map(|e| e.0), Some(ticket));
    let out = plant.tick(&mut engine);
    assert!(out.twist.is_zero(), "{:?}", out.twist);
    assert_eq!(
        engine.last_calibration(),
        Some(&Err(CalibrationFailure::Aborted(AbortReason::Cancelled)))
    );
    assert_eq!(engine.config(), &before, "nothing changed");
    assert_eq!(engine.mode(), Mode::Idle);
}

#[test]
fn a_degenerate_calibration_changes_nothing_and_says_why() {
    let mut plant = Plant::new(tool_truth().physics(3));
    let mut engine = Engine::new(Config::default());
    let before = engine.config().clone();
    // Turns too small to tell the gravity directions apart.
    let req = CalibrationRequest {
        rotation_angle: 0.01,
        min_spread: 0.05,
        ..CalibrationRequest::default()
    };
    let c = sim_plant::calibrate(&mut engine, &mut plant, req, 60.0).expect("ends");
    match c.end {
        Err(CalibrationFailure::Check(CheckFailure::Gravity(GravityError::Coplanar {
            spread,
            min,
        }))) => assert!(spread < min),
        other => panic!("{other:?}"),
    }
    assert_eq!(engine.config(), &before, "nothing changed");
    assert!(engine.calibration_feedback().is_none());
    let msg = c.end.unwrap_err().to_string();
    assert!(
        msg.contains("coplanar") && msg.contains("nothing changed"),
        "{msg}"
    );
}

/// A fault during a calibration ends it as it ends any goal: zero twist at
/// once, nothing changed, the fault named; and a calibration is refused
/// while a goal runs.
#[test]
fn a_fault_aborts_the_calibration_and_a_busy_engine_refuses_one() {
    use compliant_pivot_core::calibrate::CalibrationRefusal;
    use compliant_pivot_core::status::FaultKind;
    let mut plant = Plant::new(tool_truth().physics(4));
    let mut engine = Engine::new(Config::default());
    for _ in 0..20 {
        plant.tick(&mut engine);
    }
    let before = engine.config().clone();
    let ticket = engine
        .start_calibration(CalibrationRequest::default())
        .unwrap();
    assert_eq!(
        engine.start_calibration(CalibrationRequest::default()),
        Err(CalibrationRefusal::Busy)
    );
    for _ in 0..3000 {
        plant.tick(&mut engine);
    }
    assert!(!plant.held.is_zero(), "turning the hand");
    let mut s = plant.sample();
    s.stamp += 0.001;
    s.wrench.force.x = f64::NAN;
    let out = engine.step(&s);
    assert!(out.twist.is_zero());
    assert_eq!(
        out.events.ended,
        Some((
            ticket,
            compliant_pivot_core::status::GoalOutcome::Aborted(AbortReason::Fault(
                FaultKind::NonFiniteInput
            ))
        ))
    );
    assert_eq!(
        engine.last_calibration(),
        Some(&Err(CalibrationFailure::Aborted(AbortReason::Fault(
            FaultKind::NonFiniteInput
        ))))
    );
    assert_eq!(engine.config(), &before);
    // `~/stop` on a new one: zero at once.
    plant.held = Default::default();
    for _ in 0..5 {
        plant.tick(&mut engine);
    }
    let t2 = engine
        .start_calibration(CalibrationRequest::default())
        .unwrap();
    for _ in 0..3000 {
        plant.tick(&mut engine);
    }
    assert_eq!(engine.stop().ended.map(|e| e.0), Some(t2));
    assert!(plant.tick(&mut engine).twist.is_zero());
    assert_eq!(
        engine.last_calibration(),
        Some(&Err(CalibrationFailure::Aborted(AbortReason::Stopped)))
    );
}

/// The calibration's twist goes through the same final limiter as any
/// goal's: with the envelope's speeds a quarter of the calibration's own,
/// every twist stays inside them, and the calibration still ends well.
#[test]
fn the_final_limiter_bounds_the_calibration() {
    use compliant_pivot_core::params::ParamValue;
    let truth = tool_truth();
    let mut plant = Plant::new(truth.physics(5));
    let mut cfg = Config::default();
    cfg.set("safety.max_angular_speed", &ParamValue::Double(0.05))
        .unwrap();
    cfg.set("safety.max_linear_speed", &ParamValue::Double(0.003))
        .unwrap();
    let mut engine = Engine::new(cfg);
    let c = sim_plant::calibrate(
        &mut engine,
        &mut plant,
        CalibrationRequest {
            timeout: 200.0,
            press_timeout: 40.0,
            ..CalibrationRequest::default()
        },
        250.0,
    )
    .expect("ends");
    assert!(c.max_speed.0 <= 0.003 + 1e-12, "{:?}", c.max_speed);
    assert!(c.max_speed.1 <= 0.05 + 1e-12, "{:?}", c.max_speed);
    let r = c.end.unwrap_or_else(|e| panic!("{e}"));
    assert!(
        (r.theta_0.value - truth.theta_0).abs() <= 4.0 * r.theta_0.std,
        "{r:?}"
    );
}

/// The excitation holds every level twice: rising at the start's hand
/// angle, then falling with the hand turned by `contact_turn` the way that
/// lowers the tip; the levels' pushes as asked.
#[test]
fn the_excitation_holds_a_second_set_with_the_hand_turned() {
    let mut plant = Plant::new(tool_truth().physics(3));
    let mut engine = Engine::new(Config::default());
    for _ in 0..20 {
        plant.tick(&mut engine);
    }
    let req = CalibrationRequest::default();
    let n = req.force_levels.len();
    let ticket = engine.start_calibration(req.clone()).unwrap();
    // Each level's hand angle and push at its first held sample.
    let mut held: Vec<Option<(f64, f64)>> = vec![None; 2 * n];
    let mut ended = false;
    for _ in 0..90_000 {
        let out = plant.tick(&mut engine);
        if let Some(f) = engine.calibration_feedback()
            && let Phase::Excite {
                index,
                of,
                holding: true,
            } = f.phase
        {
            assert_eq!(of, 2 * n);
            let t = plant.truth();
            held[index].get_or_insert((t.theta_e, -t.f_c));
        }
        if out.events.ended.map(|e| e.0) == Some(ticket) {
            ended = true;
            break;
        }
    }
    assert!(ended);
    assert!(engine.last_calibration().unwrap().is_ok());
    let held: Vec<(f64, f64)> = held.into_iter().map(|h| h.expect("held")).collect();
    let a0 = held[0].0;
    for (k, &(angle, push)) in held.iter().enumerate() {
        let (want_angle, want_push) = if k < n {
            (a0, req.force_levels[k])
        } else {
            (a0 + req.contact_turn, req.force_levels[2 * n - 1 - k])
        };
        assert!(
            (angle - want_angle).abs() < 0.015,
            "level {k}: hand at {angle}"
        );
        assert!((push - want_push).abs() < 0.2, "level {k}: push {push}");
    }
}

/// The mount told 5 cm wrong along the tool's x.
fn lever_config() -> Config {
    let mut cfg = Config::default();
    let t = cfg.sensor.translation;
    cfg.set(
        "sensor.translation",
        &ParamValue::DoubleArray(vec![t.x + 0.05, t.y, t.z]),
    )
    .unwrap();
    cfg
}

fn lever_truth() -> Truth {
    Truth {
        theta_0: 0.05,
        tool_mass: 0.0,
        ..tool_truth()
    }
}

/// A lever error 5 cm: with the hand turned between the sets it is
/// corrected, theta_0 within its std; on one hand angle (the motion before
/// the turn) a run is refused rather than calibrated wrong: no run ends
/// with theta_0 beyond 4 std of the truth.
#[test]
fn a_lever_error_is_corrected_or_refused_never_calibrated_wrong() {
    let one_angle = CalibrationRequest {
        contact_turn: 0.0,
        force_levels: vec![0.4, 0.6, 0.8, 1.0, 1.2, 1.4],
        ..CalibrationRequest::default()
    };
    let mut refused = 0;
    for (seed, req) in (0..3)
        .map(|s| (s, CalibrationRequest::default()))
        .chain((0..8).map(|s| (s, one_angle.clone())))
    {
        let mut plant = Plant::new(lever_truth().physics(seed));
        let mut engine = Engine::new(lever_config());
        let c = sim_plant::calibrate(&mut engine, &mut plant, req.clone(), 90.0).unwrap();
        let turned = req.contact_turn > 0.0;
        match c.end {
            Ok(r) => {
                let z = (r.theta_0.value - 0.05) / r.theta_0.std;
                assert!(z.abs() < 4.0, "seed {seed} turned {turned}: z {z}");
                let lever = r.lever.unwrap();
                let t = lever.corrected_translation;
                assert!(t.is_some() || !turned, "seed {seed}: {lever:?}");
                if let Some(t) = t {
                    let sd = lever.delta.std / r.working_point.1.cos();
                    assert!((t.x + 0.18).abs() < 4.0 * sd, "seed {seed}: {t:?} ± {sd}");
                }
            }
            Err(e) => {
                assert!(!turned, "seed {seed}: {e}");
                refused += 1;
            }
        }
    }
    assert!(
        refused > 0,
        "one hand angle cannot tell a lever error apart"
    );
}

/// A grasp too soft to push the top levels above the envelope's floor
/// (0.17 N m/rad): the pressing goes on at the floor to the turned set,
/// which holds each push higher, and the fit has the levels it got (on
/// this seed 0.4 and 0.7 N in each set, 39.7 s).
#[test]
fn a_soft_grasp_at_the_floor_goes_on_to_the_turned_set() {
    let truth = Truth {
        k0: 0.17,
        tool_mass: 0.0,
        ..tool_truth()
    };
    let mut plant = Plant::new(truth.physics(4));
    let mut engine = Engine::new(Config::default());
    for _ in 0..20 {
        plant.tick(&mut engine);
    }
    let n = CalibrationRequest::default().force_levels.len();
    let ticket = engine
        .start_calibration(CalibrationRequest::default())
        .unwrap();
    let mut held = vec![false; 2 * n];
    let (t0, mut time) = (plant.phys.time, f64::INFINITY);
    for _ in 0..90_000 {
        let out = plant.tick(&mut engine);
        if let Some(f) = engine.calibration_feedback()
            && let Phase::Excite { index, holding, .. } = f.phase
        {
            held[index] |= holding;
        }
        if out.events.ended.map(|e| e.0) == Some(ticket) {
            time = plant.phys.time - t0;
            break;
        }
    }
    let r = match engine.last_calibration() {
        Some(Ok(r)) => r,
        other => panic!("{other:?}"),
    };
    assert!(time < 60.0, "{time} s");
    assert!(
        !held[..n].iter().all(|&h| h),
        "the floor stops the first set: {held:?}"
    );
    assert!(
        held[n..].iter().any(|&h| h),
        "the turned set is held: {held:?}"
    );
    let z = (r.theta_0.value - truth.theta_0) / r.theta_0.std;
    assert!(z.abs() < 4.0, "theta_0 {:?}", r.theta_0);
}
