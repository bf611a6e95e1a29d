//! The planar contact model of docs/design.md §3: process `G(x)u`, measurement
//! `h(x)`, their Jacobians `A` and `C`, and the task Jacobian `Jt` with its inverse.
//!
//! State `x = [xc, theta_c, fcy, Ks]`, input `u = [xe_dot, ye_dot, theta_e_dot]`
//! (the grasp-point twist in the surface frame), `dx = xe - xc` with `xe` measured.
//! Every function here is pure; the callers guard `dx -> 0` and `Ks -> 0`.
//! The EKF evaluates each model with its Jacobian at one state
//! ([`process_linearised`], [`measurement_linearised`]): they share
//! `tan(theta_c)` and `cos(theta_c)`, computed once.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

/// `[xc, theta_c, fcy, Ks]`.
pub type State = Vector4<f64>;
/// `[xe_dot, ye_dot, theta_e_dot]`.
pub type Input = Vector3<f64>;

/// Index of each state component.
pub const XC: usize = 0;
pub const THETA: usize = 1;
pub const FCY: usize = 2;
pub const KS: usize = 3;

/// The measurement vector: the three of §3 plus the optional height
/// `ye` (§4). Rows a filter does not use are treated as missing.
pub type Meas = Vector4<f64>;
pub type MeasJacobian = Matrix4<f64>;

/// Which first measurement the filter uses (§4); the parameter
/// `estimator.measurement_form` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementForm {
    /// `y1 = tau_e / fey`, `h1 = dx` (the paper).
    Ratio,
    /// `y1 = tau_e`, `h1 = dx fcy` (no division by the measured force).
    Torque,
}

/// `dx` kept at least `dx_min` in magnitude: the singularity guard of §3,
/// used by the EKF's prediction and the controller alike. `dx = 0` counts as
/// positive (the grasp point ahead of the contact).
pub fn guard_dx(dx: f64, dx_min: f64) -> f64 {
    if dx.abs() < dx_min {
        dx_min.copysign(dx)
    } else {
        dx
    }
}

/// Process model `x_dot = G(x) u` (§3):
///
/// ```text
/// xc_dot      = xe_dot + tan(theta_c) ye_dot
/// theta_c_dot = ye_dot / dx
/// fcy_dot     = ye_dot (Ks + dx tan(theta_c) fcy) / dx^2 - (Ks / dx) theta_e_dot
/// Ks_dot      = 0
/// ```
pub fn process(x: &State, u: &Input, dx: f64) -> State {
    process_at(x, u, dx, x[THETA].tan())
}

/// [`process`] with `t = tan(theta_c)` given.
fn process_at(x: &State, u: &Input, dx: f64, t: f64) -> State {
    let (fcy, ks) = (x[FCY], x[KS]);
    let (xe_dot, ye_dot, th_dot) = (u[0], u[1], u[2]);
    Vector4::new(
        xe_dot + t * ye_dot,
        ye_dot / dx,
        ye_dot * (ks + dx * t * fcy) / (dx * dx) - ks / dx * th_dot,
        0.0,
    )
}

/// `A = d(G(x)u)/dx` (§3), with the corrected entry
/// `A(3,1) = (dx gamma + 2 Ks ye_dot) / dx^3`, `gamma = T fcy ye_dot - Ks theta_e_dot`
/// (the paper prints `- Ks ye_dot`, which is wrong by `-3 Ks ye_dot / dx^3`).
/// Derivatives are with respect to the state, `dx = xe - xc` (so `d dx / d xc = -1`).
pub fn process_jacobian(x: &State, u: &Input, dx: f64) -> Matrix4<f64> {
    let th = x[THETA];
    process_jacobian_at(x, u, dx, th.tan(), th.cos())
}

/// [`process_jacobian`] with `t = tan(theta_c)` and `c = cos(theta_c)` given.
fn process_jacobian_at(x: &State, u: &Input, dx: f64, t: f64, c: f64) -> Matrix4<f64> {
    let (fcy, ks) = (x[FCY], x[KS]);
    let (ye_dot, th_dot) = (u[1], u[2]);
    let gamma = t * fcy * ye_dot - ks * th_dot;
    let dx2 = dx * dx;
    let dx3 = dx2 * dx;
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0,                                     ye_dot / (c * c),            0.0,             0.0,
        ye_dot / dx2,                            0.0,                         0.0,             0.0,
        (dx * gamma + 2.0 * ks * ye_dot) / dx3,  fcy * ye_dot / (dx * c * c), t * ye_dot / dx, (ye_dot - dx * th_dot) / dx2,
        0.0,                                     0.0,                         0.0,             0.0,
    );
    a
}

/// `(G(x)u, A)` at one state, `tan(theta_c)` and `cos(theta_c)` computed once:
/// [`process`] and [`process_jacobian`].
pub fn process_linearised(x: &State, u: &Input, dx: f64) -> (State, Matrix4<f64>) {
    let (t, c) = tan_cos(x[THETA]);
    (process_at(x, u, dx, t), process_jacobian_at(x, u, dx, t, c))
}

/// Measurement model `h(x)` (§3 and §4), `theta_0` already removed from `theta_e`:
///
/// ```text
/// h1 = dx                 (Ratio)   or  dx fcy  (Torque)
/// h2 = theta_c - dx fcy / Ks
/// h3 = fcy
/// h4 = dx tan(theta_c)    (the grasp height ye, the surface being known)
/// ```
pub fn measurement(x: &State, dx: f64, form: MeasurementForm) -> Meas {
    measurement_at(x, dx, form, x[THETA].tan())
}

/// [`measurement`] with `t = tan(theta_c)` given.
fn measurement_at(x: &State, dx: f64, form: MeasurementForm, t: f64) -> Meas {
    let (th, fcy, ks) = (x[THETA], x[FCY], x[KS]);
    let h1 = match form {
        MeasurementForm::Ratio => dx,
        MeasurementForm::Torque => dx * fcy,
    };
    Vector4::new(h1, th - dx * fcy / ks, fcy, dx * t)
}

/// `C = dh/dx` (§3; rows 1 and 4 per the chosen forms of §4).
pub fn measurement_jacobian(x: &State, dx: f64, form: MeasurementForm) -> MeasJacobian {
    let th = x[THETA];
    measurement_jacobian_at(x, dx, form, th.tan(), th.cos())
}

/// [`measurement_jacobian`] with `t = tan(theta_c)` and `c = cos(theta_c)` given.
fn measurement_jacobian_at(
    x: &State,
    dx: f64,
    form: MeasurementForm,
    t: f64,
    c: f64,
) -> MeasJacobian {
    let (fcy, ks) = (x[FCY], x[KS]);
    let row1 = match form {
        MeasurementForm::Ratio => [-1.0, 0.0, 0.0, 0.0],
        MeasurementForm::Torque => [-fcy, 0.0, dx, 0.0],
    };
    #[rustfmt::skip]
    let m = Matrix4::new(
        row1[0],    row1[1],      row1[2],  row1[3],
        fcy / ks,   1.0,          -dx / ks, dx * fcy / (ks * ks),
        0.0,        0.0,          1.0,      0.0,
        -t,         dx / (c * c), 0.0,      0.0,
    );
    m
}

/// `(h(x), C)` at one state, `tan(theta_c)` and `cos(theta_c)` computed once:
/// [`measurement`] and [`measurement_jacobian`].
pub fn measurement_linearised(x: &State, dx: f64, form: MeasurementForm) -> (Meas, MeasJacobian) {
    let (t, c) = tan_cos(x[THETA]);
    (
        measurement_at(x, dx, form, t),
        measurement_jacobian_at(x, dx, form, t, c),
    )
}

/// `(tan(theta), cos(theta))` from one `sin_cos`: a third cheaper than `tan`
/// and `cos` apart, twice a cycle.
fn tan_cos(theta: f64) -> (f64, f64) {
    let (s, c) = theta.sin_cos();
    (s / c, c)
}

/// Task Jacobian `Jt` (§3): the first three rows of `G`,
/// `[xc_dot, theta_c_dot, fcy_dot] = Jt u`.
pub fn task_jacobian(x: &State, dx: f64) -> Matrix3<f64> {
    let (t, fcy, ks) = (x[THETA].tan(), x[FCY], x[KS]);
    #[rustfmt::skip]
    let jt = Matrix3::new(
        1.0, t,                               0.0,
        0.0, 1.0 / dx,                        0.0,
        0.0, (dx * t * fcy + ks) / (dx * dx), -ks / dx,
    );
    jt
}

/// `Jt^-1` in closed form (§3); singular as `dx -> 0` or `Ks -> 0`.
pub fn task_jacobian_inv(x: &State, dx: f64) -> Matrix3<f64> {
    let (t, fcy, ks) = (x[THETA].tan(), x[FCY], x[KS]);
    #[rustfmt::skip]
    let jt_inv = Matrix3::new(
        1.0, -dx * t,                 0.0,
        0.0, dx,                      0.0,
        0.0, 1.0 + dx * t * fcy / ks, -dx / ks,
    );
    jt_inv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jt_times_inverse_is_identity_at_a_typical_state() {
        let x = State::new(0.2, 0.3, -1.25, 0.17);
        let p = task_jacobian(&x, 0.11) * task_jacobian_inv(&x, 0.11);
        assert!((p - Matrix3::identity()).norm() < 1e-12, "{p}");
    }
}
