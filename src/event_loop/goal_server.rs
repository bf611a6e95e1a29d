//! The `~/manipulate` action: goal requests checked and handed to the
//! engine, cancel requests, result requests, and the results of goals the
//! engine ended. The engine owns the goal; this file speaks the action
//! protocol around it ([`Goals`] maps its tickets to the action's ids).

use super::replies::Replies;
use crate::endpoints::ManipulateServer;
use crate::goals::{self, Goals};
use crate::node_core::{NodeCore, Out};
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use compliant_pivot_core::modes::GoalTicket;
use compliant_pivot_core::status::{AbortReason, GoalOutcome};
use log::{info, warn};
use ros2_client::action::{GetResultResponse, GoalId, GoalStatusEnum, SendGoalResponse};

/// The action status a goal's outcome ends it with.
pub fn status_of(o: &GoalOutcome) -> GoalStatusEnum {
    match o {
        GoalOutcome::Succeeded { .. } => GoalStatusEnum::Succeeded,
        GoalOutcome::Aborted(AbortReason::Cancelled) => GoalStatusEnum::Canceled,
        GoalOutcome::Aborted(_) => GoalStatusEnum::Aborted,
    }
}

#[derive(Default)]
pub struct GoalServer {
    book: Goals,
}

impl GoalServer {
    /// The action's id of the goal `ticket` (for feedback).
    pub fn id_of(&self, ticket: GoalTicket) -> Option<GoalId> {
        self.book.id_of(ticket)
    }

    /// Goal requests: each accepted or refused by the node core, with the
    /// reason in the log.
    pub fn serve_goals(
        &mut self,
        action: &ManipulateServer,
        replies: &mut Replies,
        core: &mut NodeCore,
        now: Option<NodeTime>,
        clock_topic: &str,
    ) {
        while let Ok(Some((req_id, req))) = action.receive_goal() {
            let g = req.goal;
            let verdict = core.request_goal(&g, now, clock_topic);
            let stamp = ros2_client::builtin_interfaces::Time::now();
            let resp = SendGoalResponse {
                accepted: verdict.is_ok(),
                stamp,
            };
            replies.goal.reply(&replies.gate, req_id, resp, |id, r| {
                drop(action.send_goal_response(id, r))
            });
            match verdict {
                Ok(ticket) => {
                    info!(
                        target: "compliant_pivot",
                        "goal {:?} accepted: {}{} x_d {} theta_d {} f_d {} for {} s",
                        req.goal_id,
                        if g.mode == ManipulateGoal::MODE_PIVOT { "pivot" } else { "regulate" },
                        if g.approach { " after an approach," } else { "," },
                        g.x_d,
                        g.theta_d,
                        g.f_d,
                        g.duration
                    );
                    self.book.start(ticket, req.goal_id, stamp);
                    let _ = action.send_goal_statuses(self.book.status_array());
                }
                Err(why) => {
                    warn!(target: "compliant_pivot", "goal {:?} rejected: {why}", req.goal_id)
                }
            }
        }
    }

    /// Cancel requests: the core's goal cancelled (its end comes back in `outs`).
    pub fn serve_cancels(
        &mut self,
        action: &ManipulateServer,
        replies: &mut Replies,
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
                    ros2_client::action::CancelGoalResponse {
                        return_code: ros2_client::action_msgs::CancelGoalResponseEnum::None,
                        goals_canceling: vec![info],
                    }
                }
                Err(resp) => resp,
            };
            replies.cancel.reply(&replies.gate, req_id, resp, |id, r| {
                drop(action.send_cancel_response(id, r))
            });
        }
    }

    /// Result requests: answered now for ended goals, held for the active one.
    pub fn serve_results(&mut self, action: &ManipulateServer, replies: &mut Replies) {
        while let Ok(Some((req_id, req))) = action.receive_result_request() {
            if let Some((status, result)) = self.book.result_request(req_id, req.goal_id) {
                let resp = GetResultResponse { status, result };
                replies.result.reply(&replies.gate, req_id, resp, |id, r| {
                    drop(action.send_result(id, r))
                });
            }
        }
    }

    /// The engine ended the goal `ticket`: its result to every waiting client, new statuses.
    pub fn finish(
        &mut self,
        action: &ManipulateServer,
        replies: &mut Replies,
        ticket: GoalTicket,
        outcome: &GoalOutcome,
        final_state: ContactState,
    ) {
        let status = status_of(outcome);
        let result = ManipulateResult {
            success: outcome.success(),
            message: outcome.to_string(),
            final_state,
        };
        let Some((id, waiting)) = self.book.finish(ticket, status, result.clone()) else {
            return;
        };
        info!(target: "compliant_pivot", "goal {id:?} {status:?}: {}", result.message);
        for req in waiting {
            let resp = GetResultResponse {
                status,
                result: result.clone(),
            };
            replies.result.reply(&replies.gate, req, resp, |id, r| {
                drop(action.send_result(id, r))
            });
        }
        let _ = action.send_goal_statuses(self.book.status_array());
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
    }
}
