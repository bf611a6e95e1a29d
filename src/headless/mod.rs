//! A run of the paper's protocol in one process, no DDS: the node's own
//! core ([`NodeCore`], the code the live node runs) against the mock PR2's
//! physics in Rust (`compliant_pivot_sim`, equal to the Python mock's:
//! tests/python/test_sim_equivalence.py), stepped in simulated time as the
//! lock-step runs over DDS step it (scripts/experiments/protocol.py,
//! `_run_lockstep`): the inputs from the mock's start, `~/tare` at
//! `settle`, the goal at `settle + tare` (later by `tare_wait` steps while
//! the tare runs on), the states and the ground truth
//! recorded from the goal to its result, then the twist watched for
//! `probe` seconds. `scripts/run_experiments.py` runs it by default
//! (`--dds` for the real node over DDS).
//!
//! With a `calibrate` step (docs/headless.md), a `~/calibrate` goal is sent
//! at the goal's time instead, and the goal (if the spec has one) follows
//! the calibration's end by [`AFTER_CALIBRATION`]: the record's
//! `calibration` holds its result, the parameters the engine then holds,
//! and, when the step cancels it, the twists that followed the cancel.

pub mod mock;

use crate::node_core::{NodeCore, Out};
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use compliant_pivot_core::calibrate::{CalibrationFailure, CalibrationResult};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::status::GoalOutcome;
use mock::{Mock, MockConfig};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// From a calibration's end to the goal that follows it [s].
pub const AFTER_CALIBRATION: f64 = 0.5;
/// The longest tare a run waits for (the range of `sensor.tare_time_max`) [s].
const MAX_TARE: f64 = 600.0;

/// The run: the mock, the goal and the protocol's times [s of sim time].
#[derive(Debug, Clone, Deserialize)]
pub struct RunSpec {
    pub mock: MockConfig,
    /// The goal; none: the run ends after the calibration (and the probe).
    #[serde(default)]
    pub goal: Option<GoalSpec>,
    /// A `~/calibrate` goal at the goal's time, before the goal.
    #[serde(default)]
    pub calibrate: Option<CalibrateSpec>,
    /// From the mock's start to the tare (protocol.SIM_SETTLE).
    pub settle: f64,
    /// From the tare to the goal (protocol.SIM_TARE), if the tare has
    /// answered by then.
    pub tare: f64,
    /// If it has not (the node's tare lengthens on a slow or low-passed
    /// sensor), the goal waits on in steps of this long (protocol.TARE_WAIT);
    /// 0: the run ends there.
    #[serde(default)]
    pub tare_wait: f64,
    /// After the goal's duration, how long the result may take.
    pub margin: f64,
    /// After the result, how long the twist is watched.
    #[serde(default = "default_probe")]
    pub probe: f64,
}

fn default_probe() -> f64 {
    0.5
}

#[derive(Debug, Clone, Copy, Deserialize)]
pub struct GoalSpec {
    pub mode: u8,
    pub approach: bool,
    pub x_d: f64,
    pub theta_d: f64,
    pub f_d: f64,
    pub duration: f64,
}

/// The calibrate step: the action's goal (every zero or missing field the
/// default of `CalibrationRequest`), and a cancel `cancel_after` s after it
/// was sent.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct CalibrateSpec {
    pub parameter_file: String,
    pub force_levels: Vec<f64>,
    pub working_force: f64,
    pub timeout: f64,
    pub cancel_after: Option<f64>,
}

impl CalibrateSpec {
    fn goal(&self) -> CalibrateGoal {
        CalibrateGoal {
            parameter_file: self.parameter_file.clone(),
            force_levels: self.force_levels.clone(),
            working_force: self.working_force,
            timeout: self.timeout,
            ..CalibrateGoal::default()
        }
    }
}

/// What the calibrate step recorded.
#[derive(Debug, Default, Serialize)]
pub struct CalibrationRecord {
    pub accepted: bool,
    /// action_msgs/GoalStatus: SUCCEEDED 4, CANCELED 5, ABORTED 6 (0: no end).
    pub status: u8,
    /// The action's result (`parameters`: the file's text, written to
    /// `parameter_file` if given).
    pub result: CalibrateResult,
    /// Sim time from the goal to its end [s].
    pub duration: f64,
    /// The run-time parameters of a result that ended well, each with the
    /// value the engine holds after the end (doubles as one-element lists).
    pub applied: Vec<(String, Vec<f64>)>,
    /// Every parameter whose value differs from before the calibration.
    pub changed: Vec<String>,
    /// After a cancel: the largest twist component the cancel itself
    /// published, and the first sample's after it (`None`: none came).
    pub twist_at_cancel: Option<f64>,
    pub twist_after_cancel: Option<f64>,
}

fn numbers(v: &ParamValue) -> Vec<f64> {
    match v {
        ParamValue::Double(x) => vec![*x],
        ParamValue::DoubleArray(a) => a.clone(),
        ParamValue::Integer(i) => vec![*i as f64],
        ParamValue::Bool(b) => vec![if *b { 1.0 } else { 0.0 }],
        _ => vec![],
    }
}

/// What the runner records, as protocol.py's lock-step run records it.
#[derive(Debug, Default, Serialize)]
pub struct RunRecord {
    pub tare: Option<Reply>,
    /// The calibrate step, when the spec has one.
    pub calibration: Option<CalibrationRecord>,
    pub goal: Value,
    /// `protocol.state_row` of each `~/state` from the goal to its result.
    pub states: Vec<Value>,
    /// `protocol.gt_row` of each ground truth from the goal to its result.
    pub gts: Vec<Value>,
    /// The twists after the result: `{n, zero, max_abs}`.
    pub twist_after: Value,
    pub steps: u64,
    pub sim_time: f64,
    /// When the goal (or the calibration) was sent [s of sim time].
    pub t_goal: f64,
}

#[derive(Debug, Serialize)]
pub struct Reply {
    pub success: bool,
    pub message: String,
}

fn state_row(m: &ContactState) -> Value {
    let c = &m.covariance;
    let b = |x: bool| if x { 1.0 } else { 0.0 };
    json!([
        m.header.stamp.seconds(),
        m.mode,
        m.x_c,
        m.theta_c,
        m.f_c,
        m.k_s,
        c[0],
        c[5],
        c[10],
        c[15],
        m.x_e,
        m.y_e,
        m.theta_e,
        m.f_e,
        m.tau_e,
        m.nis,
        m.x_d,
        m.theta_d,
        m.f_d,
        m.command[0],
        m.command[1],
        m.command[2],
        b(m.in_contact),
        b(m.saturated),
        b(m.force_guard),
        b(m.initialised),
        m.fault
    ])
}

fn gt_row(stamp: f64, t: &compliant_pivot_sim::TrueState) -> Value {
    let b = if t.in_contact { 1.0 } else { 0.0 };
    json!([
        stamp,
        b,
        t.x_c,
        t.theta_c,
        t.f_c,
        t.k_s,
        t.x_e,
        t.y_e,
        t.theta_e,
        t.deflection
    ])
}

/// Where the protocol stands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Up to the tare.
    Settle,
    /// The tare runs (or the calibration ended); the goal (or the
    /// calibration) is sent at its time.
    Tare,
    /// The calibration runs.
    Calibrate,
    /// The goal runs; the states are recorded.
    Goal,
    /// The result came; the twist is watched until the time given.
    Probe(f64),
}

/// The whole run, or why it could not start (a configuration error).
pub fn run(spec: &RunSpec, cfg: Config) -> Result<RunRecord, String> {
    let mut mock = Mock::new(spec.mock.clone())?;
    let t0 = mock.start_ns() as f64 * 1e-9;
    let topics = ("~/ee_pose".to_string(), "~/surface_pose".to_string());
    let mut core = NodeCore::new(cfg, topics, NodeTime::from_nanos(mock.start_ns()));
    let mut outs: Vec<Out> = Vec::new();
    let mut run = Protocol::new(spec, t0);
    loop {
        let msgs = mock.step();
        let now = NodeTime::from_nanos(mock.ns(mock.k));
        let t = now.seconds();
        for (is_ee, p) in [(true, &msgs.ee_pose), (false, &msgs.tag_pose)] {
            if let Some(p) = p {
                let _ = core.on_pose(is_ee, p, now, &mut outs);
            }
        }
        core.on_wrench(&msgs.wrench, now, &mut outs);
        core.tick(now, &mut outs);
        // The phase before this step's outputs, which may end the goal.
        let recording = matches!(run.phase, Phase::Goal);
        run.take(&mut outs, &mut mock, &core, t, recording);
        if let (true, Some(truth)) = (recording, msgs.truth)
            && t > run.t_goal
        {
            run.rec.gts.push(gt_row(t, &truth));
        }
        if !run.advance(&mut core, now, t) {
            break;
        }
    }
    Ok(run.finish(&mock))
}

/// The protocol of a run (settle, tare, goal, probe) and what it recorded.
struct Protocol<'a> {
    spec: &'a RunSpec,
    /// When the tare and the goal are sent, and the goal's deadline [s].
    t_tare: f64,
    t_goal: f64,
    t_limit: f64,
    phase: Phase,
    rec: RunRecord,
    /// The twists after the result: how many, their largest component.
    probed: u64,
    probe_max: f64,
    /// When the calibration was sent and is cancelled; the calibration is done.
    t_calibrate: f64,
    t_cancel: Option<f64>,
    calibrated: bool,
    /// The cancel was sent: the next sample's twist is recorded.
    cancelled: bool,
    /// The configuration when the calibration was sent.
    before: Option<Config>,
}

impl<'a> Protocol<'a> {
    fn new(spec: &'a RunSpec, t0: f64) -> Protocol<'a> {
        let (t_tare, t_goal) = (t0 + spec.settle, t0 + spec.settle + spec.tare);
        Protocol {
            spec,
            t_tare,
            t_goal,
            t_limit: t_goal + spec.goal.map_or(0.0, |g| g.duration) + spec.margin,
            phase: Phase::Settle,
            rec: RunRecord {
                goal: json!({}),
                ..RunRecord::default()
            },
            probed: 0,
            probe_max: 0.0,
            t_calibrate: 0.0,
            t_cancel: None,
            calibrated: spec.calibrate.is_none(),
            cancelled: false,
            before: None,
        }
    }

    /// The node's outputs of one step at `t`: the twist to the mock (and
    /// watched after the result), the states of the goal while
    /// `recording`, the tare's reply, the goal's result.
    fn take(
        &mut self,
        outs: &mut Vec<Out>,
        mock: &mut Mock,
        core: &NodeCore,
        t: f64,
        recording: bool,
    ) {
        for out in outs.drain(..) {
            match out {
                Out::Twist { msg, .. } => {
                    mock.on_twist(&msg);
                    if self.cancelled {
                        self.cancelled = false;
                        if let Some(c) = self.rec.calibration.as_mut() {
                            c.twist_after_cancel = Some(largest(&msg));
                        }
                    }
                    if let Phase::Probe(_) = self.phase {
                        self.probed += 1;
                        self.probe_max = [msg.twist.linear, msg.twist.angular]
                            .iter()
                            .flat_map(|v| [v.x, v.y, v.z])
                            .fold(self.probe_max, |m, c| m.max(c.abs()));
                    }
                }
                Out::State { state, .. }
                    if recording && state.header.stamp.seconds() > self.t_goal =>
                {
                    self.rec.states.push(state_row(&state))
                }
                Out::TareDone { reply, .. } => {
                    self.rec.tare = Some(Reply {
                        success: reply.success,
                        message: reply.message,
                    })
                }
                Out::CalibrationEnded {
                    outcome, result, ..
                } => self.calibration_ended(core, &outcome, &result, t),
                Out::GoalEnded {
                    outcome,
                    final_state,
                    ..
                } => {
                    self.rec.goal = goal_result(&outcome, &final_state, self.t_goal);
                    self.phase = Phase::Probe(t + self.spec.probe);
                }
                _ => {}
            }
        }
    }

    /// The protocol's step at `t`: the tare at its time, then the goal, the
    /// deadline, the end of the probe. `false`: the run is over.
    fn advance(&mut self, core: &mut NodeCore, now: NodeTime, t: f64) -> bool {
        match self.phase {
            Phase::Settle if t >= self.t_tare - 1e-9 => {
                if let Err(why) = core.tare() {
                    self.rec.tare = Some(Reply {
                        success: false,
                        message: why.to_string(),
                    });
                    return false;
                }
                self.phase = Phase::Tare;
            }
            Phase::Tare if t >= self.t_goal - 1e-9 => {
                if self.rec.tare.is_none() && self.spec.tare_wait > 0.0 {
                    self.t_goal += self.spec.tare_wait;
                    self.t_limit += self.spec.tare_wait;
                    return t - self.t_tare < MAX_TARE;
                }
                if !self.rec.tare.as_ref().is_some_and(|r| r.success) {
                    return false;
                }
                if !self.calibrated {
                    return self.send_calibration(core, now, t);
                }
                return self.send_goal(core, now);
            }
            Phase::Calibrate if self.t_cancel.is_some_and(|c| t >= c - 1e-9) => {
                self.t_cancel = None;
                self.cancel_calibration(core, now, t);
            }
            Phase::Calibrate if t > self.t_limit => {
                if let Some(c) = self.rec.calibration.as_mut() {
                    c.result.message =
                        format!("no result in {:.0} s of sim time", t - self.t_calibrate);
                }
                return false;
            }
            Phase::Goal if t > self.t_limit => {
                self.rec.goal["error"] = json!(format!(
                    "no result in {:.0} s of sim time",
                    self.spec.goal.map_or(0.0, |g| g.duration) + self.spec.margin
                ));
                return false;
            }
            Phase::Probe(until) if t >= until => return false,
            _ => {}
        }
        true
    }

    /// The calibrate step's cancel at `t`: the goal cancelled, its end
    /// recorded, with the largest twist the node sent at the cancel.
    fn cancel_calibration(&mut self, core: &mut NodeCore, now: NodeTime, t: f64) {
        let mut outs = Vec::new();
        core.cancel_goal(now, &mut outs);
        let mut at_cancel: Option<f64> = None;
        for out in &outs {
            match out {
                Out::Twist { msg, .. } => {
                    at_cancel = Some(at_cancel.unwrap_or(0.0).max(largest(msg)))
                }
                Out::CalibrationEnded {
                    outcome, result, ..
                } => self.calibration_ended(core, outcome, result, t),
                _ => {}
            }
        }
        if let Some(c) = self.rec.calibration.as_mut() {
            c.twist_at_cancel = at_cancel;
        }
        self.cancelled = true;
    }

    /// The calibrate step's goal, sent to the node; `false`: refused (the
    /// run is over).
    fn send_calibration(&mut self, core: &mut NodeCore, now: NodeTime, t: f64) -> bool {
        let spec = self.spec.calibrate.as_ref().expect("a calibrate step");
        let goal = spec.goal();
        let timeout = crate::calibration::request_of(&goal).timeout;
        self.calibrated = true;
        self.t_calibrate = t;
        self.t_limit = t + timeout + self.spec.margin;
        self.t_cancel = spec.cancel_after.map(|c| t + c);
        self.before = Some(core.config().clone());
        match core.request_calibration(&goal, Some(now), "/clock") {
            Ok(_) => {
                self.rec.calibration = Some(CalibrationRecord {
                    accepted: true,
                    ..Default::default()
                });
                self.phase = Phase::Calibrate;
                true
            }
            Err(why) => {
                self.rec.calibration = Some(CalibrationRecord {
                    result: CalibrateResult {
                        message: why.to_string(),
                        ..Default::default()
                    },
                    ..Default::default()
                });
                false
            }
        }
    }

    /// The calibration ended at `t`: its record; the goal next, if any, or the probe.
    fn calibration_ended(
        &mut self,
        core: &NodeCore,
        outcome: &GoalOutcome,
        end: &Result<CalibrationResult, CalibrationFailure>,
        t: f64,
    ) {
        let cfg = core.config();
        let result = crate::calibration::result_msg(end, cfg, "/compliant_pivot", t);
        let spec = self.spec.calibrate.as_ref().expect("a calibrate step");
        if end.is_ok() && !spec.parameter_file.is_empty() {
            let path = std::path::Path::new(&spec.parameter_file);
            if let Err(e) = crate::noise_file::write_atomically(path, &result.parameters) {
                log::warn!(target: "compliant_pivot", "calibration: writing {}: {e}", path.display());
            }
        }
        let applied = match end {
            Ok(r) => r
                .runtime_parameters()
                .iter()
                .map(|(k, _)| {
                    let held = cfg.get(k).map(|v| numbers(&v)).unwrap_or_default();
                    (k.to_string(), held)
                })
                .collect(),
            Err(_) => vec![],
        };
        let before = self.before.take().unwrap_or_else(|| cfg.clone());
        let changed = compliant_pivot_core::params::PARAMS
            .iter()
            .filter(|p| cfg.get(p.name) != before.get(p.name))
            .map(|p| p.name.to_string())
            .collect();
        if let Some(c) = self.rec.calibration.as_mut() {
            c.status = status_code(outcome);
            c.result = result;
            c.duration = t - self.t_calibrate;
            c.applied = applied;
            c.changed = changed;
        }
        match self.spec.goal {
            Some(g) if end.is_ok() => {
                self.t_goal = t + AFTER_CALIBRATION;
                self.t_limit = self.t_goal + g.duration + self.spec.margin;
                self.phase = Phase::Tare;
            }
            _ => self.phase = Phase::Probe(t + self.spec.probe),
        }
    }

    /// The goal of the spec, sent to the node; `false`: refused (or none:
    /// the run is over).
    fn send_goal(&mut self, core: &mut NodeCore, now: NodeTime) -> bool {
        let Some(g) = &self.spec.goal else {
            return false;
        };
        let goal = ManipulateGoal {
            mode: g.mode,
            approach: g.approach,
            x_d: g.x_d,
            theta_d: g.theta_d,
            f_d: g.f_d,
            duration: g.duration,
        };
        match core.request_goal(&goal, Some(now), "/clock") {
            Ok(_) => {
                self.rec.goal = json!({"accepted": true, "t_send_sim": self.t_goal});
                self.phase = Phase::Goal;
                true
            }
            Err(why) => {
                self.rec.goal = json!({"accepted": false, "message": why.to_string()});
                false
            }
        }
    }

    /// The record, with the probe's twists and the run's length.
    fn finish(self, mock: &Mock) -> RunRecord {
        let (probed, probe_max) = (self.probed, self.probe_max);
        let mut rec = self.rec;
        rec.twist_after =
            json!({"n": probed, "zero": probed > 0 && probe_max == 0.0, "max_abs": probe_max});
        rec.steps = mock.k;
        rec.t_goal = self.t_goal;
        rec.sim_time = mock.k as f64 * 1e-3;
        rec
    }
}

/// The largest component of a twist.
fn largest(t: &TwistStamped) -> f64 {
    let (v, w) = (&t.twist.linear, &t.twist.angular);
    [v.x, v.y, v.z, w.x, w.y, w.z]
        .iter()
        .fold(0.0, |m: f64, c| m.max(c.abs()))
}

/// action_msgs/GoalStatus of an outcome: SUCCEEDED 4, CANCELED 5, ABORTED 6.
fn status_code(outcome: &GoalOutcome) -> u8 {
    match outcome {
        GoalOutcome::Succeeded { .. } => 4,
        GoalOutcome::Aborted(compliant_pivot_core::status::AbortReason::Cancelled) => 5,
        GoalOutcome::Aborted(_) => 6,
    }
}

/// The result as protocol.py's `run_goal` reports it.
fn goal_result(outcome: &GoalOutcome, fs: &ContactState, t_goal: f64) -> Value {
    let status = status_code(outcome);
    json!({
        "accepted": true,
        "t_send_sim": t_goal,
        "status": status,
        "success": outcome.success(),
        "message": outcome.to_string(),
        "final_stamp": fs.header.stamp.seconds(),
        "final_state": {"x_c": fs.x_c, "theta_c": fs.theta_c, "f_c": fs.f_c, "k_s": fs.k_s,
                        "mode": fs.mode, "fault": fs.fault},
    })
}
