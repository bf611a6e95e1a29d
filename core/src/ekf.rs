//! The discrete EKF of docs/design.md §4 over the model of §3.
//!
//! Euler prediction `x+ = x + G(x)u dt`, `F = I + A dt`. Noise is given in
//! physical units (§4, "Noise"): the process noise as spectral densities, so
//! `R_step = diag(process_noise_density, stiffness_noise_density) dt` over the
//! interval `dt` since the last sample; the measurement noise as the variances
//! of one sample, `Q_step = diag(measurement variances)`, whatever the rate (a
//! faster sensor gives more samples, hence more information).
//!
//! Beyond the authors' implementation: the innovation is taken at the
//! prediction; the update is in Joseph form and the covariance symmetric by
//! construction (`(M + M^T)/2` at every step);
//! `Ks` stays in `[ks_min, ks_max]`; the update is skipped (and the reason
//! reported) when the normal force is below the contact threshold, `|dx|` is
//! near zero, or the NIS gate rejects the sample; a non-finite input is an
//! error and never reaches the state; without adaptation `Ks` is held (its gain
//! row is zero) so "no adaptation" means exactly that.

use crate::consider::ConsideredBias;
use crate::fading::{self, Fading};
use crate::measurement::Planar;
use crate::model::{self, Input, KS, Meas, MeasJacobian, MeasurementForm, State, THETA};
use crate::params::EstimatorConfig;
use crate::types::finite;
use nalgebra::{Matrix4, Matrix4x6, Matrix6, Vector4};
use thiserror::Error;

/// `theta_c` is kept inside `(-LIMIT, LIMIT)` so `tan` stays finite.
pub const THETA_LIMIT: f64 = 1.45;

#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum EkfError {
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    #[error("covariance not positive definite")]
    NotPositiveDefinite,
    #[error("time step {0} s is not positive")]
    BadStep(f64),
}

/// Why an update did not change the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Skip {
    NotInitialised,
    /// `|fey|` below `contact_force_min`: contact lost, `tau_e / fey` meaningless.
    NoContact,
    /// `|dx|` below `dx_min`.
    NearSingularity,
    /// NIS above the gate.
    Gated(f64),
}

impl std::fmt::Display for Skip {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Skip::NotInitialised => write!(f, "skipped: not initialised"),
            Skip::NoContact => write!(f, "skipped: normal force below contact threshold"),
            Skip::NearSingularity => write!(f, "skipped: |dx| near zero"),
            Skip::Gated(nis) => write!(f, "skipped: NIS {nis:.1} above gate"),
        }
    }
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateInfo {
    /// `None`: applied.
    pub skipped: Option<Skip>,
    /// `y - h(x_prior)` of the three measurements of §3.
    pub innovation: [f64; 3],
    /// All four rows of the innovation (the height row 0 without it).
    pub nu: Vector4<f64>,
    /// `C P- C^T` and the considered bias's terms: the innovation's
    /// covariance less the measurement noise, for the covariance matching
    /// of [`crate::adapt`].
    pub predicted: Matrix4<f64>,
    pub nis: f64,
    /// The innovation-bias statistic of [`crate::fading`] (0: off).
    pub bias: f64,
}

/// `(M + M^T) / 2`: every covariance exactly symmetric.
pub fn sym(m: &Matrix4<f64>) -> Matrix4<f64> {
    0.5 * (m + m.transpose())
}

/// The EKF. `x = [xc, theta_c, fcy, Ks]`.
#[derive(Debug, Clone)]
pub struct Ekf {
    cfg: EstimatorConfig,
    x: State,
    p: Matrix4<f64>,
    initialised: bool,
    /// Initialised at least once: `x[KS]` holds a learnt value.
    initialised_once: bool,
    /// Time predicted over since the last update [s].
    since_update: f64,
    fading: Fading,
    /// The sensor's bias the filter considers ([`crate::consider`]).
    bias: ConsideredBias,
}

fn finite4(v: &Vector4<f64>) -> bool {
    finite(v.iter())
}

impl Ekf {
    pub fn new(cfg: EstimatorConfig) -> Ekf {
        let x = State::new(0.0, 0.0, 0.0, cfg.ks_initial);
        let p = Matrix4::from_diagonal(&cfg.initial_covariance);
        Ekf {
            cfg,
            x,
            p,
            initialised: false,
            initialised_once: false,
            since_update: 0.0,
            fading: Fading::default(),
            bias: ConsideredBias::default(),
        }
    }

    /// New tuning; the state is kept, `Ks` moved into the new bounds.
    pub fn set_config(&mut self, cfg: EstimatorConfig) {
        self.cfg = cfg;
        self.x[KS] = self.x[KS].clamp(self.cfg.ks_min, self.cfg.ks_max);
    }

    pub fn state(&self) -> &State {
        &self.x
    }

    pub fn covariance(&self) -> &Matrix4<f64> {
        &self.p
    }

    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// The considered bias ([`crate::consider`]).
    pub fn considered_bias(&self) -> &ConsideredBias {
        &self.bias
    }

    /// The sensor's drift, `[N, N m]` per minute on every axis.
    pub fn set_bias_drift(&mut self, per_minute: &[f64; 2]) {
        self.bias.set_drift(per_minute);
    }

    /// A tare ended with a mean of this covariance.
    pub fn tared(&mut self, mean_covariance: &Matrix6<f64>) {
        self.bias.tared(mean_covariance);
    }

    /// `dt` seconds passed: the bias drifts, in contact or not.
    pub fn drift(&mut self, dt: f64) {
        if dt > 0.0 && dt.is_finite() {
            self.bias.drift(dt);
        }
    }

    /// Forget the contact estimate: the next contact re-initialises (with the
    /// learnt `Ks` only if `keep_ks`).
    pub fn reset(&mut self) {
        self.initialised = false;
    }

    /// Initialise from an in-contact measurement (§4):
    /// `xc = xe - tau_e/fey`, `theta_c = theta_e - theta_0 + tau_e/Ks`, `fcy = fey`;
    /// `r` is the noise of `m` in the update's rows (of the mean, if `m`
    /// is one), which [`Ekf::initial_covariance`] carries into `P0`, and `d`
    /// the map of the sensor's bias into those rows ([`crate::consider`]).
    pub fn initialise(
        &mut self,
        m: &Planar,
        r: &Matrix4<f64>,
        d: &Matrix4x6<f64>,
    ) -> Result<(), Skip> {
        if m.fey.abs() < self.cfg.contact_force_min {
            return Err(Skip::NoContact);
        }
        // A new contact may be a new grasp: start from ks_initial unless told the grasp is the same.
        let ks = if self.cfg.keep_ks && self.initialised_once {
            self.x[KS]
        } else {
            self.cfg.ks_initial
        }
        .clamp(self.cfg.ks_min, self.cfg.ks_max);
        let dx = m.tau_e / m.fey;
        let x = State::new(
            m.xe - dx,
            (m.theta_e - self.cfg.theta_0 + m.tau_e / ks).clamp(-THETA_LIMIT, THETA_LIMIT),
            m.fey,
            ks,
        );
        if !finite4(&x) {
            return Err(Skip::NoContact);
        }
        let j = self.initialisation_map(m, ks);
        let mut bias = self.bias;
        let p = sym(&(Matrix4::from_diagonal(&self.cfg.initial_covariance)
            + j * r * j.transpose()
            + bias.initialised(&j, d)));
        if !finite(p.iter()) || !finite(bias.p_xb.iter()) {
            return Err(Skip::NoContact);
        }
        self.bias = bias;
        self.x = x;
        self.p = p;
        self.since_update = 0.0;
        self.fading.reset();
        self.initialised = true;
        self.initialised_once = true;
        Ok(())
    }

    /// `J`, the initialisation's Jacobian in the update's rows `[y1,
    /// theta_e, f_ey, y_e]`, for `P0 = diag(initial_covariance) + J r J^T +
    /// J D P_bb D^T J^T` (§4 "Initialisation"): the configured prior plus the
    /// noise and the bias of the measurement the state was formed from. A
    /// few samples of a small first-contact force give an `x_c` tens of
    /// millimetres off; `P0` says so.
    #[rustfmt::skip]
    fn initialisation_map(&self, m: &Planar, ks: f64) -> Matrix4<f64> {
        let (f, tau) = (m.fey, m.tau_e);
        // Columns: y1, theta_e, f_ey, y_e; rows: xc, theta_c, fcy, Ks.
        match self.cfg.measurement_form {
            // y1 = tau_e: xc = xe - y1/f, theta_c = theta_e - theta_0 + y1/Ks.
            MeasurementForm::Torque => Matrix4::new(
                -1.0 / f, 0.0, tau / (f * f), 0.0,
                1.0 / ks, 1.0, 0.0,           0.0,
                0.0,      0.0, 1.0,           0.0,
                0.0,      0.0, 0.0,           0.0,
            ),
            // y1 = tau_e/f: xc = xe - y1, theta_c = theta_e - theta_0 + y1 f/Ks.
            MeasurementForm::Ratio => Matrix4::new(
                -1.0,   0.0, 0.0,           0.0,
                f / ks, 1.0, tau / (f * ks), 0.0,
                0.0,    0.0, 1.0,           0.0,
                0.0,    0.0, 0.0,           0.0,
            ),
        }
    }

    /// Prediction over `dt` with the grasp-point twist `u`.
    pub fn predict(&mut self, u: &Input, xe: f64, dt: f64) -> Result<(), EkfError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(EkfError::BadStep(dt));
        }
        if !finite(u.iter()) || !xe.is_finite() {
            return Err(EkfError::NonFinite("input"));
        }
        if !self.initialised {
            return Ok(());
        }
        let dx = model::guard_dx(xe - self.x[model::XC], self.cfg.dx_min);
        let (g, a) = model::process_linearised(&self.x, u, dx);
        let f = Matrix4::identity() + a * dt;
        let mut x = self.x + g * dt;
        let ks_noise = if self.cfg.adapt_stiffness {
            self.cfg.stiffness_noise_density
        } else {
            0.0
        };
        let q = &self.cfg.process_noise_density;
        let r = Vector4::new(q[0], q[1], q[2], ks_noise) * dt;
        let p = sym(&(f * self.p * f.transpose() + Matrix4::from_diagonal(&r)));
        self.since_update += dt;
        self.clamp(&mut x);
        self.commit(x, p)?;
        self.bias.predict(&f);
        Ok(())
    }

    /// Measurement update with the planar measurement `m`, the noise `q` of
    /// this sample (full: the wrench rows carry their cross term; built by
    /// [`crate::adapt`]) and `d`, the map of the sensor's bias into the rows
    /// ([`crate::consider`]), one sample (§4).
    pub fn update(
        &mut self,
        m: &Planar,
        q: &Matrix4<f64>,
        d: &Matrix4x6<f64>,
    ) -> Result<UpdateInfo, EkfError> {
        let vals = [m.xe, m.ye, m.theta_e, m.fey, m.tau_e];
        if !finite(&vals) {
            return Err(EkfError::NonFinite("measurement"));
        }
        if let Some(s) = self.skip(m) {
            return Ok(UpdateInfo {
                skipped: Some(s),
                ..Default::default()
            });
        }
        // After the skips: the ratio form's noise divides by f_ey.
        if !finite(q.iter()) {
            return Err(EkfError::NonFinite("measurement noise"));
        }
        let (nu, c, q) = self.innovation(m, q);
        // With the considered bias (its error `e = x_est - x`): `S = C P C^T
        // - C P_xb D^T - D P_bx C^T + D P_bb D^T + Q`, `K = (P C^T - P_xb
        // D^T) S^-1`.
        let (xd, dbd) = self.bias.innovation_terms(d);
        let cp_plain = c * self.p;
        let cp = cp_plain - xd.transpose();
        let cxd = c * xd;
        let predicted = sym(&(cp_plain * c.transpose() - cxd - cxd.transpose() + dbd));
        let s = sym(&(predicted + q));
        // Solved with the Cholesky factor, `S` never inverted:
        // `NIS = nu^T S^-1 nu`, `K = (S^-1 (C P - D P_bx))^T` (`S` symmetric).
        let chol = s.cholesky().ok_or(EkfError::NotPositiveDefinite)?;
        let nis = nu.dot(&chol.solve(&nu));
        let dt = std::mem::take(&mut self.since_update);
        let w = chol.l().solve_lower_triangular(&nu).unwrap_or_default();
        let bias = self.fading.observe(&w, dt, self.cfg.bias_window_time);
        let info = UpdateInfo {
            skipped: None,
            innovation: [nu[0], nu[1], nu[2]],
            nu,
            predicted,
            nis,
            bias,
        };
        if self.cfg.nis_gate > 0.0 && nis > self.cfg.nis_gate {
            return Ok(UpdateInfo {
                skipped: Some(Skip::Gated(nis)),
                ..info
            });
        }
        self.correct(&chol.solve(&cp).transpose(), &c, &q, &nu, d)?;
        let prior = &self.cfg.initial_covariance;
        if let Some(p) = fading::faded(&self.p, bias, dt, self.cfg.fade_time, prior) {
            self.p = p;
        }
        Ok(info)
    }

    /// Why the update of `m` is skipped before any linearisation (§4), if it is.
    fn skip(&self, m: &Planar) -> Option<Skip> {
        if !self.initialised {
            return Some(Skip::NotInitialised);
        }
        if m.fey.abs() < self.cfg.contact_force_min {
            return Some(Skip::NoContact);
        }
        let dx = m.xe - self.x[model::XC];
        if dx.abs() < self.cfg.dx_min {
            return Some(Skip::NearSingularity);
        }
        None
    }

    /// The innovation `nu = y - h(x)` of §3's measurements at the
    /// prediction, the Jacobian `C`, and the noise `q`, with the height row
    /// made inert when it is not used.
    fn innovation(&self, m: &Planar, q: &Matrix4<f64>) -> (Meas, MeasJacobian, Matrix4<f64>) {
        let dx = m.xe - self.x[model::XC];
        let form = self.cfg.measurement_form;
        let y1 = match form {
            MeasurementForm::Ratio => m.tau_e / m.fey,
            MeasurementForm::Torque => m.tau_e,
        };
        let y = Meas::new(y1, m.theta_e - self.cfg.theta_0, m.fey, m.ye);
        let (h, mut c) = model::measurement_linearised(&self.x, dx, form);
        let mut nu = y - h;
        let mut q = *q;
        if !self.cfg.use_height {
            // A missing row: zero Jacobian row and innovation, unit variance
            // and no cross term; its gain column is then exactly zero.
            c.row_mut(3).fill(0.0);
            nu[3] = 0.0;
            q.row_mut(3).fill(0.0);
            q.column_mut(3).fill(0.0);
            q[(3, 3)] = 1.0;
        }
        (nu, c, q)
    }

    /// The correction with the gain `k` (its `Ks` row held without
    /// adaptation), the covariance in Joseph form with the considered
    /// bias's terms (§4).
    fn correct(
        &mut self,
        k: &Matrix4<f64>,
        c: &MeasJacobian,
        q: &Matrix4<f64>,
        nu: &Meas,
        d: &Matrix4x6<f64>,
    ) -> Result<(), EkfError> {
        let mut k = *k;
        if !self.cfg.adapt_stiffness {
            k.row_mut(KS).fill(0.0);
        }
        let mut x = self.x + k * nu;
        // Joseph form: valid for any gain, so also for the held Ks row.
        let i_kc = Matrix4::identity() - k * c;
        let mut bias = self.bias;
        let from_bias = bias.corrected(&i_kc, &k, d);
        let p = sym(&(i_kc * self.p * i_kc.transpose() + k * q * k.transpose() + from_bias));
        self.clamp(&mut x);
        self.commit(x, p)?;
        self.bias = bias;
        Ok(())
    }

    fn clamp(&self, x: &mut State) {
        x[THETA] = x[THETA].clamp(-THETA_LIMIT, THETA_LIMIT);
        x[KS] = x[KS].clamp(self.cfg.ks_min, self.cfg.ks_max);
    }

    /// Accept a new state and covariance only if both are finite and the
    /// covariance is positive definite; otherwise keep the old ones.
    fn commit(&mut self, x: State, p: Matrix4<f64>) -> Result<(), EkfError> {
        if !finite4(&x) {
            return Err(EkfError::NonFinite("state"));
        }
        if !finite(p.iter()) || p.cholesky().is_none() {
            return Err(EkfError::NotPositiveDefinite);
        }
        self.x = x;
        self.p = p;
        Ok(())
    }
}

/// The mean of `init_samples` consecutive in-contact measurements, from which
/// the filter initialises (§4: one sample's `tau_e / fey` is too noisy).
/// A sample below `contact_force_min` restarts it; a full window whose mean
/// force is below `init_force` is dropped (a single noisy sample near
/// `init_force` no longer restarts a 0.2 s window).
#[derive(Debug, Clone, Copy, Default)]
pub struct Initialiser {
    sum: [f64; 5],
    count: usize,
}

/// Where an initialisation stands after a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitStatus {
    /// `|fey|` below `contact_force_min`, or a window's mean below
    /// `init_force`: the average restarts.
    NoContact,
    Averaging {
        count: usize,
        of: usize,
    },
    /// Enough samples: their mean.
    Ready(Planar),
}

impl Initialiser {
    pub fn reset(&mut self) {
        *self = Initialiser::default();
    }

    /// `forces`: `(contact_force_min, init_force)`.
    pub fn add(&mut self, m: &Planar, forces: (f64, f64), samples: usize) -> InitStatus {
        let (contact_force, init_force) = forces;
        if m.fey.abs() < contact_force {
            self.reset();
            return InitStatus::NoContact;
        }
        for (acc, v) in self
            .sum
            .iter_mut()
            .zip([m.xe, m.ye, m.theta_e, m.fey, m.tau_e])
        {
            *acc += v;
        }
        self.count += 1;
        if self.count < samples {
            return InitStatus::Averaging {
                count: self.count,
                of: samples,
            };
        }
        let n = self.count as f64;
        let [xe, ye, theta_e, fey, tau_e] = self.sum.map(|s| s / n);
        self.reset();
        if fey.abs() < init_force {
            return InitStatus::NoContact;
        }
        InitStatus::Ready(Planar {
            xe,
            ye,
            theta_e,
            fey,
            fex: 0.0,
            tau_e,
        })
    }
}
