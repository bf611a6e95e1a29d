//! The wall clock and the send stamps that mark a wrench (told from the node's own twists).

/// Wall-clock time [ns] (the stamps: the node checks them against its own clock).
pub(crate) fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// A send stamp: whole microseconds plus 1 ns, so a twist that echoes a
/// wrench is told from the node's own (heartbeat) twists while running; the
/// analysis matches stamps exactly.
pub(crate) fn marked(ns: i64) -> i64 {
    ns / 1000 * 1000 + 1
}

pub(crate) fn is_marked(ns: i64) -> bool {
    ns.rem_euclid(1000) == 1
}
