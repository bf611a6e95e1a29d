//! The engine's small API, call by call: its configuration, the standing
//! fault, cancel and shutdown as events, the tare's contact rule at its
//! threshold, and a non-finite rotation refused like a non-finite position.

mod common;

use common::Plant;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::Config;
use compliant_pivot_core::status::{AbortReason, FaultKind, GoalOutcome, TareRefusal};
use nalgebra::{Isometry3, Quaternion, UnitQuaternion};

const DT: f64 = 0.001;

fn goal() -> Goal {
    Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 5.0,
    }
}

#[test]
fn the_config_is_the_one_given_and_the_fault_is_reported() {
    let mut cfg = Config::default();
    cfg.approach.speed = 0.02;
    let mut e = Engine::new(cfg.clone());
    assert_eq!(e.config(), &cfg);
    assert_eq!(e.standing_fault(), None);
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    let mut s = plant.sample(0.0);
    // A non-finite rotation alone is refused like a non-finite position.
    s.ee_pose.rotation = UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    let out = e.step(&s);
    assert_eq!(out.events.raised, Some(FaultKind::NonFiniteInput));
    assert_eq!(e.standing_fault(), Some(FaultKind::NonFiniteInput));
    assert_eq!(e.mode(), Mode::Fault);
    e.step(&plant.sample(DT));
    assert_eq!(e.standing_fault(), None);
}

#[test]
fn cancel_and_shutdown_end_the_goal_with_their_reason() {
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    let mut e = Engine::new(Config::default());
    e.step(&plant.sample(0.0));
    let t = e.start_goal(goal()).unwrap();
    assert_eq!(
        e.cancel_goal().ended,
        Some((t, GoalOutcome::Aborted(AbortReason::Cancelled)))
    );
    let t = e.start_goal(goal()).unwrap();
    assert_eq!(
        e.shutdown().ended,
        Some((t, GoalOutcome::Aborted(AbortReason::ShuttingDown)))
    );
    assert_eq!(e.mode(), Mode::Idle);
}

#[test]
fn a_tare_is_refused_at_the_contact_threshold_and_accepted_below_it() {
    let cfg = Config::default();
    let threshold = cfg.approach.force_threshold;
    // Out of contact, not initialised; a raw push on the sensor along the
    // normal (no tool mass, identity mounts: -F_z of the sensor is -fey).
    let push = |f: f64| {
        let mut p = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
        let mut s = p.sample(0.0);
        // The raw reading in the sensor frame that gives fey = -f.
        let r = (s.ee_pose * p.sensor_in_ee).rotation;
        s.wrench.force = r.inverse() * (f * nalgebra::Vector3::z());
        s.wrench.torque = nalgebra::Vector3::zeros();
        s
    };
    for (f, refused) in [(1.5 * threshold, true), (0.5 * threshold, false)] {
        let mut e = Engine::new(cfg.clone());
        let s = push(f);
        e.step(&s);
        let fey = e.report().f_e;
        assert!((fey + f).abs() < 1e-9, "fey {fey} for a push of {f}");
        match e.tare() {
            Err(TareRefusal::InContact(x)) => assert!(refused, "refused at {f}: {x}"),
            Ok(()) => assert!(!refused, "accepted at {f}"),
            Err(other) => panic!("{other:?}"),
        }
    }
}
