//! The mode machine (docs/design.md §5), the one owner of goal and fault
//! state:
//!
//! ```text
//! Idle --goal--> Approach --contact--> Regulate | Pivot --duration--> Hold
//!   ^   (no approach: straight to Regulate | Pivot)   |                |
//!   +----- cancel, stop, contact lost, timeout -------+---- goal ------+
//! any --fault--> Fault --cause gone--> Idle
//! ```
//!
//! Every transition that ends a goal or raises or clears a fault returns
//! [`Events`], so the caller (the node's goal server) learns of it exactly once.

use crate::status::{AbortReason, FaultKind, GoalOutcome};
use nalgebra::UnitQuaternion;

/// Operating mode; the numbers are ContactState's MODE_* constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    #[default]
    Idle = 0,
    Approach = 1,
    Regulate = 2,
    Pivot = 3,
    Hold = 4,
    Fault = 5,
    /// A calibration (crate::calibrate) is running.
    Calibrate = 6,
}

/// What a goal asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalKind {
    Regulate,
    Pivot,
    /// A calibration: [`crate::engine::Engine::start_calibration`].
    Calibrate,
}

/// A `~/manipulate` goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    pub kind: GoalKind,
    /// Approach along the normal until contact first.
    pub approach: bool,
    pub x_d: f64,
    pub theta_d: f64,
    pub f_d: f64,
    /// Seconds of regulation or pivoting, then success.
    pub duration: f64,
}

/// The handle of an accepted goal: events name the goal they are about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GoalTicket(pub u64);

/// What a call changed that the caller must act on.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Events {
    /// A goal ended, and how.
    pub ended: Option<(GoalTicket, GoalOutcome)>,
    /// A fault was raised (the goal, if any, was aborted with it).
    pub raised: Option<FaultKind>,
    /// The standing fault was cleared.
    pub cleared: Option<FaultKind>,
    /// A tare ended ([`crate::engine::Engine::last_tare`] says how).
    pub tare_done: bool,
    /// The estimator's lifecycle changed (one INFO line each).
    pub lifecycle: Option<crate::lifecycle::Transition>,
}

impl Events {
    /// Both sets of events (a later one wins where both have one).
    pub fn and(self, later: Events) -> Events {
        Events {
            ended: later.ended.or(self.ended),
            raised: later.raised.or(self.raised),
            cleared: later.cleared.or(self.cleared),
            tare_done: later.tare_done || self.tare_done,
            lifecycle: later.lifecycle.or(self.lifecycle),
        }
    }
}

/// The goal being worked on.
#[derive(Debug, Clone, Copy)]
pub struct ActiveGoal {
    pub ticket: GoalTicket,
    pub goal: Goal,
    /// Time spent regulating or pivoting [s], summed over accepted sample
    /// intervals (so a jump of the stamps cannot end a goal early); `None`
    /// during the approach.
    pub elapsed: Option<f64>,
    /// Out-of-plane references, taken at the first sample of the goal:
    /// grasp-point coordinate along `k`, end-effector orientation and its `theta_e`.
    pub reference: Option<(f64, UnitQuaternion<f64>, f64)>,
}

/// The mode, the active goal and the standing fault.
#[derive(Debug, Clone, Default)]
pub struct Supervisor {
    mode: Mode,
    goal: Option<ActiveGoal>,
    fault: Option<FaultKind>,
    tickets: u64,
}

impl Supervisor {
    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn fault(&self) -> Option<FaultKind> {
        self.fault
    }

    pub fn goal(&self) -> Option<&ActiveGoal> {
        self.goal.as_ref()
    }

    pub fn goal_mut(&mut self) -> Option<&mut ActiveGoal> {
        self.goal.as_mut()
    }

    /// A goal is being worked on (approach, regulation or pivoting).
    pub fn goal_active(&self) -> bool {
        self.goal.is_some()
    }

    /// Take `goal` (already checked by the caller): its ticket.
    pub fn start(&mut self, goal: Goal) -> GoalTicket {
        self.tickets += 1;
        let ticket = GoalTicket(self.tickets);
        self.mode = if goal.approach {
            Mode::Approach
        } else {
            working_mode(goal.kind)
        };
        self.goal = Some(ActiveGoal {
            ticket,
            goal,
            elapsed: (!goal.approach).then_some(0.0),
            reference: None,
        });
        ticket
    }

    /// The approach felt contact: regulation or pivoting from now.
    pub fn contact_reached(&mut self) {
        if let (Mode::Approach, Some(g)) = (self.mode, self.goal.as_mut()) {
            self.mode = working_mode(g.goal.kind);
            g.elapsed = Some(0.0);
        }
    }

    /// End the active goal with `outcome`; the mode after it is Hold after a
    /// success, Fault while a fault stands, Idle otherwise.
    pub fn end(&mut self, outcome: GoalOutcome) -> Events {
        let Some(g) = self.goal.take() else {
            return Events::default();
        };
        self.mode = if self.fault.is_some() {
            Mode::Fault
        } else if outcome.success() {
            Mode::Hold
        } else {
            Mode::Idle
        };
        Events {
            ended: Some((g.ticket, outcome)),
            ..Default::default()
        }
    }

    /// Raise `kind` unless a fault already stands (the first cause is kept):
    /// the goal is aborted with it, the mode is Fault.
    pub fn raise(&mut self, kind: FaultKind) -> Events {
        if self.fault.is_some() {
            return Events::default();
        }
        self.fault = Some(kind);
        let ended = self.end(GoalOutcome::Aborted(AbortReason::Fault(kind)));
        self.mode = Mode::Fault;
        Events {
            raised: Some(kind),
            ..ended
        }
    }

    /// Clear the standing fault if `which` says it is gone: back to Idle.
    pub fn clear_if(&mut self, which: impl Fn(&FaultKind) -> bool) -> Events {
        match self.fault {
            Some(k) if which(&k) => {
                self.fault = None;
                self.mode = Mode::Idle;
                Events {
                    cleared: Some(k),
                    ..Default::default()
                }
            }
            _ => Events::default(),
        }
    }
}

fn working_mode(kind: GoalKind) -> Mode {
    match kind {
        GoalKind::Regulate => Mode::Regulate,
        GoalKind::Pivot => Mode::Pivot,
        GoalKind::Calibrate => Mode::Calibrate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::Input;

    fn goal(approach: bool) -> Goal {
        Goal {
            kind: GoalKind::Pivot,
            approach,
            x_d: 0.2,
            theta_d: 0.3,
            f_d: -1.25,
            duration: 1.0,
        }
    }

    #[test]
    fn a_goal_runs_through_approach_to_hold() {
        let mut s = Supervisor::default();
        let t = s.start(goal(true));
        assert_eq!(s.mode(), Mode::Approach);
        assert_eq!(s.goal().unwrap().elapsed, None);
        s.contact_reached();
        assert_eq!(s.mode(), Mode::Pivot);
        assert_eq!(s.goal().unwrap().elapsed, Some(0.0));
        let ok = GoalOutcome::Succeeded {
            after: 1.0,
            error: [0.0; 3],
        };
        assert_eq!(s.end(ok).ended, Some((t, ok)));
        assert_eq!(s.mode(), Mode::Hold);
        assert!(!s.goal_active());
        assert_eq!(s.end(ok), Events::default(), "an ended goal ends once");
    }

    #[test]
    fn a_fault_aborts_the_goal_once_and_clears_to_idle() {
        let mut s = Supervisor::default();
        let t = s.start(goal(false));
        assert_eq!(s.mode(), Mode::Pivot);
        let stale = FaultKind::Stale {
            input: Input::Wrench,
            age: 0.2,
            timeout: 0.05,
        };
        let ev = s.raise(stale);
        assert_eq!(ev.raised, Some(stale));
        assert_eq!(
            ev.ended,
            Some((t, GoalOutcome::Aborted(AbortReason::Fault(stale))))
        );
        assert_eq!(s.mode(), Mode::Fault);
        assert_eq!(s.raise(FaultKind::NonFiniteInput), Events::default());
        assert_eq!(s.fault(), Some(stale), "the first cause is kept");
        assert_eq!(s.clear_if(FaultKind::of_one_sample), Events::default());
        assert_eq!(s.clear_if(|_| true).cleared, Some(stale));
        assert_eq!(s.mode(), Mode::Idle);
        let t2 = s.start(goal(false));
        assert!(t2 > t, "tickets are new");
    }
}
