//! The services and the action, served from the loop: each request handed
//! to the node core, its reply held until the client can hear it.

use super::*;

impl Runtime {
    // --- services and the actions --------------------------------------------------------

    pub(super) fn serve_services(&mut self) {
        let mut outs = std::mem::take(&mut self.outs);
        self.serve_tare();
        self.serve_stop(&mut outs);
        let Runtime {
            ep, core, replies, ..
        } = self;
        let ep = ep.as_mut().expect("endpoints");
        let changed = ep.params.serve(core.engine_mut(), &replies.gate);
        if !changed.is_empty() {
            debug!(target: "compliant_pivot", "parameters changed: {}", changed.join(", "));
        }
        if changed.iter().any(|n| n == "use_sim_time") {
            self.use_sim_time_set();
        }
        self.publish(&mut outs);
        self.outs = outs;
    }

    /// Tare requests: accepted (the reply waits for the tare's end, see
    /// `publish::tare_done`) or refused at once with the reason.
    fn serve_tare(&mut self) {
        let Runtime {
            ep, core, replies, ..
        } = self;
        let srv = &ep.as_ref().expect("endpoints").tare;
        while let Ok(Some((id, _))) = srv.receive_request() {
            match core.tare() {
                Ok(()) => replies.tare_waiting.push(id),
                Err(why) => {
                    let resp = TriggerResponse {
                        success: false,
                        message: why.to_string(),
                    };
                    replies.tare.reply(&replies.gate, id, resp, |id, r| {
                        drop(srv.send_response(id, r))
                    });
                }
            }
        }
    }

    /// Stop requests: the goal (if any) aborted, zero twist at once.
    fn serve_stop(&mut self, outs: &mut Vec<Out>) {
        let now = self.clock.now().unwrap_or_default();
        let Runtime {
            ep, core, replies, ..
        } = self;
        let srv = &ep.as_ref().expect("endpoints").stop;
        while let Ok(Some((id, _))) = srv.receive_request() {
            let message = if core.stop(now, outs) {
                "goal aborted, zero twist commanded"
            } else {
                "zero twist commanded"
            };
            let resp = TriggerResponse {
                success: true,
                message: message.into(),
            };
            replies.stop.reply(&replies.gate, id, resp, |id, r| {
                drop(srv.send_response(id, r))
            });
        }
    }

    pub(super) fn serve_action(&mut self) {
        let now = self.clock.now();
        let mut outs = std::mem::take(&mut self.outs);
        let Runtime {
            ep,
            core,
            replies,
            goals,
            calibrations,
            topics,
            ..
        } = self;
        let ep = ep.as_ref().expect("endpoints");
        let gate = &replies.gate;
        let (clock, at) = (&topics.clock, now.unwrap_or_default());
        goals.serve_goals(&ep.action, gate, core, now, clock);
        calibrations.serve_goals(&ep.calibrate, gate, core, now, clock);
        goals.serve_cancels(&ep.action, gate, core, at, &mut outs);
        calibrations.serve_cancels(&ep.calibrate, gate, core, at, &mut outs);
        goals.serve_results(&ep.action, gate);
        calibrations.serve_results(&ep.calibrate, gate);
        self.publish(&mut outs);
        self.outs = outs;
    }
}
