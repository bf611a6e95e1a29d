//! The resolved names of the node's interface (topics, services, the
//! action), for endpoints, the log and diagnostics, and the start-up line
//! that names them.

use crate::ros::args::Names;
use crate::ros::context::{domain_id, localhost_only};
use compliant_pivot_core::params::{Config, PoseSource};

/// The resolved names of the node's interface, for endpoints, the log and diagnostics.
#[derive(Debug, Clone)]
pub struct Topics {
    pub wrench: String,
    pub ee_pose: String,
    pub surface_pose: String,
    pub tf: String,
    pub tf_static: String,
    pub clock: String,
    pub cmd_twist: String,
    pub object_pose: String,
    pub contact_wrench: String,
    pub state: String,
    pub markers: String,
    pub diagnostics: String,
    pub manipulate: String,
    pub calibrate: String,
    pub tare: String,
    pub stop: String,
}

impl Topics {
    pub fn resolve(names: &Names) -> Result<Topics, String> {
        let r = |n: &str| names.resolve(n);
        Ok(Topics {
            wrench: r("~/wrench")?,
            ee_pose: r("~/ee_pose")?,
            surface_pose: r("~/surface_pose")?,
            tf: r("/tf")?,
            tf_static: r("/tf_static")?,
            clock: r("/clock")?,
            cmd_twist: r("~/cmd_twist")?,
            object_pose: r("~/object_pose")?,
            contact_wrench: r("~/contact_wrench")?,
            state: r("~/state")?,
            markers: r("~/markers")?,
            diagnostics: r("/diagnostics")?,
            manipulate: r("~/manipulate")?,
            calibrate: r("~/calibrate")?,
            tare: r("~/tare")?,
            stop: r("~/stop")?,
        })
    }
}

/// One line for the start-up log: the node, its domain and its interface.
pub fn describe(names: &Names, t: &Topics, c: &Config) -> String {
    let poses = match c.general.pose_source {
        PoseSource::Topics => format!(
            "ee_pose <- {}, surface_pose <- {}",
            t.ee_pose, t.surface_pose
        ),
        PoseSource::Tf => format!(
            "poses from {} + {} ({} -> {}, {} -> {})",
            t.tf,
            t.tf_static,
            c.frames.base,
            c.frames.end_effector,
            c.frames.base,
            c.frames.surface
        ),
    };
    format!(
        "node {} on domain {}{}: wrench <- {}, {poses}; cmd_twist -> {}, state -> {}, actions {} {}, services {} {}",
        names.fqn(),
        domain_id().unwrap_or(0),
        if localhost_only() {
            " (loopback only)"
        } else {
            ""
        },
        t.wrench,
        t.cmd_twist,
        t.state,
        t.manipulate,
        t.calibrate,
        t.tare,
        t.stop
    )
}
