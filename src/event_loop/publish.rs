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

    pub(super) fn publish_twist(&mut self, twist: Twist, stamp: Time) {
        let zero = twist == Twist::default();
        let msg = outputs::zero_or(self.cfg(), twist, stamp);
        if alloc_count::write(|| self.ep().twist.publish(msg).is_ok()) {
            self.counters.published_twists += 1;
        } else {
            self.counters.dropped_writes += 1;
        }
        self.schedule.sent_twist(zero);
    }

    pub(super) fn publish_zero(&mut self, stamp: Time) {
        self.publish_twist(Twist::default(), stamp);
    }

    /// Publish what a cycle produced, each output at its rate. Called right
    /// after the engine produced `out`: its poses are the engine's current ones.
    pub(super) fn emit(&mut self, out: &Output, stamp: Time, now: NodeTime, from_sample: bool) {
        self.handle(out.events, stamp);
        let (twist, nonfinite) = outputs::twist_of(out);
        if nonfinite {
            self.counters.nonfinite_outputs += 1;
        }
        let zero = twist == Twist::default();
        let goal_id = self.goals.active_id(&self.engine);
        let due = self
            .schedule
            .plan(now, from_sample, zero, goal_id.is_some());
        if due.twist {
            if from_sample {
                self.phases.write_starts();
            }
            self.publish_twist(twist, stamp);
            if let Some(taken) = self.sample_taken.take().filter(|_| from_sample) {
                self.sample_times.record(taken.elapsed());
                self.phases.write_ends();
            }
        }
        self.last = *out;
        self.last_stamp = stamp;
        let cfg = self.cfg();
        let ep = self.ep.as_ref().expect("endpoints");
        let mut dropped = 0;
        // Computed by the engine only when an output that shows them is due.
        let poses = (due.state || due.markers).then(|| self.engine.poses());
        let feedback_to = goal_id.filter(|_| due.feedback);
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
                let (pose, wrench) = outputs::estimate_messages(cfg, out, poses, stamp);
                dropped += alloc_count::write(|| ep.state.publish(state).is_err() as u64);
                dropped += alloc_count::write(|| ep.object_pose.publish(pose).is_err() as u64);
                dropped += alloc_count::write(|| ep.contact_wrench.publish(wrench).is_err() as u64);
            }
            if let (Some(id), Some(state)) = (feedback_to, for_feedback) {
                let feedback = ManipulateFeedback { state };
                dropped +=
                    alloc_count::write(|| ep.action.send_feedback(id, feedback).is_err() as u64);
            }
        }
        if let Some(poses) = poses.as_ref().filter(|_| due.markers) {
            let m = markers::markers(out, poses, stamp, &cfg.frames.base);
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
        let sample_time = self.sample_times.take();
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
            sample_time,
        });
        if self.ep().diagnostics.publish(msg).is_err() {
            self.counters.dropped_writes += 1;
        }
        if alloc_count::ENABLED {
            info!(target: "compliant_pivot::alloc", "{}", self.alloc.line());
        }
    }
}
