//! One case in progress: the plant, the engine, the schedule (free space,
//! the tare, goal 1 with the fault, the wait, the recovery goal) and what
//! the case gave.

use crate::common::sensor::{Clock, Profile};
use crate::common::{self, Plant, Rng};
use crate::fault::{Fault, absurd, corrupt};
use crate::{
    BEFORE_AT, CONTACT_AT, CaseOut, DRIFT, FREE, GOAL1, Phase, RECOVERY, SLACK, Spec, WAIT,
};
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::lifecycle::Lifecycle;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::{AbortReason, FaultKind, GoalOutcome, Input};
use compliant_pivot_core::types::Twist;
use nalgebra::{Isometry3, Vector3};
use std::ops::ControlFlow;

/// The short reason of an outcome.
fn short(o: &GoalOutcome) -> String {
    use crate::names::variants as head;
    match o {
        GoalOutcome::Succeeded { .. } => "succeeded".into(),
        GoalOutcome::Aborted(AbortReason::Fault(k)) => {
            format!("aborted: {}", head(format!("{k:?}")))
        }
        GoalOutcome::Aborted(r) => format!("aborted: {}", head(format!("{r:?}"))),
    }
}

fn targets(seed: u64) -> (f64, f64, f64) {
    // As examples/simulate.rs and robustness/ draw them.
    let mut rng = Rng::new(1000 + seed);
    (
        rng.range(0.15, 0.25),
        rng.range(0.25, 0.35),
        rng.range(-1.45, -1.05),
    )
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
        // As robustness/: grasp at (0.25, 0.10), hand at 0.75 rad, the tip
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
pub(crate) fn run(spec: &Spec) -> CaseOut {
    Case::new(spec).run()
}

/// Run every spec on `jobs` threads; the results in the specs' order.
pub(crate) fn run_all(specs: &[Spec], jobs: usize, verbose: bool) -> Vec<CaseOut> {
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
