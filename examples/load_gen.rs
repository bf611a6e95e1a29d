//! The native load generator of the latency benchmark: round trips wrench in,
//! twist out through the compliant_pivot node against the bare ros2-client
//! relay (`examples/relay.rs`), with a Rust peer on both sides, so the peer is
//! not the noise (the rclpy peer of `scripts/bench_latency.py` is).
//!
//! ```text
//! cargo build --release --bin compliant_pivot --example relay --example load_gen
//! target/release/examples/load_gen [--rate 1000] [--seconds 10] [--rounds 3] [--two-arms]
//! target/release/examples/load_gen --startup 5          # start-up: first twist, first goal accepted
//! cargo build --release --features count-alloc --bin compliant_pivot
//! cp target/release/compliant_pivot target/release/compliant_pivot-count-alloc
//! cargo build --release --bin compliant_pivot            # the plain node again
//! target/release/examples/load_gen --count-alloc        # allocations per sample
//! ```
//!
//! One invocation runs the node and the relay alternately (node, relay, relay,
//! node, ...: ABBA pairs, `--rounds` pairs), each run on a private
//! `ROS_DOMAIN_ID` (reserved with the lock files of `scripts/cp_ros/env.py`,
//! so parallel test runs never share it) with
//! `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`. For each run the generator's
//! participant comes up first; then the target is started. One thread
//! publishes `WrenchStamped` at `--rate` (best effort, like a sensor driver),
//! each stamped with its wall-clock send time, and the end-effector and
//! surface poses at 100 Hz (so the node forms every sample and runs the whole
//! engine: estimator, controller, envelope; no goal, so the twist is the
//! idle zero twist, one per wrench); another thread takes the twists (which
//! carry the wrench's stamp) and records the receive time. After the first
//! echo and `--warmup` seconds, `--seconds` are measured: p50 / p99 / p99.9 /
//! max of the round trip, samples sent in the window and never echoed (lost),
//! the target's CPU (utime + stime of `/proc/<pid>/stat` over the window, in
//! % of one core) and peak RSS (`VmHWM`). Then node minus relay of p50 and
//! p99, the mean over rounds with a bootstrap 95 % interval over rounds.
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
//! second (src/alloc_count.rs).
//!
//! Counts and times only go to stdout; nothing here asserts a timing.

use clap::Parser;
use compliant_pivot::alloc_count;
use compliant_pivot::context::{self, latched_qos, output_qos, sensor_qos, service_qos};
use compliant_pivot::msg::*;
use ros2_client::action::{ActionClient, ActionClientQosPolicies};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::qos::History;
use ros2_client::{
    ActionTypeName, Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    ServiceMapping, Subscription,
};
use std::collections::{HashMap, HashSet};
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Parser, Debug, Clone)]
#[command(
    about = "Round-trip latency wrench -> twist: the node against the bare relay, native peer"
)]
struct Args {
    /// Wrench rate per arm [Hz].
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Measured seconds per run.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Seconds after the first echo before measuring.
    #[arg(long, default_value_t = 2.0)]
    warmup: f64,
    /// Rounds: each runs the node and the relay once (order alternating).
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// Two nodes (/left_arm, /right_arm) at once, against two relays.
    #[arg(long)]
    two_arms: bool,
    /// Only start-up: this many starts of the node (first twist, first echo, first goal accepted).
    #[arg(long, default_value_t = 0)]
    startup: usize,
    /// Only the node built with `--features count-alloc`: allocations per sample.
    #[arg(long)]
    count_alloc: bool,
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

// --- clocks and /proc ----------------------------------------------------------------

/// Wall-clock time [ns] (the stamps: the node checks them against its own clock).
fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// A send stamp: whole microseconds plus 1 ns, so a twist that echoes a
/// wrench is told from the node's own (heartbeat) twists while running; the
/// analysis matches stamps exactly.
fn marked(ns: i64) -> i64 {
    ns / 1000 * 1000 + 1
}

fn is_marked(ns: i64) -> bool {
    ns.rem_euclid(1000) == 1
}

/// utime + stime of a process (all its threads) [clock ticks].
fn cpu_ticks(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after = s.rsplit_once(')')?.1;
    let f: Vec<&str> = after.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

/// Peak resident set (`VmHWM`) [MB].
fn peak_rss_mb(pid: u32) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn clk_tck() -> f64 {
    // SAFETY: sysconf has no preconditions.
    (unsafe { libc::sysconf(libc::_SC_CLK_TCK) }) as f64
}

fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_default();
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let date = Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M UTC"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    format!("{date}, {cpus} CPUs, {model}")
}

// --- private domains -----------------------------------------------------------------

/// A ROS domain id held for a run: an exclusive lock on
/// `$TMPDIR/compliant_pivot_domains/<id>.lock`, as `cp_ros.env.reserved_domain`
/// takes it (released when dropped).
struct Domain {
    id: u16,
    _lock: File,
}

fn reserve_domain() -> Result<Domain, String> {
    let dir = std::env::temp_dir().join("compliant_pivot_domains");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    // Ids 1..=101 (the DDS ports of higher ones fall in the ephemeral range),
    // from a start that differs between processes.
    let start = (std::process::id() as u64 ^ now_ns() as u64) % 101;
    for k in 0..101u64 {
        let id = ((start + k) % 101 + 1) as u16;
        let f = File::create(dir.join(format!("{id}.lock"))).map_err(|e| e.to_string())?;
        use std::os::fd::AsRawFd;
        // SAFETY: a valid open descriptor.
        if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            return Ok(Domain { id, _lock: f });
        }
    }
    Err("no free ROS_DOMAIN_ID in 1..101".into())
}

// --- targets -------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Kind {
    Node,
    Relay,
}

impl Kind {
    fn label(self) -> &'static str {
        match self {
            Kind::Node => "compliant_pivot node",
            Kind::Relay => "bare ros2-client relay",
        }
    }
}

/// One arm: one target process and its topics.
#[derive(Debug, Clone)]
struct Arm {
    ns: String,
    wrench: String,
    twist: String,
    /// Pose topics (the node only).
    poses: Option<(String, String)>,
    action: Option<String>,
    argv: Vec<String>,
}

fn arm(kind: Kind, ns: &str, bins: &Bins) -> Arm {
    match kind {
        Kind::Node => {
            let base = format!("{ns}/compliant_pivot");
            Arm {
                ns: ns.into(),
                wrench: format!("{base}/wrench"),
                twist: format!("{base}/cmd_twist"),
                poses: Some((format!("{base}/ee_pose"), format!("{base}/surface_pose"))),
                action: Some(format!("{base}/manipulate")),
                argv: vec![
                    bins.node.display().to_string(),
                    "--ros-args".into(),
                    "-r".into(),
                    format!("__ns:={ns}"),
                ],
            }
        }
        Kind::Relay => {
            let (w, t) = (
                format!("{ns}/relay/wrench"),
                format!("{ns}/relay/cmd_twist"),
            );
            Arm {
                ns: ns.into(),
                wrench: w.clone(),
                twist: t.clone(),
                poses: None,
                action: None,
                argv: vec![bins.relay.display().to_string(), w, t],
            }
        }
    }
}

struct Bins {
    node: PathBuf,
    relay: PathBuf,
}

fn bins(args: &Args) -> Result<Bins, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    // target/<profile>/examples/load_gen
    let profile = exe
        .parent()
        .and_then(Path::parent)
        .ok_or("where am I?")?
        .to_path_buf();
    let default_node = if args.count_alloc {
        profile.join("compliant_pivot-count-alloc")
    } else {
        profile.join("compliant_pivot")
    };
    let b = Bins {
        node: args.node_bin.clone().unwrap_or(default_node),
        relay: args
            .relay_bin
            .clone()
            .unwrap_or_else(|| profile.join("examples/relay")),
    };
    for (p, how) in [
        (
            &b.node,
            if args.count_alloc {
                "cargo build --release --features count-alloc --bin compliant_pivot && cp target/release/compliant_pivot target/release/compliant_pivot-count-alloc && cargo build --release --bin compliant_pivot"
            } else {
                "cargo build --release --bin compliant_pivot"
            },
        ),
        (&b.relay, "cargo build --release --example relay"),
    ] {
        if !p.exists() {
            return Err(format!("{} missing: {how}", p.display()));
        }
    }
    Ok(b)
}

/// A started target process; its stderr is echoed (prefixed), and the
/// node's count-alloc lines are kept.
struct Target {
    child: Child,
    spawned_ns: i64,
    alloc: Arc<Mutex<Option<[u64; 4]>>>,
}

fn spawn(a: &Arm, domain: u16, count_alloc: bool) -> Result<Target, String> {
    let rust_log = if count_alloc {
        "warn,ros2_client::service::wrappers=error,compliant_pivot::alloc=info"
    } else {
        "warn,ros2_client::service::wrappers=error"
    };
    let spawned_ns = now_ns();
    let mut child = Command::new(&a.argv[0])
        .args(&a.argv[1..])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env("RUST_LOG", rust_log)
        .env(
            "ROS_DISTRO",
            std::env::var("ROS_DISTRO").unwrap_or_else(|_| "kilted".into()),
        )
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("{}: {e}", a.argv[0]))?;
    let alloc = Arc::new(Mutex::new(None));
    let stderr = child.stderr.take().expect("piped");
    let (keep, ns) = (alloc.clone(), a.ns.clone());
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(c) = alloc_count::parse_line(&line) {
                *keep.lock().unwrap() = Some(c);
            } else {
                eprintln!("  [{ns}] {line}");
            }
        }
    });
    Ok(Target {
        child,
        spawned_ns,
        alloc,
    })
}

fn stop(t: &mut Target) {
    // SAFETY: signalling our own child by its pid.
    unsafe { libc::kill(t.child.id() as i32, libc::SIGINT) };
    let until = Instant::now() + Duration::from_secs(10);
    while Instant::now() < until {
        if let Ok(Some(_)) = t.child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("  target {} ignored SIGINT: killed", t.child.id());
    let _ = t.child.kill();
    let _ = t.child.wait();
}

// --- the peer ------------------------------------------------------------------------

/// The generator's side of one run: its DDS participant and endpoints.
struct Peer {
    // Drop order: endpoints (moved into the threads), node, context.
    node: Node,
    _context: Context,
}

struct ArmPubs {
    wrench: Publisher<WrenchStamped>,
    poses: Option<(Publisher<PoseStamped>, Publisher<PoseStamped>)>,
}

/// The peer, its publishers per arm, its twist subscriptions per arm, and
/// `/diagnostics` when the targets are nodes.
type PeerParts = (
    Peer,
    Vec<ArmPubs>,
    Vec<Subscription<TwistStamped>>,
    Option<Subscription<DiagnosticArray>>,
);

type Manipulate = ActionClient<ManipulateGoal, ManipulateResult, ManipulateFeedback>;

fn peer(domain: u16, arms: &[Arm]) -> Result<PeerParts, String> {
    let context = context::make_context_on(domain, true)?;
    let mut node = context
        .new_node(
            NodeName::new("/", "load_gen").map_err(|e| e.to_string())?,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| format!("node: {e}"))?;
    let name = |n: &str| Name::parse(n).map_err(|e| format!("{n}: {e:?}"));
    // Sensor-like input (best effort), with room for a burst on this side:
    // with keep last 10, a 2.5 ms stall of this process's DDS thread at 4 kHz
    // would lose samples before they left; the twist read reliably, likewise.
    let in_qos = sensor_qos(1000);
    let twist_qos = output_qos().history(History::KeepLast { depth: 1000 });
    let mut pubs = Vec::new();
    let mut subs = Vec::new();
    for a in arms {
        let topic = |node: &mut Node, n: &str, ty: &'static str, q| {
            node.create_topic(&name(n)?, MessageTypeName::new("geometry_msgs", ty), q)
                .map_err(|e| format!("topic {n}: {e:?}"))
        };
        let wt = topic(&mut node, &a.wrench, "WrenchStamped", &in_qos)?;
        let wrench = node
            .create_publisher(&wt, Some(in_qos.clone()))
            .map_err(|e| format!("{e:?}"))?;
        let poses = match &a.poses {
            Some((ee, surface)) => {
                let et = topic(&mut node, ee, "PoseStamped", &in_qos)?;
                let st = topic(&mut node, surface, "PoseStamped", &in_qos)?;
                Some((
                    node.create_publisher(&et, Some(in_qos.clone()))
                        .map_err(|e| format!("{e:?}"))?,
                    node.create_publisher(&st, Some(in_qos.clone()))
                        .map_err(|e| format!("{e:?}"))?,
                ))
            }
            None => None,
        };
        pubs.push(ArmPubs { wrench, poses });
        let tt = topic(&mut node, &a.twist, "TwistStamped", &twist_qos)?;
        subs.push(
            node.create_subscription(&tt, Some(twist_qos.clone()))
                .map_err(|e| format!("{e:?}"))?,
        );
    }
    // The node's counters, to tell where samples are lost.
    let diag = if arms.iter().any(|a| a.poses.is_some()) {
        let q = output_qos().history(History::KeepLast { depth: 100 });
        let t = node
            .create_topic(
                &name("/diagnostics")?,
                MessageTypeName::new("diagnostic_msgs", "DiagnosticArray"),
                &q,
            )
            .map_err(|e| format!("topic /diagnostics: {e:?}"))?;
        Some(
            node.create_subscription(&t, Some(q))
                .map_err(|e| format!("{e:?}"))?,
        )
    } else {
        None
    };
    Ok((
        Peer {
            node,
            _context: context,
        },
        pubs,
        subs,
        diag,
    ))
}

fn action_client(p: &mut Peer, action: &str) -> Result<Manipulate, String> {
    p.node
        .create_action_client::<ManipulateGoal, ManipulateResult, ManipulateFeedback>(
            ServiceMapping::Enhanced,
            &Name::parse(action).map_err(|e| format!("{action}: {e:?}"))?,
            &ActionTypeName::new("compliant_pivot_msgs", "Manipulate"),
            ActionClientQosPolicies {
                goal_service: service_qos(),
                result_service: service_qos(),
                cancel_service: service_qos(),
                feedback_subscription: output_qos(),
                status_subscription: latched_qos(1),
            },
        )
        .map_err(|e| format!("action client {action}: {e:?}"))
}

/// The sender: wrench per arm at `rate`, poses at 100 Hz; returns the stamps sent per arm.
fn sender(pubs: Vec<ArmPubs>, rate: f64, stop: Arc<AtomicBool>) -> Vec<Vec<i64>> {
    // Timer slack 1 ns: sleeps end at their deadlines, not up to 50 us late.
    // SAFETY: prctl on this thread, no pointers.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1, 0, 0, 0) };
    let mut sent: Vec<Vec<i64>> = pubs.iter().map(|_| Vec::with_capacity(1 << 16)).collect();
    let mut w = WrenchStamped::default();
    w.header.frame_id = "l_force_torque_link".into();
    let pose = |z: f64, orientation| {
        let mut p = PoseStamped::default();
        p.header.frame_id = "base_link".into();
        p.pose.position.x = 0.6;
        p.pose.position.z = z;
        p.pose.orientation = orientation;
        p
    };
    // The tool frame of a real gripper, turned by pi about y: its -x (the
    // default angle axis) along the surface's t, so theta_e = 0.
    let tool = Quaternion {
        y: 1.0,
        w: 0.0,
        ..IDENTITY
    };
    let (mut ee, mut surface) = (pose(0.9, tool), pose(0.75, IDENTITY));
    let every = ((rate / 100.0).round() as u64).max(1);
    let period = 1.0 / rate;
    let mut start = Instant::now();
    let mut k: u64 = 0;
    let mut last = 0i64;
    while !stop.load(Ordering::Relaxed) {
        let deadline = start + Duration::from_secs_f64(k as f64 * period);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        } else if now - deadline > Duration::from_millis(50) {
            // Descheduled for long: start the schedule again, no burst.
            start = now;
            k = 0;
        }
        if k.is_multiple_of(every) {
            let t = Time::from_nanos(now_ns());
            ee.header.stamp = t;
            surface.header.stamp = t;
            for p in &pubs {
                if let Some((e, s)) = &p.poses {
                    let _ = e.publish(ee.clone());
                    let _ = s.publish(surface.clone());
                }
            }
        }
        for (p, log) in pubs.iter().zip(sent.iter_mut()) {
            let mut ns = marked(now_ns());
            if ns <= last {
                ns = last + 1000;
            }
            last = ns;
            w.header.stamp = Time::from_nanos(ns);
            let _ = p.wrench.publish(w.clone());
            log.push(ns);
        }
        k += 1;
    }
    sent
}

/// First twist and first echo [ns, wall clock] per arm, 0 until seen.
struct Firsts {
    any: Vec<AtomicI64>,
    echo: Vec<AtomicI64>,
}

/// The node's counters from one `/diagnostics` message.
#[derive(Debug, Clone, Copy)]
struct DiagSnap {
    /// Its stamp [ns, wall clock]: the counters hold everything until then.
    stamp: i64,
    /// Wrench samples the node took.
    received: u64,
    twists: u64,
    dropped_writes: u64,
}

/// The counters of the node whose wrench topic is `wrenches[i]`, if `a` is a node's diagnostics.
fn diag_snap(a: &DiagnosticArray, wrenches: &[String]) -> Option<(usize, DiagSnap)> {
    let kv = |key: &str| {
        a.status
            .iter()
            .flat_map(|s| s.values.iter())
            .find(|v| v.key == key)
            .map(|v| v.value.as_str())
    };
    let arm = wrenches
        .iter()
        .position(|w| Some(w.as_str()) == kv("wrench topic"))?;
    let n = |key| kv(key).and_then(|v| v.parse::<u64>().ok());
    Some((
        arm,
        DiagSnap {
            stamp: a.header.stamp.nanos(),
            received: n("wrench samples")?,
            twists: n("twists published")?,
            dropped_writes: n("writes dropped")?,
        },
    ))
}

/// What the receiver recorded.
struct Received {
    /// (stamp, receive time) of every twist, per arm.
    twists: Vec<Vec<(i64, i64)>>,
    /// The node's counters, per arm.
    diag: Vec<Vec<DiagSnap>>,
}

/// The receiver: every twist per arm, and the nodes' diagnostics.
fn receiver(
    mut subs: Vec<Subscription<TwistStamped>>,
    mut diag: Option<Subscription<DiagnosticArray>>,
    wrenches: Vec<String>,
    firsts: Arc<Firsts>,
    stop: Arc<AtomicBool>,
) -> Received {
    let mut poll = Poll::new().expect("poll");
    for (i, s) in subs.iter_mut().enumerate() {
        poll.registry()
            .register(s, Token(i), Interest::READABLE)
            .expect("register");
    }
    if let Some(d) = diag.as_mut() {
        poll.registry()
            .register(d, Token(1000), Interest::READABLE)
            .expect("register");
    }
    let mut snaps: Vec<Vec<DiagSnap>> = subs.iter().map(|_| Vec::new()).collect();
    let mut got: Vec<Vec<(i64, i64)>> = subs.iter().map(|_| Vec::with_capacity(1 << 16)).collect();
    let mut events = Events::with_capacity(8);
    while !stop.load(Ordering::Relaxed) {
        let _ = poll.poll(&mut events, Some(Duration::from_millis(5)));
        for (i, s) in subs.iter().enumerate() {
            while let Ok(Some((m, _))) = s.take() {
                let t = now_ns();
                let stamp = m.header.stamp.nanos();
                got[i].push((stamp, t));
                let _ = firsts.any[i].compare_exchange(0, t, Ordering::Relaxed, Ordering::Relaxed);
                if is_marked(stamp) {
                    let _ =
                        firsts.echo[i].compare_exchange(0, t, Ordering::Relaxed, Ordering::Relaxed);
                }
            }
        }
        if let Some(d) = &diag {
            while let Ok(Some((m, _))) = d.take() {
                if let Some((arm, snap)) = diag_snap(&m, &wrenches) {
                    snaps[arm].push(snap);
                }
            }
        }
    }
    Received {
        twists: got,
        diag: snaps,
    }
}

/// Where the samples of the window went, from the node's counters between
/// the first and the last diagnostics inside it.
#[derive(Debug, Clone, Copy, Default)]
struct Split {
    /// Sent and not taken by the node (lost on the way in: UDP, or the
    /// reader's keep-last history overwritten before the node took them).
    lost_in: i64,
    /// Twist writes the node's writer refused (its reliable window full).
    dropped_writes: i64,
    /// Published by the node and not received by the generator.
    lost_out: i64,
    /// The interval [s].
    seconds: f64,
}

fn split(sent: &[i64], got: &[(i64, i64)], snaps: &[DiagSnap], t0: i64, t1: i64) -> Option<Split> {
    let inside: Vec<&DiagSnap> = snaps
        .iter()
        .filter(|d| (t0..=t1).contains(&d.stamp))
        .collect();
    let (a, b) = (inside.first()?, inside.last()?);
    if b.stamp <= a.stamp {
        return None;
    }
    let range = a.stamp + 1..b.stamp + 1;
    let sent_ab = sent.iter().filter(|s| range.contains(s)).count() as i64;
    let sent_set: HashSet<i64> = sent.iter().copied().filter(|s| range.contains(s)).collect();
    let echoed: HashSet<i64> = got
        .iter()
        .map(|(s, _)| *s)
        .filter(|s| sent_set.contains(s))
        .collect();
    let received = (b.received - a.received) as i64;
    let twists = (b.twists - a.twists) as i64;
    Some(Split {
        lost_in: sent_ab - received,
        dropped_writes: (b.dropped_writes - a.dropped_writes) as i64,
        lost_out: twists - echoed.len() as i64,
        seconds: (b.stamp - a.stamp) as f64 / 1e9,
    })
}

// --- statistics ----------------------------------------------------------------------

/// Nearest-rank percentile of sorted values.
fn pct(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q / 100.0 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// Mean of `d` and a bootstrap 95 % interval of the mean (resampling the values).
fn bootstrap(d: &[f64], reps: usize, seed: u64) -> (f64, f64, f64) {
    if d.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let mut x = seed | 1;
    let mut next = || {
        // xorshift64*
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    let mut means: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            (0..d.len())
                .map(|_| d[(next() % d.len() as u64) as usize])
                .sum::<f64>()
                / d.len() as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    (mean, pct(&means, 2.5), pct(&means, 97.5))
}

#[derive(Debug, Clone, Default)]
struct Latency {
    sent: usize,
    lost: usize,
    /// Twists in the window echoing no sent wrench (the node's heartbeat after a stale wrench).
    other: usize,
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
}

fn latency(sent: &[i64], got: &[(i64, i64)], t0: i64, t1: i64) -> Latency {
    let all: HashSet<i64> = sent.iter().copied().collect();
    let mut echo: HashMap<i64, i64> = HashMap::with_capacity(got.len());
    let mut other = 0;
    for &(stamp, recv) in got {
        if all.contains(&stamp) {
            echo.entry(stamp).or_insert(recv);
        } else if (t0..t1).contains(&stamp) {
            other += 1;
        }
    }
    let window: Vec<i64> = sent
        .iter()
        .copied()
        .filter(|s| (t0..t1).contains(s))
        .collect();
    let mut lat: Vec<f64> = window
        .iter()
        .filter_map(|s| echo.get(s).map(|r| (r - s) as f64 / 1000.0))
        .collect();
    lat.sort_by(f64::total_cmp);
    Latency {
        sent: window.len(),
        lost: window.len() - lat.len(),
        other,
        p50: pct(&lat, 50.0),
        p99: pct(&lat, 99.0),
        p999: pct(&lat, 99.9),
        max: lat.last().copied().unwrap_or(f64::NAN),
    }
}

// --- one run -------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct Run {
    kind: Kind,
    round: usize,
    domain: u16,
    arms: Vec<Latency>,
    /// All arms together.
    pooled: Latency,
    /// Per process [% of one core].
    cpu: Vec<f64>,
    rss_mb: Vec<f64>,
    /// Spawn to first twist / first echo [ms], per arm.
    first_twist_ms: Vec<f64>,
    first_echo_ms: Vec<f64>,
    /// Per process: allocations per wrench over the window (path, dds_write, process).
    alloc: Vec<Option<[f64; 3]>>,
    /// Per arm: where the window's samples went (nodes only).
    splits: Vec<Option<Split>>,
    load: String,
}

fn run(kind: Kind, round: usize, ns: &[&str], args: &Args, b: &Bins) -> Result<Run, String> {
    let domain = reserve_domain()?;
    let arms: Vec<Arm> = ns.iter().map(|n| arm(kind, n, b)).collect();
    let (peer, pubs, subs, diag) = peer(domain.id, &arms)?;
    let stop_send = Arc::new(AtomicBool::new(false));
    let stop_recv = Arc::new(AtomicBool::new(false));
    let firsts = Arc::new(Firsts {
        any: arms.iter().map(|_| AtomicI64::new(0)).collect(),
        echo: arms.iter().map(|_| AtomicI64::new(0)).collect(),
    });
    let rate = args.rate;
    let s = stop_send.clone();
    let send = std::thread::spawn(move || sender(pubs, rate, s));
    let (f, s) = (firsts.clone(), stop_recv.clone());
    let wrenches: Vec<String> = arms.iter().map(|a| a.wrench.clone()).collect();
    let recv = std::thread::spawn(move || receiver(subs, diag, wrenches, f, s));
    // The peer is up: the targets start now.
    std::thread::sleep(Duration::from_millis(200));
    let mut targets = Vec::new();
    let mut result = Err(String::new());
    for a in &arms {
        match spawn(a, domain.id, args.count_alloc) {
            Ok(t) => targets.push(t),
            Err(e) => {
                result = Err(e);
                break;
            }
        }
    }
    if targets.len() == arms.len() {
        result = measure(&mut targets, &firsts, args);
    }
    for t in &mut targets {
        stop(t);
    }
    stop_send.store(true, Ordering::Relaxed);
    let sent = send.join().map_err(|_| "sender panicked")?;
    std::thread::sleep(Duration::from_millis(100));
    stop_recv.store(true, Ordering::Relaxed);
    let Received { twists: got, diag } = recv.join().map_err(|_| "receiver panicked")?;
    drop(peer);
    let m = result?;
    let splits = sent
        .iter()
        .zip(&got)
        .zip(&diag)
        .map(|((s, g), d)| split(s, g, d, m.t0, m.t1))
        .collect();
    let arms_lat: Vec<Latency> = sent
        .iter()
        .zip(&got)
        .map(|(s, g)| latency(s, g, m.t0, m.t1))
        .collect();
    let all_sent: Vec<i64> = sent.concat();
    let all_got: Vec<(i64, i64)> = got.concat();
    let pooled = latency(&all_sent, &all_got, m.t0, m.t1);
    // Exact first echo: the first receive of a stamp that was sent.
    let first_echo_ms = sent
        .iter()
        .zip(&got)
        .zip(&targets)
        .map(|((s, g), t)| {
            let s: HashSet<i64> = s.iter().copied().collect();
            g.iter()
                .filter(|(stamp, _)| s.contains(stamp))
                .map(|(_, r)| *r)
                .min()
                .map_or(f64::NAN, |r| (r - t.spawned_ns) as f64 / 1e6)
        })
        .collect();
    let first_twist_ms = got
        .iter()
        .zip(&targets)
        .map(|(g, t)| {
            g.first()
                .map_or(f64::NAN, |(_, r)| (r - t.spawned_ns) as f64 / 1e6)
        })
        .collect();
    Ok(Run {
        kind,
        round,
        domain: domain.id,
        arms: arms_lat,
        pooled,
        cpu: m.cpu,
        rss_mb: m.rss_mb,
        first_twist_ms,
        first_echo_ms,
        alloc: m.alloc,
        splits,
        load: m.load,
    })
}

struct Measured {
    t0: i64,
    t1: i64,
    cpu: Vec<f64>,
    rss_mb: Vec<f64>,
    alloc: Vec<Option<[f64; 3]>>,
    load: String,
}

fn alive(targets: &mut [Target]) -> Result<(), String> {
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

// --- start-up ------------------------------------------------------------------------

struct Startup {
    first_twist_ms: f64,
    first_echo_ms: f64,
    goal_accepted_ms: f64,
    refused: usize,
}

fn startup(args: &Args, b: &Bins) -> Result<Startup, String> {
    let domain = reserve_domain()?;
    let a = arm(Kind::Node, "/bench", b);
    let (mut peer, pubs, subs, diag) = peer(domain.id, std::slice::from_ref(&a))?;
    let client = action_client(&mut peer, a.action.as_deref().expect("node"))?;
    let stop_send = Arc::new(AtomicBool::new(false));
    let stop_recv = Arc::new(AtomicBool::new(false));
    let firsts = Arc::new(Firsts {
        any: vec![AtomicI64::new(0)],
        echo: vec![AtomicI64::new(0)],
    });
    let rate = args.rate;
    let s = stop_send.clone();
    let send = std::thread::spawn(move || sender(pubs, rate, s));
    let (f, s) = (firsts.clone(), stop_recv.clone());
    let wrenches = vec![a.wrench.clone()];
    let recv = std::thread::spawn(move || receiver(subs, diag, wrenches, f, s));
    std::thread::sleep(Duration::from_millis(200));
    let mut t = spawn(&a, domain.id, false)?;
    let goal = ManipulateGoal {
        mode: ManipulateGoal::MODE_REGULATE,
        approach: true,
        x_d: 0.0,
        theta_d: 0.0,
        f_d: -1.0,
        duration: 10.0,
    };
    let mut pending = Vec::new();
    let mut refused = 0;
    let mut accepted = None;
    let mut last_send: Option<Instant> = None;
    let until = Instant::now() + Duration::from_secs(60);
    let mut outcome = Ok(());
    while accepted.is_none() {
        if Instant::now() > until {
            outcome = Err("no goal accepted within 60 s".to_string());
            break;
        }
        if let Err(e) = alive(std::slice::from_mut(&mut t)) {
            outcome = Err(e);
            break;
        }
        if last_send.is_none_or(|l| l.elapsed() > Duration::from_millis(50)) {
            if let Ok((req, _)) = client.send_goal(goal.clone()) {
                pending.push(req);
            }
            last_send = Some(Instant::now());
        }
        while let Ok(Some((req, resp))) = client.goal_client().receive_response() {
            if !pending.contains(&req) {
                continue;
            }
            if resp.accepted {
                accepted = Some(now_ns());
            } else {
                refused += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    stop(&mut t);
    stop_send.store(true, Ordering::Relaxed);
    stop_recv.store(true, Ordering::Relaxed);
    let _ = send.join();
    let _ = recv.join();
    drop(client);
    drop(peer);
    outcome?;
    let ms = |ns: i64| {
        if ns == 0 {
            f64::NAN
        } else {
            (ns - t.spawned_ns) as f64 / 1e6
        }
    };
    Ok(Startup {
        first_twist_ms: ms(firsts.any[0].load(Ordering::Relaxed)),
        first_echo_ms: ms(firsts.echo[0].load(Ordering::Relaxed)),
        goal_accepted_ms: ms(accepted.unwrap_or(0)),
        refused,
    })
}

// --- reports -------------------------------------------------------------------------

fn fmt(x: f64) -> String {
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

fn report(runs: &[Run], args: &Args, ns: &[&str], machine: &str, load_start: &str) {
    let arms = ns.len();
    println!(
        "\nRound trip wrench -> twist, native peer (examples/load_gen.rs), {} arm{} at {:.0} Hz each; \
         {} round{} x {:.0} s measured per target after {:.0} s warm-up, node and relay alternated; \
         medians over runs of each run's percentiles, sums of sent/lost; {machine}; load average at start {load_start}, at end {}.\n",
        arms,
        if arms > 1 { "s" } else { "" },
        args.rate,
        args.rounds,
        if args.rounds > 1 { "s" } else { "" },
        args.seconds,
        args.warmup,
        loadavg(),
    );
    println!(
        "| target | sent | lost | other twists | p50 [us] | p99 [us] | p99.9 [us] | max [us] | CPU [% of a core, per process] | peak RSS [MB] | start-up to first twist / first echo [ms] |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for kind in [Kind::Node, Kind::Relay] {
        let rs: Vec<&Run> = runs.iter().filter(|r| r.kind == kind).collect();
        if !rs.is_empty() {
            let label = if arms > 1 {
                format!("{} x{arms}", kind.label())
            } else {
                kind.label().to_string()
            };
            println!("{}", summary_row(&label, &rs));
        }
    }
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
                r.kind.label(),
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
    if runs.iter().any(|r| r.splits.iter().any(Option::is_some)) {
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
    // Node minus relay, paired by round.
    let pairs: Vec<(&Run, &Run)> = (0..args.rounds)
        .filter_map(|k| {
            let n = runs.iter().find(|r| r.round == k && r.kind == Kind::Node)?;
            let r = runs
                .iter()
                .find(|r| r.round == k && r.kind == Kind::Relay)?;
            Some((n, r))
        })
        .collect();
    if pairs.is_empty() {
        return;
    }
    let seed = now_ns() as u64;
    println!(
        "\nNode minus relay over {} rounds (mean of the per-round differences, bootstrap 95 % interval over rounds, {} resamples):\n",
        pairs.len(),
        args.bootstrap
    );
    let d =
        |f: &dyn Fn(&Run) -> f64| -> Vec<f64> { pairs.iter().map(|(n, r)| f(n) - f(r)).collect() };
    for (name, v) in [
        ("p50 [us]", d(&|r| r.pooled.p50)),
        ("p99 [us]", d(&|r| r.pooled.p99)),
        ("p99.9 [us]", d(&|r| r.pooled.p999)),
    ] {
        let (m, lo, hi) = bootstrap(&v, args.bootstrap, seed);
        let each: Vec<String> = v.iter().map(|x| format!("{x:+.0}")).collect();
        println!(
            "- {name}: {m:+.1} (95 % CI {lo:+.1} .. {hi:+.1}); per round {}",
            each.join(", ")
        );
    }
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

fn real_main(args: &Args) -> Result<(), String> {
    if !(args.rate > 0.0 && args.rate <= 20000.0) {
        return Err(format!("--rate {} out of (0, 20000]", args.rate));
    }
    let b = bins(args)?;
    let machine = machine();
    let load_start = loadavg();
    let ns: Vec<&str> = if args.two_arms {
        vec!["/left_arm", "/right_arm"]
    } else {
        vec!["/bench"]
    };
    if args.startup > 0 {
        let mut rows = Vec::new();
        for i in 0..args.startup {
            let s = startup(args, &b)?;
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
        return Ok(());
    }
    let kinds_of = |k: usize| -> Vec<Kind> {
        if args.count_alloc {
            vec![Kind::Node]
        } else if k.is_multiple_of(2) {
            vec![Kind::Node, Kind::Relay]
        } else {
            vec![Kind::Relay, Kind::Node]
        }
    };
    let mut runs = Vec::new();
    for k in 0..args.rounds {
        for kind in kinds_of(k) {
            let r = run(kind, k, &ns, args, &b)?;
            eprintln!(
                "round {} {}: p50 {} us, p99 {} us, p99.9 {} us, max {} us, lost {} of {}, CPU {:?} %, load {}",
                k + 1,
                kind.label(),
                fmt(r.pooled.p50),
                fmt(r.pooled.p99),
                fmt(r.pooled.p999),
                fmt(r.pooled.max),
                r.pooled.lost,
                r.pooled.sent,
                r.cpu.iter().map(|c| format!("{c:.1}")).collect::<Vec<_>>(),
                r.load
            );
            runs.push(r);
        }
    }
    report(&runs, args, &ns, &machine, &load_start);
    if args.count_alloc {
        println!(
            "\nAllocations per wrench sample, node built with --features count-alloc, over each measured window:\n"
        );
        println!(
            "| round | arm | per-sample path (loop thread) | of which DDS writes | process-wide (all threads) |"
        );
        println!("|---|---|---|---|---|");
        for r in &runs {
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
    Ok(())
}
