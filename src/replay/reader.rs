//! A streaming MCAP reader: records in file order from any `Read`, through
//! the `mcap` crate's sans-io [`LinearReader`] (one chunk decompressed at a
//! time), so memory stays flat in the file's length. Schemas and channels are
//! kept as they come; each message is handed out once with its channel id.
//! A channel's rosbag2 `offered_qos_profiles` metadata is kept as text and
//! read by [`offered_qos`] (never an error: a file without it, or with one
//! this reader does not understand, replays the same).

use super::ReplayError;
use mcap::McapError;
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};
use std::collections::HashMap;
use std::io::Read;

/// A channel of the file, with its schema's name and encoding (empty when it has none).
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    /// The channel's `offered_qos_profiles` metadata (rosbag2's YAML), empty when absent.
    pub offered_qos_profiles: String,
}

/// What one recorded publisher offered: the policies of rosbag2's
/// `offered_qos_profiles` that matter to a subscriber, as rmw's short names.
#[derive(Debug, Clone, PartialEq)]
pub struct OfferedQos {
    pub history: String,
    pub depth: u64,
    pub reliability: String,
    pub durability: String,
}

/// A policy written as rmw's string (rosbag2 metadata version 9, Jazzy and
/// later) or as its enum value (version 8 and before: `names[value]`).
fn policy(v: &serde_yaml::Value, names: &[&str]) -> Option<String> {
    match v {
        serde_yaml::Value::String(s) => Some(s.clone()),
        serde_yaml::Value::Number(n) => {
            let i = n.as_u64()? as usize;
            Some(names.get(i).copied().unwrap_or("unknown").to_string())
        }
        _ => None,
    }
}

/// The profiles of an `offered_qos_profiles` value (see
/// [`super::writer::offered_qos_profiles`] for the format); `Err` when it is not
/// a YAML sequence of profiles with history, depth, reliability and durability.
pub fn offered_qos(yaml: &str) -> Result<Vec<OfferedQos>, String> {
    let v: serde_yaml::Value = serde_yaml::from_str(yaml).map_err(|e| e.to_string())?;
    let seq = v.as_sequence().ok_or("not a YAML sequence")?;
    seq.iter()
        .map(|p| {
            let field = |k: &str| p.get(k).ok_or(format!("a profile without {k}"));
            let bad = |k: &str| format!("{k}: not a policy");
            Ok(OfferedQos {
                history: policy(
                    field("history")?,
                    &["system_default", "keep_last", "keep_all"],
                )
                .ok_or_else(|| bad("history"))?,
                depth: field("depth")?.as_u64().ok_or_else(|| bad("depth"))?,
                reliability: policy(
                    field("reliability")?,
                    &[
                        "system_default",
                        "reliable",
                        "best_effort",
                        "unknown",
                        "best_available",
                    ],
                )
                .ok_or_else(|| bad("reliability"))?,
                durability: policy(
                    field("durability")?,
                    &[
                        "system_default",
                        "transient_local",
                        "volatile",
                        "unknown",
                        "best_available",
                    ],
                )
                .ok_or_else(|| bad("durability"))?,
            })
        })
        .collect()
}

/// One line about a channel's recorded QoS: `best_effort volatile` per
/// publisher (joined by ` + `), `none recorded`, or why it could not be read.
pub fn describe_qos(yaml: &str) -> String {
    if yaml.trim().is_empty() {
        return "none recorded".into();
    }
    match offered_qos(yaml) {
        Ok(p) if p.is_empty() => "no publisher recorded".into(),
        Ok(p) => p
            .iter()
            .map(|q| format!("{} {}", q.reliability, q.durability))
            .collect::<Vec<_>>()
            .join(" + "),
        Err(e) => format!("unreadable offered_qos_profiles ({e})"),
    }
}

/// One message record: its channel, log time [ns] and payload (CDR for rosbag2).
#[derive(Debug, Clone)]
pub struct Message {
    pub channel_id: u16,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// What the file yields, in file order.
#[derive(Debug)]
pub enum Event {
    /// A channel seen for the first time (before its first message).
    Channel(Channel),
    Message(Message),
}

pub struct Reader<R: Read> {
    src: R,
    lr: LinearReader,
    known: Known,
    offset: u64,
}

/// The schemas (name, encoding) and channels seen so far, by id: apart from
/// the [`LinearReader`] whose buffer a record borrows.
#[derive(Default)]
struct Known {
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, Channel>,
}

fn mcap_error(e: McapError, offset: u64) -> ReplayError {
    match e {
        McapError::UnexpectedEof | McapError::UnexpectedEoc => ReplayError::Truncated {
            offset,
            detail: e.to_string(),
        },
        McapError::BadMagic => ReplayError::NotMcap,
        e => ReplayError::Mcap(e.to_string()),
    }
}

impl<R: Read> Reader<R> {
    pub fn new(src: R) -> Reader<R> {
        Reader {
            src,
            lr: LinearReader::new(),
            known: Known::default(),
            offset: 0,
        }
    }

    pub fn channel(&self, id: u16) -> Option<&Channel> {
        self.known.channels.get(&id)
    }

    /// Every channel seen so far.
    pub fn channels(&self) -> impl Iterator<Item = &Channel> {
        self.known.channels.values()
    }

    /// The next channel or message; `None` at the clean end of the file.
    /// The [`LinearReader`]'s loop: read what it asks for, hand each record
    /// to `Known::record` until one is an event.
    pub fn next_event(&mut self) -> Result<Option<Event>, ReplayError> {
        loop {
            let ev = match self.lr.next_event() {
                None => return Ok(None),
                Some(ev) => ev.map_err(|e| mcap_error(e, self.offset))?,
            };
            match ev {
                LinearReadEvent::ReadRequest(need) => self.read(need)?,
                LinearReadEvent::Record { opcode, data } => {
                    let offset = self.offset;
                    let record =
                        mcap::parse_record(opcode, data).map_err(|e| mcap_error(e, offset))?;
                    if let Some(event) = self.known.record(record)? {
                        return Ok(Some(event));
                    }
                }
            }
        }
    }

    /// Up to `need` bytes of the source into the [`LinearReader`]'s buffer
    /// (a read interrupted by a signal is retried; 0 bytes is the end).
    fn read(&mut self, need: usize) -> Result<(), ReplayError> {
        let buf = self.lr.insert(need);
        let n = loop {
            match self.src.read(buf) {
                Ok(n) => break n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(ReplayError::Io(e.to_string())),
            }
        };
        self.offset += n as u64;
        self.lr.notify_read(n);
        Ok(())
    }
}

impl Known {
    /// One record in file order: a schema is kept, a new channel kept and
    /// handed out, a message handed out; a channel seen before and every
    /// other record are passed over (`None`). A channel before its schema,
    /// or a message before its channel, is an error.
    fn record(&mut self, record: Record<'_>) -> Result<Option<Event>, ReplayError> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
                Ok(None)
            }
            Record::Channel(c) if self.channels.contains_key(&c.id) => Ok(None),
            Record::Channel(c) => {
                let ch = self.channel(c)?;
                self.channels.insert(ch.id, ch.clone());
                Ok(Some(Event::Channel(ch)))
            }
            Record::Message { header, data } => {
                if !self.channels.contains_key(&header.channel_id) {
                    return Err(ReplayError::Mcap(format!(
                        "message {} refers to channel {} before it is defined",
                        header.sequence, header.channel_id
                    )));
                }
                Ok(Some(Event::Message(Message {
                    channel_id: header.channel_id,
                    log_time: header.log_time,
                    data: data.into_owned(),
                })))
            }
            _ => Ok(None),
        }
    }

    /// A new channel record with its schema's name and encoding (empty for
    /// schema id 0, MCAP's "no schema") and its `offered_qos_profiles`.
    fn channel(&self, c: mcap::records::Channel) -> Result<Channel, ReplayError> {
        let (schema_name, schema_encoding) = if c.schema_id == 0 {
            Default::default()
        } else {
            self.schemas.get(&c.schema_id).cloned().ok_or_else(|| {
                ReplayError::Mcap(format!(
                    "channel {} ({}) refers to schema {} before it is defined",
                    c.id, c.topic, c.schema_id
                ))
            })?
        };
        Ok(Channel {
            id: c.id,
            topic: c.topic,
            message_encoding: c.message_encoding,
            schema_name,
            schema_encoding,
            offered_qos_profiles: c
                .metadata
                .get("offered_qos_profiles")
                .cloned()
                .unwrap_or_default(),
        })
    }
}
