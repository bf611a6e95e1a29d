//! Rotations as physics.py writes them (quaternions `[x, y, z, w]`, as in
//! ROS messages), formula for formula, so that the two agree to rounding.

use nalgebra::{Matrix3, Vector3};

pub type Quat = [f64; 4];

/// `R = Rz(yaw) Ry(pitch) Rx(roll)` (the ROS / URDF convention).
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    #[rustfmt::skip]
    let r = Matrix3::new(
        cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
        -sp,     cp * sr,                cp * cr,
    );
    r
}

pub fn quat_to_matrix(q: &Quat) -> Matrix3<f64> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let (x, y, z, w) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    #[rustfmt::skip]
    let r = Matrix3::new(
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w),       2.0 * (x * z + y * w),
        2.0 * (x * y + z * w),       1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
        2.0 * (x * z - y * w),       2.0 * (y * z + x * w),       1.0 - 2.0 * (x * x + y * y),
    );
    r
}

/// Rotation matrix -> unit quaternion with `w >= 0`.
pub fn matrix_to_quat(r: &Matrix3<f64>) -> Quat {
    let (m00, m01, m02) = (r[(0, 0)], r[(0, 1)], r[(0, 2)]);
    let (m10, m11, m12) = (r[(1, 0)], r[(1, 1)], r[(1, 2)]);
    let (m20, m21, m22) = (r[(2, 0)], r[(2, 1)], r[(2, 2)]);
    let tr = m00 + m11 + m22;
    let q = if tr > 0.0 {
        let s = 2.0 * (tr + 1.0).sqrt();
        [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s]
    } else if m00 > m11 && m00 > m22 {
        let s = 2.0 * (1.0 + m00 - m11 - m22).sqrt();
        [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    } else if m11 > m22 {
        let s = 2.0 * (1.0 + m11 - m00 - m22).sqrt();
        [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s]
    } else {
        let s = 2.0 * (1.0 + m22 - m00 - m11).sqrt();
        [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s]
    };
    let q = normalised(q);
    if q[3] < 0.0 { q.map(|c| -c) } else { q }
}

pub fn normalised(q: Quat) -> Quat {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    q.map(|c| c / n)
}

/// Hamilton product `a * b` (apply `b` first, then `a`).
pub fn quat_multiply(a: &Quat, b: &Quat) -> Quat {
    let [ax, ay, az, aw] = *a;
    let [bx, by, bz, bw] = *b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// Exponential map: rotation vector (axis * angle) -> quaternion.
pub fn rotvec_to_quat(v: &Vector3<f64>) -> Quat {
    let (x, y, z) = (v[0], v[1], v[2]);
    let angle = (x * x + y * y + z * z).sqrt();
    if angle < 1e-12 {
        let n = (1.0 + 0.25 * angle * angle).sqrt();
        return [0.5 * x / n, 0.5 * y / n, 0.5 * z / n, 1.0 / n];
    }
    let s = (0.5 * angle).sin() / angle;
    [x * s, y * s, z * s, (0.5 * angle).cos()]
}

pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    #[rustfmt::skip]
    let m = Matrix3::new(
        0.0,   -v[2], v[1],
        v[2],  0.0,   -v[0],
        -v[1], v[0],  0.0,
    );
    m
}

/// physics.py's `_cross`, component for component.
pub fn cross(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternions_and_matrices_round_trip() {
        let r = rpy_to_matrix([0.3, -0.2, 1.1]);
        let q = matrix_to_quat(&r);
        assert!((quat_to_matrix(&q) - r).abs().max() < 1e-14);
        assert!(q[3] >= 0.0);
        let a = rotvec_to_quat(&Vector3::new(0.0, 0.0, 0.5));
        let b = rotvec_to_quat(&Vector3::new(0.0, 0.0, 0.25));
        let ab = quat_multiply(&a, &b);
        let want = rotvec_to_quat(&Vector3::new(0.0, 0.0, 0.75));
        assert!(ab.iter().zip(want).all(|(x, y)| (x - y).abs() < 1e-15));
        let v = Vector3::new(1.0, 2.0, 3.0);
        let w = Vector3::new(-0.5, 0.1, 2.0);
        assert!((skew(&v) * w - v.cross(&w)).norm() < 1e-15);
        assert_eq!(cross(&v, &w), v.cross(&w));
    }
}
