//! The diagnostics' tests: each status's level, message and values.

use super::*;
use crate::ros::args::{Names, RosArgs};
use compliant_pivot_core::status::Input;

/// The value of `key` in status `status` (0 inputs, 1 estimator, 2 controller).
fn value(d: &DiagnosticArray, status: usize, key: &str) -> String {
    d.status[status]
        .values
        .iter()
        .find(|kv| kv.key == key)
        .map(|kv| kv.value.clone())
        .unwrap_or_else(|| panic!("no key {key}"))
}

/// What a snapshot borrows: the defaults' configuration and names.
struct Fixture {
    cfg: Config,
    topics: Topics,
}

impl Fixture {
    fn new() -> Fixture {
        let names = Names::new("compliant_pivot", "/", &RosArgs::default()).unwrap();
        Fixture {
            cfg: Config::default(),
            topics: Topics::resolve(&names).unwrap(),
        }
    }

    /// An idle node's snapshot at `now`, nothing wrong.
    fn snapshot<'a>(
        &'a self,
        inputs: &'a Inputs,
        report: &'a Report,
        now: NodeTime,
    ) -> Snapshot<'a> {
        Snapshot {
            fqn: "/compliant_pivot",
            cfg: &self.cfg,
            topics: &self.topics,
            inputs,
            now,
            stamp: Time::default(),
            waiting: None,
            health: Health::default(),
            report,
            mode: Mode::Idle,
            fault: None,
            last_fault: None,
            active_goal: None,
            counters: Counters::default(),
            sample_time: Summary::default(),
            last_tare: None,
        }
    }
}

#[test]
fn a_stale_input_is_an_error_in_inputs_and_controller() {
    let f = Fixture::new();
    let mut inputs = Inputs::default();
    let now = NodeTime::from_nanos(1_000_000_000_000);
    inputs.wrench.got(now);
    let report = Report::default();
    let stale = FaultKind::Stale {
        input: Input::Wrench,
        age: 0.2,
        timeout: 0.05,
    };
    let snap = Snapshot {
        mode: Mode::Fault,
        fault: Some(stale),
        last_fault: Some(stale),
        ..f.snapshot(&inputs, &report, now)
    };
    let d = diagnostics(&snap);
    assert_eq!(d.status.len(), 3);
    assert_eq!(d.status[0].level, DiagnosticStatus::ERROR);
    assert!(
        d.status[0].message.contains("wrench stale"),
        "{}",
        d.status[0].message
    );
    assert_eq!(d.status[2].level, DiagnosticStatus::ERROR);
    assert_eq!(d.status[0].name, "/compliant_pivot: inputs");
    let healthy = Snapshot {
        fault: None,
        mode: Mode::Idle,
        ..snap
    };
    let d = diagnostics(&healthy);
    assert_eq!(d.status[0].level, DiagnosticStatus::OK);
    assert_eq!(d.status[2].level, DiagnosticStatus::OK);
}

#[test]
fn health_problems_warn_and_a_failed_first_contact_is_an_error() {
    use compliant_pivot_core::health::{Flags, GeometryProblem};
    let f = Fixture::new();
    let inputs = Inputs::default();
    let report = Report {
        initialised: true,
        ..Report::default()
    };
    let snap = Snapshot {
        health: Health {
            covariance_ok: true,
            problems: Flags(Flags::FORCE | Flags::HEIGHT),
            reinitialisations: 2,
            ..Health::default()
        },
        mode: Mode::Regulate,
        ..f.snapshot(&inputs, &report, NodeTime::from_nanos(1_000_000_000))
    };
    let d = diagnostics(&snap);
    assert_eq!(d.status[1].level, DiagnosticStatus::WARN);
    assert_eq!(
        d.status[1].message,
        "health: force mismatch, height mismatch"
    );
    assert_eq!(
        value(&d, 1, "health problems"),
        "force mismatch, height mismatch"
    );
    assert_eq!(value(&d, 1, "re-initialisations"), "2");
    assert_eq!(value(&d, 1, "first-contact check"), "ok");
    let wrong = Snapshot {
        health: Health {
            covariance_ok: true,
            geometry: Some(GeometryProblem::Lever(-0.05)),
            ..Health::default()
        },
        ..snap
    };
    let d = diagnostics(&wrong);
    assert_eq!(d.status[1].level, DiagnosticStatus::ERROR);
    assert!(
        d.status[1].message.contains("end_effector.angle_axis"),
        "{}",
        d.status[1].message
    );
    assert_eq!(value(&d, 1, "health problems"), "none");
}

#[test]
fn the_sample_time_is_in_the_controller_status_empty_without_samples() {
    let f = Fixture::new();
    let inputs = Inputs::default();
    let report = Report::default();
    let snap = f.snapshot(&inputs, &report, NodeTime::from_nanos(1_000_000_000));
    let d = diagnostics(&snap);
    assert_eq!(value(&d, 2, "samples timed"), "0");
    assert_eq!(value(&d, 2, "sample time p99 [us]"), "");
    let timed = Snapshot {
        sample_time: Summary {
            count: 1000,
            p50_us: Some(12.25),
            p99_us: Some(31.5),
            max_us: Some(140.125),
        },
        ..snap
    };
    let d = diagnostics(&timed);
    assert_eq!(value(&d, 2, "samples timed"), "1000");
    assert_eq!(value(&d, 2, "sample time p50 [us]"), "12.25");
    assert_eq!(value(&d, 2, "sample time p99 [us]"), "31.50");
    assert_eq!(value(&d, 2, "sample time max [us]"), "140.12");
}

#[test]
fn an_inconsistent_estimator_warns_and_a_saturated_one_is_an_error() {
    use compliant_pivot_core::health::Flags;
    let f = Fixture::new();
    let inputs = Inputs::default();
    let report = Report {
        initialised: true,
        ..Report::default()
    };
    let snap = Snapshot {
        health: Health {
            covariance_ok: true,
            problems: Flags(Flags::NIS),
            noise_scale: [3.25, 1.5],
            inconsistent: true,
            ..Health::default()
        },
        mode: Mode::Regulate,
        ..f.snapshot(&inputs, &report, NodeTime::from_nanos(1_000_000_000))
    };
    let d = diagnostics(&snap);
    assert_eq!(d.status[1].level, DiagnosticStatus::WARN);
    assert_eq!(
        d.status[1].message,
        "estimator inconsistent: noise adapted x3.25 / x1.50"
    );
    assert_eq!(value(&d, 1, "inconsistent"), INCONSISTENT_MEANING);
    assert_eq!(value(&d, 1, "noise scale wrench"), "3.250");
    assert_eq!(value(&d, 1, "noise scale poses"), "1.500");
    assert_eq!(value(&d, 1, "noise scale saturated"), "false");
    let line = inconsistency_line(&snap.health, &f.cfg);
    assert!(line.contains("x3.25 (wrench) / x1.50 (poses)"), "{line}");
    assert!(line.contains("NIS"), "{line}");
    let saturated = Snapshot {
        health: Health {
            noise_scale: [20.0, 1.0],
            noise_saturated: true,
            ..snap.health
        },
        ..snap
    };
    let d = diagnostics(&saturated);
    assert_eq!(d.status[1].level, DiagnosticStatus::ERROR);
    assert!(
        d.status[1].message.contains("noise_scale_max"),
        "{}",
        d.status[1].message
    );
    assert_eq!(value(&d, 1, "noise scale saturated"), "true");
    let consistent = Snapshot {
        health: Health {
            covariance_ok: true,
            noise_scale: [1.0, 1.0],
            ..Health::default()
        },
        ..saturated
    };
    let d = diagnostics(&consistent);
    assert_eq!(d.status[1].level, DiagnosticStatus::OK);
    assert_eq!(value(&d, 1, "inconsistent"), "no");
}

#[test]
fn the_last_tares_noise_is_reported() {
    use compliant_pivot_core::types::Wrench;
    let f = Fixture::new();
    let inputs = Inputs::default();
    let report = Report::default();
    let snap = f.snapshot(&inputs, &report, NodeTime::from_nanos(1_000_000_000));
    let d = diagnostics(&snap);
    assert_eq!(value(&d, 1, "last tare"), "none");
    let n = MeasuredNoise {
        bias: Wrench::default(),
        covariance: nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::new(
            0.0169, 0.01, 0.04, 4.9e-5, 1e-4, 2.5e-5,
        )),
        correlation_time: [0.001, 0.001, 0.001, 0.032, 0.032, 0.001],
        period: 0.001,
        samples: 2001,
        rejected: 1,
        drift: None,
    };
    let tared = Snapshot {
        last_tare: Some(Ok(n)),
        ..f.snapshot(&inputs, &report, NodeTime::from_nanos(1_000_000_000))
    };
    let d = diagnostics(&tared);
    assert_eq!(value(&d, 1, "last tare"), "measured");
    assert_eq!(
        value(&d, 1, "tare noise std force [N]"),
        "[0.1300, 0.1000, 0.2000]"
    );
    assert_eq!(
        value(&d, 1, "tare noise std torque [N m]"),
        "[0.00700, 0.01000, 0.00500]"
    );
    assert_eq!(
        value(
            &d,
            1,
            "tare noise correlation time [fx fy fz tx ty tz] [ms]"
        ),
        "[1.00, 1.00, 1.00, 32.00, 32.00, 1.00]"
    );
    assert_eq!(value(&d, 1, "tare outliers rejected"), "1");
    let failed = Snapshot {
        last_tare: Some(Err(NoiseError::NoPeriod)),
        ..f.snapshot(&inputs, &report, NodeTime::from_nanos(1_000_000_000))
    };
    let d = diagnostics(&failed);
    assert!(value(&d, 1, "last tare").starts_with("failed: "));
}
