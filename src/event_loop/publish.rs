//! What the loop publishes: the events a cycle returns acted on, the twist,
//! the outputs at their rates, the heartbeat and the diagnostics.

use super::*;

impl Runtime {
    // --- events and outputs --------------------------------------------------------------

    /// Act on what the engine reported: log faults, end goals (with a zero
    /// twist when one fails), answer the requests waiting for a tare's end.
    pub(super) fn handle(&mut self, events: Events, report_stamp: Time) {
        if events.tare_done {
            self.tare_done(report_stamp);
        }
        if let Some(t) = events.lifecycle {
            info!(target: "compliant_pivot", "{t}");
        }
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

    /// A tare ended: answer the requests waiting for it; on success log what
    /// it removed and measured, announce the two noise parameters it set on
    /// `/parameter_events` (the parameter services serve the engine's
    /// configuration, so `get_parameters` has them already) and write them
    /// to `--noise-file`.
    fn tare_done(&mut self, stamp: Time) {
        let Some(result) = self.engine.last_tare().copied() else {
            return;
        };
        let mut resp = services::tare_reply(&result);
        // The engine keeps what the tare measured unless its configuration
        // refused it (then it changed nothing).
        let kept = result.as_ref().is_ok_and(|n| {
            n.parameters()
                .iter()
                .all(|(k, v)| self.engine.config().get(k).as_ref() == Some(v))
        });
        if result.is_ok() && !kept {
            resp = crate::msg::TriggerResponse {
                success: false,
                message: format!(
                    "tare measured but not applied (the noise parameters refused it), bias and noise unchanged: {}",
                    resp.message
                ),
            };
        }
        match &result {
            Ok(_) if !kept => warn!(target: "compliant_pivot", "{}", resp.message),
            Ok(n) => {
                info!(target: "compliant_pivot", "{}", resp.message);
                let names = n.parameters().map(|(k, _)| k);
                let ep = self.ep.as_ref().expect("endpoints");
                ep.params.announce_changed(&self.engine, &names);
                if let Some(path) = &self.noise_file {
                    let text = crate::noise_file::render(
                        &self.names.fqn(),
                        &self.cfg().frames.sensor,
                        stamp.seconds(),
                        n,
                    );
                    match crate::noise_file::write_atomically(path, &text) {
                        Ok(()) => {
                            info!(target: "compliant_pivot", "tare: the measured noise written to {} (pass it with --params-file)", path.display())
                        }
                        Err(e) => {
                            warn!(target: "compliant_pivot", "tare: writing the noise file {}: {e}", path.display())
                        }
                    }
                }
            }
            Err(_) => warn!(target: "compliant_pivot", "{}", resp.message),
        }
        let Runtime { ep, replies, .. } = self;
        let ep = ep.as_ref().expect("endpoints");
        for id in std::mem::take(&mut replies.tare_waiting) {
            replies
                .tare
                .reply(&replies.gate, id, resp.clone(), |id, r| {
                    drop(ep.tare.send_response(id, r))
                });
        }
    }

    /// On shutdown: the tare requests still waiting get a failure.
    pub(super) fn answer_unfinished_tares(&mut self) {
        let Runtime { ep, replies, .. } = self;
        let ep = ep.as_ref().expect("endpoints");
        for id in std::mem::take(&mut replies.tare_waiting) {
            let resp = TriggerResponse {
                success: false,
                message: "the node is shutting down: the tare did not end".into(),
            };
            drop(ep.tare.send_response(id, resp));
        }
    }

    /// The estimator's consistency, at each output: a warning (at most one
    /// per [`INCONSISTENT_WARN_EVERY`]) when it turns inconsistent.
    fn watch_consistency(&mut self, report: &compliant_pivot_core::report::Report) {
        use compliant_pivot_core::health::Flags;
        let now = report.health.contains(Flags::NIS);
        let turned_on = now && !self.inconsistent;
        self.inconsistent = now;
        if !turned_on {
            return;
        }
        let wall = Instant::now();
        if self
            .inconsistent_warned
            .is_some_and(|t| wall.saturating_duration_since(t) < INCONSISTENT_WARN_EVERY)
        {
            return;
        }
        self.inconsistent_warned = Some(wall);
        let h = self.engine.health();
        warn!(
            target: "compliant_pivot",
            "{}",
            diagnostics::inconsistency_line(&h, self.cfg())
        );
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
        self.watch_consistency(&out.report);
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
            last_tare: self.engine.last_tare().copied(),
        });
        if self.ep().diagnostics.publish(msg).is_err() {
            self.counters.dropped_writes += 1;
        }
        if alloc_count::ENABLED {
            info!(target: "compliant_pivot::alloc", "{}", self.alloc.line());
        }
    }
}
