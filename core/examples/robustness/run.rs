//! One run: the plant, the engine, the tare and the goal, and what the run
//! gave against the plant's truth.

use crate::common::sensor::Clock;
use crate::common::{self, Plant, Rng, Truth};
use crate::{
    BASE, CHI2_3, CONVERGED, FLAGS, FREE, Fault, RETARE_AFTER, RMS_WINDOW, RunOut, SLACK, Spec,
};
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::modes::{Goal, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::{Output, Report};
use compliant_pivot_core::status::{AbortReason, FaultKind, GoalOutcome};
use compliant_pivot_core::types::Twist;
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};

/// The short reason of an abort, for counting.
fn reason(o: &GoalOutcome) -> (String, bool) {
    use crate::names::variants as head;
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
    /// A second tare to come: at this time (infinite: once the first ends).
    retare: Option<f64>,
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
            retare: spec.retare.then_some(f64::INFINITY),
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
            None if self.tare_asked && !self.engine.taring() => match self.retare {
                Some(at) if at.is_infinite() => {
                    self.retare = Some(t + RETARE_AFTER);
                    Next::Go
                }
                Some(at) if t >= at => {
                    self.retare = None;
                    self.tare()
                }
                Some(_) => Next::Go,
                None => self.start_goal(t),
            },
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
pub(crate) fn run(spec: &Spec) -> RunOut {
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
pub(crate) fn run_all(specs: &[Spec], jobs: usize, verbose: bool) -> Vec<RunOut> {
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
