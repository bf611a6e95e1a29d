//! A streaming MCAP reader: records in file order from any `Read`, through
//! the `mcap` crate's sans-io [`LinearReader`] (one chunk decompressed at a
//! time), so memory stays flat in the file's length. Schemas and channels are
//! kept as they come; each message is handed out once with its channel id.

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
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, Channel>,
    offset: u64,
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
            schemas: HashMap::new(),
            channels: HashMap::new(),
            offset: 0,
        }
    }

    pub fn channel(&self, id: u16) -> Option<&Channel> {
        self.channels.get(&id)
    }

    /// Every channel seen so far.
    pub fn channels(&self) -> impl Iterator<Item = &Channel> {
        self.channels.values()
    }

    /// The next channel or message; `None` at the clean end of the file.
    pub fn next_event(&mut self) -> Result<Option<Event>, ReplayError> {
        loop {
            let ev = match self.lr.next_event() {
                None => return Ok(None),
                Some(ev) => ev.map_err(|e| mcap_error(e, self.offset))?,
            };
            let (opcode, data) = match ev {
                LinearReadEvent::ReadRequest(need) => {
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
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            let offset = self.offset;
            match mcap::parse_record(opcode, data).map_err(|e| mcap_error(e, offset))? {
                Record::Schema { header, .. } => {
                    self.schemas
                        .insert(header.id, (header.name, header.encoding));
                }
                Record::Channel(c) => {
                    if self.channels.contains_key(&c.id) {
                        continue;
                    }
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
                    let ch = Channel {
                        id: c.id,
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        schema_name,
                        schema_encoding,
                    };
                    self.channels.insert(ch.id, ch.clone());
                    return Ok(Some(Event::Channel(ch)));
                }
                Record::Message { header, data } => {
                    if !self.channels.contains_key(&header.channel_id) {
                        return Err(ReplayError::Mcap(format!(
                            "message {} refers to channel {} before it is defined",
                            header.sequence, header.channel_id
                        )));
                    }
                    return Ok(Some(Event::Message(Message {
                        channel_id: header.channel_id,
                        log_time: header.log_time,
                        data: data.into_owned(),
                    })));
                }
                _ => {}
            }
        }
    }
}
