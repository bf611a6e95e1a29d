//! The calibration as a goal of the engine (docs/design.md §11): it owns the
//! supervisor's goal slot while it runs, so the envelope, the final limiter
//! and every fault apply to its twist as to any goal's, and `cancel_goal` /
//! `stop` / a fault end it with a zero twist from the next sample. A result
//! that passes its checks is applied here, as a tare's is.

use super::{Engine, Formed, Sample};
use crate::calibrate::{
    Calibration, CalibrationFailure, CalibrationFeedback, CalibrationInput, CalibrationRefusal,
    CalibrationRequest, CalibrationResult, CheckFailure,
};
use crate::modes::{Events, Goal, GoalKind, GoalTicket, Mode};
use crate::status::{AbortReason, GoalOutcome};
use nalgebra::Vector3;

/// How far above the envelope's floor the calibration stops pressing [m]:
/// the arm's lag carries it a little further, and the floor aborts.
const FLOOR_MARGIN: f64 = 0.01;

/// The engine's calibration state.
#[derive(Debug, Clone, Default)]
pub(super) struct Slot {
    running: Option<(GoalTicket, Calibration)>,
    /// The out-of-plane part of the last calibration twist `(v_k, w_out)`.
    oop: Option<(f64, Vector3<f64>)>,
    feedback: Option<CalibrationFeedback>,
    last: Option<Result<CalibrationResult, CalibrationFailure>>,
}

impl Slot {
    /// While a calibration runs: its own out-of-plane command, which
    /// replaces the goal's out-of-plane hold.
    pub(super) fn out_of_plane(&self) -> Option<(f64, Vector3<f64>)> {
        self.running.as_ref().and(self.oop)
    }
}

impl Engine {
    /// Start a calibration (the `~/calibrate` action): refused while a goal
    /// or a tare runs, while a fault stands, before any sample, or for a
    /// request out of range. It starts where the arm is, which must be in
    /// free space with the object clear of the surface (a contact there
    /// fails its free-space check). Its ticket names it in the goal events.
    pub fn start_calibration(
        &mut self,
        req: CalibrationRequest,
    ) -> Result<GoalTicket, CalibrationRefusal> {
        req.check()?;
        if let Some(f) = self.sup.fault() {
            return Err(CalibrationRefusal::Faulted(f));
        }
        if self.sup.goal_active() {
            return Err(CalibrationRefusal::Busy);
        }
        if self.prev.is_none() {
            return Err(CalibrationRefusal::NoMeasurement);
        }
        if self.tare.is_some() {
            return Err(CalibrationRefusal::Taring);
        }
        self.ctrl.reset();
        self.last_twist = crate::types::Twist::default();
        let ticket = self.sup.start(Goal {
            kind: GoalKind::Calibrate,
            approach: false,
            x_d: 0.0,
            theta_d: 0.0,
            f_d: 0.0,
            duration: req.timeout,
        });
        self.calibration.running = Some((ticket, Calibration::new(req)));
        self.calibration.oop = None;
        self.calibration.feedback = None;
        Ok(ticket)
    }

    /// How the last calibration ended: its result (already applied), or why
    /// it changed nothing.
    pub fn last_calibration(&self) -> Option<&Result<CalibrationResult, CalibrationFailure>> {
        self.calibration.last.as_ref()
    }

    /// The feedback of the running calibration's last step.
    pub fn calibration_feedback(&self) -> Option<CalibrationFeedback> {
        self.calibration
            .running
            .as_ref()
            .and(self.calibration.feedback)
    }

    /// The calibration's step in [`Mode::Calibrate`]: its planar command (the
    /// out-of-plane part kept for `goal_twist`), and the goal's end when it ends.
    pub(super) fn calibrate(&mut self, s: &Sample, f: &Formed) -> (Vector3<f64>, Events) {
        let period = self.est.sample_period();
        let ks_prior = self.cfg.estimator.ks_initial;
        let Some((_, cal)) = self.calibration.running.as_mut() else {
            return (Vector3::zeros(), Events::default());
        };
        let step = cal.step(&CalibrationInput {
            stamp: s.stamp,
            raw: s.wrench,
            ee: s.ee_pose,
            surface: f.surface,
            geom: &self.geom,
            ks_prior,
            period,
            floor: self.cfg.safety.height_range[0] + FLOOR_MARGIN,
            tag_noise: {
                let e = &self.cfg.estimator;
                [e.height_variance, e.measurement_variance[1]].map(|v| v / e.nominal_rate)
            },
        });
        self.calibration.feedback = Some(step.feedback);
        // The grasp twist split as design §5 "To 3D" composes it.
        let (v, w, sf) = (step.twist.linear, step.twist.angular, &f.surface);
        let wk = w.dot(&sf.k);
        self.calibration.oop = Some((v.dot(&sf.k), w - wk * sf.k));
        let planar = Vector3::new(v.dot(&sf.t), v.dot(&sf.n), wk);
        let ev = match step.end {
            None => Events::default(),
            Some(Ok(r)) => match self.apply_calibration(&r) {
                Ok(()) => {
                    self.calibration.last = Some(Ok(r));
                    self.end_goal(GoalOutcome::Succeeded {
                        after: r.duration,
                        error: [0.0; 3],
                    })
                }
                Err(c) => self.fail_calibration(c),
            },
            Some(Err(c)) => self.fail_calibration(c),
        };
        (planar, ev)
    }

    fn fail_calibration(&mut self, c: CheckFailure) -> Events {
        self.calibration.last = Some(Err(CalibrationFailure::Check(c)));
        self.end_goal(GoalOutcome::Aborted(AbortReason::Calibration))
    }

    /// A result into the configuration, all or nothing: the run-time
    /// parameters (each validated), the bias, and a fresh estimate (it was
    /// formed with the old compensation).
    fn apply_calibration(&mut self, r: &CalibrationResult) -> Result<(), CheckFailure> {
        let mut next = self.cfg.clone();
        for (name, value) in r.runtime_parameters() {
            next.set(name, &value)
                .map_err(|_| CheckFailure::OutOfRange(name))?;
        }
        next.validate()
            .map_err(|_| CheckFailure::OutOfRange("estimator.ks_initial"))?;
        self.cfg = next;
        self.geom = crate::measurement::ToolGeometry::from_config(&self.cfg);
        self.est.set_config(self.cfg.estimator.clone());
        self.bias = crate::types::Wrench::new(
            Vector3::from_fn(|i, _| r.bias[i].value),
            Vector3::from_fn(|i, _| r.bias[3 + i].value),
        );
        self.tared = true;
        self.est.reset_noise_scale();
        self.drop_estimate();
        Ok(())
    }

    /// After any end of a goal: if it was the calibration's, the slot is
    /// freed, and an end from outside (cancel, stop, fault) is its failure.
    pub(super) fn calibration_ended(&mut self, ev: &Events) {
        let Some((ticket, outcome)) = ev.ended else {
            return;
        };
        if self.calibration.running.as_ref().map(|r| r.0) != Some(ticket) {
            return;
        }
        self.calibration.running = None;
        self.calibration.oop = None;
        if let GoalOutcome::Aborted(r) = outcome
            && !matches!(r, AbortReason::Calibration)
        {
            self.calibration.last = Some(Err(CalibrationFailure::Aborted(r)));
        }
        debug_assert!(self.sup.mode() != Mode::Calibrate);
    }
}
