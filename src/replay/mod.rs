//! `compliant_pivot_replay`: the node's estimator and controller run offline
//! on a rosbag2 MCAP recording, as fast as the machine goes.
//!
//! The file is streamed ([`reader`]: one record, or one chunk, in memory at a
//! time) and its messages are taken in log order: recorders (rosbag2,
//! `scripts/record_mcap.py`) write in callback order, which lags reception
//! by the executor's backlog, so messages up to `--reorder-window` seconds
//! out of log order in the file are put back in order (a heap of that many
//! seconds of messages: memory stays flat in the file's length). Each
//! message's log time (the recorder's reception time) stands for the node's
//! clock at its arrival (`/clock` under `use_sim_time`); no wall clock is read. The code is the live
//! node's: its [`NodeCore`] takes the poses, the TF messages and every wrench
//! (the stamp checks, the poses or why there are none, the engine's step or
//! the idle output), and its timer raises the stale-wrench fault for a gap
//! longer than `timeouts.wrench`; the messages are those of [`convert`] and
//! [`outputs`]. Goals, `~/tare` and runtime parameter changes are not in a
//! recording and are not replayed: the engine runs without a goal (the
//! estimator runs, the command is zero) unless faulted.
//!
//! Every sample's outputs are written ([`writer`]): `~/state`,
//! `~/cmd_twist`, `~/object_pose`, `~/contact_wrench` (not decimated to the
//! node's output rates), stamped as the node stamps them, logged at the
//! wrench's log time.

mod cli;
mod reader;
pub mod schemas;
pub mod writer;

use crate::cli::{DEFAULT_NAMESPACE, DEFAULT_NODE_NAME, build_config};
use crate::cycle::Formed;
use crate::node_core::{NodeCore, Out};
use crate::ros::args::{self, Names};
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use crate::topics::Topics;
use crate::{convert, outputs};
use byteorder::{BigEndian, LittleEndian};
use clap::{CommandFactory, FromArgMatches, Parser};
use compliant_pivot_core::params::{Config, PoseSource};
use compliant_pivot_core::report::{Output, Poses};
use reader::{Channel, Event, Reader};
use serde::de::DeserializeOwned;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::io::Read;
use std::path::PathBuf;
use std::process::ExitCode;

/// Why a replay failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    #[error("{0}")]
    Io(String),
    #[error("not an MCAP file (bad magic)")]
    NotMcap,
    #[error(
        "truncated file: it ends in the middle of a record after {offset} bytes ({detail}); a recording that was not closed can be repaired with `mcap recover`"
    )]
    Truncated { offset: u64, detail: String },
    #[error("MCAP: {0}")]
    Mcap(String),
    #[error("no {what} topic {topic} in the recording (topics: {available})")]
    MissingTopic {
        what: &'static str,
        topic: String,
        available: String,
    },
    #[error(
        "topic {topic}: schema '{name}' with encoding '{encoding}', expected {expected} with encoding ros2msg or ros2idl"
    )]
    UnknownSchema {
        topic: String,
        name: String,
        encoding: String,
        expected: String,
    },
    #[error("topic {topic}: message encoding '{encoding}', expected cdr")]
    UnknownEncoding { topic: String, encoding: String },
    #[error("topic {topic}: a message logged at {log_time} ns does not decode as {ty}: {why}")]
    Decode {
        topic: String,
        ty: String,
        log_time: u64,
        why: String,
    },
    #[error("parameters: {0}")]
    Params(String),
}

/// The input topics, resolved as the node resolves them (or overridden).
#[derive(Debug, Clone)]
pub struct InputTopics {
    pub wrench: String,
    pub ee_pose: String,
    pub surface_pose: String,
    pub tf: String,
    pub tf_static: String,
    pub clock: String,
}

impl InputTopics {
    pub fn of(t: &Topics) -> InputTopics {
        InputTopics {
            wrench: t.wrench.clone(),
            ee_pose: t.ee_pose.clone(),
            surface_pose: t.surface_pose.clone(),
            tf: t.tf.clone(),
            tf_static: t.tf_static.clone(),
            clock: t.clock.clone(),
        }
    }
}

/// The output topics (the node's resolved names).
#[derive(Debug, Clone)]
pub struct OutputTopics {
    pub state: String,
    pub cmd_twist: String,
    pub object_pose: String,
    pub contact_wrench: String,
}

impl OutputTopics {
    pub fn of(t: &Topics) -> OutputTopics {
        OutputTopics {
            state: t.state.clone(),
            cmd_twist: t.cmd_twist.clone(),
            object_pose: t.object_pose.clone(),
            contact_wrench: t.contact_wrench.clone(),
        }
    }
}

/// What one cycle produced, stamped as the node stamps it.
pub struct Cycle<'a> {
    /// Log time of the message that caused it [ns].
    pub log_time: u64,
    pub stamp: Time,
    pub output: &'a Output,
    /// The engine's poses at that output.
    pub poses: Poses,
}

/// Counts of a replay.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    pub messages: u64,
    pub wrenches: u64,
    pub poses: u64,
    /// Wrenches that ran Engine::step.
    pub samples: u64,
    /// Wrenches that gave the idle output (an input missing).
    pub waiting: u64,
    /// Faults raised (stamp checks, stale inputs, refused poses).
    pub faults: u64,
    pub rejected_poses: u64,
    /// Wrenches refused before the first /clock (use_sim_time).
    pub before_clock: u64,
    /// Messages taken after a later one: out of log order by more than the reorder window.
    pub out_of_order: u64,
    /// Log time span of the file's messages [ns].
    pub first_log_time: Option<u64>,
    pub last_log_time: Option<u64>,
    /// Each input topic with the QoS its publishers offered, as recorded
    /// (rosbag2's `offered_qos_profiles`, described by `reader::describe_qos`).
    pub input_qos: Vec<(String, String)>,
}

impl Summary {
    pub fn duration(&self) -> f64 {
        match (self.first_log_time, self.last_log_time) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 * 1e-9,
            _ => 0.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Wrench,
    Ee,
    Surface,
    Tf,
    TfStatic,
    Clock,
    Ignored,
}

impl Role {
    fn ros_type(self) -> &'static str {
        match self {
            Role::Wrench => "geometry_msgs/WrenchStamped",
            Role::Ee | Role::Surface => "geometry_msgs/PoseStamped",
            Role::Tf | Role::TfStatic => "tf2_msgs/TFMessage",
            Role::Clock => "rosgraph_msgs/Clock",
            Role::Ignored => "",
        }
    }
}

/// A CDR payload with its encapsulation header (plain CDR, either endianness).
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, String> {
    if data.len() < 4 {
        return Err(format!(
            "{} bytes, shorter than the CDR encapsulation header",
            data.len()
        ));
    }
    let body = &data[4..];
    let r = match (data[0], data[1]) {
        (0, 1) => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        (0, 0) => cdr_encoding::from_bytes::<T, BigEndian>(body),
        (a, b) => {
            return Err(format!(
                "encapsulation {a:02x}{b:02x} is not plain CDR (00 00 or 00 01)"
            ));
        }
    };
    r.map(|(v, _)| v).map_err(|e| e.to_string())
}

/// The node's per-message logic without DDS.
pub struct Replayer {
    /// The live node's core, driven by the file's messages.
    core: NodeCore,
    /// Its outputs (the replay writes every sample's own, below).
    outs: Vec<Out>,
    topics: InputTopics,
    roles: HashMap<u16, Role>,
    sim_now: Option<NodeTime>,
    pub summary: Summary,
}

impl Replayer {
    pub fn new(cfg: Config, topics: InputTopics) -> Replayer {
        Replayer {
            core: NodeCore::new(
                cfg,
                (topics.ee_pose.clone(), topics.surface_pose.clone()),
                NodeTime::default(),
            ),
            outs: Vec::new(),
            topics,
            roles: HashMap::new(),
            sim_now: None,
            summary: Summary::default(),
        }
    }

    pub fn config(&self) -> &Config {
        self.core.config()
    }

    fn role_of(&self, topic: &str) -> Role {
        let t = &self.topics;
        let tf = self.config().general.pose_source == PoseSource::Tf;
        let topics = !tf;
        if topic == t.wrench {
            Role::Wrench
        } else if topics && topic == t.ee_pose {
            Role::Ee
        } else if topics && topic == t.surface_pose {
            Role::Surface
        } else if tf && topic == t.tf {
            Role::Tf
        } else if tf && topic == t.tf_static {
            Role::TfStatic
        } else if self.config().general.use_sim_time && topic == t.clock {
            Role::Clock
        } else {
            Role::Ignored
        }
    }

    /// A new channel: what it is to the node, checked.
    pub fn on_channel(&mut self, c: &Channel) -> Result<(), ReplayError> {
        let role = self.role_of(&c.topic);
        if role != Role::Ignored {
            let expected = role.ros_type();
            let name_ok =
                c.schema_name == schemas::schema_name(expected) || c.schema_name == expected;
            let enc_ok = c.schema_encoding == "ros2msg" || c.schema_encoding == "ros2idl";
            if !name_ok || !enc_ok {
                return Err(ReplayError::UnknownSchema {
                    topic: c.topic.clone(),
                    name: c.schema_name.clone(),
                    encoding: c.schema_encoding.clone(),
                    expected: schemas::schema_name(expected),
                });
            }
            if c.message_encoding != "cdr" {
                return Err(ReplayError::UnknownEncoding {
                    topic: c.topic.clone(),
                    encoding: c.message_encoding.clone(),
                });
            }
        }
        if role != Role::Ignored {
            self.summary.input_qos.push((
                c.topic.clone(),
                reader::describe_qos(&c.offered_qos_profiles),
            ));
        }
        self.roles.insert(c.id, role);
        Ok(())
    }

    /// The node's clock at a message logged at `log_time`.
    fn now(&self, log_time: u64) -> Option<NodeTime> {
        if self.config().general.use_sim_time {
            self.sim_now
        } else {
            Some(NodeTime::from_nanos(log_time as i64))
        }
    }

    /// One message; `emit` gets each cycle's output.
    pub fn on_message(
        &mut self,
        m: &reader::Message,
        topic: &str,
        emit: &mut dyn FnMut(Cycle) -> Result<(), ReplayError>,
    ) -> Result<(), ReplayError> {
        let role = self
            .roles
            .get(&m.channel_id)
            .copied()
            .unwrap_or(Role::Ignored);
        self.summary.messages += 1;
        self.summary.first_log_time.get_or_insert(m.log_time);
        self.summary.last_log_time = Some(m.log_time);
        if role == Role::Ignored {
            return Ok(());
        }
        self.tick(m.log_time, emit)?;
        // Published live; a replay writes every sample's outputs itself.
        self.outs.clear();
        match role {
            Role::Clock => {
                let c: Clock = dec(m, topic, role)?;
                self.sim_now = Some(NodeTime::from_msg(c.clock));
            }
            Role::Ee | Role::Surface => {
                let p: PoseStamped = dec(m, topic, role)?;
                self.summary.poses += 1;
                let now = self.now(m.log_time).unwrap_or_default();
                let is_ee = role == Role::Ee;
                if self.core.on_pose(is_ee, &p, now, &mut self.outs).is_err() {
                    self.summary.rejected_poses += 1;
                }
            }
            Role::Tf | Role::TfStatic => {
                let t: TFMessage = dec(m, topic, role)?;
                self.summary.poses += 1;
                let now = self.now(m.log_time).unwrap_or_default();
                let is_static = role == Role::TfStatic;
                if self.core.on_tf(t, is_static, now, &mut self.outs).is_err() {
                    self.summary.rejected_poses += 1;
                }
            }
            Role::Wrench => {
                let w: WrenchStamped = dec(m, topic, role)?;
                self.summary.wrenches += 1;
                self.wrench_message(&w, m.log_time, emit)?;
            }
            Role::Ignored => {}
        }
        Ok(())
    }

    /// The node's timers at `log_time`: no wrench for longer than its
    /// timeout is a fault, whose zero output `emit` gets.
    fn tick(
        &mut self,
        log_time: u64,
        emit: &mut dyn FnMut(Cycle) -> Result<(), ReplayError>,
    ) -> Result<(), ReplayError> {
        if let Some(now) = self.now(log_time)
            && self.core.tick(now, &mut self.outs).is_some()
        {
            self.summary.faults += 1;
            let stamp = now.msg();
            let out = self.core.engine().idle_output(stamp.seconds());
            emit(Cycle {
                log_time,
                stamp,
                output: &out,
                poses: self.core.engine().poses(),
            })?;
        }
        Ok(())
    }

    /// A wrench message: one sample, whose output `emit` gets; under
    /// `use_sim_time`, refused before the first `/clock`.
    fn wrench_message(
        &mut self,
        w: &WrenchStamped,
        log_time: u64,
        emit: &mut dyn FnMut(Cycle) -> Result<(), ReplayError>,
    ) -> Result<(), ReplayError> {
        match self.now(log_time) {
            Some(now) => {
                self.on_wrench(w, now);
                let core = &self.core;
                emit(Cycle {
                    log_time,
                    stamp: core.last_stamp(),
                    output: core.last(),
                    poses: core.engine().poses(),
                })?;
            }
            None => {
                self.summary.before_clock += 1;
                self.core.wrench_refused("before the first /clock".into());
            }
        }
        Ok(())
    }

    /// The node's per-sample path ([`NodeCore::on_wrench`]), counted.
    fn on_wrench(&mut self, w: &WrenchStamped, now: NodeTime) {
        match self.core.on_wrench(w, now, &mut self.outs) {
            Formed::Stepped => self.summary.samples += 1,
            Formed::Waiting(_) => self.summary.waiting += 1,
            Formed::Refused => {}
        }
        self.outs.clear();
        if self.core.last().events.raised.is_some() {
            self.summary.faults += 1;
        }
    }

    /// After the last message: the inputs the node needs that the file lacks.
    pub fn check_topics(&self, channels: &[Channel]) -> Result<(), ReplayError> {
        let has = |role: Role| self.roles.values().any(|r| *r == role);
        let mut topics: Vec<String> = channels
            .iter()
            .map(|c| format!("{} [{}]", c.topic, c.schema_name))
            .collect();
        topics.sort();
        let available = if topics.is_empty() {
            "none".to_string()
        } else {
            topics.join(", ")
        };
        let missing = |what, topic: &str| ReplayError::MissingTopic {
            what,
            topic: topic.to_string(),
            available: available.clone(),
        };
        let t = &self.topics;
        if !has(Role::Wrench) {
            return Err(missing("wrench", &t.wrench));
        }
        match self.config().general.pose_source {
            PoseSource::Topics => {
                if !has(Role::Ee) {
                    return Err(missing("end-effector pose", &t.ee_pose));
                }
                if !has(Role::Surface) {
                    return Err(missing("surface pose", &t.surface_pose));
                }
            }
            PoseSource::Tf => {
                if !has(Role::Tf) && !has(Role::TfStatic) {
                    return Err(missing("TF (pose_source: tf)", &t.tf));
                }
            }
        }
        if self.config().general.use_sim_time && !has(Role::Clock) {
            return Err(missing("clock (use_sim_time)", &t.clock));
        }
        Ok(())
    }
}

/// Default of `--compression`: none, as `ros2 bag record` writes by default;
/// the output is written at over a hundred times real time and compression is
/// most of the cost then (15 s at 1 kHz: 15 MB plain, 8.5 MB lz4, 7.4 MB zstd;
/// lz4 takes ~1.5x and zstd ~2.5x the time of the whole replay without it).
pub const COMPRESSION: &str = "none";

/// Default of `--reorder-window`: recorders write in callback order, which
/// lags reception (the log time) by their executor's backlog.
pub const REORDER_WINDOW: f64 = 1.0;

/// Messages held back until no earlier log time can come (within the window).
struct Reorder {
    window: u64,
    heap: BinaryHeap<Reverse<(u64, u64)>>,
    held: HashMap<u64, reader::Message>,
    seq: u64,
    newest: u64,
}

impl Reorder {
    fn new(window_s: f64) -> Reorder {
        Reorder {
            window: (window_s.max(0.0) * 1e9) as u64,
            heap: BinaryHeap::new(),
            held: HashMap::new(),
            seq: 0,
            newest: 0,
        }
    }

    fn push(&mut self, m: reader::Message) {
        self.newest = self.newest.max(m.log_time);
        self.seq += 1;
        self.heap.push(Reverse((m.log_time, self.seq)));
        self.held.insert(self.seq, m);
    }

    /// The earliest message, if it is older than the window (or `all`).
    fn pop(&mut self, all: bool) -> Option<reader::Message> {
        let &Reverse((t, seq)) = self.heap.peek()?;
        if !all && t.saturating_add(self.window) > self.newest {
            return None;
        }
        self.heap.pop();
        self.held.remove(&seq)
    }
}

/// A message of `role` decoded, or the error naming its topic, type and time.
fn dec<T: DeserializeOwned>(
    m: &reader::Message,
    topic: &str,
    role: Role,
) -> Result<T, ReplayError> {
    decode(&m.data).map_err(|why| ReplayError::Decode {
        topic: topic.to_string(),
        ty: schemas::schema_name(role.ros_type()),
        log_time: m.log_time,
        why,
    })
}

/// Replay a whole recording from `src` in log order (messages up to
/// `reorder_window` seconds out of it in the file are put back in order;
/// 0: file order); `emit` gets every cycle's output.
pub fn replay<R: Read>(
    src: R,
    cfg: Config,
    topics: InputTopics,
    reorder_window: f64,
    emit: &mut dyn FnMut(Cycle) -> Result<(), ReplayError>,
) -> Result<Summary, ReplayError> {
    let mut r = Reader::new(src);
    let mut rp = Replayer::new(cfg, topics);
    let mut q = Reorder::new(reorder_window);
    let mut last = 0u64;
    let mut run = |r: &Reader<R>, rp: &mut Replayer, m: reader::Message| {
        if m.log_time < last {
            rp.summary.out_of_order += 1;
        }
        last = last.max(m.log_time);
        let topic = r
            .channel(m.channel_id)
            .map(|c| c.topic.as_str())
            .unwrap_or("");
        rp.on_message(&m, topic, emit)
    };
    while let Some(ev) = r.next_event()? {
        match ev {
            Event::Channel(c) => rp.on_channel(&c)?,
            Event::Message(m) => {
                q.push(m);
                while let Some(m) = q.pop(false) {
                    run(&r, &mut rp, m)?;
                }
            }
        }
    }
    while let Some(m) = q.pop(true) {
        run(&r, &mut rp, m)?;
    }
    let channels: Vec<Channel> = r.channels().cloned().collect();
    rp.check_topics(&channels)?;
    Ok(rp.summary)
}

#[cfg(test)]
mod tests;

pub use cli::{Sinks, main_with_args};
