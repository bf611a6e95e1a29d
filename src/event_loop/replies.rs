//! The node's held service replies (tare, stop; the actions' three services
//! are their servers', `goal_server`) and the parameter services' own queue,
//! flushed through the [`Gate`] once their client can hear them
//! (crate::ros::replies).

use crate::endpoints::Endpoints;
use crate::ros::msg::TriggerResponse;
use crate::ros::replies::{Gate, Pending};
use std::time::{Duration, Instant};

/// Every reply the node holds, one queue per service, and the gate they wait on.
pub struct Replies {
    pub gate: Gate,
    pub tare: Pending<TriggerResponse>,
    /// Tare requests accepted, answered (through `tare`) when the tare ends.
    pub tare_waiting: Vec<ros2_client::RmwRequestId>,
    pub stop: Pending<TriggerResponse>,
    next_update: Instant,
}

impl Replies {
    pub fn new(gate: Gate, t: &crate::topics::Topics) -> Replies {
        Replies {
            gate,
            tare: Pending::new(&t.tare),
            tare_waiting: Vec::new(),
            stop: Pending::new(&t.stop),
            next_update: Instant::now(),
        }
    }

    /// Send what can be sent (`actions`: the action servers hold replies,
    /// which they flush themselves after this). The participant's status events are read at
    /// 20 Hz when nothing waits (the channel holds 2048), not on every 1 kHz
    /// wake-up: the read takes a lock the RustDDS discovery thread also takes.
    pub fn flush(&mut self, ep: &mut Endpoints, actions: bool, now: Instant) {
        let pending =
            !(self.tare.is_empty() && self.stop.is_empty()) || actions || ep.params.pending();
        if pending || now >= self.next_update {
            self.gate.update();
            self.next_update = now + Duration::from_millis(50);
        }
        if !pending {
            return;
        }
        let g = &self.gate;
        self.tare
            .flush(g, now, |id, r| drop(ep.tare.send_response(id, r)));
        self.stop
            .flush(g, now, |id, r| drop(ep.stop.send_response(id, r)));
        if ep.params.pending() {
            ep.params.flush(g, now);
        }
    }
}
