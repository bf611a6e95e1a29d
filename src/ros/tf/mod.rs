//! A minimal TF buffer after tf2's `BufferCore` (ros2/geometry2,
//! `tf2/src/buffer_core.cpp`, `tf2/src/cache.cpp`): a short history of every
//! dynamic transform from `/tf`, the one sample of every `/tf_static`
//! transform, and chain lookups between two frames through their common
//! ancestor at a stamp or at the latest common time.
//!
//! Semantics, as tf2's `TimeCache`: the samples of a link are kept sorted by
//! stamp; a lookup at a stamp inside a link's history interpolates between
//! the two samples around it (translation linearly, rotation by slerp,
//! `TimeCache::interpolate`), is exact at a sample, and a static link has
//! no time (`StaticCache`). Lookups at [`At::Latest`] use the latest time
//! common to the chain's dynamic links (tf2's lookup at time zero,
//! `getLatestCommonTime`). Where tf2 refuses any extrapolation
//! (`TimeCache::findClosest`), this buffer holds the nearest sample for a
//! stamp up to `tolerance` beyond the history (and refuses beyond): a
//! 1 kHz wrench is mostly a little newer than the newest pose, and the node
//! does not block its per-sample path waiting for it (an rclcpp user's
//! lookup timeout). The history of a link is the samples within
//! `cache_time` of its newest (tf2's `pruneList`, applied at lookup: the
//! cache time is a run-time parameter) and at most [`HISTORY_LEN`]
//! (preallocated: inserting allocates nothing once a link exists). Ages
//! for the staleness watchdog are measured from arrival: a chain is as old
//! as its oldest non-static link's last message.
//!
//! Also unlike tf2: a second sample of a stamp replaces the first (tf2 keeps
//! both unless equal); a new parent of a frame starts its history anew (tf2
//! keeps the parent per sample and does not interpolate across a change);
//! a sample older than every sample of a full history is dropped, and one
//! more than 1 s older than the newest clears the history (a jump back in
//! time, which tf2_ros's listener answers by clearing its buffer).
//!
//! One concern a file: `history.rs` is one transform's samples in time
//! (tf2's `TimeCache`), `buffer.rs` the tree of frames and the chain lookups
//! (its `BufferCore`).

mod buffer;
mod history;

pub use buffer::{At, Lookup, LookupError, TfBuffer};
pub use history::{HISTORY_LEN, History, Miss, Window};

#[cfg(test)]
mod tests;
