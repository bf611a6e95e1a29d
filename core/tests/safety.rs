//! The safety envelope at the engine: one test per fault of the issue "A
//! safety envelope around every command", each injecting the fault into a
//! goal that is running on the ideal plant and checking the response (zero
//! twist, goal aborted with the named fault, recovery, a new goal runs), and a
//! property test over sequences of finite but extreme inputs.

mod common;

use common::Plant;
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::{
    AbortReason, Envelope, FaultKind, GoalOutcome, GoalRefusal, Input, StampProblem,
};
use compliant_pivot_core::types::Twist;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

const DT: f64 = 0.001;

fn goal() -> Goal {
    Goal {
        kind: GoalKind::Regulate,
        approach: false,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 10.0,
    }
}

/// An engine regulating on an in-contact plant, 0.3 s into the goal.
fn regulating() -> (Engine, Plant, f64) {
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    let mut e = Engine::new(Config::default());
    let mut t = 0.0;
    for _ in 0..300 {
        e.step(&plant.sample(t));
        t += DT;
    }
    e.start_goal(goal()).unwrap();
    for _ in 0..300 {
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        t += DT;
    }
    assert_eq!(e.mode(), Mode::Regulate);
    (e, plant, t)
}

fn within_limits(tw: &Twist, cfg: &Config) -> bool {
    let s = &cfg.safety;
    tw.is_finite()
        && tw.linear.norm() <= s.max_linear_speed * (1.0 + 1e-9)
        && tw.angular.norm() <= s.max_angular_speed * (1.0 + 1e-9)
}

/// Feed `bad` once, then good samples: the fault, a zero twist from the bad
/// sample on, the goal aborted with that fault, and a new goal that runs.
fn inject(bad: impl FnOnce(&mut Sample), expect: impl Fn(&FaultKind) -> bool) {
    let (mut e, mut plant, mut t) = regulating();
    let cfg = e.config().clone();
    let mut s = plant.sample(t);
    bad(&mut s);
    let out = e.step(&s);
    assert!(out.twist.is_zero(), "{:?}", out.twist);
    let fault = out.events.raised.expect("a fault");
    assert!(expect(&fault), "{fault:?}");
    match out.events.ended {
        Some((_, GoalOutcome::Aborted(AbortReason::Fault(f)))) => assert_eq!(f, fault),
        other => panic!("goal not aborted: {other:?}"),
    }
    // Good samples again: the fault clears by itself; the robot stays still
    // (and the estimate, dropped with the fault, initialises again).
    for _ in 0..400 {
        t += DT;
        let out = e.step(&plant.sample(t));
        assert!(out.twist.is_zero());
    }
    assert_eq!(e.mode(), Mode::Idle, "{:?}", e.report());
    // A new goal runs and commands motion within its limits.
    e.start_goal(goal()).unwrap();
    let mut moved = false;
    for _ in 0..300 {
        t += DT;
        let out = e.step(&plant.sample(t));
        assert!(within_limits(&out.twist, &cfg), "{:?}", out.twist);
        moved |= !out.twist.is_zero();
        plant.apply(&out.twist, DT);
    }
    assert!(moved && e.mode() == Mode::Regulate, "{:?}", e.report());
}

#[test]
fn a_finite_absurd_end_effector_position_is_refused_as_far_away() {
    inject(
        |s| s.ee_pose.translation.vector.y = 1e300,
        |f| {
            matches!(
                f,
                FaultKind::FarAway {
                    input: Input::EePose,
                    distance
                } if *distance == 1e300
            )
        },
    );
}

#[test]
fn a_finite_absurd_surface_position_is_refused_as_far_away() {
    inject(
        |s| s.surface_pose.translation.vector.y = 1e300,
        |f| {
            matches!(
                f,
                FaultKind::FarAway {
                    input: Input::SurfacePose,
                    distance
                } if *distance == 1e300
            )
        },
    );
}

#[test]
fn half_a_metre_out_of_the_plane_is_a_pose_jump() {
    inject(
        |s| s.ee_pose.translation.vector.y += 0.5,
        |f| matches!(f, FaultKind::PoseJump { distance, .. } if (*distance - 0.5).abs() < 1e-6),
    );
}

#[test]
fn ten_kilonewtons_stop_the_robot() {
    inject(
        |s| s.wrench.force.z = 1e4,
        |f| matches!(f, FaultKind::ForceLimit { force, .. } if *force > 9e3),
    );
}

#[test]
fn a_repeated_or_backward_stamp_aborts_and_the_time_base_recovers() {
    inject(
        |s| s.stamp -= 0.5,
        |f| matches!(f, FaultKind::BadStamp(StampProblem::NotAfterPrevious(_))),
    );
    inject(|s| s.stamp -= DT, |f| matches!(f, FaultKind::BadStamp(_)));
}

#[test]
fn a_stamp_far_ahead_cannot_end_a_goal_early_nor_wedge_the_engine() {
    let (mut e, mut plant, t) = regulating();
    // One sample stamped 2^31 - 1 s (the node refuses it first, as ahead of
    // its clock; the engine alone sees a gap over estimator.max_dt): it counts
    // no goal time, so the goal cannot succeed on it; the gap re-initialises
    // the estimator, which ends the goal as a contact lost.
    let mut s = plant.sample(t);
    s.stamp = 2f64.powi(31) - 1.0;
    let out = e.step(&s);
    let (_, o) = out.events.ended.expect("the goal ends");
    assert_eq!(o, GoalOutcome::Aborted(AbortReason::ContactLost));
    assert!(out.twist.is_zero());
    // The next good sample is "backwards": refused once, then the time base restarts.
    let out = e.step(&plant.sample(t + DT));
    assert!(matches!(out.events.raised, Some(FaultKind::BadStamp(_))));
    assert!(out.twist.is_zero());
    let mut t = t + DT;
    for _ in 0..200 {
        t += DT;
        e.step(&plant.sample(t));
    }
    assert_eq!(e.mode(), Mode::Idle);
    e.start_goal(Goal {
        duration: 0.2,
        ..goal()
    })
    .unwrap();
    let mut ended = None;
    for _ in 0..400 {
        t += DT;
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        if let Some((_, o)) = out.events.ended {
            ended = Some(o);
            break;
        }
    }
    match ended {
        Some(GoalOutcome::Succeeded { after, .. }) => assert!((after - 0.2).abs() < 2.0 * DT),
        other => panic!("{other:?}"),
    }
}

#[test]
fn goals_beyond_the_envelope_are_refused() {
    let (mut e, _, _) = regulating();
    e.stop();
    let refuse = |e: &mut Engine, g: Goal| e.start_goal(g).unwrap_err();
    assert_eq!(
        refuse(
            &mut e,
            Goal {
                x_d: 1e300,
                ..goal()
            }
        ),
        GoalRefusal::XOutOfRange(1e300)
    );
    assert_eq!(
        refuse(
            &mut e,
            Goal {
                f_d: -1e4,
                ..goal()
            }
        ),
        GoalRefusal::ForceOutOfRange(-1e4)
    );
    assert_eq!(
        refuse(
            &mut e,
            Goal {
                duration: 1e300,
                ..goal()
            }
        ),
        GoalRefusal::DurationTooLong(1e300)
    );
    assert_eq!(
        refuse(
            &mut e,
            Goal {
                kind: GoalKind::Pivot,
                f_d: 0.0,
                ..goal()
            }
        ),
        GoalRefusal::ForceOutOfRange(0.0)
    );
    assert!(e.start_goal(goal()).is_ok());
}

#[test]
fn the_grasp_is_never_commanded_below_the_envelope_and_leaving_it_aborts() {
    let (mut e, mut plant, mut t) = regulating();
    // The floor of the envelope raised at run time to just under the grasp.
    let (xe, ye, th) = plant.planar();
    let floor = ye - 0.002;
    e.set_parameter(
        "safety.height_range",
        &ParamValue::DoubleArray(vec![floor, 1.0]),
    )
    .unwrap();
    // Hold the grasp at the floor of the envelope: no command may push it lower.
    plant.set_planar(xe, floor, th);
    let out = e.step(&plant.sample(t + DT));
    t += DT;
    assert!(out.report.command[1] >= 0.0, "{:?}", out.report.command);
    // Pushed under it (1 mm a sample): the goal aborts with the workspace fault.
    let mut fault = None;
    for i in 0..20 {
        plant.set_planar(xe, floor - 0.0005 * (i + 1) as f64, th);
        t += DT;
        let out = e.step(&plant.sample(t));
        if let Some(f) = out.events.raised {
            fault = Some(f);
            assert!(out.twist.is_zero());
            break;
        }
    }
    assert!(
        matches!(fault, Some(FaultKind::Workspace(Envelope::Height(_)))),
        "{fault:?}"
    );
}

/// One kind of bad input, for the property test.
#[derive(Debug, Clone)]
enum Glitch {
    None,
    Force(f64),
    EeOffset([f64; 3]),
    SurfaceOffset([f64; 3]),
    StampShift(f64),
    Rotation(f64),
}

fn glitch() -> impl Strategy<Value = Glitch> {
    let big = prop_oneof![-1e300..1e300f64, -1.0..1.0f64, -1e-3..1e-3f64];
    prop_oneof![
        4 => Just(Glitch::None),
        1 => big.clone().prop_map(Glitch::Force),
        1 => prop::array::uniform3(big.clone()).prop_map(Glitch::EeOffset),
        1 => prop::array::uniform3(big.clone()).prop_map(Glitch::SurfaceOffset),
        1 => prop_oneof![-1e9..1e9f64, -0.01..0.01f64].prop_map(Glitch::StampShift),
        1 => (-3.2..3.2f64).prop_map(Glitch::Rotation),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Whatever finite inputs arrive, in any order, every twist the engine
    /// returns is finite and within the speed limits.
    #[test]
    fn every_twist_is_finite_and_within_the_limits(glitches in prop::collection::vec(glitch(), 50..300)) {
        let (mut e, mut plant, mut t) = regulating();
        let cfg = e.config().clone();
        for g in glitches {
            t += DT;
            let mut s = plant.sample(t);
            match g {
                Glitch::None => {}
                Glitch::Force(f) => s.wrench.force.x = f,
                Glitch::EeOffset(d) => s.ee_pose.translation.vector += Vector3::from(d),
                Glitch::SurfaceOffset(d) => s.surface_pose.translation.vector += Vector3::from(d),
                Glitch::StampShift(d) => s.stamp += d,
                Glitch::Rotation(a) => {
                    s.ee_pose = Isometry3::from_parts(
                        Translation3::from(s.ee_pose.translation.vector),
                        UnitQuaternion::from_euler_angles(a, 0.0, 0.0) * s.ee_pose.rotation,
                    )
                }
            }
            let out: Output = e.step(&s);
            prop_assert!(within_limits(&out.twist, &cfg), "{:?} after {:?}", out.twist, s.stamp);
            plant.apply(&out.twist, DT);
            if e.mode() == Mode::Idle {
                let _ = e.start_goal(goal());
            }
        }
    }
}
