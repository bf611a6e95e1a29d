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
//!
//! Here the runs to do and the report's assembly; a run in `run.rs`, the
//! tables in `table.rs`.

#[path = "../../tests/common/mod.rs"]
mod common;
#[path = "../shared/names.rs"]
mod names;
mod run;
mod table;

use clap::Parser;
use common::sensor::{Profile, profiles};
use compliant_pivot_core::health::Flags;
use compliant_pivot_core::modes::GoalKind;
use compliant_pivot_core::params::Config;
use run::run_all;
use std::fmt::Write as _;
use std::time::Instant;
use table::{fault_table, faults_section, main_table, preamble};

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
/// From the first tare's end to the second's request, when a run tares twice [s].
const RETARE_AFTER: f64 = 60.0;
/// The profile run a second time tared twice (`retared`), and its name then.
const RETARED: (&str, &str) = ("drift", "drift_retared");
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
    /// Tare twice, [`RETARE_AFTER`] apart, before the goal: the second
    /// learns the drift (`sensor.bias_drift`) against the first.
    retare: bool,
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
    let retared = chosen
        .iter()
        .filter(|(name, _)| *name == RETARED.0)
        .map(|(_, p)| (RETARED.1, p, true));
    let mut specs = Vec::new();
    for (name, p, retare) in chosen.iter().map(|(n, p)| (*n, p, false)).chain(retared) {
        for kind in TASKS {
            for seed in 0..seeds {
                specs.push(Spec {
                    profile: name,
                    p: p.clone(),
                    kind,
                    seed,
                    fault: None,
                    duration,
                    retare,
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
                    retare: false,
                });
            }
        }
    }
    specs
}

/// The table's claims as tests, one seed each (`cargo test --example
/// robustness`): with the untouched defaults every sensor model completes
/// its goal, and the faults the checks must catch end the goal.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::run;

    fn spec(profile: &'static str, p: Profile, kind: GoalKind, fault: Option<Fault>) -> Spec {
        Spec {
            profile,
            p,
            kind,
            seed: 3,
            fault,
            duration: 15.0,
            retare: false,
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
