//! The node core's outputs: what the engine reported acted on (faults
//! logged, goals and calibrations ended, tare replies), the estimate's
//! messages at their rates, and the one way a twist leaves the node.

use super::{INCONSISTENT_WARN_EVERY, NodeCore, Out};
use crate::convert;
use crate::markers;
use crate::outputs;
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use crate::services;
use compliant_pivot_core::calibrate::CalibrationFailure;
use compliant_pivot_core::modes::{Events, GoalTicket};
use compliant_pivot_core::report::{Output, Report};
use compliant_pivot_core::status::GoalOutcome;
use log::{info, warn};

impl NodeCore {
    /// Act on what the engine reported: log faults, end goals (with a zero
    /// twist when one fails), answer the requests waiting for a tare's end.
    pub(super) fn handle(&mut self, events: Events, stamp: Time, outs: &mut Vec<Out>) {
        if events.tare_done {
            self.tare_done(outs);
        }
        if let Some(t) = events.lifecycle {
            info!(target: "compliant_pivot", "{t}");
        }
        if let Some(kind) = events.raised {
            warn!(target: "compliant_pivot", "fault: {kind}; commanding zero twist");
            self.last_fault = Some(kind);
        }
        if let Some((goal, outcome)) = events.ended {
            if self.calibrating == Some(goal) {
                self.calibrating = None;
                self.calibration_ended(goal, outcome, outs);
            } else {
                let surface = &self.engine.config().frames.surface;
                let final_state = convert::contact_state(self.engine.report(), stamp, surface);
                outs.push(Out::GoalEnded {
                    goal,
                    outcome,
                    final_state,
                });
            }
            if !outcome.success() {
                self.push_twist(Twist::default(), stamp, outs);
            }
        }
    }

    /// The engine ended the calibration `goal`: its result (the engine's
    /// last), logged in one line.
    pub(super) fn calibration_ended(
        &mut self,
        goal: GoalTicket,
        outcome: GoalOutcome,
        outs: &mut Vec<Out>,
    ) {
        let result = match self.engine.last_calibration() {
            Some(r) => *r,
            None => Err(CalibrationFailure::Aborted(
                compliant_pivot_core::status::AbortReason::Cancelled,
            )),
        };
        match &result {
            Ok(r) => info!(target: "compliant_pivot", "{}", crate::calibration::summary(r)),
            Err(why) => warn!(target: "compliant_pivot", "{why}"),
        }
        outs.push(Out::CalibrationEnded {
            goal,
            outcome,
            result,
        });
    }

    /// A tare ended: its reply, and the noise it measured if the engine
    /// kept it (its configuration may refuse it: then nothing changed).
    pub(super) fn tare_done(&mut self, outs: &mut Vec<Out>) {
        let Some(result) = self.engine.last_tare().copied() else {
            return;
        };
        let mut reply = services::tare_reply(&result);
        let cfg = self.engine.config();
        let kept = result.as_ref().is_ok_and(|n| {
            n.parameters()
                .iter()
                .all(|(k, v)| cfg.get(k).as_ref() == Some(v))
        });
        if result.is_ok() && !kept {
            reply = TriggerResponse {
                success: false,
                message: format!(
                    "tare measured but not applied (the noise parameters refused it), bias and noise unchanged: {}",
                    reply.message
                ),
            };
        }
        if kept {
            info!(target: "compliant_pivot", "{}", reply.message);
        } else {
            warn!(target: "compliant_pivot", "{}", reply.message);
        }
        let applied = result.ok().filter(|_| kept);
        outs.push(Out::TareDone { reply, applied });
    }

    /// The estimator's consistency, at each output: a warning (at most one
    /// per [`INCONSISTENT_WARN_EVERY`] of node time) when it turns inconsistent.
    pub(super) fn watch_consistency(&mut self, report: &Report, now: NodeTime) {
        use compliant_pivot_core::health::Flags;
        let on = report.health.contains(Flags::NIS);
        let turned_on = on && !self.inconsistent;
        self.inconsistent = on;
        if !turned_on
            || self
                .inconsistent_warned
                .is_some_and(|t| now.saturating_duration_since(t) < INCONSISTENT_WARN_EVERY)
        {
            return;
        }
        self.inconsistent_warned = Some(now);
        let h = self.engine.health();
        warn!(
            target: "compliant_pivot",
            "{}",
            crate::diagnostics::inconsistency_line(&h, self.engine.config())
        );
    }

    /// The one way a twist leaves the node.
    pub(super) fn push_twist(&mut self, twist: Twist, stamp: Time, outs: &mut Vec<Out>) {
        let zero = twist == Twist::default();
        let msg = outputs::zero_or(self.engine.config(), twist, stamp);
        outs.push(Out::Twist { msg, zero });
        self.schedule.sent_twist(zero);
    }

    /// What a cycle produced, each output at its rate. Called right after
    /// the engine produced `out`: its poses are the engine's current ones.
    pub(super) fn emit(
        &mut self,
        out: &Output,
        stamp: Time,
        now: NodeTime,
        from_sample: bool,
        outs: &mut Vec<Out>,
    ) {
        self.handle(out.events, stamp, outs);
        self.watch_consistency(&out.report, now);
        let (twist, nonfinite) = outputs::twist_of(out);
        if nonfinite {
            self.nonfinite_outputs += 1;
        }
        let zero = twist == Twist::default();
        let goal = self.engine.active_goal();
        let due = self.schedule.plan(now, from_sample, zero, goal.is_some());
        if due.twist {
            self.push_twist(twist, stamp, outs);
        }
        self.last = *out;
        self.last_stamp = stamp;
        // A calibration's feedback is its own; a goal's is the state.
        let calibrating = goal.is_some() && goal == self.calibrating;
        if let (true, true, Some(goal)) = (calibrating, due.feedback, goal)
            && let Some(feedback) = self.engine.calibration_feedback()
        {
            outs.push(Out::CalibrationFeedback { goal, feedback });
        }
        let goal = goal.filter(|_| !calibrating);
        self.emit_estimate(out, stamp, &due, goal, outs);
    }

    /// The estimate's outputs of a cycle that are `due`: the state (and its
    /// object pose and contact wrench), a goal's feedback (the state, to
    /// `goal` if any), the markers.
    pub(super) fn emit_estimate(
        &self,
        out: &Output,
        stamp: Time,
        due: &outputs::Due,
        goal: Option<GoalTicket>,
        outs: &mut Vec<Out>,
    ) {
        let cfg = self.engine.config();
        // Computed by the engine only when an output that shows them is due.
        let poses = (due.state || due.markers).then(|| self.engine.poses());
        let feedback_to = goal.filter(|_| due.feedback);
        if due.state || feedback_to.is_some() {
            let state = convert::contact_state(&out.report, stamp, &cfg.frames.surface);
            // One copy only when both take it.
            let (for_topic, for_feedback) = match (due.state, feedback_to) {
                (true, Some(_)) => (Some(state.clone()), Some(state)),
                (true, None) => (Some(state), None),
                (false, _) => (None, Some(state)),
            };
            if let Some(state) = for_topic {
                let poses = poses.as_ref().expect("computed when the state is due");
                let (object_pose, contact_wrench) =
                    outputs::estimate_messages(cfg, out, poses, stamp);
                outs.push(Out::State {
                    state,
                    object_pose,
                    contact_wrench,
                });
            }
            if let (Some(goal), Some(state)) = (feedback_to, for_feedback) {
                outs.push(Out::Feedback { goal, state });
            }
        }
        if let Some(poses) = poses.as_ref().filter(|_| due.markers) {
            outs.push(Out::Markers(markers::markers(
                out,
                poses,
                stamp,
                &cfg.frames.base,
            )));
        }
    }
}
