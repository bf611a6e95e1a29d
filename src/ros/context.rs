//! The DDS context (domain, discovery range) and the QoS profiles of the
//! endpoints, in one place (the relay example and the benchmarks use them
//! too).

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
