//! ROS 2 parameter files, matched the way rcl and rclcpp match them:
//!
//! - a section's node name is the path of mapping keys above its
//!   `ros__parameters` (`left_arm: compliant_pivot: ros__parameters:` is
//!   `/left_arm/compliant_pivot`), a leading `/` added if missing;
//! - it applies to this node when it matches the node's fully qualified name
//!   as a whole, `/*` standing for one name token and `/**` for any number
//!   (rclcpp turns them into the regular expressions `(/\w+)` and `(/\w+)*`);
//! - every matching section applies, in file order, later values winning;
//!   sections for other nodes are ignored.
//!
//! Under a section written for this node by name, an unknown key is an error
//! (a typo would otherwise pass unseen); under a wildcard section, which other
//! nodes share, an unknown key is ignored with a warning. `qos_overrides.*`
//! (read by rcl when endpoints are created) is accepted and reported as not
//! applied.
//!
//! What the entries are applied to is the node's business: a [`Parameters`]
//! (the node implements it for its configuration).

use compliant_pivot_core::params::ParamValue;
// Our parameters' nested names (`a: {b: 1}` is `a.b`) are the core's rule; rcl's are the sections.
use compliant_pivot_core::params::map::flatten;
use std::fmt;
use std::path::Path;

/// One `name: value` of a section that applies to the node.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub name: String,
    pub value: ParamValue,
    /// The section's node name as written (`/**`, `compliant_pivot`, ...).
    pub section: String,
    /// The section has a `*`: other nodes read it too.
    pub wildcard: bool,
}

/// Whether the section name `pattern` matches the node `fqn` (both absolute).
pub fn section_matches(pattern: &str, fqn: &str) -> bool {
    let pat: Vec<&str> = pattern.split('/').skip(1).collect();
    let name: Vec<&str> = fqn.split('/').skip(1).filter(|t| !t.is_empty()).collect();
    fn token_ok(t: &str) -> bool {
        !t.is_empty() && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    }
    fn go(p: &[&str], n: &[&str]) -> bool {
        match p.split_first() {
            None => n.is_empty(),
            Some((&"**", rest)) => {
                (0..=n.len()).any(|k| n[..k].iter().all(|t| token_ok(t)) && go(rest, &n[k..]))
            }
            Some((&"*", rest)) => !n.is_empty() && token_ok(n[0]) && go(rest, &n[1..]),
            Some((lit, rest)) => n.first() == Some(lit) && go(rest, &n[1..]),
        }
    }
    go(&pat, &name)
}

/// The entries of a parameter file's text that apply to the node `fqn`, in file order.
pub fn entries(text: &str, fqn: &str) -> Result<Vec<Entry>, String> {
    let doc: serde_yaml::Value =
        serde_yaml::from_str(text).map_err(|e| format!("not valid YAML: {e}"))?;
    let fqn = if fqn.starts_with('/') {
        fqn.to_string()
    } else {
        format!("/{fqn}")
    };
    let mut out = Vec::new();
    match &doc {
        serde_yaml::Value::Null => {}
        serde_yaml::Value::Mapping(_) => sections(&doc, "", &fqn, &mut out)?,
        _ => return Err("the top level must be a mapping of node names".into()),
    }
    Ok(out)
}

/// Walk the node-name levels of the file down to each `ros__parameters`.
fn sections(
    v: &serde_yaml::Value,
    path: &str,
    fqn: &str,
    out: &mut Vec<Entry>,
) -> Result<(), String> {
    let serde_yaml::Value::Mapping(m) = v else {
        return Err(format!(
            "'{}' must hold 'ros__parameters:' or node names",
            path.trim_start_matches('/')
        ));
    };
    for (k, child) in m {
        let key = k
            .as_str()
            .ok_or_else(|| format!("node name {k:?} is not a string"))?;
        if key == "ros__parameters" {
            if path.is_empty() {
                return Err("'ros__parameters' must be under a node name".into());
            }
            let section = if path.starts_with('/') {
                path.to_string()
            } else {
                format!("/{path}")
            };
            if section_matches(&section, fqn) {
                let items = flatten(child)?;
                let wildcard = section.contains('*');
                out.extend(items.into_iter().map(|(name, value)| Entry {
                    name,
                    value,
                    section: path.to_string(),
                    wildcard,
                }));
            }
        } else {
            let next = if path.is_empty() {
                key.to_string()
            } else {
                format!(
                    "{}/{}",
                    path.trim_end_matches('/'),
                    key.trim_start_matches('/')
                )
            };
            sections(child, &next, fqn, out)?;
        }
    }
    Ok(())
}

/// What applying a file said beyond errors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Applied {
    /// Parameters set.
    pub set: usize,
    /// Keys ignored, with why (unknown under a wildcard section, qos_overrides).
    pub warnings: Vec<String>,
}

/// The parameters a file is applied to.
pub trait Parameters {
    type Error: fmt::Display;
    /// `name` is a parameter of this node.
    fn declares(&self, name: &str) -> bool;
    /// Set every `(name, value)`, all or nothing.
    fn set_many(&mut self, items: &[(String, ParamValue)]) -> Result<(), Self::Error>;
    /// The error of the parameter file `file` (empty for a text) for `reason`.
    fn file_error(file: &str, reason: String) -> Self::Error;
}

/// Why applying a file's text failed: the file itself, or the values in it.
enum Failed<E> {
    File(String),
    Set(E),
}

/// Apply the ROS 2 parameter file at `path` for the node `fqn` (see the
/// module documentation) to `params`; on error `params` is unchanged.
pub fn apply_file<P: Parameters>(
    params: &mut P,
    path: &Path,
    fqn: &str,
) -> Result<Applied, P::Error> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| P::file_error(&file, e.to_string()))?;
    apply(params, &text, fqn).map_err(|e| match e {
        Failed::File(reason) => P::file_error(&file, reason),
        Failed::Set(e) => P::file_error(&file, e.to_string()),
    })
}

/// [`apply_file`] on a file's text.
pub fn apply_text<P: Parameters>(
    params: &mut P,
    text: &str,
    fqn: &str,
) -> Result<Applied, P::Error> {
    apply(params, text, fqn).map_err(|e| match e {
        Failed::File(reason) => P::file_error("", reason),
        Failed::Set(e) => e,
    })
}

fn apply<P: Parameters>(
    params: &mut P,
    text: &str,
    fqn: &str,
) -> Result<Applied, Failed<P::Error>> {
    let entries = entries(text, fqn).map_err(Failed::File)?;
    let mut applied = Applied::default();
    let mut items = Vec::with_capacity(entries.len());
    for e in entries {
        if e.name.starts_with("qos_overrides.") {
            applied.warnings.push(format!(
                "'{}' (section '{}'): QoS overrides are not applied by this node",
                e.name, e.section
            ));
        } else if !params.declares(&e.name) && e.wildcard {
            applied.warnings.push(format!(
                "'{}' (section '{}'): not a parameter of this node, ignored",
                e.name, e.section
            ));
        } else {
            items.push((e.name, e.value));
        }
    }
    params.set_many(&items).map_err(Failed::Set)?;
    applied.set = items.len();
    Ok(applied)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn section_names_match_as_rcl_matches_them() {
        let cases: &[(&str, &str, bool)] = &[
            ("/**", "/compliant_pivot", true),
            ("/**", "/left_arm/compliant_pivot", true),
            ("/compliant_pivot", "/compliant_pivot", true),
            ("/compliant_pivot", "/left_arm/compliant_pivot", false),
            (
                "/left_arm/compliant_pivot",
                "/left_arm/compliant_pivot",
                true,
            ),
            ("/*/compliant_pivot", "/left_arm/compliant_pivot", true),
            ("/*/compliant_pivot", "/compliant_pivot", false),
            ("/*/compliant_pivot", "/a/b/compliant_pivot", false),
            ("/**/compliant_pivot", "/compliant_pivot", true),
            ("/**/compliant_pivot", "/a/b/compliant_pivot", true),
            ("/**/compliant_pivot", "/a/b/other", false),
            ("/left_arm/*", "/left_arm/compliant_pivot", true),
            ("/other", "/compliant_pivot", false),
        ];
        for (pat, fqn, want) in cases {
            assert_eq!(section_matches(pat, fqn), *want, "{pat} vs {fqn}");
        }
    }

    #[test]
    fn wildcards_stand_for_name_tokens_only() {
        // A token is letters, digits and '_': what a ROS name's token is.
        assert!(section_matches("/*", "/a_1"));
        assert!(!section_matches("/*", "/a-b"));
        assert!(!section_matches("/**", "/a.b"));
        assert!(!section_matches("/**/node", "/x-y/node"));
        assert!(section_matches("/**/node", "/x_y/node"));
        // A literal token is compared as it is.
        assert!(section_matches("/a-b", "/a-b"));
    }

    #[test]
    fn an_empty_file_or_section_sets_nothing_and_an_empty_value_is_refused() {
        assert_eq!(entries("", "/n"), Ok(vec![]));
        assert_eq!(entries("# nothing here\n", "/n"), Ok(vec![]));
        assert_eq!(entries("/**:\n  ros__parameters:\n", "/n"), Ok(vec![]));
        let e = entries(
            "/**:\n  ros__parameters:\n    estimator:\n      nis_gate:\n",
            "/n",
        )
        .unwrap_err();
        assert_eq!(e, "parameter 'estimator.nis_gate': empty value");
        let e = entries("- a\n", "/n").unwrap_err();
        assert!(e.contains("top level must be a mapping"), "{e}");
        // Nested keys are dotted names; the node's name without its '/' matches too.
        let got = entries("n:\n  ros__parameters:\n    a:\n      b: 1\n", "n").unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].name, "a.b");
        assert_eq!(got[0].value, ParamValue::Integer(1));
        assert!(!got[0].wildcard);
    }
}
