//! Results as types: why a goal was refused, how it ended, what fault stands,
//! what the last update did. Each has one `Display`, the text the node puts
//! on the wire; nothing here allocates.

use crate::ekf::{EkfError, Skip};
use crate::health::{ForceProblem, GeometryProblem, Problem};
use std::fmt;

/// One of the node's three inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    Wrench,
    EePose,
    SurfacePose,
}

impl fmt::Display for Input {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Input::Wrench => "wrench",
            Input::EePose => "ee_pose",
            Input::SurfacePose => "surface_pose",
        })
    }
}

/// What is wrong with a sample's stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StampProblem {
    /// Not after the previous sample's stamp (repeated or backwards), by this much [s].
    NotAfterPrevious(f64),
    /// Ahead of the node's clock by this much [s], more than `safety.max_stamp_lead`.
    AheadOfClock(f64),
    /// `nanosec` at or above 1e9.
    BadNanoseconds(u32),
}

/// Where the measured grasp left the workspace envelope during a goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Envelope {
    /// Tangent coordinate [m] outside `safety.x_range`.
    Tangent(f64),
    /// Height above the surface [m] outside `safety.height_range`.
    Height(f64),
    /// `|theta_e|` [rad] above `safety.max_angle`.
    Angle(f64),
}

/// What stops the robot until it is gone. A fault aborts the active goal and
/// holds a zero twist; new goals are refused while it stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// A sample with a NaN or infinite number (wrench, pose or stamp).
    NonFiniteInput,
    /// The pipeline produced a non-finite command.
    NonFiniteCommand,
    /// An input older than its timeout [s].
    Stale {
        input: Input,
        age: f64,
        timeout: f64,
    },
    /// Force [N] or torque [N m] at the sensor above `safety.max_force` / `max_torque`.
    ForceLimit { force: f64, torque: f64 },
    /// A pose moved more between two samples than `safety.max_*_jump` allows.
    PoseJump {
        input: Input,
        distance: f64,
        angle: f64,
    },
    /// A pose with a coordinate beyond `safety.max_distance` [m]: finite, but absurd.
    FarAway { input: Input, distance: f64 },
    /// A wrench stamp that cannot be used.
    BadStamp(StampProblem),
    /// The measured grasp left the envelope during a goal.
    Workspace(Envelope),
    /// A message of this input was refused (wrong frame, bad quaternion, NaN).
    RejectedInput(Input),
    /// A health problem of the estimate stood for `health.persist_time`.
    Estimator(Problem),
}

impl FaultKind {
    /// Cleared by the next sample that is good: a fault of one sample, not of a stream.
    pub fn of_one_sample(&self) -> bool {
        !matches!(self, FaultKind::Stale { .. })
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultKind::NonFiniteInput => write!(f, "non-finite input (wrench, pose or stamp)"),
            FaultKind::NonFiniteCommand => write!(f, "non-finite command"),
            FaultKind::Stale {
                input,
                age,
                timeout,
            } => write!(
                f,
                "{input} stale: last {:.0} ms ago (timeouts.{input} {:.0} ms)",
                age * 1e3,
                timeout * 1e3
            ),
            FaultKind::ForceLimit { force, torque } => write!(
                f,
                "force limit: |F| {force:.3e} N, |M| {torque:.3e} N m at the sensor (safety.max_force, safety.max_torque)"
            ),
            FaultKind::PoseJump {
                input,
                distance,
                angle,
            } => write!(
                f,
                "{input} jumped {distance:.3e} m, {angle:.3} rad between samples (safety.max_*_jump)"
            ),
            FaultKind::FarAway { input, distance } => write!(
                f,
                "{input} has a coordinate of {distance:.3e} m in the base frame, beyond safety.max_distance: refused"
            ),
            FaultKind::BadStamp(StampProblem::NotAfterPrevious(d)) => write!(
                f,
                "bad stamp: not after the previous sample ({:.3} ms back)",
                d * 1e3
            ),
            FaultKind::BadStamp(StampProblem::AheadOfClock(d)) => write!(
                f,
                "bad stamp: {d:.3} s ahead of the node's clock (safety.max_stamp_lead)"
            ),
            FaultKind::BadStamp(StampProblem::BadNanoseconds(n)) => {
                write!(f, "bad stamp: nanosec {n} is not below 1e9")
            }
            FaultKind::Workspace(Envelope::Tangent(x)) => {
                write!(f, "workspace: grasp at x {x:.4} m, outside safety.x_range")
            }
            FaultKind::Workspace(Envelope::Height(y)) => write!(
                f,
                "workspace: grasp {y:.4} m above the surface, outside safety.height_range"
            ),
            FaultKind::Workspace(Envelope::Angle(a)) => write!(
                f,
                "workspace: theta_e {a:.3} rad beyond safety.max_angle (a tool not turned that far: check end_effector.angle_axis)"
            ),
            FaultKind::RejectedInput(input) => write!(f, "{input} message rejected"),
            FaultKind::Estimator(p) => write!(f, "{p}"),
        }
    }
}

/// Why a goal was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GoalRefusal {
    /// A target or the duration is NaN or infinite.
    NonFinite,
    DurationNotPositive(f64),
    /// Longer than `safety.max_duration` [s].
    DurationTooLong(f64),
    /// `|theta_d|` at or beyond `safety.max_angle`.
    ThetaOutOfRange(f64),
    /// `x_d` outside `safety.x_range`.
    XOutOfRange(f64),
    /// `f_d >= 0` (the object must push on the surface) or beyond `safety.max_force`.
    ForceOutOfRange(f64),
    Faulted(FaultKind),
    /// Another goal is active.
    Busy,
    /// No sample formed yet (wrench and both poses).
    NoMeasurement,
    /// Not in contact, and no approach asked.
    NotInContact,
    /// In contact, but the first-contact check failed (health::check_first_contact).
    Geometry(GeometryProblem),
}

impl fmt::Display for GoalRefusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GoalRefusal::NonFinite => write!(f, "targets and duration must be finite"),
            GoalRefusal::DurationNotPositive(d) => write!(f, "duration {d} s must be positive"),
            GoalRefusal::DurationTooLong(d) => {
                write!(f, "duration {d} s is longer than safety.max_duration")
            }
            GoalRefusal::ThetaOutOfRange(t) => {
                write!(f, "theta_d {t} rad is beyond safety.max_angle")
            }
            GoalRefusal::XOutOfRange(x) => write!(f, "x_d {x} m is outside safety.x_range"),
            GoalRefusal::ForceOutOfRange(fd) => write!(
                f,
                "f_d {fd} N must be negative (the object pushes on the surface) and within safety.max_force"
            ),
            GoalRefusal::Faulted(k) => write!(f, "faulted: {k}"),
            GoalRefusal::Busy => write!(f, "a goal is already active; cancel it first"),
            GoalRefusal::NoMeasurement => write!(
                f,
                "no measurement yet (wrench, end-effector and surface poses)"
            ),
            GoalRefusal::NotInContact => write!(f, "not in contact and approach not asked"),
            GoalRefusal::Geometry(p) => write!(f, "{p}"),
        }
    }
}

/// Why `~/tare` was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TareRefusal {
    GoalActive,
    NoSample,
    /// In contact, with the measured normal force [N].
    InContact(f64),
}

impl fmt::Display for TareRefusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TareRefusal::GoalActive => write!(f, "a goal is active"),
            TareRefusal::NoSample => write!(f, "no wrench sample yet"),
            TareRefusal::InContact(fey) => write!(
                f,
                "in contact (f_e = {fey:.2} N): lift the object before taring"
            ),
        }
    }
}

/// Why a goal ended without success.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AbortReason {
    Fault(FaultKind),
    ContactLost,
    /// No contact within `approach.timeout` [s].
    ApproachTimeout(f64),
    /// The first-contact check failed (health::check_first_contact).
    Geometry(GeometryProblem),
    /// The measured force contradicts the configuration (health::force).
    Force(ForceProblem),
    /// `~/stop`.
    Stopped,
    Cancelled,
    ShuttingDown,
    /// A calibration failed one of its own checks (nothing changed); which
    /// one is `Engine::last_calibration`'s (a payload here would make
    /// `status` and `calibrate` import each other).
    Calibration,
}

/// How a goal ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GoalOutcome {
    /// The duration elapsed [s], with the final task error `[x_c, theta_c, f_c]`.
    Succeeded {
        after: f64,
        error: [f64; 3],
    },
    Aborted(AbortReason),
}

impl GoalOutcome {
    pub fn success(&self) -> bool {
        matches!(self, GoalOutcome::Succeeded { .. })
    }
}

impl fmt::Display for GoalOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GoalOutcome::Succeeded { after, error: e } => write!(
                f,
                "done after {after:.2} s: error x_c {:.4} m, theta_c {:.4} rad, f_c {:.3} N",
                e[0], e[1], e[2]
            ),
            GoalOutcome::Aborted(AbortReason::Fault(k)) => write!(f, "aborted: {k}"),
            GoalOutcome::Aborted(AbortReason::ContactLost) => write!(f, "contact lost"),
            GoalOutcome::Aborted(AbortReason::ApproachTimeout(t)) => {
                write!(f, "approach: no contact within {t} s")
            }
            GoalOutcome::Aborted(AbortReason::Geometry(p)) => write!(f, "aborted: {p}"),
            GoalOutcome::Aborted(AbortReason::Force(p)) => write!(f, "aborted: {p}"),
            GoalOutcome::Aborted(AbortReason::Stopped) => write!(f, "stopped by ~/stop"),
            GoalOutcome::Aborted(AbortReason::Cancelled) => write!(f, "cancelled"),
            GoalOutcome::Aborted(AbortReason::ShuttingDown) => write!(f, "node shutting down"),
            GoalOutcome::Aborted(AbortReason::Calibration) => {
                write!(f, "calibration failed its own checks; nothing changed")
            }
        }
    }
}

/// What the estimator did with the last sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum UpdateStatus {
    #[default]
    NoSample,
    Applied,
    /// Not initialised and `|fey|` below `init_force`.
    WaitingForContact,
    /// Averaging in-contact samples for the initial estimate.
    Initialising {
        count: usize,
        of: usize,
    },
    Initialised,
    /// The initialisation could not use the mean measurement.
    InitialisationFailed(Skip),
    Skipped(Skip),
    /// A prediction or update refused (state kept).
    Rejected(EkfError),
    /// The first sample after a gap longer than `estimator.max_dt`.
    AfterGap,
    /// The stamp is not after the previous sample's.
    StampNotAfterPrevious,
    /// `health.max_skips` updates skipped in a row: the filter was
    /// initialised again from this sample's measurement.
    Reinitialised(u64),
    /// A calibration runs: it measures the compensation the measurements are
    /// formed with, so the estimator waits (docs/design.md §11).
    Calibrating,
}

impl UpdateStatus {
    /// The update was not applied (for the skip counter).
    pub fn is_skip(&self) -> bool {
        !matches!(
            self,
            UpdateStatus::Applied
                | UpdateStatus::Initialised
                | UpdateStatus::NoSample
                | UpdateStatus::Reinitialised(_)
                | UpdateStatus::Calibrating
        )
    }
}

impl fmt::Display for UpdateStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UpdateStatus::NoSample => write!(f, "no sample yet"),
            UpdateStatus::Applied => write!(f, "applied"),
            UpdateStatus::WaitingForContact => write!(f, "skipped: not initialised (no contact)"),
            UpdateStatus::Initialising { count, of } => {
                write!(f, "skipped: initialising ({count}/{of})")
            }
            UpdateStatus::Initialised => write!(f, "initialised"),
            UpdateStatus::InitialisationFailed(s) => write!(f, "{s}"),
            UpdateStatus::Skipped(s) => write!(f, "{s}"),
            UpdateStatus::Rejected(e) => write!(f, "rejected: {e}"),
            UpdateStatus::AfterGap => write!(f, "skipped: first sample after a gap"),
            UpdateStatus::StampNotAfterPrevious => {
                write!(f, "skipped: stamp not after the previous sample")
            }
            UpdateStatus::Reinitialised(n) => {
                write!(
                    f,
                    "re-initialised from the measurement after {n} skipped updates"
                )
            }
            UpdateStatus::Calibrating => write!(f, "idle: a calibration runs"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_stale_input_outlives_its_sample() {
        let stale = FaultKind::Stale {
            input: Input::Wrench,
            age: 0.5,
            timeout: 0.1,
        };
        assert!(!stale.of_one_sample());
        for f in [
            FaultKind::NonFiniteInput,
            FaultKind::NonFiniteCommand,
            FaultKind::ForceLimit {
                force: 40.0,
                torque: 0.0,
            },
            FaultKind::RejectedInput(Input::EePose),
        ] {
            assert!(f.of_one_sample(), "{f:?}");
        }
    }

    #[test]
    fn only_a_success_is_a_success() {
        let ok = GoalOutcome::Succeeded {
            after: 1.0,
            error: [0.0; 3],
        };
        assert!(ok.success());
        assert!(!GoalOutcome::Aborted(AbortReason::Cancelled).success());
        assert!(!GoalOutcome::Aborted(AbortReason::ContactLost).success());
    }

    #[test]
    fn applied_initialised_and_no_sample_are_not_skips() {
        for s in [
            UpdateStatus::Applied,
            UpdateStatus::Initialised,
            UpdateStatus::NoSample,
            UpdateStatus::Calibrating,
        ] {
            assert!(!s.is_skip(), "{s:?}");
        }
        for s in [
            UpdateStatus::WaitingForContact,
            UpdateStatus::Initialising { count: 1, of: 2 },
            UpdateStatus::Skipped(Skip::NoContact),
            UpdateStatus::Rejected(EkfError::NotPositiveDefinite),
            UpdateStatus::AfterGap,
            UpdateStatus::StampNotAfterPrevious,
        ] {
            assert!(s.is_skip(), "{s:?}");
        }
    }
}
