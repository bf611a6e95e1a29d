//! The estimator's status: its health, state, tare and noise adaptation,
//! and the worst of its problems; the log line of an inconsistency.

use super::{Snapshot, kv};
use crate::convert::fin;
use crate::ros::msg::{DiagnosticStatus, KeyValue};
use compliant_pivot_core::noise::{MeasuredNoise, NoiseError};
use compliant_pivot_core::params::Config;
use compliant_pivot_core::report::Health;
use compliant_pivot_core::status::UpdateStatus;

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

/// The estimator's status: its values (`estimator_values`) and level
/// (`estimator_level`).
pub(super) fn status(s: &Snapshot) -> DiagnosticStatus {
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
    } else if r.update == UpdateStatus::Calibrating {
        (
            DiagnosticStatus::OK,
            "idle while a calibration runs".to_string(),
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
