//! The calibration (docs/design.md §11) in closed loop on the mock PR2's
//! physics (the sim crate), in simulated time, over grasps and tools the
//! node is not told: rest offsets 0.02-0.15 rad, stiffness 0.3x-3x the
//! prior, a tool's mass and centre of mass, a stiffening spring; every
//! profile with an untared sensor bias. Per seed (the sensor noise), two
//! runs from the same free-space start:
//!
//! - calibrated: `Config::default()` with the profile's prior, the
//!   calibration, then a pivoting goal with approach;
//! - told the truth: the same with the truth told (rest offset, `k0` as
//!   `ks_initial`, tool mass and centre of mass), a tare, then the same goal.
//!
//! It prints (or writes, `--out`) markdown tables: truth against calibrated
//! (mean and seed-to-seed std, the mean reported std, the RMS and largest
//! |err|/reported std), the time taken, and the goals' accuracy.
//!
//! cargo run --release -p compliant_pivot_core --example calibrate -- --help

#[path = "../../tests/common/mod.rs"]
mod common;
#[path = "../../tests/sim_plant/mod.rs"]
mod sim_plant;

use clap::Parser;
use common::{Rng, par_map};
use compliant_pivot_core::calibrate::{CalibrationRequest, CalibrationResult, Estimate};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::{Config, ParamValue};
use sim_plant::{GoalErrors, Plant, Truth};
use std::fmt::Write as _;

mod table;
use table::tables;

#[derive(Parser)]
#[command(about = "The calibration against the mock PR2's physics, in simulated time")]
struct Args {
    /// Seeds (sensor noise, goal targets) per profile.
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Seconds of the pivoting goal after the calibration or the tare.
    #[arg(long, default_value_t = 15.0)]
    duration: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Only these profiles.
    #[arg(long, value_delimiter = ',')]
    profiles: Option<Vec<String>>,
    /// The request's `contact_turn` instead of the default [rad] (0: one set).
    #[arg(long)]
    contact_turn: Option<f64>,
    /// The request's `force_levels` instead of the default [N].
    #[arg(long, value_delimiter = ',')]
    force_levels: Option<Vec<f64>>,
    /// Print each run's main values to stderr.
    #[arg(long)]
    verbose: bool,
    /// Write the markdown here instead of stdout.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

/// A fresh sensor's offset (what a tare would remove).
const BIAS_FORCE: [f64; 3] = [0.8, -0.5, 1.2];
const BIAS_TORQUE: [f64; 3] = [0.03, -0.02, 0.01];

/// The profile's lever error told.
fn spec_lever(specs: &[Spec], name: &str) -> f64 {
    specs
        .iter()
        .find(|s| s.profile.name == name)
        .map_or(0.0, |s| s.profile.lever_error)
}

/// The true error of `dx` a told lever error makes, `delta = e cos theta_e`
/// (design §11, "Lever"), at the result's working point.
fn lever_truth(lever_error: f64, r: &CalibrationResult) -> f64 {
    lever_error * r.working_point.1.cos()
}

/// The true deflection at a result's working point.
fn true_deflection(t: &Truth, r: &CalibrationResult) -> f64 {
    let (y, theta_e, _) = r.working_point;
    let l = compliant_pivot_sim::PhysicsParams::default().bar_length;
    (y / l).asin() - theta_e + t.theta_0
}

/// A profile: its truth and the stiffness prior the node is told.
#[derive(Debug, Clone, Copy)]
struct Profile {
    name: &'static str,
    truth: Truth,
    ks_prior: f64,
    /// The sensor's mount told this much further along the tool's x than it is [m].
    lever_error: f64,
}

/// The profiles, every one with the untared bias: the grasps, then the loads.
fn profiles() -> Vec<Profile> {
    let base = Truth {
        bias_force: BIAS_FORCE,
        bias_torque: BIAS_TORQUE,
        ..Truth::default()
    };
    // Linear grasps of 0.3 N m/rad: on the mock's geometry (bar 0.12 m, hand
    // at 0.75 rad) a linear 0.17 cannot push 1 N before the envelope's floor.
    let lin = Truth { k0: 0.3, ..base };
    let mut v = grasp_profiles(base, lin);
    v.extend(load_profiles(base, lin));
    v
}

/// A profile with the sensor's mount told right.
fn profile(name: &'static str, truth: Truth, ks_prior: f64) -> Profile {
    Profile {
        name,
        truth,
        ks_prior,
        lever_error: 0.0,
    }
}

/// The grasps: two rest offsets, a grasp 0.3x and one 3x the prior.
fn grasp_profiles(base: Truth, lin: Truth) -> Vec<Profile> {
    vec![
        profile(
            "rest 0.02",
            Truth {
                theta_0: 0.02,
                ..lin
            },
            0.17,
        ),
        profile(
            "rest 0.15",
            Truth {
                theta_0: 0.15,
                ..lin
            },
            0.17,
        ),
        // The grasp 0.3x the prior.
        profile(
            "soft 0.3x",
            Truth {
                theta_0: 0.08,
                ..lin
            },
            1.0,
        ),
        profile(
            "stiff 3x",
            Truth {
                theta_0: 0.08,
                k0: 0.51,
                ..base
            },
            0.17,
        ),
    ]
}

/// The loads: a tool, a stiffening spring with a tool, the mount told wrong.
fn load_profiles(base: Truth, lin: Truth) -> Vec<Profile> {
    vec![
        profile(
            "tool 0.6 kg",
            Truth {
                theta_0: 0.05,
                tool_mass: 0.6,
                tool_com_ee: [0.03, 0.01, -0.02],
                ..lin
            },
            0.17,
        ),
        profile(
            "stiffening c3 3",
            Truth {
                theta_0: 0.05,
                c3: 3.0,
                tool_mass: 0.3,
                tool_com_ee: [-0.02, 0.0, 0.015],
                ..base
            },
            0.17,
        ),
        // The mount told 5 cm wrong along the tool axis (docs/robustness.md:
        // no health check sees it); read-only at run time, so its goal is
        // the next start's: the file parameters, a tare, the goal.
        Profile {
            lever_error: 0.05,
            ..profile(
                "lever 5 cm",
                Truth {
                    theta_0: 0.05,
                    ..lin
                },
                0.17,
            )
        },
    ]
}

#[derive(Clone, Copy)]
struct Spec {
    profile: Profile,
    seed: u64,
}

#[derive(Default)]
struct RunOut {
    result: Option<CalibrationResult>,
    failure: Option<String>,
    time: f64,
    max_speed: (f64, f64),
    calibrated: GoalErrors,
    told: GoalErrors,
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

fn config(ks_prior: f64, lever_error: f64) -> Config {
    let mut cfg = Config::default();
    cfg.set("estimator.ks_initial", &ParamValue::Double(ks_prior))
        .expect("ks_initial");
    let mut t = cfg.sensor.translation;
    t.x += lever_error;
    cfg.set(
        "sensor.translation",
        &ParamValue::DoubleArray(vec![t.x, t.y, t.z]),
    )
    .expect("translation");
    cfg
}

fn run(spec: &Spec, duration: f64, req: &CalibrationRequest) -> RunOut {
    let Profile {
        truth,
        ks_prior,
        lever_error,
        ..
    } = spec.profile;
    let mut out = RunOut::default();
    let goal = targets(spec.seed);
    // Calibrated.
    let mut engine = Engine::new(config(ks_prior, lever_error));
    let mut plant = Plant::new(truth.physics(spec.seed));
    match sim_plant::calibrate(&mut engine, &mut plant, req.clone(), 120.0) {
        None => out.failure = Some("did not end".into()),
        Some(c) => {
            out.time = c.time;
            out.max_speed = c.max_speed;
            match c.end {
                Ok(r) => {
                    out.result = Some(r);
                    if lever_error != 0.0 {
                        // The next start: the file's parameters, a tare.
                        let mut cfg = config(ks_prior, lever_error);
                        for (k, v) in r.file_parameters() {
                            cfg.set(k, &v).expect(k);
                        }
                        engine = Engine::new(cfg);
                        if !sim_plant::tare(&mut engine, &mut plant) {
                            out.failure = Some("tare after the restart".into());
                        }
                    }
                    out.calibrated = sim_plant::goal(&mut engine, &mut plant, goal, duration);
                }
                Err(e) => out.failure = Some(e.to_string()),
            }
        }
    }
    // Told the truth.
    let mut cfg = config(ks_prior, 0.0);
    truth.tell(&mut cfg);
    let mut engine = Engine::new(cfg);
    let mut plant = Plant::new(truth.physics(spec.seed));
    if sim_plant::tare(&mut engine, &mut plant) {
        out.told = sim_plant::goal(&mut engine, &mut plant, goal, duration);
    }
    out
}

/// The default request, with the motion's options of the command line.
fn request(a: &Args) -> CalibrationRequest {
    let mut req = CalibrationRequest::default();
    if let Some(t) = a.contact_turn {
        req.contact_turn = t;
    }
    if let Some(l) = &a.force_levels {
        req.force_levels = l.clone();
    }
    req
}

fn main() {
    let a = Args::parse();
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let all = profiles();
    let chosen: Vec<Profile> = all
        .into_iter()
        .filter(|p| {
            a.profiles
                .as_ref()
                .is_none_or(|o| o.iter().any(|x| x == p.name))
        })
        .collect();
    let specs: Vec<Spec> = chosen
        .iter()
        .flat_map(|p| (0..a.seeds).map(|seed| Spec { profile: *p, seed }))
        .collect();
    let (duration, verbose) = (a.duration, a.verbose);
    let req = request(&a);
    let rs = par_map(
        &specs,
        jobs,
        |s| run(s, duration, &req),
        |k, t, s, r: &RunOut| {
            eprintln!(
                "[{k}/{}] {:.0} s {} seed {}: {}",
                specs.len(),
                t,
                s.profile.name,
                s.seed,
                r.failure.as_deref().unwrap_or("ok")
            );
            if let (true, Some(c)) = (verbose, &r.result) {
                eprintln!(
                    "  theta_0 {:.4}±{:.4} K_s {:.4}±{:.4} stiffening {} lever {:?} time {:.1} s; goal θc err cal {:.4} told {:.4}",
                    c.theta_0.value,
                    c.theta_0.std,
                    c.ks_secant.value,
                    c.ks_secant.std,
                    c.stiffening,
                    c.lever.map(|l| (
                        l.delta.value,
                        l.delta.std,
                        l.corrected_translation.is_some()
                    )),
                    r.time,
                    r.calibrated.estimate[1],
                    r.told.estimate[1]
                );
            }
        },
    );
    let md = tables(&specs, &rs, a.seeds, duration);
    match &a.out {
        Some(p) => std::fs::write(p, md).expect("write --out"),
        None => print!("{md}"),
    }
}
