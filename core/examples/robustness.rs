//! Robustness of the default estimator to real sensors, in simulated time
//! (no ROS): the ideal plant of `tests/common` (rigid bar, stiffening
//! spring) read through the sensor models of `tests/common/sensor.rs`, the
//! library's `Engine` with the untouched `Config::default()` (only a
//! profile's sensor mount told to it), as `examples/simulate.rs` drives it.
//!
//! Each run: free space, `tare()` and its samples, then a goal with
//! `approach: true` of `--duration` s at the targets `simulate.rs` draws
//! (x_d 0.2±0.05, theta_d 0.3±0.05, f_d -1.25±0.2). The robot latches the
//! commanded twist at its 1 kHz physics ticks; the engine is stepped only
//! when a wrench sample (with the pose) is due at the sensor's rate.
//!
//! Then faults, on the sensor_white profile (`--fault-profile`), with a
//! control (the same profile and seeds, no fault): a sensor rolled 90 degrees
//! about its x axis and not told; the mount translation told 5 cm wrong
//! (config's sensor.translation +0.05 m along x); an untared force bias of
//! 0.5 N along the sensor's z (across the tool axis, in the plane of
//! motion: a tangential force, docs/design.md §4 "Health") added after the
//! tare. Detection: the goal aborted with a health reason (an estimator
//! health fault or the first-contact check).
//!
//! cargo run --release -p compliant_pivot_core --example robustness -- --help

#[path = "../tests/common/mod.rs"]
mod common;

use clap::Parser;
use common::sensor::{Clock, Profile, profiles};
use common::{Plant, Rng, Truth};
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::health::Flags;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::{Output, Report};
use compliant_pivot_core::status::{AbortReason, FaultKind, GoalOutcome};
use compliant_pivot_core::types::Twist;
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Instant;

/// Two-sided 95 % chi-square quantiles for 3 degrees of freedom.
const CHI2_3: (f64, f64) = (0.2158, 9.348);
/// The window of the RMS errors, before the goal's end [s].
const RMS_WINDOW: f64 = 20.0;
/// Converged: |x_c err| and |theta_c err| under these from then on.
const CONVERGED: (f64, f64) = (1e-3, 0.01);
/// Free space before the tare [s].
const FREE: f64 = 0.1;
/// After the goal's duration, how much longer the approach may take [s].
const SLACK: f64 = 40.0;
/// The tasks of every profile and fault.
const TASKS: [GoalKind; 2] = [GoalKind::Regulate, GoalKind::Pivot];
/// The health flags in bit order, with short names for the table.
const FLAGS: [(u8, &str); 7] = [
    (Flags::NIS, "NIS"),
    (Flags::THETA_PINNED, "θ pin"),
    (Flags::KS_PINNED, "Ks pin"),
    (Flags::FORCE, "force"),
    (Flags::HEIGHT, "height"),
    (Flags::SKIPPING, "skip"),
    (Flags::TANGENTIAL, "tang."),
];

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Fault {
    /// None: the control, the same profile and seeds without a fault.
    Control,
    /// The sensor rolled 90 degrees about its x axis, not told.
    Roll90,
    /// `sensor.translation` told 0.05 m off along x.
    MountOff,
    /// 0.5 N along the sensor's z after the tare.
    Bias,
}

impl Fault {
    fn name(self) -> &'static str {
        match self {
            Fault::Control => "none (control)",
            Fault::Roll90 => "sensor rolled 90° about x, not told",
            Fault::MountOff => "sensor.translation told 5 cm off (x)",
            Fault::Bias => "untared 0.5 N bias along sensor z (across the tool axis)",
        }
    }
}

/// One run to do.
/// The configuration every run starts from: the defaults, or `--params`
/// applied to them (a plain nested map of our parameters).
static BASE: std::sync::OnceLock<Config> = std::sync::OnceLock::new();

#[derive(Clone)]
struct Spec {
    profile: &'static str,
    p: Profile,
    kind: GoalKind,
    seed: u64,
    fault: Option<Fault>,
    duration: f64,
}

/// What one run gave.
#[derive(Default, Clone)]
struct RunOut {
    completed: bool,
    /// The abort's short reason, if it did not complete.
    abort: Option<String>,
    /// Aborted by a health check (estimator health or first contact).
    health_abort: bool,
    /// From the goal's start: the end, the first true contact [s].
    ended_after: Option<f64>,
    contact_after: Option<f64>,
    /// The estimate's error against the truth `[x_c, theta_c, f_c]` at the
    /// end, and its RMS over the last 20 s (of the contact phase).
    final_err: [f64; 3],
    rms_err: [f64; 3],
    /// Truth against target at the end.
    task_err: [f64; 3],
    /// From the start of regulation/pivoting, if it converged and stayed.
    converge: Option<f64>,
    /// Samples of the contact phase, and of those with the NEES in its band.
    samples: usize,
    nees_in: usize,
    flags: [usize; 7],
    /// How long regulation/pivoting lasted [s].
    contact_phase: f64,
    had_contact_phase: bool,
    message: String,
}

/// The short reason of an abort, for counting.
fn reason(o: &GoalOutcome) -> (String, bool) {
    /// The variants' names of a Debug string: "Workspace(Height(0.01))" is "Workspace/Height".
    fn head(s: String) -> String {
        let s: String = s
            .chars()
            .take_while(|c| c.is_alphabetic() || *c == '(' || *c == '_')
            .collect();
        s.trim_end_matches('(').replace('(', "/")
    }
    match o {
        GoalOutcome::Succeeded { .. } => ("succeeded".into(), false),
        GoalOutcome::Aborted(AbortReason::Fault(FaultKind::Estimator(p))) => {
            (format!("health {}", head(format!("{p:?}"))), true)
        }
        GoalOutcome::Aborted(AbortReason::Geometry(g)) => {
            (format!("first contact {}", head(format!("{g:?}"))), true)
        }
        GoalOutcome::Aborted(AbortReason::Force(p)) => {
            (format!("force {}", head(format!("{p:?}"))), true)
        }
        GoalOutcome::Aborted(AbortReason::Fault(k)) => (head(format!("{k:?}")), false),
        GoalOutcome::Aborted(r) => (head(format!("{r:?}")), false),
    }
}

fn targets(seed: u64) -> (f64, f64, f64) {
    // As examples/simulate.rs draws them.
    let mut rng = Rng::new(1000 + seed);
    (
        rng.range(0.15, 0.25),
        rng.range(0.25, 0.35),
        rng.range(-1.45, -1.05),
    )
}

/// The configuration of `spec`'s run, and its plant, with its fault (the
/// plant's part of it) in place.
fn configure(spec: &Spec, plant: &mut Plant) -> Config {
    let mut cfg = BASE.get().cloned().unwrap_or_default();
    spec.p.apply(&mut cfg, plant, spec.seed);
    match spec.fault {
        Some(Fault::Roll90) => {
            plant.sensor_in_ee = Isometry3::from_parts(
                plant.sensor_in_ee.translation,
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            );
        }
        Some(Fault::MountOff) => {
            let mut t: Vec<f64> = cfg.sensor.translation.iter().copied().collect();
            t[0] += 0.05;
            cfg.set("sensor.translation", &ParamValue::DoubleArray(t))
                .expect("sensor.translation");
        }
        _ => {}
    }
    cfg
}

/// After a sample: go on, the goal is over, or the run was refused (its
/// `RunOut` as it stands).
enum Next {
    Go,
    Finish,
    Refused,
}

/// One run in progress: the plant, the engine, its phase and what it gave.
struct Run<'a> {
    spec: &'a Spec,
    targets: (f64, f64, f64),
    plant: Plant,
    engine: Engine,
    /// Added to the force after the tare.
    bias: Vector3<f64>,
    out: RunOut,
    // Phases: free space, taring, the goal.
    tare_asked: bool,
    tared: bool,
    goal_start: Option<f64>,
    contact_start: Option<f64>,
    /// The contact phase's (t, errors), for the RMS window.
    errs: Vec<(f64, [f64; 3])>,
    last_out: Option<f64>,
    last_violates: bool,
    ended: Option<(f64, GoalOutcome)>,
}

impl Run<'_> {
    fn new(spec: &Spec) -> Run<'_> {
        let targets = targets(spec.seed);
        // The mock PR2's default start (simulate.rs): grasp at (0.25, 0.10),
        // hand at 0.75 rad, the tip 2 cm above the surface; stiffening grasp.
        let mut plant = Plant::new(Isometry3::identity(), 0.25, 0.10, 0.75);
        plant.k0 = 0.17;
        plant.c3 = 3.0;
        plant.rng = Rng::new(spec.seed);
        let cfg = configure(spec, &mut plant);
        let bias = match spec.fault {
            Some(Fault::Bias) => Vector3::new(0.0, 0.0, 0.5),
            _ => Vector3::zeros(),
        };
        Run {
            spec,
            targets,
            plant,
            engine: Engine::new(cfg),
            bias,
            out: RunOut::default(),
            tare_asked: false,
            tared: false,
            goal_start: None,
            contact_start: None,
            errs: Vec::new(),
            last_out: None,
            last_violates: true,
            ended: None,
        }
    }

    /// The engine stepped on the sample at `t`, then the phase's step; the
    /// engine's twist.
    fn sample(&mut self, t: f64) -> (Twist, Next) {
        let mut s: Sample = self.plant.sample(t);
        if self.tared {
            s.wrench.force += self.bias;
        }
        let o = self.engine.step(&s);
        let next = match self.goal_start {
            None if !self.tare_asked && t >= FREE => self.tare(),
            None if self.tare_asked && !self.engine.taring() => self.start_goal(t),
            None => Next::Go,
            Some(g0) => self.observe(t, g0, &o),
        };
        (o.twist, next)
    }

    fn tare(&mut self) -> Next {
        if let Err(e) = self.engine.tare() {
            self.out.message = format!("tare refused: {e}");
            self.out.abort = Some("tare refused".into());
            return Next::Refused;
        }
        self.tare_asked = true;
        Next::Go
    }

    fn start_goal(&mut self, t: f64) -> Next {
        self.tared = true;
        let (x_d, theta_d, f_d) = self.targets;
        let goal = Goal {
            kind: self.spec.kind,
            approach: true,
            x_d,
            theta_d,
            f_d,
            duration: self.spec.duration,
        };
        if let Err(e) = self.engine.start_goal(goal) {
            self.out.message = format!("goal refused: {e}");
            self.out.abort = Some("goal refused".into());
            return Next::Refused;
        }
        self.goal_start = Some(t);
        Next::Go
    }

    /// The goal's sample `o` at `t`, the goal started at `g0`.
    fn observe(&mut self, t: f64, g0: f64, o: &Output) -> Next {
        let tr = self.plant.truth();
        if self.out.contact_after.is_none() && tr.in_contact {
            self.out.contact_after = Some(t - g0);
        }
        if let Some((_, outcome)) = o.events.ended {
            self.ended = Some((t, outcome));
        } else if matches!(self.engine.mode(), Mode::Regulate | Mode::Pivot) {
            self.contact_sample(t, &o.report, &tr);
        }
        if self.ended.is_some() || t - g0 > self.spec.duration + SLACK {
            Next::Finish
        } else {
            Next::Go
        }
    }

    /// A sample of the contact phase: the estimate of `r` against the truth
    /// `tr`, its convergence, NEES and health flags.
    fn contact_sample(&mut self, t: f64, r: &Report, tr: &Truth) {
        let out = &mut self.out;
        let c0 = *self.contact_start.get_or_insert(t);
        out.contact_phase = t - c0;
        let e = [r.x_c - tr.x_c, r.theta_c - tr.theta_c, r.f_c - tr.f_c];
        self.errs.push((t, e));
        let violates = e[0].abs() >= CONVERGED.0 || e[1].abs() >= CONVERGED.1;
        if violates {
            self.last_out = Some(t - c0);
        }
        self.last_violates = violates;
        let p = Matrix3::from_fn(|i, j| r.covariance[4 * i + j]);
        let ev3 = Vector3::from(e);
        let nees = p.try_inverse().map(|pi| (ev3.transpose() * pi * ev3)[0]);
        out.samples += 1;
        out.nees_in += usize::from(nees.is_some_and(|v| (CHI2_3.0..=CHI2_3.1).contains(&v)));
        for (k, (bit, _)) in FLAGS.iter().enumerate() {
            out.flags[k] += usize::from(r.health.contains(*bit));
        }
    }

    /// The run's figures at its end, `t_end`.
    fn finish(self, t_end: f64) -> RunOut {
        let mut out = self.out;
        let (x_d, theta_d, f_d) = self.targets;
        let g0 = self.goal_start.unwrap();
        let tr = self.plant.truth();
        let r = self.engine.report();
        out.had_contact_phase = self.contact_start.is_some();
        out.final_err = match self.errs.last() {
            Some((_, e)) => *e,
            None => [r.x_c - tr.x_c, r.theta_c - tr.theta_c, r.f_c - tr.f_c],
        };
        out.rms_err = rms(&self.errs, t_end);
        out.task_err = [tr.x_c - x_d, tr.theta_c - theta_d, tr.f_c - f_d];
        out.converge = match (self.contact_start, self.last_violates) {
            (Some(_), false) => Some(self.last_out.unwrap_or(0.0)),
            _ => None,
        };
        out.ended_after = Some(t_end - g0);
        record_end(&mut out, self.ended.map(|(_, o)| o), tr.in_contact);
        out
    }
}

/// The RMS of the errors `errs` over the last `RMS_WINDOW` before `t_end`.
fn rms(errs: &[(f64, [f64; 3])], t_end: f64) -> [f64; 3] {
    let window: Vec<&[f64; 3]> = errs
        .iter()
        .filter(|(t, _)| *t >= t_end - RMS_WINDOW)
        .map(|(_, e)| e)
        .collect();
    let n = window.len().max(1) as f64;
    std::array::from_fn(|i| (window.iter().map(|e| e[i] * e[i]).sum::<f64>() / n).sqrt())
}

/// How the goal ended (`None`: it did not), ending `in_contact` or not.
fn record_end(out: &mut RunOut, ended: Option<GoalOutcome>, in_contact: bool) {
    match ended {
        Some(o) => {
            out.message = o.to_string();
            out.completed = o.success() && in_contact;
            if !out.completed {
                let (why, health) = reason(&o);
                out.abort = Some(if o.success() {
                    "succeeded out of contact".into()
                } else {
                    why
                });
                out.health_abort = health;
            }
        }
        None => {
            out.message = "did not end".into();
            out.abort = Some("did not end".into());
        }
    }
}

/// One run of `spec`: free space, the tare, the goal, with the robot
/// latching the engine's twist at its physics ticks.
fn run(spec: &Spec) -> RunOut {
    let mut run = Run::new(spec);
    let mut clock = Clock::new(spec.p.noise.rate);
    let (mut cmd, mut held) = (Twist::default(), Twist::default());
    loop {
        let ev = clock.advance();
        run.plant.apply(&held, ev.dt);
        if let Some(t) = ev.sample {
            let (twist, next) = run.sample(t);
            cmd = twist;
            match next {
                Next::Go => {}
                Next::Finish => break,
                Next::Refused => return run.out,
            }
        }
        if ev.tick {
            held = cmd;
        }
    }
    run.finish(clock.now())
}

/// Run every spec on `jobs` threads; the results in the specs' order.
fn run_all(specs: &[Spec], jobs: usize, verbose: bool) -> Vec<RunOut> {
    let n = specs.len();
    common::par_map(specs, jobs, run, |k, secs, spec, r: &RunOut| {
        if verbose || !r.completed || k.is_multiple_of(10) || k == n {
            let fault = spec
                .fault
                .map_or(String::new(), |f| format!(" ({})", f.name()));
            eprintln!(
                "[{k}/{n}] {secs:.0} s: {} {:?}{fault} seed {}: {}",
                spec.profile, spec.kind, spec.seed, r.message
            );
        }
    })
}

fn task_name(k: GoalKind) -> &'static str {
    match k {
        GoalKind::Regulate => "regulation",
        GoalKind::Pivot => "pivoting",
        GoalKind::Calibrate => "calibration",
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn counts(rs: &[&RunOut]) -> String {
    let mut c: BTreeMap<&str, usize> = BTreeMap::new();
    for r in rs {
        if let Some(a) = &r.abort {
            *c.entry(a.as_str()).or_default() += 1;
        }
    }
    if c.is_empty() {
        return "—".into();
    }
    c.iter()
        .map(|(k, n)| format!("{k} ×{n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The runs grouped by `key` (`None`: in no group), the groups in the order
/// of their first runs.
fn groups<'a, K: PartialEq + Copy>(
    specs: &[Spec],
    rs: &'a [RunOut],
    key: impl Fn(&Spec) -> Option<K>,
) -> Vec<(K, Vec<&'a RunOut>)> {
    let mut keys: Vec<K> = Vec::new();
    for s in specs {
        if let Some(k) = key(s)
            && !keys.contains(&k)
        {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|k| {
            let group = specs
                .iter()
                .zip(rs)
                .filter(|(s, _)| key(s) == Some(k))
                .map(|(_, r)| r)
                .collect();
            (k, group)
        })
        .collect()
}

fn main_table(specs: &[Spec], rs: &[RunOut], md: &mut String) {
    writeln!(
        md,
        "| profile | task | completed | false aborts (reasons) | x_c err final / RMS [mm] | θ_c err final / RMS [rad] | f_c err final / RMS [N] | task err x_c / θ_c / f_c | contact phase [s] | converge [s] (runs) | NEES in 95 % band | {} |",
        FLAGS.map(|(_, n)| n).join(" | ")
    )
    .unwrap();
    writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|{}",
        "---|".repeat(FLAGS.len())
    )
    .unwrap();
    for ((profile, kind), group) in groups(specs, rs, |s| Some((s.profile, s.kind))) {
        main_row(profile, kind, &group, md);
    }
}

/// The row of a profile and task, over its runs `group`.
fn main_row(profile: &str, kind: GoalKind, group: &[&RunOut], md: &mut String) {
    let n = group.len();
    let done = group.iter().filter(|r| r.completed).count();
    let est: Vec<&&RunOut> = group.iter().filter(|r| r.had_contact_phase).collect();
    let m = |f: &dyn Fn(&RunOut) -> f64| mean(est.iter().map(|r| f(r)));
    let conv: Vec<f64> = group.iter().filter_map(|r| r.converge).collect();
    let samples: usize = group.iter().map(|r| r.samples).sum();
    let frac = |x: usize| {
        if samples == 0 {
            "—".to_string()
        } else {
            format!("{:.2}", x as f64 / samples as f64)
        }
    };
    let flags: Vec<String> = (0..FLAGS.len())
        .map(|k| frac(group.iter().map(|r| r.flags[k]).sum()))
        .collect();
    writeln!(
        md,
        "| {profile} | {} | {done}/{n} | {} ({}) | {:.2} / {:.2} | {:.4} / {:.4} | {:.3} / {:.3} | {:.2} mm / {:.4} / {:.3} | {:.1} | {} ({}/{n}) | {} | {} |",
        task_name(kind),
        n - done,
        counts(group),
        1e3 * m(&|r| r.final_err[0].abs()),
        1e3 * m(&|r| r.rms_err[0]),
        m(&|r| r.final_err[1].abs()),
        m(&|r| r.rms_err[1]),
        m(&|r| r.final_err[2].abs()),
        m(&|r| r.rms_err[2]),
        1e3 * mean(group.iter().map(|r| r.task_err[0].abs())),
        mean(group.iter().map(|r| r.task_err[1].abs())),
        mean(group.iter().map(|r| r.task_err[2].abs())),
        mean(group.iter().map(|r| r.contact_phase)),
        if conv.is_empty() {
            "—".to_string()
        } else {
            format!("{:.1}", mean(conv.iter().copied()))
        },
        conv.len(),
        frac(group.iter().map(|r| r.nees_in).sum()),
        flags.join(" | "),
    )
    .unwrap();
}

fn fault_table(specs: &[Spec], rs: &[RunOut], md: &mut String) {
    writeln!(
        md,
        "| fault | task | detected (health abort) | other aborts | completed | detect after goal start [s] mean / max | detect after first contact [s] mean / max | completed runs' task err x_c [mm] / θ_c [rad] mean / max | outcomes |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|---|---|").unwrap();
    for ((fault, kind), group) in groups(specs, rs, |s| s.fault.map(|f| (f, s.kind))) {
        fault_row(fault, kind, &group, md);
    }
}

/// The row of a fault and task, over its runs `group`.
fn fault_row(fault: Fault, kind: GoalKind, group: &[&RunOut], md: &mut String) {
    let n = group.len();
    let det: Vec<&&RunOut> = group.iter().filter(|r| r.health_abort).collect();
    let done = group.iter().filter(|r| r.completed).count();
    let other = n - det.len() - done;
    let after_start: Vec<f64> = det.iter().filter_map(|r| r.ended_after).collect();
    let after_contact: Vec<f64> = det
        .iter()
        .filter_map(|r| Some(r.ended_after? - r.contact_after?))
        .collect();
    let ok: Vec<&&RunOut> = group.iter().filter(|r| r.completed).collect();
    writeln!(
        md,
        "| {} | {} | {}/{n} ({:.0} %) | {other} | {done} | {} | {} | {} | {} |",
        fault.name(),
        task_name(kind),
        det.len(),
        100.0 * det.len() as f64 / n.max(1) as f64,
        mean_max(&after_start),
        mean_max(&after_contact),
        harm(&ok),
        counts(group),
    )
    .unwrap();
}

/// "mean / max" of `v`, or a dash.
fn mean_max(v: &[f64]) -> String {
    if v.is_empty() {
        "—".to_string()
    } else {
        format!(
            "{:.2} / {:.2}",
            mean(v.iter().copied()),
            v.iter().copied().fold(f64::MIN, f64::max)
        )
    }
}

/// The task errors of the completed runs `ok`: mean / max of |x_c| and |θ_c|.
fn harm(ok: &[&&RunOut]) -> String {
    if ok.is_empty() {
        return "—".to_string();
    }
    let x: Vec<f64> = ok.iter().map(|r| 1e3 * r.task_err[0].abs()).collect();
    let th: Vec<f64> = ok.iter().map(|r| r.task_err[1].abs()).collect();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    format!(
        "{:.2} / {:.2} mm, {:.4} / {:.4} rad",
        mean(x.iter().copied()),
        max(&x),
        mean(th.iter().copied()),
        max(&th)
    )
}

/// Robustness of the default estimator to real sensors, in simulated time
/// (no ROS); the table of docs/robustness.md (scripts/robustness_table.sh).
#[derive(Parser)]
struct Args {
    /// Seeds per profile and task.
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    /// Seeds per fault and task.
    #[arg(long, default_value_t = 20)]
    fault_seeds: u64,
    /// Each goal's duration [s].
    #[arg(long, default_value_t = 30.0)]
    duration: f64,
    /// Only these profiles (comma-separated).
    #[arg(long, value_delimiter = ',')]
    profiles: Option<Vec<String>>,
    /// Only the faults.
    #[arg(long)]
    faults_only: bool,
    /// No faults.
    #[arg(long)]
    no_faults: bool,
    /// The profile the faults run on.
    #[arg(long, default_value = "sensor_white")]
    fault_profile: String,
    /// Threads (default: the cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Also write the table here.
    #[arg(long)]
    out: Option<String>,
    /// A YAML file over the defaults: a plain nested map of our parameters
    /// (`estimator: {nis_gate: 9.0}`), without ROS 2 node sections.
    #[arg(long, value_name = "FILE")]
    params: Option<std::path::PathBuf>,
    /// Print every run.
    #[arg(long)]
    verbose: bool,
}

fn main() {
    let a = Args::parse();
    let (seeds, fault_seeds, duration) = (a.seeds, a.fault_seeds, a.duration);
    let (faults, main_runs) = (!a.no_faults, !a.faults_only);
    let only = a.profiles;
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let (out_file, fault_profile, verbose) = (a.out, a.fault_profile, a.verbose);
    if let Some(path) = &a.params {
        let mut cfg = Config::default();
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string());
        if let Err(e) = text.and_then(|t| cfg.set_yaml(&t).map_err(|e| e.to_string())) {
            eprintln!("--params {}: {e}", path.display());
            std::process::exit(2);
        }
        BASE.set(cfg).expect("one --params");
    }
    let all = profiles();
    let chosen = chosen_profiles(&all, only.as_ref());
    let mut specs = if main_runs {
        main_specs(&chosen, seeds, duration)
    } else {
        Vec::new()
    };
    let main_count = specs.len();
    if faults {
        specs.extend(fault_specs(&all, &fault_profile, fault_seeds, duration));
    }
    eprintln!("{} runs on {jobs} threads", specs.len());
    let t0 = Instant::now();
    let rs = run_all(&specs, jobs, verbose);
    let wall = t0.elapsed().as_secs_f64();

    let mut md = String::new();
    preamble(&mut md, &chosen, seeds, duration);
    let (main_rs, fault_rs) = rs.split_at(main_count);
    if main_count > 0 {
        main_table(&specs[..main_count], main_rs, &mut md);
        writeln!(md).unwrap();
    }
    if specs.len() > main_count {
        faults_section(&mut md, &fault_profile, fault_seeds);
        fault_table(&specs[main_count..], fault_rs, &mut md);
        writeln!(md).unwrap();
    }
    writeln!(
        md,
        "{} runs, {wall:.1} s wall time on {jobs} threads.",
        specs.len()
    )
    .unwrap();
    print!("{md}");
    if let Some(f) = out_file {
        std::fs::write(&f, &md).unwrap_or_else(|e| panic!("{f}: {e}"));
        eprintln!("wrote {f}");
    }
    eprintln!("done in {wall:.1} s");
}

/// The profiles of `--profiles` (`None`: all), in `all`'s order; an unknown
/// name panics.
fn chosen_profiles(
    all: &[(&'static str, Profile)],
    only: Option<&Vec<String>>,
) -> Vec<(&'static str, Profile)> {
    if let Some(names) = only {
        for n in names {
            assert!(
                all.iter().any(|(p, _)| p == n),
                "unknown profile {n}; known: {}",
                all.iter().map(|(p, _)| *p).collect::<Vec<_>>().join(", ")
            );
        }
    }
    all.iter()
        .filter(|(n, _)| only.is_none_or(|o| o.iter().any(|x| x == n)))
        .cloned()
        .collect()
}

/// The main table's runs: every chosen profile, task and seed.
fn main_specs(chosen: &[(&'static str, Profile)], seeds: u64, duration: f64) -> Vec<Spec> {
    let mut specs = Vec::new();
    for (name, p) in chosen {
        for kind in TASKS {
            for seed in 0..seeds {
                specs.push(Spec {
                    profile: name,
                    p: p.clone(),
                    kind,
                    seed,
                    fault: None,
                    duration,
                });
            }
        }
    }
    specs
}

/// The faults' runs, on the profile `fault_profile`: every fault (and the
/// control), task and seed.
fn fault_specs(
    all: &[(&'static str, Profile)],
    fault_profile: &str,
    fault_seeds: u64,
    duration: f64,
) -> Vec<Spec> {
    let (name, base) = all
        .iter()
        .find(|(n, _)| *n == fault_profile)
        .cloned()
        .unwrap_or_else(|| panic!("unknown profile {fault_profile}"));
    let mut specs = Vec::new();
    for fault in [Fault::Control, Fault::Roll90, Fault::MountOff, Fault::Bias] {
        for kind in TASKS {
            for seed in 0..fault_seeds {
                specs.push(Spec {
                    profile: name,
                    p: base.clone(),
                    kind,
                    seed,
                    fault: Some(fault),
                    duration,
                });
            }
        }
    }
    specs
}

/// The faults' heading.
fn faults_section(md: &mut String, fault_profile: &str, fault_seeds: u64) {
    writeln!(
        md,
        "## Faults ({fault_profile} profile, {fault_seeds} seeds per fault and task; the control row: no fault)\n"
    )
    .unwrap();
}

/// The report's title, what the runs are, and the profiles' sensor models.
fn preamble(md: &mut String, chosen: &[(&'static str, Profile)], seeds: u64, duration: f64) {
    writeln!(
        md,
        "# Robustness of the default estimator to sensor models\n"
    )
    .unwrap();
    writeln!(
        md,
        "Simulated time, no ROS: the ideal plant (bar 0.12 m, grasp k0 0.17 N m/rad, c3 3) read through each sensor model, `Config::default()` (a profile's sensor mount told to it), tare in free space, then a goal with approach of {duration} s; targets x_d 0.2±0.05 m, theta_d 0.3±0.05 rad, f_d -1.25±0.2 N; {seeds} seeds per profile and task. Errors: the estimate against the plant's truth over the contact phase (regulation/pivoting), mean over runs of |final| and of the RMS over the last {RMS_WINDOW} s; task error: the truth against the target at the end. Converge: from the start of regulation/pivoting, the first time after which |x_c err| < 1 mm and |theta_c err| < 0.01 rad stay (runs that converged). NEES of [x_c, theta_c, f_c] with the 3x3 block of P, in [{}, {}]; flags: fraction of the contact phase's samples with each health flag set.\n",
        CHI2_3.0, CHI2_3.1
    )
    .unwrap();
    writeln!(md, "| profile | sensor model |\n|---|---|").unwrap();
    for (name, p) in chosen {
        writeln!(md, "| {name} | {} |", p.describe()).unwrap();
    }
    writeln!(md).unwrap();
}

/// The table's claims as tests, one seed each (`cargo test --example
/// robustness`): with the untouched defaults every sensor model completes
/// its goal, and the faults the checks must catch end the goal.
#[cfg(test)]
mod tests {
    use super::*;

    fn spec(profile: &'static str, p: Profile, kind: GoalKind, fault: Option<Fault>) -> Spec {
        Spec {
            profile,
            p,
            kind,
            seed: 3,
            fault,
            duration: 15.0,
        }
    }

    #[test]
    fn every_sensor_model_completes_its_goal_with_the_defaults() {
        for (name, p) in profiles() {
            for kind in [GoalKind::Regulate, GoalKind::Pivot] {
                let r = run(&spec(name, p.clone(), kind, None));
                assert!(r.completed, "{name} {kind:?}: {:?} {}", r.abort, r.message);
                let (x_tol, th_tol) = (0.005, 0.012);
                assert!(
                    r.final_err[0].abs() < x_tol,
                    "{name} {kind:?}: x_c {:?}",
                    r.final_err
                );
                assert!(
                    r.final_err[1].abs() < th_tol,
                    "{name} {kind:?}: theta_c {:?}",
                    r.final_err
                );
            }
        }
    }

    #[test]
    fn an_untold_roll_and_a_bias_across_the_tool_end_the_goal() {
        let p = common::sensor::profile("sensor_white").expect("the default profile");
        let r = run(&spec(
            "sensor_white",
            p.clone(),
            GoalKind::Regulate,
            Some(Fault::Roll90),
        ));
        assert!(!r.completed, "roll: {}", r.message);
        let r = run(&spec("sensor_white", p, GoalKind::Pivot, Some(Fault::Bias)));
        assert!(r.health_abort, "bias: {:?} {}", r.abort, r.message);
    }
}
