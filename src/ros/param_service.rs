//! The six `rcl_interfaces` parameter services, served by the node itself
//! rather than by ros2-client's Spinner: ros2-client 0.12 answers
//! `describe_parameters` with "(description missing, not implemented)" and
//! `read_only: false` for everything, and keeps its own value store; here the
//! node's [`ParameterStore`] is the store (the node's configuration, every
//! parameter described with its documentation and run-time flag), and a set goes through it (validated; read-only and bad
//! values refused with the reason; nothing changes on error). Changes are
//! announced on `/parameter_events`.
//!
//! Large replies (an unfiltered `list_parameters`, `ros2 param dump`) span
//! several datagrams; RustDDS 0.15.1 wrote such fragmented samples with a
//! malformed inline QoS, which Fast DDS drops, so the crate is patched in
//! `vendor/rustdds` (see its PATCHED.md).

use crate::ros::args::Names;
use crate::ros::replies::{Gate, Pending};
use compliant_pivot_core::params::ParamValue;
use log::{info, warn};
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::*;
use ros2_client::{Name, Node, Publisher, QosProfile, Server, ServiceMapping, ServiceTypeName};
use std::io;

type Srv<Q, P> = Server<Q, P>;

/// The parameters the services serve: their values, declarations and rules.
pub trait ParameterStore {
    /// A copy of the values, to check a batch on before anything is set.
    type Draft;
    /// Every parameter's name, in declaration order.
    fn names(&self) -> impl Iterator<Item = &str>;
    /// The value of `name`, `None` if there is no such parameter.
    fn get(&self, name: &str) -> Option<ParamValue>;
    /// The `rcl_interfaces/ParameterType` of `name`, `None` if unknown.
    fn type_of(&self, name: &str) -> Option<u8>;
    /// The descriptor of `name` (an unknown one's says so).
    fn describe(&self, name: &str) -> raw::ParameterDescriptor;
    fn draft(&self) -> Self::Draft;
    /// Check `name := value` as a set now would, applying it to `draft`:
    /// refused with the reason.
    fn check(&self, draft: &mut Self::Draft, name: &str, value: &ParamValue) -> Result<(), String>;
    /// Set `name := value` (checked before).
    fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), String>;
}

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

/// Check one `(name, value)` against `draft`, applying it there.
fn check<S: ParameterStore>(
    store: &S,
    draft: &mut S::Draft,
    name: &str,
    value: raw::ParameterValue,
) -> Result<ParamValue, String> {
    let value = from_raw(value).map_err(|e| format!("parameter '{name}': {e}"))?;
    store.check(draft, name, &value)?;
    Ok(value)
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
    pub fn announce(&self, store: &impl ParameterStore) {
        let new_parameters = store
            .names()
            .filter_map(|n| {
                store.get(n).map(|v| raw::Parameter {
                    name: n.into(),
                    value: to_raw(&v),
                })
            })
            .collect();
        self.publish_event(new_parameters, Vec::new());
    }

    /// Announce on `/parameter_events` the parameters `names` as changed,
    /// with the store's values (what a tare set, as a `ros2 param set`'s
    /// change is announced).
    pub fn announce_changed(&self, store: &impl ParameterStore, names: &[&str]) {
        let changed: Vec<raw::Parameter> = names
            .iter()
            .filter_map(|n| {
                store.get(n).map(|v| raw::Parameter {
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
    pub fn serve(&mut self, store: &mut impl ParameterStore, gate: &Gate) -> Vec<String> {
        let mut changed = Vec::new();
        self.serve_get(store, gate);
        self.serve_get_types(store, gate);
        self.serve_list(store, gate);
        self.serve_describe(store, gate);
        self.serve_set(store, gate, &mut changed);
        self.serve_set_atomically(store, gate, &mut changed);
        changed
    }

    /// ~/get_parameters: the values of the names asked (unset if unknown).
    fn serve_get(&mut self, store: &impl ParameterStore, gate: &Gate) {
        while let Ok(Some((id, req))) = self.get.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| {
                    store
                        .get(n)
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
    fn serve_get_types(&mut self, store: &impl ParameterStore, gate: &Gate) {
        while let Ok(Some((id, req))) = self.get_types.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| store.type_of(n).unwrap_or(raw::ParameterType::NOT_SET))
                .collect();
            let resp = GetParameterTypesResponse { values };
            self.r_get_types.reply(gate, id, resp, |id, r| {
                drop(self.get_types.send_response(id, r))
            });
        }
    }

    /// ~/list_parameters: the names under the prefixes asked.
    fn serve_list(&mut self, store: &impl ParameterStore, gate: &Gate) {
        while let Ok(Some((id, req))) = self.list.receive_request() {
            let resp = ListParametersResponse {
                result: list(store.names(), &req.prefixes, req.depth),
            };
            self.r_list
                .reply(gate, id, resp, |id, r| drop(self.list.send_response(id, r)));
        }
    }

    /// ~/describe_parameters: the descriptors of the names asked.
    fn serve_describe(&mut self, store: &impl ParameterStore, gate: &Gate) {
        while let Ok(Some((id, req))) = self.describe.receive_request() {
            let values = req.names.iter().map(|n| store.describe(n)).collect();
            let resp = DescribeParametersResponse { values };
            self.r_describe.reply(gate, id, resp, |id, r| {
                drop(self.describe.send_response(id, r))
            });
        }
    }

    /// ~/set_parameters: each parameter set alone; those applied announced
    /// and added to `changed`.
    fn serve_set(
        &mut self,
        store: &mut impl ParameterStore,
        gate: &Gate,
        changed: &mut Vec<String>,
    ) {
        while let Ok(Some((id, req))) = self.set.receive_request() {
            let mut results = Vec::new();
            let mut applied = Vec::new();
            for p in req.parameter {
                // Each parameter alone, as rclcpp's set_parameters does.
                let mut next = store.draft();
                let result = check(store, &mut next, &p.name, p.value.clone())
                    .and_then(|v| store.set(&p.name, &v));
                match &result {
                    Ok(()) => {
                        info!(target: "compliant_pivot", "parameter {} set to {}", p.name, store.get(&p.name).map(|v| v.to_string()).unwrap_or_default());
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
        store: &mut impl ParameterStore,
        gate: &Gate,
        changed: &mut Vec<String>,
    ) {
        while let Ok(Some((id, req))) = self.set_atomically.receive_request() {
            // All or nothing: check the whole batch on a copy first.
            let mut next = store.draft();
            let mut checked = Vec::new();
            let mut result = Ok(());
            for p in &req.parameter {
                match check(store, &mut next, &p.name, p.value.clone()) {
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
                    if let Err(e) = store.set(&name, &v) {
                        // Cannot happen after the check above; report it anyway.
                        result = Err(e);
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

/// `ListParameters` with rclcpp's semantics: without prefixes, the names with
/// fewer than `depth` dots (0: all); with prefixes, names equal to or under one.
fn list<'a>(
    names: impl IntoIterator<Item = &'a str>,
    prefixes: &[String],
    depth: u64,
) -> ListParametersResult {
    let within = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
    let mut result = ListParametersResult {
        names: vec![],
        prefixes: vec![],
    };
    for name in names {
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
        let names = [
            "use_sim_time",
            "controller.gains",
            "controller.deadband",
            "a.b.c",
        ];
        let all = list(names, &[], 0);
        assert_eq!(all.names, names);
        let top = list(names, &[], 1);
        assert_eq!(top.names, ["use_sim_time"]);
        let ctl = list(names, &["controller".into()], 0);
        assert_eq!(ctl.names, ["controller.gains", "controller.deadband"]);
        assert_eq!(ctl.prefixes, vec!["controller".to_string()]);
        let a = list(names, &["a".into()], 2);
        assert!(a.names.is_empty(), "{:?}", a.names);
        assert_eq!(list(names, &["a".into()], 3).names, ["a.b.c"]);
    }

    #[test]
    fn values_map_to_rcl_interfaces_and_back() {
        for v in [
            ParamValue::Bool(true),
            ParamValue::Integer(-3),
            ParamValue::Double(0.5),
            ParamValue::String("odom".into()),
            ParamValue::IntegerArray(vec![2, 2, 1]),
            ParamValue::DoubleArray(vec![2.0, 2.0, 1.0]),
        ] {
            assert_eq!(from_raw(to_raw(&v)), Ok(v));
        }
        let unset = raw::ParameterValue::from(ros2_client::ParameterValue::NotSet);
        assert!(
            from_raw(unset)
                .unwrap_err()
                .contains("cannot be undeclared")
        );
    }
}
