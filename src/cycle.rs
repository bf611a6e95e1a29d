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
    let cfg = engine.config();
    let poses = inputs::check_stamp(stamp, now.msg(), cfg.safety.max_stamp_lead)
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
        });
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
            (stamp, out, Formed::Stepped)
        }
        Err(Block::Waiting(why)) => (
            stamp,
            engine.idle_output(stamp.seconds()),
            Formed::Waiting(why),
        ),
        Err(Block::Fault(kind)) => {
            let events = engine.raise_fault(kind);
            let out = Output {
                events,
                ..engine.idle_output(stamp.seconds())
            };
            (stamp, out, Formed::Refused)
        }
    }
}
