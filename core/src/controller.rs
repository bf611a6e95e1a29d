//! The controller of docs/design.md §5: feedback linearisation through the
//! task Jacobian, `u = Jt^-1(x_hat) Gamma e` (closed loop `e_dot = -Gamma e`),
//! for regulation and for pivoting, the force guard, direction-preserving
//! saturation, a deadband and the `dx -> 0` guard.

use crate::filter::LowPass;
use crate::measurement::{SurfaceFrame, angle_diff};
use crate::model::{self, FCY, State, THETA, XC, guard_dx};
use crate::params::{ApproachConfig, ControllerConfig};
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

/// Targets `[x_d, theta_d, f_d]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Targets {
    pub x_d: f64,
    pub theta_d: f64,
    pub f_d: f64,
}

/// One planar command `[xe_dot, ye_dot, theta_e_dot]` with what shaped it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    pub u: Vector3<f64>,
    /// Task error `[x_d - x_c, theta_d - theta_c, f_d - f_c]` before the deadband.
    pub error: Vector3<f64>,
    pub saturated: bool,
    /// Pivoting: the full controller was used to bring the force back in bounds.
    pub force_guard: bool,
}

/// `e = [x_d - xc, theta_d - theta_c, f_d - fcy]`.
pub fn task_error(x: &State, t: &Targets) -> Vector3<f64> {
    Vector3::new(t.x_d - x[XC], t.theta_d - x[THETA], t.f_d - x[FCY])
}

/// Errors inside the deadband count as zero.
pub fn deadband(e: &Vector3<f64>, band: &Vector3<f64>) -> Vector3<f64> {
    e.zip_map(band, |ei, b| if ei.abs() <= b { 0.0 } else { ei })
}

/// Scale the whole command so each axis is within its limit: the direction is kept.
pub fn saturate(u: &Vector3<f64>, limits: &Vector3<f64>) -> (Vector3<f64>, bool) {
    let ratio = u
        .iter()
        .zip(limits.iter())
        .map(|(ui, li)| ui.abs() / li)
        .fold(0.0, f64::max);
    if ratio > 1.0 {
        (u / ratio, true)
    } else {
        (*u, false)
    }
}

/// Feedback linearisation `u = Jt^-1(x) Gamma e` (§5).
pub fn full_control(x: &State, dx: f64, gains: &Vector3<f64>, e: &Vector3<f64>) -> Vector3<f64> {
    model::task_jacobian_inv(x, dx) * gains.component_mul(e)
}

/// Pivoting (§5): `theta_e_dot = 0`, the first two rows of `Jt` inverted:
/// `ye_dot = dx Gamma_theta e_theta`, `xe_dot = Gamma_x e_x - tan(theta_c) ye_dot`.
pub fn pivot_control(x: &State, dx: f64, gains: &Vector3<f64>, e: &Vector3<f64>) -> Vector3<f64> {
    let ye_dot = dx * gains[1] * e[1];
    let xe_dot = gains[0] * e[0] - x[THETA].tan() * ye_dot;
    Vector3::new(xe_dot, ye_dot, 0.0)
}

/// The in-contact controller. Holds the force guard's hysteresis.
#[derive(Debug, Clone, Default)]
pub struct Controller {
    guard_active: bool,
}

impl Controller {
    pub fn reset(&mut self) {
        self.guard_active = false;
    }

    /// Regulation of `[xc, theta_c, fcy]` with `Gamma = regulation_gains`.
    pub fn regulate(&mut self, cfg: &ControllerConfig, x: &State, xe: f64, t: &Targets) -> Command {
        let e = task_error(x, t);
        let dx = guard_dx(xe - x[XC], cfg.dx_min);
        let u = full_control(x, dx, &cfg.regulation_gains, &deadband(&e, &cfg.deadband));
        finish(cfg, u, e, false)
    }

    /// Pivoting of `[xc, theta_c]` with the end-effector orientation held. While
    /// the force estimate is outside `force_guard`, the full controller (pivot
    /// gains, regulation force gain) brings it back to `f_d`; it hands back once
    /// the force is inside again by a tenth of the band (hysteresis).
    pub fn pivot(&mut self, cfg: &ControllerConfig, x: &State, xe: f64, t: &Targets) -> Command {
        let e = task_error(x, t);
        let dx = guard_dx(xe - x[XC], cfg.dx_min);
        let [lo, hi] = cfg.force_guard;
        let margin = 0.1 * (hi - lo);
        let f = x[FCY];
        if f < lo || f > hi {
            self.guard_active = true;
        } else if f > lo + margin && f < hi - margin {
            self.guard_active = false;
        }
        let eb = deadband(&e, &cfg.deadband);
        let u = if self.guard_active {
            let gains = Vector3::new(
                cfg.pivot_gains[0],
                cfg.pivot_gains[1],
                cfg.regulation_gains[2],
            );
            full_control(x, dx, &gains, &eb)
        } else {
            pivot_control(x, dx, &cfg.pivot_gains, &eb)
        };
        finish(cfg, u, e, self.guard_active)
    }
}

fn finish(cfg: &ControllerConfig, u: Vector3<f64>, e: Vector3<f64>, force_guard: bool) -> Command {
    if !u.iter().all(|c| c.is_finite()) {
        return Command {
            u: Vector3::zeros(),
            error: e,
            saturated: true,
            force_guard,
        };
    }
    let (u, saturated) = saturate(&u, &cfg.max_twist);
    Command {
        u,
        error: e,
        saturated,
        force_guard,
    }
}

/// The approach (§5): move along `-n` at `speed`; contact once the
/// pushing force `-fey`, low-passed over [`Approach::FILTER_TIME`] against the
/// sensor noise, has stayed above `threshold` for `dwell` seconds. The
/// descent goes on during the dwell, as the authors did: stopping at the first
/// crossing leaves the force at the threshold, where noise resets the dwell.
#[derive(Debug, Clone, Default)]
pub struct Approach {
    above_since: Option<f64>,
    started: Option<f64>,
    filtered: LowPass,
}

/// Where an approach stands after a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ApproachStatus {
    Moving(Vector3<f64>),
    Contact,
    TimedOut,
}

impl Approach {
    /// Time constant of the force low-pass [s].
    pub const FILTER_TIME: f64 = 0.01;

    pub fn step(&mut self, cfg: &ApproachConfig, now: f64, fey: f64) -> ApproachStatus {
        let started = *self.started.get_or_insert(now);
        self.filtered.tau = Self::FILTER_TIME;
        let push = self.filtered.update(now, -fey);
        if push > cfg.force_threshold {
            let since = *self.above_since.get_or_insert(now);
            if now - since >= cfg.dwell {
                return ApproachStatus::Contact;
            }
        } else {
            self.above_since = None;
        }
        if now - started > cfg.timeout {
            return ApproachStatus::TimedOut;
        }
        ApproachStatus::Moving(Vector3::new(0.0, -cfg.speed, 0.0))
    }
}

/// The out-of-plane references of a goal, taken at its first sample: the
/// grasp point's coordinate along `k`, the end-effector orientation and its `theta_e`.
pub fn out_of_plane_reference(
    ee: &Isometry3<f64>,
    s: &SurfaceFrame,
    grasp: &Vector3<f64>,
    theta_e: f64,
) -> (f64, UnitQuaternion<f64>, f64) {
    ((grasp - s.o).dot(&s.k), ee.rotation, theta_e)
}

/// §5, out-of-plane motion: hold the grasp point's coordinate along `k` and
/// the end-effector orientation about `t` and `n` with the proportional gains
/// `(position, orientation)`: `(v_k, w_out)`, `w_out` perpendicular to `k`.
pub fn out_of_plane(
    (position_gain, orientation_gain): (f64, f64),
    &(z_ref, r_ref, th_ref): &(f64, UnitQuaternion<f64>, f64),
    ee: &Isometry3<f64>,
    s: &SurfaceFrame,
    grasp: &Vector3<f64>,
    theta_e: f64,
) -> (f64, Vector3<f64>) {
    let z_k = (grasp - s.o).dot(&s.k);
    let v_k = -position_gain * (z_k - z_ref);
    // The reference turned by the in-plane rotation since: only the rest is an error.
    let k_axis = Unit::new_normalize(s.k);
    let target = UnitQuaternion::from_axis_angle(&k_axis, angle_diff(theta_e, th_ref)) * r_ref;
    let err = (ee.rotation * target.inverse()).scaled_axis();
    let err_out = err - err.dot(&s.k) * s.k;
    (v_k, -orientation_gain * err_out)
}
