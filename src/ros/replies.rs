//! Service replies that wait until the client can hear them.
//!
//! A ROS 2 client is two DDS endpoints: a request writer and a reply reader.
//! A server can receive a request before it has matched the client's reply
//! reader (they are announced separately); a reply written then is lost
//! (volatile), and the client waits forever. rmw_fastrtps guards its servers
//! against this; ros2-client 0.12 does not, and a fresh client (every
//! `ros2 param set` is one) often hits it on a busy machine. So a reply is
//! held until one of our writers has matched a reader on the reply topic in
//! the requester's participant (RustDDS's `RemoteReaderMatched` event; being
//! discovered is not enough, matching comes a moment later), for at most
//! [`MAX_HOLD`].

use log::{debug, warn};
use ros2_client::RmwRequestId;
use ros2_client::dds::rustdds::{
    DomainParticipant, DomainParticipantStatusEvent, DomainParticipantStatusListener, GUID,
    StatusEvented,
};
use std::collections::HashSet;
use std::time::{Duration, Instant};

/// Longest a reply is held back; then it is sent anyway.
pub const MAX_HOLD: Duration = Duration::from_secs(2);

/// Knows which remote readers our writers have matched.
pub struct Gate {
    participant: DomainParticipant,
    events: DomainParticipantStatusListener,
    /// Remote readers matched by one of our writers.
    matched: HashSet<GUID>,
}

impl Gate {
    /// Owns the participant's status events (nothing else reads them: the
    /// node runs no ros2-client Spinner).
    pub fn new(participant: DomainParticipant) -> Gate {
        Gate {
            events: participant.status_listener(),
            participant,
            matched: HashSet::new(),
        }
    }

    /// Take the participant's status events; cheap when there are none.
    pub fn update(&mut self) {
        while let Some(ev) = self.events.try_recv_status() {
            match ev {
                DomainParticipantStatusEvent::RemoteReaderMatched { remote_reader, .. } => {
                    self.matched.insert(remote_reader);
                }
                DomainParticipantStatusEvent::ReaderLost { guid, .. } => {
                    self.matched.remove(&guid);
                }
                DomainParticipantStatusEvent::ParticipantLost { id, .. } => {
                    self.matched.retain(|g| g.prefix != id);
                }
                _ => {}
            }
        }
    }

    /// Has one of our writers matched a reader on `reply_topic` (DDS name) in
    /// the requester's participant?
    pub fn ready(&self, reply_topic: &str, id: &RmwRequestId) -> bool {
        let prefix = GUID::from(id.writer_gid).prefix;
        if !self.matched.iter().any(|g| g.prefix == prefix) {
            return false;
        }
        self.participant.discovered_readers().iter().any(|r| {
            let guid = r.reader_proxy.remote_reader_guid;
            guid.prefix == prefix
                && r.subscription_topic_data.topic_name() == reply_topic
                && self.matched.contains(&guid)
        })
    }
}

/// The DDS topic of the replies of the service `full_name` (`/ns/node/srv`).
pub fn reply_topic(full_name: &str) -> String {
    format!("rr{full_name}Reply")
}

/// Replies of one service waiting for their clients.
pub struct Pending<R> {
    topic: String,
    items: Vec<(RmwRequestId, R, Instant)>,
}

impl<R> Pending<R> {
    pub fn new(service_full_name: &str) -> Pending<R> {
        Pending {
            topic: reply_topic(service_full_name),
            items: Vec::new(),
        }
    }

    /// Send `r` now if the client can hear it, otherwise keep it for [`Pending::flush`].
    pub fn reply(
        &mut self,
        gate: &Gate,
        id: RmwRequestId,
        r: R,
        send: impl FnOnce(RmwRequestId, R),
    ) {
        if self.items.is_empty() && gate.ready(&self.topic, &id) {
            send(id, r);
        } else {
            self.items.push((id, r, Instant::now()));
        }
    }

    /// Send what can be sent (in order of arrival), and what waited too long.
    /// Each held reply's release is logged: at DEBUG when its client's reader
    /// matched (with the wait), as a WARN ("sent unmatched") after [`MAX_HOLD`].
    pub fn flush(&mut self, gate: &Gate, now: Instant, mut send: impl FnMut(RmwRequestId, R)) {
        if self.items.is_empty() {
            return;
        }
        let items = std::mem::take(&mut self.items);
        for (id, r, since) in items {
            let waited = now.saturating_duration_since(since);
            if gate.ready(&self.topic, &id) {
                debug!(target: "compliant_pivot", "reply on {} held {:.1} ms, until its client's reader matched", self.topic, waited.as_secs_f64() * 1e3);
                send(id, r);
            } else if waited > MAX_HOLD {
                warn!(target: "compliant_pivot", "reply on {} sent unmatched after {} s: its client's reply reader was not matched, it may not hear it", self.topic, MAX_HOLD.as_secs());
                send(id, r);
            } else {
                self.items.push((id, r, since));
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}
