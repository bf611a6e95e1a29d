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
}

fn werr(e: mcap::McapError) -> ReplayError {
    ReplayError::Mcap(format!("writing the output: {e}"))
}

impl McapOut {
    pub fn create(path: &Path) -> Result<McapOut, ReplayError> {
        let f = File::create(path)
            .map_err(|e| ReplayError::Io(format!("creating {}: {e}", path.display())))?;
        let w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!(
                "compliant_pivot_replay ",
                env!("CARGO_PKG_VERSION")
            ))
            .create(BufWriter::with_capacity(1 << 20, f))
            .map_err(werr)?;
        Ok(McapOut { w, seq: 0 })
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
        let data = encode(msg)?;
        self.seq = self.seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time,
            publish_time: log_time,
        };
        self.w.write_to_known_channel(&header, &data).map_err(werr)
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

fn quoted(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One CSV row; floats in Rust's shortest round-trip form (parsing gives the same bits).
pub fn csv_row(s: &ContactState) -> String {
    let mut f: Vec<String> = vec![
        format!("{}.{:09}", s.header.stamp.sec, s.header.stamp.nanosec),
        s.header.stamp.sec.to_string(),
        s.header.stamp.nanosec.to_string(),
        s.mode.to_string(),
    ];
    let mut num = |x: f64| f.push(format!("{x:?}"));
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
        f.push((b as u8).to_string());
    }
    f.push(quoted(&s.update));
    f.push(quoted(&s.fault));
    f.join(",")
}

pub struct CsvOut {
    w: BufWriter<File>,
}

impl CsvOut {
    pub fn create(path: &Path) -> Result<CsvOut, ReplayError> {
        let f = File::create(path)
            .map_err(|e| ReplayError::Io(format!("creating {}: {e}", path.display())))?;
        let mut w = BufWriter::with_capacity(1 << 20, f);
        writeln!(w, "{}", csv_header()).map_err(|e| ReplayError::Io(e.to_string()))?;
        Ok(CsvOut { w })
    }

    pub fn write(&mut self, s: &ContactState) -> Result<(), ReplayError> {
        writeln!(self.w, "{}", csv_row(s)).map_err(|e| ReplayError::Io(e.to_string()))
    }

    pub fn finish(mut self) -> Result<(), ReplayError> {
        self.w.flush().map_err(|e| ReplayError::Io(e.to_string()))
    }
}
