//! The `~/calibrate` action's side of the node (docs/design.md §11): a goal
//! message to the engine's [`CalibrationRequest`] (zero or empty: the
//! default), the engine's feedback and result to messages, the parameter
//! file of a result (`ros2 param dump`'s layout, [`crate::noise_file`]'s
//! writer) and the one log line of its values. The engine runs and applies
//! the calibration; nothing here does I/O.

use crate::noise_file::{self, Entry};
use crate::ros::msg::{CalibrateFeedback, CalibrateGoal, CalibrateResult, CalibratedValue};
use compliant_pivot_core::calibrate::{
    CalibrationFailure, CalibrationFeedback, CalibrationRequest, CalibrationResult, Estimate,
    Frame, Phase,
};
use compliant_pivot_core::params::{Config, ParamValue};

/// The frame of a grasp quantity in [`CalibratedValue::frame`]: about `k` in
/// the surface plane (design §3).
pub const GRASP_FRAME: &str = "grasp";

/// The engine's request of a goal: every zero (or empty) field the default.
pub fn request_of(g: &CalibrateGoal) -> CalibrationRequest {
    let d = CalibrationRequest::default();
    let or = |v: f64, default: f64| if v == 0.0 { default } else { v };
    CalibrationRequest {
        rotation_angle: or(g.rotation_angle, d.rotation_angle),
        rotation_speed: or(g.rotation_speed, d.rotation_speed),
        settle_time: or(g.settle_time, d.settle_time),
        dwell_time: or(g.dwell_time, d.dwell_time),
        noise_time: or(g.noise_time, d.noise_time),
        approach_speed: or(g.approach_speed, d.approach_speed),
        max_descent: or(g.max_descent, d.max_descent),
        contact_force: or(g.contact_force, d.contact_force),
        force_levels: if g.force_levels.is_empty() {
            d.force_levels.clone()
        } else {
            g.force_levels.clone()
        },
        contact_turn: or(g.contact_turn, d.contact_turn),
        working_force: or(g.working_force, d.working_force),
        press_speed: or(g.press_speed, d.press_speed),
        press_timeout: or(g.press_timeout, d.press_timeout),
        timeout: or(g.timeout, d.timeout),
        ..d
    }
}

/// The feedback message of the engine's feedback.
pub fn feedback_msg(f: &CalibrationFeedback) -> CalibrateFeedback {
    let (phase, index, of, holding) = match f.phase {
        Phase::FreeSpace { index, of, holding } => ("free_space", index, of, holding),
        Phase::Return => ("return", 0, 0, false),
        Phase::Approach => ("approach", 0, 0, false),
        Phase::Excite { index, of, holding } => ("excite", index, of, holding),
        Phase::Release => ("release", 0, 0, false),
        Phase::Done => ("done", 0, 0, false),
    };
    CalibrateFeedback {
        phase: phase.into(),
        index: index as u32,
        of: of as u32,
        holding,
        elapsed: f.elapsed,
        push: f.push,
    }
}

/// The name of a frame: the configured TF frames, [`GRASP_FRAME`], or "".
pub fn frame_name(f: Frame, cfg: &Config) -> String {
    match f {
        Frame::Sensor => cfg.frames.sensor.clone(),
        Frame::EndEffector => cfg.frames.end_effector.clone(),
        Frame::Grasp => GRASP_FRAME.into(),
        Frame::None => String::new(),
    }
}

fn value_of(name: &str, e: &[Estimate], cfg: &Config) -> CalibratedValue {
    CalibratedValue {
        name: name.into(),
        value: e.iter().map(|e| e.value).collect(),
        std: e.iter().map(|e| e.std).collect(),
        frame: e
            .first()
            .map(|e| frame_name(e.frame, cfg))
            .unwrap_or_default(),
    }
}

/// Every value a result measured, with its std and frame, named by the
/// parameter it sets where it sets one.
pub fn values(r: &CalibrationResult, cfg: &Config) -> Vec<CalibratedValue> {
    let mut v = vec![value_of("sensor.tool_mass", &[r.tool_mass], cfg)];
    if let Some(c) = &r.tool_com {
        v.push(value_of("sensor.tool_com", c, cfg));
    }
    v.push(value_of("bias", &r.bias, cfg));
    v.push(CalibratedValue {
        name: "noise_std".into(),
        value: (0..6).map(|i| r.noise.covariance[(i, i)].sqrt()).collect(),
        std: vec![],
        frame: cfg.frames.sensor.clone(),
    });
    v.push(value_of("estimator.theta_0", &[r.theta_0], cfg));
    v.push(value_of("estimator.ks_initial", &[r.ks_secant], cfg));
    v.push(value_of("ks_tangent", &[r.ks_tangent], cfg));
    if let Some(l) = &r.lever {
        v.push(value_of("lever_delta", &[l.delta], cfg));
        v.push(CalibratedValue {
            name: "object_length".into(),
            value: vec![l.length],
            std: vec![],
            frame: GRASP_FRAME.into(),
        });
        if let Some(t) = l.corrected_translation {
            v.push(CalibratedValue {
                name: "sensor.translation".into(),
                value: t.iter().copied().collect(),
                std: vec![],
                frame: cfg.frames.end_effector.clone(),
            });
        }
    }
    v
}

/// What a file parameter's comment says of it.
fn comment_of(name: &str, r: &CalibrationResult) -> Vec<String> {
    let pm = |e: &Estimate, unit: &str| format!("{:.6} +- {:.6} {unit}", e.value, e.std);
    match name {
        "sensor.tool_mass" => match r.tool_com {
            Some(_) => vec![format!("tool mass {}", pm(&r.tool_mass, "kg"))],
            None => vec![format!(
                "no tool: the mass {} is within three std of zero",
                pm(&r.tool_mass, "kg")
            )],
        },
        "sensor.tool_com" => match &r.tool_com {
            Some(c) => vec![format!(
                "centre of mass, sensor frame [m]; std [{:.6}, {:.6}, {:.6}]",
                c[0].std, c[1].std, c[2].std
            )],
            None => vec![],
        },
        "estimator.theta_0" => vec![format!("grasp rest offset {}", pm(&r.theta_0, "rad"))],
        "estimator.ks_initial" => vec![format!(
            "grasp stiffness at the working point (secant) {}; tangent {}",
            pm(&r.ks_secant, "N m/rad"),
            pm(&r.ks_tangent, "N m/rad")
        )],
        "sensor.translation" => vec![
            "read-only at run time: corrected for the next start (lever check)".into(),
            match &r.lever {
                Some(l) => format!("lever error along t {}", pm(&l.delta, "m")),
                None => String::new(),
            },
        ],
        _ => vec![],
    }
}

/// The parameter file of a result for the node `fqn`, calibrated at `stamp`
/// [s, the node's clock]: [`CalibrationResult::file_parameters`].
pub fn render(fqn: &str, stamp: f64, r: &CalibrationResult, cfg: &Config) -> String {
    let header = vec![
        format!(
            "The grasp calibrated by {}'s ~/calibrate at t = {stamp:.3} s (a {:.1} s calibration).",
            fqn, r.duration
        ),
        "Pass it back with: --ros-args --params-file <this file>".into(),
        "The bias is not a parameter (it drifts): the next start tares.".into(),
    ];
    let params: Vec<(&str, ParamValue)> = r.file_parameters();
    let entries: Vec<Entry> = params
        .iter()
        .map(|(name, value)| {
            let mut e = noise_file::noise_entry(name, value, &cfg.frames.sensor);
            e.comment.extend(comment_of(name, r));
            e
        })
        .collect();
    noise_file::render_parameters(fqn, &header, &entries)
}

/// The one log line of a result's values.
pub fn summary(r: &CalibrationResult) -> String {
    let com = match &r.tool_com {
        Some(c) => format!(
            ", centre of mass [{:.4}, {:.4}, {:.4}] m",
            c[0].value, c[1].value, c[2].value
        ),
        None => " (no tool)".into(),
    };
    let lever = match &r.lever {
        Some(l) => format!(
            "; lever error {:.4} +- {:.4} m{}",
            l.delta.value,
            l.delta.std,
            if l.corrected_translation.is_some() {
                " (sensor.translation corrected in the file)"
            } else {
                ""
            }
        ),
        None => String::new(),
    };
    format!(
        "calibrated in {:.1} s: tool mass {:.4} +- {:.4} kg{com}; theta_0 {:.4} +- {:.4} rad; \
         K_s {:.4} +- {:.4} N m/rad (tangent {:.4}{}){lever}; applied",
        r.duration,
        r.tool_mass.value,
        r.tool_mass.std,
        r.theta_0.value,
        r.theta_0.std,
        r.ks_secant.value,
        r.ks_secant.std,
        r.ks_tangent.value,
        if r.stiffening { ", stiffening" } else { "" },
    )
}

/// The result message of how a calibration ended, with its parameter file's
/// text (`fqn`, `stamp` as [`render`]).
pub fn result_msg(
    end: &Result<CalibrationResult, CalibrationFailure>,
    cfg: &Config,
    fqn: &str,
    stamp: f64,
) -> CalibrateResult {
    match end {
        Ok(r) => CalibrateResult {
            success: true,
            message: summary(r),
            values: values(r, cfg),
            parameters: render(fqn, stamp, r, cfg),
        },
        Err(f) => CalibrateResult {
            success: false,
            message: f.to_string(),
            values: vec![],
            parameters: String::new(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::param_file;
    use compliant_pivot_core::calibrate::LeverCheck;
    use compliant_pivot_core::noise::MeasuredNoise;
    use compliant_pivot_core::types::Wrench;
    use nalgebra::{Matrix6, Vector3};

    fn result() -> CalibrationResult {
        let g = |v| Estimate::new(v, 0.001, Frame::Grasp);
        let s = |v| Estimate::new(v, 0.002, Frame::Sensor);
        CalibrationResult {
            duration: 40.0,
            theta_0: g(0.08),
            ks_secant: g(0.3),
            ks_tangent: g(0.31),
            stiffening: false,
            working_deflection: -0.4,
            working_point: (0.02, 0.75, 1.2),
            lever: Some(LeverCheck {
                delta: g(0.03),
                length: 0.12,
                corrected_translation: Some(Vector3::new(-0.22, 0.0, 0.0)),
            }),
            tool_mass: Estimate::new(0.6, 0.003, Frame::None),
            tool_com: Some([s(0.0), s(0.01), s(0.05)]),
            bias: [s(0.1); 6],
            free_space_residual: 1e-4,
            free_space_pivot_bound: 6e-4,
            noise: MeasuredNoise {
                covariance: Matrix6::identity() * 0.0004,
                correlation_time: [0.001; 6],
                bias: Wrench::default(),
                samples: 2000,
                rejected: 0,
                drift: None,
                period: 0.001,
            },
        }
    }

    #[test]
    fn zero_fields_are_the_defaults() {
        let d = CalibrationRequest::default();
        assert_eq!(request_of(&CalibrateGoal::default()), d);
        let g = CalibrateGoal {
            timeout: 90.0,
            force_levels: vec![0.5, 0.9, 1.3],
            contact_turn: 0.2,
            ..Default::default()
        };
        let r = request_of(&g);
        assert_eq!((r.timeout, r.force_levels.len()), (90.0, 3));
        assert_eq!(r.contact_turn, 0.2);
        assert_eq!(r.rotation_angle, d.rotation_angle);
    }

    #[test]
    fn feedback_names_the_phase() {
        let f = feedback_msg(&CalibrationFeedback {
            phase: Phase::Excite {
                index: 2,
                of: 6,
                holding: true,
            },
            elapsed: 20.0,
            push: 0.8,
        });
        assert_eq!(
            (f.phase.as_str(), f.index, f.of, f.holding),
            ("excite", 2, 6, true)
        );
    }

    #[test]
    fn the_values_carry_std_and_frame_and_the_file_reads_back() {
        let cfg = Config::default();
        let r = result();
        let v = values(&r, &cfg);
        let find = |n: &str| {
            v.iter()
                .find(|x| x.name == n)
                .unwrap_or_else(|| panic!("{n}"))
        };
        assert_eq!(find("estimator.theta_0").frame, GRASP_FRAME);
        assert_eq!(find("sensor.tool_com").frame, cfg.frames.sensor);
        assert_eq!(find("sensor.tool_com").std.len(), 3);
        assert_eq!(find("sensor.tool_mass").frame, "");
        assert_eq!(find("bias").value.len(), 6);
        assert_eq!(find("sensor.translation").frame, cfg.frames.end_effector);
        let text = render("/compliant_pivot", 12.0, &r, &cfg);
        let mut back = Config::default();
        let applied = param_file::apply_text(&mut back, &text, "/compliant_pivot").unwrap();
        assert_eq!(applied.set, r.file_parameters().len(), "{text}");
        assert!(applied.warnings.is_empty(), "{applied:?}");
        assert_eq!(back.estimator.theta_0, 0.08);
        assert_eq!(back.estimator.ks_initial, 0.3);
        assert_eq!(back.sensor.tool_mass, 0.6);
        assert_eq!(back.sensor.translation.x, -0.22);
        let msg = result_msg(&Ok(r), &cfg, "/compliant_pivot", 12.0);
        assert!(msg.success && msg.parameters == text && msg.message.contains("theta_0 0.0800"));
    }
}
