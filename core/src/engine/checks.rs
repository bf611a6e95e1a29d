//! The checks of one sample around the estimate (docs/design.md §4
//! "Health", §5 safety): the health of the estimate, the samples that cannot
//! be used (a stamp not after the last, a pose that jumped), and a tare in
//! progress.

use super::{Engine, Sample};
use crate::health::{self, Observation};
use crate::measurement::Planar;
use crate::modes::{Events, Mode};
use crate::safety;
use crate::status::{AbortReason, FaultKind, GoalOutcome, Input, StampProblem, UpdateStatus};
use crate::types::Wrench;

impl Engine {
    /// docs/design.md §4, "Health": the first-contact check when the filter
    /// is initialised (a failure ends the goal), then the running checks (a
    /// problem that stands during regulation or pivoting is a fault).
    pub(super) fn check_health(
        &mut self,
        now: f64,
        m: &Planar,
        update: UpdateStatus,
        info: &crate::ekf::UpdateInfo,
    ) -> Events {
        let mut events = Events::default();
        if !self.est.is_initialised() {
            self.geometry = None;
            self.health.reset();
            return events;
        }
        // `matches!`, not `==`: the derived `PartialEq` is a call that
        // compares the variants' payloads (twice a cycle).
        if matches!(update, UpdateStatus::Initialised) {
            self.health.reset();
            self.geometry = self.est.initialised_from().and_then(|m0| {
                health::check_first_contact(m0, self.cfg.estimator.theta_0, &self.cfg.health).err()
            });
            if let Some(p) = self.geometry
                && self.sup.goal_active()
            {
                events = events.and(self.end_goal(GoalOutcome::Aborted(AbortReason::Geometry(p))));
            }
        }
        let o = Observation {
            now,
            x: self.est.state(),
            p: self.est.covariance(),
            m,
            nis: matches!(update, UpdateStatus::Applied).then_some(info.nis),
            skipping: self.est.stuck(),
        };
        let standing = self
            .health
            .observe(&o, &self.cfg.estimator, &self.cfg.health);
        if let Some(p) = standing
            && matches!(self.sup.mode(), Mode::Regulate | Mode::Pivot)
        {
            events = events.and(self.raise_fault(FaultKind::Estimator(p)));
        }
        events
    }

    /// A sample that cannot be used: a stamp not after the previous one, or a
    /// pose that jumped. The time base and the jump references restart from
    /// the refused sample, so the node recovers by itself once inputs are good.
    pub(super) fn implausible(&mut self, s: &Sample) -> Option<FaultKind> {
        let sf = &self.cfg.safety;
        let last = self.last_poses.replace((s.ee_pose, s.surface_pose));
        if let Some(p) = self.prev
            && s.stamp <= p.stamp
        {
            self.prev = None;
            return Some(FaultKind::BadStamp(StampProblem::NotAfterPrevious(
                p.stamp - s.stamp,
            )));
        }
        let (ee, surface) = last?;
        let jump = safety::check_jump(
            Input::EePose,
            &ee,
            &s.ee_pose,
            sf.max_ee_jump,
            sf.max_ee_rotation_jump,
        )
        .and_then(|_| {
            safety::check_jump(
                Input::SurfacePose,
                &surface,
                &s.surface_pose,
                sf.max_surface_jump,
                sf.max_surface_rotation_jump,
            )
        });
        match jump {
            Err(fault) => {
                self.prev = None;
                self.surface = None;
                Some(fault)
            }
            Ok(()) => None,
        }
    }

    /// A tare in progress takes the raw sample, less the tool's weight.
    pub(super) fn add_to_tare(&mut self, s: &Sample) {
        let Some(t) = self.tare.as_mut() else {
            return;
        };
        let g = if self.geom.tool_mass > 0.0 {
            self.geom.gravity_wrench(&s.ee_pose)
        } else {
            Wrench::default()
        };
        if let Some(bias) = t.add(&(s.wrench - self.geom.sign * g)) {
            self.bias = bias;
            self.tared = true;
            self.tare = None;
        }
    }
}
