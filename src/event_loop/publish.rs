//! What the loop publishes: the events a cycle returns acted on, the twist,
//! the outputs at their rates, the heartbeat and the diagnostics.

use super::*;

impl Runtime {
    // --- events and outputs --------------------------------------------------------------

    /// Act on what the engine reported: log faults, end goals (with a zero twist when one fails).
    pub(super) fn handle(&mut self, events: Events, report_stamp: Time) {
        if let Some(kind) = events.raised {
            warn!(target: "compliant_pivot", "fault: {kind}; commanding zero twist");
            self.last_fault = Some(kind);
        }
        if let Some((ticket, outcome)) = events.ended {
            let surface = self.cfg().frames.surface.clone();
            let final_state = convert::contact_state(self.engine.report(), report_stamp, &surface);
            let ep = self.ep.as_ref().expect("endpoints");
            self.goals
                .finish(&ep.action, &mut self.replies, ticket, &outcome, final_state);
            if !outcome.success() {
                self.publish_zero(report_stamp);
            }
        }
    }

    pub(super) fn publish_twist(&mut self, msg: TwistStamped) {
        let zero = msg.twist == Twist::default();
        match alloc_count::write(|| self.ep().twist.publish(msg)) {
            Ok(()) => self.counters.published_twists += 1,
            Err(_) => self.counters.dropped_writes += 1,
        }
        self.schedule.sent_twist(zero);
    }

    pub(super) fn publish_zero(&mut self, stamp: Time) {
        let msg = outputs::zero_or(self.cfg(), Twist::default(), stamp);
        self.publish_twist(msg);
    }

    /// Publish what a cycle produced, each output at its rate.
    pub(super) fn emit(&mut self, out: &Output, stamp: Time, now: NodeTime, from_sample: bool) {
        self.handle(out.events, stamp);
        let (twist, nonfinite) = outputs::twist_stamped(self.cfg(), out, stamp);
        if nonfinite {
            self.counters.nonfinite_outputs += 1;
        }
        let zero = twist.twist == Twist::default();
        let goal_id = self.goals.active_id(&self.engine);
        let due = self
            .schedule
            .plan(now, from_sample, zero, goal_id.is_some());
        if due.twist {
            self.publish_twist(twist);
        }
        self.last = *out;
        self.last_stamp = stamp;
        let cfg = self.cfg();
        let ep = self.ep.as_ref().expect("endpoints");
        let mut dropped = 0;
        if due.state || due.feedback {
            let state = convert::contact_state(&out.report, stamp, &cfg.frames.surface);
            if due.state {
                let (pose, wrench) = outputs::estimate_messages(cfg, out, stamp);
                dropped += alloc_count::write(|| ep.state.publish(state.clone()).is_err() as u64);
                dropped += alloc_count::write(|| ep.object_pose.publish(pose).is_err() as u64);
                dropped += alloc_count::write(|| ep.contact_wrench.publish(wrench).is_err() as u64);
            }
            if due.feedback
                && let Some(id) = goal_id
            {
                let feedback = ManipulateFeedback { state };
                dropped +=
                    alloc_count::write(|| ep.action.send_feedback(id, feedback).is_err() as u64);
            }
        }
        if due.markers {
            let m = markers::markers(out, stamp, &cfg.frames.base);
            dropped += alloc_count::write(|| ep.markers.publish(m).is_err() as u64);
        }
        self.counters.dropped_writes += dropped;
    }

    // --- timers --------------------------------------------------------------------------

    pub(super) fn timers(&mut self, now: NodeTime) {
        match (
            self.inputs.wrench.last,
            self.inputs.wrench_stale(self.cfg(), now),
        ) {
            // No sample can be formed: zero twists at the heartbeat rate.
            (None, _) => self.heartbeat(now),
            (Some(_), Some(kind)) => {
                let ev = self.engine.raise_fault(kind);
                let stamp = now.msg();
                self.handle(ev, stamp);
                if ev.raised.is_some() {
                    self.publish_zero(stamp);
                }
                self.heartbeat(now);
            }
            (Some(_), None) => {}
        }
        if self.schedule.diagnostics.due(now) {
            self.publish_diagnostics(now);
        }
    }

    pub(super) fn heartbeat(&mut self, now: NodeTime) {
        if !self.schedule.heartbeat_due(now) {
            return;
        }
        let stamp = now.msg();
        let out = self.engine.idle_output(stamp.seconds());
        self.emit(&out, stamp, now, false);
    }

    pub(super) fn publish_diagnostics(&mut self, now: NodeTime) {
        let seconds = now
            .saturating_duration_since(self.diag_window_start)
            .as_secs_f64();
        self.diag_window_start = now;
        self.inputs.close_window(seconds);
        let waiting = match self.poses(now) {
            Err(Block::Waiting(why)) => Some(why),
            _ => None,
        };
        let fqn = self.names.fqn();
        let msg = diagnostics::diagnostics(&Snapshot {
            fqn: &fqn,
            cfg: self.cfg(),
            topics: &self.topics,
            inputs: &self.inputs,
            now,
            stamp: now.msg(),
            waiting,
            health: self.engine.health(),
            report: &self.last.report,
            mode: self.engine.mode(),
            fault: self.engine.standing_fault(),
            last_fault: self.last_fault,
            active_goal: self.goals.active_id(&self.engine).map(|g| format!("{g:?}")),
            counters: Counters {
                sim_sync_timeouts: self.sync.timeouts,
                ..self.counters
            },
        });
        if self.ep().diagnostics.publish(msg).is_err() {
            self.counters.dropped_writes += 1;
        }
    }
}
        if alloc_count::ENABLED {
            info!(target: "compliant_pivot::alloc", "{}", self.alloc.line());
        }
