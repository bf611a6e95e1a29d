//! The parameter files the node writes, in `ros2 param dump`'s layout (the
//! node's fully qualified name, `ros__parameters:`, nested keys, block
//! sequences: [`render_parameters`]), so that `--ros-args --params-file PATH`
//! starts the node with them: `--noise-file PATH`, after every tare that
//! measured the noise, the two parameters it set (`sensor.noise_covariance`,
//! `sensor.noise_correlation_time`, [`render`]); and a `~/calibrate` goal's
//! `parameter_file` (`crate::calibration`). Written atomically: `PATH.tmp`,
//! then renamed over `PATH`.

use compliant_pivot_core::noise::MeasuredNoise;
use compliant_pivot_core::params::ParamValue;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A double as YAML that every ROS 2 reader takes as a double: with a dot
/// and, if any, a signed exponent (PyYAML's YAML 1.1 float, which
/// `ros2 param load` uses, needs both); the shortest text that reads back
/// to the same bits.
fn yaml_double(x: f64) -> String {
    if x.is_nan() {
        return ".nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            ".inf".into()
        } else {
            "-.inf".into()
        };
    }
    let s = format!("{x:?}");
    match s.split_once('e') {
        None if s.contains('.') => s,
        None => format!("{s}.0"),
        Some((m, e)) => {
            let m = if m.contains('.') {
                m.to_string()
            } else {
                format!("{m}.0")
            };
            let e = if e.starts_with('-') {
                e.to_string()
            } else {
                format!("+{e}")
            };
            format!("{m}e{e}")
        }
    }
}

const AXES: [&str; 6] = ["fx", "fy", "fz", "tx", "ty", "tz"];

/// One parameter of a file: its dotted name, value, the comment lines above
/// it, and for a double array the comment of each row of `row` values.
pub struct Entry<'a> {
    pub name: &'a str,
    pub value: &'a ParamValue,
    pub comment: Vec<String>,
    pub rows: Option<(usize, &'a [&'a str])>,
}

impl<'a> Entry<'a> {
    pub fn new(name: &'a str, value: &'a ParamValue, comment: &[&str]) -> Entry<'a> {
        Entry {
            name,
            value,
            comment: comment.iter().map(|c| c.to_string()).collect(),
            rows: None,
        }
    }
}

/// A string as a YAML single-quoted scalar.
fn yaml_string(s: &str) -> String {
    format!("'{}'", s.replace('\'', "''"))
}

/// A ROS 2 parameter file in `ros2 param dump`'s layout for the node `fqn`
/// (`/ns/name`): `header` (comment lines, each written with `# `), the
/// node's name, `ros__parameters:`, the entries' dotted names as nested keys
/// (each group once, YAML allows no key twice: the entries of a group
/// together, groups in the order they first appear), doubles as doubles for
/// every reader, arrays as block sequences.
pub fn render_parameters(fqn: &str, header: &[String], entries: &[Entry]) -> String {
    let fqn = if fqn.starts_with('/') {
        fqn.to_string()
    } else {
        format!("/{fqn}")
    };
    let mut out = String::new();
    for line in header {
        out.push_str(&format!("# {line}\n"));
    }
    out.push_str(&format!("{fqn}:\n  ros__parameters:\n"));
    let mut open: Vec<&str> = Vec::new();
    for e in group_order(entries) {
        let path: Vec<&str> = e.name.split('.').collect();
        let (groups, key) = path.split_at(path.len() - 1);
        let shared = open.iter().zip(groups).take_while(|(a, b)| a == b).count();
        open.truncate(shared);
        for g in &groups[shared..] {
            out.push_str(&format!("{}{g}:\n", "  ".repeat(2 + open.len())));
            open.push(g);
        }
        let pad = "  ".repeat(2 + open.len());
        for c in &e.comment {
            out.push_str(&format!("{pad}# {c}\n"));
        }
        render_value(&mut out, &pad, key[0], e);
    }
    out
}

/// `entries` with the entries of each group together, groups in the order
/// they first appear: each entry keyed by where each of its groups first
/// appears.
fn group_order<'e, 'a>(entries: &'e [Entry<'a>]) -> Vec<&'e Entry<'a>> {
    let groups = |name: &str| -> Vec<String> {
        let parts: Vec<&str> = name.split('.').collect();
        (1..parts.len()).map(|n| parts[..n].join(".")).collect()
    };
    let first = |group: &str| {
        entries
            .iter()
            .position(|e| groups(e.name).iter().any(|g| g == group))
            .unwrap_or(0)
    };
    let mut order: Vec<&Entry> = entries.iter().collect();
    order.sort_by_cached_key(|e| groups(e.name).iter().map(|g| first(g)).collect::<Vec<_>>());
    order
}

/// Appends `key: value` of the entry `e` at the indent `pad`: a scalar on
/// its line, an empty array as `[]`, an array as a block sequence (a double
/// array with a `# row NAME` comment above each of its rows, if any).
fn render_value(out: &mut String, pad: &str, key: &str, e: &Entry) {
    let scalar = |v: String| format!("{pad}{key}: {v}\n");
    match e.value {
        ParamValue::Bool(b) => out.push_str(&scalar(b.to_string())),
        ParamValue::Integer(i) => out.push_str(&scalar(i.to_string())),
        ParamValue::Double(x) => out.push_str(&scalar(yaml_double(*x))),
        ParamValue::String(t) => out.push_str(&scalar(yaml_string(t))),
        ParamValue::IntegerArray(a) if a.is_empty() => out.push_str(&scalar("[]".into())),
        ParamValue::DoubleArray(a) if a.is_empty() => out.push_str(&scalar("[]".into())),
        ParamValue::IntegerArray(a) => {
            out.push_str(&format!("{pad}{key}:\n"));
            for v in a {
                out.push_str(&format!("{pad}- {v}\n"));
            }
        }
        ParamValue::DoubleArray(a) => {
            out.push_str(&format!("{pad}{key}:\n"));
            for (i, v) in a.iter().enumerate() {
                if let Some((n, names)) = e.rows
                    && n > 0
                    && i % n == 0
                {
                    let row = names.get(i / n).copied().unwrap_or("?");
                    out.push_str(&format!("{pad}# row {row}\n"));
                }
                out.push_str(&format!("{pad}- {}\n", yaml_double(*v)));
            }
        }
    }
}

/// The file's text for the node `fqn` (`/ns/name`), after a tare in the
/// sensor frame `sensor_frame` measured `n` at `stamp` [s, the node's clock].
pub fn render(fqn: &str, sensor_frame: &str, stamp: f64, n: &MeasuredNoise) -> String {
    let fqn = if fqn.starts_with('/') {
        fqn.to_string()
    } else {
        format!("/{fqn}")
    };
    let header = [
        format!("The wrench sensor's noise, measured by {fqn}'s ~/tare at t = {stamp:.3} s"),
        format!(
            "({} samples, {} outliers rejected, sample period {:.3} ms).",
            n.samples,
            n.rejected,
            n.period * 1e3
        ),
        "Pass it back with: --ros-args --params-file <this file>".to_string(),
    ];
    let values = n.parameters();
    let entries: Vec<Entry> = values
        .iter()
        .map(|(name, value)| noise_entry(name, value, sensor_frame))
        .collect();
    render_parameters(&fqn, &header, &entries)
}

/// A noise parameter with its comment (`sensor.noise_covariance` by rows).
pub fn noise_entry<'a>(name: &'a str, value: &'a ParamValue, sensor_frame: &str) -> Entry<'a> {
    match name {
        "sensor.noise_covariance" => Entry {
            name,
            value,
            comment: vec![
                "sensor.noise_covariance: covariance of one wrench sample in the sensor frame"
                    .into(),
                format!(
                    "'{sensor_frame}', 6x6 row-major over [fx, fy, fz, tx, ty, tz] [N^2, N^2 m, (N m)^2]."
                ),
            ],
            rows: Some((6, &AXES)),
        },
        "sensor.noise_correlation_time" => Entry::new(
            name,
            value,
            &[
                "sensor.noise_correlation_time: integrated autocorrelation time of each channel",
                "[fx, fy, fz, tx, ty, tz] [s] (one sample period: white noise).",
            ],
        ),
        "sensor.bias_drift" => Entry::new(
            name,
            value,
            &[
                "sensor.bias_drift: how far the bias wandered between two tares, per minute",
                "[N, N m], one sigma per axis.",
            ],
        ),
        _ => Entry::new(name, value, &[]),
    }
}

/// `path` with `.tmp` appended to its file name.
fn temporary(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Write `text` to `path` atomically: `PATH.tmp` written and synced, then
/// renamed over `PATH` (a reader sees the old file or the new one, whole).
pub fn write_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    let tmp = temporary(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::param_file;
    use compliant_pivot_core::params::Config;
    use compliant_pivot_core::types::Wrench;
    use nalgebra::Matrix6;

    /// A measurement with correlated channels and awkward numbers.
    fn measured() -> MeasuredNoise {
        let a = Matrix6::from_fn(|i, j| {
            ((i * 7 + j * 3) % 5) as f64 * 0.013 + if i == j { 0.2 } else { 0.0 }
        });
        let covariance = a * a.transpose() * 1.234_567_890_123e-3;
        MeasuredNoise {
            bias: Wrench::default(),
            covariance,
            correlation_time: [1e-3, 2.5e-3, 0.0123456789, 3.2e-2, 1e-3, 1e-7],
            period: 1e-3,
            samples: 2001,
            rejected: 2,
            drift: None,
        }
    }

    #[test]
    fn any_parameters_nest_by_their_groups_and_read_back() {
        let values = [
            ("sensor.tool_mass", ParamValue::Double(0.6)),
            (
                "sensor.tool_com",
                ParamValue::DoubleArray(vec![0.0, 0.01, 0.05]),
            ),
            ("estimator.theta_0", ParamValue::Double(-0.08)),
            (
                "sensor.translation",
                ParamValue::DoubleArray(vec![-0.2, 0.0, 0.0]),
            ),
        ];
        let entries: Vec<Entry> = values
            .iter()
            .map(|(k, v)| Entry::new(k, v, &["a comment"]))
            .collect();
        let text = render_parameters("/cp", &["head".into()], &entries);
        assert!(
            text.starts_with("# head\n/cp:\n  ros__parameters:\n    sensor:\n"),
            "{text}"
        );
        assert_eq!(text.matches("    sensor:\n").count(), 1, "{text}");
        assert!(
            text.find("translation").unwrap() < text.find("estimator:").unwrap(),
            "{text}"
        );
        let mut cfg = Config::default();
        let applied = param_file::apply_text(&mut cfg, &text, "/cp").expect("loads");
        assert_eq!(applied.set, 4, "{applied:?}");
        assert_eq!(cfg.sensor.tool_mass, 0.6);
        assert_eq!(cfg.estimator.theta_0, -0.08);
        assert_eq!(cfg.sensor.translation.x, -0.2);
    }

    #[test]
    fn doubles_stay_doubles_for_every_reader() {
        assert_eq!(yaml_double(0.0), "0.0");
        assert_eq!(yaml_double(2.0), "2.0");
        assert_eq!(yaml_double(1e-12), "1.0e-12");
        assert_eq!(yaml_double(1e20), "1.0e+20");
        assert_eq!(yaml_double(-1.5e-7), "-1.5e-7");
        assert_eq!(yaml_double(0.013), "0.013");
    }

    #[test]
    fn the_file_reads_back_through_the_nodes_loader() {
        let n = measured();
        for fqn in ["/compliant_pivot", "/left/arm/compliant_pivot"] {
            let text = render(fqn, "ft_sensor", 12.5, &n);
            assert!(
                text.contains(&format!("\n{fqn}:\n  ros__parameters:\n    sensor:\n")),
                "{text}"
            );
            let mut cfg = Config::default();
            let applied = param_file::apply_text(&mut cfg, &text, fqn).expect("the file loads");
            assert_eq!(applied.set, 2, "{applied:?}");
            assert!(applied.warnings.is_empty(), "{applied:?}");
            assert_eq!(cfg.sensor.noise_covariance, n.covariance);
            assert_eq!(cfg.sensor.noise_correlation_time, n.correlation_time);
            // Another node's file does not apply.
            let mut other = Config::default();
            assert_eq!(
                param_file::apply_text(&mut other, &text, "/someone_else")
                    .unwrap()
                    .set,
                0
            );
        }
    }

    #[test]
    fn written_atomically_and_loaded_from_the_path() {
        let dir = std::env::temp_dir().join(format!("cp_noise_file_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("noise.yaml");
        std::fs::write(&path, "old").unwrap();
        let n = measured();
        write_atomically(&path, &render("/compliant_pivot", "ft", 0.0, &n)).unwrap();
        assert!(!temporary(&path).exists());
        let mut cfg = Config::default();
        param_file::apply_file(&mut cfg, &path, "/compliant_pivot").unwrap();
        assert_eq!(cfg.sensor.noise_covariance, n.covariance);
        assert_eq!(cfg.sensor.noise_correlation_time, n.correlation_time);
        // A directory that does not exist: an error, no temporary left.
        let missing = dir.join("no/such/dir/noise.yaml");
        assert!(write_atomically(&missing, "x").is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
