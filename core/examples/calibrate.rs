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

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "../tests/sim_plant/mod.rs"]
mod sim_plant;

use clap::Parser;
use common::{Rng, par_map};
use compliant_pivot_core::calibrate::{CalibrationRequest, CalibrationResult, Estimate};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::{Config, ParamValue};
use sim_plant::{GoalErrors, Plant, Truth};
use std::fmt::Write as _;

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

fn run(spec: &Spec, duration: f64) -> RunOut {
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
    match sim_plant::calibrate(
        &mut engine,
        &mut plant,
        CalibrationRequest::default(),
        120.0,
    ) {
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

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt()
}

/// The truth and the calibrated estimate of one quantity, if it has one.
type Pick<'a> = &'a dyn Fn(&Truth, &CalibrationResult) -> Option<(f64, Estimate)>;

/// One row: truth, calibrated mean ± seed-to-seed std, mean reported std,
/// RMS and largest |err|/std.
fn row(md: &mut String, name: &str, unit: &str, pairs: &[(f64, Estimate)]) {
    if pairs.is_empty() {
        return;
    }
    let truth: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let vals: Vec<f64> = pairs.iter().map(|p| p.1.value).collect();
    let stds: Vec<f64> = pairs.iter().map(|p| p.1.std).collect();
    let z: Vec<f64> = pairs.iter().map(|(t, e)| (e.value - t) / e.std).collect();
    let rms = (z.iter().map(|x| x * x).sum::<f64>() / z.len() as f64).sqrt();
    let zmax = z.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let within = z.iter().filter(|x| x.abs() <= 2.0).count();
    let _ = writeln!(
        md,
        "| | {name} [{unit}] | {:.4} | {:.4} ± {:.4} | {:.4} | {:.2} | {:.2} | {}/{} |",
        mean(&truth),
        mean(&vals),
        std(&vals),
        mean(&stds),
        rms,
        zmax,
        within,
        z.len()
    );
}

/// The markdown: the calibrated values against the truth, then the time
/// and the goals after it, per profile; then the failed calibrations.
fn tables(specs: &[Spec], rs: &[RunOut], seeds: u64, duration: f64) -> String {
    let mut md = String::new();
    accuracy_header(&mut md, seeds);
    let names: Vec<&str> = {
        let mut v: Vec<&str> = specs.iter().map(|s| s.profile.name).collect();
        v.dedup();
        v
    };
    for name in &names {
        accuracy_rows(&mut md, specs, rs, name);
    }
    time_header(&mut md, duration);
    for name in &names {
        time_row(&mut md, specs, rs, name);
    }
    failures(&mut md, specs, rs);
    md
}

/// The title, the set-up, and the head of the table against the truth.
fn accuracy_header(md: &mut String, seeds: u64) {
    let _ = writeln!(
        md,
        "# Calibration on the mock PR2's physics\n\n\
         Simulated time, no ROS (`core/examples/calibrate.rs`): the sim crate's physics (bar 0.12 m, \
         1 kHz sensor, white noise 0.13 N / 0.007 N m at the sensor), an untared sensor bias of \
         {BIAS_FORCE:?} N / {BIAS_TORQUE:?} N m in every profile, the start in free space \
         (grasp 0.10 m above the surface, hand at 0.75 rad). `CalibrationRequest::default()`; \
         {seeds} seeds per profile. Values in the frame design §11 gives each: the centre of mass \
         in the sensor frame, `theta_0` and `K_s` about `k` at the grasp. `K_s` truth: the spring's \
         secant (tangent) at the true deflection of the plateau nearest 1.25 N (the working point). z = (calibrated - truth) / reported std.\n"
    );
    let _ = writeln!(
        md,
        "## Calibrated against the truth\n\n\
         | profile | quantity | truth | calibrated (mean ± std) | reported std | RMS z | max \\|z\\| | \\|z\\| ≤ 2 |\n\
         |---|---|---|---|---|---|---|---|"
    );
}

/// A calibrated run's truth and result.
type Calibrated<'a> = (&'a Truth, &'a CalibrationResult);

/// The truth and estimate `f` picks from each calibrated run that has one.
fn pick(ok: &[Calibrated], f: Pick) -> Vec<(f64, Estimate)> {
    ok.iter().filter_map(|(t, r)| f(t, r)).collect()
}

/// One profile's rows against the truth: how many calibrated, then the
/// grasp, the free space and the lever.
fn accuracy_rows(md: &mut String, specs: &[Spec], rs: &[RunOut], name: &str) {
    let runs: Vec<(&Spec, &RunOut)> = specs
        .iter()
        .zip(rs)
        .filter(|(s, _)| s.profile.name == name)
        .collect();
    let ok: Vec<Calibrated> = runs
        .iter()
        .filter_map(|(s, r)| r.result.as_ref().map(|c| (&s.profile.truth, c)))
        .collect();
    let _ = writeln!(
        md,
        "| **{name}** | {} of {} calibrated | | | | | | |",
        ok.len(),
        runs.len()
    );
    grasp_rows(md, &ok);
    free_space_rows(md, &ok);
    lever_rows(md, &ok, spec_lever(specs, name));
}

/// `theta_0`, the secant and (for a stiffening spring) the tangent.
fn grasp_rows(md: &mut String, ok: &[Calibrated]) {
    row(
        md,
        "theta_0",
        "rad",
        &pick(ok, &|t, r| Some((t.theta_0, r.theta_0))),
    );
    row(
        md,
        "K_s secant",
        "N m/rad",
        &pick(ok, &|t, r| {
            Some((t.secant(true_deflection(t, r)), r.ks_secant))
        }),
    );
    if ok.iter().any(|(t, _)| t.c3 != 0.0) {
        row(
            md,
            "K_s tangent",
            "N m/rad",
            &pick(ok, &|t, r| {
                Some((t.tangent(true_deflection(t, r)), r.ks_tangent))
            }),
        );
    }
}

/// The tool's mass and centre of mass, and the bias's `f_z` and `tau_y`.
fn free_space_rows(md: &mut String, ok: &[Calibrated]) {
    row(
        md,
        "tool mass",
        "kg",
        &pick(ok, &|t, r| Some((t.tool_mass, r.tool_mass))),
    );
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let label = format!("tool CoM {axis}");
        row(
            md,
            &label,
            "m",
            &pick(ok, &|t, r| {
                r.tool_com.map(|c| (t.tool_com_sensor()[k], c[k]))
            }),
        );
    }
    row(
        md,
        "bias f_z",
        "N",
        &pick(ok, &|t, r| Some((t.bias_force[2], r.bias[2]))),
    );
    row(
        md,
        "bias tau_y",
        "N m",
        &pick(ok, &|t, r| Some((t.bias_torque[1], r.bias[4]))),
    );
}

/// The lever's `delta` against the `lever_error` told, and the corrected
/// `sensor.translation` x when any run corrected it.
fn lever_rows(md: &mut String, ok: &[Calibrated], lever_error: f64) {
    row(
        md,
        "lever delta",
        "m",
        &pick(ok, &|_, r| {
            r.lever.map(|l| (lever_truth(lever_error, r), l.delta))
        }),
    );
    let corrected: Vec<f64> = ok
        .iter()
        .filter_map(|(_, r)| r.lever.and_then(|l| l.corrected_translation))
        .map(|t| t.x)
        .collect();
    if !corrected.is_empty() {
        let _ = writeln!(
            md,
            "| | sensor.translation x corrected [m] | {:.4} | {:.4} ± {:.4} | | | | {}/{} corrected |",
            compliant_pivot_sim::PhysicsParams::default().sensor_translation[0],
            mean(&corrected),
            std(&corrected),
            corrected.len(),
            ok.len()
        );
    }
}

/// The second table's title, what its goals are, and its head.
fn time_header(md: &mut String, duration: f64) {
    let _ = writeln!(
        md,
        "\n## Time, and the goals after it\n\n\
         A pivoting goal with approach of {duration} s right after the calibration (which ends 1 cm \
         above the contact it released, the values applied), against the same goal by a node told the truth after a tare in free \
         space; targets x_d 0.2±0.05 m, theta_d 0.3±0.05 rad, f_d -1.25±0.2 N per seed. Errors at \
         the goal's end, mean ± seed-to-seed std: the estimate's `theta_c` and `x_c` against the \
         truth, and the task's `theta_c` against the target.\n\n\
         For `lever 5 cm` (the mount told 5 cm wrong, read-only at run time) the goal is the \
         next start's: the file parameters (`CalibrationResult::file_parameters`, the corrected \
         `sensor.translation` in them), a tare, the goal.\n\n\
         | profile | calibrated | time [s] mean (max) | max speed [m/s, rad/s] | goals done (cal. / told) | \\|θc est err\\| cal. | told | \\|x_c est err\\| [mm] cal. | told | \\|θc task err\\| cal. | told |\n\
         |---|---|---|---|---|---|---|---|---|---|---|"
    );
}

/// The mean ± seed-to-seed std of `|f| * scale` over the goals `g`.
fn stat(g: &[&GoalErrors], f: &dyn Fn(&GoalErrors) -> f64, scale: f64) -> String {
    let v: Vec<f64> = g.iter().map(|e| f(e).abs() * scale).collect();
    format!("{:.4} ± {:.4}", mean(&v), std(&v))
}

/// One profile's time, speed and goals' errors (calibrated against told).
fn time_row(md: &mut String, specs: &[Spec], rs: &[RunOut], name: &str) {
    let runs: Vec<&RunOut> = specs
        .iter()
        .zip(rs)
        .filter(|(s, _)| s.profile.name == name)
        .map(|(_, r)| r)
        .collect();
    let ok: Vec<&&RunOut> = runs.iter().filter(|r| r.result.is_some()).collect();
    let times: Vec<f64> = ok.iter().map(|r| r.time).collect();
    let tmax = times.iter().fold(0.0f64, |a, b| a.max(*b));
    let (vmax, wmax) = ok.iter().fold((0.0f64, 0.0f64), |a, r| {
        (a.0.max(r.max_speed.0), a.1.max(r.max_speed.1))
    });
    let cal: Vec<&GoalErrors> = ok.iter().map(|r| &r.calibrated).filter(|g| g.ok).collect();
    let told: Vec<&GoalErrors> = runs.iter().map(|r| &r.told).filter(|g| g.ok).collect();
    let _ = writeln!(
        md,
        "| {name} | {}/{} | {:.1} ({:.1}) | {:.3}, {:.3} | {}/{} | {} | {} | {} | {} | {} | {} |",
        ok.len(),
        runs.len(),
        mean(&times),
        tmax,
        vmax,
        wmax,
        cal.len(),
        told.len(),
        stat(&cal, &|e| e.estimate[1], 1.0),
        stat(&told, &|e| e.estimate[1], 1.0),
        stat(&cal, &|e| e.estimate[0], 1e3),
        stat(&told, &|e| e.estimate[0], 1e3),
        stat(&cal, &|e| e.task[1], 1.0),
        stat(&told, &|e| e.task[1], 1.0),
    );
}

/// The failed calibrations' list, if any failed.
fn failures(md: &mut String, specs: &[Spec], rs: &[RunOut]) {
    let failures: Vec<String> = specs
        .iter()
        .zip(rs)
        .filter_map(|(s, r)| {
            r.failure
                .as_ref()
                .map(|f| format!("- {} seed {}: {f}", s.profile.name, s.seed))
        })
        .collect();
    if !failures.is_empty() {
        let _ = writeln!(md, "\nFailed calibrations:\n\n{}", failures.join("\n"));
    }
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
    let rs = par_map(
        &specs,
        jobs,
        |s| run(s, duration),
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
