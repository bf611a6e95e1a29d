//! The targets: the node or the relay per arm, their binaries, starting and stopping them.

use crate::Args;
use crate::clock::now_ns;
use compliant_pivot::instrument::alloc_count;
use compliant_pivot::sample_time::{self, Summary};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Kind {
    Node,
    Relay,
}

impl Kind {
    pub(crate) fn label(self) -> &'static str {
        match self {
            Kind::Node => "compliant_pivot node",
            Kind::Relay => "bare ros2-client relay",
        }
    }
}

/// A side's name in the report; `calibrate`: the relay is in the node's place.
pub(crate) fn label(kind: Kind, calibrate: bool) -> &'static str {
    match kind {
        Kind::Node if calibrate => "bare relay in the node's place (A/A)",
        k => k.label(),
    }
}

/// One arm: one target process and its topics.
#[derive(Debug, Clone)]
pub(crate) struct Arm {
    pub(crate) ns: String,
    pub(crate) wrench: String,
    pub(crate) twist: String,
    /// Pose topics: the node's, and the relay's, which takes them and drops
    /// them, so that the peer sends the same traffic to both.
    pub(crate) poses: Option<(String, String)>,
    /// The node's action (the node only).
    pub(crate) action: Option<String>,
    pub(crate) argv: Vec<String>,
}

pub(crate) fn arm(kind: Kind, ns: &str, bins: &Bins) -> Arm {
    let base = match kind {
        Kind::Node => format!("{ns}/compliant_pivot"),
        Kind::Relay => format!("{ns}/relay"),
    };
    let topic = |t: &str| format!("{base}/{t}");
    let (wrench, twist) = (topic("wrench"), topic("cmd_twist"));
    let (ee, surface) = (topic("ee_pose"), topic("surface_pose"));
    let argv = if kind == Kind::Node && !bins.calibrate {
        vec![
            bins.node.display().to_string(),
            "--ros-args".into(),
            "-r".into(),
            format!("__ns:={ns}"),
        ]
    } else {
        // The relay; in the node's place (`--calibrate`) on the node's
        // topics, so the peer is as for the node.
        vec![
            bins.relay.display().to_string(),
            wrench.clone(),
            twist.clone(),
            "10".into(),
            ee.clone(),
            surface.clone(),
        ]
    };
    Arm {
        ns: ns.into(),
        wrench,
        twist,
        poses: Some((ee, surface)),
        action: (kind == Kind::Node).then(|| topic("manipulate")),
        argv,
    }
}

#[derive(Debug)]
pub(crate) struct Bins {
    pub(crate) node: PathBuf,
    pub(crate) relay: PathBuf,
    /// The relay in the node's place too (`--calibrate`).
    pub(crate) calibrate: bool,
}

pub(crate) fn bins(args: &Args) -> Result<Bins, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    // target/<profile>/examples/load_gen
    let profile = exe
        .parent()
        .and_then(Path::parent)
        .ok_or("where am I?")?
        .to_path_buf();
    let (default_node, default_relay) = if args.count_alloc {
        ("compliant_pivot-count-alloc", "examples/relay")
    } else if args.phases {
        ("compliant_pivot-phases", "examples/relay-phases")
    } else {
        ("compliant_pivot", "examples/relay")
    };
    let b = Bins {
        node: args
            .node_bin
            .clone()
            .unwrap_or_else(|| profile.join(default_node)),
        relay: args
            .relay_bin
            .clone()
            .unwrap_or_else(|| profile.join(default_relay)),
        calibrate: args.calibrate,
    };
    let phases_build = "cargo build --release --features sample-phases --bin compliant_pivot --example relay && cp target/release/compliant_pivot target/release/compliant_pivot-phases && cp target/release/examples/relay target/release/examples/relay-phases && cargo build --release --bin compliant_pivot --example relay";
    for (p, how) in [
        (
            &b.node,
            if args.count_alloc {
                "cargo build --release --features count-alloc --bin compliant_pivot && cp target/release/compliant_pivot target/release/compliant_pivot-count-alloc && cargo build --release --bin compliant_pivot"
            } else if args.phases {
                phases_build
            } else {
                "cargo build --release --bin compliant_pivot"
            },
        ),
        (
            &b.relay,
            if args.phases {
                phases_build
            } else {
                "cargo build --release --example relay"
            },
        ),
    ] {
        if !p.exists() {
            return Err(format!("{} missing: {how}", p.display()));
        }
    }
    Ok(b)
}

/// A started target process; its stderr is echoed (prefixed), the node's
/// count-alloc lines and the relay's sample-time lines kept, the
/// sample-phases lines printed to stdout.
pub(crate) struct Target {
    pub(crate) child: Child,
    pub(crate) spawned_ns: i64,
    pub(crate) alloc: Arc<Mutex<Option<[u64; 4]>>>,
    /// The relay's own time per sample, a summary a second, stamped when read.
    pub(crate) own: Arc<Mutex<Vec<(i64, Summary)>>>,
}

pub(crate) fn spawn(a: &Arm, domain: u16, args: &Args) -> Result<Target, String> {
    let rust_log = if args.count_alloc {
        "warn,ros2_client::service::wrappers=error,compliant_pivot::alloc=info"
    } else if args.phases {
        "warn,ros2_client::service::wrappers=error,compliant_pivot::phases=info"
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
    let own = Arc::new(Mutex::new(Vec::new()));
    let stderr = child.stderr.take().expect("piped");
    let (keep, keep_own, ns) = (alloc.clone(), own.clone(), a.ns.clone());
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(c) = alloc_count::parse_line(&line) {
                *keep.lock().unwrap() = Some(c);
            } else if let Some(s) = sample_time::parse_line(&line) {
                keep_own.lock().unwrap().push((now_ns(), s));
            } else if let Some(at) = line.find(" sample phases: ") {
                // From the target's name on: the node's line has a log prefix.
                let who = line[..at].rfind(' ').map_or(0, |i| i + 1);
                println!("  [{ns}] {}", &line[who..]);
            } else {
                eprintln!("  [{ns}] {line}");
            }
        }
    });
    Ok(Target {
        child,
        spawned_ns,
        alloc,
        own,
    })
}

pub(crate) fn stop(t: &mut Target) {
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
