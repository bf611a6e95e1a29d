//! A minimal TF buffer: the latest transform of every frame from `/tf` and
//! `/tf_static`, and chain lookups between two frames through their common
//! ancestor. No interpolation in time (the node follows the latest pose, as it
//! would from the PoseStamped topics); ages are measured from arrival, and a
//! chain is as old as its oldest non-static link.

use crate::clock::NodeTime;
use nalgebra::Isometry3;
use std::collections::HashMap;

#[derive(Debug, Clone)]
struct Link {
    parent: String,
    /// Pose of the child in the parent frame.
    transform: Isometry3<f64>,
    arrival: NodeTime,
    is_static: bool,
}

/// A resolved lookup.
#[derive(Debug, Clone, Copy)]
pub struct Lookup {
    /// Pose of the target frame in the source frame.
    pub pose: Isometry3<f64>,
    /// Arrival of the oldest non-static link (`None` if all are static).
    pub oldest: Option<NodeTime>,
}

#[derive(Debug, Default)]
pub struct TfBuffer {
    links: HashMap<String, Link>,
}

const MAX_DEPTH: usize = 64;

/// The ancestors of a frame, from the frame itself to its root: each name,
/// the frame's pose in it, the oldest non-static link on the way.
struct Up<'a> {
    tf: &'a TfBuffer,
    next: Option<&'a str>,
    pose: Isometry3<f64>,
    oldest: Option<NodeTime>,
}

impl<'a> Iterator for Up<'a> {
    type Item = (&'a str, Isometry3<f64>, Option<NodeTime>);

    fn next(&mut self) -> Option<Self::Item> {
        let name = self.next?;
        let item = (name, self.pose, self.oldest);
        self.next = self.tf.links.get(name).map(|link| {
            self.pose = link.transform * self.pose;
            if !link.is_static {
                self.oldest = Some(
                    self.oldest
                        .map_or(link.arrival, |o: NodeTime| o.min(link.arrival)),
                );
            }
            link.parent.as_str()
        });
        Some(item)
    }
}

fn strip(frame: &str) -> &str {
    frame.strip_prefix('/').unwrap_or(frame)
}

impl TfBuffer {
    pub fn new() -> TfBuffer {
        TfBuffer::default()
    }

    /// Store the transform `child` in `parent`. Returns an error text for
    /// transforms that cannot be stored (empty or equal frames).
    pub fn insert(
        &mut self,
        parent: &str,
        child: &str,
        transform: Isometry3<f64>,
        is_static: bool,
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
        match self.links.get_mut(child) {
            // A frame already known is updated in place: no new strings per message.
            Some(link) => {
                if link.parent != parent {
                    link.parent = parent.to_string();
                }
                link.transform = transform;
                link.arrival = arrival;
                link.is_static = is_static;
            }
            None => {
                self.links.insert(
                    child.to_string(),
                    Link {
                        parent: parent.to_string(),
                        transform,
                        arrival,
                        is_static,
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

    /// The frames from `frame` up to its root (walk it first: no loop).
    fn up<'a>(&'a self, frame: &'a str) -> Up<'a> {
        Up {
            tf: self,
            next: Some(frame),
            pose: Isometry3::identity(),
            oldest: None,
        }
    }

    /// Pose of `target` in `source`. Allocates nothing unless it fails: the
    /// chains are walked in place (the node looks up two poses per sample).
    pub fn lookup(&self, source: &str, target: &str) -> Result<Lookup, String> {
        let (source, target) = (strip(source), strip(target));
        if source == target {
            return Ok(Lookup {
                pose: Isometry3::identity(),
                oldest: None,
            });
        }
        let (len_t, root_t) = self.walk(target)?;
        let (len_s, root_s) = self.walk(source)?;
        if len_t == 1 && !self.links.values().any(|l| l.parent == target) {
            return Err(format!("frame '{target}' does not exist in TF"));
        }
        if len_s == 1 && !self.links.values().any(|l| l.parent == source) {
            return Err(format!("frame '{source}' does not exist in TF"));
        }
        for (name_t, pose_t, oldest_t) in self.up(target).take(len_t) {
            let common = self.up(source).take(len_s).find(|(n, _, _)| *n == name_t);
            if let Some((_, pose_s, oldest_s)) = common {
                // pose_t: target in ancestor; pose_s: source in ancestor.
                let oldest = match (oldest_t, oldest_s) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                return Ok(Lookup {
                    pose: pose_s.inverse() * pose_t,
                    oldest,
                });
            }
        }
        Err(format!(
            "frames '{source}' and '{target}' are not connected in TF (roots '{root_s}' and '{root_t}')"
        ))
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
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn iso(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        )
    }

    #[test]
    fn chains_through_a_common_ancestor() {
        let now = NodeTime::from_nanos(1_000_000_000_000);
        let mut tf = TfBuffer::new();
        tf.insert("odom", "base_link", iso(1.0, 0.0, 0.0, 0.3), false, now)
            .unwrap();
        tf.insert("base_link", "arm", iso(0.0, 0.5, 0.2, -0.2), true, now)
            .unwrap();
        tf.insert("arm", "tool", iso(0.3, 0.0, 0.0, 0.1), false, now)
            .unwrap();
        tf.insert("odom", "camera", iso(2.0, 1.0, 1.0, 1.0), true, now)
            .unwrap();
        tf.insert("camera", "tag", iso(0.0, 0.0, 0.5, 0.0), false, now)
            .unwrap();
        let ee = tf.lookup("base_link", "tool").unwrap();
        let expected = iso(0.0, 0.5, 0.2, -0.2) * iso(0.3, 0.0, 0.0, 0.1);
        assert!((ee.pose.to_homogeneous() - expected.to_homogeneous()).norm() < 1e-12);
        let tag = tf.lookup("/base_link", "tag").unwrap();
        let expected =
            iso(1.0, 0.0, 0.0, 0.3).inverse() * iso(2.0, 1.0, 1.0, 1.0) * iso(0.0, 0.0, 0.5, 0.0);
        assert!((tag.pose.to_homogeneous() - expected.to_homogeneous()).norm() < 1e-12);
        assert!(tag.oldest.is_some());
        assert!(tf.lookup("base_link", "nowhere").is_err());
        tf.insert("elsewhere", "lonely", iso(0.0, 0.0, 0.0, 0.0), true, now)
            .unwrap();
        assert!(
            tf.lookup("base_link", "lonely")
                .unwrap_err()
                .contains("not connected")
        );
    }

    #[test]
    fn static_chain_has_no_age_and_loops_are_caught() {
        let now = NodeTime::from_nanos(1_000_000_000_000);
        let mut tf = TfBuffer::new();
        tf.insert("a", "b", iso(1.0, 0.0, 0.0, 0.0), true, now)
            .unwrap();
        assert!(tf.lookup("a", "b").unwrap().oldest.is_none());
        tf.insert("b", "a", iso(1.0, 0.0, 0.0, 0.0), true, now)
            .unwrap();
        assert!(tf.lookup("a", "c").is_err());
        assert!(
            tf.insert("x", "x", iso(0.0, 0.0, 0.0, 0.0), true, now)
                .is_err()
        );
    }
}
