//! The report: the summary and per-run tables, the loss split, node minus relay.

use crate::Args;
use crate::clock::now_ns;
use crate::own_time::WindowTimes;
use crate::proc_stat::loadavg;
use crate::run::Run;
use crate::stats::{bootstrap, median};
use crate::target::{Kind, label};

pub(crate) fn fmt(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0}")
    } else {
        "-".into()
    }
}

fn summary_row(label: &str, runs: &[&Run]) -> String {
    let p = |f: &dyn Fn(&Run) -> f64| median(&runs.iter().map(|r| f(r)).collect::<Vec<_>>());
    let sent: usize = runs.iter().map(|r| r.pooled.sent).sum();
    let lost: usize = runs.iter().map(|r| r.pooled.lost).sum();
    let other: usize = runs.iter().map(|r| r.pooled.other).sum();
    let max = runs.iter().map(|r| r.pooled.max).fold(f64::NAN, f64::max);
    let cpu = p(&|r| r.cpu.iter().sum::<f64>() / r.cpu.len() as f64);
    let rss = runs
        .iter()
        .flat_map(|r| r.rss_mb.iter().copied())
        .fold(f64::NAN, f64::max);
    let twist = p(&|r| median(&r.first_twist_ms));
    let echo = p(&|r| median(&r.first_echo_ms));
    format!(
        "| {label} | {sent} | {lost} | {other} | {} | {} | {} | {} | {cpu:.1} | {rss:.1} | {} / {} |",
        fmt(p(&|r| r.pooled.p50)),
        fmt(p(&|r| r.pooled.p99)),
        fmt(p(&|r| r.pooled.p999)),
        fmt(max),
        fmt(twist),
        fmt(echo),
    )
}

/// The whole report on stdout: the summary, the per-run tables, the loss
/// split and the own times when there are any, node minus relay.
pub(crate) fn report(runs: &[Run], args: &Args, ns: &[&str], machine: &str, load_start: &str) {
    title(args, ns.len(), machine, load_start);
    summary_table(runs, args, ns.len());
    per_run_table(runs, args, ns);
    if runs.iter().any(|r| r.splits.iter().any(Option::is_some)) {
        loss_table(runs, ns);
    }
    if runs.iter().any(|r| r.own.iter().any(Option::is_some)) {
        own_time_table(runs, args, ns);
    }
    node_minus_relay(runs, args);
}

fn plural(n: usize) -> &'static str {
    if n > 1 { "s" } else { "" }
}

/// How the targets were driven: side by side in slices, or sequentially.
fn how(args: &Args) -> String {
    let rounds = args.rounds();
    if args.interleaved() {
        format!(
            "node and relay side by side, driven in turn in slices of {:.1} s (node, relay, relay, node, ...), the first {:.2} s of each left out; {rounds} round{} (pairs of slices) after {:.0} s warm-up",
            args.slice,
            args.settle,
            plural(rounds),
            args.warmup
        )
    } else {
        format!(
            "{rounds} round{} x {:.0} s measured per target after {:.0} s warm-up, node and relay alternated",
            plural(rounds),
            args.seconds,
            args.warmup
        )
    }
}

/// The report's first line: what was measured, how, on what machine.
fn title(args: &Args, arms: usize, machine: &str, load_start: &str) {
    let how = how(args);
    println!(
        "\nRound trip wrench -> twist, native peer (examples/load_gen/), {} arm{} at {:.0} Hz each; \
         {how}; medians over runs of each run's percentiles, sums of sent/lost; {machine}; load average at start {load_start}, at end {}.\n",
        arms,
        plural(arms),
        args.rate,
        loadavg(),
    );
}

/// One row per target over all its runs.
fn summary_table(runs: &[Run], args: &Args, arms: usize) {
    println!(
        "| target | sent | lost | other twists | p50 [us] | p99 [us] | p99.9 [us] | max [us] | CPU [% of a core, per process] | peak RSS [MB] | start-up to first twist / first echo [ms] |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for kind in [Kind::Node, Kind::Relay] {
        let rs: Vec<&Run> = runs.iter().filter(|r| r.kind == kind).collect();
        if !rs.is_empty() {
            let label = if arms > 1 {
                format!("{} x{arms}", label(kind, args.calibrate))
            } else {
                label(kind, args.calibrate).to_string()
            };
            println!("{}", summary_row(&label, &rs));
        }
    }
}

/// One row per run and arm.
fn per_run_table(runs: &[Run], args: &Args, ns: &[&str]) {
    println!("\nPer run:\n");
    println!(
        "| round | target | domain | arm | sent | lost | p50 [us] | p99 [us] | p99.9 [us] | max [us] | CPU [%] | peak RSS [MB] | load average |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in runs {
        for (i, l) in r.arms.iter().enumerate() {
            println!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {} |",
                r.round + 1,
                label(r.kind, args.calibrate),
                r.domain,
                ns[i],
                l.sent,
                l.lost,
                fmt(l.p50),
                fmt(l.p99),
                fmt(l.p999),
                fmt(l.max),
                r.cpu[i],
                r.rss_mb[i],
                r.load
            );
        }
    }
}

/// Where the node's lost samples went, per run and arm (the nodes' runs).
fn loss_table(runs: &[Run], ns: &[&str]) {
    println!(
        "\nWhere the node's lost samples went (its /diagnostics counters between the first and last diagnostics inside each window):\n"
    );
    println!(
        "| round | arm | interval [s] | lost before the node took them | twist writes dropped | published, not received |"
    );
    println!("|---|---|---|---|---|---|");
    for r in runs {
        for (i, sp) in r.splits.iter().enumerate() {
            if let Some(sp) = sp {
                println!(
                    "| {} | {} | {:.1} | {} | {} | {} |",
                    r.round + 1,
                    ns[i],
                    sp.seconds,
                    sp.lost_in,
                    sp.dropped_writes,
                    sp.lost_out
                );
            }
        }
    }
}

/// The targets' own time per sample, per run and arm.
fn own_time_table(runs: &[Run], args: &Args, ns: &[&str]) {
    println!(
        "\nOwn time per sample (wrench taken to twist written; the node's from its /diagnostics, the relay's from its stderr; medians over the window's 1 s intervals of each interval's p50 and p99, the worst interval's p99, the longest sample):\n"
    );
    println!(
        "| round | target | arm | intervals | p50 [us] | p99 [us] | worst p99 [us] | max [us] |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for r in runs {
        for (i, t) in r.own.iter().enumerate() {
            if let Some(t) = t {
                println!(
                    "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.0} |",
                    r.round + 1,
                    label(r.kind, args.calibrate),
                    ns[i],
                    t.intervals,
                    t.p50,
                    t.p99,
                    t.p99_worst,
                    t.max
                );
            }
        }
    }
}

/// The node's and the relay's run of each round that has both.
fn pairs(runs: &[Run], rounds: usize) -> Vec<(&Run, &Run)> {
    (0..rounds)
        .filter_map(|k| {
            let n = runs.iter().find(|r| r.round == k && r.kind == Kind::Node)?;
            let r = runs
                .iter()
                .find(|r| r.round == k && r.kind == Kind::Relay)?;
            Some((n, r))
        })
        .collect()
}

/// Node minus relay, paired by round: the latency percentiles and the own
/// times with their bootstrap intervals, and the CPU ratio.
fn node_minus_relay(runs: &[Run], args: &Args) {
    let pairs = pairs(runs, args.rounds());
    if pairs.is_empty() {
        return;
    }
    let seed = now_ns() as u64;
    println!(
        "\nNode minus relay over {} rounds (mean of the per-round differences, bootstrap 95 % interval over rounds, {} resamples):\n",
        pairs.len(),
        args.bootstrap
    );
    for (name, v) in difference_rows(&pairs) {
        let (m, lo, hi) = bootstrap(&v, args.bootstrap, seed);
        let each: Vec<String> = v.iter().map(|x| format!("{x:+.0}")).collect();
        let of = if v.len() < pairs.len() {
            format!(" ({} of the {} rounds)", v.len(), pairs.len())
        } else {
            String::new()
        };
        println!(
            "- {name}: {m:+.1} (95 % CI {lo:+.1} .. {hi:+.1}){of}; per round {}",
            each.join(", ")
        );
    }
    cpu_ratio(&pairs, args, seed);
}

/// The per-round differences, node minus relay, by row name: the pooled
/// percentiles, and the own times of the rounds that have them.
fn difference_rows(pairs: &[(&Run, &Run)]) -> Vec<(&'static str, Vec<f64>)> {
    let d =
        |f: &dyn Fn(&Run) -> f64| -> Vec<f64> { pairs.iter().map(|(n, r)| f(n) - f(r)).collect() };
    // The own times, averaged over the arms (every arm must have one).
    let own = |r: &Run, f: &dyn Fn(&WindowTimes) -> f64| -> Option<f64> {
        let v: Option<Vec<f64>> = r.own.iter().map(|t| t.as_ref().map(f)).collect();
        v.filter(|v| !v.is_empty())
            .map(|v| v.iter().sum::<f64>() / v.len() as f64)
    };
    let own_d = |f: &dyn Fn(&WindowTimes) -> f64| -> Vec<f64> {
        pairs
            .iter()
            .filter_map(|(n, r)| Some(own(n, f)? - own(r, f)?))
            .collect()
    };
    let mut rows = vec![
        ("p50 [us]", d(&|r| r.pooled.p50)),
        ("p99 [us]", d(&|r| r.pooled.p99)),
        ("p99.9 [us]", d(&|r| r.pooled.p999)),
    ];
    let (own50, own99) = (own_d(&|t| t.p50), own_d(&|t| t.p99));
    // Side by side, a slice holds one or two whole intervals: the rounds
    // where both sides have one.
    if !own99.is_empty() {
        rows.push(("own time per sample, p50 [us]", own50));
        rows.push(("own time per sample, p99 [us]", own99));
    }
    rows
}

/// The node's CPU over the relay's, per round, with its bootstrap interval.
fn cpu_ratio(pairs: &[(&Run, &Run)], args: &Args, seed: u64) {
    let ratio: Vec<f64> = pairs
        .iter()
        .map(|(n, r)| {
            let mean = |c: &[f64]| c.iter().sum::<f64>() / c.len() as f64;
            mean(&n.cpu) / mean(&r.cpu)
        })
        .collect();
    let (m, lo, hi) = bootstrap(&ratio, args.bootstrap, seed ^ 0x9e37);
    println!("- CPU node / relay: {m:.2}x (95 % CI {lo:.2} .. {hi:.2})");
}
