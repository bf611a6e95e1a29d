//! The estimator around the EKF (docs/design.md §4): initialisation from the
//! mean of in-contact samples, contact tracking (a contact lost for
//! `contact_loss_time` resets the filter), the prediction and update of each
//! sample with the adapted measurement noise ([`crate::adapt`]), and the
//! counters of `/diagnostics`.

use crate::adapt::NoiseScale;
use crate::ekf::{Ekf, InitStatus, Initialiser, UpdateInfo};
use crate::filter::LowPass;
use crate::measurement::Planar;
use crate::model::{Input, State};
use crate::params::{EstimatorConfig, HealthConfig};
use crate::status::UpdateStatus;
use nalgebra::{Matrix4, Matrix4x6, Matrix6};

/// Time constant of the low-pass on `|fey|` that decides contact loss [s].
const CONTACT_FILTER_TIME: f64 = 0.01;
/// Weight of one interval in the running estimate of the sample period.
const PERIOD_WEIGHT: f64 = 0.01;
/// Longest prediction sub-step, in nominal periods: a long interval is
/// integrated in steps of about one period (Euler stays accurate).
const MAX_SUBSTEPS: usize = 200;

/// Updates applied and skipped, and the last NIS.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    pub updates: u64,
    pub skipped: u64,
    /// Normalised innovation squared of the last update (NaN-free; 0 before any).
    pub nis: f64,
    /// Why the last skipped update was skipped.
    pub last_skip: Option<UpdateStatus>,
    /// Re-initialisations after `health.skip_time` of skipped updates.
    pub reinitialisations: u64,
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
    /// The stream's nominal sample period [s], a running mean of the
    /// intervals, each clipped to [0.5, 2] times the current value so that a
    /// gap moves it by at most 1 %.
    period: Option<f64>,
    /// Since when updates of the initialised filter are skipped (or rejected) in a row.
    skipping_since: Option<f64>,
    /// Updates skipped in a row.
    skips_in_a_row: u64,
    /// Re-initialised for skipping and no update applied since.
    reinitialised: bool,
    /// Skipped updates before a re-initialisation that followed one made for
    /// skipping, until an update is applied.
    stuck: Option<u64>,
    /// The measurement the filter was last initialised from, and when.
    initialised_from: Option<Planar>,
    initialised_at: f64,
    /// `health.skip_time` and `health.nis_warmup_time` [s].
    skip_time: f64,
    warmup_time: f64,
    /// The measurement noise's online scale.
    scale: NoiseScale,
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
            period: None,
            skipping_since: None,
            skips_in_a_row: 0,
            reinitialised: false,
            stuck: None,
            initialised_from: None,
            initialised_at: 0.0,
            skip_time: HealthConfig::default().skip_time,
            warmup_time: HealthConfig::default().nis_warmup_time,
            scale: NoiseScale::default(),
        }
    }

    /// The sensor's bias drift, `[N, N m]` per minute on every axis
    /// (`sensor.bias_drift`, [`crate::consider`]).
    pub fn set_bias_drift(&mut self, per_minute: &[f64; 2]) {
        self.ekf.set_bias_drift(per_minute);
    }

    /// A tare ended: the bias it left has this covariance (its mean's).
    pub fn tared(&mut self, mean_covariance: &Matrix6<f64>) {
        self.ekf.tared(mean_covariance);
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

    /// The measurement the filter was last initialised from (the first
    /// contact's mean, or the sample of a re-initialisation).
    pub fn initialised_from(&self) -> Option<&Planar> {
        self.initialised_from
            .as_ref()
            .filter(|_| self.ekf.is_initialised())
    }

    /// Updates skipped in a row right after a re-initialisation, once they
    /// lasted `health.skip_time` again: re-initialising did not help (the
    /// filter re-initialises again all the same).
    pub fn stuck(&self) -> Option<u64> {
        self.stuck
    }

    /// `health.skip_time` and `health.nis_warmup_time`.
    pub fn set_health(&mut self, h: &HealthConfig) {
        self.skip_time = h.skip_time;
        self.warmup_time = h.nis_warmup_time;
    }

    /// The measurement noise's `[wrench, geometry]` scales.
    pub fn noise_scale(&self) -> &NoiseScale {
        &self.scale
    }

    /// A new measured noise: the scale starts again from it.
    pub fn reset_noise_scale(&mut self) {
        self.scale.reset();
    }

    /// Past the convergence after the last initialisation
    /// (`health.nis_warmup_time`): innovations judge the noise.
    pub fn settled(&self, now: f64) -> bool {
        self.ekf.is_initialised() && now - self.initialised_at >= self.warmup_time
    }

    /// The sample period [s]: measured, or the nominal one before any interval.
    pub fn sample_period(&self) -> f64 {
        self.period.unwrap_or(1.0 / self.cfg.nominal_rate)
    }

    /// The nominal sample period [s] measured so far, if any interval was seen.
    pub fn period(&self) -> Option<f64> {
        self.period
    }

    /// Forget the contact (a gap longer than `estimator.max_dt`): the next
    /// in-contact samples initialise the filter again.
    pub fn reset(&mut self) {
        self.ekf.reset();
        self.init.reset();
        self.skipping_since = None;
        self.skips_in_a_row = 0;
        self.reinitialised = false;
        self.stuck = None;
    }

    /// A sample not estimated from (a calibration runs): its interval still
    /// counts towards the sample period the calibration's times use.
    pub fn wait(&mut self, dt: Option<f64>) {
        if let Some(dt) = dt {
            self.learn_period(dt);
        }
    }

    fn learn_period(&mut self, dt: f64) {
        self.period = Some(match self.period {
            None => dt,
            Some(p) => p + PERIOD_WEIGHT * (dt.clamp(0.5 * p, 2.0 * p) - p),
        });
    }

    /// One sample at `now`: the measured grasp twist `u` over `dt` (`None`
    /// after a gap or at the first sample), the planar measurement `m` and
    /// its base noise `q` ([`crate::adapt::base_noise`]), `d` the map of the
    /// sensor's bias into its rows ([`crate::consider`]). Updates skipped for
    /// `health.skip_time` re-initialise the filter from `m`, every time
    /// (docs/design.md §4, "Health").
    pub fn step(
        &mut self,
        now: f64,
        u: &Input,
        m: &Planar,
        dt: Option<f64>,
        (q, d): (&Matrix4<f64>, &Matrix4x6<f64>),
    ) -> (UpdateStatus, UpdateInfo) {
        if let Some(dt) = dt {
            self.learn_period(dt);
            self.ekf.drift(dt);
        }
        self.track_contact(now, m);
        let (mut status, info) = self.estimate(u, m, dt, (&self.scale.apply(q), d));
        match status {
            UpdateStatus::Initialised => self.on_initialised(now, m, false),
            UpdateStatus::Applied => {
                self.skipping_since = None;
                self.skips_in_a_row = 0;
                self.reinitialised = false;
                self.stuck = None;
                if self.settled(now) {
                    let adapt = (self.cfg.noise_adapt_time, self.cfg.noise_scale_max);
                    let h = self.cfg.use_height;
                    self.scale
                        .observe(now, &info.nu, &info.predicted, q, h, adapt);
                }
            }
            UpdateStatus::Skipped(_) | UpdateStatus::Rejected(_) => {
                self.skips_in_a_row += 1;
                let since = *self.skipping_since.get_or_insert(now);
                if now - since >= self.skip_time
                    && self.ekf.initialise(m, &self.scale.apply(q), d).is_ok()
                {
                    if self.reinitialised {
                        self.stuck = Some(self.skips_in_a_row);
                    }
                    self.counters.reinitialisations += 1;
                    status = UpdateStatus::Reinitialised(self.skips_in_a_row);
                    self.on_initialised(now, m, true);
                }
            }
            _ => {}
        }
        let c = &mut self.counters;
        if status.is_skip() {
            c.skipped += 1;
            c.last_skip = Some(status);
        } else if matches!(status, UpdateStatus::Applied) {
            c.updates += 1;
        }
        c.nis = if info.nis.is_finite() { info.nis } else { 0.0 };
        (status, info)
    }

    fn on_initialised(&mut self, now: f64, m: &Planar, for_skipping: bool) {
        if for_skipping {
            self.initialised_from = Some(*m);
        }
        self.initialised_at = now;
        self.skipping_since = None;
        self.skips_in_a_row = 0;
        self.reinitialised = for_skipping;
    }

    /// §4: initialise from the mean of in-contact samples, then predict and update.
    fn estimate(
        &mut self,
        u: &Input,
        m: &Planar,
        dt: Option<f64>,
        (q, d): (&Matrix4<f64>, &Matrix4x6<f64>),
    ) -> (UpdateStatus, UpdateInfo) {
        let e = &self.cfg;
        if !self.ekf.is_initialised() {
            let samples = self.init_samples();
            let status = match self
                .init
                .add(m, (e.contact_force_min, e.init_force), samples)
            {
                InitStatus::NoContact => UpdateStatus::WaitingForContact,
                InitStatus::Averaging { count, of } => UpdateStatus::Initialising { count, of },
                // The mean of `samples` samples: its noise is `q / samples`.
                InitStatus::Ready(mean) => {
                    match self.ekf.initialise(&mean, &(q / samples as f64), d) {
                        Ok(()) => {
                            self.initialised_from = Some(mean);
                            UpdateStatus::Initialised
                        }
                        Err(skip) => UpdateStatus::InitialisationFailed(skip),
                    }
                }
            };
            return (status, UpdateInfo::default());
        }
        let Some(dt) = dt else {
            return (UpdateStatus::AfterGap, UpdateInfo::default());
        };
        // Predict over the whole interval with the measured motion, in steps
        // of about one nominal period; then one sample's update.
        let ratio = dt / self.period.unwrap_or(dt);
        // Below 1.5 it rounds to 1 or less: one step, without libm's `round`
        // (a call on baseline x86-64), at the nominal rate.
        let n = if ratio < 1.5 {
            1
        } else {
            (ratio.round() as usize).clamp(1, MAX_SUBSTEPS)
        };
        let h = dt / n as f64;
        let mut predicted = Ok(());
        for _ in 0..n {
            predicted = self.ekf.predict(u, m.xe, h);
            if predicted.is_err() {
                break;
            }
        }
        match predicted.and_then(|_| self.ekf.update(m, q, d)) {
            Ok(info) => match info.skipped {
                None => (UpdateStatus::Applied, info),
                Some(skip) => (UpdateStatus::Skipped(skip), info),
            },
            Err(err) => (UpdateStatus::Rejected(err), UpdateInfo::default()),
        }
    }

    /// `estimator.init_time` in samples of this stream (at least one).
    pub fn init_samples(&self) -> usize {
        ((self.cfg.init_time / self.sample_period()).round() as usize).max(1)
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
