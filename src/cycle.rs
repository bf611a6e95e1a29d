//! One wrench message through the node's per-sample path, without I/O: the
//! stamp (the receive time when it carries none), the stamp checks, the poses
//! at that stamp or why there are none, and the engine's step or idle output.
//! The event loop and the replay both run it, so a replay runs exactly the
//! node's code on the recorded samples.

use crate::convert;
use crate::inputs::{self, Block, Inputs};
use crate::ros::clock::NodeTime;
use crate::ros::msg::{Time, WrenchStamped};
use crate::ros::tf::At;
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::report::Output;
use compliant_pivot_core::status::{FaultKind, StampProblem};
use nalgebra::Isometry3;

/// How the sample was formed.
#[derive(Debug, Clone, PartialEq)]
pub enum Formed {
    /// The engine stepped on it.
    Stepped,
    /// An input has not arrived yet: zero twist, no fault.
    Waiting(String),
    /// The stamp or a stale input raised a fault.
    Refused,
}

/// The wrench `w` received at `now` (the node's clock): its stamp and output.
/// The stamp is the receive time when `w` carries none; the poses are
/// `sample_poses`'s, and `step_or_idle` makes the output.
pub fn on_wrench(
    engine: &mut Engine,
    inputs: &mut Inputs,
    pose_topics: (&str, &str),
    w: &WrenchStamped,
    now: NodeTime,
) -> (Time, Output, Formed) {
    inputs.wrench.got(now);
    let stamp = if w.header.stamp.is_zero() {
        now.msg()
    } else {
        w.header.stamp
    };
    let poses = sample_poses(engine, inputs, pose_topics, stamp, now);
    let (out, formed) = step_or_idle(engine, w, stamp, poses);
    (stamp, out, formed)
}

/// The end-effector and surface poses of the sample stamped `stamp`
/// ([`Inputs::poses_at`]), after the stamp's own checks
/// ([`inputs::check_stamp`], `safety.max_stamp_lead`), or why there are none.
fn sample_poses(
    engine: &Engine,
    inputs: &Inputs,
    pose_topics: (&str, &str),
    stamp: Time,
    now: NodeTime,
) -> Result<(Isometry3<f64>, Isometry3<f64>), Block> {
    let cfg = engine.config();
    inputs::check_stamp(stamp, now.msg(), cfg.safety.max_stamp_lead)
        .map_err(Block::Fault)
        .and_then(|_| {
            inputs
                .poses_at(cfg, pose_topics, At::Stamp(stamp), now)
                .map_err(|block| {
                    // A stamp too old for the pose history that is not after
                    // the last sample stepped on: the bad stamp the engine
                    // would name with poses, not a wait.
                    let last = engine.report().stamp;
                    match block {
                        Block::Waiting(_) if stamp.seconds() <= last => {
                            Block::Fault(FaultKind::BadStamp(StampProblem::NotAfterPrevious(
                                last - stamp.seconds(),
                            )))
                        }
                        other => other,
                    }
                })
        })
}

/// The engine's output for the wrench `w` at `stamp` with `poses`: its step
/// (the inputs' freshness events first), its idle output while an input
/// waits, or the fault raised and the idle output.
fn step_or_idle(
    engine: &mut Engine,
    w: &WrenchStamped,
    stamp: Time,
    poses: Result<(Isometry3<f64>, Isometry3<f64>), Block>,
) -> (Output, Formed) {
    match poses {
        Ok((ee_pose, surface_pose)) => {
            let fresh = engine.inputs_fresh();
            let sample = Sample {
                stamp: stamp.seconds(),
                wrench: convert::wrench(&w.wrench),
                ee_pose,
                surface_pose,
            };
            let out = engine.step(&sample);
            let out = Output {
                events: fresh.and(out.events),
                ..out
            };
            (out, Formed::Stepped)
        }
        Err(Block::Waiting(why)) => (engine.idle_output(stamp.seconds()), Formed::Waiting(why)),
        Err(Block::Fault(kind)) => {
            let events = engine.raise_fault(kind);
            let out = Output {
                events,
                ..engine.idle_output(stamp.seconds())
            };
            (out, Formed::Refused)
        }
    }
}
