//! Parameter files and values: sections matched as rcl matches them, nested
//! keys, and a clear error naming the key, the value and the reason for each
//! bad input.

use compliant_pivot::ros::param_file::{self, Applied, entries};
use compliant_pivot_core::params::{Config, PARAMS, ParamError, ParamKind, ParamValue};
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

/// The defaults with the file applied for the node `fqn`: what the node starts with.
fn load(path: &std::path::Path, fqn: &str) -> Result<Config, ParamError> {
    let mut c = Config::default();
    param_file::apply_file(&mut c, path, fqn)?;
    Ok(c)
}

fn load_text(text: &str, fqn: &str) -> Result<(Config, Applied), ParamError> {
    let mut c = Config::default();
    let a = param_file::apply_text(&mut c, text, fqn)?;
    Ok((c, a))
}

#[test]
fn shipped_files_load_and_default_yaml_equals_the_built_in_defaults() {
    let d = load(&repo_file("config/default.yaml"), "/compliant_pivot").unwrap();
    assert_eq!(
        d,
        Config::default(),
        "config/default.yaml drifted from the code's defaults"
    );
    // One node per PR2 arm, in its namespace: the common section and the arm's.
    use compliant_pivot_core::params::Axis;
    for (ns, side) in [("/left_arm", "l"), ("/right_arm", "r")] {
        let pr2 = load(
            &repo_file("config/pr2.yaml"),
            &format!("{ns}/compliant_pivot"),
        )
        .unwrap();
        assert_eq!(
            pr2.frames.end_effector,
            format!("{side}_gripper_tool_frame")
        );
        assert_eq!(pr2.frames.sensor, format!("{side}_force_torque_link"));
        assert_eq!(pr2.frames.base, "torso_lift_link");
        assert_eq!(pr2.end_effector.angle_axis, Axis::parse("-x").unwrap());
        assert_eq!(pr2.sensor.translation.x, -0.18);
    }
    // A node outside both namespaces gets the common part only.
    let other = load(&repo_file("config/pr2.yaml"), "/compliant_pivot").unwrap();
    assert_eq!(other.frames.base, "torso_lift_link");
    assert_eq!(
        other.frames.end_effector,
        Config::default().frames.end_effector
    );
}

#[test]
fn default_yaml_documents_every_parameter() {
    let text = std::fs::read_to_string(repo_file("config/default.yaml")).unwrap();
    let items = entries(&text, "/compliant_pivot").unwrap();
    for p in PARAMS {
        assert!(
            items.iter().any(|e| e.name == p.name),
            "config/default.yaml lacks {}",
            p.name
        );
    }
}

#[test]
fn node_name_and_wildcard_sections_with_nested_keys() {
    let f = file(
        "/**:\n  ros__parameters:\n    controller:\n      max_twist: [0.05, 0.05, 0.02]\n    estimator:\n      adapt_stiffness: true\n\
         /left_arm/compliant_pivot:\n  ros__parameters:\n    estimator.ks_initial: 0.2\n\
         other_node:\n  ros__parameters:\n    estimator:\n      ks_initial: 5.0\n",
    );
    let c = load(&f.0, "/left_arm/compliant_pivot").unwrap();
    assert_eq!(c.controller.max_twist[2], 0.02);
    assert!(c.estimator.adapt_stiffness);
    assert_eq!(c.estimator.ks_initial, 0.2);
    // Sections apply in file order: here the node's own section comes last.
    let f = file(
        "/**:\n  ros__parameters:\n    approach:\n      speed: 0.02\n/left_arm/compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.03\n",
    );
    assert_eq!(
        load(&f.0, "/left_arm/compliant_pivot")
            .unwrap()
            .approach
            .speed,
        0.03
    );
    assert_eq!(load(&f.0, "/compliant_pivot").unwrap().approach.speed, 0.02);
}

fn file_error(text: &str) -> String {
    let f = file(text);
    let e = load(&f.0, "/compliant_pivot").unwrap_err();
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
        m.contains("controller.regulation_gains") && m.contains("within [0, 100]"),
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
    assert!(m.contains("pose_source") && m.contains("camera"), "{m}");
    let m = file_error("compliant_pivot:\n  ros__parameters:\n    frames:\n      base: ''\n");
    assert!(m.contains("frames.base") && m.contains("empty"), "{m}");
    let m = file_error(
        "compliant_pivot:\n  ros__parameters:\n    controller:\n      force_guard: [-0.5, -3.0]\n",
    );
    assert!(m.contains("controller.force_guard"), "{m}");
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
    assert!(
        matches!(
            e,
            ParamError::WrongType {
                expected: ParamKind::Bool,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(c, before, "a rejected value changed the configuration");
    c.set_at_runtime(
        "controller.regulation_gains",
        &ParamValue::DoubleArray(vec![2.0, 1.0, 0.7]),
    )
    .unwrap();
    assert_eq!(c.controller.regulation_gains[0], 2.0);
    // As rcl: a double parameter refuses an integer (no implicit type change).
    let e = c
        .set_at_runtime("approach.timeout", &ParamValue::parse("20").unwrap())
        .unwrap_err();
    assert!(
        matches!(
            e,
            ParamError::WrongType {
                expected: ParamKind::Double,
                got: ParamKind::Integer,
                ..
            }
        ),
        "{e}"
    );
    c.set_at_runtime("approach.timeout", &ParamValue::parse("20.0").unwrap())
        .unwrap();
    assert_eq!(c.approach.timeout, 20.0);
}

/// docs/parameters.md's parameter reference is the generated table, so the docs cannot drift.
#[test]
fn docs_parameter_reference_is_current() {
    let doc = std::fs::read_to_string(repo_file("docs/parameters.md")).unwrap();
    let begin = "<!-- parameters:begin -->\n";
    let end = "<!-- parameters:end -->";
    let start = doc
        .find(begin)
        .expect("docs/parameters.md lacks the parameters:begin marker")
        + begin.len();
    let stop = doc[start..]
        .find(end)
        .expect("docs/parameters.md lacks the parameters:end marker")
        + start;
    let expected = compliant_pivot_core::params::reference_table();
    assert!(
        doc[start..stop].trim() == expected.trim(),
        "docs/parameters.md parameter table is stale; regenerate it with\n  cargo run --bin compliant_pivot -- --print-params\n"
    );
}

/// rcl's rules, case by case: which sections apply to which node, what is
/// ignored, what is an error.
#[test]
fn sections_apply_as_rcl_applies_them() {
    const DEFAULT_SPEED: f64 = 0.01;
    struct Case {
        what: &'static str,
        text: &'static str,
        fqn: &'static str,
        /// `Some(speed)`: loads with that approach.speed; `None`: an error.
        speed: Option<f64>,
        warnings: usize,
    }
    let cases = [
        Case {
            what: "a file for another node name leaves the defaults",
            text: "compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.02\n",
            fqn: "/other",
            speed: Some(DEFAULT_SPEED),
            warnings: 0,
        },
        Case {
            what: "a bare node name is the root namespace only",
            text: "compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.02\n",
            fqn: "/left_arm/compliant_pivot",
            speed: Some(DEFAULT_SPEED),
            warnings: 0,
        },
        Case {
            what: "nested namespace keys",
            text: "left_arm:\n  compliant_pivot:\n    ros__parameters:\n      approach:\n        speed: 0.02\n",
            fqn: "/left_arm/compliant_pivot",
            speed: Some(0.02),
            warnings: 0,
        },
        Case {
            what: "/* is one namespace token",
            text: "/*/compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.02\n",
            fqn: "/left_arm/compliant_pivot",
            speed: Some(0.02),
            warnings: 0,
        },
        Case {
            what: "/* does not match the root namespace",
            text: "/*/compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.02\n",
            fqn: "/compliant_pivot",
            speed: Some(DEFAULT_SPEED),
            warnings: 0,
        },
        Case {
            what: "/** matches any depth",
            text: "/**/compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.02\n",
            fqn: "/a/b/compliant_pivot",
            speed: Some(0.02),
            warnings: 0,
        },
        Case {
            what: "/** with keys of other nodes and of launch: ignored with warnings",
            text: "/**:\n  ros__parameters:\n    use_sim_time: false\n    robot_description: '<robot/>'\n    qos_overrides:\n      /parameter_events:\n        publisher:\n          depth: 1000\n    approach:\n      speed: 0.02\n",
            fqn: "/compliant_pivot",
            speed: Some(0.02),
            warnings: 2,
        },
        Case {
            what: "an unknown key in the node's own section is an error",
            text: "compliant_pivot:\n  ros__parameters:\n    robot_description: '<robot/>'\n",
            fqn: "/compliant_pivot",
            speed: None,
            warnings: 0,
        },
        Case {
            what: "later sections win, in file order",
            text: "/left_arm/compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.03\n/**:\n  ros__parameters:\n    approach:\n      speed: 0.02\n",
            fqn: "/left_arm/compliant_pivot",
            speed: Some(0.02),
            warnings: 0,
        },
        Case {
            what: "an integer for a double is refused as rcl refuses it",
            text: "/**:\n  ros__parameters:\n    approach:\n      timeout: 20\n",
            fqn: "/compliant_pivot",
            speed: None,
            warnings: 0,
        },
    ];
    for c in cases {
        match (load_text(c.text, c.fqn), c.speed) {
            (Ok((cfg, applied)), Some(speed)) => {
                assert_eq!(cfg.approach.speed, speed, "{}", c.what);
                assert_eq!(
                    applied.warnings.len(),
                    c.warnings,
                    "{}: {:?}",
                    c.what,
                    applied.warnings
                );
            }
            (Err(e), None) => assert!(e.key().is_some() || !e.to_string().is_empty(), "{}", c.what),
            (got, want) => panic!("{}: got {got:?}, wanted speed {want:?}", c.what),
        }
    }
    // The shipped default file under a renamed node: defaults, no error (rcl starts).
    let c = load(&repo_file("config/default.yaml"), "/other").unwrap();
    assert_eq!(c, Config::default());
}

/// A parameter file of before the noise had units (per-step numbers) is
/// refused by name, not read in the new units.
#[test]
fn a_file_with_the_old_per_step_noise_names_is_refused() {
    for old in [
        "process_noise: [0.01, 0.01, 0.001]",
        "measurement_noise: [200.0, 10.0, 5000.0]",
        "torque_noise: 300.0",
        "height_noise: 10.0",
        "stiffness_noise: 3.0e-4",
    ] {
        let key = old.split(':').next().unwrap();
        let m = file_error(&format!(
            "compliant_pivot:\n  ros__parameters:\n    estimator:\n      {old}\n"
        ));
        assert!(
            m.contains(&format!("'estimator.{key}' is not known")),
            "{m}"
        );
    }
}

#[test]
fn a_file_with_three_errors_reports_all_three() {
    let text = "/compliant_pivot:\n  ros__parameters:\n    estimator:\n      ks_initial: -1.0\n      nis_gate: 'x'\n    safety:\n      max_speed_typo: 1.0\n";
    let e = load_text(text, "/compliant_pivot").unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("3 errors: "), "{msg}");
    for key in [
        "estimator.ks_initial",
        "estimator.nis_gate",
        "safety.max_speed_typo",
    ] {
        assert!(msg.contains(key), "{key} missing from: {msg}");
    }
    // One error is reported as itself.
    let one = "/**:\n  ros__parameters:\n    estimator:\n      ks_initial: -1.0\n";
    let e = load_text(one, "/compliant_pivot").unwrap_err().to_string();
    assert!(
        !e.contains("errors:") && e.contains("estimator.ks_initial"),
        "{e}"
    );
}

#[test]
fn a_relational_error_names_the_parameter_being_set_and_the_other() {
    let mut cfg = Config::default();
    // ks_min set above ks_max: ks_min is blamed, with ks_max and its value.
    let e = cfg
        .set_at_runtime("estimator.ks_min", &ParamValue::Double(20.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'estimator.ks_min'") && e.contains("must be below estimator.ks_max (10.0)"),
        "{e}"
    );
    // ks_max set below ks_min: ks_max is blamed.
    let e = cfg
        .set_at_runtime("estimator.ks_max", &ParamValue::Double(0.001))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'estimator.ks_max'")
            && e.contains("must be greater than estimator.ks_min (0.01)"),
        "{e}"
    );
    // Nothing changed.
    assert_eq!(cfg, Config::default());
}
