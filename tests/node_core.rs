//! The node core without DDS (`NodeCore`): the plant of the library's
//! tests (`core/tests/common`) read as the node reads its topics (wrench and
//! pose messages with stamps), in simulated time. What a driver sees: the
//! outputs in their order, the goal's end, the tare's reply, the zero twist
//! of every fault.

#[path = "../core/tests/common/mod.rs"]
mod common;

use common::Plant;
use compliant_pivot::convert;
use compliant_pivot::cycle::Formed;
use compliant_pivot::node_core::{NodeCore, Out, Refusal};
use compliant_pivot::ros::clock::NodeTime;
use compliant_pivot::ros::msg::*;
use compliant_pivot_core::engine::Sample;
use compliant_pivot_core::params::Config;
use compliant_pivot_core::status::{AbortReason, FaultKind, GoalOutcome, Input};
use compliant_pivot_core::types;
use nalgebra::Isometry3;
use std::time::Duration;

const T0: i64 = 1_000_000_000_000;
const DT: Duration = Duration::from_millis(1);
const CLOCK: &str = "/clock";

fn at(k: u32) -> NodeTime {
    NodeTime::from_nanos(T0) + DT * k
}

fn pose_msg(iso: &Isometry3<f64>, stamp: Time) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp,
            frame_id: "base_link".into(),
        },
        pose: convert::iso_to_pose(iso),
    }
}

fn wrench_msg(s: &Sample, stamp: Time) -> WrenchStamped {
    WrenchStamped {
        header: Header {
            stamp,
            frame_id: String::new().into(),
        },
        wrench: Wrench {
            force: convert::to_vec3(&s.wrench.force),
            torque: convert::to_vec3(&s.wrench.torque),
        },
    }
}

fn twist_of(t: &TwistStamped) -> types::Twist {
    types::Twist {
        linear: convert::vec3(&t.twist.linear),
        angular: convert::vec3(&t.twist.angular),
    }
}

/// The plant as the node's topics: poses, then the wrench, every 1 ms.
struct Rig {
    plant: Plant,
    core: NodeCore,
    outs: Vec<Out>,
    k: u32,
    /// The last twist out, executed by the plant until the next.
    twist: types::Twist,
}

impl Rig {
    fn new(plant: Plant) -> Rig {
        let topics = ("/ee_pose".to_string(), "/surface_pose".to_string());
        Rig {
            plant,
            core: NodeCore::new(Config::default(), topics, at(0)),
            outs: Vec::new(),
            k: 0,
            twist: types::Twist::default(),
        }
    }

    fn now(&self) -> NodeTime {
        at(self.k)
    }

    /// One sample through the core; its outputs.
    fn step(&mut self) -> (Formed, Vec<Out>) {
        self.k += 1;
        let now = self.now();
        let s = self.plant.sample(now.msg().seconds());
        let mut outs = std::mem::take(&mut self.outs);
        for (is_ee, iso) in [(true, s.ee_pose), (false, s.surface_pose)] {
            self.core
                .on_pose(is_ee, &pose_msg(&iso, now.msg()), now, &mut outs)
                .unwrap();
        }
        let formed = self
            .core
            .on_wrench(&wrench_msg(&s, now.msg()), now, &mut outs);
        for o in &outs {
            if let Out::Twist { msg, .. } = o {
                self.twist = twist_of(msg);
            }
        }
        self.plant.apply(&self.twist, 1e-3);
        let got = outs.clone();
        outs.clear();
        self.outs = outs;
        (formed, got)
    }
}

fn in_contact() -> Plant {
    Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1)
}

fn free() -> Plant {
    Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1)
}

fn goal(approach: bool) -> ManipulateGoal {
    ManipulateGoal {
        mode: ManipulateGoal::MODE_REGULATE,
        approach,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 1.0,
    }
}

#[test]
fn without_poses_the_core_waits_with_a_zero_twist_and_refuses_goals() {
    let mut core = NodeCore::new(Config::default(), ("/ee".into(), "/s".into()), at(0));
    let mut outs = Vec::new();
    let w = wrench_msg(&free().sample(0.0), at(1).msg());
    let formed = core.on_wrench(&w, at(1), &mut outs);
    assert!(
        matches!(formed, Formed::Waiting(ref why) if why.contains("/ee")),
        "{formed:?}"
    );
    assert!(
        outs.iter()
            .all(|o| !matches!(o, Out::Twist { zero: false, .. })),
        "{outs:?}"
    );
    let refused = core.request_goal(&goal(true), Some(at(1)), CLOCK);
    assert!(matches!(refused, Err(Refusal::Waiting(_))), "{refused:?}");
    let refused = core.request_goal(&goal(true), None, CLOCK);
    assert_eq!(
        refused,
        Err(Refusal::Waiting("use_sim_time: waiting for /clock".into()))
    );
    let bad = ManipulateGoal {
        mode: 9,
        ..goal(true)
    };
    assert_eq!(
        core.request_goal(&bad, Some(at(1)), CLOCK),
        Err(Refusal::UnknownMode(9))
    );
}

#[test]
fn a_goal_runs_to_its_end_with_feedback_for_its_ticket() {
    let mut rig = Rig::new(in_contact());
    for _ in 0..300 {
        assert_eq!(rig.step().0, Formed::Stepped);
    }
    let ticket = rig
        .core
        .request_goal(&goal(false), Some(rig.now()), CLOCK)
        .unwrap();
    let (mut feedback, mut moved, mut ended) = (0, false, None);
    for _ in 0..1500 {
        let (_, outs) = rig.step();
        for o in outs {
            match o {
                Out::Feedback { goal, .. } => {
                    assert_eq!(goal, ticket);
                    feedback += 1;
                }
                Out::Twist { zero: false, .. } => moved = true,
                Out::GoalEnded { goal, outcome, .. } => ended = Some((goal, outcome)),
                _ => {}
            }
        }
        if ended.is_some() {
            break;
        }
    }
    let (goal, outcome) = ended.expect("the goal ended");
    assert_eq!(goal, ticket);
    assert!(
        matches!(outcome, GoalOutcome::Succeeded { .. }),
        "{outcome:?}"
    );
    assert!(moved);
    // output.feedback_rate 50 Hz over the goal's 1 s.
    assert!(
        (45..=55).contains(&feedback),
        "{feedback} feedback messages"
    );
}

#[test]
fn stop_and_a_refused_pose_end_the_goal_with_a_zero_twist_last() {
    for stop in [true, false] {
        let mut rig = Rig::new(in_contact());
        for _ in 0..300 {
            rig.step();
        }
        let ticket = rig
            .core
            .request_goal(&goal(false), Some(rig.now()), CLOCK)
            .unwrap();
        for _ in 0..100 {
            rig.step();
        }
        let mut outs = Vec::new();
        let now = rig.now();
        if stop {
            assert!(rig.core.stop(now, &mut outs), "a goal was aborted");
        } else {
            let mut bad = pose_msg(&Isometry3::identity(), now.msg());
            bad.header.frame_id = "elsewhere".into();
            assert!(rig.core.on_pose(true, &bad, now, &mut outs).is_err());
        }
        let ended = outs.iter().find_map(|o| match o {
            Out::GoalEnded { goal, outcome, .. } => Some((*goal, *outcome)),
            _ => None,
        });
        let want = if stop {
            AbortReason::Stopped
        } else {
            AbortReason::Fault(FaultKind::RejectedInput(Input::EePose))
        };
        assert_eq!(
            ended,
            Some((ticket, GoalOutcome::Aborted(want))),
            "{outs:?}"
        );
        assert!(
            matches!(outs.last(), Some(Out::Twist { zero: true, .. })),
            "{outs:?}"
        );
        assert_eq!(rig.core.active_goal(), None);
    }
}

#[test]
fn a_stale_wrench_is_a_fault_with_a_zero_twist_at_the_next_tick() {
    let mut rig = Rig::new(in_contact());
    for _ in 0..10 {
        rig.step();
    }
    let timeout = rig.core.config().timeouts.wrench;
    let mut outs = Vec::new();
    let before = rig.now() + Duration::from_secs_f64(0.5 * timeout);
    rig.core.tick(before, &mut outs);
    assert!(rig.core.last_fault().is_none(), "{outs:?}");
    let late = rig.now() + Duration::from_secs_f64(1.5 * timeout);
    rig.core.tick(late, &mut outs);
    assert!(
        matches!(
            rig.core.last_fault(),
            Some(FaultKind::Stale {
                input: Input::Wrench,
                ..
            })
        ),
        "{:?}",
        rig.core.last_fault()
    );
    assert!(
        outs.iter()
            .any(|o| matches!(o, Out::Twist { zero: true, .. })),
        "{outs:?}"
    );
}

#[test]
fn a_tare_replies_at_its_end_with_what_it_measured() {
    let mut plant = free();
    plant.force_noise = 0.1;
    plant.torque_noise = 0.005;
    let mut rig = Rig::new(plant);
    rig.step();
    rig.core.tare().unwrap();
    let tare_time = rig.core.config().sensor.tare_time;
    let mut done = None;
    for _ in 0..(tare_time * 1000.0) as u32 + 50 {
        let (_, outs) = rig.step();
        if let Some(d) = outs.into_iter().find_map(|o| match o {
            Out::TareDone { reply, applied } => Some((reply, applied)),
            _ => None,
        }) {
            done = Some((rig.k, d));
            break;
        }
    }
    let (k, (reply, applied)) = done.expect("the tare ended");
    assert!(reply.success, "{}", reply.message);
    assert!(reply.message.starts_with("tared:"), "{}", reply.message);
    let n = applied.expect("applied");
    let sd = n.covariance[(0, 0)].sqrt();
    assert!((0.08..0.12).contains(&sd), "force sd {sd}");
    // It ended after tare_time of samples, not before.
    assert!(k as f64 >= tare_time * 1000.0, "after {k} samples");
}

/// The end-effector pose is looked up at the wrench's stamp (docs/design.md
/// §8, "Poses in time"): a wrench newer than the pose history by more than
/// `frames.tf_tolerance` waits; one older than it and not after the last
/// sample is the bad stamp it always was, not a wait.
#[test]
fn a_wrench_beyond_the_pose_history_waits_or_is_a_bad_stamp() {
    let mut rig = Rig::new(in_contact());
    for _ in 0..50 {
        assert_eq!(rig.step().0, Formed::Stepped);
    }
    let now = rig.now();
    let s = rig.plant.sample(now.msg().seconds());
    let mut outs = Vec::new();
    let ahead = Time::from_nanos(now.msg().nanos() + 60_000_000);
    match rig.core.on_wrench(&wrench_msg(&s, ahead), now, &mut outs) {
        Formed::Waiting(why) => assert!(
            why.contains("into the future") && why.contains("frames.tf_tolerance"),
            "{why}"
        ),
        other => panic!("{other:?}"),
    }
    assert!(rig.core.last_fault().is_none(), "a wait, not a fault");
    let back = Time::from_nanos(now.msg().nanos() - 2_000_000_000);
    assert_eq!(
        rig.core.on_wrench(&wrench_msg(&s, back), now, &mut outs),
        Formed::Refused
    );
    assert!(
        matches!(
            rig.core.last_fault(),
            Some(FaultKind::BadStamp(
                compliant_pivot_core::status::StampProblem::NotAfterPrevious(d)
            )) if (d - 2.0).abs() < 1e-6
        ),
        "{:?}",
        rig.core.last_fault()
    );
}
