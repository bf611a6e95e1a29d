//! Heap allocations per wrench sample, for the latency benchmark
//! (`examples/load_gen/ --count-alloc`).
//!
//! [`Counting`] is a global allocator that counts every allocation (and
//! reallocation) process-wide and per thread, then forwards to the system
//! allocator. The node binary installs it only when built with the cargo
//! feature `count-alloc`; without it the counters stay zero and [`ENABLED`]
//! is false, so the event loop compiles its probes out.
//!
//! The event loop counts, on its own thread, what its per-sample path
//! allocates: everything between taking a wrench and publishing its twist
//! (the DDS take and deserialisation, the poses taken before the sample, the
//! cycle, the messages built, the DDS writes), and separately what the DDS
//! writes (ros2-client's publish: serialisation and RustDDS's send path)
//! allocate. With the feature it logs the cumulative figures at every
//! diagnostics period and a summary at exit (target
//! `compliant_pivot::alloc`, level info).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// Built with the `count-alloc` feature (the allocator is installed).
pub const ENABLED: bool = cfg!(feature = "count-alloc");

static PROCESS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static THREAD: Cell<u64> = const { Cell::new(0) };
}

/// The counting global allocator (installed by `src/bin/compliant_pivot.rs`
/// under the `count-alloc` feature).
pub struct Counting;

fn count() {
    PROCESS.fetch_add(1, Ordering::Relaxed);
    // try_with: a thread being torn down may still free and allocate.
    let _ = THREAD.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded unchanged to the system allocator; the
// counters neither allocate nor touch the memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations so far by every thread.
pub fn process() -> u64 {
    PROCESS.load(Ordering::Relaxed)
}

/// Allocations so far by the calling thread.
pub fn thread() -> u64 {
    THREAD.try_with(Cell::get).unwrap_or(0)
}

static DDS_WRITE: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// In the per-sample path (between [`Probe::start`] and [`PathCounts::end`]).
    static IN_PATH: Cell<bool> = const { Cell::new(false) };
}

/// `f` run as a DDS write: within the per-sample path, its allocations on
/// this thread are counted as `dds_write` too.
pub fn write<T>(f: impl FnOnce() -> T) -> T {
    if !ENABLED || !IN_PATH.with(Cell::get) {
        return f();
    }
    let before = thread();
    let r = f();
    DDS_WRITE.fetch_add(thread() - before, Ordering::Relaxed);
    r
}

/// The start of a stretch of the per-sample path (`None` without the feature).
pub struct Probe(Option<u64>);

impl Probe {
    pub fn start() -> Probe {
        if !ENABLED {
            return Probe(None);
        }
        IN_PATH.with(|c| c.set(true));
        Probe(Some(thread()))
    }
}

/// The event loop's cumulative counts.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct PathCounts {
    /// Wrench samples taken.
    pub wrenches: u64,
    /// Allocations of the per-sample path (the loop's thread), DDS writes included.
    pub path: u64,
}

impl PathCounts {
    /// The end of the stretch `p`, over which `wrenches` samples were taken.
    pub fn end(&mut self, p: Probe, wrenches: u64) {
        if let Probe(Some(before)) = p {
            IN_PATH.with(|c| c.set(false));
            self.path += thread() - before;
            self.wrenches += wrenches;
        }
    }

    /// The log line: cumulative counts, the DDS writes' share and the process-wide total.
    pub fn line(&self) -> String {
        format!(
            "count-alloc: wrenches {} path {} dds_write {} process {}",
            self.wrenches,
            self.path,
            DDS_WRITE.load(Ordering::Relaxed),
            process()
        )
    }

    /// The exit summary: allocations per sample since start.
    pub fn summary(&self) -> String {
        let per = |n: u64| n as f64 / self.wrenches.max(1) as f64;
        format!(
            "count-alloc at exit: {} wrench samples; per sample {:.2} allocations in the per-sample path \
             (of which {:.2} in DDS writes), {:.2} process-wide (all threads, timers and diagnostics included)",
            self.wrenches,
            per(self.path),
            per(DDS_WRITE.load(Ordering::Relaxed)),
            per(process())
        )
    }
}

/// Parse [`PathCounts::line`]: `(wrenches, path, dds_write, process)`.
pub fn parse_line(line: &str) -> Option<[u64; 4]> {
    let rest = &line[line.find("count-alloc: ")? + "count-alloc: ".len()..];
    let mut it = rest.split_whitespace();
    let mut out = [0u64; 4];
    for (slot, key) in out
        .iter_mut()
        .zip(["wrenches", "path", "dds_write", "process"])
    {
        if it.next()? != key {
            return None;
        }
        *slot = it.next()?.parse().ok()?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_line_parses_back() {
        let c = PathCounts {
            wrenches: 12,
            path: 34,
        };
        let line = format!("[INFO compliant_pivot::alloc] {}", c.line());
        let [w, p, _, _] = parse_line(&line).unwrap();
        assert_eq!((w, p), (12, 34));
        assert!(parse_line("count-alloc: wrenches x").is_none());
    }
}
