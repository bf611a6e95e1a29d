//! Goals and faults: a goal's start and end, a fault raised and cleared,
//! and what an input fault does to the estimate and its lifecycle.

use super::Engine;
use crate::controller::Approach;
use crate::health::FreeSpace;
use crate::lifecycle::Seen;
use crate::modes::{Events, Goal, GoalTicket};
use crate::safety;
use crate::status::{AbortReason, FaultKind, GoalOutcome, GoalRefusal};
use crate::types::Twist;

impl Engine {
    /// Accept a goal, or refuse it with the reason.
    pub fn start_goal(&mut self, goal: Goal) -> Result<GoalTicket, GoalRefusal> {
        safety::check_goal(&goal, &self.cfg.safety)?;
        if let Some(f) = self.sup.fault() {
            return Err(GoalRefusal::Faulted(f));
        }
        if self.sup.goal_active() {
            return Err(GoalRefusal::Busy);
        }
        if self.prev.is_none() {
            return Err(GoalRefusal::NoMeasurement);
        }
        if !goal.approach && !self.est.is_initialised() {
            return Err(GoalRefusal::NotInContact);
        }
        if let Some(p) = self.geometry {
            return Err(GoalRefusal::Geometry(p));
        }
        // A goal starts from a state it can trust: the health statistics of
        // the idle time are not its own, nor a noise scale at its ceiling.
        self.health.restart_timers();
        self.health.reset_nis();
        if self
            .est
            .noise_scale()
            .saturated(self.cfg.estimator.noise_scale_max)
        {
            self.est.reset_noise_scale();
        }
        self.ctrl.reset();
        self.approach = Approach::default();
        self.last_twist = Twist::default();
        // An approach from free air starts by checking that the sensor reads nothing there.
        self.free_space = (goal.approach && !self.est.is_initialised()).then(FreeSpace::default);
        self.direction.reset();
        Ok(self.sup.start(goal))
    }

    pub(super) fn end_goal(&mut self, outcome: GoalOutcome) -> Events {
        self.ctrl.reset();
        self.approach = Approach::default();
        self.last_twist = Twist::default();
        let ev = self.sup.end(outcome);
        self.calibration_ended(&ev);
        ev
    }

    /// Cancel the active goal (zero twist from the next cycle).
    pub fn cancel_goal(&mut self) -> Events {
        self.end_goal(GoalOutcome::Aborted(AbortReason::Cancelled))
    }

    /// `~/stop`: abort any goal, command zero.
    pub fn stop(&mut self) -> Events {
        self.end_goal(GoalOutcome::Aborted(AbortReason::Stopped))
    }

    /// The node is going down: abort any goal.
    pub fn shutdown(&mut self) -> Events {
        self.end_goal(GoalOutcome::Aborted(AbortReason::ShuttingDown))
    }

    /// A fault seen by the node (stale input...): abort the goal, zero twist,
    /// [`Mode::Fault`](crate::modes::Mode::Fault).
    pub fn raise_fault(&mut self, kind: FaultKind) -> Events {
        let ev = self.sup.raise(kind);
        self.calibration_ended(&ev);
        if ev.raised.is_some() {
            self.ctrl.reset();
            self.approach = Approach::default();
            self.last_twist = Twist::default();
            self.report.fault = Some(kind);
            self.report.mode = self.sup.mode();
        }
        ev
    }

    /// A fault on an input: the goal ends, and the estimate, which may have
    /// seen the fault coming, is dropped: it re-initialises from the good
    /// samples after it (docs/design.md §4, "Lifecycle").
    pub(super) fn input_fault(&mut self, kind: FaultKind) -> Events {
        let ev = self.raise_fault(kind);
        self.drop_estimate();
        let now = self.report.stamp;
        ev.and(self.track_lifecycle(now, Some(kind)))
    }

    /// Forget the contact estimate and what the checks knew of it.
    pub(super) fn drop_estimate(&mut self) {
        self.est.reset();
        self.health.reset();
        self.geometry = None;
    }

    /// The lifecycle's step at this sample (`fault`: an input fault or a
    /// standing problem).
    pub(super) fn track_lifecycle(&mut self, now: f64, fault: Option<FaultKind>) -> Events {
        let seen = Seen {
            fault,
            initialised: self.est.is_initialised(),
            settled: self.est.settled(now),
            p: self.est.covariance(),
            flagged: !self.health.flags().is_empty(),
        };
        Events {
            lifecycle: self.lifecycle.step(&seen, &self.cfg.health),
            ..Events::default()
        }
    }

    /// The node's inputs are all fresh again: a stale-input fault is cleared
    /// (back to [`Mode::Idle`](crate::modes::Mode::Idle); a new goal is needed).
    pub fn inputs_fresh(&mut self) -> Events {
        let ev = self.sup.clear_if(|k| matches!(k, FaultKind::Stale { .. }));
        if ev.cleared.is_some() {
            self.report.fault = None;
            self.report.mode = self.sup.mode();
        }
        ev
    }
}
