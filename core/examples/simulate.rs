//! The paper's four experiments on the library alone (no ROS): the ideal
//! plant of `tests/common` (rigid bar, stiffening spring, PR2 sensor noise)
//! driven by the engine at 1 kHz. A quick way to compare estimator settings;
//! the real demo (`scripts/demo.sh`) runs the node against the mock PR2 through DDS.
//!
//! cargo run --release --example simulate -- [--runs N] [--duration S] [--seed K] [-p key:=value ...]

#[path = "../tests/common/mod.rs"]
mod common;

use common::{Plant, Rng};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::{Config, ParamValue};
use nalgebra::Isometry3;

const DT: f64 = 0.001;

struct RunResult {
    est: [f64; 3],
    task: [f64; 3],
    converge: f64,
    ks: f64,
    ok: bool,
}

fn run(cfg: &Config, kind: GoalKind, seed: u64, duration: f64) -> RunResult {
    let mut rng = Rng::new(1000 + seed);
    let (x_d, theta_d, f_d) = (
        rng.range(0.15, 0.25),
        rng.range(0.25, 0.35),
        rng.range(-1.45, -1.05),
    );
    // The mock PR2's default start: grasp at (0.25, 0.10), hand at 0.75 rad,
    // the bar hanging with its tip 2 cm above the surface.
    let mut plant = Plant::new(Isometry3::identity(), 0.25, 0.10, 0.75);
    plant.rng = Rng::new(seed);
    plant.force_noise = 0.1;
    plant.torque_noise = 0.005;
    plant.c3 = 3.0;
    let mut e = Engine::new(cfg.clone());
    let mut t = 0.0;
    for _ in 0..10 {
        e.step(&plant.sample(t));
        t += DT;
    }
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
    while t < 60.0 {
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
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut runs = 5;
    let mut duration = 15.0;
    let mut overrides = Vec::new();
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--runs" => {
                runs = args[i + 1].parse().expect("--runs N");
                i += 1;
            }
            "--duration" => {
                duration = args[i + 1].parse().expect("--duration S");
                i += 1;
            }
            "-p" => {
                let (k, v) = args[i + 1].split_once(":=").expect("-p key:=value");
                overrides.push((k.to_string(), ParamValue::parse(v).expect("value")));
                i += 1;
            }
            other => panic!("unknown argument {other}"),
        }
        i += 1;
    }
    let mut base = Config::default();
    base.set_many(&overrides).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "{runs} runs of {duration} s each, seeds 0..{runs}; ideal plant, stiffening spring (c3 = 3), PR2 noise\n"
    );
    println!(
        "| experiment | est. x_c mean / worst [mm] | est. theta_c mean / worst [rad] | est. f_c mean [N] | task x_c mean [mm] | task theta_c mean / worst [rad] | converge mean [s] | Ks final | ok |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, kind, adapt) in [
        ("regulation", GoalKind::Regulate, false),
        ("regulation + Ks adaptation", GoalKind::Regulate, true),
        ("pivoting", GoalKind::Pivot, false),
        ("pivoting + Ks adaptation", GoalKind::Pivot, true),
    ] {
        let mut cfg = base.clone();
        cfg.estimator.adapt_stiffness = adapt;
        let rs: Vec<RunResult> = (0..runs)
            .map(|s| run(&cfg, kind, s as u64, duration))
            .collect();
        let n = rs.len() as f64;
        let mean = |f: &dyn Fn(&RunResult) -> f64| rs.iter().map(f).sum::<f64>() / n;
        let worst = |f: &dyn Fn(&RunResult) -> f64| rs.iter().map(f).fold(0.0, f64::max);
        println!(
            "| {name} | {:.2} / {:.2} | {:.4} / {:.4} | {:.3} | {:.2} | {:.4} / {:.4} | {:.1} | {:.3} | {}/{} |",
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
            rs.len()
        );
    }
}
