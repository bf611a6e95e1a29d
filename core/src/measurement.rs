//! Measurement forming (docs/design.md §2): from the 3D sensor wrench, the
//! end-effector pose and the surface pose to the planar quantities of the
//! paper; and back, from a planar twist to a 3D twist command.

use crate::params::{Axis, Config, TwistFrame, TwistPoint};
use crate::types::{Twist, Wrench};
use nalgebra::{Isometry3, Matrix2, Matrix2x6, Matrix6, RowVector6, UnitQuaternion, Vector3};

/// The surface frame in the base frame: origin `o`, tangent `t`, normal `n`, `k = t x n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceFrame {
    pub o: Vector3<f64>,
    pub t: Vector3<f64>,
    pub n: Vector3<f64>,
    pub k: Vector3<f64>,
}

impl SurfaceFrame {
    /// From the surface (tag) pose and the axes chosen as `t` and `n`.
    pub fn from_pose(pose: &Isometry3<f64>, tangent: Axis, normal: Axis) -> SurfaceFrame {
        let r = pose.rotation;
        let t = r * tangent.unit();
        let n = r * normal.unit();
        SurfaceFrame {
            o: pose.translation.vector,
            t,
            n,
            k: t.cross(&n),
        }
    }

    /// Planar coordinates `[(p - o)·t, (p - o)·n]` of a base-frame point.
    pub fn planar(&self, p: &Vector3<f64>) -> (f64, f64) {
        let d = p - self.o;
        (d.dot(&self.t), d.dot(&self.n))
    }

    /// First-order low-pass of the frame towards `raw` over `dt` with time
    /// constant `tau` (tag pose jitter); `tau = 0` follows `raw` at once.
    pub fn follow(&self, raw: &SurfaceFrame, dt: f64, tau: f64) -> SurfaceFrame {
        if tau <= 0.0 {
            return *raw;
        }
        let a = (dt / tau).min(1.0);
        let o = self.o + a * (raw.o - self.o);
        let t = (self.t + a * (raw.t - self.t)).normalize();
        let n0 = self.n + a * (raw.n - self.n);
        let n = (n0 - n0.dot(&t) * t).normalize();
        SurfaceFrame {
            o,
            t,
            n,
            k: t.cross(&n),
        }
    }

    /// Signed angle about `k` from `t` to `a` projected on the plane (atan2, not acos).
    pub fn angle_of(&self, a: &Vector3<f64>) -> f64 {
        a.dot(&self.n).atan2(a.dot(&self.t))
    }
}

/// The planar measurements of one sample (§2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Planar {
    pub xe: f64,
    pub ye: f64,
    pub theta_e: f64,
    /// `fey = -F_env·n`.
    pub fey: f64,
    /// `fex = -F_env·t`.
    pub fex: f64,
    /// `tau_e = M_env·k` at the grasp point.
    pub tau_e: f64,
}

/// The fixed geometry of the tool: sensor mount, grasp point, tool gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolGeometry {
    /// Sensor frame in the end-effector frame.
    pub sensor_in_ee: Isometry3<f64>,
    pub grasp_offset: Vector3<f64>,
    pub angle_axis: Axis,
    pub tangent_axis: Axis,
    pub normal_axis: Axis,
    pub sign: f64,
    pub tool_mass: f64,
    pub tool_com: Vector3<f64>,
    pub gravity: Vector3<f64>,
}

impl ToolGeometry {
    pub fn from_config(cfg: &Config) -> ToolGeometry {
        let s = &cfg.sensor;
        let r = s.rotation_rpy;
        ToolGeometry {
            sensor_in_ee: Isometry3::from_parts(
                s.translation.into(),
                UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
            ),
            grasp_offset: cfg.end_effector.grasp_offset,
            angle_axis: cfg.end_effector.angle_axis,
            tangent_axis: cfg.surface.tangent_axis,
            normal_axis: cfg.surface.normal_axis,
            sign: s.sign,
            tool_mass: s.tool_mass,
            tool_com: s.tool_com,
            gravity: s.gravity,
        }
    }

    /// The grasp point in the base frame.
    pub fn grasp_point(&self, ee: &Isometry3<f64>) -> Vector3<f64> {
        (ee * nalgebra::Point3::from(self.grasp_offset)).coords
    }

    /// The reading turned into the wrench the environment applies to the robot,
    /// in the sensor frame at the sensor origin: sign convention, bias and tool
    /// gravity removed.
    pub fn compensate(&self, raw: &Wrench, bias: &Wrench, ee: &Isometry3<f64>) -> Wrench {
        let w = self.sign * (*raw - *bias);
        if self.tool_mass > 0.0 {
            w - self.gravity_wrench(ee)
        } else {
            w
        }
    }

    /// The tool's weight as the sensor sees it (sensor frame, at the sensor origin).
    pub fn gravity_wrench(&self, ee: &Isometry3<f64>) -> Wrench {
        let r_s = (ee * self.sensor_in_ee).rotation;
        let f = r_s.inverse() * (self.tool_mass * self.gravity);
        Wrench {
            force: f,
            torque: self.tool_com.cross(&f),
        }
    }

    /// §2: the compensated sensor wrench, the end-effector pose and the
    /// surface frame to `[xe, ye, theta_e, fey, fex, tau_e]`. The moment is moved
    /// to the grasp point, `M_g = M_s - d x F`, `d` the sensor-to-grasp vector.
    pub fn planar(&self, w: &Wrench, ee: &Isometry3<f64>, s: &SurfaceFrame) -> Planar {
        self.planar_at(w, ee, s, &self.grasp_point(ee))
    }

    /// §2: [`ToolGeometry::planar`] with the grasp point `p_g` given
    /// ([`ToolGeometry::grasp_point`]; the engine needs it too).
    pub fn planar_at(
        &self,
        w: &Wrench,
        ee: &Isometry3<f64>,
        s: &SurfaceFrame,
        p_g: &Vector3<f64>,
    ) -> Planar {
        let sensor = ee * self.sensor_in_ee;
        let f = sensor.rotation * w.force;
        let m_s = sensor.rotation * w.torque;
        let d = p_g - sensor.translation.vector;
        let m_g = m_s - d.cross(&f);
        let (xe, ye) = s.planar(p_g);
        let a = ee.rotation * self.angle_axis.unit();
        Planar {
            xe,
            ye,
            theta_e: s.angle_of(&a),
            fey: -f.dot(&s.n),
            fex: -f.dot(&s.t),
            tau_e: m_g.dot(&s.k),
        }
    }

    /// The rows of `[tau_e, f_ey]` as linear functions of the compensated
    /// sensor wrench `[F_s; M_s]` (§2: `f = R F_s`, `M_g = R M_s - d x f`):
    /// the map the wrench's noise reaches the measurement through (bias and
    /// gravity are offsets, and leave it unchanged).
    pub fn wrench_rows(
        &self,
        ee: &Isometry3<f64>,
        s: &SurfaceFrame,
        p_g: &Vector3<f64>,
    ) -> Matrix2x6<f64> {
        let sensor = ee * self.sensor_in_ee;
        let r_inv = sensor.rotation.inverse();
        let d = p_g - sensor.translation.vector;
        // tau_e = k·(R M_s) - k·(d x R F_s) = (R^T k)·M_s - (R^T (k x d))·F_s
        let tau_f = -(r_inv * s.k.cross(&d));
        let tau_m = r_inv * s.k;
        // f_ey = -n·(R F_s)
        let fey_f = -(r_inv * s.n);
        let mut j = Matrix2x6::zeros();
        j.set_row(0, &row6(&tau_f, &tau_m));
        j.set_row(1, &row6(&fey_f, &Vector3::zeros()));
        j
    }

    /// A planar command `[xe_dot, ye_dot, theta_e_dot]` of the grasp point,
    /// plus out-of-plane terms `(v_k, w_out)` (`v_k` along `k`, `w_out` perpendicular to `k`),
    /// to the 3D twist the robot is sent: the velocity of the chosen point, in
    /// the chosen frame.
    pub fn twist_3d(
        &self,
        planar: &Vector3<f64>,
        (v_k, w_out): (f64, Vector3<f64>),
        ee: &Isometry3<f64>,
        s: &SurfaceFrame,
        frame: TwistFrame,
        point: TwistPoint,
    ) -> Twist {
        let v_g = planar[0] * s.t + planar[1] * s.n + v_k * s.k;
        let w = planar[2] * s.k + w_out;
        let v = match point {
            TwistPoint::Grasp => v_g,
            // v_ee = v_g + w x (p_ee - p_g)
            TwistPoint::EndEffector => {
                v_g + w.cross(&(ee.translation.vector - self.grasp_point(ee)))
            }
        };
        match frame {
            TwistFrame::Base => Twist {
                linear: v,
                angular: w,
            },
            TwistFrame::EndEffector => Twist {
                linear: ee.rotation.inverse() * v,
                angular: ee.rotation.inverse() * w,
            },
        }
    }

    /// The inverse of [`ToolGeometry::twist_3d`]: the grasp-point twist in the
    /// base frame from a twist of the chosen point in the chosen frame.
    pub fn grasp_twist(
        &self,
        tw: &Twist,
        ee: &Isometry3<f64>,
        frame: TwistFrame,
        point: TwistPoint,
    ) -> Twist {
        let (v, w) = match frame {
            TwistFrame::Base => (tw.linear, tw.angular),
            TwistFrame::EndEffector => (ee.rotation * tw.linear, ee.rotation * tw.angular),
        };
        let v_g = match point {
            TwistPoint::Grasp => v,
            TwistPoint::EndEffector => v + w.cross(&(self.grasp_point(ee) - ee.translation.vector)),
        };
        Twist {
            linear: v_g,
            angular: w,
        }
    }
}

fn row6(f: &Vector3<f64>, m: &Vector3<f64>) -> RowVector6<f64> {
    RowVector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}

/// The covariance of `[tau_e, f_ey]` from the sensor's covariance `sigma`
/// through [`ToolGeometry::wrench_rows`] `J`: `J sigma J^T`.
pub fn wrench_covariance(j: &Matrix2x6<f64>, sigma: &Matrix6<f64>) -> Matrix2<f64> {
    let c = j * sigma * j.transpose();
    0.5 * (c + c.transpose())
}

/// `a - b` wrapped into `(-pi, pi]`: the nearest multiple of `2 pi` removed,
/// so exactly `a - b` when it is already there (the multiple is then 0), as
/// it is between consecutive samples; no `sin`/`cos`/`atan2` (a fifth of
/// their cost, twice a cycle). Not finite in, not finite out.
pub fn angle_diff(a: f64, b: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let d = a - b;
    if d.abs() < PI {
        // The multiple is 0: `round` (a libm call on baseline x86-64) not needed.
        return d;
    }
    let w = d - TAU * (d / TAU).round();
    // `round` takes -pi (and pi) a turn away from zero: back into the interval.
    if w <= -PI { w + TAU } else { w }
}
