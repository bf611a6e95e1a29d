//! The mode machine's step and the planar command of one sample (§5).

use super::{Engine, Formed, Sample};
use crate::controller::{ApproachStatus, Command, Targets};
use crate::measurement::Planar;
use crate::modes::{ActiveGoal, Events, Mode};
use crate::status::{AbortReason, GoalOutcome};
use nalgebra::Vector3;

/// The planar command `u`, the controller's command (in contact) and the
/// events of one step.
type Step = (Vector3<f64>, Option<Command>, Events);

impl Engine {
    /// The mode machine's step and the planar command (§5).
    pub(super) fn control(&mut self, s: &Sample, dt: Option<f64>, f: &Formed) -> Step {
        let (now, m) = (s.stamp, &f.m);
        let none = Events::default();
        let Some(active) = self.sup.goal().copied() else {
            return (Vector3::zeros(), None, none);
        };
        // A goal sent right after ~/tare waits, still, until the bias is in.
        if self.tare.is_some() {
            return (Vector3::zeros(), None, none);
        }
        match self.sup.mode() {
            Mode::Approach => self.control_approach(now, m),
            Mode::Regulate | Mode::Pivot => self.control_contact(&active, dt, m),
            Mode::Calibrate => {
                let (u, ev) = self.calibrate(s, f);
                (u, None, ev)
            }
            _ => (Vector3::zeros(), None, none),
        }
    }

    /// The approach along `-n` until contact is felt (§5, "Approach").
    fn control_approach(&mut self, now: f64, m: &Planar) -> Step {
        let none = Events::default();
        match self.approach.step(&self.cfg.approach, now, m.fey) {
            ApproachStatus::Moving(u) => (u, None, none),
            ApproachStatus::Contact if self.est.is_initialised() => {
                self.sup.contact_reached();
                self.ctrl.reset();
                (Vector3::zeros(), None, none)
            }
            // Contact felt, the filter still averaging its first samples: wait in place.
            ApproachStatus::Contact => (Vector3::zeros(), None, none),
            ApproachStatus::TimedOut => {
                let timeout = self.cfg.approach.timeout;
                let ev = self.end_goal(GoalOutcome::Aborted(AbortReason::ApproachTimeout(timeout)));
                (Vector3::zeros(), None, ev)
            }
        }
    }

    /// Regulation or pivoting on the estimate, until the goal's duration (§5).
    fn control_contact(&mut self, active: &ActiveGoal, dt: Option<f64>, m: &Planar) -> Step {
        let goal = active.goal;
        let elapsed = active.elapsed.unwrap_or(0.0) + dt.unwrap_or(0.0);
        if let Some(g) = self.sup.goal_mut() {
            g.elapsed = Some(elapsed);
        }
        if !self.est.is_initialised() {
            let ev = self.end_goal(GoalOutcome::Aborted(AbortReason::ContactLost));
            return (Vector3::zeros(), None, ev);
        }
        let x = *self.est.state();
        let t = Targets {
            x_d: goal.x_d,
            theta_d: goal.theta_d,
            f_d: goal.f_d,
        };
        let cmd = if self.sup.mode() == Mode::Regulate {
            self.ctrl.regulate(&self.cfg.controller, &x, m.xe, &t)
        } else {
            self.ctrl.pivot(&self.cfg.controller, &x, m.xe, &t)
        };
        if elapsed >= goal.duration {
            let ev = self.end_goal(GoalOutcome::Succeeded {
                after: elapsed,
                error: cmd.error.into(),
            });
            return (Vector3::zeros(), Some(cmd), ev);
        }
        (cmd.u, Some(cmd), Events::default())
    }
}
