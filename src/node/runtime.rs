//! The node's event loop: one thread, one mio poll over every DDS reader and
//! service, no executor. Each wrench sample is processed the moment it is
//! taken (poses first, so a sample sees the latest ones); timers (stale
//! inputs, the idle heartbeat, diagnostics) are checked after every wake-up,
//! and the poll never sleeps longer than [`TICK`].

use super::args::Names;
use super::convert::{self, fin};
use super::goals::{self, Goals};
use super::msg::*;
use super::params_srv::ParamServices;
use super::replies::{Gate, Pending};
use super::tf::TfBuffer;
use super::{logging, signal};
use crate::engine::{Engine, Goal, GoalKind, Output, Report, Sample};
use crate::params::{Config, PoseSource, TwistFrame};
use log::{debug, info, warn};
use nalgebra::Isometry3;
use ros2_client::action::{
    ActionServer, ActionServerQosPolicies, GetResultResponse, GoalStatusEnum, SendGoalResponse,
};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    ActionTypeName, Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Server, ServiceMapping, ServiceTypeName, Subscription,
};
use std::collections::HashMap;
use std::time::{Duration as StdDuration, Instant};

/// Longest poll sleep: bounds the latency of stale-input detection, of the
/// idle heartbeat and of a signal that lands just before the poll.
const TICK: StdDuration = StdDuration::from_millis(10);
/// Zero-twist heartbeat rate while no sample can be formed and
/// `output.twist_rate` is 0 (publish with every sample).
const IDLE_TWIST_RATE: f64 = 100.0;
/// Time given to reliable writers to deliver the final messages on shutdown.
const SHUTDOWN_FLUSH: StdDuration = StdDuration::from_millis(150);
/// At most this many samples are taken from one reader per wake-up.
const MAX_TAKE: usize = 2000;

const T_WRENCH: Token = Token(0);
const T_POSES: Token = Token(1);
const T_SERVICES: Token = Token(2);
const T_ACTION: Token = Token(3);

type Ms = ManipulateGoal;
type ManipulateServer = ActionServer<Ms, ManipulateResult, ManipulateFeedback>;

fn sensor_qos(depth: usize) -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth })
}

/// Outputs: reliable, keep last 10. `WhenFull::Fail`: a reader that stops
/// acknowledging (killed without leaving) must not stall the control loop;
/// the message is dropped and counted instead.
fn output_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

fn service_qos() -> QosProfile {
    QosProfile::publisher_default()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// Decimation to a rate; 0 Hz means every time.
struct Rate {
    period: Option<StdDuration>,
    next: Instant,
}

impl Rate {
    fn new(hz: f64, now: Instant) -> Rate {
        let period = (hz > 0.0 && hz.is_finite()).then(|| StdDuration::from_secs_f64(1.0 / hz));
        Rate { period, next: now }
    }

    fn due(&mut self, now: Instant) -> bool {
        match self.period {
            None => true,
            Some(p) => {
                if now < self.next {
                    return false;
                }
                self.next += p;
                if self.next <= now {
                    self.next = now + p;
                }
                true
            }
        }
    }
}

/// Arrival statistics of one input.
#[derive(Default)]
struct Input {
    last: Option<Instant>,
    total: u64,
    window: u64,
    rate: f64,
    rejected: u64,
    last_reject: String,
}

impl Input {
    fn got(&mut self, now: Instant) {
        self.last = Some(now);
        self.total += 1;
        self.window += 1;
    }

    fn reject(&mut self, why: String) {
        self.rejected += 1;
        self.last_reject = why;
    }

    fn age(&self, now: Instant) -> Option<f64> {
        self.last
            .map(|t| now.saturating_duration_since(t).as_secs_f64())
    }

    fn close_window(&mut self, seconds: f64) {
        self.rate = if seconds > 0.0 {
            self.window as f64 / seconds
        } else {
            0.0
        };
        self.window = 0;
    }
}

/// Why no sample can be formed.
enum Block {
    /// An input has not arrived yet: idle, no fault.
    Waiting(String),
    /// An input went stale or is unusable: fault.
    Fault(&'static str, String),
}

/// Log a message at most once per `every` per key.
#[derive(Default)]
struct Throttle(HashMap<&'static str, Instant>);

impl Throttle {
    fn ready(&mut self, key: &'static str, every: StdDuration, now: Instant) -> bool {
        match self.0.get(key) {
            Some(t) if now.saturating_duration_since(*t) < every => false,
            _ => {
                self.0.insert(key, now);
                true
            }
        }
    }
}

struct Endpoints {
    wrench: Subscription<WrenchStamped>,
    ee_pose: Option<Subscription<PoseStamped>>,
    surface_pose: Option<Subscription<PoseStamped>>,
    tf: Option<Subscription<TFMessage>>,
    tf_static: Option<Subscription<TFMessage>>,
    twist: Publisher<TwistStamped>,
    state: Publisher<ContactState>,
    object_pose: Publisher<PoseWithCovarianceStamped>,
    contact_wrench: Publisher<WrenchStamped>,
    markers: Publisher<MarkerArray>,
    diagnostics: Publisher<DiagnosticArray>,
    tare: Server<TriggerRequest, TriggerResponse>,
    stop: Server<TriggerRequest, TriggerResponse>,
    action: ManipulateServer,
    params: ParamServices,
}

/// The resolved names of the node's interface, for the log and diagnostics.
pub struct Topics {
    pub wrench: String,
    pub ee_pose: String,
    pub surface_pose: String,
    pub tf: String,
    pub tf_static: String,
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

fn name(full: &str) -> Result<Name, String> {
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
    use ros2_client::dds::rustdds::DomainParticipantBuilder;
    let domain = domain_id()?;
    let mut b = DomainParticipantBuilder::new(domain);
    if localhost_only() {
        b = b.with_only_networks([std::net::IpAddr::from([127, 0, 0, 1])]);
    }
    let dp = b
        .build()
        .map_err(|e| format!("DDS participant on domain {domain}: {e:?}"))?;
    Context::from_domain_participant(dp).map_err(|e| format!("ROS 2 context: {e:?}"))
}

/// Replies held until their clients can hear them (see [`super::replies`]).
struct Replies {
    gate: Gate,
    tare: Pending<TriggerResponse>,
    stop: Pending<TriggerResponse>,
    goal: Pending<SendGoalResponse>,
    cancel: Pending<ros2_client::action::CancelGoalResponse>,
    result: Pending<GetResultResponse<ManipulateResult>>,
    next_update: Instant,
}

impl Replies {
    fn new(gate: Gate, t: &Topics) -> Replies {
        let action = |s: &str| format!("{}/_action/{s}", t.manipulate);
        Replies {
            gate,
            tare: Pending::new(&t.tare),
            stop: Pending::new(&t.stop),
            goal: Pending::new(&action("send_goal")),
            cancel: Pending::new(&action("cancel_goal")),
            result: Pending::new(&action("get_result")),
            next_update: Instant::now(),
        }
    }
}

pub struct Runtime {
    replies: Replies,
    engine: Engine,
    names: Names,
    topics: Topics,
    poll: Poll,
    // Drop order: endpoints, then the node, then the context.
    ep: Option<Endpoints>,
    node: Option<Node>,
    context: Option<Context>,

    tf: TfBuffer,
    ee: Option<Isometry3<f64>>,
    surface: Option<Isometry3<f64>>,
    in_wrench: Input,
    in_ee: Input,
    in_surface: Input,

    node_fault: Option<(&'static str, String)>,
    last_fault: String,
    last_report: Report,
    last_stamp: Time,
    last_twist_zero: bool,
    goals: Goals,

    twist_rate: Rate,
    idle_rate: Rate,
    state_rate: Rate,
    feedback_rate: Rate,
    markers_rate: Rate,
    diag_rate: Rate,
    diag_window_start: Instant,

    published_twists: u64,
    dropped_writes: u64,
    nonfinite_outputs: u64,
    throttle: Throttle,
    warned_sensor_frame: bool,
    warned_zero_stamp: bool,
}

impl Runtime {
    pub fn new(cfg: Config, names: Names, rosout: bool) -> Result<Runtime, String> {
        let topics = Topics::resolve(&names)?;
        let context = make_context()?;
        let node_name = NodeName::new(&names.namespace, &names.node)
            .map_err(|e| format!("node name {}: {e}", names.fqn()))?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(rosout)
                    // Served by this node (params_srv): with descriptions and read-only flags.
                    .start_parameter_services(false),
            )
            .map_err(|e| format!("creating node {}: {e}", names.fqn()))?;
        if rosout {
            let logger = format!(
                "{}.{}",
                names.namespace.trim_start_matches('/').replace('/', "."),
                names.node
            );
            logging::attach_rosout(node.logging_handle(), logger.trim_start_matches('.'));
        }
        let mut ep = Self::endpoints(&mut node, &context, &names, &topics, &cfg)?;
        let poll = Poll::new().map_err(|e| format!("mio poll: {e}"))?;
        Self::register(&poll, &mut ep).map_err(|e| format!("registering readers: {e}"))?;
        let now = Instant::now();
        let o = &cfg.output;
        let idle_hz = if o.twist_rate > 0.0 {
            o.twist_rate
        } else {
            IDLE_TWIST_RATE
        };
        let rt = Runtime {
            replies: Replies::new(Gate::new(context.domain_participant()), &topics),
            twist_rate: Rate::new(o.twist_rate, now),
            idle_rate: Rate::new(idle_hz, now),
            state_rate: Rate::new(o.state_rate, now),
            feedback_rate: Rate::new(o.feedback_rate, now),
            markers_rate: Rate::new(o.markers_rate, now),
            diag_rate: Rate::new(o.diagnostics_rate, now + StdDuration::from_millis(500)),
            diag_window_start: now,
            engine: Engine::new(cfg),
            names,
            topics,
            poll,
            ep: Some(ep),
            node: Some(node),
            context: Some(context),
            tf: TfBuffer::new(),
            ee: None,
            surface: None,
            in_wrench: Input::default(),
            in_ee: Input::default(),
            in_surface: Input::default(),
            node_fault: None,
            last_fault: String::new(),
            last_report: Report::default(),
            last_stamp: Time::default(),
            last_twist_zero: true,
            goals: Goals::new(),
            published_twists: 0,
            dropped_writes: 0,
            nonfinite_outputs: 0,
            throttle: Throttle::default(),
            warned_sensor_frame: false,
            warned_zero_stamp: false,
        };
        rt.ep().params.announce(&rt.engine);
        Ok(rt)
    }

    fn endpoints(
        node: &mut Node,
        context: &Context,
        names: &Names,
        t: &Topics,
        cfg: &Config,
    ) -> Result<Endpoints, String> {
        macro_rules! topic {
            ($name:expr, $pkg:literal, $ty:literal, $qos:expr) => {
                node.create_topic(&name($name)?, MessageTypeName::new($pkg, $ty), &$qos)
                    .map_err(|e| format!("topic {}: {e:?}", $name))?
            };
        }
        macro_rules! sub {
            ($name:expr, $pkg:literal, $ty:literal, $qos:expr) => {{
                let topic = topic!($name, $pkg, $ty, $qos);
                node.create_subscription(&topic, Some($qos))
                    .map_err(|e| format!("subscription {}: {e:?}", $name))?
            }};
        }
        macro_rules! publ {
            ($name:expr, $pkg:literal, $ty:literal) => {{
                let topic = topic!($name, $pkg, $ty, output_qos());
                node.create_publisher(&topic, Some(output_qos()))
                    .map_err(|e| format!("publisher {}: {e:?}", $name))?
            }};
        }
        macro_rules! trigger {
            ($name:expr) => {
                node.create_server(
                    ServiceMapping::Enhanced,
                    &name($name)?,
                    &ServiceTypeName::new("std_srvs", "Trigger"),
                    service_qos(),
                    service_qos(),
                )
                .map_err(|e| format!("service {}: {e:?}", $name))?
            };
        }
        let topics_source = cfg.pose_source == PoseSource::Topics;
        let wrench = sub!(&t.wrench, "geometry_msgs", "WrenchStamped", sensor_qos(10));
        let (ee_pose, surface_pose, tf, tf_static) = if topics_source {
            (
                Some(sub!(
                    &t.ee_pose,
                    "geometry_msgs",
                    "PoseStamped",
                    sensor_qos(10)
                )),
                Some(sub!(
                    &t.surface_pose,
                    "geometry_msgs",
                    "PoseStamped",
                    sensor_qos(10)
                )),
                None,
                None,
            )
        } else {
            // tf2's listener QoS: /tf keep last 100; /tf_static reliable, transient local.
            let static_qos = QosProfile::publisher_default()
                .durability(Durability::TransientLocal)
                .history(History::KeepLast { depth: 100 });
            (
                None,
                None,
                Some(sub!(&t.tf, "tf2_msgs", "TFMessage", sensor_qos(100))),
                Some(sub!(&t.tf_static, "tf2_msgs", "TFMessage", static_qos)),
            )
        };
        let twist = publ!(&t.cmd_twist, "geometry_msgs", "TwistStamped");
        let state = publ!(&t.state, "compliant_pivot_msgs", "ContactState");
        let object_pose = publ!(&t.object_pose, "geometry_msgs", "PoseWithCovarianceStamped");
        let contact_wrench = publ!(&t.contact_wrench, "geometry_msgs", "WrenchStamped");
        let markers = publ!(&t.markers, "visualization_msgs", "MarkerArray");
        let diagnostics = publ!(&t.diagnostics, "diagnostic_msgs", "DiagnosticArray");
        let tare = trigger!(&t.tare);
        let stop = trigger!(&t.stop);
        // ROS 2 action defaults: services and feedback volatile; status transient local.
        let status_qos = QosProfile::publisher_default()
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1 });
        let action = node
            .create_action_server::<Ms, ManipulateResult, ManipulateFeedback>(
                ServiceMapping::Enhanced,
                &name(&t.manipulate)?,
                &ActionTypeName::new("compliant_pivot_msgs", "Manipulate"),
                ActionServerQosPolicies {
                    goal_service: service_qos(),
                    result_service: service_qos(),
                    cancel_service: service_qos(),
                    feedback_publisher: output_qos(),
                    status_publisher: status_qos,
                },
            )
            .map_err(|e| format!("action {}: {e:?}", t.manipulate))?;
        let params = ParamServices::new(node, context, names)?;
        Ok(Endpoints {
            wrench,
            ee_pose,
            surface_pose,
            tf,
            tf_static,
            twist,
            state,
            object_pose,
            contact_wrench,
            markers,
            diagnostics,
            tare,
            stop,
            action,
            params,
        })
    }

    fn register(poll: &Poll, ep: &mut Endpoints) -> std::io::Result<()> {
        let r = poll.registry();
        r.register(&mut ep.wrench, T_WRENCH, Interest::READABLE)?;
        for s in [&mut ep.ee_pose, &mut ep.surface_pose]
            .into_iter()
            .flatten()
        {
            r.register(s, T_POSES, Interest::READABLE)?;
        }
        for s in [&mut ep.tf, &mut ep.tf_static].into_iter().flatten() {
            r.register(s, T_POSES, Interest::READABLE)?;
        }
        r.register(&mut ep.tare, T_SERVICES, Interest::READABLE)?;
        r.register(&mut ep.stop, T_SERVICES, Interest::READABLE)?;
        ep.params.register(r, T_SERVICES.0)?;
        r.register(ep.action.goal_server(), T_ACTION, Interest::READABLE)?;
        r.register(ep.action.cancel_server(), T_ACTION, Interest::READABLE)?;
        r.register(ep.action.result_server(), T_ACTION, Interest::READABLE)?;
        Ok(())
    }

    fn ep(&self) -> &Endpoints {
        self.ep.as_ref().expect("endpoints live until shutdown")
    }

    fn cfg(&self) -> &Config {
        self.engine.config()
    }

    pub fn describe(&self) -> String {
        let t = &self.topics;
        let c = self.cfg();
        let poses = match c.pose_source {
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
            self.names.fqn(),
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

    /// Run until SIGINT/SIGTERM; then stop, publish a final zero twist and leave.
    pub fn run(mut self) -> Result<(), String> {
        let mut events = Events::with_capacity(64);
        info!(target: "compliant_pivot", "{}", self.describe());
        loop {
            if let Some(sig) = signal::received() {
                info!(target: "compliant_pivot", "{}: stopping", signal::name(sig));
                break;
            }
            match self.poll.poll(&mut events, Some(TICK)) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(format!("poll: {e}")),
            }
            let (mut wrench, mut poses, mut services, mut action) = (false, false, false, false);
            for ev in events.iter() {
                match ev.token() {
                    T_WRENCH => wrench = true,
                    T_POSES => poses = true,
                    T_SERVICES => services = true,
                    T_ACTION => action = true,
                    _ => {}
                }
            }
            if events.is_empty() {
                // A tick: sweep everything, in case a notification was coalesced.
                (wrench, poses, services, action) = (true, true, true, true);
            }
            if poses {
                self.drain_poses();
            }
            if wrench {
                self.drain_wrench();
            }
            if services || action {
                self.replies.gate.update();
            }
            if services {
                self.serve_services();
            }
            if action {
                self.serve_action();
            }
            let now = Instant::now();
            self.flush_replies(now);
            self.timers(now);
        }
        self.shutdown();
        Ok(())
    }

    // --- inputs --------------------------------------------------------------------------

    fn drain_poses(&mut self) {
        let now = Instant::now();
        let base = self.cfg().frames.base.clone();
        let mut taken: Vec<(bool, PoseStamped)> = Vec::new();
        let mut tfs: Vec<(bool, TFMessage)> = Vec::new();
        {
            let ep = self.ep();
            for (is_ee, sub) in [(true, &ep.ee_pose), (false, &ep.surface_pose)] {
                if let Some(sub) = sub {
                    for _ in 0..MAX_TAKE {
                        match sub.take() {
                            Ok(Some((m, _))) => taken.push((is_ee, m)),
                            Ok(None) => break,
                            Err(e) => {
                                debug!(target: "compliant_pivot", "pose read error: {e:?}");
                                break;
                            }
                        }
                    }
                }
            }
            for (is_static, sub) in [(false, &ep.tf), (true, &ep.tf_static)] {
                if let Some(sub) = sub {
                    for _ in 0..MAX_TAKE {
                        match sub.take() {
                            Ok(Some((m, _))) => tfs.push((is_static, m)),
                            Ok(None) => break,
                            Err(e) => {
                                debug!(target: "compliant_pivot", "tf read error: {e:?}");
                                break;
                            }
                        }
                    }
                }
            }
        }
        for (is_ee, m) in taken {
            let (input, label) = if is_ee {
                (&mut self.in_ee, "ee_pose")
            } else {
                (&mut self.in_surface, "surface_pose")
            };
            let frame = m.header.frame_id.trim_start_matches('/');
            let result = if !frame.is_empty() && frame != base {
                Err(format!(
                    "{label} in frame '{frame}', expected frames.base '{base}'"
                ))
            } else {
                convert::pose_to_iso(&m.pose).map_err(|e| format!("{label}: {e}"))
            };
            match result {
                Ok(iso) => {
                    input.got(now);
                    if is_ee {
                        self.ee = Some(iso);
                    } else {
                        self.surface = Some(iso);
                    }
                }
                Err(why) => {
                    input.reject(why.clone());
                    if self.throttle.ready(
                        if is_ee { "ee_reject" } else { "surface_reject" },
                        StdDuration::from_secs(5),
                        now,
                    ) {
                        warn!(target: "compliant_pivot", "ignoring a pose message: {why}");
                    }
                }
            }
        }
        for (is_static, m) in tfs {
            for t in m.transforms {
                let r = convert::transform_to_iso(&t.transform).and_then(|iso| {
                    self.tf
                        .insert(&t.header.frame_id, &t.child_frame_id, iso, is_static, now)
                });
                if let Err(why) = r
                    && self
                        .throttle
                        .ready("tf_reject", StdDuration::from_secs(5), now)
                {
                    warn!(target: "compliant_pivot", "ignoring a transform {} -> {}: {why}", t.header.frame_id, t.child_frame_id);
                }
            }
        }
    }

    fn drain_wrench(&mut self) {
        for _ in 0..MAX_TAKE {
            let m = match self.ep().wrench.take() {
                Ok(Some((m, _))) => m,
                Ok(None) => break,
                Err(e) => {
                    self.in_wrench.reject(format!("{e:?}"));
                    break;
                }
            };
            self.on_wrench(m, Instant::now());
        }
    }

    /// The poses a sample needs, or why there are none.
    fn poses(&self, now: Instant) -> Result<(Isometry3<f64>, Isometry3<f64>), Block> {
        let c = self.cfg();
        let to = &c.timeouts;
        match c.pose_source {
            PoseSource::Topics => {
                let ee = self.ee.ok_or_else(|| {
                    Block::Waiting(format!(
                        "no end-effector pose yet on {}",
                        self.topics.ee_pose
                    ))
                })?;
                let surface = self.surface.ok_or_else(|| {
                    Block::Waiting(format!(
                        "no surface pose yet on {}",
                        self.topics.surface_pose
                    ))
                })?;
                if let Some(age) = self.in_ee.age(now).filter(|a| *a > to.ee_pose) {
                    return Err(Block::Fault(
                        "ee_pose",
                        format!(
                            "ee_pose stale: last {:.0} ms ago (timeouts.ee_pose {:.0} ms)",
                            age * 1e3,
                            to.ee_pose * 1e3
                        ),
                    ));
                }
                if let Some(age) = self.in_surface.age(now).filter(|a| *a > to.surface_pose) {
                    return Err(Block::Fault(
                        "surface_pose",
                        format!(
                            "surface_pose stale: last {:.0} ms ago (timeouts.surface_pose {:.0} ms)",
                            age * 1e3,
                            to.surface_pose * 1e3
                        ),
                    ));
                }
                Ok((ee, surface))
            }
            PoseSource::Tf => {
                let f = &c.frames;
                let lookup = |target: &str, timeout: f64, kind: &'static str| {
                    let l = self
                        .tf
                        .lookup(&f.base, target)
                        .map_err(|e| Block::Waiting(format!("TF {} -> {target}: {e}", f.base)))?;
                    if let Some(age) = l
                        .oldest
                        .map(|t| now.saturating_duration_since(t).as_secs_f64())
                        && age > timeout
                    {
                        return Err(Block::Fault(
                            kind,
                            format!(
                                "TF {} -> {target} stale: oldest transform {:.0} ms ago (timeouts.{kind} {:.0} ms)",
                                f.base,
                                age * 1e3,
                                timeout * 1e3
                            ),
                        ));
                    }
                    Ok(l.pose)
                };
                let ee = lookup(&f.end_effector, to.ee_pose, "ee_pose")?;
                let surface = lookup(&f.surface, to.surface_pose, "surface_pose")?;
                Ok((ee, surface))
            }
        }
    }

    fn on_wrench(&mut self, w: WrenchStamped, now: Instant) {
        self.in_wrench.got(now);
        let stamp = if w.header.stamp.is_zero() {
            if !self.warned_zero_stamp {
                warn!(target: "compliant_pivot", "wrench messages carry no stamp; using the receive time");
                self.warned_zero_stamp = true;
            }
            Time::now()
        } else {
            w.header.stamp
        };
        if !self.warned_sensor_frame {
            let frame = w.header.frame_id.trim_start_matches('/');
            if !frame.is_empty() && frame != self.cfg().frames.sensor {
                warn!(
                    target: "compliant_pivot",
                    "wrench in frame '{frame}' but frames.sensor is '{}'; the sensor.* parameters describe the sensor frame",
                    self.cfg().frames.sensor
                );
                self.warned_sensor_frame = true;
            }
        }
        let out = match self.poses(now) {
            Ok((ee_pose, surface_pose)) => {
                if self.node_fault.take().is_some() {
                    self.engine.clear_fault();
                    info!(target: "compliant_pivot", "all inputs fresh again: fault cleared (a new goal is needed)");
                }
                let sample = Sample {
                    stamp: stamp.seconds(),
                    wrench: convert::wrench(&w.wrench),
                    ee_pose,
                    surface_pose,
                };
                self.engine.step(&sample)
            }
            Err(Block::Waiting(why)) => {
                if self
                    .throttle
                    .ready("waiting", StdDuration::from_secs(5), now)
                {
                    info!(target: "compliant_pivot", "waiting for inputs: {why}");
                }
                self.engine.idle_output(stamp.seconds())
            }
            Err(Block::Fault(kind, why)) => {
                self.raise_fault(kind, why, stamp);
                self.engine.idle_output(stamp.seconds())
            }
        };
        self.after_cycle(&out, stamp);
        self.emit(&out, stamp, now, true);
    }

    // --- faults and goal outcomes --------------------------------------------------------

    fn raise_fault(&mut self, kind: &'static str, why: String, stamp: Time) {
        if self.node_fault.is_some() {
            return;
        }
        warn!(target: "compliant_pivot", "fault: {why}; commanding zero twist");
        self.engine.fault(&why);
        self.last_fault = why.clone();
        self.node_fault = Some((kind, why));
        self.publish_zero(stamp);
        let report = self.engine.idle_output(stamp.seconds()).report;
        self.take_outcome(&report, stamp);
    }

    /// After a cycle: a goal that ended, an engine fault to remember.
    fn after_cycle(&mut self, out: &Output, stamp: Time) {
        if !out.report.fault.is_empty() && out.report.fault != self.last_fault {
            self.last_fault = out.report.fault.clone();
            warn!(target: "compliant_pivot", "engine fault: {}", out.report.fault);
        }
        self.take_outcome(&out.report, stamp);
    }

    fn take_outcome(&mut self, report: &Report, stamp: Time) {
        if let Some(o) = self.engine.take_outcome() {
            if self.goals.active.is_none() {
                debug!(target: "compliant_pivot", "outcome without an active goal: {}", o.message);
                return;
            }
            let status = if o.success {
                GoalStatusEnum::Succeeded
            } else {
                GoalStatusEnum::Aborted
            };
            let final_state = convert::contact_state(report, stamp, &self.cfg().frames.surface);
            self.finish(status, o.success, o.message, final_state);
            if !o.success {
                self.publish_zero(stamp);
            }
        }
    }

    fn finish(
        &mut self,
        status: GoalStatusEnum,
        success: bool,
        message: String,
        final_state: ContactState,
    ) {
        let result = ManipulateResult {
            success,
            message: message.clone(),
            final_state,
        };
        if let Some((id, waiting)) = self.goals.finish_active(status, result.clone()) {
            info!(target: "compliant_pivot", "goal {id:?} {status:?}: {message}");
            let ep = self.ep.as_ref().expect("endpoints");
            for req in waiting {
                let resp = GetResultResponse {
                    status,
                    result: result.clone(),
                };
                self.replies
                    .result
                    .reply(&self.replies.gate, req, resp, |id, r| {
                        drop(ep.action.send_result(id, r))
                    });
            }
            let _ = ep.action.send_goal_statuses(self.goals.status_array());
        }
    }

    // --- outputs -------------------------------------------------------------------------

    fn twist_header(&self, stamp: Time) -> Header {
        let c = self.cfg();
        Header {
            stamp,
            frame_id: match c.output.twist_frame {
                TwistFrame::Base => c.frames.base.clone(),
                TwistFrame::EndEffector => c.frames.end_effector.clone(),
            },
        }
    }

    fn publish_twist(&mut self, twist: Twist, stamp: Time) {
        let msg = TwistStamped {
            header: self.twist_header(stamp),
            twist,
        };
        match self.ep().twist.publish(msg) {
            Ok(()) => self.published_twists += 1,
            Err(_) => self.dropped_writes += 1,
        }
        self.last_twist_zero = twist == Twist::default();
    }

    fn publish_zero(&mut self, stamp: Time) {
        self.publish_twist(Twist::default(), stamp);
    }

    /// Publish what a cycle produced, each output at its rate.
    fn emit(&mut self, out: &Output, stamp: Time, now: Instant, from_sample: bool) {
        let twist = match convert::twist_msg(&out.twist) {
            Some(t) => t,
            None => {
                self.nonfinite_outputs += 1;
                if self.node_fault.is_none() {
                    self.raise_fault(
                        "engine",
                        "the engine produced a non-finite twist".into(),
                        stamp,
                    );
                }
                Twist::default()
            }
        };
        // Defence in depth: nothing but zero while a node-level fault stands.
        let twist = if self.node_fault.is_some() {
            Twist::default()
        } else {
            twist
        };
        let zero = twist == Twist::default();
        let rate = if from_sample {
            &mut self.twist_rate
        } else {
            &mut self.idle_rate
        };
        if rate.due(now) || (zero && !self.last_twist_zero) {
            self.publish_twist(twist, stamp);
        }
        self.last_report.clone_from(&out.report);
        self.last_stamp = stamp;
        let state_due = self.state_rate.due(now);
        let feedback_due = self.goals.active.is_some() && self.feedback_rate.due(now);
        if state_due || feedback_due {
            let c = self.cfg();
            let (base, surface) = (c.frames.base.clone(), c.frames.surface.clone());
            let state = convert::contact_state(&out.report, stamp, &surface);
            let ep = self.ep.as_ref().expect("endpoints");
            let mut dropped = 0;
            if state_due {
                let mut bad = 0;
                let f = out.contact_force;
                let cw = WrenchStamped {
                    header: Header {
                        stamp,
                        frame_id: surface.clone(),
                    },
                    wrench: Wrench {
                        force: Vector3 {
                            x: fin(f.x, &mut bad),
                            y: fin(f.y, &mut bad),
                            z: fin(f.z, &mut bad),
                        },
                        torque: Vector3::default(),
                    },
                };
                let pose = PoseWithCovarianceStamped {
                    header: Header {
                        stamp,
                        frame_id: base.clone(),
                    },
                    pose: PoseWithCovariance {
                        pose: convert::iso_to_pose(&out.object_pose),
                        covariance: convert::covariance36(&out.object_covariance),
                    },
                };
                dropped += ep.state.publish(state.clone()).is_err() as u64;
                dropped += ep.object_pose.publish(pose).is_err() as u64;
                dropped += ep.contact_wrench.publish(cw).is_err() as u64;
            }
            if feedback_due && let Some(id) = self.goals.active {
                dropped += ep
                    .action
                    .send_feedback(id, ManipulateFeedback { state })
                    .is_err() as u64;
            }
            self.dropped_writes += dropped;
        }
        if self.markers_rate.due(now) {
            let base = self.cfg().frames.base.clone();
            let m = self.markers(out, stamp, &base);
            if self.ep().markers.publish(m).is_err() {
                self.dropped_writes += 1;
            }
        }
    }

    fn markers(&self, out: &Output, stamp: Time, base: &str) -> MarkerArray {
        let header = Header {
            stamp,
            frame_id: base.to_string(),
        };
        let color = |r, g, b| ColorRGBA { r, g, b, a: 0.9 };
        let marker = |ns: &str, id, kind, pose: Pose, scale: Vector3, c: ColorRGBA| Marker {
            header: header.clone(),
            ns: ns.into(),
            id,
            r#type: kind,
            action: Marker::ADD,
            pose,
            scale,
            color: c,
            ..Default::default()
        };
        let est = convert::iso_to_pose(&out.object_pose);
        let arrow = Vector3 {
            x: 0.1,
            y: 0.008,
            z: 0.008,
        };
        let mut markers = vec![
            marker(
                "estimate",
                0,
                Marker::ARROW,
                est,
                arrow,
                color(0.1, 0.4, 1.0),
            ),
            marker(
                "estimate",
                1,
                Marker::SPHERE,
                est,
                Vector3 {
                    x: 0.015,
                    y: 0.015,
                    z: 0.015,
                },
                color(1.0, 0.5, 0.0),
            ),
        ];
        match &out.target_pose {
            Some(t) => markers.push(marker(
                "target",
                2,
                Marker::ARROW,
                convert::iso_to_pose(t),
                arrow,
                color(0.1, 0.9, 0.2),
            )),
            None => markers.push(Marker {
                action: Marker::DELETE,
                ..marker("target", 2, Marker::ARROW, est, arrow, color(0.1, 0.9, 0.2))
            }),
        }
        let r = &out.report;
        let mut text_pose = est;
        text_pose.position.z += 0.06;
        let mut bad = 0;
        let text = format!(
            "{:?}  f_c {:.2} N  theta_c {:.3} rad{}",
            r.mode,
            fin(r.f_c, &mut bad),
            fin(r.theta_c, &mut bad),
            if r.fault.is_empty() {
                String::new()
            } else {
                format!("  FAULT: {}", r.fault)
            }
        );
        markers.push(Marker {
            text,
            ..marker(
                "status",
                3,
                Marker::TEXT_VIEW_FACING,
                text_pose,
                Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.02,
                },
                color(1.0, 1.0, 1.0),
            )
        });
        MarkerArray { markers }
    }

    // --- timers --------------------------------------------------------------------------

    fn timers(&mut self, now: Instant) {
        let wrench_timeout = self.cfg().timeouts.wrench;
        match self.in_wrench.age(now) {
            // No sample can be formed: zero twists at the heartbeat rate.
            None => self.heartbeat(now),
            Some(age) if age > wrench_timeout => {
                let stamp = Time::now();
                self.raise_fault(
                    "wrench",
                    format!(
                        "wrench stale: last sample {:.0} ms ago (timeouts.wrench {:.0} ms)",
                        age * 1e3,
                        wrench_timeout * 1e3
                    ),
                    stamp,
                );
                self.heartbeat(now);
            }
            Some(_) => {}
        }
        if self.diag_rate.due(now) {
            self.publish_diagnostics(now);
        }
    }

    fn heartbeat(&mut self, now: Instant) {
        if !self.idle_rate.due(now) {
            return;
        }
        // `emit` decimates again with the same rate; make it due once more.
        self.idle_rate.next = now;
        let stamp = Time::now();
        let out = self.engine.idle_output(stamp.seconds());
        self.after_cycle(&out, stamp);
        self.emit(&out, stamp, now, false);
    }

    fn publish_diagnostics(&mut self, now: Instant) {
        let seconds = now
            .saturating_duration_since(self.diag_window_start)
            .as_secs_f64();
        self.diag_window_start = now;
        for i in [&mut self.in_wrench, &mut self.in_ee, &mut self.in_surface] {
            i.close_window(seconds);
        }
        let c = self.cfg();
        let kv = |k: &str, v: String| KeyValue {
            key: k.into(),
            value: v,
        };
        let age = |i: &Input| {
            i.age(now)
                .map(|a| format!("{:.1}", a * 1e3))
                .unwrap_or_else(|| "never".into())
        };
        let fqn = self.names.fqn();
        let hardware = c.frames.sensor.clone();

        // Inputs.
        let (ee_name, surface_name) = match c.pose_source {
            PoseSource::Topics => (
                self.topics.ee_pose.clone(),
                self.topics.surface_pose.clone(),
            ),
            PoseSource::Tf => (
                format!("TF {} -> {}", c.frames.base, c.frames.end_effector),
                format!("TF {} -> {}", c.frames.base, c.frames.surface),
            ),
        };
        let mut values = vec![
            kv("wrench topic", self.topics.wrench.clone()),
            kv("wrench rate [Hz]", format!("{:.1}", self.in_wrench.rate)),
            kv("wrench age [ms]", age(&self.in_wrench)),
            kv(
                "wrench timeout [ms]",
                format!("{:.0}", c.timeouts.wrench * 1e3),
            ),
            kv("wrench samples", self.in_wrench.total.to_string()),
            kv("pose source", format!("{:?}", c.pose_source).to_lowercase()),
            kv("ee_pose source", ee_name),
            kv("surface_pose source", surface_name),
        ];
        let (mut level, mut message) = (DiagnosticStatus::OK, "all inputs fresh".to_string());
        match c.pose_source {
            PoseSource::Topics => {
                values.extend([
                    kv("ee_pose rate [Hz]", format!("{:.1}", self.in_ee.rate)),
                    kv("ee_pose age [ms]", age(&self.in_ee)),
                    kv(
                        "ee_pose timeout [ms]",
                        format!("{:.0}", c.timeouts.ee_pose * 1e3),
                    ),
                    kv("ee_pose rejected", self.in_ee.rejected.to_string()),
                    kv(
                        "surface_pose rate [Hz]",
                        format!("{:.1}", self.in_surface.rate),
                    ),
                    kv("surface_pose age [ms]", age(&self.in_surface)),
                    kv(
                        "surface_pose timeout [ms]",
                        format!("{:.0}", c.timeouts.surface_pose * 1e3),
                    ),
                    kv(
                        "surface_pose rejected",
                        self.in_surface.rejected.to_string(),
                    ),
                ]);
                for i in [&self.in_ee, &self.in_surface] {
                    if !i.last_reject.is_empty() {
                        values.push(kv("last rejected pose", i.last_reject.clone()));
                    }
                }
            }
            PoseSource::Tf => values.push(kv("TF frames known", self.tf.len().to_string())),
        }
        match (&self.node_fault, self.in_wrench.last) {
            (Some((_, why)), _) => (level, message) = (DiagnosticStatus::ERROR, why.clone()),
            (None, None) => {
                (level, message) = (
                    DiagnosticStatus::WARN,
                    "waiting for the first wrench sample".into(),
                )
            }
            _ => {
                if let Err(Block::Waiting(why)) = self.poses(now) {
                    (level, message) = (DiagnosticStatus::WARN, why);
                }
            }
        }
        let inputs = DiagnosticStatus {
            level,
            name: format!("{fqn}: inputs"),
            message,
            hardware_id: hardware.clone(),
            values,
        };

        // Estimator.
        let h = self.engine.health();
        let r = &self.last_report;
        let mut bad = 0;
        let est_values = vec![
            kv("covariance positive definite", h.covariance_ok.to_string()),
            kv("NIS (last update)", format!("{:.3}", fin(h.nis, &mut bad))),
            kv("innovation", format!("{:?}", r.innovation)),
            kv("updates applied", h.updates.to_string()),
            kv("updates skipped", h.skipped.to_string()),
            kv("last skip", h.last_skip.clone()),
            kv("initialised", r.initialised.to_string()),
            kv("in contact", r.in_contact.to_string()),
            kv("adapting Ks", r.adapting.to_string()),
            kv("k_s [N m/rad]", format!("{:.4}", fin(r.k_s, &mut bad))),
            kv("tared", h.tared.to_string()),
            kv(
                "tare bias force [N]",
                format!(
                    "[{:.3}, {:.3}, {:.3}]",
                    h.tare_bias.force.x, h.tare_bias.force.y, h.tare_bias.force.z
                ),
            ),
        ];
        let (level, message) = if r.initialised && !h.covariance_ok {
            (
                DiagnosticStatus::ERROR,
                "covariance not positive definite".to_string(),
            )
        } else if !h.last_skip.is_empty() && r.in_contact {
            (
                DiagnosticStatus::WARN,
                format!("update skipped: {}", h.last_skip),
            )
        } else if r.initialised {
            (DiagnosticStatus::OK, "estimating".to_string())
        } else {
            (
                DiagnosticStatus::OK,
                "not initialised (no contact yet)".to_string(),
            )
        };
        let estimator = DiagnosticStatus {
            level,
            name: format!("{fqn}: estimator"),
            message,
            hardware_id: hardware.clone(),
            values: est_values,
        };

        // Controller.
        let mode = self.engine.mode();
        let fault = if r.fault.is_empty() {
            self.node_fault
                .as_ref()
                .map(|f| f.1.clone())
                .unwrap_or_default()
        } else {
            r.fault.clone()
        };
        let ctl_values = vec![
            kv("mode", format!("{mode:?}")),
            kv(
                "active goal",
                self.goals
                    .active
                    .map(|g| format!("{g:?}"))
                    .unwrap_or_else(|| "none".into()),
            ),
            kv("saturated", r.saturated.to_string()),
            kv("force guard", r.force_guard.to_string()),
            kv(
                "command [xe_dot, ye_dot, theta_e_dot]",
                format!("{:?}", r.command),
            ),
            kv("fault", fault.clone()),
            kv("last fault", self.last_fault.clone()),
            kv("twists published", self.published_twists.to_string()),
            kv("writes dropped", self.dropped_writes.to_string()),
            kv(
                "non-finite outputs suppressed",
                self.nonfinite_outputs.to_string(),
            ),
            kv("cmd_twist topic", self.topics.cmd_twist.clone()),
        ];
        let (level, message) = if !fault.is_empty() {
            (DiagnosticStatus::ERROR, fault)
        } else if r.saturated {
            (
                DiagnosticStatus::WARN,
                format!("{mode:?}, command saturated"),
            )
        } else {
            (DiagnosticStatus::OK, format!("{mode:?}"))
        };
        let controller = DiagnosticStatus {
            level,
            name: format!("{fqn}: controller"),
            message,
            hardware_id: hardware,
            values: ctl_values,
        };

        let msg = DiagnosticArray {
            header: Header {
                stamp: Time::now(),
                frame_id: String::new(),
            },
            status: vec![inputs, estimator, controller],
        };
        if self.ep().diagnostics.publish(msg).is_err() {
            self.dropped_writes += 1;
        }
    }

    // --- services and the action ---------------------------------------------------------

    fn serve_services(&mut self) {
        while let Ok(Some((id, _))) = self.ep().tare.receive_request() {
            let resp = match self.engine.tare() {
                Ok(()) => {
                    let n = self.cfg().sensor.tare_samples;
                    info!(target: "compliant_pivot", "tare: averaging the next {n} wrench samples");
                    TriggerResponse {
                        success: true,
                        message: format!("taring over the next {n} wrench samples"),
                    }
                }
                Err(why) => {
                    warn!(target: "compliant_pivot", "tare refused: {why}");
                    TriggerResponse {
                        success: false,
                        message: why,
                    }
                }
            };
            let ep = self.ep.as_ref().expect("endpoints");
            self.replies
                .tare
                .reply(&self.replies.gate, id, resp, |id, r| {
                    drop(ep.tare.send_response(id, r))
                });
        }
        while let Ok(Some((id, _))) = self.ep().stop.receive_request() {
            let stamp = Time::now();
            let had_goal = self.goals.active.is_some();
            self.engine.stop();
            self.publish_zero(stamp);
            let report = self.engine.idle_output(stamp.seconds()).report;
            self.take_outcome(&report, stamp);
            if self.goals.active.is_some() {
                let state =
                    convert::contact_state(&report, stamp, &self.cfg().frames.surface.clone());
                self.finish(
                    GoalStatusEnum::Aborted,
                    false,
                    "stopped by ~/stop".into(),
                    state,
                );
            }
            info!(target: "compliant_pivot", "stop: zero twist commanded{}", if had_goal { ", goal aborted" } else { "" });
            let message = if had_goal {
                "goal aborted, zero twist commanded"
            } else {
                "zero twist commanded"
            };
            let resp = TriggerResponse {
                success: true,
                message: message.into(),
            };
            let ep = self.ep.as_ref().expect("endpoints");
            self.replies
                .stop
                .reply(&self.replies.gate, id, resp, |id, r| {
                    drop(ep.stop.send_response(id, r))
                });
        }
        let Runtime {
            ep,
            engine,
            replies,
            ..
        } = self;
        let changed = ep
            .as_mut()
            .expect("endpoints")
            .params
            .serve(engine, &replies.gate);
        if !changed.is_empty() {
            debug!(target: "compliant_pivot", "parameters changed: {}", changed.join(", "));
        }
    }

    /// Why a goal cannot start now, as far as the node can tell (the engine
    /// has its own reasons).
    fn inputs_ready(&self, now: Instant) -> Result<(), String> {
        if self.node_fault.is_some() {
            return Err(format!(
                "faulted: {}",
                self.node_fault.as_ref().map(|f| f.1.as_str()).unwrap_or("")
            ));
        }
        match self.in_wrench.age(now) {
            None => return Err(format!("no wrench yet on {}", self.topics.wrench)),
            Some(a) if a > self.cfg().timeouts.wrench => return Err("wrench stale".into()),
            _ => {}
        }
        match self.poses(now) {
            Ok(_) => Ok(()),
            Err(Block::Waiting(why)) | Err(Block::Fault(_, why)) => Err(why),
        }
    }

    fn serve_action(&mut self) {
        let now = Instant::now();
        while let Ok(Some((req_id, req))) = self.ep().action.receive_goal() {
            let g = req.goal;
            let kind = match g.mode {
                ManipulateGoal::MODE_REGULATE => Ok(GoalKind::Regulate),
                ManipulateGoal::MODE_PIVOT => Ok(GoalKind::Pivot),
                m => Err(format!(
                    "mode {m} is neither MODE_REGULATE (0) nor MODE_PIVOT (1)"
                )),
            };
            let verdict = kind.and_then(|kind| {
                if ![g.x_d, g.theta_d, g.f_d, g.duration]
                    .iter()
                    .all(|x| x.is_finite())
                {
                    return Err("goal holds a non-finite number".into());
                }
                self.inputs_ready(now)?;
                if let Some(o) = self.engine.take_outcome() {
                    // An outcome not yet collected belongs to the previous goal.
                    let state = convert::contact_state(
                        &self.last_report,
                        self.last_stamp,
                        &self.cfg().frames.surface.clone(),
                    );
                    let status = if o.success {
                        GoalStatusEnum::Succeeded
                    } else {
                        GoalStatusEnum::Aborted
                    };
                    self.finish(status, o.success, o.message, state);
                }
                let goal = Goal {
                    kind,
                    approach: g.approach,
                    x_d: g.x_d,
                    theta_d: g.theta_d,
                    f_d: g.f_d,
                    duration: g.duration,
                };
                self.engine.start_goal(goal)
            });
            let stamp = ros2_client::builtin_interfaces::Time::now();
            let accepted = verdict.is_ok();
            let ep = self.ep.as_ref().expect("endpoints");
            let resp = SendGoalResponse { accepted, stamp };
            self.replies
                .goal
                .reply(&self.replies.gate, req_id, resp, |id, r| {
                    drop(ep.action.send_goal_response(id, r))
                });
            match verdict {
                Ok(()) => {
                    if self.goals.active.is_some() {
                        // The engine took the new goal over the running one.
                        let state = convert::contact_state(
                            &self.last_report,
                            self.last_stamp,
                            &self.cfg().frames.surface.clone(),
                        );
                        let msg = self
                            .engine
                            .take_outcome()
                            .map(|o| o.message)
                            .unwrap_or_else(|| "preempted by a new goal".into());
                        self.finish(GoalStatusEnum::Aborted, false, msg, state);
                    }
                    info!(
                        target: "compliant_pivot",
                        "goal {:?} accepted: {}{} x_d {} theta_d {} f_d {} for {} s",
                        req.goal_id,
                        if g.mode == ManipulateGoal::MODE_PIVOT { "pivot" } else { "regulate" },
                        if g.approach { " after an approach," } else { "," },
                        g.x_d,
                        g.theta_d,
                        g.f_d,
                        g.duration
                    );
                    self.goals.start(req.goal_id, stamp);
                    self.feedback_rate.next = now;
                    let _ = self
                        .ep()
                        .action
                        .send_goal_statuses(self.goals.status_array());
                }
                Err(why) => {
                    warn!(target: "compliant_pivot", "goal {:?} rejected: {why}", req.goal_id)
                }
            }
        }
        while let Ok(Some((req_id, req))) = self.ep().action.receive_cancel_request() {
            let Some(target) = goals::cancel_target(&req) else {
                warn!(target: "compliant_pivot", "unreadable cancel request");
                continue;
            };
            match self.goals.cancel_request(&target) {
                Ok(info) => {
                    let stamp = Time::now();
                    let outcome = self.engine.cancel_goal();
                    self.publish_zero(stamp);
                    // Anything the engine reports next belongs to the cancelled goal.
                    let _ = self.engine.take_outcome();
                    let resp = ros2_client::action::CancelGoalResponse {
                        return_code: ros2_client::action_msgs::CancelGoalResponseEnum::None,
                        goals_canceling: vec![info],
                    };
                    let ep = self.ep.as_ref().expect("endpoints");
                    self.replies
                        .cancel
                        .reply(&self.replies.gate, req_id, resp, |id, r| {
                            drop(ep.action.send_cancel_response(id, r))
                        });
                    let report = self.engine.idle_output(stamp.seconds()).report;
                    let state =
                        convert::contact_state(&report, stamp, &self.cfg().frames.surface.clone());
                    let msg = outcome
                        .map(|o| o.message)
                        .filter(|m| !m.is_empty())
                        .unwrap_or_else(|| "cancelled".into());
                    self.finish(GoalStatusEnum::Canceled, false, msg, state);
                }
                Err(resp) => {
                    let ep = self.ep.as_ref().expect("endpoints");
                    self.replies
                        .cancel
                        .reply(&self.replies.gate, req_id, resp, |id, r| {
                            drop(ep.action.send_cancel_response(id, r))
                        });
                }
            }
        }
        while let Ok(Some((req_id, req))) = self.ep().action.receive_result_request() {
            if let Some((status, result)) = self.goals.result_request(req_id, req.goal_id) {
                let ep = self.ep.as_ref().expect("endpoints");
                let resp = GetResultResponse { status, result };
                self.replies
                    .result
                    .reply(&self.replies.gate, req_id, resp, |id, r| {
                        drop(ep.action.send_result(id, r))
                    });
            }
        }
    }

    fn flush_replies(&mut self, now: Instant) {
        let Runtime { ep, replies, .. } = self;
        let ep = ep.as_mut().expect("endpoints");
        let pending = !(replies.tare.is_empty()
            && replies.stop.is_empty()
            && replies.goal.is_empty()
            && replies.cancel.is_empty()
            && replies.result.is_empty())
            || ep.params.pending();
        // The status events are read at 20 Hz when nothing waits (the channel
        // holds 2048), not on every 1 kHz wake-up: the read takes a lock the
        // RustDDS discovery thread also takes.
        if pending || now >= replies.next_update {
            replies.gate.update();
            replies.next_update = now + StdDuration::from_millis(50);
        }
        if !pending {
            return;
        }
        let g = &replies.gate;
        replies
            .tare
            .flush(g, now, |id, r| drop(ep.tare.send_response(id, r)));
        replies
            .stop
            .flush(g, now, |id, r| drop(ep.stop.send_response(id, r)));
        replies
            .goal
            .flush(g, now, |id, r| drop(ep.action.send_goal_response(id, r)));
        replies
            .cancel
            .flush(g, now, |id, r| drop(ep.action.send_cancel_response(id, r)));
        replies
            .result
            .flush(g, now, |id, r| drop(ep.action.send_result(id, r)));
        if ep.params.pending() {
            ep.params.flush(g, now);
        }
    }

    // --- shutdown ------------------------------------------------------------------------

    fn shutdown(&mut self) {
        let stamp = Time::now();
        let had_goal = self.goals.active.is_some();
        self.engine.stop();
        if had_goal {
            let report = self.engine.idle_output(stamp.seconds()).report;
            let _ = self.engine.take_outcome();
            let state = convert::contact_state(&report, stamp, &self.cfg().frames.surface.clone());
            self.finish(
                GoalStatusEnum::Aborted,
                false,
                "node shutting down".into(),
                state,
            );
        }
        self.publish_zero(stamp);
        // Let the reliable writers deliver the zero twist and the results.
        std::thread::sleep(SHUTDOWN_FLUSH);
        logging::detach_rosout();
        drop(self.ep.take());
        // Dropping the node tells peers (ros_discovery_info) it is gone.
        drop(self.node.take());
        std::thread::sleep(StdDuration::from_millis(50));
        drop(self.context.take());
        info!(target: "compliant_pivot", "left the ROS graph");
    }
}
