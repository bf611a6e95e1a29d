//! A model of a real F/T sensor for the plant: what it adds to the ideal
//! wrench, in the SENSOR frame, sample by sample at its own rate.
//!
//! One reading `k` (stamp `t_k`, `dt = 1 / rate`) of the ideal wrench `w`
//! (sensor frame, at the sensor origin) is
//!
//! ```text
//!   s_k = a s_{k-1} + (1 - a) (w_k + b(t_k))     the firmware's low-pass (a = 0 without one)
//!   e_k = L z_k,  z_k ~ N(0, I_6),  L L^T = C    white, per-sample covariance C
//!   e_k -> (e_f, e_m + d x e_f)                  if at_grasp: C is at the grasp point
//!   n_k = r n_{k-1} + sqrt(1 - r^2) e_k          r = a (low-pass) or rho (AR(1)); n_0 = e_0
//!   y_k = q round((s_k + n_k) / q)               quantised to counts (force, torque quantum)
//! ```
//!
//! where `b(t)` is the force bias drift (`drift` N per minute since the
//! first reading, along a unit direction drawn from the seed) and `d` the
//! grasp point from the sensor origin (sensor frame). With the low-pass the
//! noise's input is scaled by `sqrt(1 - a^2)` rather than `1 - a`, so that
//! the per-sample covariance after the filter is `C` (a = exp(-2 pi fc dt),
//! the filter discretised exactly at the sample rate); the signal has unit
//! gain at DC and the filter's lag.
//!
//! The standard profiles of the robustness runs are [`profiles`].
#![allow(dead_code)]

use super::Rng;
use compliant_pivot_core::types::Wrench;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// The PR2 sensor's noise per sample and axis (the default of new code).
pub const FORCE_SIGMA: f64 = 0.13;
pub const TORQUE_SIGMA: f64 = 0.007;
/// The sensor's translation in the end-effector frame is `[-lever, 0, 0]`:
/// the default's lever (config/default.yaml).
pub const DEFAULT_LEVER: f64 = 0.18;
/// The physics (robot controller) rate the runner steps the plant at [Hz].
pub const PHYSICS_RATE: f64 = 1000.0;

/// What the sensor adds to the ideal wrench. See the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorNoise {
    /// Per-sample covariance of the noise, `[fx fy fz tx ty tz]` in the
    /// sensor's axes [N^2, N^2 m, N^2 m^2]: at the sensor origin, or at the
    /// grasp point with `at_grasp`.
    pub covariance: Matrix6<f64>,
    /// The noise independent at the grasp point (the mock PR2's), mapped to
    /// the sensor origin with the lever's cross term.
    pub at_grasp: bool,
    /// Cut-off of the firmware's first-order low-pass [Hz] (signal and noise).
    pub lowpass_hz: Option<f64>,
    /// AR(1) coefficient of the noise (0: white); not with `lowpass_hz`.
    pub ar1: f64,
    /// Output resolution [N], [N m]; 0: none.
    pub force_quantum: f64,
    pub torque_quantum: f64,
    /// Force bias drift [N per minute].
    pub drift: f64,
    /// Sample rate [Hz]: a reading (with the pose) every `1 / rate` s.
    pub rate: f64,
}

impl Default for SensorNoise {
    /// White per axis at the sensor origin, 0.13 N and 0.007 N m per
    /// sample, at 1 kHz: the default of new code.
    fn default() -> SensorNoise {
        SensorNoise::white(FORCE_SIGMA, TORQUE_SIGMA)
    }
}

impl SensorNoise {
    /// White per axis at the sensor origin, at 1 kHz, nothing else.
    pub fn white(force_sigma: f64, torque_sigma: f64) -> SensorNoise {
        SensorNoise {
            covariance: diag(force_sigma, torque_sigma),
            at_grasp: false,
            lowpass_hz: None,
            ar1: 0.0,
            force_quantum: 0.0,
            torque_quantum: 0.0,
            drift: 0.0,
            rate: 1000.0,
        }
    }

    /// No noise at all (an ideal sensor at 1 kHz).
    pub fn none() -> SensorNoise {
        SensorNoise::white(0.0, 0.0)
    }

    /// The sample interval [s].
    pub fn dt(&self) -> f64 {
        1.0 / self.rate
    }

    /// The low-pass's pole `a = exp(-2 pi fc dt)`, 0 without one.
    pub fn lowpass_pole(&self) -> f64 {
        self.lowpass_hz
            .map_or(0.0, |fc| (-2.0 * PI * fc * self.dt()).exp())
    }

    /// The lag-1 autocorrelation of the noise: the low-pass's pole or `ar1`.
    pub fn rho(&self) -> f64 {
        if self.lowpass_hz.is_some() {
            self.lowpass_pole()
        } else {
            self.ar1
        }
    }

    /// One line for the report.
    pub fn describe(&self) -> String {
        let c = &self.covariance;
        let is_diag = (0..6).all(|i| (0..6).all(|j| i == j || c[(i, j)] == 0.0));
        let same = |r: std::ops::Range<usize>| {
            let v = c[(r.start, r.start)];
            r.clone().all(|i| c[(i, i)] == v).then_some(v.sqrt())
        };
        let mut s = match (is_diag, same(0..3), same(3..6)) {
            (true, Some(f), Some(m)) => format!("white {f:.3} N, {m:.4} N m"),
            _ => format!(
                "6x6 covariance (sd {:.3} {:.3} {:.3} N, {:.4} {:.4} {:.4} N m)",
                c[(0, 0)].sqrt(),
                c[(1, 1)].sqrt(),
                c[(2, 2)].sqrt(),
                c[(3, 3)].sqrt(),
                c[(4, 4)].sqrt(),
                c[(5, 5)].sqrt()
            ),
        };
        s += if self.at_grasp {
            " at the grasp point"
        } else {
            " at the sensor origin"
        };
        s += &format!(", {} Hz", self.rate);
        if let Some(fc) = self.lowpass_hz {
            s += &format!(", low-pass {fc} Hz (a {:.4})", self.lowpass_pole());
        }
        if self.ar1 != 0.0 {
            s += &format!(", AR(1) rho {}", self.ar1);
        }
        if self.force_quantum > 0.0 || self.torque_quantum > 0.0 {
            s += &format!(
                ", quantum {} N, {} N m",
                self.force_quantum, self.torque_quantum
            );
        }
        if self.drift != 0.0 {
            s += &format!(", drift {} N/min", self.drift);
        }
        s
    }
}

/// `diag(f^2 I_3, m^2 I_3)`.
pub fn diag(force_sigma: f64, torque_sigma: f64) -> Matrix6<f64> {
    let (f, m) = (force_sigma * force_sigma, torque_sigma * torque_sigma);
    Matrix6::from_diagonal(&Vector6::new(f, f, f, m, m, m))
}

/// A factor `L` with `L L^T = c`: Cholesky, or for a semi-definite `c`
/// (a zero noise) the symmetric square root.
pub fn factor(c: &Matrix6<f64>) -> Matrix6<f64> {
    if let Some(ch) = c.cholesky() {
        return ch.l();
    }
    let e = c.symmetric_eigen();
    let sqrt = e.eigenvalues.map(|v| v.max(0.0).sqrt());
    e.eigenvectors * Matrix6::from_diagonal(&sqrt) * e.eigenvectors.transpose()
}

/// `[v]_x`: `skew(v) u = v x u`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The map of a wrench at the grasp point to the sensor origin, `d` the
/// grasp point from the sensor origin: `(f, m_g) -> (f, m_g + d x f)`.
pub fn grasp_to_sensor(d: &Vector3<f64>) -> Matrix6<f64> {
    let mut t = Matrix6::identity();
    t.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(d));
    t
}

/// A sensor in use: its noise model and its state.
#[derive(Clone)]
pub struct Sensor {
    pub noise: SensorNoise,
    l: Matrix6<f64>,
    rho: f64,
    pole: f64,
    rng: Rng,
    drift_dir: Vector3<f64>,
    /// The first reading's stamp (the drift's origin).
    t0: Option<f64>,
    /// The noise's and the low-passed signal's state.
    n: Option<Vector6<f64>>,
    s: Option<Vector6<f64>>,
}

impl Sensor {
    pub fn new(noise: SensorNoise, seed: u64) -> Sensor {
        assert!(
            noise.lowpass_hz.is_none() || noise.ar1 == 0.0,
            "a low-pass and an AR(1) together are not modelled"
        );
        assert!(noise.ar1.abs() < 1.0 && noise.rate > 0.0);
        let mut dir_rng = Rng::new(seed ^ 0xD81F_7C3B_5A90_E641);
        let drift_dir = loop {
            let v = Vector3::new(dir_rng.normal(), dir_rng.normal(), dir_rng.normal());
            if v.norm() > 1e-6 {
                break v.normalize();
            }
        };
        Sensor {
            l: factor(&noise.covariance),
            rho: noise.rho(),
            pole: noise.lowpass_pole(),
            rng: Rng::new(seed),
            drift_dir,
            t0: None,
            n: None,
            s: None,
            noise,
        }
    }

    /// The unit direction of the bias drift, in the sensor frame.
    pub fn drift_direction(&self) -> Vector3<f64> {
        self.drift_dir
    }

    /// The drift's force bias at `t` [N, sensor frame].
    pub fn bias(&self, t: f64) -> Vector3<f64> {
        let t0 = self.t0.unwrap_or(t);
        self.noise.drift * (t - t0) / 60.0 * self.drift_dir
    }

    /// The next sample of the noise alone at the sensor origin (no signal,
    /// no drift, not quantised); `d` the grasp point from the sensor origin.
    pub fn next_noise(&mut self, d: &Vector3<f64>) -> Vector6<f64> {
        let z = Vector6::from_fn(|_, _| self.rng.normal());
        let mut e = self.l * z;
        if self.noise.at_grasp {
            e = grasp_to_sensor(d) * e;
        }
        let n = match self.n {
            Some(prev) => self.rho * prev + (1.0 - self.rho * self.rho).sqrt() * e,
            None => e,
        };
        self.n = Some(n);
        n
    }

    /// The reading at `t` of the ideal wrench `clean` (sensor frame, at its
    /// origin); `d` the grasp point from the sensor origin, in the sensor frame.
    pub fn read(&mut self, t: f64, clean: &Wrench, d: &Vector3<f64>) -> Wrench {
        self.t0.get_or_insert(t);
        let b = self.bias(t);
        let w = Vector6::new(
            clean.force.x + b.x,
            clean.force.y + b.y,
            clean.force.z + b.z,
            clean.torque.x,
            clean.torque.y,
            clean.torque.z,
        );
        let s = match self.s {
            Some(prev) => self.pole * prev + (1.0 - self.pole) * w,
            None => w,
        };
        self.s = Some(s);
        let y = s + self.next_noise(d);
        let q = |v: f64, quantum: f64| {
            if quantum > 0.0 {
                quantum * (v / quantum).round()
            } else {
                v
            }
        };
        Wrench {
            force: Vector3::new(
                q(y[0], self.noise.force_quantum),
                q(y[1], self.noise.force_quantum),
                q(y[2], self.noise.force_quantum),
            ),
            torque: Vector3::new(
                q(y[3], self.noise.torque_quantum),
                q(y[4], self.noise.torque_quantum),
                q(y[5], self.noise.torque_quantum),
            ),
        }
    }
}

/// A robustness profile: the sensor's noise and where it is mounted.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub noise: SensorNoise,
    /// The sensor's translation in the end-effector frame is `[-lever, 0, 0]`
    /// (behind the grasp point on the wrist side), on the plant and told to
    /// the configuration.
    pub lever: f64,
}

impl Profile {
    pub fn new(noise: SensorNoise) -> Profile {
        Profile {
            noise,
            lever: DEFAULT_LEVER,
        }
    }

    pub fn describe(&self) -> String {
        format!(
            "{}; sensor {} m behind the grasp",
            self.noise.describe(),
            self.lever
        )
    }

    /// Mount this profile's sensor on `plant` (and tell `cfg` the mount
    /// when it is not the default), the noise seeded with `seed`.
    pub fn apply(
        &self,
        cfg: &mut compliant_pivot_core::params::Config,
        plant: &mut super::Plant,
        seed: u64,
    ) {
        if self.lever != DEFAULT_LEVER {
            super::mount_sensor(cfg, plant, [-self.lever, 0.0, 0.0], [0.0; 3]);
        } else {
            plant.sensor_in_ee = nalgebra::Isometry3::translation(-self.lever, 0.0, 0.0);
        }
        plant.force_noise = 0.0;
        plant.torque_noise = 0.0;
        plant.sensor = Some(Sensor::new(self.noise.clone(), seed));
    }
}

/// Where the profile fitted to the real PR2 recording is.
pub fn pr2_recording_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/pr2_recording_noise.yaml")
}

/// The standard profiles, by name. "pr2_recording" and "pr2_recording_48hz"
/// only when their file ([`pr2_recording_path`]) exists (it panics if the
/// file is there but unreadable).
pub fn profiles() -> Vec<(&'static str, Profile)> {
    let white = SensorNoise::default;
    let with = |f: &dyn Fn(&mut SensorNoise)| {
        let mut n = white();
        f(&mut n);
        Profile::new(n)
    };
    let mut v = vec![
        ("grasp_white", with(&|n| n.at_grasp = true)),
        ("sensor_white", Profile::new(white())),
        (
            "lever_0.05",
            Profile {
                noise: white(),
                lever: 0.05,
            },
        ),
        (
            "lever_0.25",
            Profile {
                noise: white(),
                lever: 0.25,
            },
        ),
        ("rate_50hz", with(&|n| n.rate = 50.0)),
        ("rate_100hz", with(&|n| n.rate = 100.0)),
        ("rate_7khz", with(&|n| n.rate = 7000.0)),
        ("lowpass_10hz", with(&|n| n.lowpass_hz = Some(10.0))),
        ("lowpass_100hz", with(&|n| n.lowpass_hz = Some(100.0))),
        ("lowpass_500hz", with(&|n| n.lowpass_hz = Some(500.0))),
        ("ar1_0.9", with(&|n| n.ar1 = 0.9)),
        (
            "quantised",
            with(&|n| {
                n.force_quantum = 0.1;
                n.torque_quantum = 0.005;
            }),
        ),
        // A few 0.01 N per minute, as a strain-gauge sensor warming up.
        ("drift", with(&|n| n.drift = 0.03)),
        (
            "noise_x2",
            Profile::new(SensorNoise::white(2.0 * FORCE_SIGMA, 2.0 * TORQUE_SIGMA)),
        ),
    ];
    let path = pr2_recording_path();
    if path.exists() {
        let noise = load_noise(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // The file's rate is the recorded feedback topic's (48.6 Hz), not
        // necessarily the sensor's: its covariance at 1 kHz, and at that rate.
        v.push((
            "pr2_recording",
            Profile::new(SensorNoise {
                rate: 1000.0,
                ..noise.clone()
            }),
        ));
        v.push(("pr2_recording_48hz", Profile::new(noise)));
    }
    v
}

/// A profile by name.
pub fn profile(name: &str) -> Option<Profile> {
    profiles()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, p)| p)
}

/// A noise model from a YAML file: a 6x6 covariance, row-major, channels
/// `fx fy fz tx ty tz` (sensor frame, at its origin), as a flat list of 36
/// numbers or 6 rows of 6, at the top level or under a key `covariance`
/// (looked for at any depth). Beside it, if present: `rate_hz` (or `rate`)
/// [Hz], `ar1` (or `lag1`), `lowpass_hz`, `at_grasp` (bool) or `frame`
/// (`grasp`: the covariance is at the grasp point, in the end-effector's
/// axes, which are the sensor's for an unrotated mount; `sensor`: at the
/// sensor origin). The rest as [`SensorNoise::default`].
pub fn load_noise(path: &Path) -> Result<SensorNoise, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    parse_noise(&text)
}

/// [`load_noise`] on a string.
pub fn parse_noise(text: &str) -> Result<SensorNoise, String> {
    use serde_yaml::Value;
    let doc: Value = serde_yaml::from_str(text).map_err(|e| e.to_string())?;
    // The mapping that holds `covariance`, or the document itself.
    fn find(v: &Value) -> Option<(&Value, Option<&serde_yaml::Mapping>)> {
        match v {
            Value::Sequence(_) => Some((v, None)),
            Value::Mapping(m) => {
                if let Some(c) = m.get("covariance") {
                    return Some((c, Some(m)));
                }
                m.values().find_map(|x| match x {
                    Value::Mapping(_) => find(x),
                    _ => None,
                })
            }
            Value::Tagged(t) => find(&t.value),
            _ => None,
        }
    }
    let (cov, map) = find(&doc).ok_or("no covariance (a key 'covariance' or a list)")?;
    let num = |v: &Value| v.as_f64().ok_or_else(|| format!("not a number: {v:?}"));
    let rows = cov.as_sequence().ok_or("covariance: not a list")?;
    let flat: Vec<f64> = if rows.len() == 6 && rows.iter().all(|r| r.is_sequence()) {
        let mut out = Vec::new();
        for r in rows {
            let r = r.as_sequence().unwrap();
            if r.len() != 6 {
                return Err(format!("covariance: a row of {} numbers, not 6", r.len()));
            }
            for x in r {
                out.push(num(x)?);
            }
        }
        out
    } else {
        rows.iter().map(num).collect::<Result<_, _>>()?
    };
    if flat.len() != 36 {
        return Err(format!("covariance: {} numbers, not 36", flat.len()));
    }
    let c = Matrix6::from_row_slice(&flat);
    let scale = c.diagonal().max().max(1e-300);
    if (c - c.transpose()).abs().max() > 1e-9 * scale {
        return Err("covariance: not symmetric".into());
    }
    let c = 0.5 * (c + c.transpose());
    if c.symmetric_eigen().eigenvalues.min() < -1e-9 * scale {
        return Err("covariance: not positive semi-definite".into());
    }
    let mut noise = SensorNoise {
        covariance: c,
        ..SensorNoise::default()
    };
    if let Some(m) = map {
        // Optional: a value of another shape (a list per channel) is ignored.
        let get = |keys: &[&str]| keys.iter().find_map(|k| m.get(*k)).and_then(Value::as_f64);
        if let Some(v) = get(&["rate_hz", "rate"]) {
            noise.rate = v;
        }
        if let Some(v) = get(&["ar1", "lag1"]) {
            noise.ar1 = v;
        }
        if let Some(v) = get(&["lowpass_hz"]) {
            noise.lowpass_hz = Some(v);
        }
        if let Some(v) = m.get("at_grasp").and_then(Value::as_bool) {
            noise.at_grasp = v;
        }
        match m.get("frame").and_then(Value::as_str) {
            Some("grasp") => noise.at_grasp = true,
            Some("sensor") => noise.at_grasp = false,
            Some(other) => return Err(format!("frame: '{other}', not 'grasp' or 'sensor'")),
            None => {}
        }
        if noise.lowpass_hz.is_some() && noise.ar1 != 0.0 {
            return Err("both lowpass_hz and ar1: not modelled".into());
        }
    }
    Ok(noise)
}

/// What is due at the next instant of simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Time since the previous event [s]: the plant moves over it with the
    /// twist latched at the last physics tick.
    pub dt: f64,
    /// A wrench sample (with the pose) is due, stamped so [s].
    pub sample: Option<f64>,
    /// A physics tick: the robot latches the latest commanded twist.
    pub tick: bool,
}

/// The runner's clock: physics ticks at [`PHYSICS_RATE`], wrench samples
/// at the sensor's rate, on a common nanosecond grid (sample `k` at
/// `round(k 1e9 / rate)` ns), so that 7 kHz and 1 kHz line up exactly.
#[derive(Debug, Clone)]
pub struct Clock {
    rate: f64,
    k: u64,
    j: u64,
    now_ns: i64,
}

impl Clock {
    pub fn new(rate: f64) -> Clock {
        assert!(rate > 0.0);
        Clock {
            rate,
            k: 0,
            j: 0,
            now_ns: 0,
        }
    }

    fn sample_ns(&self) -> i64 {
        (self.k as f64 * 1e9 / self.rate).round() as i64
    }

    fn tick_ns(&self) -> i64 {
        (self.j as f64 * 1e9 / PHYSICS_RATE).round() as i64
    }

    /// The current time [s].
    pub fn now(&self) -> f64 {
        self.now_ns as f64 * 1e-9
    }

    /// On to the next event (a sample, a tick or both).
    pub fn advance(&mut self) -> Event {
        let (s, p) = (self.sample_ns(), self.tick_ns());
        let next = s.min(p);
        let dt = (next - self.now_ns) as f64 * 1e-9;
        self.now_ns = next;
        let sample = (s == next).then(|| {
            self.k += 1;
            next as f64 * 1e-9
        });
        let tick = p == next;
        if tick {
            self.j += 1;
        }
        Event { dt, sample, tick }
    }
}
