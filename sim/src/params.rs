//! The physics' parameters: `PhysicsParams` of scripts/mock_pr2/physics.py,
//! field for field (the `physics:` section that `mock_pr2.py --print-config`
//! prints, a profile already applied). Lengths in m, angles in rad, forces
//! in N, torques in N m, times in s.

use serde::Deserialize;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsParams {
    pub surface_position: [f64; 3],
    pub surface_rpy: [f64; 3],
    pub surface_tangent_axis: [f64; 3],
    pub surface_normal_axis: [f64; 3],
    pub bar_length: f64,
    pub grasp_offset: [f64; 3],
    pub ee_angle_axis: [f64; 3],
    pub spring_k0: f64,
    pub spring_c3: f64,
    pub theta_0: f64,
    pub contact_branch: Branch,
    pub friction_mu: f64,
    pub friction_v_smooth: f64,
    pub lag_tau: f64,
    pub arm_stiffness: f64,
    pub sensor_translation: [f64; 3],
    pub sensor_rpy: [f64; 3],
    pub sensor_sign: f64,
    pub sensor_bias_force: [f64; 3],
    pub sensor_bias_torque: [f64; 3],
    pub tool_mass: f64,
    pub tool_com: [f64; 3],
    pub gravity: [f64; 3],
    pub noise_force: f64,
    pub noise_torque: f64,
    pub noise_reference: NoiseReference,
    /// 36 numbers (row-major 6x6) or 6 rows of 6, [fx fy fz tx ty tz].
    pub noise_covariance: Option<Covariance>,
    pub noise_covariance_frame: CovarianceFrame,
    pub noise_lowpass_hz: f64,
    pub noise_ar1: f64,
    pub noise_quantum_force: f64,
    pub noise_quantum_torque: f64,
    pub noise_drift_force: f64,
    pub noise_drift_torque: f64,
    /// Already applied to the fields above by the Python side; kept for the record.
    pub noise_profile: Option<String>,
    pub initial_planar: [f64; 3],
    pub initial_ee_position: Option<[f64; 3]>,
    pub initial_ee_quaternion: Option<[f64; 4]>,
    pub seed: Option<u64>,
}

/// Which of the two contact angles (`asin` branches) the tip takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Branch {
    /// `cos theta_c > 0`: the tip behind the grasp point (the paper's case).
    Positive,
    Negative,
    /// The intersection nearest the previous angle.
    Continuous,
}

/// Where the white noise is independent per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseReference {
    /// At the sensor origin, as a datasheet states it (the default).
    Sensor,
    /// At the grasp point, mapped to the sensor.
    Grasp,
    /// `noise_covariance`, in `noise_covariance_frame`.
    Covariance,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CovarianceFrame {
    Sensor,
    Grasp,
}

/// A 6x6 covariance as 36 numbers or 6 rows.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Covariance {
    Flat(Vec<f64>),
    Rows(Vec<Vec<f64>>),
}

impl Covariance {
    /// Row-major, 36 numbers, or why not.
    pub fn flat(&self) -> Result<[f64; 36], String> {
        let v: Vec<f64> = match self {
            Covariance::Flat(v) => v.clone(),
            Covariance::Rows(r) => r.iter().flatten().copied().collect(),
        };
        v.try_into().map_err(|v: Vec<f64>| {
            format!("noise_covariance: 36 numbers expected, got {}", v.len())
        })
    }
}

impl Default for PhysicsParams {
    fn default() -> PhysicsParams {
        PhysicsParams {
            surface_position: [0.6, 0.0, 0.75],
            surface_rpy: [0.0; 3],
            surface_tangent_axis: [1.0, 0.0, 0.0],
            surface_normal_axis: [0.0, 0.0, 1.0],
            bar_length: 0.12,
            grasp_offset: [0.0; 3],
            ee_angle_axis: [-1.0, 0.0, 0.0],
            spring_k0: 0.17,
            spring_c3: 3.0,
            theta_0: 0.02,
            contact_branch: Branch::Positive,
            friction_mu: 0.0,
            friction_v_smooth: 0.002,
            lag_tau: 0.03,
            arm_stiffness: 3000.0,
            sensor_translation: [-0.18, 0.0, 0.0],
            sensor_rpy: [0.0; 3],
            sensor_sign: 1.0,
            sensor_bias_force: [0.0; 3],
            sensor_bias_torque: [0.0; 3],
            tool_mass: 0.0,
            tool_com: [0.0; 3],
            gravity: [0.0, 0.0, -9.81],
            noise_force: 0.13,
            noise_torque: 0.007,
            noise_reference: NoiseReference::Sensor,
            noise_covariance: None,
            noise_covariance_frame: CovarianceFrame::Sensor,
            noise_lowpass_hz: 0.0,
            noise_ar1: 0.0,
            noise_quantum_force: 0.0,
            noise_quantum_torque: 0.0,
            noise_drift_force: 0.0,
            noise_drift_torque: 0.0,
            noise_profile: None,
            initial_planar: [0.25, 0.1, 0.75],
            initial_ee_position: None,
            initial_ee_quaternion: None,
            seed: None,
        }
    }
}

impl PhysicsParams {
    /// The checks of physics.py's `validate` that keep the physics finite.
    pub fn validate(&self) -> Result<(), String> {
        let need = |ok: bool, key: &str, why: &str| {
            if ok {
                Ok(())
            } else {
                Err(format!("physics.{key}: {why}"))
            }
        };
        need(self.bar_length > 0.0, "bar_length", "must be > 0")?;
        need(self.spring_k0 > 0.0, "spring_k0", "must be > 0")?;
        need(self.lag_tau >= 0.0, "lag_tau", "must be >= 0")?;
        need(self.arm_stiffness >= 0.0, "arm_stiffness", "must be >= 0")?;
        need(
            self.sensor_sign == 1.0 || self.sensor_sign == -1.0,
            "sensor_sign",
            "must be 1 or -1",
        )?;
        need(
            (0.0..1.0).contains(&self.noise_ar1),
            "noise_ar1",
            "must be in [0, 1)",
        )?;
        need(
            !(self.noise_lowpass_hz > 0.0 && self.noise_ar1 > 0.0),
            "noise_lowpass_hz",
            "at most one of noise_lowpass_hz and noise_ar1",
        )?;
        need(
            self.noise_reference != NoiseReference::Covariance || self.noise_covariance.is_some(),
            "noise_covariance",
            "needed with noise_reference covariance",
        )?;
        if let Some(c) = &self.noise_covariance {
            c.flat()?;
        }
        let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        need(
            norm(&self.ee_angle_axis) > 0.0,
            "ee_angle_axis",
            "must not be zero",
        )?;
        Ok(())
    }
}
