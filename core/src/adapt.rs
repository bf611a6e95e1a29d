//! The measurement noise of one sample (docs/design.md §4, "Noise" and
//! "Adaptation"): its base, from the sensor's covariance mapped to the
//! measurement or from the parameters, and the online scale that follows
//! the innovations.
//!
//! Rows of the measurement: `[y1, theta_e, f_ey, y_e]` (`y1` is `tau_e` or
//! `tau_e / f_ey`). The wrench rows (0, 2) come from the sensor; the
//! geometric rows (1, 3) from the poses (the tag). Each group has its own
//! scale, found by covariance matching (R. K. Mehra, "Approaches to adaptive
//! filtering", IEEE TAC 17(5), 1972; K. A. Myers and B. D. Tapley, IEEE TAC
//! 21(4), 1976): over a running window, `E[nu nu^T] = C P- C^T + lambda Q`,
//! so `lambda = tr(Q^-1 (mean(nu nu^T) - C P- C^T)) / dim`, kept in
//! `[1, estimator.noise_scale_max]`: never below the base (what the tare
//! measured), never above the ceiling.

use crate::measurement::wrench_covariance;
use crate::model::MeasurementForm;
use crate::noise;
use crate::params::{Config, WrenchNoise};
use nalgebra::{Matrix2, Matrix2x6, Matrix4, Matrix4x6, Vector4};

/// Rows of the wrench group and of the geometric group.
const WRENCH: [usize; 2] = [0, 2];
const GEOMETRY: [usize; 2] = [1, 3];

/// The base noise of one sample, before adaptation. `j` maps the sensor
/// wrench to `[tau_e, f_ey]` at this sample
/// ([`crate::measurement::ToolGeometry::wrench_rows`]); `y1` and `fey` are
/// the sample's, for the ratio form's linearisation; `period` the
/// stream's sample period [s].
pub fn base_noise(
    cfg: &Config,
    j: &Matrix2x6<f64>,
    y1: f64,
    fey: f64,
    period: f64,
) -> Matrix4<f64> {
    let e = &cfg.estimator;
    // Per sample at the nominal rate, scaled to this stream's (§4): a slower
    // stream's samples each carry more of the tag's information.
    let per_nominal = 1.0 / (period * e.nominal_rate);
    let wrench = match e.wrench_noise {
        WrenchNoise::Sensor => {
            let s = &cfg.sensor;
            let sigma = noise::long_run(&s.noise_covariance, &s.noise_correlation_time, period);
            let c = wrench_covariance(j, &sigma);
            match e.measurement_form {
                MeasurementForm::Torque => c,
                MeasurementForm::Ratio => {
                    let t = ratio_map(y1, fey);
                    t * c * t.transpose()
                }
            }
        }
        WrenchNoise::Parameters => {
            let q1 = match e.measurement_form {
                MeasurementForm::Torque => e.torque_variance,
                MeasurementForm::Ratio => e.measurement_variance[0],
            };
            Matrix2::new(q1, 0.0, 0.0, e.measurement_variance[2]) * per_nominal
        }
    };
    let mut q = Matrix4::zeros();
    for (a, &i) in WRENCH.iter().enumerate() {
        for (b, &k) in WRENCH.iter().enumerate() {
            q[(i, k)] = wrench[(a, b)];
        }
    }
    q[(1, 1)] = e.measurement_variance[1] * per_nominal;
    q[(3, 3)] = e.height_variance * per_nominal;
    q
}

/// The ratio's rows `(y1 = tau_e / f_ey, f_ey)` from `(tau_e, f_ey)`,
/// linearised: `d(tau/f) = (d tau - (tau/f) d f) / f`.
fn ratio_map(y1: f64, fey: f64) -> Matrix2<f64> {
    Matrix2::new(1.0 / fey, -y1 / fey, 0.0, 1.0)
}

/// The map of a bias of the sensor's wrench into the rows `[y1, theta_e,
/// f_ey, y_e]` at this sample ([`crate::consider`]): `j`'s rows in the
/// measurement's form (the ratio's linearised as its noise is). Zero with
/// `wrench_noise: parameters`, which knows no sensor.
pub fn bias_rows(cfg: &Config, j: &Matrix2x6<f64>, y1: f64, fey: f64) -> Matrix4x6<f64> {
    let mut d = Matrix4x6::zeros();
    if cfg.estimator.wrench_noise == WrenchNoise::Parameters {
        return d;
    }
    let rows = match cfg.estimator.measurement_form {
        MeasurementForm::Torque => *j,
        MeasurementForm::Ratio => ratio_map(y1, fey) * j,
    };
    for (a, &i) in WRENCH.iter().enumerate() {
        d.set_row(i, &rows.row(a));
    }
    d
}

/// The adaptive scale of each group. See the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseScale {
    /// `[wrench, geometry]`.
    scale: [f64; 2],
    /// Running means of `nu nu^T - C P- C^T` over each group's rows.
    excess: [Matrix2<f64>; 2],
    last: Option<f64>,
}

impl Default for NoiseScale {
    fn default() -> Self {
        NoiseScale {
            scale: [1.0; 2],
            excess: [Matrix2::zeros(); 2],
            last: None,
        }
    }
}

fn block(m: &Matrix4<f64>, rows: &[usize; 2]) -> Matrix2<f64> {
    Matrix2::from_fn(|a, b| m[(rows[a], rows[b])])
}

impl NoiseScale {
    /// `[wrench, geometry]` scales.
    pub fn scale(&self) -> [f64; 2] {
        self.scale
    }

    /// Either group at the ceiling `max`.
    pub fn saturated(&self, max: f64) -> bool {
        self.scale.iter().any(|s| *s >= max)
    }

    /// `base` with each group scaled.
    pub fn apply(&self, base: &Matrix4<f64>) -> Matrix4<f64> {
        let mut q = *base;
        for (g, rows) in [WRENCH, GEOMETRY].iter().enumerate() {
            let f = self.scale[g].sqrt();
            for &i in rows {
                q.row_mut(i).scale_mut(f);
                q.column_mut(i).scale_mut(f);
            }
        }
        q
    }

    /// Back to the base (a new tare: a new measured noise).
    pub fn reset(&mut self) {
        *self = NoiseScale::default();
    }

    /// One applied update at `now`: the innovation `nu`, `C P- C^T` and the
    /// base noise; `rows` 4 with the height measurement, else 3; `tau` the
    /// window's time constant, `max` the ceiling.
    pub fn observe(
        &mut self,
        now: f64,
        nu: &Vector4<f64>,
        predicted: &Matrix4<f64>,
        base: &Matrix4<f64>,
        with_height: bool,
        (tau, max): (f64, f64),
    ) {
        let a = match self.last {
            Some(t) if now > t => ((now - t) / tau).min(1.0),
            Some(_) => 0.0,
            None => {
                for (g, rows) in [WRENCH, GEOMETRY].iter().enumerate() {
                    // The scale is 1 here: a first update, after default() or reset().
                    self.excess[g] = block(base, rows);
                }
                0.0
            }
        };
        self.last = Some(now);
        let outer = nu * nu.transpose() - predicted;
        for (g, rows) in [WRENCH, GEOMETRY].iter().enumerate() {
            let e = &mut self.excess[g];
            *e += a * (block(&outer, rows) - *e);
            let q = block(base, rows);
            let (dim, ratio) = if g == 1 && !with_height {
                (1.0, e[(0, 0)] / q[(0, 0)])
            } else {
                let ratio = q.cholesky().map_or(1.0, |c| c.solve(e).trace());
                (2.0, ratio)
            };
            let lambda = ratio / dim;
            self.scale[g] = if lambda.is_finite() {
                lambda.clamp(1.0, max)
            } else {
                self.scale[g]
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measurement::{SurfaceFrame, ToolGeometry};
    use crate::params::ParamValue;
    use nalgebra::{Isometry3, Vector3};

    fn geometry(cfg: &Config) -> (Matrix2x6<f64>, SurfaceFrame) {
        let g = ToolGeometry::from_config(cfg);
        let s = SurfaceFrame::from_pose(&Isometry3::identity(), g.tangent_axis, g.normal_axis);
        // The tool at 0.75 rad, its -x axis along r, the grasp 0.1 m up.
        let rot = nalgebra::UnitQuaternion::from_axis_angle(
            &-Vector3::y_axis(),
            0.75 + std::f64::consts::PI,
        );
        let ee = Isometry3::from_parts(Vector3::new(0.25, 0.0, 0.1).into(), rot);
        (g.wrench_rows(&ee, &s, &ee.translation.vector), s)
    }

    #[test]
    fn white_noise_at_the_sensor_reaches_the_grasp_torque_through_the_lever() {
        let cfg = Config::default();
        let (j, _) = geometry(&cfg);
        let q = base_noise(&cfg, &j, 0.1, -1.2, 1e-3);
        // sigma_tau^2 + (l sigma_f)^2 with l = 0.18 m: the torque about k
        // sees the force across the tool axis through the whole lever.
        let expect = 0.007_f64.powi(2) + (0.18_f64 * 0.13).powi(2);
        assert!(
            (q[(0, 0)] / expect - 1.0).abs() < 1e-9,
            "{} vs {expect}",
            q[(0, 0)]
        );
        assert!((q[(2, 2)] - 0.0169).abs() < 1e-12);
        // The cross term: both rows see the force along n.
        let rho = q[(0, 2)] / (q[(0, 0)] * q[(2, 2)]).sqrt();
        assert!(rho.abs() > 0.3, "{rho}");
        assert_eq!(q[(0, 2)], q[(2, 0)]);
        // The tag's rows at 1 kHz are the parameters'.
        assert_eq!(q[(1, 1)], 2e-4);
        assert_eq!(q[(3, 3)], 5e-5);
    }

    #[test]
    fn a_slower_stream_gets_the_tags_noise_per_sample_scaled() {
        let cfg = Config::default();
        let (j, _) = geometry(&cfg);
        let q = base_noise(&cfg, &j, 0.1, -1.2, 1e-2);
        assert!((q[(1, 1)] - 2e-5).abs() < 1e-18);
        assert!((q[(3, 3)] - 5e-6).abs() < 1e-18);
        // The sensor's per-sample noise is what it is at any rate.
        assert!((q[(2, 2)] - 0.0169).abs() < 1e-12);
    }

    #[test]
    fn coloured_channels_count_fewer_samples() {
        let mut cfg = Config::default();
        cfg.set(
            "sensor.noise_correlation_time",
            &ParamValue::DoubleArray(vec![4e-3; 6]),
        )
        .unwrap();
        let (j, _) = geometry(&cfg);
        let white = base_noise(&Config::default(), &j, 0.1, -1.2, 1e-3);
        let q = base_noise(&cfg, &j, 0.1, -1.2, 1e-3);
        assert!((q[(0, 0)] / white[(0, 0)] - 4.0).abs() < 1e-9);
        assert!((q[(0, 2)] / white[(0, 2)] - 4.0).abs() < 1e-9);
    }

    #[test]
    fn the_parameters_form_is_the_papers_diagonal() {
        let mut cfg = Config::default();
        for (k, v) in [
            (
                "estimator.wrench_noise",
                ParamValue::String("parameters".into()),
            ),
            (
                "estimator.measurement_form",
                ParamValue::String("ratio".into()),
            ),
        ] {
            cfg.set(k, &v).unwrap();
        }
        let (j, _) = geometry(&cfg);
        let q = base_noise(&cfg, &j, 0.1, -1.2, 1e-3);
        assert_eq!(q.diagonal(), Vector4::new(1.5e-4, 2e-4, 0.0169, 5e-5));
        assert_eq!(q[(0, 2)], 0.0);
    }

    #[test]
    fn the_ratio_form_is_the_torque_rows_linearised() {
        let mut cfg = Config::default();
        cfg.set(
            "estimator.measurement_form",
            &ParamValue::String("ratio".into()),
        )
        .unwrap();
        let (j, _) = geometry(&cfg);
        let (tau, fey) = (-0.1, -1.2);
        let q = base_noise(&cfg, &j, tau / fey, fey, 1e-3);
        let c = wrench_covariance(&j, &cfg.sensor.noise_covariance);
        let y1 = tau / fey;
        let var = (c[(0, 0)] - 2.0 * y1 * c[(0, 1)] + y1 * y1 * c[(1, 1)]) / (fey * fey);
        assert!((q[(0, 0)] / var - 1.0).abs() < 1e-12);
    }

    fn rng(seed: &mut u64) -> f64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        let u1 = ((*seed >> 11) as f64 / (1u64 << 53) as f64).max(1e-300);
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        let u2 = (*seed >> 11) as f64 / (1u64 << 53) as f64;
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Innovations `factor` times the base's variance on the wrench rows.
    fn run(factor: f64, max: f64) -> NoiseScale {
        let base = Matrix4::from_diagonal(&Vector4::new(1e-4, 2e-4, 1e-2, 5e-5));
        let mut s = NoiseScale::default();
        let mut seed = 99u64;
        for i in 0..20_000 {
            let nu = Vector4::from_fn(|r, _| {
                let f = if r == 0 || r == 2 { factor } else { 1.0 };
                (f * base[(r, r)]).sqrt() * rng(&mut seed)
            });
            s.observe(
                i as f64 * 1e-3,
                &nu,
                &Matrix4::zeros(),
                &base,
                true,
                (2.0, max),
            );
        }
        s
    }

    #[test]
    fn the_scale_follows_innovations_larger_than_the_base() {
        let s = run(6.0, 20.0);
        // A 2 s window at 1 kHz: the scale's relative noise about 1/sqrt(2000).
        assert!((s.scale()[0] / 6.0 - 1.0).abs() < 0.15, "{:?}", s.scale());
        assert!((s.scale()[1] - 1.0).abs() < 0.15, "{:?}", s.scale());
        assert!(!s.saturated(20.0));
        let q = s.apply(&Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, 1.0, 1.0)));
        assert!((q[(0, 0)] - s.scale()[0]).abs() < 1e-12);
        assert!((q[(1, 1)] - s.scale()[1]).abs() < 1e-12);
    }

    #[test]
    fn the_scale_stays_between_the_base_and_the_ceiling() {
        assert_eq!(run(0.2, 20.0).scale()[0], 1.0);
        let s = run(50.0, 20.0);
        assert_eq!(s.scale()[0], 20.0);
        assert!(s.saturated(20.0));
        let mut s = s;
        s.reset();
        assert_eq!(s.scale(), [1.0, 1.0]);
    }

    #[test]
    fn the_parameters_form_scales_with_the_stream_in_either_form() {
        let mut cfg = Config::default();
        cfg.set(
            "estimator.wrench_noise",
            &ParamValue::String("parameters".into()),
        )
        .unwrap();
        let (j, _) = geometry(&cfg);
        // Torque form at 100 Hz: a tenth of the variance per sample.
        let q = base_noise(&cfg, &j, 0.1, -1.2, 1e-2);
        let expect = Vector4::new(4.9e-6, 2e-5, 0.00169, 5e-6);
        assert!((q.diagonal() - expect).amax() < 1e-15, "{}", q.diagonal());
        assert_eq!(q[(0, 2)], 0.0);
        cfg.set(
            "estimator.measurement_form",
            &ParamValue::String("ratio".into()),
        )
        .unwrap();
        let q = base_noise(&cfg, &j, 0.1, -1.2, 1e-2);
        assert!((q[(0, 0)] - 1.5e-5).abs() < 1e-18, "{}", q[(0, 0)]);
    }

    #[test]
    fn the_ratio_forms_cross_term_is_linearised_too() {
        let mut cfg = Config::default();
        cfg.set(
            "estimator.measurement_form",
            &ParamValue::String("ratio".into()),
        )
        .unwrap();
        let (j, _) = geometry(&cfg);
        let (y1, fey) = (0.25, -2.0);
        let q = base_noise(&cfg, &j, y1, fey, 1e-3);
        let c = wrench_covariance(&j, &cfg.sensor.noise_covariance);
        // d(tau/f) = (d tau - y1 d f) / f against d f.
        let cross = (c[(0, 1)] - y1 * c[(1, 1)]) / fey;
        assert!(
            (q[(0, 2)] / cross - 1.0).abs() < 1e-12,
            "{} vs {cross}",
            q[(0, 2)]
        );
        assert_eq!(q[(2, 0)], q[(0, 2)]);
        assert!((q[(2, 2)] - c[(1, 1)]).abs() < 1e-15);
        let var = (c[(0, 0)] - 2.0 * y1 * c[(0, 1)] + y1 * y1 * c[(1, 1)]) / (fey * fey);
        assert!((q[(0, 0)] / var - 1.0).abs() < 1e-12);
    }

    /// Two updates 1/8 s apart, a window of 1/2 s: the first only starts the
    /// running means at the base, the second moves them a quarter of the way.
    fn two_steps(with_height: bool) -> NoiseScale {
        let base = Matrix4::from_diagonal(&Vector4::new(1.0, 2.0, 4.0, 8.0));
        let predicted = Matrix4::from_diagonal(&Vector4::new(1.0, 2.0, 0.0, 0.0));
        let nu = Vector4::new(3.0, 4.0, 4.0, 0.0);
        let mut s = NoiseScale::default();
        s.observe(1.0, &nu, &predicted, &base, with_height, (0.5, 100.0));
        assert_eq!(s.scale(), [1.0, 1.0], "the first update is the base");
        s.observe(1.125, &nu, &predicted, &base, with_height, (0.5, 100.0));
        s
    }

    #[test]
    fn the_scale_is_the_matched_covariance_over_a_running_window() {
        // nu nu^T - C P- C^T on the diagonal: (8, 14, 16, 0); the means
        // base + (outer - base) / 4: (2.75, 5, 7, 6). Wrench rows 0 and 2:
        // (2.75 / 1 + 7 / 4) / 2; geometric rows 1 and 3: (5 / 2 + 6 / 8) / 2.
        let close = |s: NoiseScale, expect: [f64; 2]| {
            let got = s.scale();
            assert!(
                (got[0] - expect[0]).abs() < 1e-12 && (got[1] - expect[1]).abs() < 1e-12,
                "{got:?} vs {expect:?}"
            );
        };
        close(two_steps(true), [2.25, 1.625]);
        // Without the height, the geometric group is the angle alone: 5 / 2.
        close(two_steps(false), [2.25, 2.5]);
    }

    #[test]
    fn a_sample_at_or_before_the_last_moves_nothing_and_a_long_gap_restarts() {
        let base = Matrix4::from_diagonal(&Vector4::new(1.0, 2.0, 4.0, 8.0));
        let nu = Vector4::new(3.0, 4.0, 4.0, 0.0);
        let mut s = two_steps(true);
        let before = s;
        s.observe(
            1.125,
            &(nu * 10.0),
            &Matrix4::zeros(),
            &base,
            true,
            (0.5, 100.0),
        );
        s.observe(
            1.0,
            &(nu * 10.0),
            &Matrix4::zeros(),
            &base,
            true,
            (0.5, 100.0),
        );
        assert_eq!(s.scale(), before.scale());
        // A gap longer than the window: the means are this sample alone.
        // (9 / 1 + 16 / 4) / 2 and (16 / 2 + 0 / 8) / 2.
        s.observe(5.0, &nu, &Matrix4::zeros(), &base, true, (0.5, 100.0));
        let got = s.scale();
        assert!(
            (got[0] - 6.5).abs() < 1e-12 && (got[1] - 4.0).abs() < 1e-12,
            "{got:?}"
        );
        // The scales of a group apply to its rows and columns.
        let q = s.apply(&Matrix4::from_element(1.0));
        assert!((q[(0, 2)] - 6.5).abs() < 1e-12);
        assert!((q[(1, 3)] - 4.0).abs() < 1e-12);
        assert!((q[(0, 1)] - 26.0f64.sqrt()).abs() < 1e-12);
        // Even without a window (each sample alone), a repeated stamp is
        // not a new sample (0 / 0 must not weigh it by 1).
        let mut s = NoiseScale::default();
        s.observe(1.0, &nu, &Matrix4::zeros(), &base, true, (0.0, 100.0));
        s.observe(2.0, &nu, &Matrix4::zeros(), &base, true, (0.0, 100.0));
        let before = s.scale();
        s.observe(
            2.0,
            &(nu * 2.0),
            &Matrix4::zeros(),
            &base,
            true,
            (0.0, 100.0),
        );
        assert_eq!(s.scale(), before);
    }
}
