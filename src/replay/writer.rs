//! The replay's outputs: an MCAP file in rosbag2's layout (profile `ros2`,
//! schemas `ros2msg` named `pkg/msg/Type`, messages `cdr` with the 4-byte
//! encapsulation header, channels named as the node's resolved topics, each
//! with rosbag2's `offered_qos_profiles` metadata: the node's own QoS, see
//! [`offered_qos_profiles`]) and a CSV of every ContactState.

use super::ReplayError;
use super::schemas;
use crate::ros::msg::ContactState;
use byteorder::LittleEndian;
use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Liveliness, Reliability};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// CDR, little endian, with the encapsulation header (`00 01 00 00`) DDS and rosbag2 put first.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, ReplayError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg)
        .map_err(|e| ReplayError::Mcap(format!("CDR encoding: {e}")))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// rmw's `RMW_DURATION_INFINITE` ({9223372036, 854775807}), what the graph
/// reports, and rosbag2 records, for an infinite deadline, lifespan or lease.
pub const INFINITE: (u64, u32) = (9_223_372_036, 854_775_807);

/// The channel metadata value `offered_qos_profiles` of rosbag2's MCAP
/// storage plugin: one profile per publisher, as YAML text.
///
/// The format is rosbag2's metadata version 9, followed from
/// `rosbag2_storage/src/rosbag2_storage/qos.cpp` (`YAML::convert<rclcpp::QoS>::encode`,
/// `serialize_rclcpp_qos_vector`: `YAML::Dump` of a sequence) and
/// `rosbag2_storage_mcap/src/mcap_storage.cpp` (`create_topic`: the key on each
/// channel's metadata), ros2/rosbag2 branch `jazzy` (0.26.5); the same two
/// functions, unchanged, on rolling after the April 2025 QoS change (#1960)
/// that Kilted branched from. Policies are rmw's short strings
/// (`rmw_qos_*_policy_to_str`: `keep_last`, `reliable`, `best_effort`,
/// `volatile`, `transient_local`, `automatic`, `manual_by_topic`; the same in
/// the Jazzy and Kilted librmw), durations `{sec, nsec}` with
/// [`INFINITE`] for none. Both distros' readers auto-detect this string form
/// (and the integer form of version 8), so both read it.
pub fn offered_qos_profiles(profiles: &[QosProfile]) -> String {
    use std::fmt::Write as _;
    if profiles.is_empty() {
        return "[]".into();
    }
    let dur = |d: Option<std::time::Duration>| match d {
        None => INFINITE,
        Some(d) => (d.as_secs(), d.subsec_nanos()),
    };
    let mut out = String::new();
    for (i, q) in profiles.iter().enumerate() {
        let (history, depth) = match q.history {
            History::KeepLast { depth } => ("keep_last", depth),
            History::KeepAll => ("keep_all", 0),
        };
        let reliability = match q.reliability {
            Reliability::BestEffort => "best_effort",
            Reliability::Reliable { .. } => "reliable",
        };
        let durability = match q.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient_local",
        };
        let liveliness = match q.liveliness {
            Liveliness::Automatic => "automatic",
            Liveliness::ManualByTopic => "manual_by_topic",
        };
        if i > 0 {
            out.push('\n');
        }
        let _ = write!(
            out,
            "- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n  durability: {durability}\n"
        );
        for (key, d) in [("deadline", q.deadline), ("lifespan", q.lifespan)] {
            let (sec, nsec) = dur(d);
            let _ = write!(out, "  {key}:\n    sec: {sec}\n    nsec: {nsec}\n");
        }
        let (sec, nsec) = dur(q.liveliness_lease);
        let _ = write!(
            out,
            "  liveliness: {liveliness}\n  liveliness_lease_duration:\n    sec: {sec}\n    nsec: {nsec}\n  avoid_ros_namespace_conventions: false"
        );
    }
    out
}

/// An MCAP file of ROS 2 messages.
pub struct McapOut {
    w: mcap::Writer<BufWriter<File>>,
    seq: u32,
    /// The payload being encoded (reused: no allocation per message).
    buf: Vec<u8>,
}

fn werr(e: mcap::McapError) -> ReplayError {
    ReplayError::Mcap(format!("writing the output: {e}"))
}

impl McapOut {
    /// `compression` of the chunks: `none`, `lz4` or `zstd` (all three read by ros2 bag and Foxglove).
    pub fn create(path: &Path, compression: &str) -> Result<McapOut, ReplayError> {
        let compression = match compression {
            "none" => None,
            "lz4" => Some(mcap::Compression::Lz4),
            "zstd" => Some(mcap::Compression::Zstd),
            other => {
                return Err(ReplayError::Params(format!(
                    "--compression {other}: expected none, lz4 or zstd"
                )));
            }
        };
        let f = File::create(path)
            .map_err(|e| ReplayError::Io(format!("creating {}: {e}", path.display())))?;
        let w = mcap::WriteOptions::new()
            .compression(compression)
            .profile("ros2")
            .library(concat!(
                "compliant_pivot_replay ",
                env!("CARGO_PKG_VERSION")
            ))
            .create(BufWriter::with_capacity(1 << 20, f))
            .map_err(werr)?;
        Ok(McapOut {
            w,
            seq: 0,
            buf: Vec::with_capacity(4096),
        })
    }

    /// A channel `topic` of ROS type `ty` (`pkg/Type`) published with `qos`; its id.
    pub fn channel(&mut self, topic: &str, ty: &str, qos: &QosProfile) -> Result<u16, ReplayError> {
        let schema = self
            .w
            .add_schema(
                &schemas::schema_name(ty),
                "ros2msg",
                schemas::ros2msg(ty).as_bytes(),
            )
            .map_err(werr)?;
        let metadata = BTreeMap::from([(
            "offered_qos_profiles".to_string(),
            offered_qos_profiles(std::slice::from_ref(qos)),
        )]);
        self.w
            .add_channel(schema, topic, "cdr", &metadata)
            .map_err(werr)
    }

    pub fn write<T: Serialize>(
        &mut self,
        channel: u16,
        log_time: u64,
        msg: &T,
    ) -> Result<(), ReplayError> {
        self.buf.clear();
        self.buf.extend_from_slice(&[0, 1, 0, 0]);
        cdr_encoding::to_writer::<T, LittleEndian, _>(&mut self.buf, msg)
            .map_err(|e| ReplayError::Mcap(format!("CDR encoding: {e}")))?;
        self.seq = self.seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time,
            publish_time: log_time,
        };
        self.w
            .write_to_known_channel(&header, &self.buf)
            .map_err(werr)
    }

    pub fn finish(mut self) -> Result<(), ReplayError> {
        self.w.finish().map_err(werr)?;
        Ok(())
    }
}

/// The CSV's columns: the stamp, then every numeric field of ContactState
/// (arrays one column per element, booleans 0/1), then `update` and `fault`.
pub fn csv_header() -> String {
    let mut c: Vec<String> = [
        "stamp", "sec", "nanosec", "mode", "x_c", "theta_c", "f_c", "k_s",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    c.extend((0..16).map(|i| format!("cov{i}")));
    c.extend(["x_e", "y_e", "theta_e", "f_e", "tau_e"].map(String::from));
    c.extend((0..3).map(|i| format!("innovation{i}")));
    c.extend(["nis", "x_d", "theta_d", "f_d"].map(String::from));
    c.extend((0..3).map(|i| format!("error{i}")));
    c.extend((0..3).map(|i| format!("command{i}")));
    c.extend(
        [
            "in_contact",
            "saturated",
            "force_guard",
            "adapting",
            "initialised",
            "update",
            "fault",
        ]
        .map(String::from),
    );
    c.join(",")
}

fn quoted(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

/// One CSV row (no newline); floats in their shortest round-trip form (ryu:
/// parsing gives the same bits; `NaN`, `inf` as such).
pub fn csv_row(s: &ContactState) -> String {
    let mut out = String::with_capacity(1024);
    push_row(&mut out, s);
    out
}

fn push_row(out: &mut String, s: &ContactState) {
    use std::fmt::Write as _;
    let t = s.header.stamp;
    let _ = write!(
        out,
        "{}.{:09},{},{},{}",
        t.sec, t.nanosec, t.sec, t.nanosec, s.mode
    );
    let mut buf = ryu::Buffer::new();
    let mut num = |x: f64| {
        out.push(',');
        out.push_str(buf.format(x));
    };
    for x in [s.x_c, s.theta_c, s.f_c, s.k_s] {
        num(x);
    }
    s.covariance.iter().for_each(|x| num(*x));
    for x in [s.x_e, s.y_e, s.theta_e, s.f_e, s.tau_e] {
        num(x);
    }
    s.innovation.iter().for_each(|x| num(*x));
    for x in [s.nis, s.x_d, s.theta_d, s.f_d] {
        num(x);
    }
    s.error.iter().for_each(|x| num(*x));
    s.command.iter().for_each(|x| num(*x));
    for b in [
        s.in_contact,
        s.saturated,
        s.force_guard,
        s.adapting,
        s.initialised,
    ] {
        out.push_str(if b { ",1" } else { ",0" });
    }
    out.push(',');
    out.push_str(&quoted(&s.update));
    out.push(',');
    out.push_str(&quoted(&s.fault));
}

pub struct CsvOut {
    w: BufWriter<File>,
    line: String,
}

impl CsvOut {
    pub fn create(path: &Path) -> Result<CsvOut, ReplayError> {
        let f = File::create(path)
            .map_err(|e| ReplayError::Io(format!("creating {}: {e}", path.display())))?;
        let mut w = BufWriter::with_capacity(1 << 20, f);
        writeln!(w, "{}", csv_header()).map_err(|e| ReplayError::Io(e.to_string()))?;
        Ok(CsvOut {
            w,
            line: String::with_capacity(1024),
        })
    }

    pub fn write(&mut self, s: &ContactState) -> Result<(), ReplayError> {
        self.line.clear();
        push_row(&mut self.line, s);
        self.line.push('\n');
        self.w
            .write_all(self.line.as_bytes())
            .map_err(|e| ReplayError::Io(e.to_string()))
    }

    pub fn finish(mut self) -> Result<(), ReplayError> {
        self.w.flush().map_err(|e| ReplayError::Io(e.to_string()))
    }
}
