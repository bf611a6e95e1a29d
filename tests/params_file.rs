//! Parameter files and values: the sections ROS 2 allows, nested keys, and a
//! clear error naming the key, the value and the reason for each bad input.

use compliant_pivot::params::{Config, PARAMS, ParamError, ParamValue, parse_param_file};
use std::io::Write;

fn file(text: &str) -> tempfile_lite::TempFile {
    tempfile_lite::TempFile::new(text)
}

/// A tiny temp-file helper (no extra crate).
mod tempfile_lite {
    pub struct TempFile(pub std::path::PathBuf);
    impl TempFile {
        pub fn new(text: &str) -> TempFile {
            use std::sync::atomic::{AtomicUsize, Ordering};
            static N: AtomicUsize = AtomicUsize::new(0);
            let path = std::env::temp_dir().join(format!(
                "cp_params_{}_{}.yaml",
                std::process::id(),
                N.fetch_add(1, Ordering::SeqCst)
            ));
            let mut f = std::fs::File::create(&path).unwrap();
            super::Write::write_all(&mut f, text.as_bytes()).unwrap();
            TempFile(path)
        }
    }
    impl Drop for TempFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

fn repo_file(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
}

#[test]
fn shipped_files_load_and_default_yaml_equals_the_built_in_defaults() {
    let d = Config::from_file(&repo_file("config/default.yaml"), "/compliant_pivot").unwrap();
    assert_eq!(
        d,
        Config::default(),
        "config/default.yaml drifted from the code's defaults"
    );
    let pr2 = Config::from_file(&repo_file("config/pr2.yaml"), "/compliant_pivot").unwrap();
    assert_eq!(pr2.frames.end_effector, "l_gripper_tool_frame");
    assert_eq!(pr2.frames.sensor, "l_force_torque_link");
}

#[test]
fn default_yaml_documents_every_parameter() {
    let text = std::fs::read_to_string(repo_file("config/default.yaml")).unwrap();
    let items = parse_param_file(&text, "/compliant_pivot").unwrap();
    for p in PARAMS {
        assert!(
            items.iter().any(|(k, _)| k == p.name),
            "config/default.yaml lacks {}",
            p.name
        );
    }
}

#[test]
fn node_name_and_wildcard_sections_with_nested_keys() {
    let f = file(
        "/**:\n  ros__parameters:\n    controller:\n      max_twist: [0.05, 0.05, 0.02]\n    estimator:\n      adapt_stiffness: true\n\
         compliant_pivot:\n  ros__parameters:\n    estimator.ks_initial: 0.2\n\
         other_node:\n  ros__parameters:\n    estimator:\n      ks_initial: 5.0\n",
    );
    let c = Config::from_file(&f.0, "/left_arm/compliant_pivot").unwrap();
    assert_eq!(c.controller.max_twist[2], 0.02);
    assert!(c.estimator.adapt_stiffness);
    assert_eq!(c.estimator.ks_initial, 0.2);
    // The most specific section wins over /**.
    let f = file(
        "/**:\n  ros__parameters:\n    approach:\n      speed: 0.02\n/left_arm/compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.03\n",
    );
    assert_eq!(
        Config::from_file(&f.0, "/left_arm/compliant_pivot")
            .unwrap()
            .approach
            .speed,
        0.03
    );
    assert_eq!(
        Config::from_file(&f.0, "/compliant_pivot")
            .unwrap()
            .approach
            .speed,
        0.02
    );
}

fn file_error(text: &str) -> String {
    let f = file(text);
    let e = Config::from_file(&f.0, "/compliant_pivot").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&f.0.display().to_string()),
        "no file name in: {msg}"
    );
    msg
}

#[test]
fn bad_files_name_the_file_the_key_and_the_reason() {
    let m = file_error("compliant_pivot:\n  ros__parameters:\n    : [unbalanced\n");
    assert!(m.contains("not valid YAML"), "{m}");
    let m = file_error(
        "compliant_pivot:\n  ros__parameters:\n    controller:\n      regulation_gains: [1.0, -1.0, 0.7]\n",
    );
    assert!(
        m.contains("controller.regulation_gains") && m.contains("> 0"),
        "{m}"
    );
    let m = file_error(
        "compliant_pivot:\n  ros__parameters:\n    controller:\n      max_twist: [0.1, 0.1]\n",
    );
    assert!(
        m.contains("controller.max_twist") && m.contains("expected 3 numbers"),
        "{m}"
    );
    let m = file_error(
        "compliant_pivot:\n  ros__parameters:\n    estimator:\n      ks_min: 2.0\n      ks_max: 1.0\n",
    );
    assert!(
        m.contains("estimator.ks_max") && m.contains("greater than estimator.ks_min"),
        "{m}"
    );
    let m = file_error(
        "compliant_pivot:\n  ros__parameters:\n    estimator:\n      adapt_stifness: true\n",
    );
    assert!(
        m.contains("estimator.adapt_stifness") && m.contains("did you mean"),
        "{m}"
    );
    let m = file_error("compliant_pivot:\n  ros__parameters:\n    pose_source: camera\n");
    assert!(m.contains("pose_source") && m.contains("'camera'"), "{m}");
    let m = file_error("compliant_pivot:\n  ros__parameters:\n    frames:\n      base: ''\n");
    assert!(m.contains("frames.base") && m.contains("empty"), "{m}");
    let m = file_error(
        "compliant_pivot:\n  ros__parameters:\n    controller:\n      force_guard: [-0.5, -3.0]\n",
    );
    assert!(m.contains("controller.force_guard"), "{m}");
    let m = file_error("someone_else:\n  ros__parameters:\n    approach:\n      speed: 0.1\n");
    assert!(m.contains("no section for node"), "{m}");
    let m = file_error("compliant_pivot:\n  parameters:\n    approach:\n      speed: 0.1\n");
    assert!(m.contains("ros__parameters"), "{m}");
    let m = file_error(
        "compliant_pivot:\n  ros__parameters:\n    estimator:\n      initial_covariance: [0.1, 0.1, 0.0, 1e-5]\n",
    );
    assert!(m.contains("estimator.initial_covariance"), "{m}");
}

#[test]
fn runtime_sets_are_validated_and_atomic() {
    let mut c = Config::default();
    let before = c.clone();
    let e = c
        .set_at_runtime(
            "controller.regulation_gains",
            &ParamValue::DoubleArray(vec![1.0, f64::NAN, 0.7]),
        )
        .unwrap_err();
    assert!(
        matches!(e, ParamError::Invalid { .. })
            && e.to_string().contains("controller.regulation_gains")
    );
    let e = c
        .set_at_runtime("frames.base", &ParamValue::String("odom".into()))
        .unwrap_err();
    assert!(matches!(e, ParamError::ReadOnly { .. }));
    let e = c
        .set_at_runtime("estimator.ks_initial", &ParamValue::Double(50.0))
        .unwrap_err();
    assert!(e.to_string().contains("ks_min, estimator.ks_max"), "{e}");
    let e = c
        .set_at_runtime("estimator.adapt_stiffness", &ParamValue::Double(1.0))
        .unwrap_err();
    assert!(e.to_string().contains("true or false"), "{e}");
    assert_eq!(c, before, "a rejected value changed the configuration");
    c.set_at_runtime(
        "controller.regulation_gains",
        &ParamValue::DoubleArray(vec![2.0, 1.0, 0.7]),
    )
    .unwrap();
    assert_eq!(c.controller.regulation_gains[0], 2.0);
    // Integers are accepted where doubles are expected (`-p approach.speed:=1` is common).
    c.set_at_runtime("approach.timeout", &ParamValue::parse("20").unwrap())
        .unwrap();
    assert_eq!(c.approach.timeout, 20.0);
}

/// The README's parameter reference is the generated table, so the docs cannot drift.
#[test]
fn readme_parameter_reference_is_current() {
    let readme = std::fs::read_to_string(repo_file("README.md")).unwrap();
    let begin = "<!-- parameters:begin -->\n";
    let end = "<!-- parameters:end -->";
    let start = readme
        .find(begin)
        .expect("README lacks the parameters:begin marker")
        + begin.len();
    let stop = readme[start..]
        .find(end)
        .expect("README lacks the parameters:end marker")
        + start;
    let expected = compliant_pivot::params::reference_table();
    assert!(
        readme[start..stop].trim() == expected.trim(),
        "README parameter table is stale; regenerate it with\n  cargo run --bin compliant_pivot -- --print-params\n"
    );
}
