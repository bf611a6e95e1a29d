//! Test helpers: a seeded normal RNG and an ideal planar plant, written here
//! from the physics (geometry + statics), not from the EKF's model code.
#![allow(dead_code)]

pub mod sensor;

use compliant_pivot_core::engine::Sample;
use compliant_pivot_core::types::{Twist, Wrench};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// xorshift64* with Box-Muller: deterministic, no extra crates.
#[derive(Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// An ideal bar-on-spring plant: a rigid bar of length `l` hangs from the
/// grasp point and turns against a linear (or stiffening) torsional spring;
/// its tip rests on the plane `y = 0` of the surface frame whenever the spring
/// pushes it there. The robot tracks the commanded twist exactly.
pub struct Plant {
    pub l: f64,
    pub k0: f64,
    /// Stiffening: `tau = k0 d (1 + c3 d^2)`.
    pub c3: f64,
    pub theta_0: f64,
    /// Surface pose in the base frame; `t`, `n` are its x and z axes.
    pub surface: Isometry3<f64>,
    /// End-effector (tool) pose in the base frame, as on a real parallel
    /// gripper: the grasp point is its origin, its x axis points from the
    /// wrist through the fingertips towards the bar's tip, so the axis whose
    /// angle is `theta_e` is -x (`config/default.yaml`).
    pub ee: Isometry3<f64>,
    /// Sensor frame in the end-effector frame.
    pub sensor_in_ee: Isometry3<f64>,
    pub force_noise: f64,
    pub torque_noise: f64,
    /// The noise independent at the grasp point (as the mock PR2's and the
    /// PR2 recording's) rather than at the sensor origin.
    pub noise_at_grasp: bool,
    pub rng: Rng,
    /// A real sensor's model ([`sensor::Sensor`]): when set, [`Plant::sample`]
    /// reads through it (and `force_noise`, `torque_noise` are not used).
    pub sensor: Option<sensor::Sensor>,
}

/// The plant's true contact state.
#[derive(Debug, Clone, Copy, Default)]
pub struct Truth {
    pub in_contact: bool,
    pub x_c: f64,
    pub theta_c: f64,
    pub f_c: f64,
    /// Secant stiffness `tau / d`.
    pub k_s: f64,
    pub x_e: f64,
    pub y_e: f64,
    pub theta_e: f64,
}

impl Plant {
    /// A plant whose grasp point is at planar `(xe, ye)` with angle `theta_e`
    /// over a surface at `surface`.
    pub fn new(surface: Isometry3<f64>, xe: f64, ye: f64, theta_e: f64) -> Plant {
        let mut p = Plant {
            l: 0.12,
            k0: 0.17,
            c3: 0.0,
            theta_0: 0.0,
            surface,
            ee: Isometry3::identity(),
            // As config/default.yaml: the sensor 0.18 m behind the tool
            // frame, on the wrist side (away from the tip).
            sensor_in_ee: Isometry3::translation(-0.18, 0.0, 0.0),
            force_noise: 0.0,
            torque_noise: 0.0,
            noise_at_grasp: false,
            rng: Rng::new(1),
            sensor: None,
        };
        p.set_planar(xe, ye, theta_e);
        p
    }

    pub fn t(&self) -> Vector3<f64> {
        self.surface.rotation * Vector3::x()
    }
    pub fn n(&self) -> Vector3<f64> {
        self.surface.rotation * Vector3::z()
    }
    pub fn k(&self) -> Vector3<f64> {
        self.t().cross(&self.n())
    }

    /// Place the end-effector: grasp point at planar `(xe, ye)`, its -x axis
    /// (from the tip to the grasp point) at `theta_e` about `k`.
    pub fn set_planar(&mut self, xe: f64, ye: f64, theta_e: f64) {
        let p = self.surface.translation.vector + xe * self.t() + ye * self.n();
        // The surface frame turned by pi about its y (= -k), so that the tool's
        // x points along -t, then by theta_e about k.
        let k = Unit::new_normalize(self.k());
        let rot = UnitQuaternion::from_axis_angle(&k, theta_e) * self.surface.rotation * flip();
        self.ee = Isometry3::from_parts(Translation3::from(p), rot);
    }

    pub fn planar(&self) -> (f64, f64, f64) {
        let d = self.ee.translation.vector - self.surface.translation.vector;
        let a = self.ee.rotation * -Vector3::x();
        (
            d.dot(&self.t()),
            d.dot(&self.n()),
            a.dot(&self.n()).atan2(a.dot(&self.t())),
        )
    }

    fn spring(&self, d: f64) -> f64 {
        self.k0 * d * (1.0 + self.c3 * d * d)
    }

    /// Geometry and statics: where the tip is and what force the surface gives.
    pub fn truth(&self) -> Truth {
        let (xe, ye, th_e) = self.planar();
        let free = th_e - self.theta_0;
        let mut t = Truth {
            x_e: xe,
            y_e: ye,
            theta_e: th_e,
            k_s: self.k0,
            ..Default::default()
        };
        if ye < self.l && ye - self.l * free.sin() < 0.0 && ye > 0.0 {
            let theta_c = (ye / self.l).asin();
            let dx = self.l * theta_c.cos();
            let d = theta_c - th_e + self.theta_0;
            let tau = self.spring(d);
            t.in_contact = true;
            t.theta_c = theta_c;
            t.x_c = xe - dx;
            // tau_e = dx fcy (frictionless statics)
            t.f_c = tau / dx;
            t.k_s = if d.abs() > 1e-9 { tau / d } else { self.k0 };
        } else {
            t.theta_c = free;
            t.x_c = xe - self.l * free.cos();
        }
        t
    }

    /// The wrench the environment applies to the robot, in the base frame:
    /// the force and its moment about the grasp point.
    fn contact_wrench(&self) -> (Vector3<f64>, Vector3<f64>) {
        let tr = self.truth();
        if tr.in_contact {
            // F_env = N n with N = -fcy; M_env at the grasp point = (tip - pe) x F.
            let f = -tr.f_c * self.n();
            let dx = tr.x_e - tr.x_c;
            let tip_minus_pe = -(dx * self.t() + tr.y_e * self.n());
            (f, tip_minus_pe.cross(&f))
        } else {
            (Vector3::zeros(), Vector3::zeros())
        }
    }

    /// A base-frame force and moment about the grasp point as the sensor
    /// sees them: in its frame, the moment about its origin.
    fn to_sensor(&self, f_env: &Vector3<f64>, m_g: &Vector3<f64>) -> Wrench {
        let sensor = self.ee * self.sensor_in_ee;
        let d = self.ee.translation.vector - sensor.translation.vector;
        let m_s = m_g + d.cross(f_env);
        let inv = sensor.rotation.inverse();
        Wrench {
            force: inv * f_env,
            torque: inv * m_s,
        }
    }

    /// The ideal reading: sensor frame, environment on robot, no noise.
    pub fn clean_wrench(&self) -> Wrench {
        let (f, m) = self.contact_wrench();
        self.to_sensor(&f, &m)
    }

    /// The grasp point from the sensor origin, in the sensor frame.
    pub fn grasp_in_sensor(&self) -> Vector3<f64> {
        self.sensor_in_ee
            .inverse_transform_point(&nalgebra::Point3::origin())
            .coords
    }

    /// The sensor reading (sensor frame, environment on robot), with the
    /// white noise of `force_noise`, `torque_noise` (`noise_at_grasp`).
    pub fn wrench(&mut self) -> Wrench {
        let (mut f_env, mut m_g) = self.contact_wrench();
        if self.noise_at_grasp {
            for i in 0..3 {
                f_env[i] += self.force_noise * self.rng.normal();
                m_g[i] += self.torque_noise * self.rng.normal();
            }
        }
        let mut w = self.to_sensor(&f_env, &m_g);
        if !self.noise_at_grasp {
            for i in 0..3 {
                w.force[i] += self.force_noise * self.rng.normal();
                w.torque[i] += self.torque_noise * self.rng.normal();
            }
        }
        w
    }

    /// The reading at `stamp`: through [`Plant::sensor`] when set, else [`Plant::wrench`].
    pub fn reading(&mut self, stamp: f64) -> Wrench {
        if self.sensor.is_none() {
            return self.wrench();
        }
        let clean = self.clean_wrench();
        let d = self.grasp_in_sensor();
        self.sensor.as_mut().unwrap().read(stamp, &clean, &d)
    }

    pub fn sample(&mut self, stamp: f64) -> Sample {
        Sample {
            stamp,
            wrench: self.reading(stamp),
            ee_pose: self.ee,
            surface_pose: self.surface,
        }
    }

    /// Move the end-effector by a twist of its origin in the base frame.
    pub fn apply(&mut self, tw: &Twist, dt: f64) {
        let p = self.ee.translation.vector + tw.linear * dt;
        let rot = UnitQuaternion::from_scaled_axis(tw.angular * dt) * self.ee.rotation;
        self.ee = Isometry3::from_parts(Translation3::from(p), rot);
    }
}

/// The tool frame relative to the planar frame whose x axis points from the
/// tip to the grasp point: turned by pi about y (= -k).
pub fn flip() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
}

/// Mount the sensor at `xyz`, `rpy` in the end-effector frame, on the plant
/// and in the configuration alike.
pub fn mount_sensor(
    cfg: &mut compliant_pivot_core::params::Config,
    plant: &mut Plant,
    xyz: [f64; 3],
    rpy: [f64; 3],
) {
    use compliant_pivot_core::params::ParamValue;
    plant.sensor_in_ee = Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    );
    cfg.set("sensor.translation", &ParamValue::DoubleArray(xyz.to_vec()))
        .unwrap();
    cfg.set(
        "sensor.rotation_rpy",
        &ParamValue::DoubleArray(rpy.to_vec()),
    )
    .unwrap();
}

/// A surface pose tilted by `angle` about `axis`, at `origin`.
pub fn tilted(origin: Vector3<f64>, axis: Vector3<f64>, angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(origin),
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle),
    )
}

/// `f` over `items` on `jobs` threads, the results in the items' order
/// (independent of `jobs`); `progress(done, seconds, item, result)` after
/// each, for a progress line.
pub fn par_map<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    f: impl Fn(&T) -> R + Sync,
    progress: impl Fn(usize, f64, &T, &R) + Sync,
) -> Vec<R> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    let t0 = std::time::Instant::now();
    std::thread::scope(|sc| {
        for _ in 0..jobs.max(1) {
            sc.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                    progress(k, t0.elapsed().as_secs_f64(), item, &r);
                    results.lock().unwrap()[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|r| r.unwrap())
        .collect()
}
