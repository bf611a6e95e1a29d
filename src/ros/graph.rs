//! One node per name: at start the node looks at the ROS graph and refuses to
//! run when another node of the same fully qualified name is there (two
//! `compliant_pivot` serving one arm would interleave their twists).
//!
//! The graph is read from `ros_discovery_info` (`rmw_dds_common`'s
//! `ParticipantEntitiesInfo`): every ROS 2 participant (rclpy and rclcpp over
//! Fast DDS or Cyclone, ros2-client over RustDDS) publishes there, reliable
//! and transient local, the list of its nodes (namespace and name). A reader
//! of our own gets each live participant's latest list. Endpoint discovery
//! gives two earlier signs: a writer of the replies of `<our name>/get_parameters`
//! is a node of our name with parameter services (rclpy's and rclcpp's
//! default), seen before its participant's list arrives; and a writer on
//! [`claim_topic`] is another `compliant_pivot` of our name that is starting.
//!
//! The check runs before the node exists, so a refused node never appears in
//! the graph (and a node in the graph has its endpoints, as before). During
//! the check and until the node and its endpoints exist, the node claims its
//! name with a writer on [`claim_topic`] (a DDS topic outside ROS's `rt/`
//! names: invisible to ROS tools), so that of two started together (a launch
//! file that starts the node twice), neither of which has a node in the graph
//! yet, the one that sees the other's claim refuses, maybe both: never both
//! run. Our own participant is left out.
//!
//! Discovery takes time and absence cannot be observed, only waited for:
//! a start waits [`SETTLE`] (2 s), longer (up to [`SETTLE_MAX`], 4 s) while
//! a participant already discovered has not delivered its node list yet. A
//! duplicate ends the wait as soon as it is seen. Limits: it is a start-up
//! check (of two nodes the later one refuses; a running node does not watch
//! the graph), and a peer whose discovery takes longer than [`SETTLE`] (a
//! congested network) is not seen.

use log::{debug, warn};
use ros2_client::Gid;
use ros2_client::builtin_topics::ros_discovery;
use ros2_client::dds::rustdds::{self, GUID, QosPolicyBuilder, RTPSEntity, TopicKind, policy};
use serde::Deserialize;
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// How long a start waits for the graph when nothing is pending. Measured
/// on loopback (debug build, 2 cores): a RustDDS peer's node list arrives
/// 0.1-0.2 s after start; a Fast DDS peer (rclpy, rclcpp) is discovered after
/// 0.1 s and its `ros_discovery_info` writer after about 1.2 s (SEDP), its
/// parameter services at the same time. 2 s covers both with a margin for a
/// loaded machine, and is what every start costs: a constant, not a
/// parameter (set to zero it would silently disable the check).
pub const SETTLE: Duration = Duration::from_millis(2000);
/// The longest wait: past [`SETTLE`] the wait goes on, up to this, while a
/// participant whose `ros_discovery_info` writer is discovered has not
/// delivered its node list yet (for at most [`SILENT_AFTER`]).
pub const SETTLE_MAX: Duration = Duration::from_millis(4000);
/// A discovered `ros_discovery_info` writer whose list has not come after
/// this gets a new reader, and again after as long. A Fast DDS writer
/// greets a reader it matches with a heartbeat at once, but when RustDDS
/// discovers the writer after that greeting it ignores it, and the list
/// would wait for the writer's periodic heartbeat (3 s, measured: the list at
/// 3.1 s after start); a new reader is greeted again, when it knows the
/// writer (measured: the list 20-30 ms after the new reader).
const RESUBSCRIBE_AFTER: Duration = Duration::from_millis(300);
/// A writer whose list has not come this long after its discovery (three
/// readers) has none to send: a participant without nodes yet (ros2-client
/// publishes its list with its first node; another `compliant_pivot` that is
/// itself in [`Watch::settle`]). It no longer holds the wait up.
const SILENT_AFTER: Duration = Duration::from_millis(1000);
/// How often the reader and the discovery database are looked at.
const POLL: Duration = Duration::from_millis(10);

/// The fully qualified name of node `name` in `namespace` (`/` or `/a/b`;
/// a trailing `/` and a missing leading one are tolerated, as peers differ).
pub fn fqn(namespace: &str, name: &str) -> String {
    let ns = namespace.trim_matches('/');
    if ns.is_empty() {
        format!("/{name}")
    } else {
        format!("/{ns}/{name}")
    }
}

/// Whether `ours` (a fully qualified node name) is among the discovered
/// `(namespace, name)` pairs.
pub fn taken<'a>(ours: &str, nodes: impl IntoIterator<Item = (&'a str, &'a str)>) -> bool {
    nodes.into_iter().any(|(ns, name)| fqn(ns, name) == ours)
}

/// The DDS topic of the replies of node `ours`'s `get_parameters` service
/// (rmw's mangling: `rr` + service name + `Reply`). A writer there, seen in
/// endpoint discovery, means a node `ours` with parameter services (rclpy's
/// and rclcpp's default, ours) before its node list arrives.
pub fn parameter_reply_topic(ours: &str) -> String {
    format!("rr{ours}/get_parametersReply")
}

/// The DDS topic on which a starting `compliant_pivot` named `ours` claims
/// its name (a writer, no data). Not a ROS name (no `rt/` prefix), so ROS
/// tools do not list it.
pub fn claim_topic(ours: &str) -> String {
    format!("compliant_pivot/claim{ours}")
}

/// Whether the wait goes on after `elapsed`, `pending` telling whether some
/// discovered participant has not delivered its node list yet.
pub fn keep_waiting(elapsed: Duration, pending: bool) -> bool {
    elapsed < SETTLE || (pending && elapsed < SETTLE_MAX)
}

/// Whether a writer's node list, awaited for `awaited` since the writer's
/// discovery, still holds the wait up (see [`SILENT_AFTER`]).
pub fn still_pending(awaited: Duration) -> bool {
    awaited < SILENT_AFTER
}

/// Whether to replace the reader (`reader_age` old): some writer's list,
/// still pending, has been awaited for [`RESUBSCRIBE_AFTER`], and the reader
/// is at least as old.
pub fn resubscribe_due(awaited: impl IntoIterator<Item = Duration>, reader_age: Duration) -> bool {
    reader_age >= RESUBSCRIBE_AFTER
        && awaited
            .into_iter()
            .any(|a| a >= RESUBSCRIBE_AFTER && still_pending(a))
}

/// The refusal, for the log and the exit message.
pub fn refusal(ours: &str, how: &str) -> String {
    format!(
        "another node named {ours} is already running ({how}); refusing to start a second one, \
         which would command the same robot. Stop it, or give this one another name or \
         namespace (--ros-args -r __node:=NAME or -r __ns:=/NAMESPACE)"
    )
}

/// The wire form of `rmw_dds_common/msg/ParticipantEntitiesInfo` (CDR, fields
/// in order). Our own copy rather than ros2-client's: that one validates the
/// node names and would drop a participant's whole list over one it rejects.
#[derive(Deserialize)]
#[allow(dead_code)] // read for the layout
struct ParticipantInfo {
    gid: Gid,
    node_entities_info_seq: Vec<NodeInfo>,
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct NodeInfo {
    node_namespace: String,
    node_name: String,
    reader_gid_seq: Vec<Gid>,
    writer_gid_seq: Vec<Gid>,
}

/// What the wait found.
#[derive(Debug)]
pub struct Seen {
    /// Participants (other than ours) that delivered a node list.
    pub participants: usize,
    /// Nodes in those lists.
    pub nodes: usize,
    /// Time spent.
    pub waited: Duration,
}

/// A look at the ROS graph from the node's own participant: a
/// `ros_discovery_info` reader and the latest node list of every other
/// participant, and our claim on the name; opened before the node exists,
/// dropped once the node and its endpoints are in the graph.
pub struct Watch {
    dp: rustdds::DomainParticipant,
    ours: String,
    reply_topic: String,
    claim_topic: String,
    /// Our claim: its existence is the message (no data is written).
    _claim: rustdds::no_key::DataWriter<u8, rustdds::CDRSerializerAdapter<u8>>,
    topic: rustdds::Topic,
    qos: rustdds::QosPolicies,
    subscriber: rustdds::Subscriber,
    reader: NoKeyDataReader<ParticipantInfo>,
    /// The latest node list of each writer (one per participant).
    lists: HashMap<GUID, Vec<(String, String)>>,
    /// Since when each discovered writer's list has been awaited.
    pending_since: HashMap<GUID, Instant>,
    last_subscribed: Instant,
    t0: Instant,
}

type NoKeyDataReader<D> = rustdds::no_key::DataReader<D, rustdds::CDRDeserializerAdapter<D>>;

fn dds_err(e: impl std::fmt::Debug) -> String {
    format!("reading the ROS graph (ros_discovery_info): {e:?}")
}

impl Watch {
    /// Start watching for node `ours` (a fully qualified name) on `dp`.
    pub fn open(dp: rustdds::DomainParticipant, ours: &str) -> Result<Watch, String> {
        // The topic cache is shared by all writers: room for each one's sample.
        let depth = 64;
        let qos = QosPolicyBuilder::new()
            .durability(policy::Durability::TransientLocal)
            .reliability(policy::Reliability::Reliable {
                max_blocking_time: rustdds::Duration::ZERO,
            })
            .history(policy::History::KeepLast { depth })
            .build();
        let topic = dp
            .create_topic(
                ros_discovery::TOPIC_NAME.to_string(),
                ros_discovery::TYPE_NAME.to_string(),
                &qos,
                TopicKind::NoKey,
            )
            .map_err(dds_err)?;
        let subscriber = dp.create_subscriber(&qos).map_err(dds_err)?;
        let reader = subscriber
            .create_datareader_no_key_cdr::<ParticipantInfo>(&topic, Some(qos.clone()))
            .map_err(dds_err)?;
        let claim_qos = QosPolicyBuilder::new()
            .reliability(policy::Reliability::BestEffort)
            .build();
        let claim = dp
            .create_topic(
                claim_topic(ours),
                "compliant_pivot::Claim".to_string(),
                &claim_qos,
                TopicKind::NoKey,
            )
            .and_then(|t| {
                dp.create_publisher(&claim_qos)?
                    .create_datawriter_no_key_cdr::<u8>(&t, None)
            })
            .map_err(dds_err)?;
        let now = Instant::now();
        Ok(Watch {
            dp,
            ours: ours.to_string(),
            reply_topic: parameter_reply_topic(ours),
            claim_topic: claim_topic(ours),
            _claim: claim,
            topic,
            qos,
            subscriber,
            reader,
            lists: HashMap::new(),
            pending_since: HashMap::new(),
            last_subscribed: now,
            t0: now,
        })
    }

    /// Wait for the graph to settle ([`SETTLE`], up to [`SETTLE_MAX`] while
    /// a list is pending); `Err` with the message as soon as another node
    /// named ours is seen. Call it before the node exists.
    pub fn settle(&mut self) -> Result<Seen, String> {
        loop {
            let pending = self.look()?;
            let elapsed = self.t0.elapsed();
            if !keep_waiting(elapsed, pending > 0) {
                if pending > 0 {
                    warn!(
                        target: "compliant_pivot",
                        "graph: {pending} participant(s) did not send their node list within {SETTLE_MAX:?}; \
                         starting without knowing their nodes"
                    );
                }
                return Ok(Seen {
                    participants: self.lists.len(),
                    nodes: self.lists.values().map(Vec::len).sum(),
                    waited: elapsed,
                });
            }
            std::thread::sleep(POLL);
        }
    }

    /// Take what arrived, decide; the number of pending node lists.
    fn look(&mut self) -> Result<usize, String> {
        self.take_lists();
        let listed = self.lists.values().flatten();
        if taken(&self.ours, listed.map(|(ns, n)| (ns.as_str(), n.as_str()))) {
            return Err(refusal(&self.ours, "listed in the ROS graph"));
        }
        let writers = self.writers()?;
        self.pending(&writers)
    }

    /// The node lists that arrived, each participant's latest kept (ours
    /// left out).
    fn take_lists(&mut self) {
        let own = self.dp.guid().prefix;
        loop {
            match self.reader.take_next_sample() {
                Ok(Some(s)) => {
                    let writer = s.sample_info().writer_guid();
                    if writer.prefix == own {
                        continue;
                    }
                    let nodes: Vec<(String, String)> = s
                        .into_value()
                        .node_entities_info_seq
                        .into_iter()
                        .map(|n| (n.node_namespace, n.node_name))
                        .collect();
                    if self.lists.get(&writer) != Some(&nodes) {
                        debug!(
                            target: "compliant_pivot",
                            "graph: participant {:?} after {:?}: {nodes:?}",
                            writer.prefix,
                            self.t0.elapsed()
                        );
                        self.lists.insert(writer, nodes);
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    // An undecodable sample (a foreign layout): look again at the next poll.
                    debug!(target: "compliant_pivot", "graph: unreadable ros_discovery_info sample: {e:?}");
                    break;
                }
            }
        }
    }

    /// The other participants' writers and their topics; a refusal if one
    /// of them is this name's parameter services or its start-up claim.
    fn writers(&self) -> Result<Vec<(GUID, String)>, String> {
        let own = self.dp.guid().prefix;
        let writers: Vec<(GUID, String)> = self
            .dp
            .discovered_writers()
            .into_iter()
            .map(|w| {
                (
                    w.writer_proxy.remote_writer_guid,
                    w.publication_topic_data.topic_name,
                )
            })
            .filter(|(g, _)| g.prefix != own)
            .collect();
        if writers.iter().any(|(_, t)| *t == self.reply_topic) {
            return Err(refusal(
                &self.ours,
                "its parameter services are in the ROS graph",
            ));
        }
        if writers.iter().any(|(_, t)| *t == self.claim_topic) {
            return Err(refusal(
                &self.ours,
                "or starting: a compliant_pivot of this name is starting at the same moment",
            ));
        }
        Ok(writers)
    }

    /// The participants whose node list has not arrived: how many are still
    /// pending; a new reader when they have waited too long.
    fn pending(&mut self, writers: &[(GUID, String)]) -> Result<usize, String> {
        let now = Instant::now();
        let awaited: Vec<GUID> = writers
            .iter()
            .filter(|(g, t)| t == ros_discovery::TOPIC_NAME && !self.lists.contains_key(g))
            .map(|(g, _)| *g)
            .collect();
        self.pending_since.retain(|g, _| awaited.contains(g));
        for g in &awaited {
            self.pending_since.entry(*g).or_insert(now);
        }
        let awaited = || self.pending_since.values().map(|t| now - *t);
        let pending = awaited().filter(|a| still_pending(*a)).count();
        if resubscribe_due(awaited(), now - self.last_subscribed) {
            // A new reader, greeted again (RESUBSCRIBE_AFTER).
            debug!(
                target: "compliant_pivot",
                "graph: {pending} node list(s) pending after {:?}: a new reader",
                self.t0.elapsed()
            );
            self.reader = self
                .subscriber
                .create_datareader_no_key_cdr::<ParticipantInfo>(
                    &self.topic,
                    Some(self.qos.clone()),
                )
                .map_err(dds_err)?;
            self.last_subscribed = now;
        }
        Ok(pending)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fqn_root_and_nested() {
        assert_eq!(fqn("/", "compliant_pivot"), "/compliant_pivot");
        assert_eq!(fqn("", "compliant_pivot"), "/compliant_pivot");
        assert_eq!(fqn("/a/b", "n"), "/a/b/n");
        assert_eq!(fqn("/a/b/", "n"), "/a/b/n");
        assert_eq!(fqn("a", "n"), "/a/n");
    }

    #[test]
    fn same_name_same_namespace_is_taken() {
        let g = [("/", "talker"), ("/", "compliant_pivot")];
        assert!(taken("/compliant_pivot", g));
        assert!(taken(
            "/pr2/left/compliant_pivot",
            [("/pr2/left", "compliant_pivot")]
        ));
        assert!(taken(
            "/pr2/compliant_pivot",
            [("/pr2/", "compliant_pivot")]
        ));
    }

    #[test]
    fn other_namespace_or_name_is_free() {
        let g = [
            ("/other", "compliant_pivot"),
            ("/", "compliant_pivot_2"),
            ("/", "talker"),
        ];
        assert!(!taken("/compliant_pivot", g));
        // A node whose name is our namespace's last part is not us.
        assert!(!taken(
            "/pr2/compliant_pivot",
            [("/", "pr2"), ("/pr2/compliant_pivot", "x")]
        ));
        assert!(!taken(
            "/pr2/left/compliant_pivot",
            [("/pr2", "compliant_pivot")]
        ));
        assert!(!taken("/compliant_pivot", []));
    }

    #[test]
    fn parameter_reply_topics() {
        assert_eq!(
            parameter_reply_topic("/compliant_pivot"),
            "rr/compliant_pivot/get_parametersReply"
        );
        assert_eq!(
            parameter_reply_topic("/a/b/n"),
            "rr/a/b/n/get_parametersReply"
        );
        // A node in a namespace named after us has other topics.
        assert_ne!(
            parameter_reply_topic("/compliant_pivot/x"),
            parameter_reply_topic("/compliant_pivot")
        );
    }

    #[test]
    fn claim_topics_are_per_name_and_not_ros_topics() {
        assert_eq!(
            claim_topic("/compliant_pivot"),
            "compliant_pivot/claim/compliant_pivot"
        );
        assert_ne!(
            claim_topic("/compliant_pivot"),
            claim_topic("/other/compliant_pivot")
        );
        assert!(!claim_topic("/a/b").starts_with("rt/"));
    }

    #[test]
    fn refusal_names_the_node() {
        let m = refusal("/pr2/compliant_pivot", "listed in the ROS graph");
        assert!(
            m.contains("/pr2/compliant_pivot") && m.contains("already running"),
            "{m}"
        );
    }

    #[test]
    fn a_pending_list_gets_a_new_reader_now_and_then() {
        let ms = Duration::from_millis;
        // Nothing pending: never.
        assert!(!resubscribe_due([], ms(5000)));
        // Awaited for less than RESUBSCRIBE_AFTER: not yet.
        assert!(!resubscribe_due([ms(250)], ms(350)));
        // Long enough, the reader old enough: yes.
        assert!(resubscribe_due([ms(250), ms(300)], ms(400)));
        // A reader made just now: wait for it.
        assert!(!resubscribe_due([ms(400)], ms(100)));
        assert!(resubscribe_due([ms(700)], ms(300)));
        // A silent writer (no list to send): no more readers, no more waiting.
        assert!(!resubscribe_due([SILENT_AFTER], ms(1000)));
        assert!(still_pending(ms(999)) && !still_pending(SILENT_AFTER));
        assert!(RESUBSCRIBE_AFTER * 3 <= SILENT_AFTER);
    }

    #[test]
    fn wait_is_bounded() {
        assert!(keep_waiting(Duration::ZERO, false));
        assert!(keep_waiting(SETTLE - Duration::from_millis(1), false));
        assert!(!keep_waiting(SETTLE, false));
        assert!(keep_waiting(SETTLE, true));
        assert!(!keep_waiting(SETTLE_MAX, true));
        assert!(SETTLE <= SETTLE_MAX && SETTLE_MAX <= Duration::from_secs(5));
    }
}
