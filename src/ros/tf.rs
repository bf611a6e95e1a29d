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

use crate::ros::clock::NodeTime;
use crate::ros::msg::Time;
use nalgebra::{Isometry3, Translation3};
use std::collections::{HashMap, VecDeque};

/// Samples kept per dynamic transform at most (1 s at 1 kHz); the time bound
/// is `frames.tf_cache_time`.
pub const HISTORY_LEN: usize = 1024;

/// A sample older than a history's newest by more than this [ns] is a jump
/// back in time (a restarted bag or simulation): the history starts anew,
/// as tf2_ros clears its buffer when the clock jumps back.
const JUMP_BACK: i64 = 1_000_000_000;

/// When to look a transform up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum At {
    /// The latest time common to the chain (tf2's time zero).
    Latest,
    /// A stamp (the wrench sample's).
    Stamp(Time),
}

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

#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    stamp: i64,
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
    samples: VecDeque<Sample>,
    is_static: bool,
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

#[derive(Debug, Clone)]
struct Link {
    parent: String,
    /// Poses of the child in the parent frame.
    history: History,
    /// Arrival of the last message.
    arrival: NodeTime,
}

/// A resolved lookup.
#[derive(Debug, Clone, Copy)]
pub struct Lookup {
    /// Pose of the target frame in the source frame.
    pub pose: Isometry3<f64>,
    /// Arrival of the oldest non-static link (`None` if all are static).
    pub oldest: Option<NodeTime>,
}

/// Why a lookup failed.
#[derive(Debug, Clone, PartialEq)]
pub enum LookupError {
    /// No chain between the frames: unknown frame, not connected, a loop.
    Chain(String),
    /// The chain exists but a link has no sample near the stamp; `oldest`
    /// as in [`Lookup`], for the staleness watchdog.
    Extrapolation {
        why: String,
        oldest: Option<NodeTime>,
    },
}

impl std::fmt::Display for LookupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LookupError::Chain(why) | LookupError::Extrapolation { why, .. } => f.write_str(why),
        }
    }
}

#[derive(Debug, Default)]
pub struct TfBuffer {
    links: HashMap<String, Link>,
}

const MAX_DEPTH: usize = 64;

fn strip(frame: &str) -> &str {
    frame.strip_prefix('/').unwrap_or(frame)
}

fn older(a: Option<NodeTime>, b: Option<NodeTime>) -> Option<NodeTime> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

impl TfBuffer {
    pub fn new() -> TfBuffer {
        TfBuffer::default()
    }

    /// Forget every dynamic transform and keep the static ones, as tf2's
    /// `BufferCore::clear` (tf2_ros calls it when the clock jumps back).
    pub fn clear_dynamic(&mut self) {
        self.links.retain(|_, link| link.history.is_static);
    }

    /// Store the transform `child` in `parent` at `stamp` (a zero stamp is
    /// the arrival's, as for the wrench). Returns an error text for
    /// transforms that cannot be stored (empty or equal frames). A new
    /// parent, or a change between static and dynamic, starts a new history
    /// (tf2 reallocates the cache on the latter).
    pub fn insert(
        &mut self,
        parent: &str,
        child: &str,
        transform: Isometry3<f64>,
        is_static: bool,
        stamp: Time,
        arrival: NodeTime,
    ) -> Result<(), String> {
        let (parent, child) = (strip(parent), strip(child));
        if parent.is_empty() || child.is_empty() {
            return Err(format!(
                "transform with an empty frame ('{parent}' -> '{child}')"
            ));
        }
        if parent == child {
            return Err(format!("transform from '{parent}' to itself"));
        }
        let stamp = if stamp.is_zero() {
            arrival.msg().nanos()
        } else {
            stamp.nanos()
        };
        match self.links.get_mut(child) {
            // A frame already known is updated in place: no new strings or
            // history per message.
            Some(link) => {
                if link.parent != parent || link.history.is_static != is_static {
                    link.parent = parent.to_string();
                    link.history = History::new(is_static);
                }
                link.history.insert(stamp, transform);
                link.arrival = arrival;
            }
            None => {
                let mut history = History::new(is_static);
                history.insert(stamp, transform);
                self.links.insert(
                    child.to_string(),
                    Link {
                        parent: parent.to_string(),
                        history,
                        arrival,
                    },
                );
            }
        }
        Ok(())
    }

    /// Walk from `frame` up to its root: the number of frames on the way
    /// (`frame` included) and the root; an error on a loop.
    fn walk<'a>(&'a self, frame: &'a str) -> Result<(usize, &'a str), String> {
        let mut frames = 1;
        let mut current = frame;
        while let Some(link) = self.links.get(current) {
            if frames > MAX_DEPTH {
                return Err(format!(
                    "TF loop or chain longer than {MAX_DEPTH} at '{current}'"
                ));
            }
            current = &link.parent;
            frames += 1;
        }
        Ok((frames, current))
    }

    /// The links from `frame` up (walk it first: no loop), `n` of them.
    fn links_up<'a>(&'a self, frame: &'a str, n: usize) -> impl Iterator<Item = &'a Link> + 'a {
        let mut next = Some(frame);
        std::iter::from_fn(move || {
            let link = self.links.get(next?)?;
            next = Some(link.parent.as_str());
            Some(link)
        })
        .take(n)
    }

    /// The `i`-th frame above `frame` (0: `frame`).
    fn ancestor<'a>(&'a self, frame: &'a str, i: usize) -> &'a str {
        let mut current = frame;
        for _ in 0..i {
            current = &self.links[current].parent;
        }
        current
    }

    /// The pose of `frame` in its `n`-th ancestor at `t` [ns].
    fn compose(
        &self,
        frame: &str,
        n: usize,
        t: i64,
        window: Window,
    ) -> Result<Isometry3<f64>, Miss> {
        let mut pose = Isometry3::identity();
        for link in self.links_up(frame, n) {
            pose = link.history.at(Some(t), window)? * pose;
        }
        Ok(pose)
    }

    /// Pose of `target` in `source` at `at`, within `window` beyond each
    /// link's history (unused at [`At::Latest`]). Allocates nothing unless
    /// it fails: the chains are walked in place (the node looks up two
    /// poses per sample).
    pub fn lookup(
        &self,
        source: &str,
        target: &str,
        at: At,
        window: Window,
    ) -> Result<Lookup, LookupError> {
        let (source, target) = (strip(source), strip(target));
        if source == target {
            return Ok(Lookup {
                pose: Isometry3::identity(),
                oldest: None,
            });
        }
        let (len_t, root_t) = self.walk(target).map_err(LookupError::Chain)?;
        let (len_s, root_s) = self.walk(source).map_err(LookupError::Chain)?;
        for (len, frame) in [(len_t, target), (len_s, source)] {
            if len == 1 && !self.links.values().any(|l| l.parent == frame) {
                return Err(LookupError::Chain(format!(
                    "frame '{frame}' does not exist in TF"
                )));
            }
        }
        // The common ancestor: the first frame above the target that is
        // also above the source; n_t and n_s links up from each.
        let common = (0..len_t).find_map(|n_t| {
            let name = self.ancestor(target, n_t);
            (0..len_s)
                .find(|&n_s| self.ancestor(source, n_s) == name)
                .map(|n_s| (n_t, n_s))
        });
        let Some((n_t, n_s)) = common else {
            return Err(LookupError::Chain(format!(
                "frames '{source}' and '{target}' are not connected in TF (roots '{root_s}' and '{root_t}')"
            )));
        };
        let chain = || self.links_up(target, n_t).chain(self.links_up(source, n_s));
        let oldest = chain()
            .filter(|l| !l.history.is_static)
            .fold(None, |o, l| older(o, Some(l.arrival)));
        let (t, window) = match at {
            At::Stamp(stamp) => (stamp.nanos(), window),
            // tf2's getLatestCommonTime: the oldest newest stamp of the
            // dynamic links; every link has it (or holds its oldest).
            At::Latest => (
                chain()
                    .filter(|l| !l.history.is_static)
                    .filter_map(|l| l.history.latest())
                    .min()
                    .unwrap_or(0),
                Window {
                    tolerance: f64::INFINITY,
                    cache_time: f64::INFINITY,
                },
            ),
        };
        let composed = self.compose(target, n_t, t, window).and_then(|pose_t| {
            self.compose(source, n_s, t, window)
                .map(|pose_s| pose_s.inverse() * pose_t)
        });
        composed
            .map(|pose| Lookup { pose, oldest })
            .map_err(|miss| LookupError::Extrapolation {
                why: miss.describe(t, window.tolerance),
                oldest,
            })
    }

    pub fn len(&self) -> usize {
        self.links.len()
    }

    pub fn is_empty(&self) -> bool {
        self.links.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn iso(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        )
    }

    const T0: i64 = 1_000_000_000_000;
    const MS: i64 = 1_000_000;
    const WINDOW: Window = Window {
        tolerance: 0.0,
        cache_time: 10.0,
    };

    fn at(ms: i64) -> At {
        At::Stamp(Time::from_nanos(T0 + ms * MS))
    }

    fn close(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
        (a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-9
    }

    /// base -> tool, dynamic, with samples (ms, x, yaw).
    fn buffer(samples: &[(i64, f64, f64)]) -> TfBuffer {
        let mut tf = TfBuffer::new();
        for &(ms, x, yaw) in samples {
            let t = Time::from_nanos(T0 + ms * MS);
            tf.insert(
                "base",
                "tool",
                iso(x, 0.0, 0.0, yaw),
                false,
                t,
                NodeTime::from_msg(t),
            )
            .unwrap();
        }
        tf
    }

    #[test]
    fn chains_through_a_common_ancestor() {
        let now = NodeTime::from_nanos(T0);
        let st = now.msg();
        let mut tf = TfBuffer::new();
        tf.insert("odom", "base_link", iso(1.0, 0.0, 0.0, 0.3), false, st, now)
            .unwrap();
        tf.insert("base_link", "arm", iso(0.0, 0.5, 0.2, -0.2), true, st, now)
            .unwrap();
        tf.insert("arm", "tool", iso(0.3, 0.0, 0.0, 0.1), false, st, now)
            .unwrap();
        tf.insert("odom", "camera", iso(2.0, 1.0, 1.0, 1.0), true, st, now)
            .unwrap();
        tf.insert("camera", "tag", iso(0.0, 0.0, 0.5, 0.0), false, st, now)
            .unwrap();
        let ee = tf.lookup("base_link", "tool", At::Latest, WINDOW).unwrap();
        let expected = iso(0.0, 0.5, 0.2, -0.2) * iso(0.3, 0.0, 0.0, 0.1);
        assert!(close(&ee.pose, &expected));
        let tag = tf.lookup("/base_link", "tag", At::Latest, WINDOW).unwrap();
        let expected =
            iso(1.0, 0.0, 0.0, 0.3).inverse() * iso(2.0, 1.0, 1.0, 1.0) * iso(0.0, 0.0, 0.5, 0.0);
        assert!(close(&tag.pose, &expected));
        assert_eq!(tag.oldest, Some(now));
        let at_stamp = tf.lookup("/base_link", "tag", at(0), WINDOW).unwrap();
        assert!(close(&at_stamp.pose, &expected), "exact at the one stamp");
        assert!(matches!(
            tf.lookup("base_link", "nowhere", At::Latest, WINDOW),
            Err(LookupError::Chain(_))
        ));
        tf.insert(
            "elsewhere",
            "lonely",
            iso(0.0, 0.0, 0.0, 0.0),
            true,
            st,
            now,
        )
        .unwrap();
        assert!(
            tf.lookup("base_link", "lonely", At::Latest, WINDOW)
                .unwrap_err()
                .to_string()
                .contains("not connected")
        );
    }

    #[test]
    fn static_chain_has_no_age_or_time_and_loops_are_caught() {
        let now = NodeTime::from_nanos(T0);
        let mut tf = TfBuffer::new();
        tf.insert("a", "b", iso(1.0, 0.0, 0.0, 0.0), true, now.msg(), now)
            .unwrap();
        let l = tf.lookup("a", "b", At::Latest, WINDOW).unwrap();
        assert!(l.oldest.is_none());
        // A static transform holds at any stamp, even with no tolerance.
        for ms in [-3_600_000, 0, 3_600_000] {
            let l = tf.lookup("a", "b", at(ms), WINDOW).unwrap();
            assert!(close(&l.pose, &iso(1.0, 0.0, 0.0, 0.0)), "at {ms} ms");
        }
        // A new static sample replaces the old one.
        tf.insert(
            "a",
            "b",
            iso(2.0, 0.0, 0.0, 0.0),
            true,
            Time::from_nanos(T0 - MS),
            now,
        )
        .unwrap();
        let l = tf.lookup("a", "b", at(5), WINDOW).unwrap();
        assert!(close(&l.pose, &iso(2.0, 0.0, 0.0, 0.0)));
        tf.insert("b", "a", iso(1.0, 0.0, 0.0, 0.0), true, now.msg(), now)
            .unwrap();
        assert!(tf.lookup("a", "c", At::Latest, WINDOW).is_err());
        assert!(
            tf.insert("x", "x", iso(0.0, 0.0, 0.0, 0.0), true, now.msg(), now)
                .is_err()
        );
    }

    #[test]
    fn interpolates_translation_and_rotation_between_the_samples_around_the_stamp() {
        let tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.4), (20, 5.0, -1.0)]);
        // 3 ms after the first sample: 30 % of the way to the second.
        let l = tf.lookup("base", "tool", at(3), WINDOW).unwrap();
        assert!(
            (l.pose.translation.x - 0.3).abs() < 1e-12,
            "{}",
            l.pose.translation.x
        );
        assert!((l.pose.rotation.angle() - 0.12).abs() < 1e-12);
        assert!(close(&l.pose, &iso(0.3, 0.0, 0.0, 0.12)));
        // Between the second and third: 20 %, the slerp of 0.4 and -1.0 rad.
        let l = tf.lookup("base", "tool", at(12), WINDOW).unwrap();
        assert!(close(&l.pose, &iso(1.8, 0.0, 0.0, 0.4 - 0.28)));
        // The inverse direction is the inverse.
        let inv = tf.lookup("tool", "base", at(12), WINDOW).unwrap();
        assert!(close(&inv.pose, &iso(1.8, 0.0, 0.0, 0.12).inverse()));
    }

    #[test]
    fn slerps_the_shorter_way_across_the_quaternion_sign() {
        let mut tf = TfBuffer::new();
        // Both with w > 0: their dot product is negative.
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 3.0);
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -3.0);
        assert!(q.coords.dot(&r.coords) < 0.0);
        for (ms, rot) in [(0, q), (10, r)] {
            let t = Time::from_nanos(T0 + ms * MS);
            let pose = Isometry3::from_parts(Translation3::identity(), rot);
            tf.insert("base", "tool", pose, false, t, NodeTime::from_msg(t))
                .unwrap();
        }
        // 3.0 and -3.0 rad are 0.283 rad apart through pi: halfway is pi.
        let l = tf.lookup("base", "tool", at(5), WINDOW).unwrap();
        assert!((l.pose.rotation.angle() - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn exact_at_a_sample() {
        let tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.4), (20, 5.0, -1.0)]);
        for (ms, x, yaw) in [(0, 0.0, 0.0), (10, 1.0, 0.4), (20, 5.0, -1.0)] {
            let l = tf.lookup("base", "tool", at(ms), WINDOW).unwrap();
            assert!(close(&l.pose, &iso(x, 0.0, 0.0, yaw)), "at {ms} ms");
        }
        // A second sample of a stamp replaces the first.
        let mut tf = tf;
        let t = Time::from_nanos(T0 + 10 * MS);
        tf.insert(
            "base",
            "tool",
            iso(7.0, 0.0, 0.0, 0.0),
            false,
            t,
            NodeTime::from_msg(t),
        )
        .unwrap();
        let l = tf.lookup("base", "tool", at(10), WINDOW).unwrap();
        assert!(close(&l.pose, &iso(7.0, 0.0, 0.0, 0.0)));
    }

    #[test]
    fn extrapolation_holds_the_nearest_sample_within_the_tolerance_only() {
        let tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.4)]);
        let window = Window {
            tolerance: 0.005,
            ..WINDOW
        };
        // Within: the nearest sample, unchanged (no linear extrapolation).
        let l = tf.lookup("base", "tool", at(15), window).unwrap();
        assert!(close(&l.pose, &iso(1.0, 0.0, 0.0, 0.4)));
        let l = tf.lookup("base", "tool", at(-5), window).unwrap();
        assert!(close(&l.pose, &iso(0.0, 0.0, 0.0, 0.0)));
        // Beyond, either way: refused, with tf2's words.
        match tf.lookup("base", "tool", at(16), window) {
            Err(LookupError::Extrapolation { why, oldest }) => {
                assert!(why.contains("into the future"), "{why}");
                assert!(why.contains("6.0 ms"), "{why}");
                assert_eq!(oldest, Some(NodeTime::from_nanos(T0 + 10 * MS)));
            }
            other => panic!("{other:?}"),
        }
        match tf.lookup("base", "tool", at(-6), window) {
            Err(LookupError::Extrapolation { why, .. }) => {
                assert!(why.contains("into the past"), "{why}")
            }
            other => panic!("{other:?}"),
        }
        // tf2's default: no tolerance, no extrapolation at all.
        assert!(tf.lookup("base", "tool", at(11), WINDOW).is_err());
        // The latest is never refused.
        let l = tf.lookup("base", "tool", At::Latest, WINDOW).unwrap();
        assert!(close(&l.pose, &iso(1.0, 0.0, 0.0, 0.4)));
    }

    #[test]
    fn a_chain_of_three_frames_with_different_stamps() {
        // base -> torso at 0 and 10 ms; torso -> arm static; arm -> tool at 4 and 8 ms.
        let mut tf = TfBuffer::new();
        let ins = |tf: &mut TfBuffer, p: &str, c: &str, ms: i64, pose, is_static| {
            let t = Time::from_nanos(T0 + ms * MS);
            tf.insert(p, c, pose, is_static, t, NodeTime::from_msg(t))
                .unwrap();
        };
        ins(&mut tf, "base", "torso", 0, iso(0.0, 0.0, 1.0, 0.0), false);
        ins(&mut tf, "base", "torso", 10, iso(0.0, 0.0, 2.0, 0.5), false);
        ins(
            &mut tf,
            "torso",
            "arm",
            -1000,
            iso(0.5, 0.0, 0.0, 0.0),
            true,
        );
        ins(&mut tf, "arm", "tool", 4, iso(0.1, 0.0, 0.0, 0.0), false);
        ins(&mut tf, "arm", "tool", 8, iso(0.3, 0.0, 0.0, 0.2), false);
        // At 6 ms: torso 60 % of the way, tool halfway.
        let l = tf.lookup("base", "tool", at(6), WINDOW).unwrap();
        let expected = iso(0.0, 0.0, 1.6, 0.3) * iso(0.5, 0.0, 0.0, 0.0) * iso(0.2, 0.0, 0.0, 0.1);
        assert!(close(&l.pose, &expected));
        // The chain is as old as the tool's last message (arrived at 8 ms).
        assert_eq!(l.oldest, Some(NodeTime::from_nanos(T0 + 8 * MS)));
        // At 9 ms the tool link would extrapolate, though the torso has data.
        assert!(tf.lookup("base", "tool", at(9), WINDOW).is_err());
        // The latest common time is the tool's 8 ms: torso interpolated there.
        let l = tf.lookup("base", "tool", At::Latest, WINDOW).unwrap();
        let expected = iso(0.0, 0.0, 1.8, 0.4) * iso(0.5, 0.0, 0.0, 0.0) * iso(0.3, 0.0, 0.0, 0.2);
        assert!(close(&l.pose, &expected));
        // Between two frames below a common ancestor, both sides at 6 ms.
        let l = tf.lookup("torso", "tool", at(6), WINDOW).unwrap();
        assert!(close(
            &l.pose,
            &(iso(0.5, 0.0, 0.0, 0.0) * iso(0.2, 0.0, 0.0, 0.1))
        ));
    }

    #[test]
    fn history_is_evicted_by_cache_time_and_by_length() {
        let tf = buffer(&[
            (0, 0.0, 0.0),
            (10, 1.0, 0.0),
            (20, 2.0, 0.0),
            (30, 3.0, 0.0),
        ]);
        let short = Window {
            tolerance: 0.0,
            cache_time: 0.015,
        };
        // Within 15 ms of the newest (30 ms): 20 and 30 only.
        assert!(tf.lookup("base", "tool", at(25), short).is_ok());
        assert!(tf.lookup("base", "tool", at(20), short).is_ok());
        match tf.lookup("base", "tool", at(12), short) {
            Err(LookupError::Extrapolation { why, .. }) => {
                assert!(why.contains("into the past"), "{why}")
            }
            other => panic!("{other:?}"),
        }
        assert!(tf.lookup("base", "tool", at(12), WINDOW).is_ok());
        // Length: the oldest samples go past HISTORY_LEN, inserted in order
        // or not; an older one into a full history is dropped.
        let mut h = History::new(false);
        for k in 0..(HISTORY_LEN as i64 + 10) {
            h.insert(2 * k, iso(k as f64, 0.0, 0.0, 0.0));
        }
        assert_eq!(h.len(), HISTORY_LEN);
        let cap = h.samples.capacity();
        h.insert(41, iso(-1.0, 0.0, 0.0, 0.0));
        h.insert(0, iso(-2.0, 0.0, 0.0, 0.0));
        assert_eq!(h.len(), HISTORY_LEN);
        assert_eq!(h.samples.capacity(), cap, "no reallocation");
        assert_eq!(h.samples.front().unwrap().stamp, 22);
        assert!(
            h.samples
                .iter()
                .zip(h.samples.iter().skip(1))
                .all(|(a, b)| a.stamp < b.stamp)
        );
        let w = Window {
            tolerance: 0.0,
            cache_time: 1.0,
        };
        assert!(h.at(Some(21), w).is_err(), "evicted");
        assert!(close(
            &h.at(Some(41), w).unwrap(),
            &iso(-1.0, 0.0, 0.0, 0.0)
        ));
        // A jump back in time starts anew.
        h.insert(-JUMP_BACK, iso(5.0, 0.0, 0.0, 0.0));
        assert_eq!(h.len(), 1);
        assert_eq!(h.samples.capacity(), cap, "no reallocation");
    }

    #[test]
    fn a_new_parent_or_kind_starts_a_new_history() {
        let mut tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.0)]);
        let t = Time::from_nanos(T0 + 20 * MS);
        tf.insert(
            "odom",
            "tool",
            iso(9.0, 0.0, 0.0, 0.0),
            false,
            t,
            NodeTime::from_msg(t),
        )
        .unwrap();
        assert!(tf.lookup("odom", "tool", at(5), WINDOW).is_err());
        assert!(tf.lookup("base", "tool", At::Latest, WINDOW).is_err());
        // A zero stamp is the arrival's.
        let arrival = NodeTime::from_nanos(T0 + 30 * MS);
        tf.insert(
            "odom",
            "tool",
            iso(8.0, 0.0, 0.0, 0.0),
            false,
            Time::default(),
            arrival,
        )
        .unwrap();
        let l = tf.lookup("odom", "tool", at(25), WINDOW).unwrap();
        assert!(close(&l.pose, &iso(8.5, 0.0, 0.0, 0.0)));
    }
}
