//! One transform's samples in time: tf2's `TimeCache` (`tf2/src/cache.cpp`)
//! and `StaticCache`, with the differences the [module](super) lists.

use nalgebra::{Isometry3, Translation3};
use std::collections::VecDeque;

/// Samples kept per dynamic transform at most (1 s at 1 kHz); the time bound
/// is `frames.tf_cache_time`.
pub const HISTORY_LEN: usize = 1024;

/// A sample older than a history's newest by more than this [ns] is a jump
/// back in time (a restarted bag or simulation): the history starts anew,
/// as tf2_ros clears its buffer when the clock jumps back.
pub(super) const JUMP_BACK: i64 = 1_000_000_000;

/// How a lookup at a stamp may reach beyond the history [s]: `tolerance`
/// beyond the newest or oldest sample (the nearest one is held), and
/// `cache_time`, the span of the history behind its newest sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub tolerance: f64,
    pub cache_time: f64,
}

impl Window {
    fn nanos(seconds: f64) -> i64 {
        // Saturating: an infinite tolerance holds any sample.
        (seconds * 1e9).round() as i64
    }
}

/// One sample of a history: a pose at its stamp [ns].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Sample {
    pub(super) stamp: i64,
    pose: Isometry3<f64>,
}

/// Why a history has no sample at a stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Miss {
    /// The stamp lies beyond the newest sample (stamp) by more than the tolerance.
    Future { latest: i64 },
    /// The stamp lies before the oldest sample kept (stamp) by more than the tolerance.
    Past { earliest: i64 },
}

impl Miss {
    /// tf2's wording (`createExtrapolationException2/3`).
    pub fn describe(&self, stamp: i64, tolerance: f64) -> String {
        let s = |ns: i64| ns as f64 * 1e-9;
        match *self {
            Miss::Future { latest } => format!(
                "lookup would require extrapolation into the future: requested time {:.6} \
                 but the latest data is at {:.6} ({:.1} ms, frames.tf_tolerance {:.1} ms)",
                s(stamp),
                s(latest),
                s(stamp - latest) * 1e3,
                tolerance * 1e3
            ),
            Miss::Past { earliest } => format!(
                "lookup would require extrapolation into the past: requested time {:.6} \
                 but the earliest data is at {:.6} ({:.1} ms, frames.tf_tolerance {:.1} ms)",
                s(stamp),
                s(earliest),
                s(earliest - stamp) * 1e3,
                tolerance * 1e3
            ),
        }
    }
}

/// The history of one transform (tf2's `TimeCache`; one sample and no time
/// for a static one, its `StaticCache`): samples sorted by stamp.
#[derive(Debug, Clone)]
pub struct History {
    pub(super) samples: VecDeque<Sample>,
    pub(super) is_static: bool,
}

impl History {
    /// An empty history; a dynamic one preallocates [`HISTORY_LEN`] samples.
    pub fn new(is_static: bool) -> History {
        History {
            samples: VecDeque::with_capacity(if is_static { 1 } else { HISTORY_LEN }),
            is_static,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Stamp of the newest sample [ns].
    pub fn latest(&self) -> Option<i64> {
        self.samples.back().map(|s| s.stamp)
    }

    /// Add a sample at `stamp` [ns]: in stamp order (a sample of an existing
    /// stamp replaces it); the oldest goes when [`HISTORY_LEN`] are kept. A
    /// static history keeps the last sample only, and a jump back in time
    /// ([`JUMP_BACK`]) clears a dynamic one. Allocates nothing.
    pub fn insert(&mut self, stamp: i64, pose: Isometry3<f64>) {
        let sample = Sample { stamp, pose };
        let jumped_back = self
            .latest()
            .is_some_and(|l| l.saturating_sub(stamp) > JUMP_BACK);
        if self.is_static || jumped_back {
            self.samples.clear();
            self.samples.push_back(sample);
            return;
        }
        let at = self.samples.partition_point(|s| s.stamp < stamp);
        if self.samples.get(at).is_some_and(|s| s.stamp == stamp) {
            self.samples[at] = sample;
            return;
        }
        if self.samples.len() >= HISTORY_LEN {
            if at == 0 {
                return; // older than everything in a full history
            }
            self.samples.pop_front();
            self.samples.insert(at - 1, sample);
        } else {
            self.samples.insert(at, sample);
        }
    }

    /// The pose at `at` [ns] (`None`: the newest sample), or why there is none.
    pub fn at(&self, at: Option<i64>, window: Window) -> Result<Isometry3<f64>, Miss> {
        let newest = *self.samples.back().ok_or(Miss::Future { latest: 0 })?;
        let Some(t) = at.filter(|_| !self.is_static) else {
            return Ok(newest.pose);
        };
        let tolerance = Window::nanos(window.tolerance);
        // tf2's pruneList: what lies more than cache_time behind the newest is gone.
        let horizon = newest
            .stamp
            .saturating_sub(Window::nanos(window.cache_time));
        let first = self.samples.partition_point(|s| s.stamp < horizon);
        let oldest = self.samples[first];
        if t >= newest.stamp {
            return if t - newest.stamp <= tolerance {
                Ok(newest.pose)
            } else {
                Err(Miss::Future {
                    latest: newest.stamp,
                })
            };
        }
        if t <= oldest.stamp {
            return if oldest.stamp - t <= tolerance {
                Ok(oldest.pose)
            } else {
                Err(Miss::Past {
                    earliest: oldest.stamp,
                })
            };
        }
        // oldest < t < newest: the first sample at or after t, and the one before.
        let i = self.samples.partition_point(|s| s.stamp < t);
        let (a, b) = (self.samples[i - 1], self.samples[i]);
        if b.stamp == t {
            return Ok(b.pose);
        }
        Ok(interpolate(&a, &b, t))
    }
}

/// tf2's `TimeCache::interpolate`: translation linearly, rotation by slerp
/// (the shorter way), at the ratio of `t` between the two stamps.
fn interpolate(a: &Sample, b: &Sample, t: i64) -> Isometry3<f64> {
    let r = (t - a.stamp) as f64 / (b.stamp - a.stamp) as f64;
    let translation = a
        .pose
        .translation
        .vector
        .lerp(&b.pose.translation.vector, r);
    let rotation = a
        .pose
        .rotation
        .try_slerp(&b.pose.rotation, r, 1e-12)
        .unwrap_or(if r < 0.5 {
            a.pose.rotation
        } else {
            b.pose.rotation
        });
    Isometry3::from_parts(Translation3::from(translation), rotation)
}
