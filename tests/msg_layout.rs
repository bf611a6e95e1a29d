//! The hand-written Rust message structs of `src/ros/msg.rs` against the
//! interface files they mirror: same fields, same order, same types (CDR
//! serialises in declaration order, so this is the wire format).
//!
//! - custom interfaces: `msg/compliant_pivot_msgs` (ContactState, the
//!   Manipulate action's goal, result and feedback) and the `msg/tf2_msgs` shim;
//! - standard ones: the `.msg`/`.srv` files installed with the ROS 2 wheels in
//!   the venv of `scripts/setup_venv.sh` (`<repo>/.venv/share`, or
//!   `$ROS_SHARE_DIR`). Without the venv those checks are skipped with a note,
//!   except under CI (`CI` set), where that is a failure.

use compliant_pivot::ros::msg::*;
use std::path::{Path, PathBuf};

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64", "string", "wstring",
];

/// `(name, type)` of the fields of one interface section, types fully
/// qualified (`pkg/Type`), `byte`/`char` as `uint8` (same CDR encoding).
fn parse_fields(text: &str, package: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut toks = line.split_whitespace();
        let (Some(ty), Some(name)) = (toks.next(), toks.next()) else {
            panic!("unparsable line: {line}");
        };
        if name.contains('=')
            || toks.clone().next() == Some("=")
            || toks.clone().next().is_some_and(|t| t.starts_with('='))
        {
            continue; // a constant
        }
        let (base, suffix) = match ty.find('[') {
            Some(i) => (&ty[..i], &ty[i..]),
            None => (ty, ""),
        };
        let base = match base {
            "byte" | "char" => "uint8".to_string(),
            b if PRIMITIVES.contains(&b) || b.starts_with("string<") => b.to_string(),
            b if b.contains('/') => b.replace("/msg/", "/"),
            b => format!("{package}/{b}"),
        };
        out.push((name.to_string(), format!("{base}{suffix}")));
    }
    out
}

fn rust_fields<T: RosMsg>() -> Vec<(String, String)> {
    T::fields()
        .into_iter()
        .map(|(n, t)| (n.to_string(), t))
        .collect()
}

fn assert_same<T: RosMsg>(file: &Path, expected: Vec<(String, String)>) {
    let actual = rust_fields::<T>();
    assert_eq!(
        actual,
        expected,
        "Rust struct {}/{} does not match {}",
        T::PACKAGE,
        T::NAME,
        file.display()
    );
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn check_msg<T: RosMsg>(root: &Path) {
    let file = root
        .join(T::PACKAGE)
        .join("msg")
        .join(format!("{}.msg", T::NAME));
    assert_same::<T>(&file, parse_fields(&read(&file), T::PACKAGE));
}

#[test]
fn custom_messages_match_msg_dir() {
    let root = repo().join("msg");
    check_msg::<ContactState>(&root);
    check_msg::<CalibratedValue>(&root);
    check_msg::<TFMessage>(&root);
}

/// An action file's three parts against the goal, result and feedback structs.
fn check_action<G: RosMsg, R: RosMsg, F: RosMsg>(name: &str) {
    let file = repo().join(format!("msg/compliant_pivot_msgs/action/{name}.action"));
    let text = read(&file);
    let parts: Vec<&str> = text.split("\n---").collect();
    assert_eq!(parts.len(), 3, "{}: goal, result, feedback", file.display());
    let pkg = "compliant_pivot_msgs";
    for (n, t) in [
        (G::NAME, "_Goal"),
        (R::NAME, "_Result"),
        (F::NAME, "_Feedback"),
    ] {
        assert_eq!(n, format!("{name}{t}"), "the ROS type names of {name}");
    }
    assert_same::<G>(&file, parse_fields(parts[0], pkg));
    assert_same::<R>(&file, parse_fields(parts[1], pkg));
    assert_same::<F>(&file, parse_fields(parts[2], pkg));
}

#[test]
fn manipulate_action_matches() {
    check_action::<ManipulateGoal, ManipulateResult, ManipulateFeedback>("Manipulate");
}

#[test]
fn calibrate_action_matches() {
    check_action::<CalibrateGoal, CalibrateResult, CalibrateFeedback>("Calibrate");
}

#[test]
fn constants_match() {
    let text = read(&repo().join("msg/compliant_pivot_msgs/msg/ContactState.msg"));
    for (name, value) in [
        ("MODE_IDLE", ContactState::MODE_IDLE),
        ("MODE_APPROACH", ContactState::MODE_APPROACH),
        ("MODE_REGULATE", ContactState::MODE_REGULATE),
        ("MODE_PIVOT", ContactState::MODE_PIVOT),
        ("MODE_HOLD", ContactState::MODE_HOLD),
        ("MODE_FAULT", ContactState::MODE_FAULT),
        ("MODE_CALIBRATE", ContactState::MODE_CALIBRATE),
        ("HEALTH_NIS", ContactState::HEALTH_NIS),
        ("HEALTH_THETA_PINNED", ContactState::HEALTH_THETA_PINNED),
        ("HEALTH_KS_PINNED", ContactState::HEALTH_KS_PINNED),
        ("HEALTH_FORCE", ContactState::HEALTH_FORCE),
        ("HEALTH_HEIGHT", ContactState::HEALTH_HEIGHT),
        ("HEALTH_SKIPPING", ContactState::HEALTH_SKIPPING),
        ("HEALTH_TANGENTIAL", ContactState::HEALTH_TANGENTIAL),
    ] {
        assert!(
            text.contains(&format!("uint8 {name}={value}")),
            "{name}={value}"
        );
    }
    // The engine's modes are numbered as the message's constants.
    use compliant_pivot_core::modes::Mode;
    assert_eq!(Mode::Fault as u8, ContactState::MODE_FAULT);
    assert_eq!(Mode::Pivot as u8, ContactState::MODE_PIVOT);
    assert_eq!(Mode::Calibrate as u8, ContactState::MODE_CALIBRATE);
    // The health bits are the monitor's.
    use compliant_pivot_core::health::Flags;
    assert_eq!(Flags::NIS, ContactState::HEALTH_NIS);
    assert_eq!(Flags::THETA_PINNED, ContactState::HEALTH_THETA_PINNED);
    assert_eq!(Flags::KS_PINNED, ContactState::HEALTH_KS_PINNED);
    assert_eq!(Flags::FORCE, ContactState::HEALTH_FORCE);
    assert_eq!(Flags::HEIGHT, ContactState::HEALTH_HEIGHT);
    assert_eq!(Flags::SKIPPING, ContactState::HEALTH_SKIPPING);
    assert_eq!(Flags::TANGENTIAL, ContactState::HEALTH_TANGENTIAL);
    let action = read(&repo().join("msg/compliant_pivot_msgs/action/Manipulate.action"));
    assert!(action.contains(&format!(
        "uint8 MODE_REGULATE={}",
        ManipulateGoal::MODE_REGULATE
    )));
    assert!(action.contains(&format!("uint8 MODE_PIVOT={}", ManipulateGoal::MODE_PIVOT)));
}

fn ros_share() -> Option<PathBuf> {
    let dir = std::env::var_os("ROS_SHARE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join(".venv/share"));
    if dir.join("geometry_msgs/msg/Pose.msg").exists() {
        Some(dir)
    } else if std::env::var_os("CI").is_some() {
        // CI runs scripts/setup_venv.sh first: a missing venv there is a failure, not a skip.
        panic!(
            "no ROS 2 interface files at {} under CI (scripts/setup_venv.sh should have made them)",
            dir.display()
        );
    } else {
        eprintln!(
            "note: no ROS 2 interface files at {} (run scripts/setup_venv.sh); standard message checks skipped",
            dir.display()
        );
        None
    }
}

#[test]
fn standard_messages_match_the_wheels() {
    let Some(root) = ros_share() else { return };
    check_msg::<Time>(&root);
    check_msg::<Duration>(&root);
    check_msg::<Header>(&root);
    check_msg::<ColorRGBA>(&root);
    check_msg::<Vector3>(&root);
    check_msg::<Point>(&root);
    check_msg::<Quaternion>(&root);
    check_msg::<Pose>(&root);
    check_msg::<PoseStamped>(&root);
    check_msg::<PoseWithCovariance>(&root);
    check_msg::<PoseWithCovarianceStamped>(&root);
    check_msg::<Twist>(&root);
    check_msg::<TwistStamped>(&root);
    check_msg::<Wrench>(&root);
    check_msg::<WrenchStamped>(&root);
    check_msg::<Transform>(&root);
    check_msg::<TransformStamped>(&root);
    check_msg::<KeyValue>(&root);
    check_msg::<DiagnosticStatus>(&root);
    check_msg::<DiagnosticArray>(&root);
    check_msg::<CompressedImage>(&root);
    check_msg::<UVCoordinate>(&root);
    check_msg::<MeshFile>(&root);
    check_msg::<Marker>(&root);
    check_msg::<MarkerArray>(&root);
    check_msg::<Clock>(&root);
}

#[test]
fn trigger_service_matches_the_wheels() {
    let Some(root) = ros_share() else { return };
    let file = root.join("std_srvs/srv/Trigger.srv");
    assert!(file.exists(), "{} missing from the wheels", file.display());
    let text = read(&file);
    let (req, resp) = text.split_once("---").expect("request --- response");
    // An empty request is one placeholder byte on the wire (rosidl's rule).
    assert!(parse_fields(req, "std_srvs").is_empty());
    assert_eq!(
        rust_fields::<TriggerRequest>(),
        vec![(
            "structure_needs_at_least_one_member".to_string(),
            "uint8".to_string()
        )]
    );
    assert_same::<TriggerResponse>(&file, parse_fields(resp, "std_srvs"));
}

#[test]
fn the_parser_sees_what_it_should() {
    let f = parse_fields(
        "uint8 A=1\nfloat64[36] covariance # c\nPoint[] points\nstd_msgs/msg/Header header\nbyte level\nint32 x 5\n",
        "geometry_msgs",
    );
    assert_eq!(
        f,
        vec![
            ("covariance".into(), "float64[36]".into()),
            ("points".into(), "geometry_msgs/Point[]".into()),
            ("header".into(), "std_msgs/Header".into()),
            ("level".into(), "uint8".into()),
            ("x".into(), "int32".into()),
        ]
    );
}
