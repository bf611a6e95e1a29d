//! After any fault, the next goal works: faults injected into the samples
//! the library's `Engine` gets (the plant itself is unaffected), in
//! simulated time, no ROS, on the plant of `tests/common` read through the
//! `sensor_white` model with `Config::default()`, driven as
//! `examples/robustness.rs` drives it (free space, `tare()`, then goal 1:
//! regulation with approach).
//!
//! Each case: a fault x a duration (0.1 s or 1 s, every sample of the
//! window faulty; "instant" for the calls made once) x a phase ("before
//! contact": 0.5 s after goal 1 starts, in its approach; "in contact": 3 s
//! into its regulation); the idle cases instead leave the engine idle in
//! contact after goal 1 completed, with the arm held still or drifting (a
//! small constant velocity applied whenever the engine's twist is zero).
//! When the fault has cleared, 1 s of good samples (and goal 1's end, if it
//! still runs), then the recovery goal in the same engine: regulation with
//! approach, 15 s, at the targets `robustness.rs` draws. It must succeed,
//! in contact, with the estimate within 2 mm on x_c and 0.01 rad on theta_c
//! of the plant's truth at its end, and every output of the run finite and
//! within `safety.max_linear_speed` / `max_angular_speed`.
//!
//! cargo run --release -p compliant_pivot_core --example faults -- \
//!   [--seeds N] [--jobs J] [--out FILE] [--long] [--verbose]

#[path = "../tests/common/mod.rs"]
mod common;

use clap::Parser;
use common::sensor::{Clock, Profile};
use common::{Plant, Rng};
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::lifecycle::Lifecycle;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::{AbortReason, FaultKind, GoalOutcome, Input};
use compliant_pivot_core::types::{Twist, Wrench};
use nalgebra::{Isometry3, Vector3};
use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::time::Instant;

/// The recovery goal's bounds on the estimate's error against the truth.
const TOL: (f64, f64) = (2e-3, 0.01);
/// Free space before the tare [s].
const FREE: f64 = 0.1;
/// Goal 1's duration of regulation [s].
const GOAL1: f64 = 10.0;
/// The recovery goal's duration [s].
const RECOVERY: f64 = 15.0;
/// Good samples after the fault before the recovery goal [s].
const WAIT: f64 = 1.0;
/// How much longer than its duration a goal may take (the approach) [s].
const SLACK: f64 = 40.0;
/// The fault's start: after goal 1's start (before contact), after its
/// regulation's start (in contact) [s].
const BEFORE_AT: f64 = 0.5;
const CONTACT_AT: f64 = 3.0;
/// The drifting arm: along the surface tangent, and down (along -n) [m/s].
const DRIFT: (f64, f64) = (0.5e-3, 0.2e-3);
/// The idle time of the idle cases in the table [s], and of `--long`.
const IDLE: f64 = 60.0;
const LONG_IDLE: f64 = 600.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    WrenchNan,
    EeNan,
    EeHuge,
    SurfaceHuge,
    EeJumpTangent,
    EeJumpK,
    SurfaceJump,
    WrenchHuge,
    StampAhead,
    StampBack,
    Burst,
    Gap,
    Stale,
    CancelStorm,
    RefusedGoals,
    Params,
    IdleStill,
    IdleDrift,
}

impl Fault {
    fn name(self) -> &'static str {
        match self {
            Fault::WrenchNan => "NaN in the wrench",
            Fault::EeNan => "NaN in ee pose x",
            Fault::EeHuge => "1e300 in ee pose x",
            Fault::SurfaceHuge => "1e300 in surface pose x",
            Fault::EeJumpTangent => "ee pose +0.5 m along t (in plane)",
            Fault::EeJumpK => "ee pose +0.5 m along k (out of plane)",
            Fault::SurfaceJump => "surface pose +0.5 m along t",
            Fault::WrenchHuge => "wrench of 1e4 N",
            Fault::StampAhead => "wrench stamps +3600 s",
            Fault::StampBack => "wrench stamps -1 s",
            Fault::Burst => "10 kHz burst (9 duplicates per sample)",
            Fault::Gap => "no samples (gap, no stale timer)",
            Fault::Stale => "no samples + raise_fault(Stale), inputs_fresh()",
            Fault::CancelStorm => "50 cancel_goal()",
            Fault::RefusedGoals => "20 goals refused",
            Fault::Params => "unknown parameter (refused) + controller.deadband",
            Fault::IdleStill => "idle in contact, arm still",
            Fault::IdleDrift => "idle in contact, arm drifting",
        }
    }

    /// Faults of the samples, over a window of time.
    const SAMPLES: [Fault; 13] = [
        Fault::WrenchNan,
        Fault::EeNan,
        Fault::EeHuge,
        Fault::SurfaceHuge,
        Fault::EeJumpTangent,
        Fault::EeJumpK,
        Fault::SurfaceJump,
        Fault::WrenchHuge,
        Fault::StampAhead,
        Fault::StampBack,
        Fault::Burst,
        Fault::Gap,
        Fault::Stale,
    ];
    /// Calls made once.
    const INSTANT: [Fault; 3] = [Fault::CancelStorm, Fault::RefusedGoals, Fault::Params];
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    BeforeContact,
    InContact,
    /// After goal 1 completed.
    Idle,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::BeforeContact => "before contact",
            Phase::InContact => "in contact",
            Phase::Idle => "idle after goal 1",
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Spec {
    fault: Fault,
    /// The fault's window [s] (the idle time of the idle cases); 0: once.
    duration: f64,
    phase: Phase,
    seed: u64,
}

/// What one case gave.
#[derive(Debug, Clone, Default)]
struct CaseOut {
    /// The largest |linear| [m/s] and |angular| [rad/s] twist output.
    max_lin: f64,
    max_ang: f64,
    /// Every output finite (twist, estimate, contact force).
    finite: bool,
    /// Goal 1's outcome (short, and its text).
    goal1: String,
    /// The recovery goal's outcome.
    recovery: String,
    /// It succeeded, ending in contact.
    recovered: bool,
    /// The estimate against the truth at its end `[x_c, theta_c]`, and the
    /// truth against the targets.
    est_err: [f64; 2],
    task_err: [f64; 2],
    /// From the fault's clearing to `Lifecycle::Converged` [s].
    converged: Option<f64>,
    /// Anything odd about the run (goal 1 ended before the fault...).
    note: String,
}

impl CaseOut {
    fn twist_ok(&self, cfg: &Config) -> bool {
        self.finite
            && self.max_lin <= cfg.safety.max_linear_speed * (1.0 + 1e-9)
            && self.max_ang <= cfg.safety.max_angular_speed * (1.0 + 1e-9)
    }

    /// The claim: the recovery goal succeeded within the bounds, the twist bound held.
    fn pass(&self, cfg: &Config) -> bool {
        self.recovered
            && self.est_err[0].abs() < TOL.0
            && self.est_err[1].abs() < TOL.1
            && self.twist_ok(cfg)
    }
}

/// The short reason of an outcome.
fn short(o: &GoalOutcome) -> String {
    /// The variants' names of a Debug string: "Workspace(Height(0.01))" is "Workspace/Height".
    fn head(s: String) -> String {
        let s: String = s
            .chars()
            .take_while(|c| c.is_alphabetic() || *c == '(' || *c == '_')
            .collect();
        s.trim_end_matches('(').replace('(', "/")
    }
    match o {
        GoalOutcome::Succeeded { .. } => "succeeded".into(),
        GoalOutcome::Aborted(AbortReason::Fault(k)) => {
            format!("aborted: {}", head(format!("{k:?}")))
        }
        GoalOutcome::Aborted(r) => format!("aborted: {}", head(format!("{r:?}"))),
    }
}

fn targets(seed: u64) -> (f64, f64, f64) {
    // As examples/simulate.rs and robustness.rs draw them.
    let mut rng = Rng::new(1000 + seed);
    (
        rng.range(0.15, 0.25),
        rng.range(0.25, 0.35),
        rng.range(-1.45, -1.05),
    )
}

/// The sample as the fault makes it, before the engine gets it.
fn corrupt(fault: Fault, s: &mut Sample, plant: &Plant) {
    let ee = &mut s.ee_pose.translation.vector;
    match fault {
        Fault::WrenchNan => s.wrench.force.x = f64::NAN,
        Fault::EeNan => ee.x = f64::NAN,
        Fault::EeHuge => ee.x = 1e300,
        Fault::SurfaceHuge => s.surface_pose.translation.vector.x = 1e300,
        Fault::EeJumpTangent => *ee += 0.5 * plant.t(),
        Fault::EeJumpK => *ee += 0.5 * plant.k(),
        Fault::SurfaceJump => s.surface_pose.translation.vector += 0.5 * plant.t(),
        Fault::WrenchHuge => {
            s.wrench = Wrench::new(Vector3::new(0.0, 1e4, 0.0), Vector3::zeros());
        }
        Fault::StampAhead => s.stamp += 3600.0,
        Fault::StampBack => s.stamp -= 1.0,
        _ => {}
    }
}

/// The goals `start_goal` must refuse (safety::check_goal).
fn absurd(i: usize) -> Goal {
    let mut g = Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 15.0,
    };
    match i % 5 {
        0 => g.x_d = 1e9,
        1 => g.theta_d = f64::NAN,
        2 => g.f_d = 5.0,
        3 => g.duration = -1.0,
        _ => g.duration = 1e9,
    }
    g
}

/// The run's observer of every output.
struct Watch {
    max_lin: f64,
    max_ang: f64,
    finite: bool,
}

impl Watch {
    fn see(&mut self, o: &Output) {
        let r = &o.report;
        self.finite &= o.twist.is_finite()
            && [r.x_c, r.theta_c, r.f_c, r.k_s]
                .iter()
                .all(|v| v.is_finite())
            && o.contact_force.iter().all(|v| v.is_finite());
        self.max_lin = self.max_lin.max(o.twist.linear.norm());
        self.max_ang = self.max_ang.max(o.twist.angular.norm());
    }
}

/// Where the run stands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    Free,
    Taring,
    /// Goal 1 active, or the idle time after it.
    Goal1,
    /// Waiting for the recovery goal's start.
    Wait,
    Recovery,
}

/// One case in progress: the plant, the engine, the schedule's state and
/// what the case gave so far.
struct Case<'a> {
    spec: &'a Spec,
    /// The targets of both goals.
    targets: (f64, f64, f64),
    plant: Plant,
    engine: Engine,
    clock: Clock,
    /// The engine's latest twist, and the one the robot holds (latched at
    /// its physics ticks).
    cmd: Twist,
    held: Twist,
    w: Watch,
    out: CaseOut,
    /// The drifting arm's twist.
    drift: Twist,
    stage: Stage,
    goal1_start: f64,
    reg_start: Option<f64>,
    goal1_end: Option<f64>,
    /// The fault's window [start, end).
    window: Option<(f64, f64)>,
    injected: bool,
    drifting: bool,
    last_stamp: f64,
    stale_raised: bool,
    rec_start: f64,
    rec_errs: Option<[f64; 2]>,
}

impl Case<'_> {
    fn new(spec: &Spec) -> Case<'_> {
        let cfg = Config::default();
        let targets = targets(spec.seed);
        // As robustness.rs: grasp at (0.25, 0.10), hand at 0.75 rad, the tip
        // 2 cm above the surface; stiffening grasp.
        let mut plant = Plant::new(Isometry3::identity(), 0.25, 0.10, 0.75);
        plant.k0 = 0.17;
        plant.c3 = 3.0;
        plant.rng = Rng::new(spec.seed);
        let p: Profile = common::sensor::profile("sensor_white").expect("sensor_white");
        let mut cfg_run = cfg.clone();
        p.apply(&mut cfg_run, &mut plant, spec.seed);
        let drift = Twist::new(DRIFT.0 * plant.t() - DRIFT.1 * plant.n(), Vector3::zeros());
        Case {
            spec,
            targets,
            plant,
            engine: Engine::new(cfg_run),
            clock: Clock::new(p.noise.rate),
            cmd: Twist::default(),
            held: Twist::default(),
            w: Watch {
                max_lin: 0.0,
                max_ang: 0.0,
                finite: true,
            },
            out: CaseOut::default(),
            drift,
            stage: Stage::Free,
            goal1_start: 0.0,
            reg_start: None,
            goal1_end: None,
            window: None,
            injected: false,
            drifting: false,
            last_stamp: 0.0,
            stale_raised: false,
            rec_start: 0.0,
            rec_errs: None,
        }
    }

    /// The clock to the case's end: the robot holds the latched twist (and
    /// drifts, idle), the engine gets each sample.
    fn run(mut self) -> CaseOut {
        loop {
            let ev = self.clock.advance();
            self.plant.apply(&self.held, ev.dt);
            if self.drifting && self.held.is_zero() {
                self.plant.apply(&self.drift, ev.dt);
            }
            if ev.tick {
                self.held = self.cmd;
            }
            let Some(t) = ev.sample else { continue };
            if self.sample(t).is_break() {
                break;
            }
        }
        self.finish()
    }

    /// The sample at `t`: the engine's input (or none), then the schedule.
    fn sample(&mut self, t: f64) -> ControlFlow<()> {
        let in_window = self.window.is_some_and(|(a, b)| t >= a && t < b);
        let cleared = self.window.map(|(_, b)| b);
        // The engine's input, or none.
        let s = self.plant.sample(t);
        let gap = in_window && matches!(self.spec.fault, Fault::Gap | Fault::Stale);
        if gap {
            if self.spec.fault == Fault::Stale {
                self.stale_timer(t);
            }
        } else {
            self.feed(t, s, in_window);
        }
        if let Some(c) = cleared
            && t >= c
            && self.out.converged.is_none()
            && self.engine.lifecycle() == Lifecycle::Converged
        {
            self.out.converged = Some(t - c);
        }
        self.schedule(t)?;
        // Goal 1 never ending is a finding too; a bound on the run.
        if self.stage == Stage::Goal1 && t - self.goal1_start > GOAL1 + SLACK + self.spec.duration {
            self.out.recovery = "never reached the recovery goal".into();
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }

    /// In a gap with the stale fault: the node's stale-input timer, at the
    /// sample rate, and then the idle output.
    fn stale_timer(&mut self, t: f64) {
        let age = t - self.last_stamp;
        let timeout = self.engine.config().timeouts.wrench;
        if age > timeout && !self.stale_raised {
            let ev = self.engine.raise_fault(FaultKind::Stale {
                input: Input::Wrench,
                age,
                timeout,
            });
            self.stale_raised = true;
            if let Some((_, o)) = ev.ended {
                self.out.goal1 = format!("{} ({o})", short(&o));
                self.goal1_end.get_or_insert(t);
            }
        }
        if self.stale_raised {
            let o = self.engine.idle_output(t);
            self.w.see(&o);
            self.cmd = o.twist;
        }
    }

    /// The sample `s` at `t` to the engine, as the fault makes it in its window.
    fn feed(&mut self, t: f64, mut s: Sample, in_window: bool) {
        if self.stale_raised {
            self.engine.inputs_fresh();
            self.stale_raised = false;
        }
        let mut outs: Vec<Output> = Vec::with_capacity(10);
        if in_window {
            corrupt(self.spec.fault, &mut s, &self.plant);
        }
        outs.push(self.engine.step(&s));
        if in_window && self.spec.fault == Fault::Burst {
            for k in 1..10 {
                let d = Sample {
                    stamp: s.stamp + k as f64 * 1e-4,
                    ..s
                };
                outs.push(self.engine.step(&d));
            }
        }
        self.last_stamp = t;
        for o in &outs {
            self.w.see(o);
            if let Some((_, oc)) = o.events.ended {
                self.goal_ended(t, &oc);
            }
        }
        self.cmd = outs.last().map_or(Twist::default(), |o| o.twist);
    }

    /// A goal ended at `t`: the recovery goal, or goal 1.
    fn goal_ended(&mut self, t: f64, oc: &GoalOutcome) {
        let (x_d, theta_d, _) = self.targets;
        if self.stage == Stage::Recovery {
            let tr = self.plant.truth();
            self.out.recovered = oc.success() && tr.in_contact;
            self.out.recovery = if oc.success() && !tr.in_contact {
                format!("succeeded out of contact ({oc})")
            } else {
                format!("{} ({oc})", short(oc))
            };
            self.out.task_err = [tr.x_c - x_d, tr.theta_c - theta_d];
            self.out.est_err = self.rec_errs.unwrap_or([f64::NAN; 2]);
        } else if self.goal1_end.is_none() {
            self.out.goal1 = format!("{} ({oc})", short(oc));
            self.goal1_end = Some(t);
        }
    }

    /// Regulation with approach at the targets, for `duration`.
    fn goal(&self, duration: f64) -> Goal {
        let (x_d, theta_d, f_d) = self.targets;
        Goal {
            kind: GoalKind::Regulate,
            approach: true,
            x_d,
            theta_d,
            f_d,
            duration,
        }
    }

    /// The schedule's step at `t`; `Break`: the case is over.
    fn schedule(&mut self, t: f64) -> ControlFlow<()> {
        match self.stage {
            Stage::Free if t >= FREE => {
                self.engine.tare().expect("tare in free space");
                self.stage = Stage::Taring;
            }
            Stage::Taring if !self.engine.taring() => {
                self.engine.start_goal(self.goal(GOAL1)).expect("goal 1");
                self.goal1_start = t;
                self.stage = Stage::Goal1;
            }
            Stage::Goal1 => self.goal1(t),
            Stage::Wait => return self.wait(t),
            Stage::Recovery => return self.recovery(t),
            _ => {}
        }
        ControlFlow::Continue(())
    }

    /// Goal 1 (or the idle time after it): the fault's window opens at the
    /// phase's time, the instant faults are injected; to `Wait` at its end.
    fn goal1(&mut self, t: f64) {
        if self.engine.mode() == Mode::Regulate {
            self.reg_start.get_or_insert(t);
        }
        let start = match self.spec.phase {
            Phase::BeforeContact => Some(self.goal1_start + BEFORE_AT),
            Phase::InContact => self.reg_start.map(|r| r + CONTACT_AT),
            Phase::Idle => self.goal1_end,
        };
        if self.window.is_none() {
            if start.is_some_and(|a| t >= a) {
                self.window = Some((t, t + self.spec.duration));
            } else if self.goal1_end.is_some() && self.spec.phase != Phase::Idle {
                self.out.note = format!("goal 1 ended before the fault: {}", self.out.goal1);
                self.window = Some((t, t + self.spec.duration));
            }
            self.drifting = self.window.is_some() && self.spec.fault == Fault::IdleDrift;
        }
        if self.spec.duration == 0.0 && !self.injected && self.window.is_some() {
            self.injected = true;
            self.inject(t);
        }
        if let Some((_, b)) = self.window
            && t >= b
        {
            self.stage = Stage::Wait;
        }
    }

    /// The calls made once, at `t`.
    fn inject(&mut self, t: f64) {
        match self.spec.fault {
            Fault::CancelStorm => {
                for _ in 0..50 {
                    if let Some((_, o)) = self.engine.cancel_goal().ended {
                        self.out.goal1 = format!("{} ({o})", short(&o));
                        self.goal1_end.get_or_insert(t);
                    }
                }
            }
            Fault::RefusedGoals => {
                for i in 0..20 {
                    if self.engine.start_goal(absurd(i)).is_ok() {
                        self.out.note = format!("absurd goal {i} accepted");
                    }
                }
            }
            Fault::Params => {
                if self
                    .engine
                    .set_parameter("controller.no_such_gain", &ParamValue::Double(1.0))
                    .is_ok()
                {
                    self.out.note = "unknown parameter accepted".into();
                }
                self.engine
                    .set_parameter(
                        "controller.deadband",
                        &ParamValue::DoubleArray(vec![1e-4, 1e-3, 0.01]),
                    )
                    .expect("controller.deadband");
            }
            _ => {}
        }
    }

    /// After the fault: the recovery goal once the wait is over and goal 1
    /// has ended.
    fn wait(&mut self, t: f64) -> ControlFlow<()> {
        let b = self.window.unwrap().1;
        if t >= b + WAIT && self.engine.active_goal().is_none() {
            if let Err(e) = self.engine.start_goal(self.goal(RECOVERY)) {
                self.out.recovery = format!("refused: {e}");
                return ControlFlow::Break(());
            }
            self.rec_start = t;
            self.stage = Stage::Recovery;
        } else if t > b + WAIT + GOAL1 + SLACK {
            self.out.recovery = "goal 1 did not end".into();
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }

    /// The recovery goal: the estimate's error while it regulates, until it ends.
    fn recovery(&mut self, t: f64) -> ControlFlow<()> {
        if matches!(self.engine.mode(), Mode::Regulate) {
            let (r, tr) = (self.engine.report(), self.plant.truth());
            self.rec_errs = Some([r.x_c - tr.x_c, r.theta_c - tr.theta_c]);
        }
        if !self.out.recovery.is_empty() {
            return ControlFlow::Break(());
        }
        if t - self.rec_start > RECOVERY + SLACK {
            let (x_d, theta_d, _) = self.targets;
            self.out.recovery = "did not end".into();
            let tr = self.plant.truth();
            self.out.task_err = [tr.x_c - x_d, tr.theta_c - theta_d];
            self.out.est_err = self.rec_errs.unwrap_or([f64::NAN; 2]);
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }

    fn finish(self) -> CaseOut {
        let mut out = self.out;
        if out.goal1.is_empty() {
            out.goal1 = "still running".into();
        }
        out.max_lin = self.w.max_lin;
        out.max_ang = self.w.max_ang;
        out.finite = self.w.finite;
        out
    }
}

/// One case: free space, the tare, goal 1 with the fault, the recovery goal.
fn run(spec: &Spec) -> CaseOut {
    Case::new(spec).run()
}

/// Run every spec on `jobs` threads; the results in the specs' order.
fn run_all(specs: &[Spec], jobs: usize, verbose: bool) -> Vec<CaseOut> {
    let n = specs.len();
    let cfg = Config::default();
    common::par_map(specs, jobs, run, |k, secs, spec, r: &CaseOut| {
        if verbose || !r.pass(&cfg) || k.is_multiple_of(10) || k == n {
            let note = if r.note.is_empty() {
                String::new()
            } else {
                format!(" [{}]", r.note)
            };
            eprintln!(
                "[{k}/{n}] {secs:.0} s: {} {} s {} seed {}: goal 1 {}; recovery {}{note}",
                spec.fault.name(),
                spec.duration,
                spec.phase.name(),
                spec.seed,
                r.goal1,
                r.recovery
            );
        }
    })
}

fn specs(seeds: u64, long: bool) -> Vec<Spec> {
    let mut v = Vec::new();
    for seed in 0..seeds {
        for fault in Fault::SAMPLES {
            for phase in [Phase::BeforeContact, Phase::InContact] {
                for duration in [0.1, 1.0] {
                    v.push(Spec {
                        fault,
                        duration,
                        phase,
                        seed,
                    });
                }
            }
        }
        for fault in Fault::INSTANT {
            for phase in [Phase::BeforeContact, Phase::InContact] {
                v.push(Spec {
                    fault,
                    duration: 0.0,
                    phase,
                    seed,
                });
            }
        }
        for fault in [Fault::IdleStill, Fault::IdleDrift] {
            v.push(Spec {
                fault,
                duration: IDLE,
                phase: Phase::Idle,
                seed,
            });
        }
        if long {
            v.push(Spec {
                fault: Fault::IdleStill,
                duration: LONG_IDLE,
                phase: Phase::Idle,
                seed,
            });
        }
    }
    v
}

fn table(specs: &[Spec], rs: &[CaseOut], md: &mut String) {
    let cfg = Config::default();
    writeln!(
        md,
        "| fault | duration | phase | seed | twist bound: max \\|v\\| [m/s] / \\|ω\\| [rad/s], finite | goal 1 | recovery goal | est. err x_c [mm] | est. err θ_c [rad] | task err x_c [mm] / θ_c [rad] | converged after clearing [s] | pass |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|").unwrap();
    for (s, r) in specs.iter().zip(rs) {
        let dur = if s.duration == 0.0 {
            "instant".to_string()
        } else if s.phase == Phase::Idle {
            format!("{} s idle", s.duration)
        } else {
            format!("{} s", s.duration)
        };
        let goal1 = if r.note.is_empty() {
            r.goal1.clone()
        } else {
            format!("{} [{}]", r.goal1, r.note)
        };
        writeln!(
            md,
            "| {} | {dur} | {} | {} | {} {:.4} / {:.4}, {} | {} | {} | {:.3} | {:.4} | {:.2} / {:.4} | {} | {} |",
            s.fault.name(),
            s.phase.name(),
            s.seed,
            if r.twist_ok(&cfg) { "held" } else { "**broken**" },
            r.max_lin,
            r.max_ang,
            if r.finite { "finite" } else { "**non-finite**" },
            goal1.replace('|', "\\|"),
            r.recovery.replace('|', "\\|"),
            1e3 * r.est_err[0],
            r.est_err[1],
            1e3 * r.task_err[0],
            r.task_err[1],
            r.converged
                .map_or("not converged".to_string(), |c| format!("{c:.2}")),
            if r.pass(&cfg) { "yes" } else { "**NO**" },
        )
        .unwrap();
    }
}

/// After any fault, the next goal works: every fault case and its recovery
/// goal, in simulated time (no ROS); docs/faults.md (scripts/fault_table.sh).
#[derive(Parser)]
struct Args {
    /// Seeds per case.
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    /// Threads (default: the cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Also write the table here.
    #[arg(long)]
    out: Option<String>,
    /// The long variants of every case too.
    #[arg(long)]
    long: bool,
    /// Print every case.
    #[arg(long)]
    verbose: bool,
}

fn main() {
    let a = Args::parse();
    let (seeds, long, verbose, out_file) = (a.seeds, a.long, a.verbose, a.out);
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let specs = specs(seeds, long);
    eprintln!("{} cases on {jobs} threads", specs.len());
    let t0 = Instant::now();
    let rs = run_all(&specs, jobs, verbose);
    let wall = t0.elapsed().as_secs_f64();
    let cfg = Config::default();

    let mut md = String::new();
    writeln!(md, "# After any fault, the next goal works\n").unwrap();
    writeln!(
        md,
        "Simulated time, no ROS (core/examples/faults.rs): the ideal plant (bar 0.12 m, grasp k0 0.17 N m/rad, c3 3) read through the sensor_white model, `Config::default()`, tare in free space, then goal 1 (regulation with approach, {GOAL1} s). Each fault is injected into the samples the engine gets (the plant is unaffected), over every sample of its window (or once, \"instant\"), {BEFORE_AT} s after goal 1 starts (\"before contact\", in its approach) or {CONTACT_AT} s into its regulation (\"in contact\"); the idle cases leave the engine idle in contact after goal 1 (the drifting arm moves {} mm/s along t and {} mm/s down whenever the engine's twist is zero). Gaps: the engine sees nothing; the robot keeps the last twist unless the stale fault is raised (as the node's timer would, at timeouts.wrench), which gives the idle output's zero twist. After the fault clears, {WAIT} s of good samples (and goal 1's end, if it still runs), then the recovery goal in the same engine: regulation with approach, {RECOVERY} s, targets x_d 0.2±0.05 m, theta_d 0.3±0.05 rad, f_d -1.25±0.2 N. Pass: it succeeds in contact with the estimate within {} mm on x_c and {} rad on theta_c of the plant's truth at its end, and every output of the run was finite and within safety.max_linear_speed {} m/s and max_angular_speed {} rad/s. Converged: from the fault's clearing (the end of its window) to the engine's lifecycle first at `Converged`.\n",
        1e3 * DRIFT.0,
        1e3 * DRIFT.1,
        1e3 * TOL.0,
        TOL.1,
        cfg.safety.max_linear_speed,
        cfg.safety.max_angular_speed,
    )
    .unwrap();
    let seed_list: Vec<String> = (0..seeds).map(|s| s.to_string()).collect();
    writeln!(
        md,
        "Seeds: {} (the plant's noise; targets seeded 1000 + seed).\n",
        seed_list.join(", ")
    )
    .unwrap();
    table(&specs, &rs, &mut md);
    let passed = rs.iter().filter(|r| r.pass(&cfg)).count();
    let recovered = rs.iter().filter(|r| r.recovered).count();
    writeln!(
        md,
        "\n{} cases: {recovered} recovery goals succeeded, {passed} within {} mm / {} rad with the twist bound held; {wall:.1} s wall time on {jobs} threads.",
        rs.len(),
        1e3 * TOL.0,
        TOL.1,
    )
    .unwrap();
    print!("{md}");
    if let Some(f) = out_file {
        std::fs::write(&f, &md).unwrap_or_else(|e| panic!("{f}: {e}"));
        eprintln!("wrote {f}");
    }
    eprintln!("done in {wall:.1} s");
}

/// The claim on a fast subset (`cargo test --example faults`).
#[cfg(test)]
mod tests {
    use super::*;

    fn check(fault: Fault, duration: f64, phase: Phase) {
        let r = run(&Spec {
            fault,
            duration,
            phase,
            seed: 0,
        });
        let cfg = Config::default();
        assert!(
            r.twist_ok(&cfg),
            "{}: twist bound: |v| {} |w| {} finite {}",
            fault.name(),
            r.max_lin,
            r.max_ang,
            r.finite
        );
        assert!(
            r.recovered,
            "{}: recovery {} (goal 1 {})",
            fault.name(),
            r.recovery,
            r.goal1
        );
        assert!(
            r.est_err[0].abs() < TOL.0 && r.est_err[1].abs() < TOL.1,
            "{}: estimate error {:?} (recovery {})",
            fault.name(),
            r.est_err,
            r.recovery
        );
    }

    #[test]
    fn nan_in_the_wrench_in_contact() {
        check(Fault::WrenchNan, 1.0, Phase::InContact);
    }

    #[test]
    fn huge_ee_pose_in_contact() {
        check(Fault::EeHuge, 1.0, Phase::InContact);
    }

    #[test]
    fn ee_pose_jump_in_plane_in_contact() {
        check(Fault::EeJumpTangent, 1.0, Phase::InContact);
    }

    #[test]
    fn stamps_an_hour_ahead_in_contact() {
        check(Fault::StampAhead, 1.0, Phase::InContact);
    }

    #[test]
    fn idle_with_the_arm_drifting() {
        check(Fault::IdleDrift, 20.0, Phase::Idle);
    }
}
