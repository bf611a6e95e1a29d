//! The actions `~/manipulate` and `~/calibrate`: goal requests checked and
//! handed to the node core, cancel requests, result requests, and the
//! results of goals the engine ended. One [`GoalServer`] for both, generic
//! over the [`Action`]: the engine owns the goal (one at a time across both
//! actions); this file speaks the action protocol around it ([`Goals`] maps
//! its tickets to the action's ids, and each server ignores the other's).

use crate::goals::{self, Goals};
use crate::node_core::{NodeCore, Out, Refusal};
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use crate::ros::replies::{Gate, Pending};
use compliant_pivot_core::modes::GoalTicket;
use compliant_pivot_core::status::{AbortReason, GoalOutcome};
use log::{info, warn};
use ros2_client::Message;
use ros2_client::action::{
    ActionServer, CancelGoalResponse, GetResultResponse, GoalId, GoalStatusEnum, SendGoalResponse,
};
use std::time::Instant;

/// The action status a goal's outcome ends it with.
pub fn status_of(o: &GoalOutcome) -> GoalStatusEnum {
    match o {
        GoalOutcome::Succeeded { .. } => GoalStatusEnum::Succeeded,
        GoalOutcome::Aborted(AbortReason::Cancelled) => GoalStatusEnum::Canceled,
        GoalOutcome::Aborted(_) => GoalStatusEnum::Aborted,
    }
}

/// An action the node serves: its messages and how its goal reaches the core.
pub trait Action {
    type Goal: Message + Clone + 'static;
    type Result: Message + Clone + Default + 'static;
    type Feedback: Message + 'static;
    /// The goal's name in the log ("goal", "calibration").
    const LABEL: &'static str;
    /// The goal handed to the core: the engine's ticket, or why it is refused.
    fn request(
        core: &mut NodeCore,
        g: &Self::Goal,
        now: Option<NodeTime>,
        clock_topic: &str,
    ) -> Result<GoalTicket, Refusal>;
    /// What the log says of an accepted goal.
    fn describe(g: &Self::Goal) -> String;
    /// A result's message, for the log.
    fn message(r: &Self::Result) -> &str;
}

/// An [`Action`] of the node's: the struct, its messages, its label and the
/// [`NodeCore`] request it makes; what the log says of a goal is `describe`.
macro_rules! action {
    ($(#[$m:meta])* $name:ident {
        goal: $g:ty, result: $r:ty, feedback: $f:ty, label: $l:literal,
        request: $req:path, describe: $d:path $(,)?
    }) => {
        $(#[$m])*
        pub struct $name;
        impl Action for $name {
            type Goal = $g;
            type Result = $r;
            type Feedback = $f;
            const LABEL: &'static str = $l;
            fn request(
                core: &mut NodeCore,
                g: &$g,
                now: Option<NodeTime>,
                clock_topic: &str,
            ) -> Result<GoalTicket, Refusal> {
                $req(core, g, now, clock_topic)
            }
            fn describe(g: &$g) -> String {
                $d(g)
            }
            fn message(r: &$r) -> &str {
                &r.message
            }
        }
    };
}

action!(
    /// `~/manipulate`.
    Manipulate {
        goal: ManipulateGoal,
        result: ManipulateResult,
        feedback: ManipulateFeedback,
        label: "goal",
        request: NodeCore::request_goal,
        describe: describe_manipulate,
    }
);

action!(
    /// `~/calibrate`.
    Calibrate {
        goal: CalibrateGoal,
        result: CalibrateResult,
        feedback: CalibrateFeedback,
        label: "calibration",
        request: NodeCore::request_calibration,
        describe: describe_calibrate,
    }
);

fn describe_manipulate(g: &ManipulateGoal) -> String {
    format!(
        "{}{} x_d {} theta_d {} f_d {} for {} s",
        if g.mode == ManipulateGoal::MODE_PIVOT {
            "pivot"
        } else {
            "regulate"
        },
        if g.approach {
            " after an approach,"
        } else {
            ","
        },
        g.x_d,
        g.theta_d,
        g.f_d,
        g.duration
    )
}

fn describe_calibrate(g: &CalibrateGoal) -> String {
    let r = crate::calibration::request_of(g);
    format!(
        "free space, then contact at {:?} N, at most {} s{}",
        r.force_levels,
        r.timeout,
        if g.parameter_file.is_empty() {
            String::new()
        } else {
            format!("; parameter file {}", g.parameter_file)
        }
    )
}

pub type Server<A> =
    ActionServer<<A as Action>::Goal, <A as Action>::Result, <A as Action>::Feedback>;

/// The replies of an action's three services, held until their client can hear them.
struct ActionReplies<R> {
    goal: Pending<SendGoalResponse>,
    cancel: Pending<CancelGoalResponse>,
    result: Pending<GetResultResponse<R>>,
}

pub struct GoalServer<A: Action> {
    book: Goals<A::Goal, A::Result>,
    replies: ActionReplies<A::Result>,
}

impl<A: Action> GoalServer<A> {
    /// The server of the action `name` (its resolved name).
    pub fn new(name: &str) -> GoalServer<A> {
        let service = |s: &str| format!("{name}/_action/{s}");
        GoalServer {
            book: Goals::new(),
            replies: ActionReplies {
                goal: Pending::new(&service("send_goal")),
                cancel: Pending::new(&service("cancel_goal")),
                result: Pending::new(&service("get_result")),
            },
        }
    }

    /// The action's id of the goal `ticket` (for feedback).
    pub fn id_of(&self, ticket: GoalTicket) -> Option<GoalId> {
        self.book.id_of(ticket)
    }

    /// The request of the goal `ticket`.
    pub fn goal_of(&self, ticket: GoalTicket) -> Option<&A::Goal> {
        self.book.goal_of(ticket)
    }

    /// Replies are held.
    pub fn pending(&self) -> bool {
        !(self.replies.goal.is_empty()
            && self.replies.cancel.is_empty()
            && self.replies.result.is_empty())
    }

    /// Send the held replies that can be sent.
    pub fn flush(&mut self, gate: &Gate, action: &Server<A>, now: Instant) {
        let r = &mut self.replies;
        r.goal
            .flush(gate, now, |id, x| drop(action.send_goal_response(id, x)));
        r.cancel
            .flush(gate, now, |id, x| drop(action.send_cancel_response(id, x)));
        r.result
            .flush(gate, now, |id, x| drop(action.send_result(id, x)));
    }

    /// Goal requests: each accepted or refused by the node core, with the
    /// reason in the log.
    pub fn serve_goals(
        &mut self,
        action: &Server<A>,
        gate: &Gate,
        core: &mut NodeCore,
        now: Option<NodeTime>,
        clock_topic: &str,
    ) {
        while let Ok(Some((req_id, req))) = action.receive_goal() {
            let g = req.goal;
            let verdict = A::request(core, &g, now, clock_topic);
            let stamp = ros2_client::builtin_interfaces::Time::now();
            let resp = SendGoalResponse {
                accepted: verdict.is_ok(),
                stamp,
            };
            self.replies.goal.reply(gate, req_id, resp, |id, r| {
                drop(action.send_goal_response(id, r))
            });
            match verdict {
                Ok(ticket) => {
                    info!(
                        target: "compliant_pivot",
                        "{} {:?} accepted: {}",
                        A::LABEL,
                        req.goal_id,
                        A::describe(&g)
                    );
                    self.book.start(ticket, req.goal_id, stamp, g);
                    let _ = action.send_goal_statuses(self.book.status_array());
                }
                Err(why) => {
                    warn!(target: "compliant_pivot", "{} {:?} rejected: {why}", A::LABEL, req.goal_id)
                }
            }
        }
    }

    /// Cancel requests: the core's goal cancelled if it is this action's
    /// (its end comes back in `outs`).
    pub fn serve_cancels(
        &mut self,
        action: &Server<A>,
        gate: &Gate,
        core: &mut NodeCore,
        now: NodeTime,
        outs: &mut Vec<Out>,
    ) {
        while let Ok(Some((req_id, req))) = action.receive_cancel_request() {
            let Some(target) = goals::cancel_target(&req) else {
                warn!(target: "compliant_pivot", "unreadable cancel request");
                continue;
            };
            let resp = match self.book.cancel_request(core.active_goal(), &target) {
                Ok(info) => {
                    core.cancel_goal(now, outs);
                    CancelGoalResponse {
                        return_code: ros2_client::action_msgs::CancelGoalResponseEnum::None,
                        goals_canceling: vec![info],
                    }
                }
                Err(resp) => resp,
            };
            self.replies.cancel.reply(gate, req_id, resp, |id, r| {
                drop(action.send_cancel_response(id, r))
            });
        }
    }

    /// Result requests: answered now for ended goals, held for the active one.
    pub fn serve_results(&mut self, action: &Server<A>, gate: &Gate) {
        while let Ok(Some((req_id, req))) = action.receive_result_request() {
            if let Some((status, result)) = self.book.result_request(req_id, req.goal_id) {
                let resp = GetResultResponse { status, result };
                self.replies
                    .result
                    .reply(gate, req_id, resp, |id, r| drop(action.send_result(id, r)));
            }
        }
    }

    /// The engine ended the goal `ticket` with `status`: its result to every
    /// waiting client, new statuses. A ticket of the other action's: nothing.
    pub fn finish(
        &mut self,
        action: &Server<A>,
        gate: &Gate,
        ticket: GoalTicket,
        status: GoalStatusEnum,
        result: A::Result,
    ) {
        let Some((id, waiting)) = self.book.finish(ticket, status, result.clone()) else {
            return;
        };
        info!(target: "compliant_pivot", "{} {id:?} {status:?}: {}", A::LABEL, A::message(&result));
        for req in waiting {
            let resp = GetResultResponse {
                status,
                result: result.clone(),
            };
            self.replies
                .result
                .reply(gate, req, resp, |id, r| drop(action.send_result(id, r)));
        }
        let _ = action.send_goal_statuses(self.book.status_array());
    }
}

/// The result of a `~/manipulate` goal the engine ended.
pub fn manipulate_result(outcome: &GoalOutcome, final_state: ContactState) -> ManipulateResult {
    ManipulateResult {
        success: outcome.success(),
        message: outcome.to_string(),
        final_state,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node_core::{Refusal, goal_of};
    use compliant_pivot_core::modes::GoalKind;
    use compliant_pivot_core::status::FaultKind;

    #[test]
    fn goal_messages_map_to_engine_goals_and_outcomes_to_statuses() {
        let m = ManipulateGoal {
            mode: ManipulateGoal::MODE_PIVOT,
            approach: true,
            x_d: 0.2,
            theta_d: 0.3,
            f_d: -1.25,
            duration: 5.0,
        };
        let g = goal_of(&m).unwrap();
        assert_eq!(
            (g.kind, g.approach, g.duration),
            (GoalKind::Pivot, true, 5.0)
        );
        let bad = ManipulateGoal { mode: 7, ..m };
        assert_eq!(goal_of(&bad), Err(Refusal::UnknownMode(7)));
        assert_eq!(
            status_of(&GoalOutcome::Aborted(AbortReason::Cancelled)),
            GoalStatusEnum::Canceled
        );
        assert_eq!(
            status_of(&GoalOutcome::Aborted(AbortReason::Fault(
                FaultKind::NonFiniteInput
            ))),
            GoalStatusEnum::Aborted
        );
        assert_eq!(
            status_of(&GoalOutcome::Succeeded {
                after: 1.0,
                error: [0.0; 3]
            }),
            GoalStatusEnum::Succeeded
        );
        assert!(Calibrate::describe(&CalibrateGoal::default()).contains("60 s"));
    }
}
