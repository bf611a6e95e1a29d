//! Property tests: whatever finite input arrives, the filter keeps a symmetric
//! positive definite covariance, Ks inside its bounds and no NaN; the
//! saturation never exceeds its limits and keeps the command's direction.

mod common;

use compliant_pivot_core::adapt;
use compliant_pivot_core::controller::{self, Controller, Targets};
use compliant_pivot_core::ekf::Ekf;
use compliant_pivot_core::engine::{Engine, Sample};
use compliant_pivot_core::measurement::{Planar, SurfaceFrame, ToolGeometry};
use compliant_pivot_core::model::{Input, MeasurementForm, State};
use compliant_pivot_core::modes::{Goal, GoalKind};
use compliant_pivot_core::params::Config;
use compliant_pivot_core::types::Wrench;
use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn planar() -> impl Strategy<Value = Planar> {
    (
        -1.0..1.0f64,
        -0.5..0.5f64,
        -3.2..3.2f64,
        -50.0..50.0f64,
        -5.0..5.0f64,
    )
        .prop_map(|(xe, ye, theta_e, fey, tau_e)| Planar {
            xe,
            ye,
            theta_e,
            fey,
            fex: 0.0,
            tau_e,
        })
}

fn input() -> impl Strategy<Value = Input> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(a, b, c)| Input::new(a, b, c))
}

/// The base noise of `m` as the engine builds it (the sensor's covariance
/// through the default geometry at the identity pose), times `scale` (the
/// online adaptation's range, 1 to `estimator.noise_scale_max`).
fn noise(cfg: &Config, m: &Planar, dt: f64, scale: f64) -> Matrix4<f64> {
    let g = ToolGeometry::from_config(cfg);
    let ee = Isometry3::identity();
    let s = SurfaceFrame::from_pose(&Isometry3::identity(), g.tangent_axis, g.normal_axis);
    let j = g.wrench_rows(&ee, &s, &g.grasp_point(&ee));
    let y1 = match cfg.estimator.measurement_form {
        MeasurementForm::Ratio => m.tau_e / m.fey,
        MeasurementForm::Torque => m.tau_e,
    };
    adapt::base_noise(cfg, &j, y1, m.fey, dt) * scale
}

fn assert_healthy(ekf: &Ekf, cfg: &Config) -> Result<(), TestCaseError> {
    let p = ekf.covariance();
    let x = ekf.state();
    prop_assert!(x.iter().all(|c| c.is_finite()), "state {x}");
    prop_assert!(p.iter().all(|c| c.is_finite()), "covariance {p}");
    prop_assert!(
        (p - p.transpose()).abs().max() <= 1e-12 * (1.0 + p.abs().max()),
        "asymmetric {p}"
    );
    prop_assert!(p.cholesky().is_some(), "not positive definite {p}");
    prop_assert!(
        x[3] >= cfg.estimator.ks_min && x[3] <= cfg.estimator.ks_max,
        "Ks {}",
        x[3]
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Any finite sequence of measurements and inputs, with and without adaptation,
    /// in both measurement forms, with the height measurement on or off.
    #[test]
    fn ekf_stays_healthy_for_any_finite_input(
        steps in prop::collection::vec((planar(), input(), 1e-4..0.05f64), 1..60),
        adapt in any::<bool>(), torque in any::<bool>(), height in any::<bool>(),
        parameters in any::<bool>(), scale in 1.0..20.0f64,
    ) {
        let mut cfg = Config::default();
        cfg.estimator.adapt_stiffness = adapt;
        cfg.estimator.use_height = height;
        // Both forms (the default is now 'torque': set either explicitly).
        cfg.estimator.measurement_form = if torque {
            MeasurementForm::Torque
        } else {
            MeasurementForm::Ratio
        };
        if parameters {
            cfg.estimator.wrench_noise = compliant_pivot_core::params::WrenchNoise::Parameters;
        }
        let mut ekf = Ekf::new(cfg.estimator.clone());
        for (m, u, dt) in &steps {
            if !ekf.is_initialised() {
                let _ = ekf.initialise(m, &nalgebra::Matrix4::zeros(), &nalgebra::Matrix4x6::zeros());
            }
            let _ = ekf.predict(u, m.xe, *dt);
            assert_healthy(&ekf, &cfg)?;
            let _ = ekf.update(m, &noise(&cfg, m, *dt, scale), &nalgebra::Matrix4x6::zeros());
            assert_healthy(&ekf, &cfg)?;
        }
    }

    #[test]
    fn saturation_respects_limits_and_keeps_direction(
        u in (-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64),
        lim in (1e-3..1.0f64, 1e-3..1.0f64, 1e-3..1.0f64),
    ) {
        let u = Vector3::new(u.0, u.1, u.2);
        let lim = Vector3::new(lim.0, lim.1, lim.2);
        let (s, saturated) = controller::saturate(&u, &lim);
        for i in 0..3 {
            prop_assert!(s[i].abs() <= lim[i] * (1.0 + 1e-12));
        }
        // Same direction: s = c u with 0 < c <= 1.
        let c = s.norm() / u.norm().max(1e-300);
        prop_assert!(c <= 1.0 + 1e-12);
        prop_assert!((s - c * u).norm() <= 1e-9 * (1.0 + u.norm()));
        prop_assert_eq!(saturated, u.iter().zip(lim.iter()).any(|(a, l)| a.abs() > *l));
    }

    /// The controller's output is finite and within limits for any state the filter can hold.
    #[test]
    fn controller_output_is_finite_and_limited(
        x in (-1.0..1.0f64, -1.45..1.45f64, -20.0..20.0f64, 0.01..10.0f64),
        xe in -1.0..1.0f64, pivot in any::<bool>(),
        t in (-1.0..1.0f64, -1.4..1.4f64, -5.0..0.0f64),
    ) {
        let cfg = Config::default().controller;
        let x = State::new(x.0, x.1, x.2, x.3);
        let t = Targets { x_d: t.0, theta_d: t.1, f_d: t.2 };
        let mut c = Controller::default();
        let cmd = if pivot { c.pivot(&cfg, &x, xe, &t) } else { c.regulate(&cfg, &x, xe, &t) };
        for i in 0..3 {
            prop_assert!(cmd.u[i].is_finite());
            prop_assert!(cmd.u[i].abs() <= cfg.max_twist[i] * (1.0 + 1e-12));
        }
        if pivot && !cmd.force_guard {
            prop_assert_eq!(cmd.u[2], 0.0);
        }
    }

    /// The whole engine, fed arbitrary finite samples during a goal, never
    /// outputs a non-finite number.
    #[test]
    fn engine_output_is_always_finite(
        samples in prop::collection::vec(
            (prop::array::uniform3(-30.0..30.0f64), prop::array::uniform3(-3.0..3.0f64),
             prop::array::uniform3(-1.0..1.0f64), prop::array::uniform3(-3.2..3.2f64)), 1..80),
    ) {
        let mut e = Engine::new(Config::default());
        let mut t = 0.0;
        let mut started = false;
        for (f, m, p, r) in samples {
            t += 0.001;
            let s = Sample {
                stamp: t,
                wrench: Wrench { force: f.into(), torque: m.into() },
                ee_pose: Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_euler_angles(r[0], r[1], r[2])),
                surface_pose: Isometry3::identity(),
            };
            let out = e.step(&s);
            if !started {
                started = e.start_goal(Goal { kind: GoalKind::Regulate, approach: true, x_d: 0.2, theta_d: 0.3, f_d: -1.25, duration: 1.0 }).is_ok();
            }
            let r = &out.report;
            let nums = [r.x_c, r.theta_c, r.f_c, r.k_s, r.x_e, r.y_e, r.theta_e, r.f_e, r.tau_e, r.nis];
            prop_assert!(nums.iter().chain(r.covariance.iter()).chain(r.innovation.iter()).chain(r.command.iter()).all(|c| c.is_finite()), "{r:?}");
            prop_assert!(out.twist.linear.iter().chain(out.twist.angular.iter()).all(|c| c.is_finite()));
            prop_assert!(e.poses().object_covariance.iter().all(|c| c.is_finite()));
        }
    }
}
