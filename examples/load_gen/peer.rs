//! The generator's DDS participant: its publishers, twist and `/diagnostics` subscriptions, action client.

use crate::target::Arm;
use compliant_pivot::ros::context::{self, latched_qos, output_qos, sensor_qos, service_qos};
use compliant_pivot::ros::msg::*;
use ros2_client::action::{ActionClient, ActionClientQosPolicies};
use ros2_client::dds::rustdds::Topic;
use ros2_client::qos::History;
use ros2_client::{
    ActionTypeName, Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, ServiceMapping, Subscription,
};

/// The generator's side of one run: its DDS participant and endpoints.
pub(crate) struct Peer {
    // Drop order: endpoints (moved into the threads), node, context.
    node: Node,
    _context: Context,
}

pub(crate) struct ArmPubs {
    pub(crate) wrench: Publisher<WrenchStamped>,
    pub(crate) poses: Option<(Publisher<PoseStamped>, Publisher<PoseStamped>)>,
}

/// The peer, its publishers per arm, its twist subscriptions per arm, and
/// `/diagnostics` when the targets are nodes.
pub(crate) type PeerParts = (
    Peer,
    Vec<ArmPubs>,
    Vec<Subscription<TwistStamped>>,
    Option<Subscription<DiagnosticArray>>,
);

pub(crate) type Manipulate = ActionClient<ManipulateGoal, ManipulateResult, ManipulateFeedback>;

/// The generator's participant on `domain` and its endpoints for `arms`.
pub(crate) fn peer(domain: u16, arms: &[Arm]) -> Result<PeerParts, String> {
    let context = context::make_context_on(domain, true)?;
    let mut node = context
        .new_node(
            NodeName::new("/", "load_gen").map_err(|e| e.to_string())?,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| format!("node: {e}"))?;
    // Sensor-like input (best effort), with room for a burst on this side:
    // with keep last 10, a 2.5 ms stall of this process's DDS thread at 4 kHz
    // would lose samples before they left; the twist read reliably, likewise.
    let in_qos = sensor_qos(1000);
    let twist_qos = output_qos().history(History::KeepLast { depth: 1000 });
    let mut pubs = Vec::new();
    let mut subs = Vec::new();
    for a in arms {
        let (p, s) = arm_endpoints(&mut node, a, &in_qos, &twist_qos)?;
        pubs.push(p);
        subs.push(s);
    }
    let diag = diagnostics(&mut node, arms)?;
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

fn name(n: &str) -> Result<Name, String> {
    Name::parse(n).map_err(|e| format!("{n}: {e:?}"))
}

/// The topic `n` of `geometry_msgs/TY`.
fn topic(node: &mut Node, n: &str, ty: &'static str, q: &QosProfile) -> Result<Topic, String> {
    node.create_topic(&name(n)?, MessageTypeName::new("geometry_msgs", ty), q)
        .map_err(|e| format!("topic {n}: {e:?}"))
}

/// One arm's publishers (wrench, and poses when it takes them) and its twist
/// subscription.
fn arm_endpoints(
    node: &mut Node,
    a: &Arm,
    in_qos: &QosProfile,
    twist_qos: &QosProfile,
) -> Result<(ArmPubs, Subscription<TwistStamped>), String> {
    let wt = topic(node, &a.wrench, "WrenchStamped", in_qos)?;
    let wrench = node
        .create_publisher(&wt, Some(in_qos.clone()))
        .map_err(|e| format!("{e:?}"))?;
    let poses = match &a.poses {
        Some((ee, surface)) => {
            let et = topic(node, ee, "PoseStamped", in_qos)?;
            let st = topic(node, surface, "PoseStamped", in_qos)?;
            Some((
                node.create_publisher(&et, Some(in_qos.clone()))
                    .map_err(|e| format!("{e:?}"))?,
                node.create_publisher(&st, Some(in_qos.clone()))
                    .map_err(|e| format!("{e:?}"))?,
            ))
        }
        None => None,
    };
    let tt = topic(node, &a.twist, "TwistStamped", twist_qos)?;
    let sub = node
        .create_subscription(&tt, Some(twist_qos.clone()))
        .map_err(|e| format!("{e:?}"))?;
    Ok((ArmPubs { wrench, poses }, sub))
}

/// The nodes' counters, to tell where samples are lost: `/diagnostics`
/// when the targets are nodes (they have an action).
fn diagnostics(
    node: &mut Node,
    arms: &[Arm],
) -> Result<Option<Subscription<DiagnosticArray>>, String> {
    if arms.iter().any(|a| a.action.is_some()) {
        let q = output_qos().history(History::KeepLast { depth: 100 });
        let t = node
            .create_topic(
                &name("/diagnostics")?,
                MessageTypeName::new("diagnostic_msgs", "DiagnosticArray"),
                &q,
            )
            .map_err(|e| format!("topic /diagnostics: {e:?}"))?;
        Ok(Some(
            node.create_subscription(&t, Some(q))
                .map_err(|e| format!("{e:?}"))?,
        ))
    } else {
        Ok(None)
    }
}

pub(crate) fn action_client(p: &mut Peer, action: &str) -> Result<Manipulate, String> {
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
