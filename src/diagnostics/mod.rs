//! `/diagnostics`: three statuses (inputs, estimator, controller) built from
//! a [`Snapshot`] of the node. A pure function, tested without DDS.
//!
//! One status a file: `inputs.rs`, `estimator.rs`, `controller.rs`; here
//! the [`Snapshot`] they read and the message of all three.

mod controller;
mod estimator;
mod inputs;

use crate::inputs::Inputs;
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use crate::sample_time::Summary;
use crate::topics::Topics;
use compliant_pivot_core::modes::Mode;
use compliant_pivot_core::noise::{MeasuredNoise, NoiseError};
use compliant_pivot_core::params::Config;
use compliant_pivot_core::report::{Health, Report};
use compliant_pivot_core::status::FaultKind;

pub use estimator::{INCONSISTENT_MEANING, inconsistency_line, inconsistent_message};

/// Counters the event loop keeps.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    pub published_twists: u64,
    pub dropped_writes: u64,
    pub nonfinite_outputs: u64,
    /// Under simulated time: wrench waits for their step's clock or poses that timed out.
    pub sim_sync_timeouts: u64,
}

/// What the diagnostics report, gathered by the event loop.
pub struct Snapshot<'a> {
    pub fqn: &'a str,
    pub cfg: &'a Config,
    pub topics: &'a Topics,
    pub inputs: &'a Inputs,
    pub now: NodeTime,
    pub stamp: Time,
    /// Why no sample can be formed, if an input has not arrived.
    pub waiting: Option<String>,
    pub health: Health,
    pub report: &'a Report,
    pub mode: Mode,
    pub fault: Option<FaultKind>,
    pub last_fault: Option<FaultKind>,
    pub active_goal: Option<String>,
    pub counters: Counters,
    /// The node's own time per wrench sample over the interval since the last diagnostics.
    pub sample_time: Summary,
    /// How the last tare ended (`Engine::last_tare`).
    pub last_tare: Option<Result<MeasuredNoise, NoiseError>>,
}

/// One key-value of a status.
fn kv(k: &str, v: String) -> KeyValue {
    KeyValue {
        key: k.into(),
        value: v,
    }
}

/// The diagnostics message of `s`.
pub fn diagnostics(s: &Snapshot) -> DiagnosticArray {
    DiagnosticArray {
        header: Header {
            stamp: s.stamp,
            frame_id: Default::default(),
        },
        status: vec![
            inputs::status(s),
            estimator::status(s),
            controller::status(s),
        ],
    }
}

/// The one status published while the node cannot run at all (simulated
/// time before the first /clock): WARN, with the reason; stamp zero.
pub fn waiting(fqn: &str, hardware_id: &str, why: &str) -> DiagnosticArray {
    DiagnosticArray {
        header: Header::default(),
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: format!("{fqn}: inputs"),
            message: why.to_string(),
            hardware_id: hardware_id.to_string(),
            values: vec![],
        }],
    }
}

#[cfg(test)]
mod tests;
