//! Our parameters as a nested map: `estimator: { nis_gate: 9.0 }` is
//! `estimator.nis_gate`, the dotted name [`PARAMS`](super::PARAMS) declares.
//! A plain YAML map of our parameter names, with no node sections: what the
//! core's examples read (`--params FILE`). ROS 2 parameter files, with their
//! node-name sections, are the node's (`src/ros/param_file.rs`).

use super::{Config, ParamError, ParamValue};

/// The `(dotted name, value)` leaves of the nested map `v`, in map order.
pub fn flatten(v: &serde_yaml::Value) -> Result<Vec<(String, ParamValue)>, String> {
    let mut out = Vec::new();
    walk("", v, &mut out)?;
    Ok(out)
}

fn walk(
    prefix: &str,
    v: &serde_yaml::Value,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<(), String> {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, child) in m {
                let k = k
                    .as_str()
                    .ok_or_else(|| format!("key {k:?} under '{prefix}' is not a string"))?;
                let name = if prefix.is_empty() {
                    k.to_string()
                } else {
                    format!("{prefix}.{k}")
                };
                walk(&name, child, out)?;
            }
            Ok(())
        }
        serde_yaml::Value::Null if prefix.is_empty() => Ok(()),
        _ if prefix.is_empty() => Err("the top level must be a mapping of parameter names".into()),
        other => {
            let value =
                ParamValue::from_yaml(other).map_err(|e| format!("parameter '{prefix}': {e}"))?;
            out.push((prefix.to_string(), value));
            Ok(())
        }
    }
}

impl Config {
    /// Set the parameters of the nested map `v` at once ([`Config::set_many`]:
    /// every error reported, nothing changed on error); returns how many.
    pub fn set_map(&mut self, v: &serde_yaml::Value) -> Result<usize, ParamError> {
        let items = flatten(v).map_err(|reason| ParamError::File {
            file: String::new(),
            reason,
        })?;
        self.set_many(&items)?;
        Ok(items.len())
    }

    /// [`Config::set_map`] on YAML text.
    pub fn set_yaml(&mut self, text: &str) -> Result<usize, ParamError> {
        let v: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| ParamError::File {
            file: String::new(),
            reason: format!("not valid YAML: {e}"),
        })?;
        self.set_map(&v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_keys_are_dotted_names_and_errors_name_the_key() {
        let mut c = Config::default();
        assert_eq!(c.set_yaml("approach:\n  speed: 0.02\n"), Ok(1));
        assert_eq!(c.approach.speed, 0.02);
        assert_eq!(c.set_yaml(""), Ok(0));
        let e = c.set_yaml("estimator:\n  nis_gate:\n").unwrap_err();
        assert!(
            e.to_string().contains("'estimator.nis_gate': empty value"),
            "{e}"
        );
        let e = c.set_yaml("- a\n").unwrap_err();
        assert!(e.to_string().contains("top level must be a mapping"), "{e}");
        let e = c.set_yaml("no_such: 1\n").unwrap_err();
        assert!(e.key().is_some(), "{e}");
        assert_eq!(c.approach.speed, 0.02, "nothing changed on error");
    }
}
