//! The DDS context and the QoS of every endpoint, in one place (the relay
//! example and the benchmarks use them too), and the resolved names of the
//! node's interface.

use crate::args::Names;
use compliant_pivot_core::params::{Config, PoseSource};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{Context, Name, QosProfile};

/// Sensor inputs: best effort, keep last `depth` (a best-effort reader also
/// takes from reliable writers).
pub fn sensor_qos(depth: usize) -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth })
}

/// Outputs: reliable, keep last 10. `WhenFull::Fail`: a reader that stops
/// acknowledging (killed without leaving) must not stall the control loop;
/// the message is dropped and counted instead.
pub fn output_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// Services (rmw's default): reliable, volatile, keep last 10.
pub fn service_qos() -> QosProfile {
    QosProfile::publisher_default()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// A latched topic (action status, `/tf_static`): transient local, keep last `depth`.
pub fn latched_qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth })
}

/// The resolved names of the node's interface, for endpoints, the log and diagnostics.
#[derive(Debug, Clone)]
pub struct Topics {
    pub wrench: String,
    pub ee_pose: String,
    pub surface_pose: String,
    pub tf: String,
    pub tf_static: String,
    pub clock: String,
    pub cmd_twist: String,
    pub object_pose: String,
    pub contact_wrench: String,
    pub state: String,
    pub markers: String,
    pub diagnostics: String,
    pub manipulate: String,
    pub tare: String,
    pub stop: String,
}

impl Topics {
    pub fn resolve(names: &Names) -> Result<Topics, String> {
        let r = |n: &str| names.resolve(n);
        Ok(Topics {
            wrench: r("~/wrench")?,
            ee_pose: r("~/ee_pose")?,
            surface_pose: r("~/surface_pose")?,
            tf: r("/tf")?,
            tf_static: r("/tf_static")?,
            clock: r("/clock")?,
            cmd_twist: r("~/cmd_twist")?,
            object_pose: r("~/object_pose")?,
            contact_wrench: r("~/contact_wrench")?,
            state: r("~/state")?,
            markers: r("~/markers")?,
            diagnostics: r("/diagnostics")?,
            manipulate: r("~/manipulate")?,
            tare: r("~/tare")?,
            stop: r("~/stop")?,
        })
    }
}

/// A ros2-client name from a resolved full name.
pub fn name(full: &str) -> Result<Name, String> {
    Name::parse(full).map_err(|e| format!("name '{full}': {e:?}"))
}

/// Where the DDS participant may talk: loopback only when
/// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (or the older `ROS_LOCALHOST_ONLY=1`).
pub fn localhost_only() -> bool {
    let range = std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").unwrap_or_default();
    let legacy = std::env::var("ROS_LOCALHOST_ONLY").unwrap_or_default();
    matches!(
        range.trim().to_ascii_uppercase().as_str(),
        "LOCALHOST" | "OFF"
    ) || legacy.trim() == "1"
}

/// `ROS_DOMAIN_ID`, 0 when unset or empty.
pub fn domain_id() -> Result<u16, String> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(format!("ROS_DOMAIN_ID='{s}' is not a domain id (0..232)")),
        },
    }
}

/// A ros2-client context on `ROS_DOMAIN_ID`, on loopback if asked.
pub fn make_context() -> Result<Context, String> {
    make_context_on(domain_id()?, localhost_only())
}

/// A ros2-client context on `domain`, on loopback only if `localhost` (the
/// load generator's: a private domain per run, whatever the environment says).
pub fn make_context_on(domain: u16, localhost: bool) -> Result<Context, String> {
    use ros2_client::dds::rustdds::DomainParticipantBuilder;
    let mut b = DomainParticipantBuilder::new(domain);
    if localhost {
        b = b.with_only_networks([std::net::IpAddr::from([127, 0, 0, 1])]);
    }
    let dp = b
        .build()
        .map_err(|e| format!("DDS participant on domain {domain}: {e:?}"))?;
    Context::from_domain_participant(dp).map_err(|e| format!("ROS 2 context: {e:?}"))
}

/// One line for the start-up log: the node, its domain and its interface.
pub fn describe(names: &Names, t: &Topics, c: &Config) -> String {
    let poses = match c.general.pose_source {
        PoseSource::Topics => format!(
            "ee_pose <- {}, surface_pose <- {}",
            t.ee_pose, t.surface_pose
        ),
        PoseSource::Tf => format!(
            "poses from {} + {} ({} -> {}, {} -> {})",
            t.tf,
            t.tf_static,
            c.frames.base,
            c.frames.end_effector,
            c.frames.base,
            c.frames.surface
        ),
    };
    format!(
        "node {} on domain {}{}: wrench <- {}, {poses}; cmd_twist -> {}, state -> {}, action {}, services {} {}",
        names.fqn(),
        domain_id().unwrap_or(0),
        if localhost_only() {
            " (loopback only)"
        } else {
            ""
        },
        t.wrench,
        t.cmd_twist,
        t.state,
        t.manipulate,
        t.tare,
        t.stop
    )
}
