//! The inputs' status: the wrench's and the poses' arrival, their source
//! (topics or TF), and whether one is stale or has not come.

use super::{Snapshot, kv};
use crate::inputs::InputStats;
use crate::ros::clock::NodeTime;
use crate::ros::msg::{DiagnosticStatus, KeyValue};
use compliant_pivot_core::params::PoseSource;
use compliant_pivot_core::status::FaultKind;

/// An input's age [ms], `never` before its first sample.
fn age(i: &InputStats, now: NodeTime) -> String {
    i.age(now)
        .map(|a| format!("{:.1}", a * 1e3))
        .unwrap_or_else(|| "never".into())
}

/// The inputs' status: their values (`input_values`) and level
/// (`inputs_level`).
pub(super) fn status(s: &Snapshot) -> DiagnosticStatus {
    let (level, message) = inputs_level(s);
    DiagnosticStatus {
        level,
        name: format!("{}: inputs", s.fqn),
        message,
        hardware_id: s.cfg.frames.sensor.clone(),
        values: input_values(s),
    }
}

/// The inputs' values: the wrench's, where the poses come from, and the
/// pose topics' statistics or the number of TF frames known.
fn input_values(s: &Snapshot) -> Vec<KeyValue> {
    let (c, t, i, now) = (s.cfg, s.topics, s.inputs, s.now);
    let (ee_name, surface_name) = match c.general.pose_source {
        PoseSource::Topics => (t.ee_pose.clone(), t.surface_pose.clone()),
        PoseSource::Tf => (
            format!("TF {} -> {}", c.frames.base, c.frames.end_effector),
            format!("TF {} -> {}", c.frames.base, c.frames.surface),
        ),
    };
    let mut values = vec![
        kv("wrench topic", t.wrench.clone()),
        kv("wrench rate [Hz]", format!("{:.1}", i.wrench.rate)),
        kv("wrench age [ms]", age(&i.wrench, now)),
        kv(
            "wrench timeout [ms]",
            format!("{:.0}", c.timeouts.wrench * 1e3),
        ),
        kv("wrench samples", i.wrench.total.to_string()),
        kv("pose source", c.general.pose_source.to_string()),
        kv("ee_pose source", ee_name),
        kv("surface_pose source", surface_name),
    ];
    match c.general.pose_source {
        PoseSource::Topics => values.extend(pose_topic_values(s)),
        PoseSource::Tf => values.push(kv("TF frames known", i.tf.len().to_string())),
    }
    values
}

/// The pose topics' rates, ages, timeouts and rejections, and the last
/// rejected pose of each (when one was).
fn pose_topic_values(s: &Snapshot) -> Vec<KeyValue> {
    let (c, i, now) = (s.cfg, s.inputs, s.now);
    let mut values = Vec::new();
    for (label, st, timeout) in [
        ("ee_pose", &i.ee, c.timeouts.ee_pose),
        ("surface_pose", &i.surface, c.timeouts.surface_pose),
    ] {
        values.extend([
            kv(&format!("{label} rate [Hz]"), format!("{:.1}", st.rate)),
            kv(&format!("{label} age [ms]"), age(st, now)),
            kv(
                &format!("{label} timeout [ms]"),
                format!("{:.0}", timeout * 1e3),
            ),
            kv(&format!("{label} rejected"), st.rejected.to_string()),
        ]);
    }
    for st in [&i.ee, &i.surface] {
        if !st.last_reject.is_empty() {
            values.push(kv("last rejected pose", st.last_reject.clone()));
        }
    }
    values
}

/// The inputs' level and message: a stale input is an error; waiting for
/// the first wrench, or for a pose, a warning.
fn inputs_level(s: &Snapshot) -> (u8, String) {
    let stale = s.fault.filter(|f| matches!(f, FaultKind::Stale { .. }));
    match (stale, s.inputs.wrench.last, &s.waiting) {
        (Some(f), _, _) => (DiagnosticStatus::ERROR, f.to_string()),
        (None, None, _) => (
            DiagnosticStatus::WARN,
            "waiting for the first wrench sample".to_string(),
        ),
        (None, Some(_), Some(why)) => (DiagnosticStatus::WARN, why.clone()),
        _ => (DiagnosticStatus::OK, "all inputs fresh".to_string()),
    }
}
