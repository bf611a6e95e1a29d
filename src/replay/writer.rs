//! The replay's outputs: an MCAP file in rosbag2's layout (profile `ros2`,
//! schemas `ros2msg` named `pkg/msg/Type`, messages `cdr` with the 4-byte
//! encapsulation header, channels named as the node's resolved topics) and a
//! CSV of every ContactState.

use super::ReplayError;
use super::schemas;
use crate::msg::ContactState;
use byteorder::LittleEndian;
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

    /// A channel `topic` of ROS type `ty` (`pkg/Type`); its id.
    pub fn channel(&mut self, topic: &str, ty: &str) -> Result<u16, ReplayError> {
        let schema = self
            .w
            .add_schema(
                &schemas::schema_name(ty),
                "ros2msg",
                schemas::ros2msg(ty).as_bytes(),
            )
            .map_err(werr)?;
        self.w
            .add_channel(schema, topic, "cdr", &BTreeMap::new())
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
