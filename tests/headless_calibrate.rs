//! The `~/calibrate` action through the node's own core (`NodeCore`) against
//! the mock PR2's physics, headless (src/headless: simulated time, no DDS):
//! a grasp and a tool the node is not told calibrate within their reported
//! uncertainty and are applied; a cancel gives a zero twist at the next
//! output; a calibration that fails its own checks changes nothing.

use compliant_pivot::headless::mock::{MockConfig, MockNode};
use compliant_pivot::headless::{self, CalibrateSpec, CalibrationRecord, RunSpec};
use compliant_pivot::ros::param_file;
use compliant_pivot_core::params::Config;
use compliant_pivot_sim::PhysicsParams;

/// The truths the node is not told (its defaults: theta_0 0, ks_initial
/// 0.17, no tool): a linear grasp of 0.3 N m/rad at rest offset 0.08 rad, a
/// tool of 0.6 kg, an untared sensor bias.
fn physics() -> PhysicsParams {
    PhysicsParams {
        theta_0: 0.08,
        spring_k0: 0.3,
        spring_c3: 0.0,
        tool_mass: 0.6,
        tool_com: [0.03, 0.01, -0.02],
        sensor_bias_force: [0.6, -0.4, 1.1],
        sensor_bias_torque: [0.02, -0.015, 0.01],
        seed: Some(3),
        ..PhysicsParams::default()
    }
}

fn spec(physics: PhysicsParams, calibrate: CalibrateSpec) -> RunSpec {
    RunSpec {
        mock: MockConfig {
            physics,
            // The mock's tag jitter (1 mm, 2 mrad at 20 Hz): the grasp fit
            // weighs each plateau's height and angle by it (neglected, it
            // gave theta_0 -0.30 +- 0.08 rad for 0.08 on this seed).
            node: MockNode::default(),
        },
        goal: None,
        calibrate: Some(calibrate),
        settle: 1.0,
        tare: 2.6,
        tare_wait: 0.0,
        margin: 10.0,
        probe: 0.5,
    }
}

fn calibrate(physics: PhysicsParams, step: CalibrateSpec) -> (CalibrationRecord, Config) {
    // The DDS protocol's fixed 2 s tare (scripts/experiments/protocol.py, FIXED_TARE).
    let mut cfg = Config::default();
    cfg.sensor.tare_time = 2.0;
    cfg.sensor.tare_samples = 0.0;
    let rec = headless::run(&spec(physics, step), cfg.clone()).expect("the run starts");
    assert!(
        rec.tare.as_ref().is_some_and(|t| t.success),
        "{:?}",
        rec.tare
    );
    (rec.calibration.expect("the calibrate step ran"), cfg)
}

fn value<'a>(
    c: &'a CalibrationRecord,
    name: &str,
) -> &'a compliant_pivot::ros::msg::CalibratedValue {
    c.result
        .values
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("{name} in {:?}", c.result.values))
}

#[test]
fn an_untold_grasp_and_tool_calibrate_within_four_std_and_are_applied() {
    let dir = std::env::temp_dir().join(format!("cp_headless_cal_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("grasp.yaml");
    let step = CalibrateSpec {
        parameter_file: file.to_string_lossy().into(),
        ..Default::default()
    };
    let (c, told) = calibrate(physics(), step);
    assert!(c.accepted);
    assert!(c.result.success, "{}", c.result.message);
    eprintln!("{}", c.result.message);
    assert_eq!(c.status, 4, "SUCCEEDED");
    assert!(c.duration < 60.0, "{} s", c.duration);
    let p = physics();
    let within = |name: &str, k: usize, truth: f64| {
        let v = value(&c, name);
        let (got, std) = (v.value[k], v.std[k]);
        assert!(
            std > 0.0 && (got - truth).abs() <= 4.0 * std,
            "{name}[{k}]: {got} +- {std}, truth {truth}"
        );
    };
    within("estimator.theta_0", 0, p.theta_0);
    within("estimator.ks_initial", 0, p.spring_k0);
    within("sensor.tool_mass", 0, p.tool_mass);
    // The centre of mass in the sensor frame (the mount has no rotation).
    for k in 0..3 {
        within(
            "sensor.tool_com",
            k,
            p.tool_com[k] - p.sensor_translation[k],
        );
    }
    for k in 0..3 {
        within("bias", k, p.sensor_bias_force[k]);
        within("bias", 3 + k, p.sensor_bias_torque[k]);
    }
    assert_eq!(value(&c, "estimator.theta_0").frame, "grasp");
    assert_eq!(value(&c, "sensor.tool_com").frame, told.frames.sensor);
    // Applied: the engine holds every run-time parameter of the result.
    let held = |name: &str| {
        c.applied
            .iter()
            .find(|(k, _)| k == name)
            .unwrap_or_else(|| panic!("{name} applied: {:?}", c.applied))
            .1
            .clone()
    };
    assert_eq!(
        held("estimator.theta_0"),
        value(&c, "estimator.theta_0").value
    );
    assert_eq!(
        held("estimator.ks_initial"),
        value(&c, "estimator.ks_initial").value
    );
    assert_eq!(
        held("sensor.tool_mass"),
        value(&c, "sensor.tool_mass").value
    );
    assert_eq!(held("sensor.tool_com"), value(&c, "sensor.tool_com").value);
    assert_eq!(held("sensor.noise_covariance").len(), 36);
    assert_ne!(told.estimator.theta_0, held("estimator.theta_0")[0]);
    for (name, _) in &c.applied {
        assert!(c.changed.contains(name), "{name} changed: {:?}", c.changed);
    }
    // The file: the result's text, and it starts a node with the values.
    let text = std::fs::read_to_string(&file).expect("the parameter file");
    assert_eq!(text, c.result.parameters);
    let mut next = Config::default();
    param_file::apply_file(&mut next, &file, "/compliant_pivot").expect("it loads");
    assert_eq!(vec![next.estimator.theta_0], held("estimator.theta_0"));
    assert_eq!(
        vec![next.estimator.ks_initial],
        held("estimator.ks_initial")
    );
    assert_eq!(vec![next.sensor.tool_mass], held("sensor.tool_mass"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cancel_gives_a_zero_twist_at_the_next_output_and_changes_nothing() {
    let step = CalibrateSpec {
        cancel_after: Some(3.0),
        ..Default::default()
    };
    let (c, _) = calibrate(physics(), step);
    failed(&c, 5, "cancelled");
    assert_eq!(
        c.twist_at_cancel,
        Some(0.0),
        "the cancel commands zero at once"
    );
    assert_eq!(
        c.twist_after_cancel,
        Some(0.0),
        "and the next sample's twist is zero"
    );
}

/// Accepted, ended with the action `status` and a message that says `why`
/// and that nothing changed; and nothing did: no parameter differs from
/// before the calibration.
fn failed(c: &CalibrationRecord, status: u8, why: &str) {
    assert!(c.accepted && !c.result.success);
    assert_eq!(c.status, status, "{}", c.result.message);
    for part in [why, "nothing changed"] {
        assert!(c.result.message.contains(part), "{}", c.result.message);
    }
    assert!(c.result.values.is_empty() && c.result.parameters.is_empty());
    assert!(c.applied.is_empty(), "{:?}", c.applied);
    assert!(c.changed.is_empty(), "{:?}", c.changed);
}

#[test]
fn a_start_in_contact_fails_its_checks_and_changes_nothing() {
    // The hand low enough that the tip presses on the surface from the start.
    let p = PhysicsParams {
        initial_planar: [0.25, 0.05, 0.75],
        ..physics()
    };
    let (c, _) = calibrate(p, CalibrateSpec::default());
    // ABORTED, by a check of the calibration's own.
    failed(&c, 6, "calibration failed");
    eprintln!("{}", c.result.message);
}
