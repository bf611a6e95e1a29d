//! `~/markers`: the estimated object (arrow from the contact point towards
//! the grasp, a sphere at the contact), the goal's target, and a status text,
//! for RViz. A pure function of a cycle's output and the engine's poses.

use crate::convert::{self, fin};
use crate::ros::msg::*;
use compliant_pivot_core::report::{Output, Poses};

/// The marker array of `out` with its `poses`, in the base frame `base`.
pub fn markers(out: &Output, poses: &Poses, stamp: Time, base: &str) -> MarkerArray {
    let header = Header {
        stamp,
        frame_id: base.into(),
    };
    let est = convert::iso_to_pose(&poses.object_pose);
    let arrow = Vector3 {
        x: 0.1,
        y: 0.008,
        z: 0.008,
    };
    let dot = Vector3 {
        x: 0.015,
        y: 0.015,
        z: 0.015,
    };
    let markers = vec![
        marker(
            &header,
            "estimate",
            0,
            Marker::ARROW,
            est,
            arrow,
            color(0.1, 0.4, 1.0),
        ),
        marker(
            &header,
            "estimate",
            1,
            Marker::SPHERE,
            est,
            dot,
            color(1.0, 0.5, 0.0),
        ),
        target(&header, poses, est, arrow),
        status(&header, out, est),
    ];
    MarkerArray { markers }
}

fn color(r: f32, g: f32, b: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a: 0.9 }
}

/// One marker to add; the rest of its fields default.
fn marker(
    header: &Header,
    ns: &str,
    id: i32,
    kind: i32,
    pose: Pose,
    scale: Vector3,
    color: ColorRGBA,
) -> Marker {
    Marker {
        header: header.clone(),
        ns: ns.into(),
        id,
        r#type: kind,
        action: Marker::ADD,
        pose,
        scale,
        color,
        ..Default::default()
    }
}

/// The goal's target as an arrow; without a goal, its deletion (RViz would
/// keep showing the last one).
fn target(header: &Header, poses: &Poses, est: Pose, arrow: Vector3) -> Marker {
    let target = marker(
        header,
        "target",
        2,
        Marker::ARROW,
        est,
        arrow,
        color(0.1, 0.9, 0.2),
    );
    match &poses.target_pose {
        Some(t) => Marker {
            pose: convert::iso_to_pose(t),
            ..target
        },
        None => Marker {
            action: Marker::DELETE,
            ..target
        },
    }
}

/// The mode, `f_c`, `theta_c` and any fault as text above the estimate.
fn status(header: &Header, out: &Output, est: Pose) -> Marker {
    let r = &out.report;
    let mut text_pose = est;
    text_pose.position.z += 0.06;
    let mut bad = 0;
    let mut text = format!(
        "{:?}  f_c {:.2} N  theta_c {:.3} rad",
        r.mode,
        fin(r.f_c, &mut bad),
        fin(r.theta_c, &mut bad),
    );
    if let Some(f) = r.fault {
        text.push_str(&format!("  FAULT: {f}"));
    }
    let scale = Vector3 {
        x: 0.0,
        y: 0.0,
        z: 0.02,
    };
    let white = color(1.0, 1.0, 1.0);
    Marker {
        text,
        ..marker(
            header,
            "status",
            3,
            Marker::TEXT_VIEW_FACING,
            text_pose,
            scale,
            white,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use compliant_pivot_core::engine::Engine;
    use compliant_pivot_core::params::Config;
    use compliant_pivot_core::status::FaultKind;

    #[test]
    fn estimate_target_and_status_with_the_fault() {
        let e = Engine::new(Config::default());
        let mut out = e.idle_output(1.0);
        let mut poses = e.poses();
        let m = markers(&out, &poses, Time::default(), "base_link");
        assert_eq!(m.markers.len(), 4);
        assert_eq!(m.markers[2].action, Marker::DELETE, "no goal: no target");
        assert!(m.markers.iter().all(|k| k.header.frame_id == "base_link"));
        out.report.fault = Some(FaultKind::NonFiniteInput);
        poses.target_pose = Some(poses.object_pose);
        let m = markers(&out, &poses, Time::default(), "base_link");
        assert_eq!(m.markers[2].action, Marker::ADD);
        assert!(
            m.markers[3].text.contains("FAULT: non-finite input"),
            "{}",
            m.markers[3].text
        );
    }
}
