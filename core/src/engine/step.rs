//! The pipeline of one sample ([`Engine::step`]): admission, time step,
//! forming (§2), estimation (§4), control inside the envelope with the final
//! limiter (§5), the report.

use super::{Engine, Formed, Previous, Sample};
use crate::adapt;
use crate::controller::{Command, out_of_plane, out_of_plane_reference};
use crate::measurement::{SurfaceFrame, angle_diff};
use crate::model::MeasurementForm;
use crate::modes::{Events, Mode};
use crate::report::{Output, Report};
use crate::safety;
use crate::status::{FaultKind, UpdateStatus};
use crate::types::Twist;
use nalgebra::{Isometry3, Vector3};

/// The command of one sample (§5), and what shaped it.
struct Commanded {
    /// The planar command inside the envelope.
    planar: Vector3<f64>,
    /// The controller's, in regulation or pivoting.
    cmd: Option<Command>,
    /// The 3D twist after the final limiter.
    twist: Twist,
    /// Saturated, clamped to the envelope or limited.
    saturated: bool,
}

fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|c| c.is_finite())
        && p.rotation.coords.iter().all(|c| c.is_finite())
}

impl Engine {
    /// One wrench sample through forming, EKF, controller. Never panics; a
    /// non-finite input faults the engine (goal aborted) and gives a zero twist.
    /// The stages, in order: admission, time step, forming (§2), estimation
    /// (§4), the mode machine and controller inside the envelope with the
    /// final limiter (§5), the report.
    pub fn step(&mut self, s: &Sample) -> Output {
        let mut events = Events::default();
        if !self.admit(s, &mut events) {
            return self.refused(s, events);
        }
        let dt = self.time_step(s.stamp);
        let Some(f) = self.form(s, dt, &mut events) else {
            return self.refused(s, events);
        };
        let (update, innovation) = self.estimate(s.stamp, dt, &f, &mut events);
        self.advance(s.stamp, &f);
        let c = self.command(s, dt, &f, &mut events);
        self.set_report(s.stamp, &f, update, innovation, &c);
        self.surface = Some(f.surface);
        self.output(c.twist, &self.report, events)
    }

    /// A sample that cannot be used: non-finite, or implausible (§5
    /// "Safety"), is refused with a fault; `false` then. The estimator never
    /// sees it.
    fn admit(&mut self, s: &Sample, events: &mut Events) -> bool {
        let finite = s.stamp.is_finite()
            && s.wrench.is_finite()
            && finite_iso(&s.ee_pose)
            && finite_iso(&s.surface_pose);
        if !finite {
            *events = self.input_fault(FaultKind::NonFiniteInput);
            return false;
        }
        *events = self.sup.clear_if(FaultKind::of_one_sample);
        let Some(fault) = self.implausible(s) else {
            return true;
        };
        // The goal ends.
        *events = events.and(self.input_fault(fault));
        if let FaultKind::BadStamp(_) = fault {
            self.report.update = UpdateStatus::StampNotAfterPrevious;
        }
        false
    }

    /// The zero-twist output of a refused sample, at its stamp if that is
    /// finite (else at the last one).
    fn refused(&self, s: &Sample, events: Events) -> Output {
        let stamp = if s.stamp.is_finite() {
            s.stamp
        } else {
            self.report.stamp
        };
        Output {
            events,
            ..self.idle_output(stamp)
        }
    }

    /// `dt` (§4, "Time step"): `None` for the first sample and after a gap.
    fn time_step(&mut self, now: f64) -> Option<f64> {
        let interval = self.prev.map(|p| now - p.stamp);
        let dt = interval.filter(|d| *d <= self.cfg.estimator.max_dt);
        if interval.is_some() && dt.is_none() {
            // A gap longer than estimator.max_dt: the motion in it is unknown,
            // so the contact estimate is dropped and re-initialised (§4).
            self.est.reset();
        }
        dt
    }

    /// Forming (§2): the filtered surface frame, the compensated wrench's
    /// planar measurements, their noise; the tare and the force checks
    /// take the sample here. `None`: the wrench was refused (a fault).
    fn form(&mut self, s: &Sample, dt: Option<f64>, events: &mut Events) -> Option<Formed> {
        let raw = SurfaceFrame::from_pose(
            &s.surface_pose,
            self.geom.tangent_axis,
            self.geom.normal_axis,
        );
        let surface = match (self.surface, dt) {
            (Some(prev), Some(dt)) => prev.follow(&raw, dt, self.cfg.surface.filter_time),
            _ => raw,
        };
        let w = self.geom.compensate(&s.wrench, &self.bias, &s.ee_pose);
        if let Err(fault) = safety::check_wrench(&w, &self.cfg.safety) {
            // Kept out of the estimate; `prev` stays, so the next step spans both intervals.
            *events = events.and(self.input_fault(fault));
            return None;
        }
        let grasp = self.geom.grasp_point(&s.ee_pose);
        let m = self.geom.planar_at(&w, &s.ee_pose, &surface, &grasp);
        self.last_fey = m.fey;
        // Before the noise: a tare that ends here changes the configuration.
        *events = events.and(self.add_to_tare(s));
        let (q, d) = self.base_noise(&m, &s.ee_pose, &surface, &grasp);
        // The force's component out of the plane, for the direction check.
        let f_ek = ((s.ee_pose * self.geom.sensor_in_ee).rotation * w.force).dot(&surface.k);
        *events = events.and(self.check_force(s.stamp, &m, f_ek, q[(2, 2)]));
        Some(Formed {
            surface,
            grasp,
            m,
            q,
            d,
        })
    }

    /// Estimation (§4): the EKF's step, its health checks (a problem
    /// standing drops the estimate) and the lifecycle; the update's status
    /// and innovation, for the report.
    fn estimate(
        &mut self,
        now: f64,
        dt: Option<f64>,
        f: &Formed,
        events: &mut Events,
    ) -> (UpdateStatus, [f64; 3]) {
        if self.sup.mode() == Mode::Calibrate {
            // The calibration measures the compensation the measurements are
            // formed with: an estimate from the old one would flip the
            // lifecycle at each touch; a fresh one starts after it (§11).
            if self.est.is_initialised() {
                self.drop_estimate();
            }
            self.est.wait(dt);
            *events = events.and(self.track_lifecycle(now, None));
            return (UpdateStatus::Calibrating, [0.0; 3]);
        }
        let u = self.measured_input(dt, f);
        let (update, info) = self.est.step(now, &u, &f.m, dt, (&f.q, &f.d));
        let (ev, standing) = self.check_health(now, &f.m, update, &info, &f.q);
        *events = events.and(ev);
        // A problem standing, whatever the mode: the estimate is dropped.
        let suspect = standing.map(FaultKind::Estimator);
        if suspect.is_some() {
            self.drop_estimate();
        }
        *events = events.and(self.track_lifecycle(now, suspect));
        (update, info.innovation)
    }

    /// The input `u` (§4, "Time step and input"): the grasp point's
    /// displacement on `t` and `n` and the wrapped change of `theta_e`, over
    /// `dt`; zero without a previous sample.
    fn measured_input(&self, dt: Option<f64>, f: &Formed) -> Vector3<f64> {
        match (self.prev, dt) {
            (Some(p), Some(dt)) => {
                let d = f.grasp - p.grasp;
                Vector3::new(
                    d.dot(&f.surface.t) / dt,
                    d.dot(&f.surface.n) / dt,
                    angle_diff(f.m.theta_e, p.theta_e) / dt,
                )
            }
            _ => Vector3::zeros(),
        }
    }

    /// The sample becomes the previous one; after the very first,
    /// `sensor.tare_at_start` starts the tare.
    fn advance(&mut self, now: f64, f: &Formed) {
        let first = self.prev.is_none() && self.last_tare.is_none() && self.tare.is_none();
        self.prev = Some(Previous {
            stamp: now,
            grasp: f.grasp,
            theta_e: f.m.theta_e,
        });
        if first && self.cfg.sensor.tare_at_start && !self.tared {
            // Refused only during a goal, which cannot have started yet.
            let _ = self.tare();
        }
    }

    /// Control (§5): the workspace check during a goal, the mode machine and
    /// the planar command, clamped to the envelope, then the 3D twist
    /// through the final limiter (zero without a goal).
    fn command(
        &mut self,
        s: &Sample,
        dt: Option<f64>,
        f: &Formed,
        events: &mut Events,
    ) -> Commanded {
        if self.sup.goal_active()
            && let Err(fault) = safety::check_envelope(&f.m, &self.cfg.safety)
        {
            *events = events.and(self.raise_fault(fault));
        }
        let (planar, cmd, ev) = self.control(s, dt, f);
        *events = events.and(ev);
        let (planar, clamped) = safety::clamp_to_envelope(&planar, &f.m, &self.cfg.safety);
        let (twist, limited, ev) = if self.sup.goal_active() {
            self.goal_twist(&planar, s, &f.surface, &f.grasp, f.m.theta_e, dt)
        } else {
            (Twist::default(), false, Events::default())
        };
        *events = events.and(ev);
        self.last_twist = twist;
        Commanded {
            planar,
            cmd,
            twist,
            saturated: cmd.is_some_and(|c| c.saturated) || clamped || limited,
        }
    }

    /// The report of a sample that went through the pipeline: the estimate
    /// after it, the measurements, the targets and the command.
    fn set_report(
        &mut self,
        now: f64,
        f: &Formed,
        update: UpdateStatus,
        innovation: [f64; 3],
        c: &Commanded,
    ) {
        let x = *self.est.state();
        let p = self.est.covariance();
        let m = &f.m;
        let targets = self.sup.goal().map(|g| g.goal);
        let active = !c.twist.is_zero() || self.sup.goal_active();
        self.report = Report {
            stamp: now,
            mode: self.sup.mode(),
            x_c: x[0],
            theta_c: x[1],
            f_c: x[2],
            k_s: x[3],
            covariance: std::array::from_fn(|i| p[(i / 4, i % 4)]),
            x_e: m.xe,
            y_e: m.ye,
            theta_e: m.theta_e,
            f_e: m.fey,
            tau_e: m.tau_e,
            innovation,
            nis: self.est.counters().nis,
            x_d: targets.map_or(0.0, |g| g.x_d),
            theta_d: targets.map_or(0.0, |g| g.theta_d),
            f_d: targets.map_or(0.0, |g| g.f_d),
            error: c.cmd.map_or([0.0; 3], |c| c.error.into()),
            command: if active { c.planar.into() } else { [0.0; 3] },
            in_contact: self.est.in_contact(),
            saturated: c.saturated,
            force_guard: c.cmd.is_some_and(|c| c.force_guard),
            adapting: self.cfg.estimator.adapt_stiffness,
            initialised: self.est.is_initialised(),
            health: self.health.flags(),
            update,
            fault: self.sup.fault(),
            lifecycle: self.lifecycle.state(),
        };
    }

    /// During a goal: the planar command with the out-of-plane hold (§5) as
    /// the 3D twist, through the final limiter (nothing is added to the
    /// twist after it); whether the limiter acted; a non-finite command's fault.
    fn goal_twist(
        &mut self,
        planar: &Vector3<f64>,
        s: &Sample,
        surface: &SurfaceFrame,
        grasp: &Vector3<f64>,
        theta_e: f64,
        dt: Option<f64>,
    ) -> (Twist, bool, Events) {
        let c = &self.cfg.controller;
        let gains = (
            c.out_of_plane_position_gain,
            c.out_of_plane_orientation_gain,
        );
        // A calibration turns the hand out of the plane itself.
        let oop = match self.sup.goal_mut() {
            _ if self.calibration.out_of_plane().is_some() => {
                self.calibration.out_of_plane().unwrap_or_default()
            }
            Some(g) => {
                let reference = g.reference.get_or_insert_with(|| {
                    out_of_plane_reference(&s.ee_pose, surface, grasp, theta_e)
                });
                out_of_plane(gains, reference, &s.ee_pose, surface, grasp, theta_e)
            }
            None => (0.0, Vector3::zeros()),
        };
        let out = &self.cfg.output;
        let tw = self.geom.twist_3d(
            planar,
            oop,
            &s.ee_pose,
            surface,
            out.twist_frame,
            out.twist_point,
        );
        let step = dt.unwrap_or(1.0 / self.cfg.estimator.nominal_rate);
        match safety::limit_twist(&tw, &self.last_twist, step, &self.cfg.safety) {
            Some(l) => (l.twist, l.limited, Events::default()),
            None => (
                Twist::default(),
                false,
                self.raise_fault(FaultKind::NonFiniteCommand),
            ),
        }
    }

    /// The measurement noise of this sample before adaptation (§4, "Noise"),
    /// and the map of the sensor's bias into its rows ([`crate::consider`]).
    fn base_noise(
        &self,
        m: &crate::measurement::Planar,
        ee: &Isometry3<f64>,
        surface: &SurfaceFrame,
        grasp: &Vector3<f64>,
    ) -> (nalgebra::Matrix4<f64>, nalgebra::Matrix4x6<f64>) {
        let j = self.geom.wrench_rows(ee, surface, grasp);
        let y1 = match self.cfg.estimator.measurement_form {
            MeasurementForm::Ratio => m.tau_e / m.fey,
            MeasurementForm::Torque => m.tau_e,
        };
        (
            adapt::base_noise(&self.cfg, &j, y1, m.fey, self.est.sample_period()),
            adapt::bias_rows(&self.cfg, &j, y1, m.fey),
        )
    }
}
