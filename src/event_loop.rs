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

use crate::args::Names;
use crate::clock::{Clock, NodeTime};
use crate::context::{Topics, make_context};
use crate::cycle::{self, Formed};
use crate::diagnostics::{self, Counters, Snapshot};
use crate::endpoints::{Endpoints, T_ACTION, T_CLOCK, T_POSES, T_SERVICES, T_WRENCH};
use crate::goal_server::GoalServer;
use crate::inputs::{Block, Inputs};
use crate::logging::Throttle;
use crate::msg::*;
use crate::outputs::{self, Schedule};
use crate::replies::{Gate, Replies};
use crate::{convert, logging, markers, services, signal};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::Events;
use compliant_pivot_core::params::Config;
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::{FaultKind, Input};
use log::{debug, info, warn};
use ros2_client::dds::rustdds::mio1::{Events as PollEvents, Poll};
use ros2_client::{Context, Node, NodeName, NodeOptions};
use std::time::{Duration, Instant};

/// Longest poll sleep: bounds the latency of stale-input detection, of the
/// idle heartbeat and of a signal that lands just before the poll.
const TICK: Duration = Duration::from_millis(10);
/// Time given to reliable writers to deliver the final messages on shutdown.
const SHUTDOWN_FLUSH: Duration = Duration::from_millis(150);
/// At most this many samples are taken from one reader per wake-up.
const MAX_TAKE: usize = 2000;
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
    inputs: Inputs,
    schedule: Schedule,
    goals: GoalServer,
    /// The last output, for diagnostics and a goal's final state.
    last: Output,
    last_stamp: Time,
    last_fault: Option<FaultKind>,
    counters: Counters,
    diag_window_start: NodeTime,
    clock: Clock,
    /// Wall time of the last "waiting for /clock" diagnostics.
    clock_wait_reported: Option<Instant>,
    throttle: Throttle,
    warned_sensor_frame: bool,
    warned_zero_stamp: bool,
}

impl Runtime {
    pub fn new(cfg: Config, names: Names, rosout: bool) -> Result<Runtime, String> {
        let topics = Topics::resolve(&names)?;
        let context = make_context()?;
        // One node per name (crate::graph): nobody has it, before the node exists.
        let mut graph = crate::graph::Watch::open(context.domain_participant(), &names.fqn())?;
        let seen = graph.settle()?;
        debug!(target: "compliant_pivot", "graph: name free ({seen:?})");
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
            let logger = logging::logger_name(&names.namespace, &names.node);
            logging::attach_rosout(node.logging_handle(), &logger);
        }
        let mut ep = Endpoints::new(&mut node, &context, &names, &topics, &cfg)?;
        let poll = Poll::new().map_err(|e| format!("mio poll: {e}"))?;
        ep.register(poll.registry())
            .map_err(|e| format!("registering readers: {e}"))?;
        // Our node is in the graph now: the claim on the name can go.
        drop(graph);
        let clock = Clock::new(cfg.general.use_sim_time);
        let now = clock.now().unwrap_or_default();
        let engine = Engine::new(cfg);
        let rt = Runtime {
            replies: Replies::new(Gate::new(context.domain_participant()), &topics),
            schedule: Schedule::new(engine.config(), now),
            last: engine.idle_output(0.0),
            engine,
            names,
            topics,
            poll,
            ep: Some(ep),
            node: Some(node),
            context: Some(context),
            inputs: Inputs::default(),
            goals: GoalServer::default(),
            last_stamp: Time::default(),
            last_fault: None,
            counters: Counters::default(),
            diag_window_start: now,
            clock,
            clock_wait_reported: None,
            throttle: Throttle::default(),
            warned_sensor_frame: false,
            warned_zero_stamp: false,
        };
        rt.ep().params.announce(&rt.engine);
        Ok(rt)
    }

    fn ep(&self) -> &Endpoints {
        self.ep.as_ref().expect("endpoints live until shutdown")
    }

    fn cfg(&self) -> &Config {
        self.engine.config()
    }

    /// Run until SIGINT/SIGTERM; then stop, publish a final zero twist and leave.
    pub fn run(mut self) -> Result<(), String> {
        let mut events = PollEvents::with_capacity(64);
        let text = crate::context::describe(&self.names, &self.topics, self.cfg());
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
            if clock || poses {
                self.drain_clock();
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
            let ep = self.ep.as_mut().expect("endpoints");
            self.replies.flush(ep, Instant::now());
            match self.clock.now() {
                Some(now) => self.timers(now),
                None => self.waiting_for_clock(),
            }
        }
        self.shutdown();
        Ok(())
    }

    // --- inputs --------------------------------------------------------------------------

    /// The node's time now, as a stamp (zero under simulated time before the first /clock).
    fn stamp_now(&self) -> Time {
        self.clock.now().map(NodeTime::msg).unwrap_or_default()
    }

    fn drain_clock(&mut self) {
        let Some(sub) = self.ep().clock.as_ref() else {
            return;
        };
        let mut last = None;
        for _ in 0..MAX_TAKE {
            match sub.take() {
                Ok(Some((m, _))) => last = Some(m.clock),
                _ => break,
            }
        }
        if let Some(t) = last {
            self.clock.on_clock(t);
        }
    }

    /// Under simulated time before the first /clock: nothing is published but
    /// this, once a second (wall clock), and a log line.
    fn waiting_for_clock(&mut self) {
        let wall = Instant::now();
        if self
            .clock_wait_reported
            .is_some_and(|t| wall.saturating_duration_since(t) < Duration::from_secs(1))
        {
            return;
        }
        self.clock_wait_reported = Some(wall);
        let why = format!("use_sim_time: waiting for {}", self.topics.clock);
        if self.throttle.ready("clock", wall) {
            info!(target: "compliant_pivot", "{why}; publishing nothing until it comes");
        }
        let msg = diagnostics::waiting(&self.names.fqn(), &self.cfg().frames.sensor, &why);
        if self.ep().diagnostics.publish(msg).is_err() {
            self.counters.dropped_writes += 1;
        }
    }

    fn drain_poses(&mut self) {
        // Before the first /clock, poses keep time zero (a /tf_static must not be lost).
        let now = self.clock.now().unwrap_or_default();
        let wall = Instant::now();
        let base = self.cfg().frames.base.clone();
        let mut rejected = Vec::new();
        let Runtime {
            ep,
            inputs,
            throttle,
            ..
        } = self;
        let ep = ep.as_ref().expect("endpoints");
        for (is_ee, sub) in [(true, &ep.ee_pose), (false, &ep.surface_pose)] {
            let Some(sub) = sub else { continue };
            for _ in 0..MAX_TAKE {
                match sub.take() {
                    Ok(Some((m, _))) => {
                        if let Err(why) = inputs.on_pose(is_ee, &m, &base, now) {
                            let key = if is_ee { "ee_reject" } else { "surface_reject" };
                            if throttle.ready(key, wall) {
                                warn!(target: "compliant_pivot", "ignoring a pose message: {why}");
                            }
                            rejected.push(if is_ee {
                                Input::EePose
                            } else {
                                Input::SurfacePose
                            });
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        debug!(target: "compliant_pivot", "pose read error: {e:?}");
                        break;
                    }
                }
            }
        }
        for (is_static, sub) in [(false, &ep.tf), (true, &ep.tf_static)] {
            let Some(sub) = sub else { continue };
            for _ in 0..MAX_TAKE {
                match sub.take() {
                    Ok(Some((m, _))) => {
                        if let Err(why) = inputs.on_tf(m, is_static, now) {
                            if throttle.ready("tf_reject", wall) {
                                warn!(target: "compliant_pivot", "ignoring a {why}");
                            }
                            rejected.push(Input::EePose);
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        debug!(target: "compliant_pivot", "tf read error: {e:?}");
                        break;
                    }
                }
            }
        }
        // A refused input during a goal ends it, as a refused wrench sample does.
        if let Some(input) = rejected.first()
            && self.engine.active_goal().is_some()
        {
            let ev = self.engine.raise_fault(FaultKind::RejectedInput(*input));
            let stamp = self.stamp_now();
            self.handle(ev, stamp);
        }
    }

    fn drain_wrench(&mut self) {
        for _ in 0..MAX_TAKE {
            let m = match self.ep().wrench.take() {
                Ok(Some((m, _))) => m,
                Ok(None) => break,
                Err(e) => {
                    self.inputs.wrench.reject(format!("{e:?}"));
                    break;
                }
            };
            // The clock and the poses are read after the wrench is taken, woken
            // or not: whatever a peer published before this wrench is in their
            // queues by now (a lock-step simulation publishes /clock and the
            // poses of a step before its wrench), and a readiness notification
            // lost under load cannot leave them to go stale.
            self.drain_clock();
            self.drain_poses();
            match self.clock.now() {
                Some(now) => self.on_wrench(m, now),
                None => self.inputs.wrench.reject("before the first /clock".into()),
            }
        }
    }

    fn poses(
        &self,
        now: NodeTime,
    ) -> Result<(nalgebra::Isometry3<f64>, nalgebra::Isometry3<f64>), Block> {
        let t = &self.topics;
        self.inputs
            .poses(self.cfg(), (&t.ee_pose, &t.surface_pose), now)
    }

    fn on_wrench(&mut self, w: WrenchStamped, now: NodeTime) {
        if w.header.stamp.is_zero() && !self.warned_zero_stamp {
            warn!(target: "compliant_pivot", "wrench messages carry no stamp; using the receive time");
            self.warned_zero_stamp = true;
        }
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
        let t = &self.topics;
        let (stamp, out, formed) = cycle::on_wrench(
            &mut self.engine,
            &mut self.inputs,
            (&t.ee_pose, &t.surface_pose),
            &w,
            now,
        );
        match formed {
            Formed::Waiting(why) if self.throttle.ready("waiting", Instant::now()) => {
                info!(target: "compliant_pivot", "waiting for inputs: {why}");
            }
            Formed::Stepped if out.events.cleared.is_some() => {
                info!(target: "compliant_pivot", "fault cleared: inputs good again (a new goal is needed)");
            }
            _ => {}
        }
        self.emit(&out, stamp, now, true);
    }

    // --- events and outputs --------------------------------------------------------------

    /// Act on what the engine reported: log faults, end goals (with a zero twist when one fails).
    fn handle(&mut self, events: Events, report_stamp: Time) {
        if let Some(kind) = events.raised {
            warn!(target: "compliant_pivot", "fault: {kind}; commanding zero twist");
            self.last_fault = Some(kind);
        }
        if let Some((ticket, outcome)) = events.ended {
            let surface = self.cfg().frames.surface.clone();
            let final_state = convert::contact_state(self.engine.report(), report_stamp, &surface);
            let ep = self.ep.as_ref().expect("endpoints");
            self.goals
                .finish(&ep.action, &mut self.replies, ticket, &outcome, final_state);
            if !outcome.success() {
                self.publish_zero(report_stamp);
            }
        }
    }

    fn publish_twist(&mut self, msg: TwistStamped) {
        let zero = msg.twist == Twist::default();
        match self.ep().twist.publish(msg) {
            Ok(()) => self.counters.published_twists += 1,
            Err(_) => self.counters.dropped_writes += 1,
        }
        self.schedule.sent_twist(zero);
    }

    fn publish_zero(&mut self, stamp: Time) {
        let msg = outputs::zero_or(self.cfg(), Twist::default(), stamp);
        self.publish_twist(msg);
    }

    /// Publish what a cycle produced, each output at its rate.
    fn emit(&mut self, out: &Output, stamp: Time, now: NodeTime, from_sample: bool) {
        self.handle(out.events, stamp);
        let (twist, nonfinite) = outputs::twist_stamped(self.cfg(), out, stamp);
        if nonfinite {
            self.counters.nonfinite_outputs += 1;
        }
        let zero = twist.twist == Twist::default();
        let goal_id = self.goals.active_id(&self.engine);
        let due = self
            .schedule
            .plan(now, from_sample, zero, goal_id.is_some());
        if due.twist {
            self.publish_twist(twist);
        }
        self.last = *out;
        self.last_stamp = stamp;
        let cfg = self.cfg();
        let ep = self.ep.as_ref().expect("endpoints");
        let mut dropped = 0;
        if due.state || due.feedback {
            let state = convert::contact_state(&out.report, stamp, &cfg.frames.surface);
            if due.state {
                let (pose, wrench) = outputs::estimate_messages(cfg, out, stamp);
                dropped += ep.state.publish(state.clone()).is_err() as u64;
                dropped += ep.object_pose.publish(pose).is_err() as u64;
                dropped += ep.contact_wrench.publish(wrench).is_err() as u64;
            }
            if due.feedback
                && let Some(id) = goal_id
            {
                dropped += ep
                    .action
                    .send_feedback(id, ManipulateFeedback { state })
                    .is_err() as u64;
            }
        }
        if due.markers {
            let m = markers::markers(out, stamp, &cfg.frames.base);
            dropped += ep.markers.publish(m).is_err() as u64;
        }
        self.counters.dropped_writes += dropped;
    }

    // --- timers --------------------------------------------------------------------------

    fn timers(&mut self, now: NodeTime) {
        match (
            self.inputs.wrench.last,
            self.inputs.wrench_stale(self.cfg(), now),
        ) {
            // No sample can be formed: zero twists at the heartbeat rate.
            (None, _) => self.heartbeat(now),
            (Some(_), Some(kind)) => {
                let ev = self.engine.raise_fault(kind);
                let stamp = now.msg();
                self.handle(ev, stamp);
                if ev.raised.is_some() {
                    self.publish_zero(stamp);
                }
                self.heartbeat(now);
            }
            (Some(_), None) => {}
        }
        if self.schedule.diagnostics.due(now) {
            self.publish_diagnostics(now);
        }
    }

    fn heartbeat(&mut self, now: NodeTime) {
        if !self.schedule.heartbeat_due(now) {
            return;
        }
        let stamp = now.msg();
        let out = self.engine.idle_output(stamp.seconds());
        self.emit(&out, stamp, now, false);
    }

    fn publish_diagnostics(&mut self, now: NodeTime) {
        let seconds = now
            .saturating_duration_since(self.diag_window_start)
            .as_secs_f64();
        self.diag_window_start = now;
        self.inputs.close_window(seconds);
        let waiting = match self.poses(now) {
            Err(Block::Waiting(why)) => Some(why),
            _ => None,
        };
        let fqn = self.names.fqn();
        let msg = diagnostics::diagnostics(&Snapshot {
            fqn: &fqn,
            cfg: self.cfg(),
            topics: &self.topics,
            inputs: &self.inputs,
            now,
            stamp: now.msg(),
            waiting,
            health: self.engine.health(),
            report: &self.last.report,
            mode: self.engine.mode(),
            fault: self.engine.standing_fault(),
            last_fault: self.last_fault,
            active_goal: self.goals.active_id(&self.engine).map(|g| format!("{g:?}")),
            counters: self.counters,
        });
        if self.ep().diagnostics.publish(msg).is_err() {
            self.counters.dropped_writes += 1;
        }
    }

    // --- services and the action ---------------------------------------------------------

    fn serve_services(&mut self) {
        let Runtime {
            ep,
            engine,
            replies,
            ..
        } = self;
        let ep = ep.as_mut().expect("endpoints");
        services::serve_tare(&ep.tare, &mut replies.tare, &replies.gate, engine);
        let (stopped, stop_served) =
            services::serve_stop(&ep.stop, &mut replies.stop, &replies.gate, engine);
        let changed = ep.params.serve(engine, &replies.gate);
        if !changed.is_empty() {
            debug!(target: "compliant_pivot", "parameters changed: {}", changed.join(", "));
        }
        let stamp = self.stamp_now();
        if stop_served && stopped.ended.is_none() {
            // A stop with no goal still commands zero at once.
            self.publish_zero(stamp);
        }
        self.handle(stopped, stamp);
    }

    fn serve_action(&mut self) {
        let now = self.clock.now();
        let waiting = match now.map(|t| self.poses(t)) {
            None => Some(format!("use_sim_time: waiting for {}", self.topics.clock)),
            Some(Err(Block::Waiting(why))) => Some(why),
            Some(_) => None,
        };
        let ep = self.ep.as_ref().expect("endpoints");
        if self.goals.serve_goals(
            &ep.action,
            &mut self.replies,
            &mut self.engine,
            waiting.as_deref(),
        ) {
            self.schedule.feedback.restart(now.unwrap_or_default());
        }
        let cancelled = self
            .goals
            .serve_cancels(&ep.action, &mut self.replies, &mut self.engine);
        self.goals.serve_results(&ep.action, &mut self.replies);
        let stamp = self.stamp_now();
        self.handle(cancelled, stamp);
    }

    // --- shutdown ------------------------------------------------------------------------

    fn shutdown(&mut self) {
        let stamp = self.stamp_now();
        let ev = self.engine.shutdown();
        self.handle(ev, stamp);
        self.publish_zero(stamp);
        // Let the reliable writers deliver the zero twist and the results.
        std::thread::sleep(SHUTDOWN_FLUSH);
        logging::detach_rosout();
        drop(self.ep.take());
        // Dropping the node tells peers (ros_discovery_info) it is gone.
        drop(self.node.take());
        std::thread::sleep(Duration::from_millis(50));
        drop(self.context.take());
        info!(target: "compliant_pivot", "left the ROS graph");
    }
}
