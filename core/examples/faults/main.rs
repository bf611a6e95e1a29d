//! After any fault, the next goal works: faults injected into the samples
//! the library's `Engine` gets (the plant itself is unaffected), in
//! simulated time, no ROS, on the plant of `tests/common` read through the
//! `sensor_white` model with `Config::default()`, driven as
//! `examples/robustness/` drives it (free space, `tare()`, then goal 1:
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
//! approach, 15 s, at the targets `robustness/` draws. It must succeed,
//! in contact, with the estimate within 2 mm on x_c and 0.01 rad on theta_c
//! of the plant's truth at its end, and every output of the run finite and
//! within `safety.max_linear_speed` / `max_angular_speed`.
//!
//! cargo run --release -p compliant_pivot_core --example faults -- \
//!   [--seeds N] [--jobs J] [--out FILE] [--long] [--verbose]
//!
//! Here the cases and the report; the faults in `fault.rs`, a case's run in
//! `case.rs`, the table in `table.rs`.

mod case;
#[path = "../../tests/common/mod.rs"]
mod common;
mod fault;
#[path = "../shared/names.rs"]
mod names;
mod table;

use case::run_all;
use clap::Parser;
use compliant_pivot_core::params::Config;
use fault::Fault;
use std::fmt::Write as _;
use std::time::Instant;
use table::table;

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
        "Simulated time, no ROS (core/examples/faults/): the ideal plant (bar 0.12 m, grasp k0 0.17 N m/rad, c3 3) read through the sensor_white model, `Config::default()`, tare in free space, then goal 1 (regulation with approach, {GOAL1} s). Each fault is injected into the samples the engine gets (the plant is unaffected), over every sample of its window (or once, \"instant\"), {BEFORE_AT} s after goal 1 starts (\"before contact\", in its approach) or {CONTACT_AT} s into its regulation (\"in contact\"); the idle cases leave the engine idle in contact after goal 1 (the drifting arm moves {} mm/s along t and {} mm/s down whenever the engine's twist is zero). Gaps: the engine sees nothing; the robot keeps the last twist unless the stale fault is raised (as the node's timer would, at timeouts.wrench), which gives the idle output's zero twist. After the fault clears, {WAIT} s of good samples (and goal 1's end, if it still runs), then the recovery goal in the same engine: regulation with approach, {RECOVERY} s, targets x_d 0.2±0.05 m, theta_d 0.3±0.05 rad, f_d -1.25±0.2 N. Pass: it succeeds in contact with the estimate within {} mm on x_c and {} rad on theta_c of the plant's truth at its end, and every output of the run was finite and within safety.max_linear_speed {} m/s and max_angular_speed {} rad/s. Converged: from the fault's clearing (the end of its window) to the engine's lifecycle first at `Converged`.\n",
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
    use crate::case::run;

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
