//! The receiver thread: every twist with its receive time, first twist and echo, the diagnostics.

use crate::clock::{is_marked, now_ns};
use crate::diagnostics::{DiagSnap, diag_snap};
use compliant_pivot::ros::msg::*;
use ros2_client::Subscription;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::time::Duration;

/// First twist and first echo [ns, wall clock] per arm, 0 until seen.
pub(crate) struct Firsts {
    pub(crate) any: Vec<AtomicI64>,
    pub(crate) echo: Vec<AtomicI64>,
}

/// What the receiver recorded.
pub(crate) struct Received {
    /// (stamp, receive time) of every twist, per arm.
    pub(crate) twists: Vec<Vec<(i64, i64)>>,
    /// The node's counters, per arm.
    pub(crate) diag: Vec<Vec<DiagSnap>>,
}

/// The receiver: every twist per arm, and the nodes' diagnostics.
pub(crate) fn receiver(
    mut subs: Vec<Subscription<TwistStamped>>,
    mut diag: Option<Subscription<DiagnosticArray>>,
    wrenches: Vec<String>,
    firsts: Arc<Firsts>,
    stop: Arc<AtomicBool>,
) -> Received {
    let mut poll = Poll::new().expect("poll");
    for (i, s) in subs.iter_mut().enumerate() {
        poll.registry()
            .register(s, Token(i), Interest::READABLE)
            .expect("register");
    }
    if let Some(d) = diag.as_mut() {
        poll.registry()
            .register(d, Token(1000), Interest::READABLE)
            .expect("register");
    }
    let mut snaps: Vec<Vec<DiagSnap>> = subs.iter().map(|_| Vec::new()).collect();
    let mut got: Vec<Vec<(i64, i64)>> = subs.iter().map(|_| Vec::with_capacity(1 << 16)).collect();
    let mut events = Events::with_capacity(8);
    while !stop.load(Ordering::Relaxed) {
        let _ = poll.poll(&mut events, Some(Duration::from_millis(5)));
        for (i, s) in subs.iter().enumerate() {
            while let Ok(Some((m, _))) = s.take() {
                let t = now_ns();
                let stamp = m.header.stamp.nanos();
                got[i].push((stamp, t));
                let _ = firsts.any[i].compare_exchange(0, t, Ordering::Relaxed, Ordering::Relaxed);
                if is_marked(stamp) {
                    let _ =
                        firsts.echo[i].compare_exchange(0, t, Ordering::Relaxed, Ordering::Relaxed);
                }
            }
        }
        if let Some(d) = &diag {
            while let Ok(Some((m, _))) = d.take() {
                if let Some((arm, snap)) = diag_snap(&m, &wrenches) {
                    snaps[arm].push(snap);
                }
            }
        }
    }
    Received {
        twists: got,
        diag: snaps,
    }
}
