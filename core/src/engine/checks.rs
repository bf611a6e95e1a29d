//! The checks of one sample around the estimate (docs/design.md §4
//! "Health", §5 safety): the health of the estimate and the samples that
//! cannot be used (a stamp not after the last, a pose that jumped).

use super::{Engine, Sample};
use crate::health::{self, Observation};
use crate::measurement::Planar;
use crate::modes::{Events, Mode};
use crate::safety;
use crate::status::{AbortReason, FaultKind, GoalOutcome, Input, StampProblem, UpdateStatus};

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
        q: &nalgebra::Matrix4<f64>,
    ) -> (Events, Option<health::Problem>) {
        let mut events = Events::default();
        if !self.est.is_initialised() {
            self.geometry = None;
            self.health.reset();
            return (events, None);
        }
        // `matches!`, not `==`: the derived `PartialEq` is a call that
        // compares the variants' payloads (twice a cycle).
        if matches!(update, UpdateStatus::Initialised) {
            events = self.first_contact(m, q);
        }
        let o = Observation {
            now,
            x: self.est.state(),
            p: self.est.covariance(),
            m,
            nis: matches!(update, UpdateStatus::Applied).then_some(info.nis),
            skipping: self.est.stuck(),
            settled: self.est.settled(now),
            scale: self.est.noise_scale().scale(),
            saturated: self
                .est
                .noise_scale()
                .saturated(self.cfg.estimator.noise_scale_max),
        };
        let standing = self
            .health
            .observe(&o, &self.cfg.estimator, &self.cfg.health);
        if let Some(p) = standing
            && matches!(self.sup.mode(), Mode::Regulate | Mode::Pivot)
        {
            events = events.and(self.raise_fault(FaultKind::Estimator(p)));
        }
        (events, standing)
    }

    /// The filter was just initialised: the health's checks restarted and
    /// the first-contact check of the geometry it was initialised from (a
    /// failure ends a goal other than a calibration).
    fn first_contact(&mut self, m: &Planar, q: &nalgebra::Matrix4<f64>) -> Events {
        let mut events = Events::default();
        self.health.reset();
        // The noise of the mean tau_e: one sample's (colour included,
        // so each counts as independent) over the samples averaged.
        let tau_sd = (q[(0, 0)] / self.est.init_samples() as f64).sqrt();
        let tau_sd = match self.cfg.estimator.measurement_form {
            crate::model::MeasurementForm::Torque => tau_sd,
            crate::model::MeasurementForm::Ratio => tau_sd * m.fey.abs(),
        };
        self.geometry = self.est.initialised_from().and_then(|m0| {
            let theta_0 = self.cfg.estimator.theta_0;
            health::check_first_contact(m0, theta_0, tau_sd, &self.cfg.health).err()
        });
        // A calibration measures what this check assumes known.
        if let Some(p) = self.geometry
            && self.sup.goal_active()
            && self.sup.mode() != Mode::Calibrate
        {
            events = events.and(self.end_goal(GoalOutcome::Aborted(AbortReason::Geometry(p))));
        }
        events
    }

    /// health::force, during a goal: the free-air reading at the start of
    /// an approach and the direction of a force (`f_ek` its component out of
    /// the plane, `var_fey` one sample's variance of `f_ey`); a problem ends
    /// the goal.
    pub(super) fn check_force(&mut self, now: f64, m: &Planar, f_ek: f64, var_fey: f64) -> Events {
        // A calibration's readings are not compensated yet: it checks its own.
        if !self.sup.goal_active() || self.tare.is_some() || self.sup.mode() == Mode::Calibrate {
            return Events::default();
        }
        let h = &self.cfg.health;
        let contact = self.cfg.approach.force_threshold;
        let free = match (self.free_space.as_mut(), self.sup.mode()) {
            (Some(fs), Mode::Approach) if h.free_space_time > 0.0 => {
                fs.add(now, (m.fex, m.fey), var_fey, contact, h)
            }
            _ => None,
        };
        let threshold = h.direction_force;
        let force = [m.fex, m.fey, f_ek];
        let problem = free.or_else(|| self.direction.check(now, force, threshold, h));
        match problem {
            Some(p) => self.end_goal(GoalOutcome::Aborted(AbortReason::Force(p))),
            None => Events::default(),
        }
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
        for (input, pose) in [
            (Input::EePose, &s.ee_pose),
            (Input::SurfacePose, &s.surface_pose),
        ] {
            // The largest coordinate: the norm of 1e300 overflows.
            let distance = pose.translation.vector.amax();
            if distance > sf.max_distance {
                self.prev = None;
                self.surface = None;
                return Some(FaultKind::FarAway { input, distance });
            }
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
}
