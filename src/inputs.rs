//! The node's inputs between samples: the end-effector and surface poses
//! (from their topics or from TF), arrival statistics, and the decision
//! whether a wrench sample can be formed now, waits, or faults on a stale
//! input. No DDS here: messages come in, a [`Block`] or the poses go out.
//!
//! Time (docs/design.md §8, "Poses in time"): the end-effector pose is looked
//! up at the wrench's stamp, from a short history of `~/ee_pose` or of the
//! TF chain, with tf2's semantics ([`crate::ros::tf`]); the surface pose is the
//! latest (from TF: at the chain's latest common time), being slow and
//! low-passed (`surface.filter_time`). Staleness is by arrival, as before.

use crate::convert;
use crate::ros::clock::NodeTime;
use crate::ros::msg::{PoseStamped, TFMessage, Time};
use crate::ros::tf::{At, History, LookupError, TfBuffer, Window};
use compliant_pivot_core::params::{Config, PoseSource};
use compliant_pivot_core::status::{FaultKind, Input, StampProblem};
use nalgebra::Isometry3;

/// Arrival statistics of one input.
#[derive(Debug, Default, Clone)]
pub struct InputStats {
    pub last: Option<NodeTime>,
    pub total: u64,
    window: u64,
    /// Rate over the last diagnostics window [Hz].
    pub rate: f64,
    pub rejected: u64,
    pub last_reject: String,
}

impl InputStats {
    pub fn got(&mut self, now: NodeTime) {
        self.last = Some(now);
        self.total += 1;
        self.window += 1;
    }

    pub fn reject(&mut self, why: String) {
        self.rejected += 1;
        self.last_reject = why;
    }

    /// Seconds since the last sample.
    pub fn age(&self, now: NodeTime) -> Option<f64> {
        self.last
            .map(|t| now.saturating_duration_since(t).as_secs_f64())
    }

    /// End a statistics window of `seconds`: the rate over it.
    pub fn close_window(&mut self, seconds: f64) {
        self.rate = if seconds > 0.0 {
            self.window as f64 / seconds
        } else {
            0.0
        };
        self.window = 0;
    }
}

/// A wrench stamp the engine can use: `nanosec` below 1e9 and not ahead of
/// the node's clock `now` by more than `max_lead` [s]. (Order is the engine's
/// to check: it knows the previous sample.)
pub fn check_stamp(stamp: Time, now: Time, max_lead: f64) -> Result<(), FaultKind> {
    if stamp.nanosec >= 1_000_000_000 {
        return Err(FaultKind::BadStamp(StampProblem::BadNanoseconds(
            stamp.nanosec,
        )));
    }
    let lead = stamp.seconds() - now.seconds();
    if lead > max_lead {
        return Err(FaultKind::BadStamp(StampProblem::AheadOfClock(lead)));
    }
    Ok(())
}

/// Why no sample can be formed now.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// An input has not arrived yet (zero twist, no fault).
    Waiting(String),
    /// An input went stale: a fault.
    Fault(FaultKind),
}

/// The poses and the statistics of all three inputs.
pub struct Inputs {
    pub wrench: InputStats,
    pub ee: InputStats,
    pub surface: InputStats,
    /// `~/ee_pose` by stamp (preallocated, as a TF link's).
    ee_history: History,
    surface_pose: Option<Isometry3<f64>>,
    pub tf: TfBuffer,
}

impl Default for Inputs {
    fn default() -> Inputs {
        Inputs {
            wrench: InputStats::default(),
            ee: InputStats::default(),
            surface: InputStats::default(),
            ee_history: History::new(false),
            surface_pose: None,
            tf: TfBuffer::default(),
        }
    }
}

/// The fault of `input` come last `age` [s] ago, beyond its `timeout` [s].
fn stale(input: Input, age: f64, timeout: f64) -> Block {
    Block::Fault(FaultKind::Stale {
        input,
        age,
        timeout,
    })
}

/// The lookup window of the configuration.
fn window(cfg: &Config) -> Window {
    Window {
        tolerance: cfg.frames.tf_tolerance,
        cache_time: cfg.frames.tf_cache_time,
    }
}

impl Inputs {
    /// A pose message on `~/ee_pose` (`is_ee`) or `~/surface_pose`; the reason
    /// when it is rejected (wrong frame, bad quaternion, non-finite). The
    /// end-effector pose goes into its history at its stamp (a zero stamp is
    /// the arrival's, as for the wrench); the surface pose replaces the last.
    pub fn on_pose(
        &mut self,
        is_ee: bool,
        m: &PoseStamped,
        base: &str,
        now: NodeTime,
    ) -> Result<(), String> {
        let (stats, label) = if is_ee {
            (&mut self.ee, "ee_pose")
        } else {
            (&mut self.surface, "surface_pose")
        };
        let frame = m.header.frame_id.trim_start_matches('/');
        let result = if !frame.is_empty() && frame != base {
            Err(format!(
                "{label} in frame '{frame}', expected frames.base '{base}'"
            ))
        } else {
            convert::pose_to_iso(&m.pose).map_err(|e| format!("{label}: {e}"))
        };
        match result {
            Ok(iso) => {
                stats.got(now);
                if is_ee {
                    let stamp = if m.header.stamp.is_zero() {
                        now.msg()
                    } else {
                        m.header.stamp
                    };
                    self.ee_history.insert(stamp.nanos(), iso);
                } else {
                    self.surface_pose = Some(iso);
                }
                Ok(())
            }
            Err(why) => {
                stats.reject(why.clone());
                Err(why)
            }
        }
    }

    /// A `/tf` or `/tf_static` message: each transform, or the first reason one was refused.
    pub fn on_tf(&mut self, m: TFMessage, is_static: bool, now: NodeTime) -> Result<(), String> {
        let mut first_error = Ok(());
        for t in m.transforms {
            let r = convert::transform_to_iso(&t.transform).and_then(|iso| {
                self.tf.insert(
                    &t.header.frame_id,
                    &t.child_frame_id,
                    iso,
                    is_static,
                    t.header.stamp,
                    now,
                )
            });
            if let Err(why) = r
                && first_error.is_ok()
            {
                first_error = Err(format!(
                    "transform {} -> {}: {why}",
                    t.header.frame_id, t.child_frame_id
                ));
            }
        }
        first_error
    }

    /// The poses a sample would use now (the latest), or why there are none.
    pub fn poses(
        &self,
        cfg: &Config,
        topics: (&str, &str),
        now: NodeTime,
    ) -> Result<(Isometry3<f64>, Isometry3<f64>), Block> {
        self.poses_at(cfg, topics, At::Latest, now)
    }

    /// The poses of the sample stamped `at`, or why there are none: the
    /// end-effector pose at the stamp (within `frames.tf_tolerance` beyond
    /// its history, else [`Block::Waiting`]), the surface pose the latest.
    /// A stale input (by arrival, `timeouts.*`) is a fault first, so a pose
    /// stream that stops faults as it always did. Allocates nothing unless
    /// it blocks. From the pose topics (`Inputs::topic_poses`) or from TF
    /// (`Inputs::tf_pose`), as `general.pose_source` says.
    pub fn poses_at(
        &self,
        cfg: &Config,
        topics: (&str, &str),
        at: At,
        now: NodeTime,
    ) -> Result<(Isometry3<f64>, Isometry3<f64>), Block> {
        match cfg.general.pose_source {
            PoseSource::Topics => self.topic_poses(cfg, topics, at, now),
            PoseSource::Tf => {
                let (f, to) = (&cfg.frames, &cfg.timeouts);
                let ee =
                    self.tf_pose(cfg, &f.end_effector, at, (Input::EePose, to.ee_pose), now)?;
                let surface = self.tf_pose(
                    cfg,
                    &f.surface,
                    At::Latest,
                    (Input::SurfacePose, to.surface_pose),
                    now,
                )?;
                Ok((ee, surface))
            }
        }
    }

    /// [`Inputs::poses_at`] from `~/ee_pose` and `~/surface_pose` (their
    /// resolved names in `topics`): waiting until both have come, stale
    /// (`timeouts.ee_pose`, `timeouts.surface_pose`) before the end-effector
    /// pose is looked up in its history at the stamp (design.md §8).
    fn topic_poses(
        &self,
        cfg: &Config,
        topics: (&str, &str),
        at: At,
        now: NodeTime,
    ) -> Result<(Isometry3<f64>, Isometry3<f64>), Block> {
        let to = &cfg.timeouts;
        let window = window(cfg);
        if self.ee_history.is_empty() {
            return Err(Block::Waiting(format!(
                "no end-effector pose yet on {}",
                topics.0
            )));
        }
        let surface = self
            .surface_pose
            .ok_or_else(|| Block::Waiting(format!("no surface pose yet on {}", topics.1)))?;
        if let Some(age) = self.ee.age(now).filter(|a| *a > to.ee_pose) {
            return Err(stale(Input::EePose, age, to.ee_pose));
        }
        if let Some(age) = self.surface.age(now).filter(|a| *a > to.surface_pose) {
            return Err(stale(Input::SurfacePose, age, to.surface_pose));
        }
        let stamp = match at {
            At::Latest => None,
            At::Stamp(t) => Some(t.nanos()),
        };
        let ee = self.ee_history.at(stamp, window).map_err(|miss| {
            Block::Waiting(format!(
                "end-effector pose on {} at the wrench's stamp: {}",
                topics.0,
                miss.describe(stamp.unwrap_or(0), window.tolerance)
            ))
        })?;
        Ok((ee, surface))
    }

    /// One pose of [`Inputs::poses_at`] from TF: `target` in `frames.base`
    /// at `at` ([`TfBuffer::lookup`]), stale (`input`, its `timeout` [s])
    /// when the chain's oldest link last came longer ago than the timeout,
    /// whether the lookup succeeded or would extrapolate; a missing chain
    /// or an extrapolation within the timeout waits.
    fn tf_pose(
        &self,
        cfg: &Config,
        target: &str,
        at: At,
        (input, timeout): (Input, f64),
        now: NodeTime,
    ) -> Result<Isometry3<f64>, Block> {
        let base = &cfg.frames.base;
        let age = |oldest: Option<NodeTime>| {
            oldest
                .map(|t| now.saturating_duration_since(t).as_secs_f64())
                .filter(|age| *age > timeout)
        };
        match self.tf.lookup(base, target, at, window(cfg)) {
            Ok(l) => match age(l.oldest) {
                Some(age) => Err(stale(input, age, timeout)),
                None => Ok(l.pose),
            },
            Err(LookupError::Extrapolation { why, oldest }) => match age(oldest) {
                Some(age) => Err(stale(input, age, timeout)),
                None => Err(Block::Waiting(format!(
                    "TF {base} -> {target} at the wrench's stamp: {why}"
                ))),
            },
            Err(LookupError::Chain(e)) => {
                Err(Block::Waiting(format!("TF {base} -> {target}: {e}")))
            }
        }
    }

    /// The wrench has not come for longer than its timeout: the fault.
    pub fn wrench_stale(&self, cfg: &Config, now: NodeTime) -> Option<FaultKind> {
        let timeout = cfg.timeouts.wrench;
        self.wrench
            .age(now)
            .filter(|a| *a > timeout)
            .map(|age| FaultKind::Stale {
                input: Input::Wrench,
                age,
                timeout,
            })
    }

    /// The node's clock was switched (`use_sim_time` set at run time): the
    /// arrival times are of the other clock, so ages would be wrong (on a
    /// later clock a stale input would look fresh). Forget the poses and
    /// when each input last came (the counts stay); static transforms stay.
    /// The node waits for new poses as at start.
    pub fn clock_switched(&mut self) {
        for i in [&mut self.wrench, &mut self.ee, &mut self.surface] {
            i.last = None;
        }
        self.ee_history = History::new(false);
        self.surface_pose = None;
        self.tf.clear_dynamic();
    }

    /// End a diagnostics window of `seconds` for all three inputs.
    pub fn close_window(&mut self, seconds: f64) {
        for i in [&mut self.wrench, &mut self.ee, &mut self.surface] {
            i.close_window(seconds);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msg::{Header, Pose};
    use std::time::Duration;

    fn pose(frame: &str, w: f64) -> PoseStamped {
        let mut p = Pose::default();
        p.orientation.w = w;
        PoseStamped {
            header: Header {
                frame_id: frame.into(),
                ..Default::default()
            },
            pose: p,
        }
    }

    #[test]
    fn waits_for_poses_then_faults_on_a_stale_one() {
        let cfg = Config::default();
        let mut i = Inputs::default();
        let t0 = NodeTime::from_nanos(1_000_000_000_000);
        let topics = ("/ee", "/surface");
        assert!(matches!(i.poses(&cfg, topics, t0), Err(Block::Waiting(_))));
        i.on_pose(true, &pose("base_link", 1.0), "base_link", t0)
            .unwrap();
        i.on_pose(false, &pose("", 1.0), "base_link", t0).unwrap();
        assert!(i.poses(&cfg, topics, t0).is_ok());
        let later = t0 + Duration::from_millis(150);
        match i.poses(&cfg, topics, later) {
            Err(Block::Fault(FaultKind::Stale { input, timeout, .. })) => {
                assert_eq!(input, Input::EePose);
                assert_eq!(timeout, cfg.timeouts.ee_pose);
            }
            other => panic!("{other:?}"),
        }
        assert!(
            i.wrench_stale(&cfg, later).is_none(),
            "no wrench yet is not stale"
        );
        i.wrench.got(t0);
        assert!(i.wrench_stale(&cfg, later).is_some());
    }

    #[test]
    fn stamps_ahead_of_the_clock_or_with_bad_nanoseconds_are_faults() {
        let now = Time::from_nanos(1_000_000_000_000);
        assert!(check_stamp(now, now, 0.5).is_ok());
        let hour = Time::from_nanos(now.nanos() + 3_600_000_000_000);
        assert!(matches!(
            check_stamp(hour, now, 0.5),
            Err(FaultKind::BadStamp(StampProblem::AheadOfClock(d))) if (d - 3600.0).abs() < 1e-6
        ));
        let max = Time {
            sec: i32::MAX,
            nanosec: 0,
        };
        assert!(check_stamp(max, now, 0.5).is_err());
        let bad = Time {
            sec: now.sec,
            nanosec: 1_000_000_000,
        };
        assert!(matches!(
            check_stamp(bad, now, 0.5),
            Err(FaultKind::BadStamp(StampProblem::BadNanoseconds(_)))
        ));
        let old = Time::from_nanos(now.nanos() - 3_600_000_000_000);
        assert!(
            check_stamp(old, now, 0.5).is_ok(),
            "old stamps are the engine's and staleness's business"
        );
    }

    fn ee_at(ms: i64, x: f64, yaw: f64) -> PoseStamped {
        let q = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw);
        let mut m = pose("base_link", 1.0);
        m.header.stamp = Time::from_nanos(T0 + ms * MS);
        m.pose.position.x = x;
        m.pose.orientation.w = q.w;
        m.pose.orientation.z = q.k;
        m
    }

    const T0: i64 = 1_000_000_000_000;
    const MS: i64 = 1_000_000;

    fn stamp(ms: i64) -> At {
        At::Stamp(Time::from_nanos(T0 + ms * MS))
    }

    fn node(ms: i64) -> NodeTime {
        NodeTime::from_nanos(T0 + ms * MS)
    }

    #[test]
    fn the_ee_pose_is_looked_up_at_the_wrench_stamp() {
        let cfg = Config::default();
        assert_eq!(cfg.frames.tf_tolerance, 0.05);
        let topics = ("/ee", "/surface");
        let mut i = Inputs::default();
        i.on_pose(false, &pose("base_link", 1.0), "base_link", node(0))
            .unwrap();
        for (ms, x, yaw) in [(0, 0.0, 0.0), (10, 1.0, 0.2), (20, 3.0, 0.6)] {
            i.on_pose(true, &ee_at(ms, x, yaw), "base_link", node(ms))
                .unwrap();
        }
        let now = node(21);
        let ee = |at| i.poses_at(&cfg, topics, at, now).map(|(ee, _)| ee);
        // Mid stamp: translation and rotation interpolated.
        let mid = ee(stamp(15)).unwrap();
        assert!((mid.translation.x - 2.0).abs() < 1e-12);
        assert!((mid.rotation.angle() - 0.4).abs() < 1e-12);
        // Exact hits: the sample itself (the lock-step mock's case).
        let hit = ee(stamp(10)).unwrap();
        assert_eq!(hit.translation.x, 1.0);
        assert!((hit.rotation.angle() - 0.2).abs() < 1e-15);
        // Within the tolerance beyond the newest: the newest, held.
        assert_eq!(ee(stamp(20 + 50)).unwrap().translation.x, 3.0);
        assert_eq!(ee(At::Latest).unwrap().translation.x, 3.0);
        assert_eq!(i.poses(&cfg, topics, now).unwrap().0.translation.x, 3.0);
        // Beyond it, either way: the sample waits, naming the parameter.
        for ms in [20 + 51, -51] {
            match ee(stamp(ms)) {
                Err(Block::Waiting(why)) => {
                    assert!(
                        why.contains("/ee") && why.contains("frames.tf_tolerance"),
                        "{why}"
                    )
                }
                other => panic!("at {ms} ms: {other:?}"),
            }
        }
        // With tf2's default (no tolerance) even 1 ms beyond waits.
        let mut strict = cfg.clone();
        strict.frames.tf_tolerance = 0.0;
        assert!(i.poses_at(&strict, topics, stamp(21), now).is_err());
        assert!(i.poses_at(&strict, topics, stamp(20), now).is_ok());
        // Stale by arrival is a fault first, whatever the stamp.
        let late = node(20 + 150);
        assert!(matches!(
            i.poses_at(&cfg, topics, stamp(20), late),
            Err(Block::Fault(FaultKind::Stale {
                input: Input::EePose,
                ..
            }))
        ));
    }

    fn tf_msg(parent: &str, child: &str, ms: i64, x: f64) -> TFMessage {
        let mut t = crate::ros::msg::TransformStamped::default();
        t.header.stamp = Time::from_nanos(T0 + ms * MS);
        t.header.frame_id = parent.into();
        t.child_frame_id = child.into();
        t.transform.translation.x = x;
        t.transform.rotation.w = 1.0;
        TFMessage {
            transforms: vec![t],
        }
    }

    #[test]
    fn tf_poses_at_the_stamp_and_the_surface_at_its_latest() {
        let mut cfg = Config::default();
        cfg.general.pose_source = PoseSource::Tf;
        let (ee, tag) = (cfg.frames.end_effector.clone(), cfg.frames.surface.clone());
        let topics = ("/ee", "/surface");
        let mut i = Inputs::default();
        i.on_tf(tf_msg("base_link", "torso", -1000, 0.5), true, node(0))
            .unwrap();
        for (ms, x) in [(0, 0.0), (10, 1.0)] {
            i.on_tf(tf_msg("torso", &ee, ms, x), false, node(ms))
                .unwrap();
        }
        // The tag at 20 Hz: its one sample is far behind the wrench, held.
        i.on_tf(tf_msg("base_link", &tag, -40, 2.0), false, node(0))
            .unwrap();
        let (e, s) = i.poses_at(&cfg, topics, stamp(4), node(10)).unwrap();
        assert!((e.translation.x - 0.9).abs() < 1e-12, "{}", e.translation.x);
        assert_eq!(s.translation.x, 2.0);
        match i.poses_at(&cfg, topics, stamp(70), node(10)) {
            Err(Block::Waiting(why)) => {
                assert!(
                    why.contains("into the future") && why.contains(&ee),
                    "{why}"
                )
            }
            other => panic!("{other:?}"),
        }
        // The end-effector transforms stop: past timeouts.ee_pose by arrival
        // it is the stale fault (not a wait), as before.
        match i.poses_at(&cfg, topics, stamp(200), node(200)) {
            Err(Block::Fault(FaultKind::Stale { input, .. })) => assert_eq!(input, Input::EePose),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_pose_without_a_stamp_is_stamped_on_arrival() {
        let cfg = Config::default();
        let mut i = Inputs::default();
        i.on_pose(true, &pose("base_link", 1.0), "base_link", node(5))
            .unwrap();
        i.on_pose(false, &pose("", 1.0), "base_link", node(5))
            .unwrap();
        let topics = ("/ee", "/surface");
        assert!(i.poses_at(&cfg, topics, stamp(5), node(5)).is_ok());
        assert!(i.poses_at(&cfg, topics, stamp(5 - 51), node(5)).is_err());
    }

    #[test]
    fn poses_in_a_wrong_frame_or_with_a_bad_quaternion_are_rejected_and_counted() {
        let mut i = Inputs::default();
        let now = NodeTime::from_nanos(1_000_000_000_000);
        assert!(
            i.on_pose(true, &pose("odom", 1.0), "base_link", now)
                .is_err()
        );
        assert!(
            i.on_pose(true, &pose("base_link", 0.0), "base_link", now)
                .is_err()
        );
        assert_eq!(i.ee.rejected, 2);
        assert_eq!(i.ee.total, 0);
    }
}
