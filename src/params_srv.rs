//! The six `rcl_interfaces` parameter services, served by the node itself
//! rather than by ros2-client's Spinner: ros2-client 0.12 answers
//! `describe_parameters` with "(description missing, not implemented)" and
//! `read_only: false` for everything, and keeps its own value store; here the
//! engine's [`Config`](compliant_pivot_core::params::Config) is the store, every
//! [`PARAMS`](compliant_pivot_core::params::PARAMS) entry is described with its
//! documentation and run-time flag, and a set goes through
//! [`Engine::set_parameter`] (validated; read-only and bad values refused with
//! the reason; nothing changes on error). Changes are announced on
//! `/parameter_events`.
//!
//! Large replies (an unfiltered `list_parameters`, `ros2 param dump`) span
//! several datagrams; RustDDS 0.15.1 wrote such fragmented samples with a
//! malformed inline QoS, which Fast DDS drops, so the crate is patched in
//! `vendor/rustdds` (see its PATCHED.md).

use crate::ros::args::Names;
use crate::ros::replies::{Gate, Pending};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::{self, Check, ParamValue};
use log::{info, warn};
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::*;
use ros2_client::{Name, Node, Publisher, QosProfile, Server, ServiceMapping, ServiceTypeName};
use std::io;

type Srv<Q, P> = Server<Q, P>;

pub struct ParamServices {
    pub get: Srv<GetParametersRequest, GetParametersResponse>,
    pub get_types: Srv<GetParameterTypesRequest, GetParameterTypesResponse>,
    pub set: Srv<SetParametersRequest, SetParametersResponse>,
    pub set_atomically: Srv<SetParametersRequest, SetParametersAtomicallyResponse>,
    pub list: Srv<ListParametersRequest, ListParametersResponse>,
    pub describe: Srv<DescribeParametersRequest, DescribeParametersResponse>,
    events: std::sync::Arc<Publisher<raw::ParameterEvent>>,
    fqn: String,
    r_get: Pending<GetParametersResponse>,
    r_get_types: Pending<GetParameterTypesResponse>,
    r_set: Pending<SetParametersResponse>,
    r_set_atomically: Pending<SetParametersAtomicallyResponse>,
    r_list: Pending<ListParametersResponse>,
    r_describe: Pending<DescribeParametersResponse>,
}

fn to_raw(v: &ParamValue) -> raw::ParameterValue {
    let p = match v {
        ParamValue::Bool(b) => ros2_client::ParameterValue::Boolean(*b),
        ParamValue::Integer(i) => ros2_client::ParameterValue::Integer(*i),
        ParamValue::Double(x) => ros2_client::ParameterValue::Double(*x),
        ParamValue::String(s) => ros2_client::ParameterValue::String(s.clone()),
        ParamValue::DoubleArray(a) => ros2_client::ParameterValue::DoubleArray(a.clone()),
        ParamValue::IntegerArray(a) => ros2_client::ParameterValue::IntegerArray(a.clone()),
    };
    p.into()
}

fn from_raw(v: raw::ParameterValue) -> Result<ParamValue, String> {
    use ros2_client::ParameterValue as P;
    match P::from(v) {
        P::Boolean(b) => Ok(ParamValue::Bool(b)),
        P::Integer(i) => Ok(ParamValue::Integer(i)),
        P::Double(x) => Ok(ParamValue::Double(x)),
        P::String(s) => Ok(ParamValue::String(s)),
        P::DoubleArray(a) => Ok(ParamValue::DoubleArray(a)),
        P::IntegerArray(a) => Ok(ParamValue::IntegerArray(a)),
        P::NotSet => Err("parameters of this node cannot be undeclared".into()),
        other => Err(format!(
            "unsupported parameter type {:?}",
            other.to_parameter_type()
        )),
    }
}

fn get_value(engine: &Engine, name: &str) -> Option<ParamValue> {
    engine.config().get(name)
}

fn all_names() -> impl Iterator<Item = &'static str> {
    params::PARAMS.iter().map(|p| p.name)
}

/// Check one `(name, value)` against a configuration, applying it there.
fn check(
    cfg: &mut params::Config,
    name: &str,
    value: raw::ParameterValue,
) -> Result<ParamValue, String> {
    let value = from_raw(value).map_err(|e| format!("parameter '{name}': {e}"))?;
    cfg.set_at_runtime(name, &value)
        .map_err(|e| e.to_string())?;
    Ok(value)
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
    if name != "use_sim_time" || get_value(engine, name).as_ref() == Some(value) {
        return Ok(());
    }
    match clock_change_refusal(engine.active_goal().is_some(), engine.taring()) {
        Some(why) => Err(why),
        None => Ok(()),
    }
}

impl ParamServices {
    pub fn new(node: &mut Node, names: &Names) -> Result<ParamServices, String> {
        let qos = QosProfile::publisher_default()
            .history(ros2_client::qos::History::KeepLast { depth: 10 });
        let fqn = names.fqn();
        macro_rules! server {
            ($srv:literal, $ty:literal) => {{
                let name = Name::parse(&format!("{fqn}/{}", $srv))
                    .map_err(|e| format!("{}: {e}", $srv))?;
                node.create_server(
                    ServiceMapping::Enhanced,
                    &name,
                    &ServiceTypeName::new("rcl_interfaces", $ty),
                    qos.clone(),
                    qos.clone(),
                )
                .map_err(|e| format!("creating ~/{}: {e:?}", $srv))?
            }};
        }
        let get = server!("get_parameters", "GetParameters");
        let get_types = server!("get_parameter_types", "GetParameterTypes");
        let set = server!("set_parameters", "SetParameters");
        let set_atomically = server!("set_parameters_atomically", "SetParametersAtomically");
        let list = server!("list_parameters", "ListParameters");
        let describe = server!("describe_parameters", "DescribeParameters");
        // The node's own writer (vendor/ros2-client/PATCHED.md): one per node, rcl's QoS.
        let events = node.parameter_events_publisher();
        Ok(ParamServices {
            get,
            get_types,
            set,
            set_atomically,
            list,
            describe,
            events,
            r_get: Pending::new(&format!("{fqn}/get_parameters")),
            r_get_types: Pending::new(&format!("{fqn}/get_parameter_types")),
            r_set: Pending::new(&format!("{fqn}/set_parameters")),
            r_set_atomically: Pending::new(&format!("{fqn}/set_parameters_atomically")),
            r_list: Pending::new(&format!("{fqn}/list_parameters")),
            r_describe: Pending::new(&format!("{fqn}/describe_parameters")),
            fqn,
        })
    }

    pub fn register(
        &mut self,
        reg: &ros2_client::dds::rustdds::mio1::Registry,
        token: usize,
    ) -> io::Result<()> {
        use ros2_client::dds::rustdds::mio1::{Interest, Token};
        reg.register(&mut self.get, Token(token), Interest::READABLE)?;
        reg.register(&mut self.get_types, Token(token), Interest::READABLE)?;
        reg.register(&mut self.set, Token(token), Interest::READABLE)?;
        reg.register(&mut self.set_atomically, Token(token), Interest::READABLE)?;
        reg.register(&mut self.list, Token(token), Interest::READABLE)?;
        reg.register(&mut self.describe, Token(token), Interest::READABLE)?;
        Ok(())
    }

    /// Announce every parameter (as rclcpp does when parameters are declared).
    pub fn announce(&self, engine: &Engine) {
        let new_parameters = all_names()
            .filter_map(|n| {
                get_value(engine, n).map(|v| raw::Parameter {
                    name: n.into(),
                    value: to_raw(&v),
                })
            })
            .collect();
        self.publish_event(new_parameters, Vec::new());
    }

    /// Announce on `/parameter_events` the parameters `names` as changed,
    /// with the engine's values (what a tare set, as a `ros2 param set`'s
    /// change is announced).
    pub fn announce_changed(&self, engine: &Engine, names: &[&str]) {
        let changed: Vec<raw::Parameter> = names
            .iter()
            .filter_map(|n| {
                get_value(engine, n).map(|v| raw::Parameter {
                    name: (*n).into(),
                    value: to_raw(&v),
                })
            })
            .collect();
        if !changed.is_empty() {
            self.publish_event(Vec::new(), changed);
        }
    }

    fn publish_event(
        &self,
        new_parameters: Vec<raw::Parameter>,
        changed_parameters: Vec<raw::Parameter>,
    ) {
        let ev = raw::ParameterEvent {
            stamp: ros2_client::builtin_interfaces::Time::now(),
            node: self.fqn.clone(),
            new_parameters,
            changed_parameters,
            deleted_parameters: Vec::new(),
        };
        if let Err(e) = self.events.publish(ev) {
            warn!(target: "compliant_pivot", "parameter event not published: {e:?}");
        }
    }

    /// Answer every pending request. Returns the names that changed.
    pub fn serve(&mut self, engine: &mut Engine, gate: &Gate) -> Vec<String> {
        let mut changed = Vec::new();
        self.serve_get(engine, gate);
        self.serve_get_types(gate);
        self.serve_list(gate);
        self.serve_describe(gate);
        self.serve_set(engine, gate, &mut changed);
        self.serve_set_atomically(engine, gate, &mut changed);
        changed
    }

    /// ~/get_parameters: the values of the names asked (unset if unknown).
    fn serve_get(&mut self, engine: &Engine, gate: &Gate) {
        while let Ok(Some((id, req))) = self.get.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| {
                    get_value(engine, n)
                        .map(|v| to_raw(&v))
                        .unwrap_or_else(|| ros2_client::ParameterValue::NotSet.into())
                })
                .collect();
            let resp = GetParametersResponse { values };
            self.r_get
                .reply(gate, id, resp, |id, r| drop(self.get.send_response(id, r)));
        }
    }

    /// ~/get_parameter_types: the types of the names asked.
    fn serve_get_types(&mut self, gate: &Gate) {
        while let Ok(Some((id, req))) = self.get_types.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| {
                    params::find(n)
                        .map(|p| p.kind as u8)
                        .unwrap_or(raw::ParameterType::NOT_SET)
                })
                .collect();
            let resp = GetParameterTypesResponse { values };
            self.r_get_types.reply(gate, id, resp, |id, r| {
                drop(self.get_types.send_response(id, r))
            });
        }
    }

    /// ~/list_parameters: the names under the prefixes asked.
    fn serve_list(&mut self, gate: &Gate) {
        while let Ok(Some((id, req))) = self.list.receive_request() {
            let resp = ListParametersResponse {
                result: list(&req.prefixes, req.depth),
            };
            self.r_list
                .reply(gate, id, resp, |id, r| drop(self.list.send_response(id, r)));
        }
    }

    /// ~/describe_parameters: the descriptors of the names asked.
    fn serve_describe(&mut self, gate: &Gate) {
        while let Ok(Some((id, req))) = self.describe.receive_request() {
            let values = req.names.iter().map(|n| describe(n)).collect();
            let resp = DescribeParametersResponse { values };
            self.r_describe.reply(gate, id, resp, |id, r| {
                drop(self.describe.send_response(id, r))
            });
        }
    }

    /// ~/set_parameters: each parameter set alone; those applied announced
    /// and added to `changed`.
    fn serve_set(&mut self, engine: &mut Engine, gate: &Gate, changed: &mut Vec<String>) {
        while let Ok(Some((id, req))) = self.set.receive_request() {
            let mut results = Vec::new();
            let mut applied = Vec::new();
            for p in req.parameter {
                // Each parameter alone, as rclcpp's set_parameters does.
                let mut next = engine.config().clone();
                let result = check(&mut next, &p.name, p.value.clone())
                    .and_then(|v| refused_now(engine, &p.name, &v).map(|()| v))
                    .and_then(|v| engine.set_parameter(&p.name, &v).map_err(|e| e.to_string()));
                match &result {
                    Ok(()) => {
                        info!(target: "compliant_pivot", "parameter {} set to {}", p.name, get_value(engine, &p.name).map(|v| v.to_string()).unwrap_or_default());
                        applied.push(raw::Parameter {
                            name: p.name.clone(),
                            value: p.value.clone(),
                        });
                        changed.push(p.name.clone());
                    }
                    Err(reason) => {
                        warn!(target: "compliant_pivot", "parameter {} refused: {reason}", p.name)
                    }
                }
                results.push(raw::SetParametersResult::from(result));
            }
            if !applied.is_empty() {
                self.publish_event(Vec::new(), applied);
            }
            let resp = SetParametersResponse { results };
            self.r_set
                .reply(gate, id, resp, |id, r| drop(self.set.send_response(id, r)));
        }
    }

    /// ~/set_parameters_atomically: all or nothing; those applied announced
    /// and added to `changed`.
    fn serve_set_atomically(
        &mut self,
        engine: &mut Engine,
        gate: &Gate,
        changed: &mut Vec<String>,
    ) {
        while let Ok(Some((id, req))) = self.set_atomically.receive_request() {
            // All or nothing: check the whole batch on a copy first.
            let mut next = engine.config().clone();
            let mut checked = Vec::new();
            let mut result = Ok(());
            for p in &req.parameter {
                match check(&mut next, &p.name, p.value.clone())
                    .and_then(|v| refused_now(engine, &p.name, &v).map(|()| v))
                {
                    Ok(v) => checked.push((p.name.clone(), v, p.value.clone())),
                    Err(e) => {
                        result = Err(e);
                        break;
                    }
                }
            }
            if result.is_ok() {
                let mut applied = Vec::new();
                for (name, v, rawv) in checked {
                    if let Err(e) = engine.set_parameter(&name, &v) {
                        // Cannot happen after the check above; report it anyway.
                        result = Err(e.to_string());
                        break;
                    }
                    changed.push(name.clone());
                    applied.push(raw::Parameter { name, value: rawv });
                }
                if !applied.is_empty() {
                    info!(target: "compliant_pivot", "parameters set atomically: {}", changed.join(", "));
                    self.publish_event(Vec::new(), applied);
                }
            } else if let Err(reason) = &result {
                warn!(target: "compliant_pivot", "parameters refused: {reason}");
            }
            let resp = SetParametersAtomicallyResponse {
                result: raw::SetParametersResult::from(result),
            };
            self.r_set_atomically.reply(gate, id, resp, |id, r| {
                drop(self.set_atomically.send_response(id, r))
            });
        }
    }
}

impl ParamServices {
    /// Send the replies whose clients can now hear them.
    pub fn flush(&mut self, gate: &Gate, now: std::time::Instant) {
        self.r_get
            .flush(gate, now, |id, r| drop(self.get.send_response(id, r)));
        self.r_get_types
            .flush(gate, now, |id, r| drop(self.get_types.send_response(id, r)));
        self.r_set
            .flush(gate, now, |id, r| drop(self.set.send_response(id, r)));
        self.r_set_atomically.flush(gate, now, |id, r| {
            drop(self.set_atomically.send_response(id, r))
        });
        self.r_list
            .flush(gate, now, |id, r| drop(self.list.send_response(id, r)));
        self.r_describe
            .flush(gate, now, |id, r| drop(self.describe.send_response(id, r)));
    }

    pub fn pending(&self) -> bool {
        !(self.r_get.is_empty()
            && self.r_get_types.is_empty()
            && self.r_set.is_empty()
            && self.r_set_atomically.is_empty()
            && self.r_list.is_empty()
            && self.r_describe.is_empty())
    }
}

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

/// `ListParameters` with rclcpp's semantics: without prefixes, the names with
/// fewer than `depth` dots (0: all); with prefixes, names equal to or under one.
fn list(prefixes: &[String], depth: u64) -> ListParametersResult {
    let within = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
    let mut result = ListParametersResult {
        names: vec![],
        prefixes: vec![],
    };
    for name in all_names() {
        let take = if prefixes.is_empty() {
            within(name)
        } else {
            prefixes.iter().any(|p| {
                name == p
                    || name
                        .strip_prefix(p.as_str())
                        .and_then(|r| r.strip_prefix('.'))
                        .is_some_and(|r| within(&format!(".{r}")))
            })
        };
        if take {
            result.names.push(name.to_string());
            if let Some((ns, _)) = name.rsplit_once('.')
                && !result.prefixes.iter().any(|p| p == ns)
            {
                result.prefixes.push(ns.to_string());
            }
        }
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_depth_and_prefixes() {
        let all = list(&[], 0);
        assert!(all.names.iter().any(|n| n == "controller.regulation_gains"));
        assert!(all.names.iter().any(|n| n == "use_sim_time"));
        let top = list(&[], 1);
        assert!(top.names.iter().all(|n| !n.contains('.')));
        let ctl = list(&["controller".into()], 0);
        assert!(!ctl.names.is_empty() && ctl.names.iter().all(|n| n.starts_with("controller.")));
        assert_eq!(ctl.prefixes, vec!["controller".to_string()]);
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
        let engine = Engine::new(params::Config::default());
        assert!(refused_now(&engine, "use_sim_time", &ParamValue::Bool(true)).is_ok());
        assert!(refused_now(&engine, "use_sim_time", &ParamValue::Bool(false)).is_ok());
        assert!(refused_now(&engine, "approach.speed", &ParamValue::Double(0.02)).is_ok());
    }

    #[test]
    fn check_refuses_with_reasons() {
        let mut cfg = params::Config::default();
        let bad = to_raw(&ParamValue::DoubleArray(vec![-1.0, 1.0, 0.7]));
        assert!(check(&mut cfg, "controller.regulation_gains", bad).is_err());
        let ro = to_raw(&ParamValue::String("odom".into()));
        assert!(
            check(&mut cfg, "frames.base", ro)
                .unwrap_err()
                .contains("read-only")
        );
        // A type change is refused, as rcl refuses it.
        let ints =
            raw::ParameterValue::from(ros2_client::ParameterValue::IntegerArray(vec![2, 2, 1]));
        assert!(
            check(&mut cfg, "controller.regulation_gains", ints)
                .unwrap_err()
                .contains("type double_array, not integer_array")
        );
        let sim = to_raw(&ParamValue::Bool(true));
        assert!(check(&mut cfg, "use_sim_time", sim).is_ok());
        assert!(cfg.general.use_sim_time);
        let good = to_raw(&ParamValue::DoubleArray(vec![2.0, 2.0, 1.0]));
        assert!(check(&mut cfg, "controller.regulation_gains", good).is_ok());
        assert_eq!(
            cfg.controller.regulation_gains,
            nalgebra::Vector3::new(2.0, 2.0, 1.0)
        );
    }
}
