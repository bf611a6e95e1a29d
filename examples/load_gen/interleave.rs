//! The interleaved run: node and relay side by side, driven in turn.
//!
//! Both targets run for the whole invocation, each on its own private domain
//! with its own peer participant; one sender thread drives one of them at a
//! time, in slices of `--slice` seconds in the order node, relay, relay,
//! node, ... (ABBA). A round is a pair of adjacent slices, so the two sides
//! of a difference are seconds apart, not the half-minute of a sequential
//! round: this VM's speed wanders by ±15 % over a minute, which moved a
//! sequential round's p99 by ±50 µs when both sides ran the same relay
//! (`--calibrate`). The first `--settle` seconds of a slice are left out (the
//! target wakes from idle, and its poses arrive with its first tick). The
//! idle target costs about 1 % of a core (its 100 Hz wakes; node and relay
//! alike), during the other's slices.

use crate::Args;
use crate::clock::now_ns;
use crate::diagnostics::split;
use crate::domain::{Domain, reserve_domain};
use crate::feeder::{ORDER, Sent, Turns, sender};
use crate::own_time::over_slice;
use crate::peer::{ArmPubs, Peer, peer};
use crate::proc_stat::{cpu_ns, loadavg, peak_rss_mb};
use crate::receiver::{Firsts, Received, receiver};
use crate::run::{Run, alive, own_times};
use crate::stats::latency;
use crate::target::{Arm, Bins, Kind, Target, arm, spawn, stop};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The two sides, in the order of `feeder::ORDER`'s indices.
const KINDS: [Kind; 2] = [Kind::Node, Kind::Relay];

/// One side: its domain, peer, receiver and target processes.
struct Side {
    kind: Kind,
    domain: Domain,
    arms: Vec<Arm>,
    _peer: Peer,
    firsts: Arc<Firsts>,
    stop_recv: Arc<AtomicBool>,
    recv: Option<JoinHandle<Received>>,
    targets: Vec<Target>,
}

/// A measured slice: its target, window [ns, wall clock] and CPU [ns] per process.
struct Slice {
    side: usize,
    round: usize,
    t0: i64,
    t1: i64,
    cpu_ns: Vec<Option<(u64, u64)>>,
    load: String,
}

/// `args.rounds()` pairs of slices; one `Run` per slice (`round` = its pair).
pub(crate) fn interleaved(ns: &[&str], args: &Args, b: &Bins) -> Result<Vec<Run>, String> {
    let slice_ns = (args.slice * 1e9) as i64;
    let settle_ns = (args.settle * 1e9) as i64;
    let mut sides = Vec::new();
    let mut sets = Vec::new();
    for kind in KINDS {
        let (side, pubs) = side(kind, ns, b)?;
        sets.push(pubs);
        sides.push(side);
    }
    let t0_ns = now_ns();
    let turns = Turns::Slices { t0_ns, slice_ns };
    let stop_send = Arc::new(AtomicBool::new(false));
    let (rate, s) = (args.rate, stop_send.clone());
    let send = std::thread::spawn(move || sender(sets, rate, turns, s));
    std::thread::sleep(Duration::from_millis(200));
    let result = spawn_targets(&mut sides, args)
        .and_then(|()| measure(&mut sides, t0_ns, slice_ns, settle_ns, args));
    let rss = peak_rss(&sides);
    let (sent, received) = wind_down(&mut sides, send, &stop_send)?;
    let slices = result?;
    Ok(slices
        .iter()
        .map(|sl| {
            let i = sl.side;
            slice_run(sl, &sides[i], &sent[i], &received[i], &rss[i])
        })
        .collect())
}

/// One side of `kind` with an arm per namespace: its domain, its peer and
/// receiver thread (no targets yet), and its peer's publishers for the sender.
fn side(kind: Kind, ns: &[&str], b: &Bins) -> Result<(Side, Vec<ArmPubs>), String> {
    let domain = reserve_domain()?;
    let arms: Vec<Arm> = ns.iter().map(|n| arm(kind, n, b)).collect();
    let (peer, pubs, subs, diag) = peer(domain.id, &arms)?;
    let firsts = Arc::new(Firsts {
        any: arms.iter().map(|_| AtomicI64::new(0)).collect(),
        echo: arms.iter().map(|_| AtomicI64::new(0)).collect(),
    });
    let stop_recv = Arc::new(AtomicBool::new(false));
    let (f, s) = (firsts.clone(), stop_recv.clone());
    let wrenches: Vec<String> = arms.iter().map(|a| a.wrench.clone()).collect();
    let recv = std::thread::spawn(move || receiver(subs, diag, wrenches, f, s));
    let side = Side {
        kind,
        domain,
        arms,
        _peer: peer,
        firsts,
        stop_recv,
        recv: Some(recv),
        targets: Vec::new(),
    };
    Ok((side, pubs))
}

/// Start every side's targets, side by side, until one fails to start.
fn spawn_targets(sides: &mut [Side], args: &Args) -> Result<(), String> {
    for side in sides.iter_mut() {
        for a in &side.arms {
            side.targets.push(spawn(a, side.domain.id, args)?);
        }
    }
    Ok(())
}

/// The peak RSS [MB] of each side's targets (NaN when unknown).
fn peak_rss(sides: &[Side]) -> Vec<Vec<f64>> {
    sides
        .iter()
        .map(|s| {
            s.targets
                .iter()
                .map(|t| peak_rss_mb(t.child.id()).unwrap_or(f64::NAN))
                .collect()
        })
        .collect()
}

/// Stop the targets, then the sender, then (after the last echoes) the
/// receivers: the stamps sent and what was received, per side.
fn wind_down(
    sides: &mut [Side],
    send: JoinHandle<Sent>,
    stop_send: &AtomicBool,
) -> Result<(Sent, Vec<Received>), String> {
    for side in sides.iter_mut() {
        for t in &mut side.targets {
            stop(t);
        }
    }
    stop_send.store(true, Ordering::Relaxed);
    let sent = send.join().map_err(|_| "sender panicked")?;
    std::thread::sleep(Duration::from_millis(100));
    let mut received = Vec::new();
    for side in sides.iter_mut() {
        side.stop_recv.store(true, Ordering::Relaxed);
        let r = side.recv.take().expect("joined once");
        received.push(r.join().map_err(|_| "receiver panicked")?);
    }
    Ok((sent, received))
}

/// A measured slice's `Run`: `s` the stamps its side sent per arm, `r` what
/// its side received, `rss` its side's peak RSS per process.
fn slice_run(sl: &Slice, side: &Side, s: &[Vec<i64>], r: &Received, rss: &[f64]) -> Run {
    let own = own_times(side.kind, &r.diag, &side.targets, |s| {
        over_slice(s, sl.t0, sl.t1)
    });
    let secs = (sl.t1 - sl.t0) as f64 / 1e9;
    Run {
        kind: side.kind,
        round: sl.round,
        domain: side.domain.id,
        arms: s
            .iter()
            .zip(&r.twists)
            .map(|(s, g)| latency(s, g, sl.t0, sl.t1))
            .collect(),
        pooled: latency(&s.concat(), &r.twists.concat(), sl.t0, sl.t1),
        cpu: sl
            .cpu_ns
            .iter()
            .map(|c| c.map_or(f64::NAN, |(a, b)| 100.0 * (b - a) as f64 / 1e9 / secs))
            .collect(),
        rss_mb: rss.to_vec(),
        // A side's first wrench waits for its first slice: the
        // start-up is `--startup`'s, or a sequential run's.
        first_twist_ms: vec![f64::NAN; s.len()],
        first_echo_ms: vec![f64::NAN; s.len()],
        alloc: side.targets.iter().map(|_| None).collect(),
        splits: s
            .iter()
            .zip(&r.twists)
            .zip(&r.diag)
            .map(|((s, g), d)| split(s, g, d, sl.t0, sl.t1))
            .collect(),
        own,
        load: sl.load.clone(),
    }
}

/// The first slice to measure at `now` [ns]: the next one that starts an
/// ABBA group (a slice under way is not whole).
fn first_group(now: i64, t0: i64, slice: i64) -> i64 {
    let next = (now - t0).max(0) / slice + 1;
    (next + 3) / 4 * 4
}

/// Sleep until the wall clock reads `t` [ns].
fn sleep_until(t: i64) {
    let d = t - now_ns();
    if d > 0 {
        std::thread::sleep(Duration::from_nanos(d as u64));
    }
}

fn measure(
    sides: &mut [Side],
    t0_ns: i64,
    slice_ns: i64,
    settle_ns: i64,
    args: &Args,
) -> Result<Vec<Slice>, String> {
    let until = now_ns() + 60_000_000_000;
    while sides
        .iter()
        .any(|s| s.firsts.echo.iter().any(|e| e.load(Ordering::Relaxed) == 0))
    {
        for s in sides.iter_mut() {
            alive(&mut s.targets)?;
        }
        if now_ns() > until {
            return Err("no echo from both sides within 60 s".into());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_secs_f64(args.warmup));
    let j0 = first_group(now_ns(), t0_ns, slice_ns);
    let mut slices = Vec::new();
    for j in j0..j0 + 2 * args.rounds() as i64 {
        let side = ORDER[(j % 4) as usize];
        let (a, b) = (t0_ns + j * slice_ns + settle_ns, t0_ns + (j + 1) * slice_ns);
        sleep_until(a);
        let c0: Vec<Option<u64>> = sides[side]
            .targets
            .iter()
            .map(|t| cpu_ns(t.child.id()))
            .collect();
        sleep_until(b);
        let cpu = sides[side]
            .targets
            .iter()
            .zip(c0)
            .map(|(t, c0)| Some((c0?, cpu_ns(t.child.id())?)))
            .collect();
        for s in sides.iter_mut() {
            alive(&mut s.targets)?;
        }
        slices.push(Slice {
            side,
            round: ((j - j0) / 2) as usize,
            t0: a,
            t1: b,
            cpu_ns: cpu,
            load: loadavg(),
        });
    }
    // In-flight echoes of the last slice's last samples.
    std::thread::sleep(Duration::from_millis(500));
    Ok(slices)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measuring_starts_at_the_next_whole_abba_group() {
        let s = 10;
        assert_eq!(first_group(0, 0, s), 4, "slice 0 is under way");
        assert_eq!(first_group(39, 0, s), 4);
        assert_eq!(first_group(40, 0, s), 8, "slice 4 has begun");
        assert_eq!(first_group(1000 + 75, 1000, s), 8);
        assert_eq!(ORDER[(first_group(123_456, 7, 5) % 4) as usize], 0);
    }
}
