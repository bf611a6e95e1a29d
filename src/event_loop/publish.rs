//! What the loop publishes: the node core's outputs written to their
//! endpoints, the timers' outputs and the diagnostics.

use super::*;

impl Runtime {
    // --- the core's outputs --------------------------------------------------------------

    /// Write what the core produced, in its order, and empty `outs`.
    pub(super) fn publish(&mut self, outs: &mut Vec<Out>) {
        for out in outs.drain(..) {
            match out {
                Out::Twist { msg, zero: _ } => self.write_twist(msg),
                Out::State {
                    state,
                    object_pose,
                    contact_wrench,
                } => self.write_state(state, object_pose, contact_wrench),
                Out::Feedback { goal, state } => self.write_feedback(goal, state),
                Out::Markers(m) => {
                    let ep = self.ep.as_ref().expect("endpoints");
                    self.counters.dropped_writes +=
                        alloc_count::write(|| ep.markers.publish(m).is_err() as u64);
                }
                Out::CalibrationFeedback { goal, feedback } => {
                    self.write_calibration_feedback(goal, feedback)
                }
                Out::GoalEnded {
                    goal,
                    outcome,
                    final_state,
                } => self.goal_ended(goal, &outcome, final_state),
                Out::CalibrationEnded {
                    goal,
                    outcome,
                    result,
                } => self.calibration_ended(goal, &outcome, &result),
                Out::TareDone { reply, applied } => self.tare_done(reply, applied),
            }
        }
    }

    /// Write the state, the object's pose and the contact wrench.
    fn write_state(
        &mut self,
        state: ContactState,
        object_pose: PoseWithCovarianceStamped,
        contact_wrench: WrenchStamped,
    ) {
        let ep = self.ep.as_ref().expect("endpoints");
        let mut dropped = 0;
        dropped += alloc_count::write(|| ep.state.publish(state).is_err() as u64);
        dropped += alloc_count::write(|| ep.object_pose.publish(object_pose).is_err() as u64);
        dropped += alloc_count::write(|| ep.contact_wrench.publish(contact_wrench).is_err() as u64);
        self.counters.dropped_writes += dropped;
    }

    /// Send a manipulate goal's feedback (the state), if the goal is known.
    fn write_feedback(
        &mut self,
        goal: compliant_pivot_core::modes::GoalTicket,
        state: ContactState,
    ) {
        let ep = self.ep.as_ref().expect("endpoints");
        if let Some(id) = self.goals.id_of(goal) {
            let feedback = ManipulateFeedback { state };
            self.counters.dropped_writes +=
                alloc_count::write(|| ep.action.send_feedback(id, feedback).is_err() as u64);
        }
    }

    /// Send a calibration's feedback, if the goal is known.
    fn write_calibration_feedback(
        &mut self,
        goal: compliant_pivot_core::modes::GoalTicket,
        feedback: compliant_pivot_core::calibrate::CalibrationFeedback,
    ) {
        let ep = self.ep.as_ref().expect("endpoints");
        if let Some(id) = self.calibrations.id_of(goal) {
            let msg = crate::calibration::feedback_msg(&feedback);
            self.counters.dropped_writes +=
                alloc_count::write(|| ep.calibrate.send_feedback(id, msg).is_err() as u64);
        }
    }

    /// A manipulate goal ended: its status and result answered.
    fn goal_ended(
        &mut self,
        goal: compliant_pivot_core::modes::GoalTicket,
        outcome: &compliant_pivot_core::status::GoalOutcome,
        final_state: ContactState,
    ) {
        let ep = self.ep.as_ref().expect("endpoints");
        let status = goal_server::status_of(outcome);
        let result = goal_server::manipulate_result(outcome, final_state);
        self.goals
            .finish(&ep.action, &self.replies.gate, goal, status, result);
    }

    /// A calibration ended: the run-time parameters it applied announced on
    /// `/parameter_events` (as a tare's), its parameter file written if the
    /// goal asked for one, and its result answered.
    fn calibration_ended(
        &mut self,
        goal: compliant_pivot_core::modes::GoalTicket,
        outcome: &compliant_pivot_core::status::GoalOutcome,
        end: &Result<
            compliant_pivot_core::calibrate::CalibrationResult,
            compliant_pivot_core::calibrate::CalibrationFailure,
        >,
    ) {
        let stamp = self.stamp_now().seconds();
        let mut result =
            crate::calibration::result_msg(end, self.core.config(), &self.names.fqn(), stamp);
        if let Ok(r) = end {
            let names: Vec<&str> = r.runtime_parameters().iter().map(|(k, _)| *k).collect();
            let ep = self.ep.as_ref().expect("endpoints");
            ep.params.announce_changed(self.core.engine(), &names);
            let file = self
                .calibrations
                .goal_of(goal)
                .map(|g| g.parameter_file.clone())
                .unwrap_or_default();
            if !file.is_empty() {
                let path = std::path::Path::new(&file);
                match crate::noise_file::write_atomically(path, &result.parameters) {
                    Ok(()) => {
                        info!(target: "compliant_pivot", "calibration: the parameters written to {file} (pass it with --params-file)");
                        result.message.push_str(&format!("; written to {file}"));
                    }
                    Err(e) => {
                        warn!(target: "compliant_pivot", "calibration: writing the parameter file {file}: {e}");
                        result
                            .message
                            .push_str(&format!("; NOT written to {file}: {e}"));
                    }
                }
            }
        }
        let status = goal_server::status_of(outcome);
        let ep = self.ep.as_ref().expect("endpoints");
        self.calibrations
            .finish(&ep.calibrate, &self.replies.gate, goal, status, result);
    }

    /// The twist's write, timed from the wrench's take when it answers one.
    fn write_twist(&mut self, msg: TwistStamped) {
        let from_sample = self.sample_taken.is_some();
        if from_sample {
            self.phases.write_starts();
        }
        if alloc_count::write(|| self.ep().twist.publish(msg).is_ok()) {
            self.counters.published_twists += 1;
        } else {
            self.counters.dropped_writes += 1;
        }
        if let Some(taken) = self.sample_taken.take() {
            self.sample_times.record(taken.elapsed());
            self.phases.write_ends();
        }
    }

    /// A tare ended: answer the requests waiting for it; when the engine
    /// applied what it measured, announce the noise parameters it set on
    /// `/parameter_events` (the parameter services serve the engine's
    /// configuration, so `get_parameters` has them already) and write them
    /// to `--noise-file`.
    fn tare_done(&mut self, reply: TriggerResponse, applied: Option<MeasuredNoise>) {
        if let Some(n) = applied {
            let names: Vec<&str> = n.parameters().iter().map(|(k, _)| *k).collect();
            let ep = self.ep.as_ref().expect("endpoints");
            ep.params.announce_changed(self.core.engine(), &names);
            if let Some(path) = &self.noise_file {
                let text = crate::noise_file::render(
                    &self.names.fqn(),
                    &self.core.config().frames.sensor,
                    self.stamp_now().seconds(),
                    &n,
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
        let Runtime { ep, replies, .. } = self;
        let ep = ep.as_ref().expect("endpoints");
        for id in std::mem::take(&mut replies.tare_waiting) {
            replies
                .tare
                .reply(&replies.gate, id, reply.clone(), |id, r| {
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

    // --- timers --------------------------------------------------------------------------

    pub(super) fn timers(&mut self, now: NodeTime) {
        let mut outs = std::mem::take(&mut self.outs);
        let _raised = self.core.tick(now, &mut outs);
        self.publish(&mut outs);
        self.outs = outs;
        if self.core.schedule_mut().diagnostics.due(now) {
            self.publish_diagnostics(now);
        }
    }

    pub(super) fn publish_diagnostics(&mut self, now: NodeTime) {
        let seconds = now
            .saturating_duration_since(self.diag_window_start)
            .as_secs_f64();
        self.diag_window_start = now;
        self.core.close_input_window(seconds);
        let waiting = match self.core.poses(now) {
            Err(Block::Waiting(why)) => Some(why),
            _ => None,
        };
        let fqn = self.names.fqn();
        let sample_time = self.sample_times.take();
        let core = &self.core;
        let engine = core.engine();
        let active_goal = core
            .active_goal()
            .and_then(|t| self.goals.id_of(t).or_else(|| self.calibrations.id_of(t)))
            .map(|g| format!("{g:?}"));
        let msg = diagnostics::diagnostics(&Snapshot {
            fqn: &fqn,
            cfg: core.config(),
            topics: &self.topics,
            inputs: core.inputs(),
            now,
            stamp: now.msg(),
            waiting,
            health: engine.health(),
            report: &core.last().report,
            mode: engine.mode(),
            fault: engine.standing_fault(),
            last_fault: core.last_fault(),
            active_goal,
            counters: Counters {
                sim_sync_timeouts: self.sync.timeouts,
                nonfinite_outputs: core.nonfinite_outputs(),
                ..self.counters
            },
            sample_time,
            last_tare: engine.last_tare().copied(),
        });
        if self.ep().diagnostics.publish(msg).is_err() {
            self.counters.dropped_writes += 1;
        }
        if alloc_count::ENABLED {
            info!(target: "compliant_pivot::alloc", "{}", self.alloc.line());
        }
    }
}
