//! The robot, the bar, the spring, the contact and the sensor, one step at
//! a time (physics.py's `MockPR2Physics`; its docstring has the physics,
//! the signs and the noise models).

use crate::noise::SensorNoise;
use crate::params::{Branch, PhysicsParams};
use crate::rng::Rng;
use crate::rot::{
    Quat, cross, matrix_to_quat, normalised, quat_multiply, quat_to_matrix, rotvec_to_quat,
    rpy_to_matrix,
};
use nalgebra::{Matrix3, Vector3, Vector6};

/// Ground truth of one step; planar quantities in the surface frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrueState {
    pub in_contact: bool,
    /// Tip position along `t` (also out of contact).
    pub x_c: f64,
    pub theta_c: f64,
    /// `f_cy = -N` (negative pushing down), 0 out of contact.
    pub f_c: f64,
    /// The secant stiffness `tau(d) / d` (`K0` at `d = 0`).
    pub k_s: f64,
    pub x_e: f64,
    pub y_e: f64,
    pub theta_e: f64,
    /// `d = theta_c - theta_e + theta_0` (0 out of contact).
    pub deflection: f64,
    pub normal_force: f64,
    pub friction_force: f64,
    pub tip_velocity: f64,
    pub spring_torque: f64,
    pub z_k: f64,
    pub penetration: bool,
    pub wedged: bool,
}

/// The frame a commanded twist is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwistFrame {
    Base,
    Ee,
}

/// The spring's torque on the gripper for deflection `d`.
pub fn spring_torque(d: f64, k0: f64, c3: f64) -> f64 {
    k0 * d * (1.0 + c3 * d * d)
}

/// One contact evaluation (physics.py's `_contact` dict).
#[derive(Debug, Clone, Copy, Default)]
struct Contact {
    theta_e: f64,
    in_contact: bool,
    theta_c: f64,
    d: f64,
    tau: f64,
    n: f64,
    ft: f64,
    v: f64,
    penetration: bool,
    wedged: bool,
}

pub struct Physics {
    p: PhysicsParams,
    pub rng: Rng,
    pub time: f64,
    /// Lagged (actual) twist, base frame.
    v: Vector6<f64>,
    /// Contact force on the robot, base frame.
    f: Vector3<f64>,
    m: Vector3<f64>,
    xc_prev: Option<f64>,
    theta_prev: Option<f64>,
    noise: SensorNoise,
    o: Vector3<f64>,
    q_tag: Quat,
    t: Vector3<f64>,
    n: Vector3<f64>,
    k: Vector3<f64>,
    sensor_r_ee: Matrix3<f64>,
    sensor_t_ee: Vector3<f64>,
    grasp_offset: Vector3<f64>,
    ee_axis: Vector3<f64>,
    p_int: Vector3<f64>,
    q: Quat,
    r: Matrix3<f64>,
    p_act: Vector3<f64>,
    pe: Vector3<f64>,
    tip: Vector3<f64>,
    state: TrueState,
    wrench_true: Vector6<f64>,
    wrench: Vector6<f64>,
}

impl Physics {
    /// The physics of `p`, its noise drawn from `seed` (`p.seed`, else 0).
    pub fn new(p: PhysicsParams) -> Result<Physics, String> {
        p.validate()?;
        let mut rng = Rng::new(p.seed.unwrap_or(0));
        let noise = SensorNoise::new(&p, &mut rng)?;
        let a = Vector3::from(p.ee_angle_axis);
        let mut s = Physics {
            rng,
            time: 0.0,
            v: Vector6::zeros(),
            f: Vector3::zeros(),
            m: Vector3::zeros(),
            xc_prev: None,
            theta_prev: None,
            noise,
            o: Vector3::zeros(),
            q_tag: [0.0, 0.0, 0.0, 1.0],
            t: Vector3::x(),
            n: Vector3::z(),
            k: -Vector3::y(),
            sensor_r_ee: rpy_to_matrix(p.sensor_rpy),
            sensor_t_ee: Vector3::from(p.sensor_translation),
            grasp_offset: Vector3::from(p.grasp_offset),
            ee_axis: a / a.norm(),
            p_int: Vector3::zeros(),
            q: [0.0, 0.0, 0.0, 1.0],
            r: Matrix3::identity(),
            p_act: Vector3::zeros(),
            pe: Vector3::zeros(),
            tip: Vector3::zeros(),
            state: TrueState::default(),
            wrench_true: Vector6::zeros(),
            wrench: Vector6::zeros(),
            p,
        };
        let q = matrix_to_quat(&rpy_to_matrix(s.p.surface_rpy));
        s.set_surface_pose(s.p.surface_position, q, false);
        match s.p.initial_ee_position {
            Some(pos) => {
                let q = s.p.initial_ee_quaternion.unwrap_or([0.0, 0.0, 0.0, 1.0]);
                s.set_ee_pose(pos, q);
            }
            None => {
                let [x, y, th] = s.p.initial_planar;
                s.set_planar_ee(x, y, th, 0.0);
            }
        }
        Ok(s)
    }

    pub fn params(&self) -> &PhysicsParams {
        &self.p
    }

    /// The surface (tag) pose in the base frame.
    pub fn set_surface_pose(&mut self, position: [f64; 3], quaternion: Quat, update: bool) {
        self.o = Vector3::from(position);
        self.q_tag = normalised(quaternion);
        let r = quat_to_matrix(&self.q_tag);
        let t = r * Vector3::from(self.p.surface_tangent_axis);
        let n = r * Vector3::from(self.p.surface_normal_axis);
        self.t = t / t.norm();
        self.n = n / n.norm();
        self.k = cross(&self.t, &self.n);
        if update {
            self.update(0.0);
        }
    }

    /// The ee rotation with `ee_angle_axis` at `theta_e` in the plane and the
    /// ee y axis along `-k`.
    pub fn planar_orientation(&self, theta_e: f64) -> Matrix3<f64> {
        let (s, c) = theta_e.sin_cos();
        let x = c * self.t + s * self.n;
        let y = -self.k;
        let z = cross(&x, &y);
        let mut r = Matrix3::from_columns(&[x, y, z]);
        let a = self.ee_axis;
        // numpy's allclose(a, x): |a - b| <= 1e-8 + 1e-5 |b| per component.
        let x: Vector3<f64> = Vector3::x();
        let is_x = (0..3).all(|i| (a[i] - x[i]).abs() <= 1e-8 + 1e-5 * x[i].abs());
        if !is_x {
            let phi = (-a[2]).atan2(a[0]);
            let (sy, cy) = phi.sin_cos();
            #[rustfmt::skip]
            let ry = Matrix3::new(
                cy,  0.0, sy,
                0.0, 1.0, 0.0,
                -sy, 0.0, cy,
            );
            r *= ry.transpose();
        }
        r
    }

    /// Place the (integrated, unloaded) grasp point at planar `(x_e, y_e)`.
    pub fn set_planar_ee(&mut self, x_e: f64, y_e: f64, theta_e: f64, z_k: f64) {
        let r = self.planar_orientation(theta_e);
        let pe = self.o + x_e * self.t + y_e * self.n + z_k * self.k;
        let pos = pe - r * self.grasp_offset;
        self.set_ee_pose([pos[0], pos[1], pos[2]], matrix_to_quat(&r));
    }

    /// Set the integrated ee pose; velocities and the friction history reset.
    pub fn set_ee_pose(&mut self, position: [f64; 3], quaternion: Quat) {
        self.p_int = Vector3::from(position);
        self.q = normalised(quaternion);
        self.v = Vector6::zeros();
        self.f = Vector3::zeros();
        self.xc_prev = None;
        self.theta_prev = None;
        self.update(0.0);
    }

    /// Advance by `dt` with the commanded ee twist `[v, w]` held over the step.
    pub fn step(&mut self, dt: f64, twist: [f64; 6], frame: TwistFrame) {
        let dt = if dt >= 0.0 && dt.is_finite() { dt } else { 0.0 };
        let mut cmd = Vector6::from(twist);
        if !cmd.iter().all(|x| x.is_finite()) {
            cmd = Vector6::zeros();
        }
        if frame == TwistFrame::Ee {
            let r = quat_to_matrix(&self.q);
            let lin = r * cmd.fixed_rows::<3>(0);
            let ang = r * cmd.fixed_rows::<3>(3);
            cmd = Vector6::new(lin[0], lin[1], lin[2], ang[0], ang[1], ang[2]);
        }
        if dt > 0.0 {
            let tau = self.p.lag_tau;
            let disp = if tau > 0.0 {
                let alpha = -(-dt / tau).exp_m1();
                let disp = cmd * dt + (self.v - cmd) * (tau * alpha);
                self.v += alpha * (cmd - self.v);
                disp
            } else {
                self.v = cmd;
                cmd * dt
            };
            self.p_int += disp.fixed_rows::<3>(0);
            let rot = rotvec_to_quat(&disp.fixed_rows::<3>(3).into_owned());
            self.q = normalised(quat_multiply(&rot, &self.q));
        }
        self.time += dt;
        self.update(dt);
    }

    /// The contact of the bar held at `pe` with the rotation `r`: its angle,
    /// the spring's deflection and torque, the normal and friction forces.
    fn contact(&self, pe: &Vector3<f64>, r: &Matrix3<f64>, dt: f64) -> Contact {
        let p = &self.p;
        let l = p.bar_length;
        let rel = pe - self.o;
        let (xe, ye) = (rel.dot(&self.t), rel.dot(&self.n));
        let a = r * self.ee_axis;
        let theta_e = a.dot(&self.n).atan2(a.dot(&self.t));
        let theta_free = theta_e - p.theta_0;
        let ye_c = ye.max(0.0);
        let mut out = Contact {
            theta_e,
            theta_c: theta_free,
            penetration: ye <= 0.0,
            ..Contact::default()
        };
        if !(ye_c < l && l * theta_free.sin() > ye_c) {
            return out;
        }
        let theta_c = self.contact_angle(ye_c, theta_free);
        let d = theta_c - theta_e + p.theta_0;
        let tau = spring_torque(d, p.spring_k0, p.spring_c3);
        let dx = l * theta_c.cos();
        let xc = xe - dx;
        let v = match self.xc_prev {
            Some(prev) if dt > 0.0 => (xc - prev) / dt,
            _ => 0.0,
        };
        let (s, denom, wedged) = self.friction(v, dx, ye_c);
        let n = -tau / denom;
        if n > 0.0 {
            out.in_contact = true;
            out.theta_c = theta_c;
            out.d = d;
            out.tau = tau;
            out.n = n;
            out.ft = -p.friction_mu * n * s;
            out.v = v;
            out.wedged = wedged;
        }
        out
    }

    /// The bar's angle with its tip on the surface at the height `ye_c`:
    /// the `asin` branch of `contact_branch` (the continuous one: the nearer
    /// to the last angle), taken within a turn of `theta_free`.
    fn contact_angle(&self, ye_c: f64, theta_free: f64) -> f64 {
        let th1 = (ye_c / self.p.bar_length).asin();
        let th2 = std::f64::consts::PI - th1;
        let theta_c = match self.p.contact_branch {
            Branch::Positive => th1,
            Branch::Negative => th2,
            Branch::Continuous => {
                let reference = self.theta_prev.unwrap_or(theta_free);
                let dist = |a: f64, b: f64| remainder(a - b, std::f64::consts::TAU).abs();
                if dist(th1, reference) <= dist(th2, reference) {
                    th1
                } else {
                    th2
                }
            }
        };
        theta_free + remainder(theta_c - theta_free, std::f64::consts::TAU)
    }

    /// The friction's direction `s` at the tip velocity `v`, and the normal
    /// force's denominator `dx + mu y_e s`, held at a tenth of `dx` at least
    /// (wedged, if there is friction) where friction would flip or cancel it.
    fn friction(&self, v: f64, dx: f64, ye_c: f64) -> (f64, f64, bool) {
        let p = &self.p;
        let s = if p.friction_v_smooth > 0.0 {
            (v / p.friction_v_smooth).tanh()
        } else {
            sign(v)
        };
        let mut denom = dx + p.friction_mu * ye_c * s;
        let mut wedged = false;
        if denom * dx <= 0.0 || denom.abs() < 0.1 * dx.abs() {
            denom = if dx != 0.0 {
                (0.1 * dx.abs()).copysign(dx)
            } else {
                1e-6
            };
            wedged = p.friction_mu > 0.0;
        }
        (s, denom, wedged)
    }

    /// The arm's deflection under the force `f` (none for a rigid arm).
    fn arm_deflection(&self, f: &Vector3<f64>) -> Vector3<f64> {
        let k_arm = self.p.arm_stiffness;
        if k_arm > 0.0 {
            f / k_arm
        } else {
            Vector3::zeros()
        }
    }

    /// The fixed point of the arm's deflection under the contact force: the
    /// force and the contact it gives.
    fn settle(&self, r: &Matrix3<f64>, off: &Vector3<f64>, dt: f64) -> (Vector3<f64>, Contact) {
        let mut f = self.f;
        let mut c = Contact::default();
        for _ in 0..8 {
            let p_act = self.p_int + self.arm_deflection(&f);
            c = self.contact(&(p_act + off), r, dt);
            let f_new = c.n * self.n + c.ft * self.t;
            let done = self.p.arm_stiffness <= 0.0 || (f_new - f).abs().max() < 1e-10;
            f = f_new;
            if done {
                break;
            }
        }
        (f, c)
    }

    /// What follows from the pose after a step of `dt`: the contact, the
    /// forces, the truth and the sensor's reading.
    fn update(&mut self, dt: f64) {
        let r = quat_to_matrix(&self.q);
        let off = r * self.grasp_offset;
        let (f, c) = self.settle(&r, &off, dt);
        let p_act = self.p_int + self.arm_deflection(&f);
        let pe = p_act + off;
        let rel = pe - self.o;
        let (xe, ye) = (rel.dot(&self.t), rel.dot(&self.n));
        let l = self.p.bar_length;
        let (s_th, c_th) = c.theta_c.sin_cos();
        let xc = xe - l * c_th;
        self.f = f;
        self.r = r;
        self.p_act = p_act;
        self.pe = pe;
        self.tip = pe - l * (c_th * self.t + s_th * self.n);
        self.m = cross(&(self.tip - pe), &f);
        let ks = if c.d != 0.0 {
            c.tau / c.d
        } else {
            self.p.spring_k0
        };
        self.state = TrueState {
            in_contact: c.in_contact,
            x_c: xc,
            theta_c: c.theta_c,
            f_c: -c.n,
            k_s: ks,
            x_e: xe,
            y_e: ye,
            theta_e: c.theta_e,
            deflection: c.d,
            normal_force: c.n,
            friction_force: c.ft,
            tip_velocity: c.v,
            spring_torque: c.tau,
            z_k: rel.dot(&self.k),
            penetration: c.penetration,
            wedged: c.wedged,
        };
        self.xc_prev = c.in_contact.then_some(xc);
        self.theta_prev = Some(c.theta_c);
        self.measure(dt);
    }

    fn measure(&mut self, dt: f64) {
        let p = &self.p;
        let r_s = self.r * self.sensor_r_ee;
        let p_s = self.p_act + self.r * self.sensor_t_ee;
        let d = self.pe - p_s;
        let mut f = self.f;
        let mut m = self.m + cross(&d, &self.f);
        if p.tool_mass > 0.0 {
            let fg = p.tool_mass * Vector3::from(p.gravity);
            let com = self.p_act + self.r * Vector3::from(p.tool_com);
            f += fg;
            m += cross(&(com - p_s), &fg);
        }
        let fs = p.sensor_sign * (r_s.transpose() * f) + Vector3::from(p.sensor_bias_force);
        let ms = p.sensor_sign * (r_s.transpose() * m) + Vector3::from(p.sensor_bias_torque);
        self.wrench_true = Vector6::new(fs[0], fs[1], fs[2], ms[0], ms[1], ms[2]);
        let mut w = self.wrench_true + self.noise.sample(&mut self.rng, dt, &r_s, &d);
        if p.noise_drift_force > 0.0 || p.noise_drift_torque > 0.0 {
            w += self.noise.drift_rate * self.time;
        }
        let quantise = |x: f64, q: f64| q * round_half_even(x / q);
        if p.noise_quantum_force > 0.0 {
            for i in 0..3 {
                w[i] = quantise(w[i], p.noise_quantum_force);
            }
        }
        if p.noise_quantum_torque > 0.0 {
            for i in 3..6 {
                w[i] = quantise(w[i], p.noise_quantum_torque);
            }
        }
        self.wrench = w;
    }

    // --- what the mock publishes -----------------------------------------------------

    pub fn true_state(&self) -> &TrueState {
        &self.state
    }

    /// The actual ee pose in the base frame (deflection included).
    pub fn ee_pose(&self) -> ([f64; 3], Quat) {
        (self.p_act.into(), self.q)
    }

    pub fn surface_pose(&self) -> ([f64; 3], Quat) {
        (self.o.into(), self.q_tag)
    }

    /// This step's reading `[fx fy fz tx ty tz]` in the sensor frame.
    pub fn sensor_wrench(&self, noisy: bool) -> [f64; 6] {
        if noisy {
            self.wrench.into()
        } else {
            self.wrench_true.into()
        }
    }

    /// The sensor frame in the ee frame.
    pub fn sensor_pose_in_ee(&self) -> ([f64; 3], Quat) {
        (self.sensor_t_ee.into(), matrix_to_quat(&self.sensor_r_ee))
    }
}

/// IEEE remainder (Python's `math.remainder`): `x - n y`, `n` the nearest integer, ties to even.
fn remainder(x: f64, y: f64) -> f64 {
    x - y * round_half_even(x / y)
}

/// numpy's `round` and Python's `round`: half to even.
fn round_half_even(x: f64) -> f64 {
    let r = x.round();
    if (x - x.trunc()).abs() == 0.5 {
        2.0 * (x / 2.0).round()
    } else {
        r
    }
}

/// numpy's `sign`: 0 at 0.
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> PhysicsParams {
        PhysicsParams {
            noise_force: 0.0,
            noise_torque: 0.0,
            ..PhysicsParams::default()
        }
    }

    #[test]
    fn pushing_down_makes_contact_with_the_papers_signs() {
        let mut s = Physics::new(quiet()).unwrap();
        assert!(!s.true_state().in_contact);
        for _ in 0..3000 {
            s.step(0.001, [0.0, 0.0, -0.02, 0.0, 0.0, 0.0], TwistFrame::Base);
        }
        let st = *s.true_state();
        assert!(st.in_contact, "{st:?}");
        assert!(
            st.f_c < 0.0 && st.deflection < 0.0 && st.spring_torque < 0.0,
            "{st:?}"
        );
        // tau_e = dx f_cy without friction; the tip on the surface.
        let dx = st.x_e - st.x_c;
        assert!((st.spring_torque - dx * st.f_c).abs() < 1e-9, "{st:?}");
        assert!((st.y_e - s.params().bar_length * st.theta_c.sin()).abs() < 1e-12);
        // Noise-free: the reading is the true one.
        assert_eq!(s.sensor_wrench(true), s.sensor_wrench(false));
    }

    #[test]
    fn ties_round_to_even_and_remainder_is_ieee() {
        assert_eq!(round_half_even(2.5), 2.0);
        assert_eq!(round_half_even(3.5), 4.0);
        assert_eq!(round_half_even(-2.5), -2.0);
        assert_eq!(round_half_even(2.4), 2.0);
        let tau = std::f64::consts::TAU;
        assert!((remainder(7.0, tau) - (7.0 - tau)).abs() < 1e-15);
        assert!((remainder(-3.5, tau) - (-3.5 + tau)).abs() < 1e-15);
        assert_eq!(sign(0.0), 0.0);
    }

    #[test]
    fn the_noise_has_the_configured_size() {
        let mut s = Physics::new(PhysicsParams {
            seed: Some(3),
            ..PhysicsParams::default()
        })
        .unwrap();
        let n = 20_000;
        let mut acc = [0.0; 6];
        for _ in 0..n {
            s.step(0.001, [0.0; 6], TwistFrame::Base);
            let (w, t) = (s.sensor_wrench(true), s.sensor_wrench(false));
            for i in 0..6 {
                acc[i] += (w[i] - t[i]).powi(2);
            }
        }
        let sd = acc.map(|a| (a / n as f64).sqrt());
        for (i, want) in [0.13, 0.13, 0.13, 0.007, 0.007, 0.007].iter().enumerate() {
            assert!((sd[i] / want - 1.0).abs() < 0.03, "axis {i}: {}", sd[i]);
        }
    }
}
