//! The ROS 2 command line (`--ros-args ... [--]`), which ros2-client does not
//! parse: remapping (`-r from:=to`, `-r __ns:=/x`, `-r __node:=name`, with an
//! optional `node_name:` prefix), parameters (`-p key:=value`, YAML values),
//! `--params-file FILE`, `--log-level [name:=]LEVEL`, the rosout and stdout
//! log switches; and name resolution (`~/x` is `/<ns>/<node>/x`, relative names
//! are under the namespace, remaps apply to the resolved names).
//!
//! Everything outside `--ros-args` sections is left for the node's own
//! flags (clap).

use compliant_pivot_core::params::ParamValue;
use std::path::PathBuf;

/// A logging severity as rcutils names them (`--log-level`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Unset,
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    /// rcutils' words, case-insensitive.
    pub fn parse(s: &str) -> Option<LogLevel> {
        Some(match s.to_ascii_lowercase().as_str() {
            "unset" => LogLevel::Unset,
            "debug" => LogLevel::Debug,
            "info" => LogLevel::Info,
            "warn" | "warning" => LogLevel::Warn,
            "error" => LogLevel::Error,
            "fatal" => LogLevel::Fatal,
            _ => return None,
        })
    }
}

/// What the `--ros-args` sections of the command line ask for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `__node:=` (the last one wins).
    pub node_name: Option<String>,
    /// `__ns:=` (the last one wins).
    pub namespace: Option<String>,
    /// `from:=to` rules, in order (the first match wins, as in rcl).
    pub remaps: Vec<Remap>,
    /// `-p name:=value`, in order.
    pub params: Vec<(String, ParamValue)>,
    /// `--params-file`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level [name:=]LEVEL`, in order (validated).
    pub log_levels: Vec<(Option<String>, LogLevel)>,
    pub rosout_logs: Option<bool>,
    pub stdout_logs: Option<bool>,
    /// `-e/--enclave` (validated as rcl validates it; see [`security`]).
    pub enclave: Option<String>,
}

/// One `-r` rule, optionally restricted to one node (`node:from:=to`).
#[derive(Debug, Clone, PartialEq)]
pub struct Remap {
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// Split `argv[1..]` into the node's own arguments and the parsed ROS
/// arguments (rcl's `rcl_parse_arguments`): everything between a
/// `--ros-args` and the next `--` (or the end) is a ROS argument, taken by
/// `RosArgs::take_arg`; the rest is the node's, in order.
pub fn split_args(args: &[String]) -> Result<(Vec<String>, RosArgs), String> {
    let mut own = Vec::new();
    let mut ros = RosArgs::default();
    let mut rest = args.iter();
    let mut in_ros = false;
    while let Some(a) = rest.next() {
        if !in_ros {
            if a == "--ros-args" {
                in_ros = true;
            } else {
                own.push(a.clone());
            }
        } else if a == "--" {
            in_ros = false;
        } else {
            ros.take_arg(a, &mut rest)?;
        }
    }
    Ok((own, ros))
}

/// `[node:]name:=value` -> (node, name, value).
fn split_rule(rule: &str) -> Option<(Option<String>, String, String)> {
    let (lhs, rhs) = rule.split_once(":=")?;
    // A node prefix is `node:` before the name; names themselves hold no ':'.
    let (node, name) = match lhs.split_once(':') {
        Some((n, rest)) => (Some(n.to_string()), rest.to_string()),
        None => (None, lhs.to_string()),
    };
    if name.is_empty() {
        return None;
    }
    Some((node, name, rhs.to_string()))
}

/// Parameter names with a node prefix are kept only as `node:name` markers,
/// resolved by [`RosArgs::params_for`].
fn with_node(node: Option<String>, name: String) -> String {
    match node {
        Some(n) => format!("{n}:{name}"),
        None => name,
    }
}

impl RosArgs {
    /// One argument `flag` of a `--ros-args` section (not its closing `--`),
    /// its value the next of `rest` when it takes one: rcl's options
    /// (`-r`, `-p`, `--params-file`, `--log-level`, the rosout and stdout
    /// log switches, `-e`); rcl's file logging is refused, as this node
    /// writes no log file.
    fn take_arg(&mut self, flag: &str, rest: &mut std::slice::Iter<String>) -> Result<(), String> {
        let mut value = || {
            rest.next()
                .cloned()
                .ok_or_else(|| format!("--ros-args: {flag} needs a value"))
        };
        match flag {
            "--ros-args" => {}
            "-r" | "--remap" => self.add_remap(&value()?)?,
            "-p" | "--param" => self.add_param(&value()?)?,
            "--params-file" => self.params_files.push(PathBuf::from(value()?)),
            "--log-level" => self.add_log_level(&value()?)?,
            "--enable-rosout-logs" => self.rosout_logs = Some(true),
            "--disable-rosout-logs" => self.rosout_logs = Some(false),
            "--enable-stdout-logs" => self.stdout_logs = Some(true),
            "--disable-stdout-logs" => self.stdout_logs = Some(false),
            // rcl's file logging (its "external library", spdlog, writing
            // ~/.ros/log): this node writes no log file, so disabling it is
            // what already happens and asking for it is refused.
            "--disable-external-lib-logs" => {}
            "--enable-external-lib-logs" | "--log-file-name" | "--log-config-file" => {
                return Err(format!(
                    "--ros-args {flag}: this node writes no log file (rcl's file logging); its lines go to stdout and /rosout (record /rosout, or redirect stdout)"
                ));
            }
            "-e" | "--enclave" => {
                let v = value()?;
                validate_enclave(&v).map_err(|e| format!("--enclave '{v}': {e}"))?;
                self.enclave = Some(v);
            }
            other => return Err(format!("--ros-args: unknown argument '{other}'")),
        }
        Ok(())
    }

    /// `-p [node:]name:=value`, the value YAML ([`ParamValue::parse`]).
    fn add_param(&mut self, rule: &str) -> Result<(), String> {
        let (node, name, text) =
            split_rule(rule).ok_or_else(|| format!("-p '{rule}': expected name:=value"))?;
        let value = ParamValue::parse(&text)
            .map_err(|e| format!("-p '{rule}': parameter '{name}': {e}"))?;
        self.params.push((with_node(node, name), value));
        Ok(())
    }

    /// `--log-level [name:=]LEVEL`, the level validated ([`LogLevel::parse`]).
    fn add_log_level(&mut self, v: &str) -> Result<(), String> {
        let (name, level) = match v.split_once(":=") {
            Some((n, l)) => (Some(n.to_string()), l),
            None => (None, v),
        };
        let level = LogLevel::parse(level).ok_or_else(|| {
            format!(
                "--log-level '{v}': '{level}' is not a level (accepted: debug, info, warn, error, fatal, unset)"
            )
        })?;
        self.log_levels.push((name, level));
        Ok(())
    }

    /// `-r [node:]from:=to`, `__ns` and `__node` (`__name`) included.
    fn add_remap(&mut self, rule: &str) -> Result<(), String> {
        let (node, from, to) =
            split_rule(rule).ok_or_else(|| format!("-r '{rule}': expected from:=to"))?;
        if to.is_empty() {
            return Err(format!("-r '{rule}': empty replacement"));
        }
        match from.as_str() {
            "__ns" => {
                let ns = if to.starts_with('/') {
                    to
                } else {
                    format!("/{to}")
                };
                let ns = if ns.len() > 1 {
                    ns.trim_end_matches('/').to_string()
                } else {
                    ns
                };
                if node.is_none() {
                    self.namespace = Some(ns);
                } else {
                    self.remaps.push(Remap {
                        node,
                        from: "__ns".into(),
                        to: ns,
                    });
                }
            }
            "__node" | "__name" => {
                if node.is_none() {
                    self.node_name = Some(to);
                } else {
                    self.remaps.push(Remap {
                        node,
                        from: "__node".into(),
                        to,
                    });
                }
            }
            _ => self.remaps.push(Remap { node, from, to }),
        }
        Ok(())
    }

    /// The node's name and namespace: defaults, then `__node`/`__ns` rules
    /// (global ones, and ones prefixed with the node's original name).
    pub fn identity(&self, default_name: &str, default_ns: &str) -> (String, String) {
        let mut name = self
            .node_name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        let mut ns = self
            .namespace
            .clone()
            .unwrap_or_else(|| default_ns.to_string());
        for r in &self.remaps {
            if r.node.as_deref() == Some(default_name) {
                match r.from.as_str() {
                    "__node" => name = r.to.clone(),
                    "__ns" => ns = r.to.clone(),
                    _ => {}
                }
            }
        }
        (name, ns)
    }

    /// The level of the logger `logger` (dotted, e.g. `left_arm.compliant_pivot`)
    /// as rcl resolves it: the last `name:=LEVEL` whose name is the logger or
    /// one of its ancestors (the most specific wins), else the last plain
    /// `LEVEL`, else info. Levels for other loggers do not apply.
    pub fn log_level_for(&self, logger: &str) -> LogLevel {
        let named = self
            .log_levels
            .iter()
            .filter_map(|(n, l)| n.as_deref().map(|n| (n, *l)))
            .filter(|(n, _)| logger == *n || logger.starts_with(&format!("{n}.")))
            .filter(|(_, l)| *l != LogLevel::Unset)
            .max_by_key(|(n, _)| n.len());
        let plain = self
            .log_levels
            .iter()
            .rev()
            .find(|(n, l)| n.is_none() && *l != LogLevel::Unset)
            .map(|(_, l)| *l);
        named.map(|(_, l)| l).or(plain).unwrap_or(LogLevel::Info)
    }

    /// The `-p` overrides that apply to the node `name` (unprefixed, or
    /// prefixed with its name).
    pub fn params_for(&self, name: &str) -> Vec<(String, ParamValue)> {
        self.params
            .iter()
            .filter_map(|(k, v)| match k.split_once(':') {
                Some((node, key)) if node == name => Some((key.to_string(), v.clone())),
                Some(_) => None,
                None => Some((k.clone(), v.clone())),
            })
            .collect()
    }
}

/// Name resolution for one node: expansion and remapping.
#[derive(Debug, Clone)]
pub struct Names {
    pub node: String,
    pub namespace: String,
    remaps: Vec<(String, String)>,
}

impl Names {
    /// `namespace` is absolute (`/` or `/a/b`).
    pub fn new(node: &str, namespace: &str, args: &RosArgs) -> Result<Names, String> {
        validate_token(node).map_err(|e| format!("node name '{node}': {e}"))?;
        if !namespace.starts_with('/') {
            return Err(format!("namespace '{namespace}' must start with '/'"));
        }
        if namespace != "/" {
            for tok in namespace[1..].split('/') {
                validate_token(tok).map_err(|e| format!("namespace '{namespace}': {e}"))?;
            }
        }
        let mut names = Names {
            node: node.to_string(),
            namespace: namespace.to_string(),
            remaps: Vec::new(),
        };
        for r in &args.remaps {
            if r.from.starts_with("__") {
                continue;
            }
            if let Some(n) = &r.node
                && n != node
            {
                continue;
            }
            let from = names
                .expand(&r.from)
                .map_err(|e| format!("-r {}:={}: {e}", r.from, r.to))?;
            let to = names
                .expand(&r.to)
                .map_err(|e| format!("-r {}:={}: {e}", r.from, r.to))?;
            names.remaps.push((from, to));
        }
        Ok(names)
    }

    /// `/ns/node`.
    pub fn fqn(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.node)
        } else {
            format!("{}/{}", self.namespace, self.node)
        }
    }

    /// Expand a topic or service name to its absolute form (no remapping).
    pub fn expand(&self, name: &str) -> Result<String, String> {
        let full = if name == "~" {
            self.fqn()
        } else if let Some(rest) = name.strip_prefix("~/") {
            format!("{}/{}", self.fqn(), rest)
        } else if name.starts_with('/') {
            name.to_string()
        } else if self.namespace == "/" {
            format!("/{name}")
        } else {
            format!("{}/{}", self.namespace, name)
        };
        if full.len() < 2 || full.ends_with('/') {
            return Err(format!("'{name}' is not a valid name"));
        }
        for tok in full[1..].split('/') {
            validate_token(tok).map_err(|e| format!("'{name}': {e}"))?;
        }
        Ok(full)
    }

    /// Expand and remap: the absolute name the node uses for `name`.
    pub fn resolve(&self, name: &str) -> Result<String, String> {
        let full = self.expand(name)?;
        Ok(self
            .remaps
            .iter()
            .find(|(from, _)| *from == full)
            .map(|(_, to)| to.clone())
            .unwrap_or(full))
    }
}

/// rcl's enclave name rules: absolute, `/`-separated tokens (as a namespace).
fn validate_enclave(name: &str) -> Result<(), String> {
    if name == "/" {
        return Ok(());
    }
    let rest = name
        .strip_prefix('/')
        .ok_or("an enclave name is absolute (starts with '/')")?;
    if rest.ends_with('/') {
        return Err("an enclave name does not end with '/'".into());
    }
    rest.split('/').try_for_each(validate_token)
}

/// What rcl does with DDS security (`ROS_SECURITY_ENABLE`,
/// `ROS_SECURITY_STRATEGY`, read through `env`), for a node without it
/// (ros2-client has no SROS2): not enabled, the enclave has no effect and
/// the node starts; enabled and `Enforce`, rcl refuses to start without
/// its security files, and so does this node; enabled and `Permissive`
/// (rcl's default), rcl runs unsecured with a warning: `Ok(Some(warning))`.
pub fn security(
    enclave: Option<&str>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Option<String>, String> {
    if env("ROS_SECURITY_ENABLE").as_deref() != Some("true") {
        return Ok(None);
    }
    let enclave = enclave.unwrap_or("/");
    if env("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce") {
        return Err(format!(
            "ROS_SECURITY_ENABLE=true with ROS_SECURITY_STRATEGY=Enforce: this node has no DDS security (SROS2), so it cannot start in enclave '{enclave}'; unset ROS_SECURITY_ENABLE or use the Permissive strategy"
        ));
    }
    Ok(Some(format!(
        "ROS_SECURITY_ENABLE=true: this node has no DDS security (SROS2); running unsecured in enclave '{enclave}' (ROS_SECURITY_STRATEGY Permissive, as rcl does without security files)"
    )))
}

fn validate_token(tok: &str) -> Result<(), String> {
    let first = tok.chars().next().ok_or("empty name component")?;
    if !(first.is_ascii_alphabetic() || first == '_') {
        return Err(format!("component '{tok}' must start with a letter or '_'"));
    }
    if let Some(c) = tok
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(format!("component '{tok}' holds '{c}'"));
    }
    if tok.contains("__") {
        return Err(format!("component '{tok}' holds '__'"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enclave_and_log_file_options_are_rcls_or_refused() {
        let (_, ros) = split_args(&argv(
            "--ros-args -e /arms/left --disable-external-lib-logs",
        ))
        .unwrap();
        assert_eq!(ros.enclave.as_deref(), Some("/arms/left"));
        for bad in ["-e arms", "--enclave /a/", "--enclave /a//b", "-e /9a"] {
            let e = split_args(&argv(&format!("--ros-args {bad}"))).unwrap_err();
            assert!(e.contains("--enclave"), "{bad}: {e}");
        }
        for opt in [
            "--log-file-name f",
            "--log-config-file c",
            "--enable-external-lib-logs",
        ] {
            let e = split_args(&argv(&format!("--ros-args {opt}"))).unwrap_err();
            assert!(e.contains("writes no log file"), "{opt}: {e}");
        }
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        assert_eq!(security(Some("/a"), env(&[])), Ok(None));
        assert_eq!(
            security(None, env(&[("ROS_SECURITY_ENABLE", "false")])),
            Ok(None)
        );
        const ON: &[(&str, &str)] = &[("ROS_SECURITY_ENABLE", "true")];
        let w = security(Some("/a"), env(ON)).unwrap().unwrap();
        assert!(w.contains("unsecured") && w.contains("'/a'"), "{w}");
        const ENFORCE: &[(&str, &str)] = &[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
        ];
        let e = security(None, env(ENFORCE)).unwrap_err();
        assert!(e.contains("cannot start") && e.contains("'/'"), "{e}");
    }

    fn argv(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn splits_own_and_ros_args() {
        let (own, ros) = split_args(&argv(
            "--check-params f.yaml --ros-args -r __ns:=/left_arm -r __node:=cp -p a.b:=1.5 \
             --params-file x.yaml -r ~/wrench:=/ft -- --verbose",
        ))
        .unwrap();
        assert_eq!(own, argv("--check-params f.yaml --verbose"));
        assert_eq!(ros.namespace.as_deref(), Some("/left_arm"));
        assert_eq!(ros.node_name.as_deref(), Some("cp"));
        assert_eq!(
            ros.params,
            vec![("a.b".to_string(), ParamValue::Double(1.5))]
        );
        assert_eq!(ros.params_files, vec![PathBuf::from("x.yaml")]);
        let (name, ns) = ros.identity("compliant_pivot", "/");
        let names = Names::new(&name, &ns, &ros).unwrap();
        assert_eq!(names.fqn(), "/left_arm/cp");
        assert_eq!(names.resolve("~/wrench").unwrap(), "/ft");
        assert_eq!(
            names.resolve("~/cmd_twist").unwrap(),
            "/left_arm/cp/cmd_twist"
        );
        assert_eq!(names.resolve("/tf").unwrap(), "/tf");
        assert_eq!(names.resolve("rel").unwrap(), "/left_arm/rel");
    }

    #[test]
    fn node_prefixed_rules() {
        let (_, ros) = split_args(&argv(
            "--ros-args -r other:__ns:=/x -r compliant_pivot:__ns:=/y -p other:k:=1 -p compliant_pivot:j:=true",
        ))
        .unwrap();
        assert_eq!(
            ros.identity("compliant_pivot", "/"),
            ("compliant_pivot".into(), "/y".into())
        );
        assert_eq!(
            ros.params_for("compliant_pivot"),
            vec![("j".into(), ParamValue::Bool(true))]
        );
    }

    #[test]
    fn bad_args_are_reported() {
        assert!(split_args(&argv("--ros-args -p novalue")).is_err());
        assert!(split_args(&argv("--ros-args --bogus")).is_err());
        assert!(split_args(&argv("--ros-args -r")).is_err());
        let ros = RosArgs::default();
        assert!(Names::new("bad-name", "/", &ros).is_err());
        assert!(Names::new("ok", "/a//b", &ros).is_err());
    }

    #[test]
    fn log_levels_are_validated_and_resolved_per_logger() {
        let r = |s: &str| split_args(&argv(s));
        assert!(
            r("--ros-args --log-level bogus")
                .unwrap_err()
                .contains("accepted: debug")
        );
        assert!(r("--ros-args --log-level compliant_pivot:=loud").is_err());
        let (_, ros) = r("--ros-args --log-level WARN").unwrap();
        assert_eq!(ros.log_level_for("compliant_pivot"), LogLevel::Warn);
        let (_, ros) =
            r("--ros-args --log-level warn --log-level rclcpp:=debug --log-level left_arm:=error")
                .unwrap();
        assert_eq!(ros.log_level_for("compliant_pivot"), LogLevel::Warn);
        assert_eq!(
            ros.log_level_for("left_arm.compliant_pivot"),
            LogLevel::Error
        );
        let (_, ros) =
            r("--ros-args --log-level left_arm:=error --log-level left_arm.compliant_pivot:=debug")
                .unwrap();
        assert_eq!(
            ros.log_level_for("left_arm.compliant_pivot"),
            LogLevel::Debug
        );
        assert_eq!(ros.log_level_for("left_arm.other"), LogLevel::Error);
        let (_, ros) = r("--ros-args").unwrap();
        assert_eq!(ros.log_level_for("compliant_pivot"), LogLevel::Info);
    }

    #[test]
    fn root_namespace_expansion() {
        let names = Names::new("compliant_pivot", "/", &RosArgs::default()).unwrap();
        assert_eq!(names.resolve("~/state").unwrap(), "/compliant_pivot/state");
        assert_eq!(names.resolve("diagnostics").unwrap(), "/diagnostics");
    }
}
