//! The node's behaviour without I/O (docs/architecture.md, "Node core"):
//! typed inputs with the node's time in, typed outputs out. No DDS, no
//! threads, no wall clock: the live event loop (`event_loop`), the MCAP
//! replay (`replay`) and a headless run drive the same [`NodeCore`], so
//! what one does the others do by construction.
//!
//! Inputs: a wrench sample, a pose, a TF message, a timer tick, the
//! requests (tare, stop, a goal, a cancel) and the shutdown, each with the
//! node's time `now`. Outputs: [`Out`] values appended to the caller's
//! vector (reused: the per-sample path allocates nothing), in the order a
//! driver publishes them. Every twist goes through [`NodeCore::push_twist`]
//! after the engine's final limiter; nothing adds to it afterwards.

use crate::cycle::{self, Formed};
use crate::inputs::{Block, Inputs};
use crate::outputs::Schedule;
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;

mod emit;
use compliant_pivot_core::calibrate::{
    CalibrationFailure, CalibrationFeedback, CalibrationRefusal, CalibrationResult,
};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::{Goal, GoalKind, GoalTicket};
use compliant_pivot_core::noise::MeasuredNoise;
use compliant_pivot_core::params::Config;
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::{FaultKind, GoalOutcome, GoalRefusal, Input, TareRefusal};
use log::{info, warn};
use std::fmt;
use std::time::Duration;

/// At most one "estimator inconsistent" warning this often (node time).
const INCONSISTENT_WARN_EVERY: Duration = Duration::from_secs(10);

/// Why the node refused a goal.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// The engine's reason.
    Engine(GoalRefusal),
    /// `mode` is neither MODE_REGULATE nor MODE_PIVOT.
    UnknownMode(u8),
    /// An input has not arrived yet.
    Waiting(String),
    /// The engine's reason to refuse a calibration.
    Calibration(CalibrationRefusal),
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Engine(r) => write!(f, "{r}"),
            Refusal::UnknownMode(m) => {
                write!(
                    f,
                    "mode {m} is neither MODE_REGULATE (0) nor MODE_PIVOT (1)"
                )
            }
            Refusal::Waiting(why) => write!(f, "{why}"),
            Refusal::Calibration(r) => write!(f, "{r}"),
        }
    }
}

/// The engine's goal of a `Manipulate` goal message.
pub fn goal_of(g: &ManipulateGoal) -> Result<Goal, Refusal> {
    let kind = match g.mode {
        ManipulateGoal::MODE_REGULATE => GoalKind::Regulate,
        ManipulateGoal::MODE_PIVOT => GoalKind::Pivot,
        m => return Err(Refusal::UnknownMode(m)),
    };
    Ok(Goal {
        kind,
        approach: g.approach,
        x_d: g.x_d,
        theta_d: g.theta_d,
        f_d: g.f_d,
        duration: g.duration,
    })
}

/// One output of the node, for its driver to publish.
// The state variant is large (three messages); the vector holding them is
// reused, so the size costs nothing per sample, and a box would allocate.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Out {
    /// `~/cmd_twist`: the engine's twist after its final limiter, or zero.
    Twist { msg: TwistStamped, zero: bool },
    /// `~/state`, `~/object_pose`, `~/contact_wrench`, at `output.state_rate`.
    State {
        state: ContactState,
        object_pose: PoseWithCovarianceStamped,
        contact_wrench: WrenchStamped,
    },
    /// The active goal's feedback, at `output.feedback_rate`.
    Feedback {
        goal: GoalTicket,
        state: ContactState,
    },
    /// The running calibration's feedback, at `output.feedback_rate`.
    CalibrationFeedback {
        goal: GoalTicket,
        feedback: CalibrationFeedback,
    },
    /// `~/markers`, at `output.markers_rate`.
    Markers(MarkerArray),
    /// The engine ended a calibration (instead of [`Out::GoalEnded`]): its
    /// result, already applied (the run-time parameters it set), or why
    /// nothing changed; `outcome` is the goal's end, for its status.
    CalibrationEnded {
        goal: GoalTicket,
        outcome: GoalOutcome,
        result: Result<CalibrationResult, CalibrationFailure>,
    },
    /// The engine ended a goal (a `~/manipulate` one): its result.
    GoalEnded {
        goal: GoalTicket,
        outcome: GoalOutcome,
        final_state: ContactState,
    },
    /// A tare ended: the reply for every request waiting on it, and the
    /// noise it measured and the engine applied (the parameters it set).
    TareDone {
        reply: TriggerResponse,
        applied: Option<MeasuredNoise>,
    },
}

/// The node's state: the engine, the latest inputs, the output schedule
/// and what was last published. One owner for each.
pub struct NodeCore {
    engine: Engine,
    inputs: Inputs,
    /// The pose topics' names, for "waiting for" reasons.
    pose_topics: (String, String),
    schedule: Schedule,
    /// The last output, for diagnostics and a goal's final state, and its stamp.
    last: Output,
    last_stamp: Time,
    last_fault: Option<FaultKind>,
    nonfinite_outputs: u64,
    warned_sensor_frame: bool,
    warned_zero_stamp: bool,
    /// The estimator was inconsistent at the last output (its NIS flag).
    inconsistent: bool,
    inconsistent_warned: Option<NodeTime>,
    /// The engine's ticket of the running calibration.
    calibrating: Option<GoalTicket>,
}

impl NodeCore {
    /// A node configured by `cfg`, started at `now`; `pose_topics` name the
    /// end-effector and surface pose topics in its messages.
    pub fn new(cfg: Config, pose_topics: (String, String), now: NodeTime) -> NodeCore {
        let engine = Engine::new(cfg);
        NodeCore {
            schedule: Schedule::new(engine.config(), now),
            last: engine.idle_output(0.0),
            last_stamp: Time::default(),
            engine,
            inputs: Inputs::default(),
            pose_topics,
            last_fault: None,
            nonfinite_outputs: 0,
            warned_sensor_frame: false,
            warned_zero_stamp: false,
            inconsistent: false,
            inconsistent_warned: None,
            calibrating: None,
        }
    }

    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The engine, for the parameter services (they set its configuration).
    pub fn engine_mut(&mut self) -> &mut Engine {
        &mut self.engine
    }

    pub fn config(&self) -> &Config {
        self.engine.config()
    }

    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }

    /// The node's clock was switched (`use_sim_time` set at run time, never
    /// during a goal or a tare): every time kept is of the other clock. The
    /// inputs are forgotten ([`Inputs::clock_switched`]), the output
    /// schedule starts again at `now` (zero under simulated time before the
    /// first `/clock`, as at start), and so does the warning throttle.
    pub fn clock_switched(&mut self, now: NodeTime) {
        self.inputs.clock_switched();
        self.schedule = Schedule::new(self.engine.config(), now);
        self.inconsistent_warned = None;
    }

    /// Diagnostics end a window of the inputs' statistics.
    pub fn close_input_window(&mut self, seconds: f64) {
        self.inputs.close_window(seconds);
    }

    pub fn last(&self) -> &Output {
        &self.last
    }

    /// The stamp of [`NodeCore::last`] (a wrench's, or the node's time).
    pub fn last_stamp(&self) -> Time {
        self.last_stamp
    }

    pub fn last_fault(&self) -> Option<FaultKind> {
        self.last_fault
    }

    pub fn nonfinite_outputs(&self) -> u64 {
        self.nonfinite_outputs
    }

    /// The schedule, for the diagnostics' rate.
    pub fn schedule_mut(&mut self) -> &mut Schedule {
        &mut self.schedule
    }

    /// The poses a sample would use now, or why there are none.
    pub fn poses(
        &self,
        now: NodeTime,
    ) -> Result<(nalgebra::Isometry3<f64>, nalgebra::Isometry3<f64>), Block> {
        let (ee, surface) = &self.pose_topics;
        self.inputs.poses(self.engine.config(), (ee, surface), now)
    }

    /// Why a goal could not start now for want of an input, if so.
    pub fn waiting(&self, now: Option<NodeTime>, clock_topic: &str) -> Option<String> {
        match now.map(|t| self.poses(t)) {
            None => Some(format!("use_sim_time: waiting for {clock_topic}")),
            Some(Err(Block::Waiting(why))) => Some(why),
            Some(_) => None,
        }
    }

    // --- inputs ---------------------------------------------------------------------------

    /// A pose on `~/ee_pose` (`is_ee`) or `~/surface_pose`; the reason when
    /// it is refused. A refused pose during a goal ends it (as a refused
    /// wrench sample does).
    pub fn on_pose(
        &mut self,
        is_ee: bool,
        m: &PoseStamped,
        now: NodeTime,
        outs: &mut Vec<Out>,
    ) -> Result<(), String> {
        let base = self.engine.config().frames.base.as_str();
        let r = self.inputs.on_pose(is_ee, m, base, now);
        if r.is_err() {
            let input = if is_ee {
                Input::EePose
            } else {
                Input::SurfacePose
            };
            self.refused_input(input, now, outs);
        }
        r
    }

    /// A `/tf` or `/tf_static` message; as [`NodeCore::on_pose`].
    pub fn on_tf(
        &mut self,
        m: TFMessage,
        is_static: bool,
        now: NodeTime,
        outs: &mut Vec<Out>,
    ) -> Result<(), String> {
        let r = self.inputs.on_tf(m, is_static, now);
        if r.is_err() {
            self.refused_input(Input::EePose, now, outs);
        }
        r
    }

    fn refused_input(&mut self, input: Input, now: NodeTime, outs: &mut Vec<Out>) {
        if self.engine.active_goal().is_some() {
            let ev = self.engine.raise_fault(FaultKind::RejectedInput(input));
            self.handle(ev, now.msg(), outs);
        }
    }

    /// A wrench received at `now`: the per-sample path (`cycle::on_wrench`)
    /// and what it publishes. Returns how the sample was formed.
    pub fn on_wrench(&mut self, w: &WrenchStamped, now: NodeTime, outs: &mut Vec<Out>) -> Formed {
        self.warn_once_about(w);
        let (ee, surface) = &self.pose_topics;
        let (stamp, out, formed) =
            cycle::on_wrench(&mut self.engine, &mut self.inputs, (ee, surface), w, now);
        if formed == Formed::Stepped && out.events.cleared.is_some() {
            info!(target: "compliant_pivot", "fault cleared: inputs good again (a new goal is needed)");
        }
        self.emit(&out, stamp, now, true, outs);
        formed
    }

    fn warn_once_about(&mut self, w: &WrenchStamped) {
        if w.header.stamp.is_zero() && !self.warned_zero_stamp {
            warn!(target: "compliant_pivot", "wrench messages carry no stamp; using the receive time");
            self.warned_zero_stamp = true;
        }
        if !self.warned_sensor_frame {
            let frame = w.header.frame_id.trim_start_matches('/');
            let sensor = &self.engine.config().frames.sensor;
            if !frame.is_empty() && frame != sensor {
                warn!(
                    target: "compliant_pivot",
                    "wrench in frame '{frame}' but frames.sensor is '{sensor}'; the sensor.* parameters describe the sensor frame"
                );
                self.warned_sensor_frame = true;
            }
        }
    }

    /// The timers at `now`: no wrench for longer than its timeout is a
    /// fault (returned when it is raised now); while no sample can be
    /// formed, the zero-twist heartbeat.
    pub fn tick(&mut self, now: NodeTime, outs: &mut Vec<Out>) -> Option<FaultKind> {
        let cfg = self.engine.config();
        match (self.inputs.wrench.last, self.inputs.wrench_stale(cfg, now)) {
            (None, _) => {
                self.heartbeat(now, outs);
                None
            }
            (Some(_), Some(kind)) => {
                let ev = self.engine.raise_fault(kind);
                let stamp = now.msg();
                self.handle(ev, stamp, outs);
                if ev.raised.is_some() {
                    self.push_twist(Twist::default(), stamp, outs);
                }
                self.heartbeat(now, outs);
                ev.raised
            }
            (Some(_), None) => None,
        }
    }

    fn heartbeat(&mut self, now: NodeTime, outs: &mut Vec<Out>) {
        if !self.schedule.heartbeat_due(now) {
            return;
        }
        let stamp = now.msg();
        let out = self.engine.idle_output(stamp.seconds());
        self.emit(&out, stamp, now, false, outs);
    }

    // --- requests -------------------------------------------------------------------------

    /// `~/tare`: accepted (its reply comes with [`Out::TareDone`]) or refused.
    pub fn tare(&mut self) -> Result<(), TareRefusal> {
        let r = self.engine.tare();
        match &r {
            Ok(()) => {
                let s = &self.engine.config().sensor;
                let (t, n, max) = (
                    s.tare_time,
                    s.tare_samples,
                    s.tare_time_max.max(s.tare_time),
                );
                info!(target: "compliant_pivot", "tare: measuring the bias and the noise over the next {t} s (up to {max} s if that holds fewer than {n} independent samples)");
            }
            Err(why) => warn!(target: "compliant_pivot", "tare refused: {why}"),
        }
        r
    }

    /// `~/stop`: the goal ends (if any) and the twist drops to zero at
    /// once. Returns whether a goal was aborted.
    pub fn stop(&mut self, now: NodeTime, outs: &mut Vec<Out>) -> bool {
        let ev = self.engine.stop();
        let stamp = now.msg();
        let had_goal = ev.ended.is_some();
        info!(target: "compliant_pivot", "stop: zero twist commanded{}", if had_goal { ", goal aborted" } else { "" });
        if !had_goal {
            // A stop with no goal still commands zero at once.
            self.push_twist(Twist::default(), stamp, outs);
        }
        self.handle(ev, stamp, outs);
        had_goal
    }

    /// A wrench message the driver could not take or use (`why`).
    pub fn wrench_refused(&mut self, why: String) {
        self.inputs.wrench.reject(why);
    }

    /// A goal request at `now` (`None`: under simulated time before the
    /// first `/clock`): the engine's ticket, or why it is refused.
    pub fn request_goal(
        &mut self,
        g: &ManipulateGoal,
        now: Option<NodeTime>,
        clock_topic: &str,
    ) -> Result<GoalTicket, Refusal> {
        let goal = goal_of(g)?;
        if let Some(why) = self.waiting(now, clock_topic) {
            return Err(Refusal::Waiting(why));
        }
        let t = self.engine.start_goal(goal).map_err(Refusal::Engine)?;
        self.schedule.feedback.restart(now.unwrap_or_default());
        Ok(t)
    }

    /// A `~/calibrate` goal at `now` (as [`NodeCore::request_goal`]): the
    /// engine's ticket (its end comes as [`Out::CalibrationEnded`]), or why
    /// it is refused: one goal at a time across both actions.
    pub fn request_calibration(
        &mut self,
        g: &CalibrateGoal,
        now: Option<NodeTime>,
        clock_topic: &str,
    ) -> Result<GoalTicket, Refusal> {
        let req = crate::calibration::request_of(g);
        if let Some(why) = self.waiting(now, clock_topic) {
            return Err(Refusal::Waiting(why));
        }
        let t = self
            .engine
            .start_calibration(req)
            .map_err(Refusal::Calibration)?;
        self.calibrating = Some(t);
        self.schedule.feedback.restart(now.unwrap_or_default());
        Ok(t)
    }

    /// The engine's active goal.
    pub fn active_goal(&self) -> Option<GoalTicket> {
        self.engine.active_goal()
    }

    /// Cancel the active goal.
    pub fn cancel_goal(&mut self, now: NodeTime, outs: &mut Vec<Out>) {
        let ev = self.engine.cancel_goal();
        self.handle(ev, now.msg(), outs);
    }

    /// The node stops: the goal ends and a final zero twist goes out.
    pub fn shutdown(&mut self, now: NodeTime, outs: &mut Vec<Out>) {
        let stamp = now.msg();
        let ev = self.engine.shutdown();
        self.handle(ev, stamp, outs);
        self.push_twist(Twist::default(), stamp, outs);
    }
}
