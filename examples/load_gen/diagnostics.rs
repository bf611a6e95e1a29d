//! The node's `/diagnostics` counters, and where a window's lost samples went by them.

use compliant_pivot::ros::msg::*;
use compliant_pivot::sample_time::Summary;
use std::collections::HashSet;

/// The node's counters from one `/diagnostics` message.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DiagSnap {
    /// Its stamp [ns, wall clock]: the counters hold everything until then.
    pub(crate) stamp: i64,
    /// Wrench samples the node took.
    received: u64,
    twists: u64,
    dropped_writes: u64,
    /// The node's own time per sample over the interval this message closes.
    pub(crate) own: Summary,
}

/// The counters of the node whose wrench topic is `wrenches[i]`, if `a` is a node's diagnostics.
pub(crate) fn diag_snap(a: &DiagnosticArray, wrenches: &[String]) -> Option<(usize, DiagSnap)> {
    let kv = |key: &str| {
        a.status
            .iter()
            .flat_map(|s| s.values.iter())
            .find(|v| v.key == key)
            .map(|v| v.value.as_str())
    };
    let arm = wrenches
        .iter()
        .position(|w| Some(w.as_str()) == kv("wrench topic"))?;
    let n = |key| kv(key).and_then(|v| v.parse::<u64>().ok());
    let us = |key| kv(key).and_then(|v| v.parse::<f64>().ok());
    Some((
        arm,
        DiagSnap {
            stamp: a.header.stamp.nanos(),
            received: n("wrench samples")?,
            twists: n("twists published")?,
            dropped_writes: n("writes dropped")?,
            own: Summary {
                count: n("samples timed").unwrap_or(0) as u32,
                p50_us: us("sample time p50 [us]"),
                p99_us: us("sample time p99 [us]"),
                max_us: us("sample time max [us]"),
            },
        },
    ))
}

/// Where the samples of the window went, from the node's counters between
/// the first and the last diagnostics inside it.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Split {
    /// Sent and not taken by the node (lost on the way in: UDP, or the
    /// reader's keep-last history overwritten before the node took them).
    pub(crate) lost_in: i64,
    /// Twist writes the node's writer refused (its reliable window full).
    pub(crate) dropped_writes: i64,
    /// Published by the node and not received by the generator.
    pub(crate) lost_out: i64,
    /// The interval [s].
    pub(crate) seconds: f64,
}

pub(crate) fn split(
    sent: &[i64],
    got: &[(i64, i64)],
    snaps: &[DiagSnap],
    t0: i64,
    t1: i64,
) -> Option<Split> {
    let inside: Vec<&DiagSnap> = snaps
        .iter()
        .filter(|d| (t0..=t1).contains(&d.stamp))
        .collect();
    let (a, b) = (inside.first()?, inside.last()?);
    if b.stamp <= a.stamp {
        return None;
    }
    let range = a.stamp + 1..b.stamp + 1;
    let sent_ab = sent.iter().filter(|s| range.contains(s)).count() as i64;
    let sent_set: HashSet<i64> = sent.iter().copied().filter(|s| range.contains(s)).collect();
    let echoed: HashSet<i64> = got
        .iter()
        .map(|(s, _)| *s)
        .filter(|s| sent_set.contains(s))
        .collect();
    let received = (b.received - a.received) as i64;
    let twists = (b.twists - a.twists) as i64;
    Some(Split {
        lost_in: sent_ab - received,
        dropped_writes: (b.dropped_writes - a.dropped_writes) as i64,
        lost_out: twists - echoed.len() as i64,
        seconds: (b.stamp - a.stamp) as f64 / 1e9,
    })
}
