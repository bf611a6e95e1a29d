//! The node's event loop: one thread, one mio poll over every DDS reader and
//! service, no executor. Each wrench sample is processed the moment it is
//! taken (poses first, so a sample sees the latest ones); timers (stale
//! inputs, the idle heartbeat, diagnostics) are checked after every wake-up,
//! and the poll never sleeps longer than [`TICK`].
//!
//! Why a poll loop and not ros2-client's async executor: the per-sample path
//! stays one synchronous call chain (take, step, publish) with no task
//! switches or wakers between the wrench and its twist, which is what the
//! latency benchmark measures; and the order of events is the order the loop
//! sees them, which keeps faults, goal ends and the zero twist deterministic.

use crate::cycle::Formed;
use crate::diagnostics::{self, Counters, Snapshot};
use crate::endpoints::{Endpoints, T_ACTION, T_CLOCK, T_POSES, T_SERVICES, T_WRENCH};
use crate::inputs::Block;
use crate::instrument::alloc_count::{self, PathCounts, Probe};
use crate::instrument::sample_phases::{self, Phases};
use crate::node_core::{NodeCore, Out};
use crate::ros::args::Names;
use crate::ros::clock::{Clock, NodeTime};
use crate::ros::context::make_context;
use crate::ros::logging::Throttle;
use crate::ros::msg::*;
use crate::ros::replies::Gate;
use crate::ros::{logging, signal};
use crate::sample_time::SampleTimes;
use crate::sync::StampSync;
use crate::topics::Topics;
use compliant_pivot_core::noise::MeasuredNoise;
use compliant_pivot_core::params::Config;
use goal_server::{Calibrate, GoalServer, Manipulate};
use log::{debug, error, info, warn};
use replies::Replies;
use ros2_client::dds::rustdds::mio1::{Events as PollEvents, Poll};
use ros2_client::{Context, Node, NodeName, NodeOptions};
use std::path::PathBuf;
use std::time::{Duration, Instant};

mod goal_server;
mod intake;
mod publish;
mod replies;
mod serve;
mod sim_time;

/// Longest poll sleep: bounds the latency of stale-input detection, of the
/// idle heartbeat and of a signal that lands just before the poll.
const TICK: Duration = Duration::from_millis(10);
/// Time given to reliable writers to deliver the final messages on shutdown.
const SHUTDOWN_FLUSH: Duration = Duration::from_millis(150);
/// At most this many samples are taken from one reader per wake-up.
const MAX_TAKE: usize = 2000;
pub struct Runtime {
    replies: Replies,
    /// The node's behaviour; this loop only moves its inputs and outputs.
    core: NodeCore,
    /// The core's outputs, reused (the per-sample path allocates nothing).
    outs: Vec<Out>,
    names: Names,
    topics: Topics,
    poll: Poll,
    // Drop order: endpoints, then the node, then the context.
    ep: Option<Endpoints>,
    node: Option<Node>,
    context: Option<Context>,
    goals: GoalServer<Manipulate>,
    calibrations: GoalServer<Calibrate>,
    counters: Counters,
    diag_window_start: NodeTime,
    clock: Clock,
    /// Under simulated time: the stamp grids a wrench waits for (crate::sync).
    sync: StampSync,
    /// Wall time of the last "waiting for /clock" diagnostics.
    clock_wait_reported: Option<Instant>,
    throttle: Throttle,
    /// Allocations of the per-sample path (`count-alloc` feature only).
    alloc: PathCounts,
    /// The node's own time per wrench sample, this diagnostics interval.
    sample_times: SampleTimes,
    /// When the wrench being handled was taken (less any simulated-time wait).
    sample_taken: Option<Instant>,
    /// Its phases (`sample-phases` feature only).
    phases: Phases,
    /// When the pose readers were last drained (intake's POSE_SWEEP).
    poses_drained: Instant,
    /// `--noise-file`: where a tare's measured noise is written.
    noise_file: Option<PathBuf>,
}

/// The node, with rosout if `rosout`; its parameter services are this
/// node's own (ros::param_service).
fn make_node(context: &Context, names: &Names, rosout: bool) -> Result<Node, String> {
    let node_name = NodeName::new(&names.namespace, &names.node)
        .map_err(|e| format!("node name {}: {e}", names.fqn()))?;
    let node = context
        .new_node(
            node_name,
            NodeOptions::new()
                .enable_rosout(rosout)
                // Served by this node (ros::param_service): with descriptions and read-only flags.
                .start_parameter_services(false),
        )
        .map_err(|e| format!("creating node {}: {e}", names.fqn()))?;
    if rosout {
        let logger = logging::logger_name(&names.namespace, &names.node);
        logging::attach_rosout(node.logging_handle(), &logger);
    }
    Ok(node)
}

/// What a wake-up has to look at.
struct Woken {
    clock: bool,
    wrench: bool,
    poses: bool,
    services: bool,
    action: bool,
}

/// What the poll's `events` woke the loop for; a tick (no event): everything.
fn woken(events: &PollEvents) -> Woken {
    let (mut wrench, mut poses, mut services, mut action) = (false, false, false, false);
    let mut clock = false;
    for ev in events.iter() {
        match ev.token() {
            T_CLOCK => clock = true,
            T_WRENCH => wrench = true,
            T_POSES => poses = true,
            T_SERVICES => services = true,
            T_ACTION => action = true,
            _ => {}
        }
    }
    if events.is_empty() {
        // A tick: sweep everything, in case a notification was coalesced.
        (wrench, poses, services, action, clock) = (true, true, true, true, true);
    }
    Woken {
        clock,
        wrench,
        poses,
        services,
        action,
    }
}

impl Runtime {
    pub fn new(cfg: Config, names: Names, rosout: bool) -> Result<Runtime, String> {
        let topics = Topics::resolve(&names)?;
        let context = make_context()?;
        // One node per name (crate::ros::graph): nobody has it, before the node exists.
        let mut graph = crate::ros::graph::Watch::open(context.domain_participant(), &names.fqn())?;
        let seen = graph.settle()?;
        debug!(target: "compliant_pivot", "graph: name free ({seen:?})");
        let mut node = make_node(&context, &names, rosout)?;
        let mut ep = Endpoints::new(&mut node, &context, &names, &topics, &cfg)?;
        let poll = Poll::new().map_err(|e| format!("mio poll: {e}"))?;
        ep.register(poll.registry())
            .map_err(|e| format!("registering readers: {e}"))?;
        // Our node is in the graph now: the claim on the name can go.
        drop(graph);
        let clock = Clock::new(cfg.general.use_sim_time);
        let now = clock.now().unwrap_or_default();
        let pose_topics = (topics.ee_pose.clone(), topics.surface_pose.clone());
        let goals = GoalServer::new(&topics.manipulate);
        let calibrations = GoalServer::new(&topics.calibrate);
        let rt = Runtime {
            replies: Replies::new(Gate::new(context.domain_participant()), &topics),
            core: NodeCore::new(cfg, pose_topics, now),
            outs: Vec::with_capacity(16),
            names,
            topics,
            poll,
            ep: Some(ep),
            node: Some(node),
            context: Some(context),
            goals,
            calibrations,
            counters: Counters::default(),
            diag_window_start: now,
            clock,
            sync: StampSync::default(),
            clock_wait_reported: None,
            throttle: Throttle::default(),
            alloc: PathCounts::default(),
            sample_times: SampleTimes::default(),
            sample_taken: None,
            phases: Phases::default(),
            poses_drained: Instant::now(),
            noise_file: None,
        };
        rt.ep().params.announce(rt.core.engine());
        Ok(rt)
    }

    /// Write every tare's measured noise to `path` (`--noise-file`).
    pub fn with_noise_file(mut self, path: Option<PathBuf>) -> Runtime {
        self.noise_file = path;
        self
    }

    fn ep(&self) -> &Endpoints {
        self.ep.as_ref().expect("endpoints live until shutdown")
    }

    fn cfg(&self) -> &Config {
        self.core.config()
    }

    /// Run until SIGINT/SIGTERM; then stop, publish a final zero twist and leave.
    pub fn run(mut self) -> Result<(), String> {
        let mut events = PollEvents::with_capacity(64);
        let text = crate::topics::describe(&self.names, &self.topics, self.cfg());
        info!(target: "compliant_pivot", "{text}");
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
            let Woken {
                clock,
                wrench,
                poses,
                services,
                action,
            } = woken(&events);
            // The per-sample path: inputs in, outputs out (allocations counted
            // under the count-alloc feature).
            let probe = Probe::start();
            let taken = self.core.inputs().wrench.total;
            if clock || poses {
                self.drain_clock();
                self.drain_poses();
            }
            if wrench {
                self.drain_wrench();
            }
            self.alloc
                .end(probe, self.core.inputs().wrench.total - taken);
            if services || action {
                self.replies.gate.update();
            }
            if services {
                self.serve_services();
            }
            if action {
                self.serve_action();
            }
            self.flush_replies(Instant::now());
            match self.clock.now() {
                Some(now) => self.timers(now),
                None => self.waiting_for_clock(),
            }
        }
        self.shutdown();
        Ok(())
    }

    /// Every held reply that can be sent now: the services', the actions'.
    fn flush_replies(&mut self, now: Instant) {
        let ep = self.ep.as_mut().expect("endpoints");
        let actions = self.goals.pending() || self.calibrations.pending();
        self.replies.flush(ep, actions, now);
        if actions {
            let gate = &self.replies.gate;
            self.goals.flush(gate, &ep.action, now);
            self.calibrations.flush(gate, &ep.calibrate, now);
        }
    }

    // --- shutdown ------------------------------------------------------------------------

    fn shutdown(&mut self) {
        let now = self.clock.now().unwrap_or_default();
        let mut outs = std::mem::take(&mut self.outs);
        self.core.shutdown(now, &mut outs);
        self.publish(&mut outs);
        self.answer_unfinished_tares();
        // Let the reliable writers deliver the zero twist and the results.
        std::thread::sleep(SHUTDOWN_FLUSH);
        logging::detach_rosout();
        drop(self.ep.take());
        // Dropping the node tells peers (ros_discovery_info) it is gone.
        drop(self.node.take());
        std::thread::sleep(Duration::from_millis(50));
        drop(self.context.take());
        info!(target: "compliant_pivot", "left the ROS graph");
        if alloc_count::ENABLED {
            info!(target: "compliant_pivot::alloc", "{}", self.alloc.summary());
        }
        if sample_phases::ENABLED {
            info!(target: "compliant_pivot::phases", "{}", sample_phases::line("node", &self.phases));
        }
    }
}
