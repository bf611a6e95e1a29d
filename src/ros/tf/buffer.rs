//! The tree of frames and the lookups along it: tf2's `BufferCore`
//! (`tf2/src/buffer_core.cpp`), each link's samples a [`History`].

use super::history::{History, Miss, Window};
use crate::ros::clock::NodeTime;
use crate::ros::msg::Time;
use nalgebra::Isometry3;
use std::collections::HashMap;

/// When to look a transform up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum At {
    /// The latest time common to the chain (tf2's time zero).
    Latest,
    /// A stamp (the wrench sample's).
    Stamp(Time),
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

/// tf2's `getLatestCommonTime` over the links of a chain: the oldest
/// newest stamp of its dynamic links (every link has it, or holds its
/// oldest); 0 when all are static.
fn latest_common_time<'a>(chain: impl Iterator<Item = &'a Link>) -> i64 {
    chain
        .filter(|l| !l.history.is_static)
        .filter_map(|l| l.history.latest())
        .min()
        .unwrap_or(0)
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

    /// How far up from `source` and `target` (both stripped, not equal)
    /// their common ancestor is, `(n_t, n_s)` links from the target and the
    /// source: the first frame above the target that is also above the
    /// source (tf2's `BufferCore::walkToTopParent`). An unknown frame, a
    /// loop, or two trees are a [`LookupError::Chain`].
    fn common_ancestor(&self, source: &str, target: &str) -> Result<(usize, usize), LookupError> {
        let (len_t, root_t) = self.walk(target).map_err(LookupError::Chain)?;
        let (len_s, root_s) = self.walk(source).map_err(LookupError::Chain)?;
        for (len, frame) in [(len_t, target), (len_s, source)] {
            if len == 1 && !self.links.values().any(|l| l.parent == frame) {
                return Err(LookupError::Chain(format!(
                    "frame '{frame}' does not exist in TF"
                )));
            }
        }
        let common = (0..len_t).find_map(|n_t| {
            let name = self.ancestor(target, n_t);
            (0..len_s)
                .find(|&n_s| self.ancestor(source, n_s) == name)
                .map(|n_s| (n_t, n_s))
        });
        common.ok_or_else(|| {
            LookupError::Chain(format!(
                "frames '{source}' and '{target}' are not connected in TF (roots '{root_s}' and '{root_t}')"
            ))
        })
    }

    /// Pose of `target` in `source` at `at`, within `window` beyond each
    /// link's history (unused at [`At::Latest`]). Allocates nothing unless
    /// it fails: the chains are walked in place (the node looks up two
    /// poses per sample). The chain is from `common_ancestor`.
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
        let (n_t, n_s) = self.common_ancestor(source, target)?;
        let chain = || self.links_up(target, n_t).chain(self.links_up(source, n_s));
        let oldest = chain()
            .filter(|l| !l.history.is_static)
            .fold(None, |o, l| older(o, Some(l.arrival)));
        let (t, window) = match at {
            At::Stamp(stamp) => (stamp.nanos(), window),
            At::Latest => (
                latest_common_time(chain()),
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
