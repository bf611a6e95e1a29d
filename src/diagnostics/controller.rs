//! The controller's status: its mode, goal, command, faults, the twists
//! published and the node's own time per sample.

use super::{Snapshot, kv};
use crate::ros::msg::DiagnosticStatus;

/// A time of the interval [µs], empty without a sample.
fn us(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.2}")).unwrap_or_default()
}

/// The controller's status: a fault is an error, a saturated command a
/// warning.
pub(super) fn status(s: &Snapshot) -> DiagnosticStatus {
    let r = s.report;
    let fault = s.fault.map(|f| f.to_string()).unwrap_or_default();
    let values = vec![
        kv("mode", format!("{:?}", s.mode)),
        kv(
            "active goal",
            s.active_goal.clone().unwrap_or_else(|| "none".into()),
        ),
        kv("saturated", r.saturated.to_string()),
        kv("force guard", r.force_guard.to_string()),
        kv(
            "command [xe_dot, ye_dot, theta_e_dot]",
            format!("{:?}", r.command),
        ),
        kv("fault", fault.clone()),
        kv(
            "last fault",
            s.last_fault.map(|f| f.to_string()).unwrap_or_default(),
        ),
        kv("twists published", s.counters.published_twists.to_string()),
        kv("writes dropped", s.counters.dropped_writes.to_string()),
        kv(
            "non-finite outputs suppressed",
            s.counters.nonfinite_outputs.to_string(),
        ),
        kv(
            "sim-time sync timeouts",
            s.counters.sim_sync_timeouts.to_string(),
        ),
        kv("cmd_twist topic", s.topics.cmd_twist.clone()),
        kv("samples timed", s.sample_time.count.to_string()),
        kv("sample time p50 [us]", us(s.sample_time.p50_us)),
        kv("sample time p99 [us]", us(s.sample_time.p99_us)),
        kv("sample time max [us]", us(s.sample_time.max_us)),
    ];
    let (level, message) = if !fault.is_empty() {
        (DiagnosticStatus::ERROR, fault)
    } else if r.saturated {
        (
            DiagnosticStatus::WARN,
            format!("{:?}, command saturated", s.mode),
        )
    } else {
        (DiagnosticStatus::OK, format!("{:?}", s.mode))
    };
    DiagnosticStatus {
        level,
        name: format!("{}: controller", s.fqn),
        message,
        hardware_id: s.cfg.frames.sensor.clone(),
        values,
    }
}
