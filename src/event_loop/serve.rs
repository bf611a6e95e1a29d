//! The services and the action, served from the loop.

use super::*;

impl Runtime {
    // --- services and the action ---------------------------------------------------------

    pub(super) fn serve_services(&mut self) {
        let Runtime {
            ep,
            engine,
            replies,
            ..
        } = self;
        let ep = ep.as_mut().expect("endpoints");
        services::serve_tare(
            &ep.tare,
            &mut replies.tare,
            &replies.gate,
            engine,
            &mut replies.tare_waiting,
        );
        let (stopped, stop_served) =
            services::serve_stop(&ep.stop, &mut replies.stop, &replies.gate, engine);
        let changed = ep.params.serve(engine, &replies.gate);
        if !changed.is_empty() {
            debug!(target: "compliant_pivot", "parameters changed: {}", changed.join(", "));
        }
        let stamp = self.stamp_now();
        if stop_served && stopped.ended.is_none() {
            // A stop with no goal still commands zero at once.
            self.publish_zero(stamp);
        }
        self.handle(stopped, stamp);
    }

    pub(super) fn serve_action(&mut self) {
        let now = self.clock.now();
        let waiting = match now.map(|t| self.poses(t)) {
            None => Some(format!("use_sim_time: waiting for {}", self.topics.clock)),
            Some(Err(Block::Waiting(why))) => Some(why),
            Some(_) => None,
        };
        let ep = self.ep.as_ref().expect("endpoints");
        if self.goals.serve_goals(
            &ep.action,
            &mut self.replies,
            &mut self.engine,
            waiting.as_deref(),
        ) {
            self.schedule.feedback.restart(now.unwrap_or_default());
        }
        let cancelled = self
            .goals
            .serve_cancels(&ep.action, &mut self.replies, &mut self.engine);
        self.goals.serve_results(&ep.action, &mut self.replies);
        let stamp = self.stamp_now();
        self.handle(cancelled, stamp);
    }
}
