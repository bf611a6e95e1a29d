//! The node's held service replies (tare, stop, the action's three
//! services) and the parameter services' own queue, flushed through the
//! [`Gate`] once their client can hear them (crate::ros::replies).

use crate::endpoints::Endpoints;
use crate::ros::msg::{ManipulateResult, TriggerResponse};
use crate::ros::replies::{Gate, Pending};
use ros2_client::action::{CancelGoalResponse, GetResultResponse, SendGoalResponse};
use std::time::{Duration, Instant};

/// Every reply the node holds, one queue per service, and the gate they wait on.
pub struct Replies {
    pub gate: Gate,
    pub tare: Pending<TriggerResponse>,
    /// Tare requests accepted, answered (through `tare`) when the tare ends.
    pub tare_waiting: Vec<ros2_client::RmwRequestId>,
    pub stop: Pending<TriggerResponse>,
    pub goal: Pending<SendGoalResponse>,
    pub cancel: Pending<CancelGoalResponse>,
    pub result: Pending<GetResultResponse<ManipulateResult>>,
    next_update: Instant,
}

impl Replies {
    pub fn new(gate: Gate, t: &crate::topics::Topics) -> Replies {
        let action = |s: &str| format!("{}/_action/{s}", t.manipulate);
        Replies {
            gate,
            tare: Pending::new(&t.tare),
            tare_waiting: Vec::new(),
            stop: Pending::new(&t.stop),
            goal: Pending::new(&action("send_goal")),
            cancel: Pending::new(&action("cancel_goal")),
            result: Pending::new(&action("get_result")),
            next_update: Instant::now(),
        }
    }

    /// Send what can be sent. The participant's status events are read at
    /// 20 Hz when nothing waits (the channel holds 2048), not on every 1 kHz
    /// wake-up: the read takes a lock the RustDDS discovery thread also takes.
    pub fn flush(&mut self, ep: &mut Endpoints, now: Instant) {
        let pending = !(self.tare.is_empty()
            && self.stop.is_empty()
            && self.goal.is_empty()
            && self.cancel.is_empty()
            && self.result.is_empty())
            || ep.params.pending();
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
        self.goal
            .flush(g, now, |id, r| drop(ep.action.send_goal_response(id, r)));
        self.cancel
            .flush(g, now, |id, r| drop(ep.action.send_cancel_response(id, r)));
        self.result
            .flush(g, now, |id, r| drop(ep.action.send_result(id, r)));
        if ep.params.pending() {
            ep.params.flush(g, now);
        }
    }
}
