//! Benchmark instrumentation, compiled to nothing without its cargo feature:
//! the latency benchmark (`examples/load_gen/`) builds the node with them.
//! The per-sample execution time that `/diagnostics` reports is the node's
//! own ([`crate::sample_time`]), not instrumentation.
//!
//! - [`alloc_count`]: heap allocations per sample (feature `count-alloc`);
//! - [`sample_phases`]: a sample's time split into phases, and preemptions
//!   during the twist's write (feature `sample-phases`).

pub mod alloc_count;
pub mod sample_phases;
