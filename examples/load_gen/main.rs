//! The native load generator of the latency benchmark: round trips wrench in,
//! twist out through the compliant_pivot node against the bare ros2-client
//! relay (`examples/relay.rs`), with a Rust peer on both sides, so the peer is
//! not the noise (the rclpy peer of `scripts/bench_latency.py` is).
//!
//! ```text
//! cargo build --release --bin compliant_pivot --example relay --example load_gen
//! target/release/examples/load_gen [--rate 1000] [--rounds 24] [--slice 2.5] [--two-arms]
//! target/release/examples/load_gen --calibrate          # the benchmark's resolution: relay against relay
//! target/release/examples/load_gen --sequential [--seconds 10] [--rounds 3]
//! target/release/examples/load_gen --startup 5          # start-up: first twist, first goal accepted
//! cargo build --release --features count-alloc --bin compliant_pivot
//! cp target/release/compliant_pivot target/release/compliant_pivot-count-alloc
//! cargo build --release --bin compliant_pivot            # the plain node again
//! target/release/examples/load_gen --count-alloc        # allocations per sample
//! ```
//!
//! One invocation drives the node and the relay alternately (node, relay,
//! relay, node, ...: ABBA pairs, `--rounds` pairs), each on a private
//! `ROS_DOMAIN_ID` (reserved with the lock files of `scripts/cp_ros/env.py`,
//! so parallel test runs never share it) with
//! `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`, with a generator participant
//! of its own that comes up before the target. By default both targets run
//! side by side for the whole invocation and the generator drives one at a
//! time, in slices of `--slice` seconds whose first `--settle` seconds are
//! left out (`interleave.rs`): a round is two adjacent slices, so the
//! machine's drift (this VM's speed wanders by ±15 % over a minute) hardly
//! enters a difference. `--sequential`: a run of its own per target
//! (`--seconds` measured), the target started for it; that is also the mode
//! of `--count-alloc`. `--calibrate` puts the relay in the node's place
//! too (the node's topic names, and the generator's `/diagnostics` reader):
//! what it reports as node minus relay is the benchmark's own noise. One thread
//! publishes `WrenchStamped` at `--rate` (best effort, like a sensor driver),
//! each stamped with its wall-clock send time, and the end-effector and
//! surface poses at 100 Hz (so the node forms every sample and runs the whole
//! engine: estimator, controller, envelope; no goal, so the twist is the
//! idle zero twist, one per wrench; the relay takes the poses too and drops
//! them, so that node and relay get the same traffic); another thread takes the twists (which
//! carry the wrench's stamp) and records the receive time. After the first
//! echo (of both, side by side) and `--warmup` seconds, each window (slice,
//! or run) is measured: p50 / p99 / p99.9 / max of the round trip, samples
//! sent in the window and never echoed (lost), the target's CPU (over the
//! window, in % of one core: side by side its threads' `schedstat`,
//! sequentially utime + stime of `/proc/<pid>/stat`) and peak RSS
//! (`VmHWM`). Then node minus relay of p50 and p99, the mean over rounds
//! with a bootstrap 95 % interval over rounds. The start-up is reported by
//! sequential runs and `--startup` (side by side, a target's first wrench
//! waits for its first slice).
//!
//! `--two-arms`: two nodes (`-r __ns:=/left_arm`, `/right_arm`) at once,
//! both driven by this one generator at `--rate`, against two relays.
//!
//! `--startup N`: N starts of the node with this peer already running: the
//! time from spawning it to the first twist received (the idle heartbeat), to
//! the first echo of a wrench, and to the first goal accepted (a regulate goal
//! with an approach, sent again every 50 ms until one is accepted).
//!
//! `--count-alloc`: the node built with `--features count-alloc` (default
//! binary `compliant_pivot-count-alloc` beside the node's): its allocations per
//! sample over the measured window, from the cumulative counts it logs once a
//! second (src/instrument/alloc_count.rs).
//!
//! `--phases`: the node and the relay built with `--features sample-phases`
//! (default binaries `compliant_pivot-phases` and `examples/relay-phases`):
//! each prints, as it stops, each wrench's arrival (its send stamp to its
//! take), its own time split into inputs, step and the twist's write, and
//! how many writes lost the core (src/instrument/sample_phases.rs);
//! the lines go to stdout as they come.
//!
//! ```text
//! cargo build --release --features sample-phases --bin compliant_pivot --example relay
//! cp target/release/compliant_pivot target/release/compliant_pivot-phases
//! cp target/release/examples/relay target/release/examples/relay-phases
//! cargo build --release --bin compliant_pivot --example relay   # the plain builds again
//! target/release/examples/load_gen --phases --rounds 2
//! ```
//!
//! Counts and times only go to stdout; nothing here asserts a timing.

mod clock;
mod diagnostics;
mod domain;
mod feeder;
mod interleave;
mod own_time;
mod peer;
mod proc_stat;
mod receiver;
mod report;
mod run;
mod startup;
mod stats;
mod target;

use clap::Parser;
use interleave::interleaved;
use proc_stat::{loadavg, machine};
use report::{fmt, report};
use run::run;
use startup::{Startup, startup};
use stats::median;
use std::path::PathBuf;
use target::{Bins, Kind, bins, label};

#[derive(Parser, Debug, Clone)]
#[command(
    about = "Round-trip latency wrench -> twist: the node against the bare relay, native peer"
)]
struct Args {
    /// Wrench rate per arm [Hz].
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Measured seconds per run (`--sequential`).
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Seconds after the first echo before measuring.
    #[arg(long, default_value_t = 2.0)]
    warmup: f64,
    /// Rounds: each drives the node and the relay once, in turn (ABBA): a
    /// pair of slices (default 24), or with `--sequential` a pair of runs
    /// (default 3).
    #[arg(long)]
    rounds: Option<usize>,
    /// Run the targets one after the other, each in a run of its own
    /// (`--seconds` measured), instead of side by side in slices.
    #[arg(long)]
    sequential: bool,
    /// The length of a slice [s] (side by side).
    #[arg(long, default_value_t = 2.5)]
    slice: f64,
    /// Seconds at the start of a slice left out (the target wakes from idle).
    #[arg(long, default_value_t = 0.25)]
    settle: f64,
    /// The benchmark's own resolution (A/A): the relay in the node's place
    /// too (the node's topics, and the peer's `/diagnostics` reader), so any
    /// difference is the benchmark's.
    #[arg(long, conflicts_with_all = ["count_alloc", "phases", "startup"])]
    calibrate: bool,
    /// Two nodes (/left_arm, /right_arm) at once, against two relays.
    #[arg(long)]
    two_arms: bool,
    /// Only start-up: this many starts of the node (first twist, first echo, first goal accepted).
    #[arg(long, default_value_t = 0)]
    startup: usize,
    /// Only the node built with `--features count-alloc`: allocations per sample.
    #[arg(long)]
    count_alloc: bool,
    /// The node and relay built with `--features sample-phases`: where their
    /// own time goes, and how often the twist's write was preempted.
    #[arg(long, conflicts_with = "count_alloc")]
    phases: bool,
    /// The node binary (default: beside this example; compliant_pivot-count-alloc with --count-alloc).
    #[arg(long)]
    node_bin: Option<PathBuf>,
    /// The relay binary (default: beside this example).
    #[arg(long)]
    relay_bin: Option<PathBuf>,
    /// Bootstrap resamples for the intervals over rounds.
    #[arg(long, default_value_t = 10000)]
    bootstrap: usize,
}

impl Args {
    /// Side by side in slices (the default; `--count-alloc` runs the node alone).
    fn interleaved(&self) -> bool {
        !self.sequential && !self.count_alloc
    }

    fn rounds(&self) -> usize {
        self.rounds
            .unwrap_or(if self.interleaved() { 24 } else { 3 })
    }
}

fn main() -> std::process::ExitCode {
    env_logger::Builder::new()
        .parse_filters("warn,rustdds=error,ros2_client::distributions=error")
        .init();
    let args = Args::parse();
    match real_main(&args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("load_gen: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// One run's (or slice's) line on stderr.
fn progress(r: &run::Run, args: &Args) {
    eprintln!(
        "round {} {}: p50 {} us, p99 {} us, p99.9 {} us, max {} us, lost {} of {}, CPU {:?} %, load {}",
        r.round + 1,
        label(r.kind, args.calibrate),
        fmt(r.pooled.p50),
        fmt(r.pooled.p99),
        fmt(r.pooled.p999),
        fmt(r.pooled.max),
        r.pooled.lost,
        r.pooled.sent,
        r.cpu.iter().map(|c| format!("{c:.1}")).collect::<Vec<_>>(),
        r.load
    );
}

/// The invocation: the arguments checked, then `--startup`'s starts, or the
/// runs (side by side or sequential) and their report.
fn real_main(args: &Args) -> Result<(), String> {
    check(args)?;
    let b = bins(args)?;
    let machine = machine();
    let load_start = loadavg();
    let ns: Vec<&str> = if args.two_arms {
        vec!["/left_arm", "/right_arm"]
    } else {
        vec!["/bench"]
    };
    if args.startup > 0 {
        return startups(args, &b, &machine, &load_start);
    }
    let runs = runs(&ns, args, &b)?;
    report(&runs, args, &ns, &machine, &load_start);
    if args.count_alloc {
        alloc_table(&runs, &ns, &b);
    }
    Ok(())
}

/// The rate, slice and settle in their ranges.
fn check(args: &Args) -> Result<(), String> {
    if !(args.rate > 0.0 && args.rate <= 20000.0) {
        return Err(format!("--rate {} out of (0, 20000]", args.rate));
    }
    if !(args.slice >= 1.5
        && args.slice <= 60.0
        && args.settle >= 0.0
        && args.settle < args.slice - 1.0)
    {
        return Err(format!(
            "--slice {} must be in [1.5, 60] s and --settle {} in [0, slice - 1) s (a slice holds a whole 1 s interval of the own time)",
            args.slice, args.settle
        ));
    }
    Ok(())
}

/// `--startup`: the starts, a line each on stderr, and their table.
fn startups(args: &Args, b: &Bins, machine: &str, load_start: &str) -> Result<(), String> {
    let mut rows = Vec::new();
    for i in 0..args.startup {
        let s = startup(args, b)?;
        eprintln!(
            "start {}: first twist {:.0} ms, first echo {:.0} ms, goal accepted {:.0} ms ({} refused before)",
            i + 1,
            s.first_twist_ms,
            s.first_echo_ms,
            s.goal_accepted_ms,
            s.refused
        );
        rows.push(s);
    }
    let col = |f: &dyn Fn(&Startup) -> f64| {
        let v: Vec<f64> = rows.iter().map(f).collect();
        let lo = v.iter().copied().fold(f64::NAN, f64::min);
        let hi = v.iter().copied().fold(f64::NAN, f64::max);
        format!("{:.0} ({:.0}-{:.0})", median(&v), lo, hi)
    };
    println!(
        "\nStart-up of the node with the peer running (wrench at {:.0} Hz, poses at 100 Hz), {} starts; {machine}; load average at start {load_start}, at end {}: median (min-max) [ms] from spawn\n",
        args.rate,
        rows.len(),
        loadavg()
    );
    println!("| first twist (idle heartbeat) | first echo of a wrench | first goal accepted |");
    println!("|---|---|---|");
    println!(
        "| {} | {} | {} |",
        col(&|s| s.first_twist_ms),
        col(&|s| s.first_echo_ms),
        col(&|s| s.goal_accepted_ms)
    );
    Ok(())
}

/// The targets of round `k`, in their order (ABBA; the node alone with
/// `--count-alloc`).
fn kinds_of(args: &Args, k: usize) -> Vec<Kind> {
    if args.count_alloc {
        vec![Kind::Node]
    } else if k.is_multiple_of(2) {
        vec![Kind::Node, Kind::Relay]
    } else {
        vec![Kind::Relay, Kind::Node]
    }
}

/// Every run (or slice), each with its progress line on stderr.
fn runs(ns: &[&str], args: &Args, b: &Bins) -> Result<Vec<run::Run>, String> {
    if args.interleaved() {
        let runs = interleaved(ns, args, b)?;
        runs.iter().for_each(|r| progress(r, args));
        Ok(runs)
    } else {
        let mut runs = Vec::new();
        for k in 0..args.rounds() {
            for kind in kinds_of(args, k) {
                let r = run(kind, k, ns, args, b)?;
                progress(&r, args);
                runs.push(r);
            }
        }
        Ok(runs)
    }
}

/// `--count-alloc`: the allocations per sample, per run and arm.
fn alloc_table(runs: &[run::Run], ns: &[&str], b: &Bins) {
    println!(
        "\nAllocations per wrench sample, node built with --features count-alloc, over each measured window:\n"
    );
    println!(
        "| round | arm | per-sample path (loop thread) | of which DDS writes | process-wide (all threads) |"
    );
    println!("|---|---|---|---|---|");
    for r in runs {
        for (i, a) in r.alloc.iter().enumerate() {
            match a {
                Some([p, d, all]) => println!(
                    "| {} | {} | {p:.2} | {d:.2} | {all:.2} |",
                    r.round + 1,
                    ns[i]
                ),
                None => println!(
                    "| {} | {} | no count-alloc lines: is {} built with --features count-alloc? | | |",
                    r.round + 1,
                    ns[i],
                    b.node.display()
                ),
            }
        }
    }
}
