//! The sensor's noise, in the sensor frame (physics.py, "Noise models"):
//! white at the sensor origin, at the grasp point or from a covariance;
//! coloured by a first-order low-pass or AR(1); a linear drift; quantised
//! (the quantisation is applied to the whole reading, in `physics`).

use crate::params::{CovarianceFrame, NoiseReference, PhysicsParams};
use crate::rng::Rng;
use crate::rot::{rpy_to_matrix, skew};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

pub struct SensorNoise {
    reference: NoiseReference,
    force: f64,
    torque: f64,
    /// `x = C w` for the covariance reference, in the sensor frame.
    factor: Option<Matrix6<f64>>,
    lowpass_hz: f64,
    ar1: f64,
    /// The coloured noise `n_{k-1}`.
    state: Option<Vector6<f64>>,
    /// Per second, sensor frame.
    pub drift_rate: Vector6<f64>,
}

/// `C` with `C C^T = c`: Cholesky, or `V sqrt(lambda)` when `c` is only
/// semi-definite (physics.py's `_psd_factor`).
fn psd_factor(c: &Matrix6<f64>) -> Matrix6<f64> {
    if let Some(ch) = c.cholesky() {
        return ch.l();
    }
    let e = c.symmetric_eigen();
    let mut v = e.eigenvectors;
    for (j, lam) in e.eigenvalues.iter().enumerate() {
        let s = lam.max(0.0).sqrt();
        v.column_mut(j).scale_mut(s);
    }
    v
}

impl SensorNoise {
    /// The fixed parts (the drift's signs drawn from `rng`, as physics.py does).
    pub fn new(p: &PhysicsParams, rng: &mut Rng) -> Result<SensorNoise, String> {
        let mut factor = None;
        if p.noise_reference == NoiseReference::Covariance {
            let flat = p
                .noise_covariance
                .as_ref()
                .ok_or("noise_covariance: needed")?
                .flat()?;
            let mut c = psd_factor(&Matrix6::from_row_slice(&flat));
            if p.noise_covariance_frame == CovarianceFrame::Grasp {
                // Grasp wrench (ee axes) -> sensor reading (sensor axes):
                // f_s = R^T f, m_s = R^T m + (R^T d) x (R^T f).
                let rt = rpy_to_matrix(p.sensor_rpy).transpose();
                let d_s =
                    rt * (Vector3::from(p.grasp_offset) - Vector3::from(p.sensor_translation));
                let mut t = Matrix6::zeros();
                t.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
                t.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
                t.fixed_view_mut::<3, 3>(3, 0).copy_from(&(skew(&d_s) * rt));
                c = t * c;
            }
            factor = (c.iter().any(|x| *x != 0.0)).then_some(c);
        }
        let mut drift_rate = Vector6::zeros();
        if p.noise_drift_force > 0.0 || p.noise_drift_torque > 0.0 {
            for i in 0..6 {
                let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                let rate = if i < 3 {
                    p.noise_drift_force
                } else {
                    p.noise_drift_torque
                };
                drift_rate[i] = sign * rate / 60.0;
            }
        }
        Ok(SensorNoise {
            reference: p.noise_reference,
            force: p.noise_force,
            torque: p.noise_torque,
            factor,
            lowpass_hz: p.noise_lowpass_hz,
            ar1: p.noise_ar1,
            state: None,
            drift_rate,
        })
    }

    /// This step's additive noise (without drift); `r_s` the sensor's
    /// rotation, `d` the sensor origin to the grasp point (base frame).
    pub fn sample(
        &mut self,
        rng: &mut Rng,
        dt: f64,
        r_s: &Matrix3<f64>,
        d: &Vector3<f64>,
    ) -> Vector6<f64> {
        let mut normals = || Vector6::from_fn(|_, _| rng.normal());
        let x = if let Some(c) = &self.factor {
            c * normals()
        } else if self.reference != NoiseReference::Covariance
            && (self.force > 0.0 || self.torque > 0.0)
        {
            let w = normals();
            let nf = self.force * w.fixed_rows::<3>(0);
            let mut nm = self.torque * w.fixed_rows::<3>(3);
            if self.reference == NoiseReference::Grasp {
                nm += (r_s.transpose() * d).cross(&nf);
            }
            Vector6::new(nf[0], nf[1], nf[2], nm[0], nm[1], nm[2])
        } else {
            Vector6::zeros()
        };
        if self.lowpass_hz <= 0.0 && self.ar1 <= 0.0 {
            return x;
        }
        let next = match self.state {
            None => x,
            Some(prev) if dt > 0.0 => {
                let (a, b) = if self.lowpass_hz > 0.0 {
                    let e = -2.0 * std::f64::consts::PI * self.lowpass_hz * dt;
                    (e.exp(), (-(2.0 * e).exp_m1()).sqrt())
                } else {
                    (self.ar1, (1.0 - self.ar1 * self.ar1).sqrt())
                };
                a * prev + b * x
            }
            Some(prev) => prev,
        };
        self.state = Some(next);
        next
    }
}
