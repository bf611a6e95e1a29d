//! `/diagnostics`: three statuses (inputs, estimator, controller) built from
//! a [`Snapshot`] of the node. A pure function, tested without DDS.

use crate::convert::fin;
use crate::inputs::{InputStats, Inputs};
use crate::ros::clock::NodeTime;
use crate::ros::msg::*;
use crate::sample_time::Summary;
use crate::topics::Topics;
use compliant_pivot_core::modes::Mode;
use compliant_pivot_core::noise::{MeasuredNoise, NoiseError};
use compliant_pivot_core::params::{Config, PoseSource};
use compliant_pivot_core::report::{Health, Report};
use compliant_pivot_core::status::FaultKind;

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

/// What an inconsistent estimator means, for the diagnostics' key-value.
pub const INCONSISTENT_MEANING: &str =
    "the measurement noise is larger than measured at tare; the filter has scaled it";

/// The estimator status's message while inconsistent and not saturated.
pub fn inconsistent_message(h: &Health) -> String {
    format!(
        "estimator inconsistent: noise adapted x{:.2} / x{:.2}",
        h.noise_scale[0], h.noise_scale[1]
    )
}

/// The log line when the estimator turns inconsistent: the statistic and the scale.
pub fn inconsistency_line(h: &Health, cfg: &Config) -> String {
    let max = cfg.estimator.noise_scale_max;
    let tail = if h.noise_saturated {
        format!(
            "; at estimator.noise_scale_max ({max}): the measurements contradict the model, a goal is aborted (check the tare, sensor.*, end_effector.*)"
        )
    } else {
        format!("; the scale has room up to estimator.noise_scale_max ({max})")
    };
    format!(
        "estimator inconsistent: the running mean NIS over health.nis_window_time ({} s) is above its chi-square bound (last NIS {:.2}); {}: noise scaled x{:.2} (wrench) / x{:.2} (poses){tail}",
        cfg.health.nis_window_time, h.nis, INCONSISTENT_MEANING, h.noise_scale[0], h.noise_scale[1]
    )
}

/// `[a, b, c]` with `digits` decimals.
fn list(v: &[f64], digits: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.digits$}")).collect();
    format!("[{}]", parts.join(", "))
}

/// The last tare's measured noise as key-values.
fn tare_values(t: &Option<Result<MeasuredNoise, NoiseError>>) -> Vec<KeyValue> {
    match t {
        None => vec![kv("last tare", "none".into())],
        Some(Err(e)) => vec![kv("last tare", format!("failed: {e}"))],
        Some(Ok(n)) => {
            let [force, torque] = crate::services::noise_stds(n);
            let ms: Vec<f64> = n.correlation_time.iter().map(|t| t * 1e3).collect();
            vec![
                kv("last tare", "measured".into()),
                kv("tare noise std force [N]", list(&force, 4)),
                kv("tare noise std torque [N m]", list(&torque, 5)),
                kv(
                    "tare noise correlation time [fx fy fz tx ty tz] [ms]",
                    list(&ms, 2),
                ),
                kv("tare samples", n.samples.to_string()),
                kv("tare outliers rejected", n.rejected.to_string()),
            ]
        }
    }
}

fn kv(k: &str, v: String) -> KeyValue {
    KeyValue {
        key: k.into(),
        value: v,
    }
}

/// A time of the interval [µs], empty without a sample.
fn us(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.2}")).unwrap_or_default()
}

fn age(i: &InputStats, now: NodeTime) -> String {
    i.age(now)
        .map(|a| format!("{:.1}", a * 1e3))
        .unwrap_or_else(|| "never".into())
}

/// The diagnostics message of `s`.
pub fn diagnostics(s: &Snapshot) -> DiagnosticArray {
    DiagnosticArray {
        header: Header {
            stamp: s.stamp,
            frame_id: Default::default(),
        },
        status: vec![inputs(s), estimator(s), controller(s)],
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

/// The inputs' status: their values (`input_values`) and level
/// (`inputs_level`).
fn inputs(s: &Snapshot) -> DiagnosticStatus {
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

fn estimator(s: &Snapshot) -> DiagnosticStatus {
    let h = &s.health;
    let last_skip = h.last_skip.map(|u| u.to_string()).unwrap_or_default();
    let problems = h.problems.names().collect::<Vec<_>>().join(", ");
    let geometry = h.geometry.map(|g| g.to_string());
    let values = estimator_values(s, &last_skip, &problems, geometry.as_deref());
    let (level, message) = estimator_level(s, &last_skip, &problems, geometry);
    DiagnosticStatus {
        level,
        name: format!("{}: estimator", s.fqn),
        message,
        hardware_id: s.cfg.frames.sensor.clone(),
        values,
    }
}

/// The estimator's values: its health, state, tare and noise adaptation.
fn estimator_values(
    s: &Snapshot,
    last_skip: &str,
    problems: &str,
    geometry: Option<&str>,
) -> Vec<KeyValue> {
    let (h, r) = (&s.health, s.report);
    let mut bad = 0;
    let mut values = vec![
        kv("covariance positive definite", h.covariance_ok.to_string()),
        kv("NIS (last update)", format!("{:.3}", fin(h.nis, &mut bad))),
        kv("innovation", format!("{:?}", r.innovation)),
        kv("updates applied", h.updates.to_string()),
        kv("updates skipped", h.skipped.to_string()),
        kv("last skip", last_skip.to_string()),
        kv(
            "health problems",
            if problems.is_empty() {
                "none".into()
            } else {
                problems.to_string()
            },
        ),
        kv("re-initialisations", h.reinitialisations.to_string()),
        kv("first-contact check", geometry.unwrap_or("ok").to_string()),
        kv("initialised", r.initialised.to_string()),
        kv("estimator state", r.lifecycle.to_string()),
        kv("in contact", r.in_contact.to_string()),
        kv("adapting Ks", r.adapting.to_string()),
        kv("k_s [N m/rad]", format!("{:.4}", fin(r.k_s, &mut bad))),
        kv("tared", h.tared.to_string()),
        kv(
            "tare bias force [N]",
            format!(
                "[{:.3}, {:.3}, {:.3}]",
                h.tare_bias.force.x, h.tare_bias.force.y, h.tare_bias.force.z
            ),
        ),
        kv("noise scale wrench", format!("{:.3}", h.noise_scale[0])),
        kv("noise scale poses", format!("{:.3}", h.noise_scale[1])),
        kv("noise scale saturated", h.noise_saturated.to_string()),
        kv(
            "inconsistent",
            if h.inconsistent {
                INCONSISTENT_MEANING.to_string()
            } else {
                "no".into()
            },
        ),
    ];
    values.extend(tare_values(&s.last_tare));
    values
}

/// The estimator's level and message: the worst of its problems first.
fn estimator_level(
    s: &Snapshot,
    last_skip: &str,
    problems: &str,
    geometry: Option<String>,
) -> (u8, String) {
    let (h, r) = (&s.health, s.report);
    if r.initialised && !h.covariance_ok {
        (
            DiagnosticStatus::ERROR,
            "covariance not positive definite".to_string(),
        )
    } else if let Some(g) = geometry {
        (DiagnosticStatus::ERROR, g)
    } else if h.noise_saturated {
        (
            DiagnosticStatus::ERROR,
            format!(
                "estimator inconsistent: noise adapted x{:.2} / x{:.2}, at estimator.noise_scale_max: the measurements contradict the model",
                h.noise_scale[0], h.noise_scale[1]
            ),
        )
    } else if h.inconsistent {
        (DiagnosticStatus::WARN, inconsistent_message(h))
    } else if !problems.is_empty() {
        (DiagnosticStatus::WARN, format!("health: {problems}"))
    } else if h.last_skip.is_some() && r.in_contact && r.update.is_skip() {
        (
            DiagnosticStatus::WARN,
            format!("update skipped: {last_skip}"),
        )
    } else if r.initialised {
        (DiagnosticStatus::OK, "estimating".to_string())
    } else {
        (
            DiagnosticStatus::OK,
            "not initialised (no contact yet)".to_string(),
        )
    }
}

fn controller(s: &Snapshot) -> DiagnosticStatus {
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

#[cfg(test)]
mod tests {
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
}
