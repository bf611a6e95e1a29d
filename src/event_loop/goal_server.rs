//! The `~/manipulate` action: goal requests checked and handed to the
//! engine, cancel requests, result requests, and the results of goals the
//! engine ended. The engine owns the goal; this file speaks the action
//! protocol around it ([`Goals`] maps its tickets to the action's ids).

use super::replies::Replies;
use crate::endpoints::ManipulateServer;
use crate::goals::{self, Goals};
use crate::msg::*;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::{Events, Goal, GoalKind, GoalTicket};
use compliant_pivot_core::status::{AbortReason, GoalOutcome, GoalRefusal};
use log::{info, warn};
use ros2_client::action::{GetResultResponse, GoalId, GoalStatusEnum, SendGoalResponse};
use std::fmt;

/// Why the node refused a goal.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// The engine's reason.
    Engine(GoalRefusal),
    /// `mode` is neither MODE_REGULATE nor MODE_PIVOT.
    UnknownMode(u8),
    /// An input has not arrived yet.
    Waiting(String),
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Engine(r) => write!(f, "{r}"),
            Refusal::UnknownMode(m) => {
                write!(
                    f,
                    "mode {m} is neither MODE_REGULATE (0) nor MODE_PIVOT (1)"
                )
            }
            Refusal::Waiting(why) => write!(f, "{why}"),
        }
    }
}

/// The engine's goal of a `Manipulate` goal message.
pub fn goal_of(g: &ManipulateGoal) -> Result<Goal, Refusal> {
    let kind = match g.mode {
        ManipulateGoal::MODE_REGULATE => GoalKind::Regulate,
        ManipulateGoal::MODE_PIVOT => GoalKind::Pivot,
        m => return Err(Refusal::UnknownMode(m)),
    };
    Ok(Goal {
        kind,
        approach: g.approach,
        x_d: g.x_d,
        theta_d: g.theta_d,
        f_d: g.f_d,
        duration: g.duration,
    })
}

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
    /// The action's id of the engine's active goal (for feedback).
    pub fn active_id(&self, engine: &Engine) -> Option<GoalId> {
        engine.active_goal().and_then(|t| self.book.id_of(t))
    }

    /// Goal requests: each accepted or refused, with the reason in the log.
    /// Returns true if one was accepted.
    pub fn serve_goals(
        &mut self,
        action: &ManipulateServer,
        replies: &mut Replies,
        engine: &mut Engine,
        waiting: Option<&str>,
    ) -> bool {
        let mut accepted_any = false;
        while let Ok(Some((req_id, req))) = action.receive_goal() {
            let g = req.goal;
            let verdict = goal_of(&g).and_then(|goal| {
                if let Some(why) = waiting {
                    return Err(Refusal::Waiting(why.to_string()));
                }
                engine.start_goal(goal).map_err(Refusal::Engine)
            });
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
                    accepted_any = true;
                }
                Err(why) => {
                    warn!(target: "compliant_pivot", "goal {:?} rejected: {why}", req.goal_id)
                }
            }
        }
        accepted_any
    }

    /// Cancel requests: the engine's goal cancelled (its end comes back in the events).
    pub fn serve_cancels(
        &mut self,
        action: &ManipulateServer,
        replies: &mut Replies,
        engine: &mut Engine,
    ) -> Events {
        let mut events = Events::default();
        while let Ok(Some((req_id, req))) = action.receive_cancel_request() {
            let Some(target) = goals::cancel_target(&req) else {
                warn!(target: "compliant_pivot", "unreadable cancel request");
                continue;
            };
            let resp = match self.book.cancel_request(engine.active_goal(), &target) {
                Ok(info) => {
                    events = events.and(engine.cancel_goal());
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
        events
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
