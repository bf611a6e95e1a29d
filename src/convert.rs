//! Conversions between the ROS messages and the engine's nalgebra types, and
//! the sanitising that keeps non-finite numbers off every topic.

use crate::ros::msg::{self, ContactState, Header, ShortStr, Time};
use compliant_pivot_core::report::Report;
use compliant_pivot_core::types::{Twist, Wrench};
use nalgebra::{Isometry3, Matrix6, Quaternion, Translation3, UnitQuaternion, Vector3};

pub fn vec3(v: &msg::Vector3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

pub fn to_vec3(v: &Vector3<f64>) -> msg::Vector3 {
    msg::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

pub fn wrench(w: &msg::Wrench) -> Wrench {
    Wrench {
        force: vec3(&w.force),
        torque: vec3(&w.torque),
    }
}

/// An isometry from a position and an orientation; `Err` if not finite or the
/// quaternion is far from unit length (a zero quaternion is an error, not the identity).
pub fn isometry(p: [f64; 3], q: &msg::Quaternion) -> Result<Isometry3<f64>, String> {
    let all = [p[0], p[1], p[2], q.x, q.y, q.z, q.w];
    if all.iter().any(|x| !x.is_finite()) {
        return Err("pose holds a non-finite number".into());
    }
    let quat = Quaternion::new(q.w, q.x, q.y, q.z);
    let n = quat.norm();
    if (n - 1.0).abs() > 1e-2 {
        return Err(format!("orientation quaternion has norm {n:.4}, not 1"));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(quat),
    ))
}

pub fn pose_to_iso(p: &msg::Pose) -> Result<Isometry3<f64>, String> {
    isometry([p.position.x, p.position.y, p.position.z], &p.orientation)
}

pub fn transform_to_iso(t: &msg::Transform) -> Result<Isometry3<f64>, String> {
    isometry(
        [t.translation.x, t.translation.y, t.translation.z],
        &t.rotation,
    )
}

pub fn iso_to_pose(iso: &Isometry3<f64>) -> msg::Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.into_inner();
    let pose = msg::Pose {
        position: msg::Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: msg::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    };
    let finite = [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
        .iter()
        .all(|x| x.is_finite());
    if finite {
        pose
    } else {
        msg::Pose {
            position: msg::Point::default(),
            orientation: msg::IDENTITY,
        }
    }
}

/// `x` if finite, else 0 (counting the replacement in `bad`).
pub fn fin(x: f64, bad: &mut usize) -> f64 {
    if x.is_finite() {
        x
    } else {
        *bad += 1;
        0.0
    }
}

fn fin_arr<const N: usize>(a: &[f64; N], bad: &mut usize) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = fin(*x, bad);
    }
    out
}

/// The twist as a message; `None` if any component is not finite.
pub fn twist_msg(t: &Twist) -> Option<msg::Twist> {
    let all = t.linear.iter().chain(t.angular.iter());
    if all.into_iter().any(|x| !x.is_finite()) {
        return None;
    }
    Some(msg::Twist {
        linear: to_vec3(&t.linear),
        angular: to_vec3(&t.angular),
    })
}

/// ContactState from the engine's report, every number finite (a
/// replaced number is noted in `fault`).
pub fn contact_state(r: &Report, stamp: Time, frame: &str) -> ContactState {
    let mut bad = 0;
    let mut s = ContactState {
        header: Header {
            stamp,
            frame_id: frame.into(),
        },
        mode: r.mode as u8,
        x_c: fin(r.x_c, &mut bad),
        theta_c: fin(r.theta_c, &mut bad),
        f_c: fin(r.f_c, &mut bad),
        k_s: fin(r.k_s, &mut bad),
        covariance: fin_arr(&r.covariance, &mut bad),
        x_e: fin(r.x_e, &mut bad),
        y_e: fin(r.y_e, &mut bad),
        theta_e: fin(r.theta_e, &mut bad),
        f_e: fin(r.f_e, &mut bad),
        tau_e: fin(r.tau_e, &mut bad),
        innovation: fin_arr(&r.innovation, &mut bad),
        nis: fin(r.nis, &mut bad),
        x_d: fin(r.x_d, &mut bad),
        theta_d: fin(r.theta_d, &mut bad),
        f_d: fin(r.f_d, &mut bad),
        error: fin_arr(&r.error, &mut bad),
        command: fin_arr(&r.command, &mut bad),
        in_contact: r.in_contact,
        saturated: r.saturated,
        force_guard: r.force_guard,
        adapting: r.adapting,
        initialised: r.initialised,
        health: r.health.0,
        update: ShortStr::display(&r.update),
        fault: r.fault.map(|f| f.to_string()).unwrap_or_default(),
    };
    if bad > 0 {
        let note = format!("{bad} non-finite values reported as 0");
        s.fault = if s.fault.is_empty() {
            note
        } else {
            format!("{}; {note}", s.fault)
        };
    }
    s
}

/// Row-major 6x6 covariance, finite.
pub fn covariance36(m: &Matrix6<f64>) -> msg::F64Array<36> {
    let mut out = [0.0; 36];
    let mut bad = 0;
    for r in 0..6 {
        for c in 0..6 {
            out[r * 6 + c] = fin(m[(r, c)], &mut bad);
        }
    }
    msg::F64Array(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip_and_rejections() {
        let q = msg::Quaternion {
            x: 0.0,
            y: 0.0,
            z: (0.25f64).sin(),
            w: (0.25f64).cos(),
        };
        let iso = isometry([1.0, 2.0, 3.0], &q).unwrap();
        let p = iso_to_pose(&iso);
        assert!((p.orientation.z - q.z).abs() < 1e-12 && (p.position.y - 2.0).abs() < 1e-12);
        assert!(isometry([f64::NAN, 0.0, 0.0], &msg::IDENTITY).is_err());
        assert!(isometry([0.0; 3], &msg::Quaternion::default()).is_err());
    }

    #[test]
    fn covariance_is_row_major() {
        let mut m = Matrix6::zeros();
        m[(0, 1)] = 1.0;
        m[(1, 0)] = 2.0;
        m[(5, 5)] = f64::NAN;
        let c = covariance36(&m);
        assert_eq!(c.0[1], 1.0);
        assert_eq!(c.0[6], 2.0);
        assert_eq!(c.0[35], 0.0);
    }

    #[test]
    fn nan_twist_is_refused() {
        let mut t = Twist::default();
        assert!(twist_msg(&t).is_some());
        t.angular.y = f64::INFINITY;
        assert!(twist_msg(&t).is_none());
    }
}
