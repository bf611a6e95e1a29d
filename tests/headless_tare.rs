//! The headless protocol with the node's default tare (docs/headless.md,
//! "The tare"): the tare runs on past the spec's `tare`, and the goal waits
//! for it in `tare_wait` steps of sim time; without `tare_wait` the run ends
//! there, the goal never sent.

use compliant_pivot::headless::mock::{MockConfig, MockNode};
use compliant_pivot::headless::{self, GoalSpec, RunSpec};
use compliant_pivot::ros::msg::ManipulateGoal;
use compliant_pivot_core::params::Config;
use compliant_pivot_sim::PhysicsParams;

/// The mock's start [s of sim time] and the protocol's instants after it.
const SETTLE: f64 = 1.0;
const TARE: f64 = 2.6;

fn spec(tare_wait: f64) -> RunSpec {
    RunSpec {
        mock: MockConfig {
            physics: PhysicsParams {
                seed: Some(5),
                ..PhysicsParams::default()
            },
            node: MockNode::default(),
        },
        goal: Some(GoalSpec {
            mode: ManipulateGoal::MODE_REGULATE,
            approach: true,
            x_d: 0.2,
            theta_d: 0.3,
            f_d: -1.25,
            duration: 1.0,
        }),
        calibrate: None,
        settle: SETTLE,
        tare: TARE,
        tare_wait,
        margin: 30.0,
        probe: 0.5,
    }
}

#[test]
fn the_goal_waits_for_the_default_tare_in_whole_steps() {
    let cfg = Config::default();
    assert!(
        cfg.sensor.tare_time > TARE,
        "the default tare outlasts the spec's"
    );
    let rec = headless::run(&spec(1.0), cfg.clone()).expect("the run starts");
    let tare = rec.tare.as_ref().expect("the tare answered");
    assert!(tare.success, "{}", tare.message);
    let t0 = MockNode::default().sim_start;
    // The default tare (10 s at the mock's 1 kHz white noise) ends at
    // t0 + 1 + 10; the goal is at the first t0 + 1 + 2.6 + k after it.
    let waited = rec.t_goal - (t0 + SETTLE + TARE);
    assert!(
        (waited - (cfg.sensor.tare_time - TARE + 1.0).floor()).abs() < 1e-6,
        "goal at {} s",
        rec.t_goal
    );
    assert_eq!(rec.goal["status"], 4, "SUCCEEDED: {}", rec.goal);
}

#[test]
fn without_tare_wait_a_tare_still_running_ends_the_run() {
    let rec = headless::run(&spec(0.0), Config::default()).expect("the run starts");
    assert!(rec.tare.is_none(), "the tare had not answered");
    assert!(
        rec.goal.get("status").is_none(),
        "no goal sent: {}",
        rec.goal
    );
    assert!(rec.states.is_empty());
}
