//! Book-keeping of an action's goals (`~/manipulate`, `~/calibrate`) for
//! ros2-client's synchronous ActionServer: each accepted goal's id, stamp,
//! request and engine ticket, finished goals kept for late `get_result`
//! requests, and the status array. Generic over the goal `G` and result `R`
//! messages. Which goal is active is the engine's to say
//! ([`Engine::active_goal`]); the book only maps its ticket to the action's
//! goal id. The engine numbers its tickets across both actions, so a book
//! ignores a ticket it does not know (the other action's).
//!
//! [`Engine::active_goal`]: compliant_pivot_core::engine::Engine::active_goal

use compliant_pivot_core::modes::GoalTicket;
use ros2_client::RmwRequestId;
use ros2_client::action::{GoalId, GoalInfo, GoalStatusEnum};
use ros2_client::action_msgs::{
    CancelGoalResponse, CancelGoalResponseEnum, GoalStatus, GoalStatusArray,
};
use ros2_client::builtin_interfaces::Time as RosTime;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Finished goals remembered for `get_result`.
const KEEP_FINISHED: usize = 32;

#[derive(Debug, Clone)]
pub struct GoalRecord<G, R> {
    pub ticket: GoalTicket,
    pub info: GoalInfo,
    /// The goal as requested.
    pub goal: G,
    pub status: GoalStatusEnum,
    pub result: Option<R>,
}

#[derive(Debug)]
pub struct Goals<G, R> {
    records: VecDeque<GoalRecord<G, R>>,
    /// `get_result` requests waiting for the active goal to end.
    pending: Vec<(RmwRequestId, GoalId)>,
}

/// The fields of action_msgs/CancelGoal's request, which ros2-client keeps
/// private (`CancelGoalRequest::goal_info` is `pub(crate)`); read by a serde
/// round trip.
#[derive(Serialize, Deserialize)]
struct CancelRequestFields {
    goal_info: GoalInfo,
}

/// The goal and stamp a cancel request names.
pub fn cancel_target(req: &ros2_client::action::CancelGoalRequest) -> Option<GoalInfo> {
    let v = serde_json::to_value(req).ok()?;
    let f: CancelRequestFields = serde_json::from_value(v).ok()?;
    Some(f.goal_info)
}

fn is_terminal(s: GoalStatusEnum) -> bool {
    matches!(
        s,
        GoalStatusEnum::Succeeded | GoalStatusEnum::Canceled | GoalStatusEnum::Aborted
    )
}

impl<G, R> Default for Goals<G, R> {
    fn default() -> Self {
        Goals {
            records: VecDeque::new(),
            pending: Vec::new(),
        }
    }
}

impl<G, R: Clone + Default> Goals<G, R> {
    pub fn new() -> Goals<G, R> {
        Goals::default()
    }

    pub fn find(&self, id: &GoalId) -> Option<&GoalRecord<G, R>> {
        self.records.iter().find(|r| r.info.goal_id == *id)
    }

    /// The action's goal id of the engine's goal `ticket`.
    pub fn id_of(&self, ticket: GoalTicket) -> Option<GoalId> {
        self.records
            .iter()
            .find(|r| r.ticket == ticket)
            .map(|r| r.info.goal_id)
    }

    /// The request of the engine's goal `ticket`.
    pub fn goal_of(&self, ticket: GoalTicket) -> Option<&G> {
        self.records
            .iter()
            .find(|r| r.ticket == ticket)
            .map(|r| &r.goal)
    }

    /// A goal was accepted (the engine's `ticket`) and starts executing now.
    pub fn start(&mut self, ticket: GoalTicket, id: GoalId, stamp: RosTime, goal: G) {
        self.records.push_back(GoalRecord {
            ticket,
            info: GoalInfo { goal_id: id, stamp },
            goal,
            status: GoalStatusEnum::Executing,
            result: None,
        });
        self.trim();
    }

    fn trim(&mut self) {
        while self.records.len() > KEEP_FINISHED {
            match self.records.iter().position(|r| is_terminal(r.status)) {
                Some(i) => {
                    self.records.remove(i);
                }
                None => break,
            }
        }
    }

    /// End the goal `ticket`. Returns its id and the `get_result` requests to answer now.
    pub fn finish(
        &mut self,
        ticket: GoalTicket,
        status: GoalStatusEnum,
        result: R,
    ) -> Option<(GoalId, Vec<RmwRequestId>)> {
        let r = self
            .records
            .iter_mut()
            .find(|r| r.ticket == ticket && !is_terminal(r.status))?;
        r.status = status;
        r.result = Some(result);
        let id = r.info.goal_id;
        let (now, keep): (Vec<_>, Vec<_>) = self.pending.drain(..).partition(|(_, g)| *g == id);
        self.pending = keep;
        Some((id, now.into_iter().map(|(r, _)| r).collect()))
    }

    /// A `get_result` request: the answer now, or `None` when it must wait.
    pub fn result_request(&mut self, req: RmwRequestId, id: GoalId) -> Option<(GoalStatusEnum, R)> {
        match self.find(&id) {
            Some(r) if is_terminal(r.status) => {
                Some((r.status, r.result.clone().unwrap_or_default()))
            }
            Some(_) => {
                self.pending.push((req, id));
                None
            }
            None => Some((GoalStatusEnum::Unknown, R::default())),
        }
    }

    /// Which goal a cancel request cancels (the active one, or none), and the
    /// response to send if it cancels none.
    pub fn cancel_request(
        &self,
        active: Option<GoalTicket>,
        target: &GoalInfo,
    ) -> Result<GoalInfo, CancelGoalResponse> {
        let zero_id = target.goal_id == GoalId::ZERO;
        let zero_stamp = target.stamp == RosTime::ZERO;
        let active = active.and_then(|t| self.records.iter().find(|r| r.ticket == t));
        if let Some(active) = active {
            let by_id = !zero_id && active.info.goal_id == target.goal_id;
            let by_stamp = !zero_stamp && active.info.stamp <= target.stamp;
            let all = zero_id && zero_stamp;
            if by_id || by_stamp || all {
                return Ok(active.info.clone());
            }
        }
        let code = if zero_id {
            CancelGoalResponseEnum::None
        } else {
            match self.find(&target.goal_id) {
                Some(r) if is_terminal(r.status) => CancelGoalResponseEnum::GoalTerminated,
                _ => CancelGoalResponseEnum::UnknownGoal,
            }
        };
        Err(CancelGoalResponse {
            return_code: code,
            goals_canceling: vec![],
        })
    }

    pub fn status_array(&self) -> GoalStatusArray {
        GoalStatusArray {
            status_list: self
                .records
                .iter()
                .map(|r| GoalStatus {
                    goal_info: r.info.clone(),
                    status: r.status,
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msg::{CalibrateGoal, CalibrateResult, ManipulateGoal, ManipulateResult};

    #[test]
    fn goal_life_cycle() {
        let mut g = Goals::<ManipulateGoal, ManipulateResult>::new();
        let id = GoalId::new_random();
        let ticket = GoalTicket(7);
        g.start(ticket, id, RosTime::new(10, 0), ManipulateGoal::default());
        assert_eq!(g.id_of(ticket), Some(id));
        let rq = RmwRequestId::default();
        assert!(g.result_request(rq, id).is_none());
        let info = g
            .cancel_request(
                Some(ticket),
                &GoalInfo {
                    goal_id: GoalId::ZERO,
                    stamp: RosTime::ZERO,
                },
            )
            .unwrap();
        assert_eq!(info.goal_id, id);
        let (done, waiting) = g
            .finish(
                ticket,
                GoalStatusEnum::Canceled,
                ManipulateResult {
                    message: "x".into(),
                    ..Default::default()
                },
            )
            .unwrap();
        assert_eq!((done, waiting.len()), (id, 1));
        let (status, result) = g.result_request(rq, id).unwrap();
        assert_eq!(
            (status, result.message.as_str()),
            (GoalStatusEnum::Canceled, "x")
        );
        let err = g
            .cancel_request(
                None,
                &GoalInfo {
                    goal_id: id,
                    stamp: RosTime::ZERO,
                },
            )
            .unwrap_err();
        assert_eq!(err.return_code, CancelGoalResponseEnum::GoalTerminated);
        assert_eq!(g.status_array().status_list.len(), 1);
        assert_eq!(
            g.result_request(rq, GoalId::new_random()).unwrap().0,
            GoalStatusEnum::Unknown
        );
    }

    /// Each action's book knows its own tickets only: the other action's
    /// end and cancel pass it by.
    #[test]
    fn a_book_ignores_the_other_actions_tickets() {
        let mut manipulate = Goals::<ManipulateGoal, ManipulateResult>::new();
        let mut calibrate = Goals::<CalibrateGoal, CalibrateResult>::new();
        let (m, c) = (GoalId::new_random(), GoalId::new_random());
        manipulate.start(
            GoalTicket(1),
            m,
            RosTime::new(1, 0),
            ManipulateGoal::default(),
        );
        let goal = CalibrateGoal {
            parameter_file: "/tmp/grasp.yaml".into(),
            ..Default::default()
        };
        calibrate.start(GoalTicket(2), c, RosTime::new(2, 0), goal);
        assert_eq!(
            calibrate.goal_of(GoalTicket(2)).unwrap().parameter_file,
            "/tmp/grasp.yaml"
        );
        assert!(
            manipulate
                .finish(
                    GoalTicket(2),
                    GoalStatusEnum::Succeeded,
                    ManipulateResult::default()
                )
                .is_none()
        );
        assert_eq!(
            manipulate.find(&m).unwrap().status,
            GoalStatusEnum::Executing
        );
        // A cancel of everything on ~/manipulate while the calibration runs cancels nothing.
        let all = GoalInfo {
            goal_id: GoalId::ZERO,
            stamp: RosTime::ZERO,
        };
        assert!(
            manipulate
                .cancel_request(Some(GoalTicket(2)), &all)
                .is_err()
        );
        assert_eq!(
            calibrate
                .cancel_request(Some(GoalTicket(2)), &all)
                .unwrap()
                .goal_id,
            c
        );
    }
}
