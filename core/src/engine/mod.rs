//! The whole per-sample pipeline behind one type, for the node: measurement
//! forming (docs/design.md §2), EKF (§4), controller (§5) and the planar-to-3D
//! twist, with the mode machine of [`modes`](crate::modes) deciding what is
//! commanded. The node owns an [`Engine`], feeds it samples, goals and
//! faults, and publishes what it returns; it does no math of its own.
//!
//! `step` is here; the checks around the estimate (health, unusable samples,
//! a tare in progress) are in `checks.rs`, the mode machine's step and the
//! planar command in `control.rs`.

use crate::adapt;
use crate::controller::{Approach, Command, Controller, out_of_plane, out_of_plane_reference};
use crate::estimator::Estimator;
use crate::health::{Direction, FreeSpace, GeometryProblem, Monitor};
use crate::lifecycle::{Lifecycle, Seen, Tracker};
use crate::measurement::{Planar, SurfaceFrame, ToolGeometry, angle_diff};
use crate::model::MeasurementForm;
use crate::modes::{Events, Goal, GoalTicket, Mode, Supervisor};
use crate::noise::{MeasuredNoise, NoiseError, NoiseMeter};
use crate::params::{Config, ParamError, ParamValue};
use crate::report::{self, Health, Output, Poses, Report};
use crate::safety;
use crate::status::{AbortReason, FaultKind, GoalOutcome, GoalRefusal, TareRefusal, UpdateStatus};
use crate::types::{Twist, Wrench};
use nalgebra::{Isometry3, Matrix4, Vector3};

mod calibration;
mod checks;
mod control;

/// One wrench sample with the latest poses, all in the base frame.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Stamp of the wrench sample [s].
    pub stamp: f64,
    /// The raw reading in the sensor frame, as the sensor reports it.
    pub wrench: Wrench,
    /// End-effector pose in the base frame.
    pub ee_pose: Isometry3<f64>,
    /// Surface (tag) pose in the base frame.
    pub surface_pose: Isometry3<f64>,
}

/// The previous sample, for the prediction's input and time step.
#[derive(Debug, Clone, Copy)]
struct Previous {
    stamp: f64,
    grasp: Vector3<f64>,
    theta_e: f64,
}

/// What forming (§2) made of one sample, for the later stages.
struct Formed {
    surface: SurfaceFrame,
    grasp: Vector3<f64>,
    m: Planar,
    /// The measurement noise before adaptation (§4, "Noise").
    q: Matrix4<f64>,
}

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

/// The pipeline. See the module documentation.
pub struct Engine {
    cfg: Config,
    geom: ToolGeometry,
    est: Estimator,
    ctrl: Controller,
    approach: Approach,
    sup: Supervisor,
    bias: Wrench,
    tared: bool,
    tare: Option<NoiseMeter>,
    /// How the last tare ended.
    last_tare: Option<Result<MeasuredNoise, NoiseError>>,
    prev: Option<Previous>,
    surface: Option<SurfaceFrame>,
    last_fey: f64,
    /// The poses of the last finite sample, for the jump checks.
    last_poses: Option<(Isometry3<f64>, Isometry3<f64>)>,
    /// The last twist commanded, for the acceleration bound.
    last_twist: Twist,
    /// The running health checks of the estimate.
    health: Monitor,
    /// The first-contact check's verdict on the current contact.
    geometry: Option<GeometryProblem>,
    /// The goal's free-air check at the start of its approach, and the
    /// direction of a contact force (health::force).
    free_space: Option<FreeSpace>,
    direction: Direction,
    /// Whether the estimate can be trusted (docs/design.md §4, "Lifecycle").
    lifecycle: Tracker,
    report: Report,
    /// The calibration being run, and how the last one ended (calibration.rs).
    calibration: calibration::Slot,
}

fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|c| c.is_finite())
        && p.rotation.coords.iter().all(|c| c.is_finite())
}

impl Engine {
    /// A new engine in [`Mode::Idle`]. `cfg` must have passed [`Config::validate`].
    pub fn new(cfg: Config) -> Engine {
        let report = Report {
            k_s: cfg.estimator.ks_initial,
            adapting: cfg.estimator.adapt_stiffness,
            covariance: report::diag16(&cfg.estimator.initial_covariance),
            ..Default::default()
        };
        let health = Monitor::new(&cfg.health);
        let mut est = Estimator::new(cfg.estimator.clone());
        est.set_health(&cfg.health);
        Engine {
            geom: ToolGeometry::from_config(&cfg),
            est,
            cfg,
            ctrl: Controller::default(),
            approach: Approach::default(),
            sup: Supervisor::default(),
            bias: Wrench::default(),
            tared: false,
            tare: None,
            last_tare: None,
            prev: None,
            surface: None,
            last_fey: 0.0,
            last_poses: None,
            last_twist: Twist::default(),
            health,
            geometry: None,
            free_space: None,
            direction: Direction::default(),
            lifecycle: Tracker::default(),
            report,
            calibration: calibration::Slot::default(),
        }
    }

    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// A `ros2 param set`: validated; read-only parameters are refused; on error nothing changes.
    pub fn set_parameter(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        self.cfg.set_at_runtime(name, value)?;
        self.geom = ToolGeometry::from_config(&self.cfg);
        self.est.set_config(self.cfg.estimator.clone());
        self.health.set_config(&self.cfg.health);
        self.est.set_health(&self.cfg.health);
        Ok(())
    }

    pub fn mode(&self) -> Mode {
        self.sup.mode()
    }

    /// The fault that stands, if any.
    pub fn standing_fault(&self) -> Option<FaultKind> {
        self.sup.fault()
    }

    /// The ticket of the goal being worked on.
    pub fn active_goal(&self) -> Option<GoalTicket> {
        self.sup.goal().map(|g| g.ticket)
    }

    pub fn health(&self) -> Health {
        let c = self.est.counters();
        Health {
            covariance_ok: self.est.covariance().cholesky().is_some(),
            nis: c.nis,
            updates: c.updates,
            skipped: c.skipped,
            last_skip: c.last_skip,
            problems: self.health.flags(),
            reinitialisations: c.reinitialisations,
            geometry: self.geometry,
            tare_bias: self.bias,
            tared: self.tared,
            noise_scale: self.est.noise_scale().scale(),
            noise_saturated: self
                .est
                .noise_scale()
                .saturated(self.cfg.estimator.noise_scale_max),
            inconsistent: self.health.flags().contains(crate::health::Flags::NIS),
        }
    }

    /// The latest report (what `~/state` carries).
    pub fn report(&self) -> &Report {
        &self.report
    }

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

    fn end_goal(&mut self, outcome: GoalOutcome) -> Events {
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

    /// `~/tare`: measure the bias and the noise over the next
    /// `sensor.tare_time` seconds. Refused during a goal, before any sample,
    /// and on evidence of contact that an untared sensor cannot fake: the
    /// estimator in contact since a tare, with a contact whose geometry
    /// passed the first-contact check. Never on the size of the reading: a
    /// fresh sensor's offset and the tool's weight are what a tare removes.
    pub fn tare(&mut self) -> Result<(), TareRefusal> {
        if self.sup.goal_active() {
            return Err(TareRefusal::GoalActive);
        }
        if self.prev.is_none() {
            return Err(TareRefusal::NoSample);
        }
        if self.tared && self.est.in_contact() && self.geometry.is_none() {
            return Err(TareRefusal::InContact(self.last_fey));
        }
        let period = self.est.sample_period();
        self.tare = Some(NoiseMeter::start(self.cfg.sensor.tare_time, period));
        Ok(())
    }

    /// How the last tare ended: what it measured, or why it measured nothing.
    pub fn last_tare(&self) -> Option<&Result<MeasuredNoise, NoiseError>> {
        self.last_tare.as_ref()
    }

    /// A tare is being averaged.
    pub fn taring(&self) -> bool {
        self.tare.is_some()
    }

    /// A fault seen by the node (stale input...): abort the goal, zero twist, [`Mode::Fault`].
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
    fn input_fault(&mut self, kind: FaultKind) -> Events {
        let ev = self.raise_fault(kind);
        self.drop_estimate();
        let now = self.report.stamp;
        ev.and(self.track_lifecycle(now, Some(kind)))
    }

    /// Forget the contact estimate and what the checks knew of it.
    fn drop_estimate(&mut self) {
        self.est.reset();
        self.health.reset();
        self.geometry = None;
    }

    /// The lifecycle's step at this sample (`fault`: an input fault or a
    /// standing problem).
    fn track_lifecycle(&mut self, now: f64, fault: Option<FaultKind>) -> Events {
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

    /// Where the estimate stands (docs/design.md §4, "Lifecycle").
    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle.state()
    }

    /// The node's inputs are all fresh again: a stale-input fault is cleared
    /// (back to [`Mode::Idle`]; a new goal is needed).
    pub fn inputs_fresh(&mut self) -> Events {
        let ev = self.sup.clear_if(|k| matches!(k, FaultKind::Stale { .. }));
        if ev.cleared.is_some() {
            self.report.fault = None;
            self.report.mode = self.sup.mode();
        }
        ev
    }

    /// The output while no sample can be formed (an input missing or stale): zero twist.
    pub fn idle_output(&self, stamp: f64) -> Output {
        let report = Report {
            stamp,
            mode: self.sup.mode(),
            command: [0.0; 3],
            saturated: false,
            fault: self.sup.fault(),
            ..self.report
        };
        self.output(Twist::default(), &report, Events::default())
    }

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
        let q = self.base_noise(&m, &s.ee_pose, &surface, &grasp);
        // The force's component out of the plane, for the direction check.
        let f_ek = ((s.ee_pose * self.geom.sensor_in_ee).rotation * w.force).dot(&surface.k);
        *events = events.and(self.check_force(s.stamp, &m, f_ek, q[(2, 2)]));
        Some(Formed {
            surface,
            grasp,
            m,
            q,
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
        let u = self.measured_input(dt, f);
        let (update, info) = self.est.step(now, &u, &f.m, dt, &f.q);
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

    /// The measurement noise of this sample before adaptation (§4, "Noise").
    fn base_noise(
        &self,
        m: &crate::measurement::Planar,
        ee: &Isometry3<f64>,
        surface: &SurfaceFrame,
        grasp: &Vector3<f64>,
    ) -> nalgebra::Matrix4<f64> {
        let j = self.geom.wrench_rows(ee, surface, grasp);
        let y1 = match self.cfg.estimator.measurement_form {
            MeasurementForm::Ratio => m.tau_e / m.fey,
            MeasurementForm::Torque => m.tau_e,
        };
        adapt::base_noise(&self.cfg, &j, y1, m.fey, self.est.sample_period())
    }

    /// The report by reference: it is copied once, into the output (each
    /// copy of it is a memcpy).
    fn output(&self, twist: Twist, report: &Report, events: Events) -> Output {
        Output {
            twist,
            report: *report,
            contact_force: -report.f_c * self.geom.normal_axis.unit(),
            events,
        }
    }

    /// The object pose with its covariance and the target pose of the last
    /// output ([`Engine::step`] or [`Engine::idle_output`]), from the surface
    /// frame and the estimate that output reported.
    pub fn poses(&self) -> Poses {
        let s = self.surface.unwrap_or(SurfaceFrame {
            o: Vector3::zeros(),
            t: Vector3::x(),
            n: Vector3::z(),
            k: -Vector3::y(),
        });
        let r = &self.report;
        Poses {
            object_pose: report::pose_on_surface(&s, r.x_c, r.theta_c),
            object_covariance: report::object_covariance(&s, &r.covariance),
            target_pose: self
                .sup
                .goal()
                .map(|g| report::pose_on_surface(&s, g.goal.x_d, g.goal.theta_d)),
        }
    }
}
