//! What a cycle hands to the node: the [`Report`] (`~/state`'s numbers), the
//! [`Output`] (the twist, the contact force, the events), the [`Poses`] (the
//! object pose with its covariance and the target pose, on demand) and the
//! estimator's [`Health`]. Plain values; the node turns them into messages
//! without computing anything.

use crate::health::{Flags, GeometryProblem};
use crate::measurement::SurfaceFrame;
use crate::modes::{Events, Mode};
use crate::status::{FaultKind, UpdateStatus};
use crate::types::{Twist, Wrench};
use nalgebra::{Isometry3, Matrix2, Matrix6, Matrix6x2, Rotation3, UnitQuaternion, Vector3};

/// Everything `~/state` (ContactState) carries, in plain numbers.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Report {
    pub stamp: f64,
    pub mode: Mode,
    pub x_c: f64,
    pub theta_c: f64,
    pub f_c: f64,
    pub k_s: f64,
    /// Row-major over `[x_c, theta_c, f_c, k_s]`.
    pub covariance: [f64; 16],
    pub x_e: f64,
    pub y_e: f64,
    pub theta_e: f64,
    pub f_e: f64,
    pub tau_e: f64,
    pub innovation: [f64; 3],
    pub nis: f64,
    pub x_d: f64,
    pub theta_d: f64,
    pub f_d: f64,
    pub error: [f64; 3],
    pub command: [f64; 3],
    pub in_contact: bool,
    pub saturated: bool,
    pub force_guard: bool,
    pub adapting: bool,
    pub initialised: bool,
    /// The estimate's standing health problems (docs/design.md §4, "Health").
    pub health: Flags,
    pub update: UpdateStatus,
    pub fault: Option<FaultKind>,
    /// Whether the estimate can be trusted (docs/design.md §4, "Lifecycle").
    pub lifecycle: crate::lifecycle::Lifecycle,
}

/// What one cycle produces.
#[derive(Debug, Clone, Copy)]
pub struct Output {
    /// The command: in the configured frame and reference point
    /// (`output.twist_frame`, `output.twist_point`). Zero unless a goal is active
    /// and healthy.
    pub twist: Twist,
    pub report: Report,
    /// Estimated force the surface applies to the object, in surface-frame axes [N].
    pub contact_force: Vector3<f64>,
    /// Goals ended, faults raised or cleared by this call.
    pub events: Events,
}

/// The poses of the last output, in the base frame: computed on demand
/// ([`Engine::poses`](crate::engine::Engine::poses)), not every cycle, since
/// the node publishes them at its output rates only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poses {
    /// Estimated object pose: origin at the contact point, x axis from the
    /// tip towards the grasp point, z axis along `k`.
    pub object_pose: Isometry3<f64>,
    /// Its covariance, `[x y z rx ry rz]` in the base frame (ROS order).
    pub object_covariance: Matrix6<f64>,
    /// Target object pose (for markers), when a goal is active.
    pub target_pose: Option<Isometry3<f64>>,
}

/// Estimator health for `/diagnostics`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Health {
    /// The covariance is symmetric positive definite.
    pub covariance_ok: bool,
    /// Normalised innovation squared of the last update (NaN-free; 0 before any).
    pub nis: f64,
    /// Updates applied and skipped since start.
    pub updates: u64,
    pub skipped: u64,
    /// Why the last skipped update was skipped.
    pub last_skip: Option<UpdateStatus>,
    pub tare_bias: Wrench,
    pub tared: bool,
    /// The estimate's standing health problems (docs/design.md §4, "Health").
    pub problems: Flags,
    /// Re-initialisations after `health.skip_time` of skipped updates.
    pub reinitialisations: u64,
    /// The first-contact check's verdict on the current contact.
    pub geometry: Option<GeometryProblem>,
    /// The measurement noise's adaptive `[wrench, geometry]` scales
    /// (docs/design.md §4, "Adaptation"), and whether one is at
    /// `estimator.noise_scale_max`.
    pub noise_scale: [f64; 2],
    pub noise_saturated: bool,
    /// The running mean NIS is out of its band (a warning while the
    /// adaptation has room).
    pub inconsistent: bool,
}

/// The planar pose `(x, theta)` on the surface as a base-frame pose: origin
/// `o + x t`, x axis at `theta` from `t` towards `n`, z axis along `k`.
pub fn pose_on_surface(s: &SurfaceFrame, x: f64, theta: f64) -> Isometry3<f64> {
    let x_axis = theta.cos() * s.t + theta.sin() * s.n;
    let z_axis = s.k;
    let y_axis = z_axis.cross(&x_axis);
    let rot = Rotation3::from_basis_unchecked(&[x_axis, y_axis, z_axis]);
    Isometry3::from_parts(
        (s.o + x * s.t).into(),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// The `(x_c, theta_c)` block of the covariance mapped to `[x y z rx ry rz]`:
/// position along `t`, rotation about `k`.
pub fn object_covariance(s: &SurfaceFrame, cov: &[f64; 16]) -> Matrix6<f64> {
    let sigma = Matrix2::new(cov[0], cov[1], cov[4], cov[5]);
    let mut j = Matrix6x2::zeros();
    j.fixed_view_mut::<3, 1>(0, 0).copy_from(&s.t);
    j.fixed_view_mut::<3, 1>(3, 1).copy_from(&s.k);
    j * sigma * j.transpose()
}

/// `diag(d)` row-major.
pub fn diag16(d: &nalgebra::Vector4<f64>) -> [f64; 16] {
    let mut out = [0.0; 16];
    for i in 0..4 {
        out[i * 5] = d[i];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covariance_maps_to_position_along_t_and_rotation_about_k() {
        let s = SurfaceFrame {
            o: Vector3::zeros(),
            t: Vector3::x(),
            n: Vector3::z(),
            k: -Vector3::y(),
        };
        let mut cov = [0.0; 16];
        cov[0] = 4.0;
        cov[1] = 1.0;
        cov[4] = 1.0;
        cov[5] = 9.0;
        let m = object_covariance(&s, &cov);
        assert_eq!(m[(0, 0)], 4.0);
        assert_eq!(m[(4, 4)], 9.0);
        assert_eq!(m[(0, 4)], -1.0);
        assert_eq!(m[(2, 2)], 0.0);
        let p = pose_on_surface(&s, 0.2, 0.0);
        assert_eq!(p.translation.vector, Vector3::new(0.2, 0.0, 0.0));
    }

    #[test]
    fn the_object_pose_is_turned_by_theta_from_t_towards_n_about_k() {
        // A surface frame turned: t = y, n = z, k = x; its origin moved.
        let s = SurfaceFrame {
            o: Vector3::new(0.5, -0.25, 1.0),
            t: Vector3::y(),
            n: Vector3::z(),
            k: Vector3::x(),
        };
        let th: f64 = 0.3;
        let p = pose_on_surface(&s, 0.2, th);
        assert!((p.translation.vector - Vector3::new(0.5, -0.05, 1.0)).norm() < 1e-15);
        let x_axis = Vector3::new(0.0, th.cos(), th.sin());
        assert!((p.rotation * Vector3::x() - x_axis).norm() < 1e-15);
        assert!((p.rotation * Vector3::z() - Vector3::x()).norm() < 1e-15);
        // y = z x x, the frame right-handed.
        assert!((p.rotation * Vector3::y() - Vector3::x().cross(&x_axis)).norm() < 1e-15);
        // The covariance along t = y and about k = x.
        let mut cov = [0.0; 16];
        cov[0] = 4.0;
        cov[1] = 1.0;
        cov[4] = 2.0;
        cov[5] = 9.0;
        let m = object_covariance(&s, &cov);
        assert_eq!(
            (m[(1, 1)], m[(3, 3)], m[(1, 3)], m[(3, 1)]),
            (4.0, 9.0, 1.0, 2.0)
        );
        assert_eq!(m[(0, 0)] + m[(2, 2)] + m[(4, 4)] + m[(5, 5)], 0.0);
    }

    #[test]
    fn diag16_is_row_major() {
        let d = diag16(&nalgebra::Vector4::new(1.0, 2.0, 3.0, 4.0));
        let mut want = [0.0; 16];
        (want[0], want[5], want[10], want[15]) = (1.0, 2.0, 3.0, 4.0);
        assert_eq!(d, want);
    }
}
