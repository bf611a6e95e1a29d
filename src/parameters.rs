//! The node's parameters as the ROS 2 plumbing sees them: the engine's
//! [`Config`] is what parameter files are applied to
//! ([`ros::param_file`](crate::ros::param_file)), and the [`Engine`] is the
//! store the parameter services serve
//! ([`ros::param_service`](crate::ros::param_service)): every
//! [`PARAMS`](params::PARAMS) entry described with its documentation and
//! run-time flag, a set validated by the configuration and refused while it
//! cannot apply (`use_sim_time` during a goal or a tare), then made through
//! [`Engine::set_parameter`].

use crate::ros::{param_file, param_service};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::{self, Check, Config, ParamError, ParamValue};
use ros2_client::parameters::raw;

impl param_file::Parameters for Config {
    type Error = ParamError;

    fn declares(&self, name: &str) -> bool {
        params::find(name).is_some()
    }

    fn set_many(&mut self, items: &[(String, ParamValue)]) -> Result<(), ParamError> {
        Config::set_many(self, items)
    }

    fn file_error(file: &str, reason: String) -> ParamError {
        ParamError::File {
            file: file.to_string(),
            reason,
        }
    }
}

impl param_service::ParameterStore for Engine {
    type Draft = Config;

    fn names(&self) -> impl Iterator<Item = &str> {
        params::PARAMS.iter().map(|p| p.name)
    }

    fn get(&self, name: &str) -> Option<ParamValue> {
        self.config().get(name)
    }

    fn type_of(&self, name: &str) -> Option<u8> {
        params::find(name).map(|p| p.kind as u8)
    }

    fn describe(&self, name: &str) -> raw::ParameterDescriptor {
        describe(name)
    }

    fn draft(&self) -> Config {
        self.config().clone()
    }

    fn check(&self, draft: &mut Config, name: &str, value: &ParamValue) -> Result<(), String> {
        draft
            .set_at_runtime(name, value)
            .map_err(|e| e.to_string())?;
        refused_now(self, name, value)
    }

    fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), String> {
        self.set_parameter(name, value).map_err(|e| e.to_string())
    }
}

/// Why a change of `use_sim_time` is refused now, if it is: during a goal or
/// a tare the node's clock would jump under them (input ages, timeouts,
/// rates; docs/ros2.md, "Simulated time").
fn clock_change_refusal(goal_active: bool, taring: bool) -> Option<String> {
    let why = if goal_active {
        "a goal is active (cancel it or call ~/stop first)"
    } else if taring {
        "a tare is measuring (set it after the tare's end)"
    } else {
        return None;
    };
    Some(format!(
        "use_sim_time cannot change while {why}: the node's clock would jump under it"
    ))
}

/// `name := value` is refused now (not by its declaration): a change of
/// `use_sim_time` during a goal or a tare. Setting the value it has is no change.
fn refused_now(engine: &Engine, name: &str, value: &ParamValue) -> Result<(), String> {
    if name != "use_sim_time" || engine.config().get(name).as_ref() == Some(value) {
        return Ok(());
    }
    match clock_change_refusal(engine.active_goal().is_some(), engine.taring()) {
        Some(why) => Err(why),
        None => Ok(()),
    }
}

/// The `rcl_interfaces` descriptor of the parameter `name`, from its declaration.
fn describe(name: &str) -> raw::ParameterDescriptor {
    let Some(p) = params::find(name) else {
        return raw::ParameterDescriptor {
            name: name.into(),
            r#type: raw::ParameterType::NOT_SET,
            description: "unknown parameter".into(),
            additional_constraints: String::new(),
            read_only: true,
            dynamic_typing: false,
            floating_point_range: vec![],
            integer_range: vec![],
        };
    };
    let range = p.check.range();
    let integer = p.kind == params::ParamKind::Integer;
    let mut constraints = p.domain();
    if let Check::OneOf(set) = p.check {
        constraints = format!("one of {set:?}");
    }
    raw::ParameterDescriptor {
        name: name.into(),
        r#type: p.kind as u8,
        description: p.doc(),
        additional_constraints: if p.runtime {
            format!("{constraints}; validated on set, a bad value is refused with the reason")
        } else {
            format!(
                "{constraints}; read-only at run time: set it in the parameter file or with -p and restart"
            )
        },
        read_only: !p.runtime,
        dynamic_typing: false,
        floating_point_range: match range {
            Some((lo, hi)) if !integer => vec![raw::FloatingPointRange {
                from_value: lo,
                to_value: hi,
                step: 0.0,
            }],
            _ => vec![],
        },
        integer_range: match range {
            Some((lo, hi)) if integer => vec![raw::IntegerRange {
                from_value: lo as i64,
                to_value: hi as i64,
                step: 1,
            }],
            _ => vec![],
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use param_service::ParameterStore;

    #[test]
    fn every_declared_parameter_is_served() {
        let engine = Engine::new(Config::default());
        let names: Vec<&str> = engine.names().collect();
        assert!(names.contains(&"controller.regulation_gains"));
        assert!(names.contains(&"use_sim_time"));
        assert_eq!(names.len(), params::PARAMS.len());
        assert_eq!(
            engine.type_of("use_sim_time"),
            Some(raw::ParameterType::BOOL)
        );
        assert_eq!(engine.type_of("nope"), None);
    }

    #[test]
    fn describe_marks_read_only_and_carries_the_declared_ranges() {
        let d = describe("frames.base");
        assert!(d.read_only && d.r#type == raw::ParameterType::STRING && !d.description.is_empty());
        let d = describe("controller.regulation_gains");
        assert!(!d.read_only && d.r#type == raw::ParameterType::DOUBLE_ARRAY);
        assert_eq!(d.floating_point_range.len(), 1);
        assert_eq!(d.floating_point_range[0].to_value, 100.0);
        let d = describe("sensor.tare_time");
        assert!(!d.read_only && d.r#type == raw::ParameterType::DOUBLE);
        assert_eq!(d.floating_point_range.len(), 1);
        assert_eq!(d.floating_point_range[0].from_value, 1e-3);
        assert_eq!(d.floating_point_range[0].to_value, 60.0);
        assert!(d.integer_range.is_empty());
        let d = describe("use_sim_time");
        assert!(!d.read_only && d.r#type == raw::ParameterType::BOOL);
        assert_eq!(describe("nope").r#type, raw::ParameterType::NOT_SET);
    }

    #[test]
    fn use_sim_time_changes_only_outside_goals_and_tares() {
        assert_eq!(clock_change_refusal(false, false), None);
        let goal = clock_change_refusal(true, false).unwrap();
        assert!(
            goal.contains("a goal is active") && goal.contains("clock would jump"),
            "{goal}"
        );
        let tare = clock_change_refusal(false, true).unwrap();
        assert!(tare.contains("a tare is measuring"), "{tare}");
        // Idle: a change passes; the value it has passes always.
        let engine = Engine::new(Config::default());
        assert!(refused_now(&engine, "use_sim_time", &ParamValue::Bool(true)).is_ok());
        assert!(refused_now(&engine, "use_sim_time", &ParamValue::Bool(false)).is_ok());
        assert!(refused_now(&engine, "approach.speed", &ParamValue::Double(0.02)).is_ok());
    }

    #[test]
    fn check_refuses_with_reasons() {
        let engine = Engine::new(Config::default());
        let mut cfg = Config::default();
        let mut check = |name: &str, v: ParamValue| engine.check(&mut cfg, name, &v);
        assert!(
            check(
                "controller.regulation_gains",
                ParamValue::DoubleArray(vec![-1.0, 1.0, 0.7])
            )
            .is_err()
        );
        assert!(
            check("frames.base", ParamValue::String("odom".into()))
                .unwrap_err()
                .contains("read-only")
        );
        // A type change is refused, as rcl refuses it.
        assert!(
            check(
                "controller.regulation_gains",
                ParamValue::IntegerArray(vec![2, 2, 1])
            )
            .unwrap_err()
            .contains("type double_array, not integer_array")
        );
        assert!(check("use_sim_time", ParamValue::Bool(true)).is_ok());
        let good = ParamValue::DoubleArray(vec![2.0, 2.0, 1.0]);
        assert!(check("controller.regulation_gains", good).is_ok());
        assert!(cfg.general.use_sim_time);
        assert_eq!(
            cfg.controller.regulation_gains,
            nalgebra::Vector3::new(2.0, 2.0, 1.0)
        );
    }
}
