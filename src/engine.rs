//! The whole per-sample pipeline behind one type, for the node: measurement
//! forming (section 2), EKF (section 4), controller and mode machine
//! (section 5), and the planar-to-3D twist. The node owns an [`Engine`],
//! feeds it samples, goals and faults, and publishes what it returns; it does
//! no math of its own.

use crate::controller::{Approach, ApproachStatus, Command, Controller, Targets};
use crate::ekf::{Ekf, UpdateInfo};
use crate::measurement::{LowPass, Planar, SurfaceFrame, Tare, ToolGeometry};
use crate::params::{Config, ParamError, ParamValue};
use nalgebra::{Isometry3, Matrix6, Rotation3, UnitQuaternion, Vector3};

pub use crate::supervisor::{Goal, GoalKind, GoalOutcome, Mode};

/// A wrench: force [N] and torque [N m].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

/// A twist: linear [m/s] and angular [rad/s] velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Twist {
    pub fn is_zero(&self) -> bool {
        self.linear == Vector3::zeros() && self.angular == Vector3::zeros()
    }
}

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

/// Everything `~/state` (ContactState) carries, in plain numbers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    pub stamp: f64,
    pub mode: Mode,
    pub x_c: f64,
    pub theta_c: f64,
    pub f_c: f64,
    pub k_s: f64,
    /// Row-major over `[x_c, theta_c, f_c, k_s]`.
    pub covariance: [f64; 16],
    pub x_e: f64,
    pub y_e: f64,
    pub theta_e: f64,
    pub f_e: f64,
    pub tau_e: f64,
    pub innovation: [f64; 3],
    pub nis: f64,
    pub x_d: f64,
    pub theta_d: f64,
    pub f_d: f64,
    pub error: [f64; 3],
    pub command: [f64; 3],
    pub in_contact: bool,
    pub saturated: bool,
    pub force_guard: bool,
    pub adapting: bool,
    pub initialised: bool,
    pub update: String,
    pub fault: String,
}

/// What one cycle produces.
#[derive(Debug, Clone)]
pub struct Output {
    /// The command: in the configured frame and reference point
    /// (`output.twist_frame`, `output.twist_point`). Zero unless a goal is active
    /// and healthy.
    pub twist: Twist,
    pub report: Report,
    /// Estimated object pose in the base frame: origin at the contact point,
    /// x axis from the tip towards the grasp point, z axis along `k`.
    pub object_pose: Isometry3<f64>,
    /// Its covariance, `[x y z rx ry rz]` in the base frame (ROS order).
    pub object_covariance: Matrix6<f64>,
    /// Estimated force the surface applies to the object, in surface-frame axes [N].
    pub contact_force: Vector3<f64>,
    /// Target object pose in the base frame (for markers), when a goal is active.
    pub target_pose: Option<Isometry3<f64>>,
}

/// Estimator health for `/diagnostics`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Health {
    /// The covariance is symmetric positive definite.
    pub covariance_ok: bool,
    /// Normalised innovation squared of the last update (NaN-free; 0 before any).
    pub nis: f64,
    /// Updates applied and skipped since start.
    pub updates: u64,
    pub skipped: u64,
    /// Why the last update was skipped, empty if it was applied.
    pub last_skip: String,
    pub tare_bias: Wrench,
    pub tared: bool,
}

/// Time constant of the low-pass on `|fey|` that decides contact loss [s].
const CONTACT_FILTER_TIME: f64 = 0.01;

/// The goal being worked on.
#[derive(Debug, Clone)]
struct ActiveGoal {
    goal: Goal,
    /// Stamp at which regulation or pivoting began (after any approach).
    phase_start: Option<f64>,
    /// Out-of-plane references, taken at the first sample of the goal:
    /// grasp-point coordinate along `k`, end-effector orientation and its `theta_e`.
    reference: Option<(f64, UnitQuaternion<f64>, f64)>,
}

/// The previous sample, for the prediction's input and time step.
#[derive(Debug, Clone, Copy)]
struct Previous {
    stamp: f64,
    grasp: Vector3<f64>,
    theta_e: f64,
}

/// The pipeline. See the module documentation.
pub struct Engine {
    cfg: Config,
    geom: ToolGeometry,
    ekf: Ekf,
    ctrl: Controller,
    approach: Approach,
    mode: Mode,
    goal: Option<ActiveGoal>,
    outcome: Option<GoalOutcome>,
    bias: Wrench,
    tared: bool,
    tare: Option<Tare>,
    prev: Option<Previous>,
    surface: Option<SurfaceFrame>,
    /// Fault raised by the node (stale input...), cleared by the node.
    node_fault: Option<String>,
    /// Fault raised by the engine on bad input, cleared by the next good sample.
    input_fault: Option<String>,
    init_sum: [f64; 5],
    init_count: usize,
    contact_lost_since: Option<f64>,
    /// `|fey|` low-passed, for the contact-loss decision.
    contact_force: LowPass,
    last_fey: f64,
    report: Report,
    health: Health,
}

fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|c| c.is_finite())
        && p.rotation.coords.iter().all(|c| c.is_finite())
}

/// `a - b` wrapped into `(-pi, pi]`.
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = a - b;
    d.sin().atan2(d.cos())
}

impl Engine {
    /// A new engine in [`Mode::Idle`]. `cfg` must have passed [`Config::validate`].
    pub fn new(cfg: Config) -> Engine {
        let mut report = Report {
            k_s: cfg.estimator.ks_initial,
            adapting: cfg.estimator.adapt_stiffness,
            update: "no sample yet".into(),
            ..Default::default()
        };
        report.covariance = diag16(&cfg.estimator.initial_covariance);
        Engine {
            geom: ToolGeometry::from_config(&cfg),
            ekf: Ekf::new(cfg.estimator.clone()),
            cfg,
            ctrl: Controller::default(),
            approach: Approach::default(),
            mode: Mode::Idle,
            goal: None,
            outcome: None,
            bias: Wrench::default(),
            tared: false,
            tare: None,
            prev: None,
            surface: None,
            node_fault: None,
            input_fault: None,
            init_sum: [0.0; 5],
            init_count: 0,
            contact_lost_since: None,
            contact_force: LowPass::new(CONTACT_FILTER_TIME),
            last_fey: 0.0,
            report,
            health: Health {
                covariance_ok: true,
                ..Default::default()
            },
        }
    }

    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// A `ros2 param set`: validated; read-only parameters are refused; on error nothing changes.
    pub fn set_parameter(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        self.cfg.set_at_runtime(name, value)?;
        self.geom = ToolGeometry::from_config(&self.cfg);
        self.ekf.set_config(self.cfg.estimator.clone());
        Ok(())
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn health(&self) -> Health {
        let mut h = self.health.clone();
        h.covariance_ok = self.ekf.covariance().cholesky().is_some();
        h.tare_bias = self.bias;
        h.tared = self.tared;
        h
    }

    /// The latest report (what `~/state` carries).
    pub fn report(&self) -> &Report {
        &self.report
    }

    fn goal_active(&self) -> bool {
        matches!(self.mode, Mode::Approach | Mode::Regulate | Mode::Pivot)
    }

    fn end_goal(&mut self, success: bool, message: String, next: Mode) -> GoalOutcome {
        let outcome = GoalOutcome { success, message };
        self.goal = None;
        self.ctrl.reset();
        self.approach = Approach::default();
        self.mode = next;
        outcome
    }

    fn abort(&mut self, message: String, next: Mode) {
        if self.goal.is_some() {
            let o = self.end_goal(false, message, next);
            self.outcome = Some(o);
        } else {
            self.mode = next;
        }
    }

    /// Accept a goal, or refuse it with the reason.
    pub fn start_goal(&mut self, goal: Goal) -> Result<(), String> {
        let g = &goal;
        if ![g.x_d, g.theta_d, g.f_d, g.duration]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err("targets and duration must be finite".into());
        }
        if g.duration <= 0.0 {
            return Err(format!("duration {} s must be positive", g.duration));
        }
        if g.theta_d.abs() >= 1.4 {
            return Err(format!("theta_d {} rad is outside (-1.4, 1.4)", g.theta_d));
        }
        if g.kind == GoalKind::Regulate && g.f_d >= 0.0 {
            return Err(format!(
                "f_d {} N must be negative (the object pushes on the surface)",
                g.f_d
            ));
        }
        if let Some(f) = self.node_fault.as_ref().or(self.input_fault.as_ref()) {
            return Err(format!("faulted: {f}"));
        }
        if self.goal_active() {
            return Err("a goal is already active; cancel it first".into());
        }
        if self.prev.is_none() {
            return Err("no measurement yet (wrench, end-effector and surface poses)".into());
        }
        if !g.approach && !self.ekf.is_initialised() {
            return Err("not in contact and approach not asked".into());
        }
        self.ctrl.reset();
        self.approach = Approach::default();
        self.mode = if g.approach {
            Mode::Approach
        } else if g.kind == GoalKind::Regulate {
            Mode::Regulate
        } else {
            Mode::Pivot
        };
        self.goal = Some(ActiveGoal {
            goal,
            phase_start: None,
            reference: None,
        });
        Ok(())
    }

    /// Cancel the active goal (zero twist from the next cycle); its outcome.
    pub fn cancel_goal(&mut self) -> Option<GoalOutcome> {
        self.goal.as_ref()?;
        Some(self.end_goal(false, "cancelled".into(), Mode::Idle))
    }

    /// `~/stop`: abort any goal, command zero, go idle.
    pub fn stop(&mut self) {
        let next = if self.mode == Mode::Fault {
            Mode::Fault
        } else {
            Mode::Idle
        };
        self.abort("stopped by ~/stop".into(), next);
    }

    /// `~/tare`: start averaging `sensor.tare_samples` samples as the new bias.
    /// Refused in contact, during a goal or before any sample.
    pub fn tare(&mut self) -> Result<(), String> {
        if self.goal_active() {
            return Err("a goal is active".into());
        }
        if self.prev.is_none() {
            return Err("no wrench sample yet".into());
        }
        if self.ekf.is_initialised() || -self.last_fey > self.cfg.approach.force_threshold {
            return Err(format!(
                "in contact (f_e = {:.2} N): lift the object before taring",
                self.last_fey
            ));
        }
        self.tare = Some(Tare::start(self.cfg.sensor.tare_samples));
        Ok(())
    }

    /// A tare is being averaged.
    pub fn taring(&self) -> bool {
        self.tare.is_some()
    }

    /// A fault seen by the node (stale input, bad frame): abort the goal, zero twist, [`Mode::Fault`].
    pub fn fault(&mut self, reason: &str) {
        if self.node_fault.as_deref() == Some(reason) {
            return;
        }
        self.node_fault = Some(reason.to_string());
        self.abort(format!("aborted: {reason}"), Mode::Fault);
        self.report.fault = reason.to_string();
    }

    /// The node's fault cause is gone: back to [`Mode::Idle`] (a new goal is needed).
    pub fn clear_fault(&mut self) {
        if self.node_fault.take().is_some() && self.input_fault.is_none() {
            self.mode = Mode::Idle;
            self.report.fault.clear();
        }
    }

    /// The outcome of a goal that ended (duration reached, failed, aborted) since the last call.
    pub fn take_outcome(&mut self) -> Option<GoalOutcome> {
        self.outcome.take()
    }

    /// The output while no sample can be formed (an input missing or stale): zero twist.
    pub fn idle_output(&self, stamp: f64) -> Output {
        let mut report = self.report.clone();
        report.stamp = stamp;
        report.mode = self.mode;
        report.command = [0.0; 3];
        report.saturated = false;
        report.fault = self
            .node_fault
            .clone()
            .or_else(|| self.input_fault.clone())
            .unwrap_or_default();
        self.output(Twist::default(), report)
    }

    /// One wrench sample through forming, EKF, controller. Never panics; a
    /// non-finite input faults the engine (goal aborted) and gives a zero twist.
    pub fn step(&mut self, s: &Sample) -> Output {
        let finite = s.stamp.is_finite()
            && s.wrench
                .force
                .iter()
                .chain(s.wrench.torque.iter())
                .all(|c| c.is_finite())
            && finite_iso(&s.ee_pose)
            && finite_iso(&s.surface_pose);
        if !finite {
            let reason = "non-finite input (wrench, pose or stamp)".to_string();
            self.abort(format!("aborted: {reason}"), Mode::Fault);
            self.input_fault = Some(reason);
            return self.idle_output(if s.stamp.is_finite() {
                s.stamp
            } else {
                self.report.stamp
            });
        }
        if self.input_fault.take().is_some() && self.node_fault.is_none() {
            self.mode = Mode::Idle;
        }
        let dt = self.prev.map(|p| s.stamp - p.stamp);
        if matches!(dt, Some(d) if d <= 0.0) {
            // A repeated or out-of-order sample carries nothing new: say so, command zero.
            let mut report = self.report.clone();
            report.update = "skipped: stamp not after the previous sample".into();
            self.report = report.clone();
            return self.output(Twist::default(), report);
        }
        let dt = dt.filter(|d| *d <= self.cfg.estimator.max_dt);

        // Forming (section 2).
        let surface = self.filter_surface(&s.surface_pose, dt);
        let w = self.geom.compensate(&s.wrench, &self.bias, &s.ee_pose);
        let m = self.geom.planar(&w, &s.ee_pose, &surface);
        let grasp = self.geom.grasp_point(&s.ee_pose);
        self.last_fey = m.fey;
        if let Some(t) = self.tare.as_mut() {
            let g = if self.geom.tool_mass > 0.0 {
                self.geom.gravity_wrench(&s.ee_pose)
            } else {
                Wrench::default()
            };
            let sample = Wrench {
                force: s.wrench.force - self.geom.sign * g.force,
                torque: s.wrench.torque - self.geom.sign * g.torque,
            };
            if let Some(bias) = t.add(&sample) {
                self.bias = bias;
                self.tared = true;
                self.tare = None;
            }
        }

        // Estimation (section 4).
        let mut info = UpdateInfo::default();
        let mut update_note = String::new();
        let u = match (self.prev, dt) {
            (Some(p), Some(dt)) => {
                let d = grasp - p.grasp;
                Vector3::new(
                    d.dot(&surface.t) / dt,
                    d.dot(&surface.n) / dt,
                    angle_diff(m.theta_e, p.theta_e) / dt,
                )
            }
            _ => Vector3::zeros(),
        };
        self.track_contact(s.stamp, &m);
        if !self.ekf.is_initialised() {
            update_note = self.try_initialise(&m);
        } else if let Some(dt) = dt {
            let result = self
                .ekf
                .predict(&u, m.xe, dt)
                .and_then(|_| self.ekf.update(&m, dt));
            match result {
                Ok(i) => {
                    info = i;
                    match i.skipped {
                        None => self.health.updates += 1,
                        Some(skip) => {
                            self.health.skipped += 1;
                            update_note = skip.to_string();
                        }
                    }
                }
                Err(e) => {
                    self.health.skipped += 1;
                    update_note = format!("rejected: {e}");
                }
            }
        } else {
            update_note = "skipped: first sample after a gap".into();
        }
        if update_note.is_empty() {
            update_note = "applied".into();
        } else {
            self.health.last_skip = update_note.clone();
        }
        self.health.nis = if info.nis.is_finite() { info.nis } else { 0.0 };
        self.prev = Some(Previous {
            stamp: s.stamp,
            grasp,
            theta_e: m.theta_e,
        });

        // Control (section 5).
        let (planar, cmd) = self.control(s.stamp, &m);
        let twist = if self.goal_active() {
            let oop = self.out_of_plane(&s.ee_pose, &surface, &grasp, m.theta_e);
            let tw = self.geom.twist_3d(
                &planar,
                oop,
                &s.ee_pose,
                &surface,
                self.cfg.output.twist_frame,
                self.cfg.output.twist_point,
            );
            if tw
                .linear
                .iter()
                .chain(tw.angular.iter())
                .all(|c| c.is_finite())
            {
                tw
            } else {
                self.abort("aborted: non-finite command".into(), Mode::Fault);
                self.input_fault = Some("non-finite command".into());
                Twist::default()
            }
        } else {
            Twist::default()
        };
        let active = !twist.is_zero() || self.goal_active();

        // Report.
        let x = *self.ekf.state();
        let p = self.ekf.covariance();
        let targets = self.goal.as_ref().map(|g| g.goal);
        self.report = Report {
            stamp: s.stamp,
            mode: self.mode,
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
            innovation: info.innovation,
            nis: self.health.nis,
            x_d: targets.map_or(0.0, |g| g.x_d),
            theta_d: targets.map_or(0.0, |g| g.theta_d),
            f_d: targets.map_or(0.0, |g| g.f_d),
            error: cmd.map_or([0.0; 3], |c| [c.error[0], c.error[1], c.error[2]]),
            command: if active {
                [planar[0], planar[1], planar[2]]
            } else {
                [0.0; 3]
            },
            in_contact: self.ekf.is_initialised() && self.contact_lost_since.is_none(),
            saturated: cmd.is_some_and(|c| c.saturated),
            force_guard: cmd.is_some_and(|c| c.force_guard),
            adapting: self.cfg.estimator.adapt_stiffness,
            initialised: self.ekf.is_initialised(),
            update: update_note,
            fault: self
                .node_fault
                .clone()
                .or_else(|| self.input_fault.clone())
                .unwrap_or_default(),
        };
        self.surface = Some(surface);
        self.output(twist, self.report.clone())
    }

    /// Low-pass the surface frame (tag pose jitter), first-order with `surface.filter_time`.
    fn filter_surface(&self, pose: &Isometry3<f64>, dt: Option<f64>) -> SurfaceFrame {
        let raw = SurfaceFrame::from_pose(pose, self.geom.tangent_axis, self.geom.normal_axis);
        let tau = self.cfg.surface.filter_time;
        let (Some(prev), Some(dt)) = (self.surface, dt) else {
            return raw;
        };
        if tau <= 0.0 {
            return raw;
        }
        let a = (dt / tau).min(1.0);
        let o = prev.o + a * (raw.o - prev.o);
        let t = (prev.t + a * (raw.t - prev.t)).normalize();
        let n0 = prev.n + a * (raw.n - prev.n);
        let n = (n0 - n0.dot(&t) * t).normalize();
        SurfaceFrame {
            o,
            t,
            n,
            k: t.cross(&n),
        }
    }

    /// Contact bookkeeping: a contact lost for `contact_loss_time` resets the filter.
    fn track_contact(&mut self, now: f64, m: &Planar) {
        let e = &self.cfg.estimator;
        if self.contact_force.update(now, m.fey.abs()) >= e.contact_force_min {
            self.contact_lost_since = None;
            return;
        }
        let since = *self.contact_lost_since.get_or_insert(now);
        if now - since >= e.contact_loss_time && self.ekf.is_initialised() {
            self.ekf.reset();
            self.init_count = 0;
        }
    }

    /// Section 4: initialise from the mean of `init_samples` consecutive
    /// in-contact measurements (one sample's `tau_e / fey` is too noisy).
    fn try_initialise(&mut self, m: &Planar) -> String {
        let e = &self.cfg.estimator;
        if m.fey.abs() < e.init_force {
            self.init_count = 0;
            self.init_sum = [0.0; 5];
            return "skipped: not initialised (no contact)".into();
        }
        for (acc, v) in self
            .init_sum
            .iter_mut()
            .zip([m.xe, m.ye, m.theta_e, m.fey, m.tau_e])
        {
            *acc += v;
        }
        self.init_count += 1;
        if self.init_count < e.init_samples {
            return format!(
                "skipped: initialising ({}/{})",
                self.init_count, e.init_samples
            );
        }
        let n = self.init_count as f64;
        let mean = Planar {
            xe: self.init_sum[0] / n,
            ye: self.init_sum[1] / n,
            theta_e: self.init_sum[2] / n,
            fey: self.init_sum[3] / n,
            fex: 0.0,
            tau_e: self.init_sum[4] / n,
        };
        self.init_count = 0;
        self.init_sum = [0.0; 5];
        match self.ekf.initialise(&mean) {
            Ok(()) => "initialised".into(),
            Err(skip) => skip.to_string(),
        }
    }

    /// The mode machine's step and the planar command (section 5).
    fn control(&mut self, now: f64, m: &Planar) -> (Vector3<f64>, Option<Command>) {
        let zero = (Vector3::zeros(), None);
        let Some(active) = self.goal.as_mut() else {
            return zero;
        };
        // A goal sent right after ~/tare waits, still, until the bias is in.
        if self.tare.is_some() {
            return zero;
        }
        let goal = active.goal;
        match self.mode {
            Mode::Approach => match self.approach.step(&self.cfg.approach, now, m.fey) {
                ApproachStatus::Moving(u) => (u, None),
                ApproachStatus::Contact if self.ekf.is_initialised() => {
                    self.mode = match goal.kind {
                        GoalKind::Regulate => Mode::Regulate,
                        GoalKind::Pivot => Mode::Pivot,
                    };
                    active.phase_start = Some(now);
                    self.ctrl.reset();
                    zero
                }
                // Contact felt, the filter still averaging its first samples: wait in place.
                ApproachStatus::Contact => zero,
                ApproachStatus::TimedOut => {
                    let o = self.end_goal(
                        false,
                        format!(
                            "approach: no contact within {} s",
                            self.cfg.approach.timeout
                        ),
                        Mode::Idle,
                    );
                    self.outcome = Some(o);
                    zero
                }
            },
            Mode::Regulate | Mode::Pivot => {
                let start = *active.phase_start.get_or_insert(now);
                if !self.ekf.is_initialised() {
                    let o = self.end_goal(false, "contact lost".into(), Mode::Idle);
                    self.outcome = Some(o);
                    return zero;
                }
                let x = *self.ekf.state();
                let t = Targets {
                    x_d: goal.x_d,
                    theta_d: goal.theta_d,
                    f_d: goal.f_d,
                };
                let cmd = if self.mode == Mode::Regulate {
                    self.ctrl.regulate(&self.cfg.controller, &x, m.xe, &t)
                } else {
                    self.ctrl.pivot(&self.cfg.controller, &x, m.xe, &t)
                };
                if now - start >= goal.duration {
                    let e = cmd.error;
                    let o = self.end_goal(
                        true,
                        format!(
                            "done after {:.2} s: error x_c {:.4} m, theta_c {:.4} rad, f_c {:.3} N",
                            now - start,
                            e[0],
                            e[1],
                            e[2]
                        ),
                        Mode::Hold,
                    );
                    self.outcome = Some(o);
                    return (Vector3::zeros(), Some(cmd));
                }
                (cmd.u, Some(cmd))
            }
            _ => zero,
        }
    }

    /// Section 5, out-of-plane motion: hold the grasp point's coordinate along
    /// `k` and the end-effector orientation about `t` and `n` with small
    /// proportional terms, referenced to the first sample of the goal.
    fn out_of_plane(
        &mut self,
        ee: &Isometry3<f64>,
        s: &SurfaceFrame,
        grasp: &Vector3<f64>,
        theta_e: f64,
    ) -> (f64, Vector3<f64>) {
        let c = &self.cfg.controller;
        let z_k = (grasp - s.o).dot(&s.k);
        let Some(active) = self.goal.as_mut() else {
            return (0.0, Vector3::zeros());
        };
        let (z_ref, r_ref, th_ref) = *active.reference.get_or_insert((z_k, ee.rotation, theta_e));
        let v_k = -c.out_of_plane_position_gain * (z_k - z_ref);
        // The reference turned by the in-plane rotation since: only the rest is an error.
        let k_axis = nalgebra::Unit::new_normalize(s.k);
        let target = UnitQuaternion::from_axis_angle(&k_axis, angle_diff(theta_e, th_ref)) * r_ref;
        let err = (ee.rotation * target.inverse()).scaled_axis();
        let err_out = err - err.dot(&s.k) * s.k;
        (v_k, -c.out_of_plane_orientation_gain * err_out)
    }

    fn output(&self, twist: Twist, report: Report) -> Output {
        let s = self.surface.unwrap_or(SurfaceFrame {
            o: Vector3::zeros(),
            t: Vector3::x(),
            n: Vector3::z(),
            k: -Vector3::y(),
        });
        let (xc, th, fcy) = (report.x_c, report.theta_c, report.f_c);
        let pose_at = |x: f64, theta: f64| {
            let x_axis = theta.cos() * s.t + theta.sin() * s.n;
            let z_axis = s.k;
            let y_axis = z_axis.cross(&x_axis);
            let rot = Rotation3::from_basis_unchecked(&[x_axis, y_axis, z_axis]);
            let rot = UnitQuaternion::from_rotation_matrix(&rot);
            Isometry3::from_parts((s.o + x * s.t).into(), rot)
        };
        let object_pose = pose_at(xc, th);
        // Map the (xc, theta_c) covariance: position along t, rotation about k.
        let cov = &report.covariance;
        let sigma = nalgebra::Matrix2::new(cov[0], cov[1], cov[4], cov[5]);
        let mut j = nalgebra::Matrix6x2::zeros();
        j.fixed_view_mut::<3, 1>(0, 0).copy_from(&s.t);
        j.fixed_view_mut::<3, 1>(3, 1).copy_from(&s.k);
        let object_covariance = j * sigma * j.transpose();
        let contact_force = -fcy * self.geom.normal_axis.unit();
        let target_pose = self
            .goal
            .as_ref()
            .map(|g| pose_at(g.goal.x_d, g.goal.theta_d));
        Output {
            twist,
            report,
            object_pose,
            object_covariance,
            contact_force,
            target_pose,
        }
    }
}

fn diag16(d: &nalgebra::Vector4<f64>) -> [f64; 16] {
    let mut out = [0.0; 16];
    for i in 0..4 {
        out[i * 5] = d[i];
    }
    out
}
