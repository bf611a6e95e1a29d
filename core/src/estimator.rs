//! The estimator around the EKF (docs/design.md §4): initialisation from the
//! mean of in-contact samples, contact tracking (a contact lost for
//! `contact_loss_time` resets the filter), the prediction and update of each
//! sample, and the counters of `/diagnostics`.

use crate::ekf::{Ekf, InitStatus, Initialiser, UpdateInfo};
use crate::filter::LowPass;
use crate::measurement::Planar;
use crate::model::{Input, State};
use crate::params::EstimatorConfig;
use crate::status::UpdateStatus;
use nalgebra::Matrix4;

/// Time constant of the low-pass on `|fey|` that decides contact loss [s].
const CONTACT_FILTER_TIME: f64 = 0.01;

/// Updates applied and skipped, and the last NIS.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    pub updates: u64,
    pub skipped: u64,
    /// Normalised innovation squared of the last update (NaN-free; 0 before any).
    pub nis: f64,
    /// Why the last skipped update was skipped.
    pub last_skip: Option<UpdateStatus>,
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct Estimator {
    cfg: EstimatorConfig,
    ekf: Ekf,
    init: Initialiser,
    contact_lost_since: Option<f64>,
    /// `|fey|` low-passed, for the contact-loss decision.
    contact_force: LowPass,
    counters: Counters,
}

impl Estimator {
    pub fn new(cfg: EstimatorConfig) -> Estimator {
        Estimator {
            ekf: Ekf::new(cfg.clone()),
            cfg,
            init: Initialiser::default(),
            contact_lost_since: None,
            contact_force: LowPass::new(CONTACT_FILTER_TIME),
            counters: Counters::default(),
        }
    }

    /// New tuning; the state is kept.
    pub fn set_config(&mut self, cfg: EstimatorConfig) {
        self.ekf.set_config(cfg.clone());
        self.cfg = cfg;
    }

    pub fn is_initialised(&self) -> bool {
        self.ekf.is_initialised()
    }

    /// Initialised and the normal force not lost.
    pub fn in_contact(&self) -> bool {
        self.ekf.is_initialised() && self.contact_lost_since.is_none()
    }

    pub fn state(&self) -> &State {
        self.ekf.state()
    }

    pub fn covariance(&self) -> &Matrix4<f64> {
        self.ekf.covariance()
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// One sample at `now`: the measured grasp twist `u` over `dt` (`None`
    /// after a gap or at the first sample) and the planar measurement `m`.
    pub fn step(
        &mut self,
        now: f64,
        u: &Input,
        m: &Planar,
        dt: Option<f64>,
    ) -> (UpdateStatus, UpdateInfo) {
        self.track_contact(now, m);
        let (status, info) = self.estimate(u, m, dt);
        let c = &mut self.counters;
        if status.is_skip() {
            c.skipped += 1;
            c.last_skip = Some(status);
        } else if status == UpdateStatus::Applied {
            c.updates += 1;
        }
        c.nis = if info.nis.is_finite() { info.nis } else { 0.0 };
        (status, info)
    }

    /// §4: initialise from the mean of in-contact samples, then predict and update.
    fn estimate(&mut self, u: &Input, m: &Planar, dt: Option<f64>) -> (UpdateStatus, UpdateInfo) {
        let e = &self.cfg;
        if !self.ekf.is_initialised() {
            let status = match self.init.add(m, e.init_force, e.init_samples) {
                InitStatus::NoContact => UpdateStatus::WaitingForContact,
                InitStatus::Averaging { count, of } => UpdateStatus::Initialising { count, of },
                InitStatus::Ready(mean) => match self.ekf.initialise(&mean) {
                    Ok(()) => UpdateStatus::Initialised,
                    Err(skip) => UpdateStatus::InitialisationFailed(skip),
                },
            };
            return (status, UpdateInfo::default());
        }
        let Some(dt) = dt else {
            return (UpdateStatus::AfterGap, UpdateInfo::default());
        };
        match self
            .ekf
            .predict(u, m.xe, dt)
            .and_then(|_| self.ekf.update(m, dt))
        {
            Ok(info) => match info.skipped {
                None => (UpdateStatus::Applied, info),
                Some(skip) => (UpdateStatus::Skipped(skip), info),
            },
            Err(err) => (UpdateStatus::Rejected(err), UpdateInfo::default()),
        }
    }

    /// Contact bookkeeping: a contact lost for `contact_loss_time` resets the filter.
    fn track_contact(&mut self, now: f64, m: &Planar) {
        if self.contact_force.update(now, m.fey.abs()) >= self.cfg.contact_force_min {
            self.contact_lost_since = None;
            return;
        }
        let since = *self.contact_lost_since.get_or_insert(now);
        if now - since >= self.cfg.contact_loss_time && self.ekf.is_initialised() {
            self.ekf.reset();
            self.init.reset();
        }
    }
}
