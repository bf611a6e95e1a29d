//! One measured run of a target: peer, sender, receiver, the window, CPU, RSS and allocations.

use crate::Args;
use crate::clock::now_ns;
use crate::diagnostics::{DiagSnap, Split, split};
use crate::domain::reserve_domain;
use crate::feeder::{Sent, Turns, sender};
use crate::own_time::{WindowTimes, over_window};
use crate::peer::{ArmPubs, peer};
use crate::proc_stat::{clk_tck, cpu_ticks, loadavg, peak_rss_mb};
use crate::receiver::{Firsts, Received, receiver};
use crate::stats::{Latency, latency};
use crate::target::{Arm, Bins, Kind, Target, arm, spawn, stop};
use compliant_pivot::ros::msg::{DiagnosticArray, TwistStamped};
use compliant_pivot::sample_time::Summary;
use ros2_client::Subscription;
use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub(crate) struct Run {
    pub(crate) kind: Kind,
    pub(crate) round: usize,
    pub(crate) domain: u16,
    pub(crate) arms: Vec<Latency>,
    /// All arms together.
    pub(crate) pooled: Latency,
    /// Per process [% of one core].
    pub(crate) cpu: Vec<f64>,
    pub(crate) rss_mb: Vec<f64>,
    /// Spawn to first twist / first echo [ms], per arm.
    pub(crate) first_twist_ms: Vec<f64>,
    pub(crate) first_echo_ms: Vec<f64>,
    /// Per process: allocations per wrench over the window (path, dds_write, process).
    pub(crate) alloc: Vec<Option<[f64; 3]>>,
    /// Per arm: where the window's samples went (nodes only).
    pub(crate) splits: Vec<Option<Split>>,
    /// Per arm: the target's own time per sample over the window.
    pub(crate) own: Vec<Option<WindowTimes>>,
    pub(crate) load: String,
}

/// One measured run of `kind` in round `round`, an arm per namespace: the
/// peer and its threads first, then the targets, the window, and the run's
/// numbers over it.
pub(crate) fn run(
    kind: Kind,
    round: usize,
    ns: &[&str],
    args: &Args,
    b: &Bins,
) -> Result<Run, String> {
    let domain = reserve_domain()?;
    let arms: Vec<Arm> = ns.iter().map(|n| arm(kind, n, b)).collect();
    let (peer, pubs, subs, diag) = peer(domain.id, &arms)?;
    let th = Threads::start(&arms, pubs, subs, diag, args.rate);
    // The peer is up: the targets start now.
    std::thread::sleep(Duration::from_millis(200));
    let (mut targets, spawned) = spawn_targets(&arms, domain.id, args);
    let result = spawned.and_then(|()| measure(&mut targets, &th.firsts, args));
    for t in &mut targets {
        stop(t);
    }
    th.stop_send.store(true, Ordering::Relaxed);
    let sent = th
        .send
        .join()
        .map_err(|_| "sender panicked")?
        .swap_remove(0);
    std::thread::sleep(Duration::from_millis(100));
    th.stop_recv.store(true, Ordering::Relaxed);
    let received = th.recv.join().map_err(|_| "receiver panicked")?;
    drop(peer);
    let m = result?;
    Ok(window_run(
        kind, round, domain.id, &sent, &received, &targets, m,
    ))
}

/// The sender (one target, all arms) and receiver threads of a run, with
/// their stop flags and the receiver's first twist and echo per arm.
pub(crate) struct Threads {
    pub(crate) stop_send: Arc<AtomicBool>,
    pub(crate) stop_recv: Arc<AtomicBool>,
    pub(crate) firsts: Arc<Firsts>,
    pub(crate) send: JoinHandle<Sent>,
    pub(crate) recv: JoinHandle<Received>,
}

impl Threads {
    /// The sender at `rate` on `pubs`, then the receiver on `subs` and `diag`.
    pub(crate) fn start(
        arms: &[Arm],
        pubs: Vec<ArmPubs>,
        subs: Vec<Subscription<TwistStamped>>,
        diag: Option<Subscription<DiagnosticArray>>,
        rate: f64,
    ) -> Threads {
        let stop_send = Arc::new(AtomicBool::new(false));
        let stop_recv = Arc::new(AtomicBool::new(false));
        let firsts = Arc::new(Firsts {
            any: arms.iter().map(|_| AtomicI64::new(0)).collect(),
            echo: arms.iter().map(|_| AtomicI64::new(0)).collect(),
        });
        let s = stop_send.clone();
        let send = std::thread::spawn(move || sender(vec![pubs], rate, Turns::One, s));
        let (f, s) = (firsts.clone(), stop_recv.clone());
        let wrenches: Vec<String> = arms.iter().map(|a| a.wrench.clone()).collect();
        let recv = std::thread::spawn(move || receiver(subs, diag, wrenches, f, s));
        Threads {
            stop_send,
            stop_recv,
            firsts,
            send,
            recv,
        }
    }
}

/// A target per arm on `domain`: those that started, and the error of the
/// first that did not.
fn spawn_targets(arms: &[Arm], domain: u16, args: &Args) -> (Vec<Target>, Result<(), String>) {
    let mut targets = Vec::new();
    for a in arms {
        match spawn(a, domain, args) {
            Ok(t) => targets.push(t),
            Err(e) => return (targets, Err(e)),
        }
    }
    (targets, Ok(()))
}

/// The run's numbers over the window `m`: `sent` the stamps per arm,
/// `received` the twists and diagnostics per arm.
fn window_run(
    kind: Kind,
    round: usize,
    domain: u16,
    sent: &[Vec<i64>],
    received: &Received,
    targets: &[Target],
    m: Measured,
) -> Run {
    let Received { twists: got, diag } = received;
    let splits = sent
        .iter()
        .zip(got)
        .zip(diag)
        .map(|((s, g), d)| split(s, g, d, m.t0, m.t1))
        .collect();
    let own = own_times(kind, diag, targets, |s| over_window(s, m.t0, m.t1));
    let arms_lat: Vec<Latency> = sent
        .iter()
        .zip(got)
        .map(|(s, g)| latency(s, g, m.t0, m.t1))
        .collect();
    let all_sent: Vec<i64> = sent.concat();
    let all_got: Vec<(i64, i64)> = got.concat();
    let pooled = latency(&all_sent, &all_got, m.t0, m.t1);
    let (first_twist_ms, first_echo_ms) = first_ms(sent, got, targets);
    Run {
        kind,
        round,
        domain,
        arms: arms_lat,
        pooled,
        cpu: m.cpu,
        rss_mb: m.rss_mb,
        first_twist_ms,
        first_echo_ms,
        alloc: m.alloc,
        splits,
        own,
        load: m.load,
    }
}

/// The own time per arm over a window (`over`): the node's from its
/// `/diagnostics`, the relay's from its stderr lines.
pub(crate) fn own_times(
    kind: Kind,
    diag: &[Vec<DiagSnap>],
    targets: &[Target],
    over: impl Fn(&[(i64, Summary)]) -> Option<WindowTimes>,
) -> Vec<Option<WindowTimes>> {
    match kind {
        Kind::Node => diag
            .iter()
            .map(|d| over(&d.iter().map(|s| (s.stamp, s.own)).collect::<Vec<_>>()))
            .collect(),
        Kind::Relay => targets
            .iter()
            .map(|t| over(&t.own.lock().unwrap()))
            .collect(),
    }
}

/// Spawn to the first twist and to the first echo (the first receive of a
/// stamp that was sent) [ms], per arm: `sent` and `got` per arm, as the targets.
pub(crate) fn first_ms(
    sent: &[Vec<i64>],
    got: &[Vec<(i64, i64)>],
    targets: &[Target],
) -> (Vec<f64>, Vec<f64>) {
    let echo = sent
        .iter()
        .zip(got)
        .zip(targets)
        .map(|((s, g), t)| {
            let s: HashSet<i64> = s.iter().copied().collect();
            g.iter()
                .filter(|(stamp, _)| s.contains(stamp))
                .map(|(_, r)| *r)
                .min()
                .map_or(f64::NAN, |r| (r - t.spawned_ns) as f64 / 1e6)
        })
        .collect();
    let twist = got
        .iter()
        .zip(targets)
        .map(|(g, t)| {
            g.first()
                .map_or(f64::NAN, |(_, r)| (r - t.spawned_ns) as f64 / 1e6)
        })
        .collect();
    (twist, echo)
}

struct Measured {
    t0: i64,
    t1: i64,
    cpu: Vec<f64>,
    rss_mb: Vec<f64>,
    alloc: Vec<Option<[f64; 3]>>,
    load: String,
}

pub(crate) fn alive(targets: &mut [Target]) -> Result<(), String> {
    for t in targets.iter_mut() {
        if let Ok(Some(st)) = t.child.try_wait() {
            return Err(format!("target {} exited: {st}", t.child.id()));
        }
    }
    Ok(())
}

fn measure(targets: &mut [Target], firsts: &Firsts, args: &Args) -> Result<Measured, String> {
    let until = Instant::now() + Duration::from_secs(60);
    while firsts.echo.iter().any(|e| e.load(Ordering::Relaxed) == 0) {
        alive(targets)?;
        if Instant::now() > until {
            return Err("no echo within 60 s".into());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_secs_f64(args.warmup));
    let snap = |targets: &[Target]| -> Vec<(Option<u64>, Option<[u64; 4]>)> {
        targets
            .iter()
            .map(|t| (cpu_ticks(t.child.id()), *t.alloc.lock().unwrap()))
            .collect()
    };
    let (t0, w0, s0) = (now_ns(), Instant::now(), snap(targets));
    std::thread::sleep(Duration::from_secs_f64(args.seconds));
    let (t1, w1, s1) = (now_ns(), Instant::now(), snap(targets));
    let load = loadavg();
    let rss_mb = targets
        .iter()
        .map(|t| peak_rss_mb(t.child.id()).unwrap_or(f64::NAN))
        .collect();
    alive(targets)?;
    // In-flight echoes of the window's last samples.
    std::thread::sleep(Duration::from_millis(500));
    let secs = (w1 - w0).as_secs_f64();
    let cpu = s0
        .iter()
        .zip(&s1)
        .map(|((c0, _), (c1, _))| match (c0, c1) {
            (Some(a), Some(b)) => 100.0 * (b - a) as f64 / clk_tck() / secs,
            _ => f64::NAN,
        })
        .collect();
    let alloc = s0
        .iter()
        .zip(&s1)
        .map(|((_, a0), (_, a1))| match (a0, a1) {
            (Some(a), Some(b)) if b[0] > a[0] => {
                let n = (b[0] - a[0]) as f64;
                Some([
                    (b[1] - a[1]) as f64 / n,
                    (b[2] - a[2]) as f64 / n,
                    (b[3] - a[3]) as f64 / n,
                ])
            }
            _ => None,
        })
        .collect();
    Ok(Measured {
        t0,
        t1,
        cpu,
        rss_mb,
        alloc,
        load,
    })
}
