//! The paper's four experiments on the library alone (no ROS): the ideal
//! plant of `tests/common` (rigid bar, stiffening spring, PR2 sensor noise)
//! driven by the engine at 1 kHz. A quick way to compare estimator settings,
//! with the covariance's consistency against the plant's truth (NEES of
//! `[x_c, theta_c, f_c]` with the diagonal of `P`, 1-sigma coverage, NIS of the
//! applied updates, after the first 5 s of the goal, as `scripts/consistency.py`
//! on the mock's runs); the real demo (`scripts/demo.sh`) runs the node against the mock PR2 through DDS.
//!
//! cargo run --release --example simulate -- [--runs N] [--duration S] [--verbose] [--k0 K] [--c3 C] [--force-scale F] [-p key:=value ...]

#[path = "../tests/common/mod.rs"]
mod common;

use common::{Plant, Rng, Truth};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::report::Report;
use compliant_pivot_core::status::UpdateStatus;
use nalgebra::Isometry3;

const DT: f64 = 0.001;
/// After the approach, the first seconds left out of the consistency figures.
const SETTLE: f64 = 5.0;
/// Two-sided 95 % chi-square quantiles for 3 and 4 degrees of freedom.
const CHI2_3: (f64, f64) = (0.2158, 9.348);
const CHI2_4: (f64, f64) = (0.4844, 11.143);

/// Per-sample consistency figures of one run.
#[derive(Default)]
struct Consistency {
    nees: Vec<f64>,
    covered: [usize; 3],
    nis: Vec<f64>,
}

struct RunResult {
    est: [f64; 3],
    task: [f64; 3],
    converge: f64,
    ks: f64,
    ok: bool,
    outcome: String,
    cons: Consistency,
}

/// The plant's grasp: `tau = k0 d (1 + c3 d^2)`, and the factor on the force
/// target (a soft grasp holds Table I's forces only at a large deflection).
#[derive(Clone, Copy)]
struct Grasp {
    k0: f64,
    c3: f64,
    force_scale: f64,
}

impl Consistency {
    /// One sample's figures: the estimate of `r` against the truth `tr`.
    fn see(&mut self, r: &Report, tr: &Truth) {
        let err = [r.x_c - tr.x_c, r.theta_c - tr.theta_c, r.f_c - tr.f_c];
        let var = [r.covariance[0], r.covariance[5], r.covariance[10]];
        self.nees
            .push((0..3).map(|i| err[i] * err[i] / var[i]).sum());
        for i in 0..3 {
            self.covered[i] += usize::from(err[i].abs() <= var[i].sqrt());
        }
        if r.update == UpdateStatus::Applied {
            self.nis.push(r.nis);
        }
    }
}

/// The plant of a run: the mock PR2's default start and noise, with the
/// spring of `grasp`.
fn plant(grasp: Grasp, seed: u64) -> Plant {
    // The mock PR2's default start: grasp at (0.25, 0.10), hand at 0.75 rad,
    // the bar hanging with its tip 2 cm above the surface.
    let mut plant = Plant::new(Isometry3::identity(), 0.25, 0.10, 0.75);
    plant.rng = Rng::new(seed);
    // The mock PR2's noise: the PR2 recording's, independent at the grasp point.
    plant.force_noise = 0.13;
    plant.torque_noise = 0.007;
    plant.noise_at_grasp = true;
    plant.k0 = grasp.k0;
    plant.c3 = grasp.c3;
    plant
}

/// Ten samples in free space, then the tare; the time at its end.
fn tare(e: &mut Engine, plant: &mut Plant) -> f64 {
    let mut t = 0.0;
    for _ in 0..10 {
        e.step(&plant.sample(t));
        t += DT;
    }
    // A tare out of contact first, as on the robot: the filter takes the
    // noise it measures (at the grasp point here), not the sensor-frame prior.
    e.tare().expect("tare accepted");
    while e.taring() {
        e.step(&plant.sample(t));
        t += DT;
    }
    if let Some(Err(err)) = e.last_tare() {
        panic!("tare failed: {err}");
    }
    t
}

/// The goal's targets of `seed` (as robustness.rs and faults.rs draw them),
/// the force scaled as the grasp's.
fn targets(grasp: Grasp, seed: u64) -> (f64, f64, f64) {
    let mut rng = Rng::new(1000 + seed);
    (
        rng.range(0.15, 0.25),
        rng.range(0.25, 0.35),
        rng.range(-1.45, -1.05) * grasp.force_scale,
    )
}

/// One run of the experiment `kind`: the tare, then the goal, at most 60 s.
fn run(cfg: &Config, grasp: Grasp, kind: GoalKind, seed: u64, duration: f64) -> RunResult {
    let (x_d, theta_d, f_d) = targets(grasp, seed);
    let mut plant = plant(grasp, seed);
    let mut e = Engine::new(cfg.clone());
    let mut t = tare(&mut e, &mut plant);
    e.start_goal(Goal {
        kind,
        approach: true,
        x_d,
        theta_d,
        f_d,
        duration,
    })
    .unwrap();
    let mut start = None;
    let mut last_out = 0.0;
    let mut outcome = None;
    let mut cons = Consistency::default();
    // 60 s from the goal on at most (as before the tare).
    let end = t + 60.0;
    while t < end {
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        if start.is_none() && matches!(e.mode(), Mode::Regulate | Mode::Pivot) {
            start = Some(t);
        }
        let tr = plant.truth();
        if let Some(t0) = start
            && ((tr.theta_c - theta_d).abs() > 0.02 || (tr.x_c - x_d).abs() > 0.002)
        {
            last_out = t - t0;
        }
        if let Some(t0) = start
            && t - t0 >= SETTLE
        {
            cons.see(&out.report, &tr);
        }
        t += DT;
        if let Some((_, o)) = out.events.ended {
            outcome = Some(o);
            break;
        }
    }
    let tr = plant.truth();
    let r = e.report();
    RunResult {
        est: [r.x_c - tr.x_c, r.theta_c - tr.theta_c, r.f_c - tr.f_c],
        task: [tr.x_c - x_d, tr.theta_c - theta_d, tr.f_c - f_d],
        converge: last_out,
        ks: r.k_s,
        ok: outcome.is_some_and(|o| o.success()) && tr.in_contact,
        outcome: outcome.map_or("did not end".into(), |o| o.to_string()),
        cons,
    }
}

/// The command line.
struct Options {
    runs: i32,
    duration: f64,
    verbose: bool,
    grasp: Grasp,
    /// `-p key:=value`, in order.
    overrides: Vec<(String, ParamValue)>,
}

fn parse_args(args: &[String]) -> Options {
    let mut o = Options {
        runs: 5,
        duration: 15.0,
        verbose: false,
        grasp: Grasp {
            k0: 0.17,
            c3: 3.0,
            force_scale: 1.0,
        },
        overrides: Vec::new(),
    };
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--runs" => {
                o.runs = args[i + 1].parse().expect("--runs N");
                i += 1;
            }
            "--duration" => {
                o.duration = args[i + 1].parse().expect("--duration S");
                i += 1;
            }
            "--verbose" => o.verbose = true,
            "--k0" => {
                o.grasp.k0 = args[i + 1].parse().expect("--k0 N m/rad");
                i += 1;
            }
            "--c3" => {
                o.grasp.c3 = args[i + 1].parse().expect("--c3 1/rad^2");
                i += 1;
            }
            "--force-scale" => {
                o.grasp.force_scale = args[i + 1].parse().expect("--force-scale F");
                i += 1;
            }
            "-p" => {
                let (k, v) = args[i + 1].split_once(":=").expect("-p key:=value");
                o.overrides
                    .push((k.to_string(), ParamValue::parse(v).expect("value")));
                i += 1;
            }
            other => panic!("unknown argument {other}"),
        }
        i += 1;
    }
    o
}

/// The defaults with the force thresholds scaled as the force target, then
/// the overrides.
fn base_config(grasp: Grasp, overrides: &[(String, ParamValue)]) -> Config {
    let mut base = Config::default();
    // The force thresholds scale with the force target.
    base.approach.force_threshold *= grasp.force_scale;
    base.estimator.init_force *= grasp.force_scale;
    base.estimator.contact_force_min *= grasp.force_scale;
    base.set_many(overrides).unwrap_or_else(|e| panic!("{e}"));
    base
}

/// One experiment's row of the table, over its runs `rs`.
fn print_row(name: &str, cfg: &Config, rs: &[RunResult]) {
    let n = rs.len() as f64;
    let mean = |f: &dyn Fn(&RunResult) -> f64| rs.iter().map(f).sum::<f64>() / n;
    let worst = |f: &dyn Fn(&RunResult) -> f64| rs.iter().map(f).fold(0.0, f64::max);
    let nees: Vec<f64> = rs
        .iter()
        .flat_map(|r| r.cons.nees.iter().copied())
        .collect();
    let nis: Vec<f64> = rs.iter().flat_map(|r| r.cons.nis.iter().copied()).collect();
    let cover = |i: usize| {
        rs.iter().map(|r| r.cons.covered[i]).sum::<usize>() as f64 / nees.len().max(1) as f64
    };
    let nis_band = if cfg.estimator.use_height {
        CHI2_4
    } else {
        CHI2_3
    };
    println!(
        "| {name} | {:.2} / {:.2} | {:.4} / {:.4} | {:.3} | {:.2} | {:.4} / {:.4} | {:.1} | {:.3} | {}/{} | {:.2} / {:.2} / {:.2} | {:.2} ({:.3}) | {:.2} ({:.3}) |",
        1e3 * mean(&|r| r.est[0].abs()),
        1e3 * worst(&|r| r.est[0].abs()),
        mean(&|r| r.est[1].abs()),
        worst(&|r| r.est[1].abs()),
        mean(&|r| r.est[2].abs()),
        1e3 * mean(&|r| r.task[0].abs()),
        mean(&|r| r.task[1].abs()),
        worst(&|r| r.task[1].abs()),
        mean(&|r| r.converge),
        mean(&|r| r.ks),
        rs.iter().filter(|r| r.ok).count(),
        rs.len(),
        cover(0),
        cover(1),
        cover(2),
        in_band(&nees, CHI2_3),
        median(&nees),
        in_band(&nis, nis_band),
        median(&nis),
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let o = parse_args(&args);
    let (runs, duration, grasp) = (o.runs, o.duration, o.grasp);
    let base = base_config(grasp, &o.overrides);
    println!(
        "{runs} runs of {duration} s each, seeds 0..{runs}; ideal plant, grasp k0 {} N m/rad, c3 {}, forces x{}, PR2 noise\n",
        grasp.k0, grasp.c3, grasp.force_scale
    );
    println!(
        "| experiment | est. x_c mean / worst [mm] | est. theta_c mean / worst [rad] | est. f_c mean [N] | task x_c mean [mm] | task theta_c mean / worst [rad] | converge mean [s] | Ks final | ok | 1-sigma coverage x_c / theta_c / f_c | NEES in 95 % band (median) | NIS in 95 % band (median) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, kind, adapt) in [
        ("regulation", GoalKind::Regulate, false),
        ("regulation + Ks adaptation", GoalKind::Regulate, true),
        ("pivoting", GoalKind::Pivot, false),
        ("pivoting + Ks adaptation", GoalKind::Pivot, true),
    ] {
        let mut cfg = base.clone();
        cfg.estimator.adapt_stiffness = adapt;
        let rs: Vec<RunResult> = (0..runs)
            .map(|s| run(&cfg, grasp, kind, s as u64, duration))
            .collect();
        if o.verbose {
            for (k, r) in rs.iter().enumerate() {
                eprintln!("{name}, seed {k}: {}", r.outcome);
            }
        }
        print_row(name, &cfg, &rs);
    }
}

/// Fraction of `v` inside `[lo, hi]`.
fn in_band(v: &[f64], (lo, hi): (f64, f64)) -> f64 {
    v.iter().filter(|x| (lo..=hi).contains(*x)).count() as f64 / v.len().max(1) as f64
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}
