//! The node's inputs between samples: the latest end-effector and surface
//! poses (from their topics or from TF), arrival statistics, and the decision
//! whether a wrench sample can be formed now, waits, or faults on a stale
//! input. No DDS here: messages come in, a [`Block`] or the poses go out.

use crate::clock::NodeTime;
use crate::convert;
use crate::msg::{PoseStamped, TFMessage, Time};
use crate::tf::TfBuffer;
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

/// The latest poses and the statistics of all three inputs.
#[derive(Default)]
pub struct Inputs {
    pub wrench: InputStats,
    pub ee: InputStats,
    pub surface: InputStats,
    ee_pose: Option<Isometry3<f64>>,
    surface_pose: Option<Isometry3<f64>>,
    pub tf: TfBuffer,
}

impl Inputs {
    /// A pose message on `~/ee_pose` (`is_ee`) or `~/surface_pose`; the reason
    /// when it is rejected (wrong frame, bad quaternion, non-finite).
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
                    self.ee_pose = Some(iso);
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
                self.tf
                    .insert(&t.header.frame_id, &t.child_frame_id, iso, is_static, now)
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

    /// The poses a sample needs now, or why there are none.
    pub fn poses(
        &self,
        cfg: &Config,
        topics: (&str, &str),
        now: NodeTime,
    ) -> Result<(Isometry3<f64>, Isometry3<f64>), Block> {
        let to = &cfg.timeouts;
        let stale = |input, age, timeout| {
            Block::Fault(FaultKind::Stale {
                input,
                age,
                timeout,
            })
        };
        match cfg.general.pose_source {
            PoseSource::Topics => {
                let ee = self.ee_pose.ok_or_else(|| {
                    Block::Waiting(format!("no end-effector pose yet on {}", topics.0))
                })?;
                let surface = self.surface_pose.ok_or_else(|| {
                    Block::Waiting(format!("no surface pose yet on {}", topics.1))
                })?;
                if let Some(age) = self.ee.age(now).filter(|a| *a > to.ee_pose) {
                    return Err(stale(Input::EePose, age, to.ee_pose));
                }
                if let Some(age) = self.surface.age(now).filter(|a| *a > to.surface_pose) {
                    return Err(stale(Input::SurfacePose, age, to.surface_pose));
                }
                Ok((ee, surface))
            }
            PoseSource::Tf => {
                let f = &cfg.frames;
                let lookup = |target: &str, timeout: f64, input| {
                    let l = self
                        .tf
                        .lookup(&f.base, target)
                        .map_err(|e| Block::Waiting(format!("TF {} -> {target}: {e}", f.base)))?;
                    match l
                        .oldest
                        .map(|t| now.saturating_duration_since(t).as_secs_f64())
                    {
                        Some(age) if age > timeout => Err(stale(input, age, timeout)),
                        _ => Ok(l.pose),
                    }
                };
                let ee = lookup(&f.end_effector, to.ee_pose, Input::EePose)?;
                let surface = lookup(&f.surface, to.surface_pose, Input::SurfacePose)?;
                Ok((ee, surface))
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
    use crate::msg::{Header, Pose};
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
