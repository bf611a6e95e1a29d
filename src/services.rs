//! `~/tare` and `~/stop` (std_srvs/Trigger), answered from the engine.

use crate::endpoints::Trigger;
use crate::msg::TriggerResponse;
use crate::replies::Gate;
use crate::replies::Pending;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::Events;
use log::{info, warn};

/// Tare requests: accepted out of contact, refused with the reason.
pub fn serve_tare(
    srv: &Trigger,
    pending: &mut Pending<TriggerResponse>,
    gate: &Gate,
    engine: &mut Engine,
) {
    while let Ok(Some((id, _))) = srv.receive_request() {
        let resp = match engine.tare() {
            Ok(()) => {
                let n = engine.config().sensor.tare_samples;
                info!(target: "compliant_pivot", "tare: averaging the next {n} wrench samples");
                TriggerResponse {
                    success: true,
                    message: format!("taring over the next {n} wrench samples"),
                }
            }
            Err(why) => {
                warn!(target: "compliant_pivot", "tare refused: {why}");
                TriggerResponse {
                    success: false,
                    message: why.to_string(),
                }
            }
        };
        pending.reply(gate, id, resp, |id, r| drop(srv.send_response(id, r)));
    }
}

/// Stop requests: the goal (if any) aborted. The events for the goal server,
/// and whether any request came (a stop commands zero even without a goal).
pub fn serve_stop(
    srv: &Trigger,
    pending: &mut Pending<TriggerResponse>,
    gate: &Gate,
    engine: &mut Engine,
) -> (Events, bool) {
    let mut events = Events::default();
    let mut served = false;
    while let Ok(Some((id, _))) = srv.receive_request() {
        served = true;
        let ev = engine.stop();
        let had_goal = ev.ended.is_some();
        events = events.and(ev);
        info!(target: "compliant_pivot", "stop: zero twist commanded{}", if had_goal { ", goal aborted" } else { "" });
        let message = if had_goal {
            "goal aborted, zero twist commanded"
        } else {
            "zero twist commanded"
        };
        let resp = TriggerResponse {
            success: true,
            message: message.into(),
        };
        pending.reply(gate, id, resp, |id, r| drop(srv.send_response(id, r)));
    }
    (events, served)
}
