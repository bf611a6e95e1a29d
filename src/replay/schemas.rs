//! The `ros2msg` schema texts of the replay's outputs, as rosbag2 writes them
//! into MCAP: the message's own definition, then each type it depends on
//! after a line of 80 `=` and `MSG: pkg/Type`. ContactState is the `.msg` file
//! of `msg/`; the standard definitions are those of the Kilted `.msg` files
//! (fields and defaults, comments left out), their layout being the one of
//! the structs in [`crate::ros::msg`] (tests/msg_layout.rs checks those).

const CONTACT_STATE: &str = include_str!("../../msg/compliant_pivot_msgs/msg/ContactState.msg");

/// The definition of a type (`pkg/Type`), dependencies named in full.
fn definition(name: &str) -> Option<&'static str> {
    Some(match name {
        "builtin_interfaces/Time" => "int32 sec\nuint32 nanosec\n",
        "std_msgs/Header" => "builtin_interfaces/Time stamp\nstring frame_id\n",
        "geometry_msgs/Vector3" => "float64 x\nfloat64 y\nfloat64 z\n",
        "geometry_msgs/Point" => "float64 x\nfloat64 y\nfloat64 z\n",
        "geometry_msgs/Quaternion" => "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        "geometry_msgs/Pose" => {
            "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
        }
        "geometry_msgs/PoseWithCovariance" => "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
        "geometry_msgs/PoseWithCovarianceStamped" => {
            "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n"
        }
        "geometry_msgs/Twist" => "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
        "geometry_msgs/TwistStamped" => "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
        "geometry_msgs/Wrench" => "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n",
        "geometry_msgs/WrenchStamped" => "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
        "compliant_pivot_msgs/ContactState" => CONTACT_STATE,
        _ => return None,
    })
}

/// The complex types a definition names, in order of appearance.
fn direct_deps(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .filter_map(|l| l.split_whitespace().next())
        .map(|t| t.split('[').next().unwrap_or(t))
        .filter(|t| t.contains('/') || *t == "Header")
        .map(|t| {
            if t == "Header" {
                "std_msgs/Header".to_string()
            } else {
                t.to_string()
            }
        })
        .collect()
}

/// The full schema text of `name` (`pkg/Type`), dependencies depth first, each once.
pub fn ros2msg(name: &str) -> String {
    fn visit(name: &str, seen: &mut Vec<String>) {
        for d in direct_deps(definition(name).unwrap_or("")) {
            if !seen.contains(&d) {
                seen.push(d.clone());
                visit(&d, seen);
            }
        }
    }
    let mut text = definition(name)
        .unwrap_or_else(|| panic!("no definition for {name}"))
        .to_string();
    let mut deps = Vec::new();
    visit(name, &mut deps);
    for d in deps {
        if !text.ends_with('\n') {
            text.push('\n');
        }
        text.push_str(&"=".repeat(80));
        text.push_str("\nMSG: ");
        text.push_str(&d);
        text.push('\n');
        text.push_str(definition(&d).unwrap_or_else(|| panic!("no definition for {d}")));
    }
    text
}

/// rosbag2's schema name: `pkg/msg/Type`.
pub fn schema_name(name: &str) -> String {
    match name.split_once('/') {
        Some((pkg, ty)) => format!("{pkg}/msg/{ty}"),
        None => name.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dependencies_follow_the_message_once_each() {
        let t = ros2msg("geometry_msgs/PoseWithCovarianceStamped");
        let names: Vec<&str> = t.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
        assert_eq!(
            names,
            [
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion"
            ]
        );
        let c = ros2msg("compliant_pivot_msgs/ContactState");
        assert!(c.starts_with("# Everything"));
        assert!(
            c.contains("\nMSG: std_msgs/Header\n")
                && c.contains("\nMSG: builtin_interfaces/Time\n")
        );
        assert_eq!(
            schema_name("geometry_msgs/TwistStamped"),
            "geometry_msgs/msg/TwistStamped"
        );
    }
}
