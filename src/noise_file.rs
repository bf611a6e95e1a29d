//! `--noise-file PATH`: after every tare that measured the noise, the two
//! parameters it set (`sensor.noise_covariance`, `sensor.noise_correlation_time`)
//! written as a ROS 2 parameter file in `ros2 param dump`'s layout (the
//! node's fully qualified name, `ros__parameters:`, nested keys, block
//! sequences), so that `--ros-args --params-file PATH` starts the node with
//! them. Written atomically: `PATH.tmp`, then renamed over `PATH`.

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

/// The file's text for the node `fqn` (`/ns/name`), after a tare in the
/// sensor frame `sensor_frame` measured `n` at `stamp` [s, the node's clock].
pub fn render(fqn: &str, sensor_frame: &str, stamp: f64, n: &MeasuredNoise) -> String {
    let fqn = if fqn.starts_with('/') {
        fqn.to_string()
    } else {
        format!("/{fqn}")
    };
    let values = n.parameters();
    let array = |name: &str| -> Vec<f64> {
        match values.iter().find(|(k, _)| *k == name).map(|(_, v)| v) {
            Some(ParamValue::DoubleArray(a)) => a.clone(),
            _ => Vec::new(),
        }
    };
    let cov = array("sensor.noise_covariance");
    let tau = array("sensor.noise_correlation_time");
    let mut out = String::new();
    out.push_str(&format!(
        "# The wrench sensor's noise, measured by {fqn}'s ~/tare at t = {stamp:.3} s\n\
         # ({} samples, {} outliers rejected, sample period {:.3} ms).\n\
         # Pass it back with: --ros-args --params-file <this file>\n",
        n.samples,
        n.rejected,
        n.period * 1e3
    ));
    out.push_str(&format!("{fqn}:\n  ros__parameters:\n    sensor:\n"));
    out.push_str(&format!(
        "      # sensor.noise_covariance: covariance of one wrench sample in the sensor frame\n\
         \x20     # '{sensor_frame}', 6x6 row-major over [fx, fy, fz, tx, ty, tz] [N^2, N^2 m, (N m)^2].\n\
         \x20     noise_covariance:\n"
    ));
    for (r, row) in cov.chunks(6).enumerate() {
        out.push_str(&format!(
            "      # row {}\n",
            AXES.get(r).copied().unwrap_or("?")
        ));
        for v in row {
            out.push_str(&format!("      - {}\n", yaml_double(*v)));
        }
    }
    out.push_str(
        "      # sensor.noise_correlation_time: integrated autocorrelation time of each channel\n\
         \x20     # [fx, fy, fz, tx, ty, tz] [s] (one sample period: white noise).\n\
         \x20     noise_correlation_time:\n",
    );
    for v in &tau {
        out.push_str(&format!("      - {}\n", yaml_double(*v)));
    }
    out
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
        }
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
