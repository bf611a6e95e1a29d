//! Every DDS endpoint of the node (the interface of docs/design.md §8),
//! created once with the QoS of [`context`](crate::ros::context), and registered
//! on the event loop's poll.

use crate::ros::args::Names;
use crate::ros::context::{latched_qos, name, output_qos, sensor_qos, service_qos};
use crate::ros::msg::*;
use crate::ros::param_service::ParamServices;
use crate::topics::Topics;
use compliant_pivot_core::params::{Config, PoseSource};
use ros2_client::action::{ActionServer, ActionServerQosPolicies};
use ros2_client::dds::rustdds::mio1::{Interest, Registry, Token};
use ros2_client::{
    ActionTypeName, Context, MessageTypeName, Node, Publisher, Server, ServiceMapping,
    ServiceTypeName, Subscription,
};

pub type ManipulateServer = ActionServer<ManipulateGoal, ManipulateResult, ManipulateFeedback>;
pub type CalibrateServer = ActionServer<CalibrateGoal, CalibrateResult, CalibrateFeedback>;
pub type Trigger = Server<TriggerRequest, TriggerResponse>;

/// Poll tokens: what woke the loop.
pub const T_WRENCH: Token = Token(0);
pub const T_POSES: Token = Token(1);
pub const T_SERVICES: Token = Token(2);
pub const T_ACTION: Token = Token(3);
pub const T_CLOCK: Token = Token(4);

pub struct Endpoints {
    /// `/clock`, under `use_sim_time` only.
    pub clock: Option<Subscription<Clock>>,
    pub wrench: Subscription<WrenchStamped>,
    pub ee_pose: Option<Subscription<PoseStamped>>,
    pub surface_pose: Option<Subscription<PoseStamped>>,
    pub tf: Option<Subscription<TFMessage>>,
    pub tf_static: Option<Subscription<TFMessage>>,
    pub twist: Publisher<TwistStamped>,
    pub state: Publisher<ContactState>,
    pub object_pose: Publisher<PoseWithCovarianceStamped>,
    pub contact_wrench: Publisher<WrenchStamped>,
    pub markers: Publisher<MarkerArray>,
    pub diagnostics: Publisher<DiagnosticArray>,
    pub tare: Trigger,
    pub stop: Trigger,
    pub action: ManipulateServer,
    /// `~/calibrate`, beside `~/manipulate` (one goal at a time across both).
    pub calibrate: CalibrateServer,
    pub params: ParamServices,
}

// The endpoints' constructors, with the error naming the endpoint.
macro_rules! topic {
    ($node:expr, $name:expr, $pkg:literal, $ty:literal, $qos:expr) => {
        $node
            .create_topic(&name($name)?, MessageTypeName::new($pkg, $ty), &$qos)
            .map_err(|e| format!("topic {}: {e:?}", $name))?
    };
}
macro_rules! sub {
    ($node:expr, $name:expr, $pkg:literal, $ty:literal, $qos:expr) => {{
        let topic = topic!($node, $name, $pkg, $ty, $qos);
        $node
            .create_subscription(&topic, Some($qos))
            .map_err(|e| format!("subscription {}: {e:?}", $name))?
    }};
}
macro_rules! publ {
    ($node:expr, $name:expr, $pkg:literal, $ty:literal) => {{
        let topic = topic!($node, $name, $pkg, $ty, output_qos());
        $node
            .create_publisher(&topic, Some(output_qos()))
            .map_err(|e| format!("publisher {}: {e:?}", $name))?
    }};
}
macro_rules! trigger {
    ($node:expr, $name:expr) => {
        $node
            .create_server(
                ServiceMapping::Enhanced,
                &name($name)?,
                &ServiceTypeName::new("std_srvs", "Trigger"),
                service_qos(),
                service_qos(),
            )
            .map_err(|e| format!("service {}: {e:?}", $name))?
    };
}

/// The pose subscriptions of `general.pose_source`: `~/ee_pose` and
/// `~/surface_pose`, or `/tf` and `/tf_static`.
type PoseSubscriptions = (
    Option<Subscription<PoseStamped>>,
    Option<Subscription<PoseStamped>>,
    Option<Subscription<TFMessage>>,
    Option<Subscription<TFMessage>>,
);

impl Endpoints {
    /// Every endpoint, in the order they always were created.
    pub fn new(
        node: &mut Node,
        _context: &Context,
        names: &Names,
        t: &Topics,
        cfg: &Config,
    ) -> Result<Endpoints, String> {
        let (ee_pose, surface_pose, tf, tf_static) = pose_subscriptions(node, t, cfg)?;
        let action = action_server(node, &t.manipulate, "Manipulate")?;
        let calibrate = action_server(node, &t.calibrate, "Calibrate")?;
        let clock = clock(node, t, cfg)?;
        Ok(Endpoints {
            clock,
            wrench: sub!(
                node,
                &t.wrench,
                "geometry_msgs",
                "WrenchStamped",
                sensor_qos(10)
            ),
            ee_pose,
            surface_pose,
            tf,
            tf_static,
            twist: publ!(node, &t.cmd_twist, "geometry_msgs", "TwistStamped"),
            state: publ!(node, &t.state, "compliant_pivot_msgs", "ContactState"),
            object_pose: publ!(
                node,
                &t.object_pose,
                "geometry_msgs",
                "PoseWithCovarianceStamped"
            ),
            contact_wrench: publ!(node, &t.contact_wrench, "geometry_msgs", "WrenchStamped"),
            markers: publ!(node, &t.markers, "visualization_msgs", "MarkerArray"),
            diagnostics: publ!(node, &t.diagnostics, "diagnostic_msgs", "DiagnosticArray"),
            tare: trigger!(node, &t.tare),
            stop: trigger!(node, &t.stop),
            action,
            calibrate,
            params: ParamServices::new(node, names)?,
        })
    }

    /// Register every reader with the poll under its token.
    pub fn register(&mut self, r: &Registry) -> std::io::Result<()> {
        r.register(&mut self.wrench, T_WRENCH, Interest::READABLE)?;
        if let Some(c) = self.clock.as_mut() {
            r.register(c, T_CLOCK, Interest::READABLE)?;
        }
        for s in [&mut self.ee_pose, &mut self.surface_pose]
            .into_iter()
            .flatten()
        {
            r.register(s, T_POSES, Interest::READABLE)?;
        }
        for s in [&mut self.tf, &mut self.tf_static].into_iter().flatten() {
            r.register(s, T_POSES, Interest::READABLE)?;
        }
        r.register(&mut self.tare, T_SERVICES, Interest::READABLE)?;
        r.register(&mut self.stop, T_SERVICES, Interest::READABLE)?;
        self.params.register(r, T_SERVICES.0)?;
        r.register(self.action.goal_server(), T_ACTION, Interest::READABLE)?;
        r.register(self.action.cancel_server(), T_ACTION, Interest::READABLE)?;
        r.register(self.action.result_server(), T_ACTION, Interest::READABLE)?;
        r.register(self.calibrate.goal_server(), T_ACTION, Interest::READABLE)?;
        r.register(self.calibrate.cancel_server(), T_ACTION, Interest::READABLE)?;
        r.register(self.calibrate.result_server(), T_ACTION, Interest::READABLE)?;
        Ok(())
    }
}

fn pose_subscriptions(
    node: &mut Node,
    t: &Topics,
    cfg: &Config,
) -> Result<PoseSubscriptions, String> {
    Ok(match cfg.general.pose_source {
        PoseSource::Topics => (
            Some(sub!(
                node,
                &t.ee_pose,
                "geometry_msgs",
                "PoseStamped",
                sensor_qos(10)
            )),
            Some(sub!(
                node,
                &t.surface_pose,
                "geometry_msgs",
                "PoseStamped",
                sensor_qos(10)
            )),
            None,
            None,
        ),
        // tf2's listener QoS: /tf keep last 100; /tf_static reliable, transient local.
        PoseSource::Tf => (
            None,
            None,
            Some(sub!(node, &t.tf, "tf2_msgs", "TFMessage", sensor_qos(100))),
            Some(sub!(
                node,
                &t.tf_static,
                "tf2_msgs",
                "TFMessage",
                latched_qos(100)
            )),
        ),
    })
}

/// An action (`~/manipulate`, `~/calibrate`: `ty` of compliant_pivot_msgs),
/// with the ROS 2 action defaults: services and feedback volatile; status
/// transient local.
fn action_server<G, R, F>(
    node: &mut Node,
    action: &str,
    ty: &str,
) -> Result<ActionServer<G, R, F>, String>
where
    G: ros2_client::Message + Clone + 'static,
    R: ros2_client::Message + Clone + 'static,
    F: ros2_client::Message + 'static,
{
    node.create_action_server::<G, R, F>(
        ServiceMapping::Enhanced,
        &name(action)?,
        &ActionTypeName::new("compliant_pivot_msgs", ty),
        ActionServerQosPolicies {
            goal_service: service_qos(),
            result_service: service_qos(),
            cancel_service: service_qos(),
            feedback_publisher: output_qos(),
            status_publisher: latched_qos(1),
        },
    )
    .map_err(|e| format!("action {action}: {e:?}"))
}

/// `/clock` under `use_sim_time`, with rclcpp's ClockQoS: best effort, keep
/// last 1 (a best-effort reader also takes from a reliable /clock, as
/// Gazebo's is).
fn clock(node: &mut Node, t: &Topics, cfg: &Config) -> Result<Option<Subscription<Clock>>, String> {
    Ok(if cfg.general.use_sim_time {
        Some(sub!(
            node,
            &t.clock,
            "rosgraph_msgs",
            "Clock",
            sensor_qos(1)
        ))
    } else {
        None
    })
}
