//! The engine's small API, call by call: its configuration, the standing
//! fault, cancel and shutdown as events, a non-finite rotation refused like
//! a non-finite position (the tare's calls: tests/tare.rs); and
//! the pipeline's own arithmetic: the measured grasp motion as the
//! prediction's input, the surface frame's low-pass between samples, the
//! acceleration bound after a gap.

mod common;

use common::Plant;
use compliant_pivot_core::adapt;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::estimator::Estimator;
use compliant_pivot_core::measurement::{Planar, SurfaceFrame, ToolGeometry, angle_diff};
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::Config;
use compliant_pivot_core::status::{AbortReason, FaultKind, GoalOutcome};
use compliant_pivot_core::types::Twist;
use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3};

const DT: f64 = 0.001;

fn goal() -> Goal {
    Goal {
        kind: GoalKind::Regulate,
        approach: true,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 5.0,
    }
}

#[test]
fn the_config_is_the_one_given_and_the_fault_is_reported() {
    let mut cfg = Config::default();
    cfg.approach.speed = 0.02;
    let mut e = Engine::new(cfg.clone());
    assert_eq!(e.config(), &cfg);
    assert_eq!(e.standing_fault(), None);
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    let mut s = plant.sample(0.0);
    // A non-finite rotation alone is refused like a non-finite position.
    s.ee_pose.rotation = UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    let out = e.step(&s);
    assert_eq!(out.events.raised, Some(FaultKind::NonFiniteInput));
    assert_eq!(e.standing_fault(), Some(FaultKind::NonFiniteInput));
    assert_eq!(e.mode(), Mode::Fault);
    e.step(&plant.sample(DT));
    assert_eq!(e.standing_fault(), None);
}

#[test]
fn cancel_and_shutdown_end_the_goal_with_their_reason() {
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    let mut e = Engine::new(Config::default());
    e.step(&plant.sample(0.0));
    let t = e.start_goal(goal()).unwrap();
    assert_eq!(
        e.cancel_goal().ended,
        Some((t, GoalOutcome::Aborted(AbortReason::Cancelled)))
    );
    let t = e.start_goal(goal()).unwrap();
    assert_eq!(
        e.shutdown().ended,
        Some((t, GoalOutcome::Aborted(AbortReason::ShuttingDown)))
    );
    assert_eq!(e.mode(), Mode::Idle);
}

/// The planar measurements the engine formed, from its report.
fn formed(e: &Engine) -> Planar {
    let r = e.report();
    Planar {
        xe: r.x_e,
        ye: r.y_e,
        theta_e: r.theta_e,
        fey: r.f_e,
        fex: 0.0,
        tau_e: r.tau_e,
    }
}

#[test]
fn the_prediction_is_driven_by_the_measured_grasp_motion() {
    // The engine's estimate equals an estimator fed, by hand, the planar
    // measurements and the grasp twist from their differences over each
    // interval: `[d xe, d ye, d theta_e] / dt` (docs/design.md §4).
    let cfg = Config::default();
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    let mut e = Engine::new(cfg.clone());
    let mut est = Estimator::new(cfg.estimator.clone());
    let geom = ToolGeometry::from_config(&cfg);
    // Along t, along n and about k (= -y of the flat surface).
    let tw = Twist::new(
        Vector3::new(0.01, 0.0, 0.004),
        Vector3::new(0.0, -0.05, 0.0),
    );
    let mut prev: Option<(f64, Planar)> = None;
    let mut moved = 0.0_f64;
    for i in 0..200 {
        let t = i as f64 * DT;
        let out = e.step(&plant.sample(t));
        let m = formed(&e);
        let (u, dt) = match prev {
            Some((tp, p)) => {
                let dt = t - tp;
                let u = Vector3::new(
                    (m.xe - p.xe) / dt,
                    (m.ye - p.ye) / dt,
                    angle_diff(m.theta_e, p.theta_e) / dt,
                );
                moved = moved.max((u - Vector3::new(0.01, 0.004, 0.05)).norm());
                (u, Some(dt))
            }
            None => (Vector3::zeros(), None),
        };
        // The base noise as the engine builds it: the sensor's covariance
        // through this sample's geometry, at the period known before it.
        let ee = plant.sample(t).ee_pose;
        let surface =
            SurfaceFrame::from_pose(&Isometry3::identity(), geom.tangent_axis, geom.normal_axis);
        let j = geom.wrench_rows(&ee, &surface, &geom.grasp_point(&ee));
        let q = adapt::base_noise(&cfg, &j, m.tau_e, m.fey, est.sample_period());
        est.step(t, &u, &m, dt, (&q, &nalgebra::Matrix4x6::zeros()));
        let r = e.report();
        let x = est.state();
        let got = [r.x_c, r.theta_c, r.f_c, r.k_s];
        for (k, g) in got.iter().enumerate() {
            assert!(
                (g - x[k]).abs() <= 1e-9 * (1.0 + x[k].abs()),
                "sample {i}, state {k}: engine {g} vs {}",
                x[k]
            );
        }
        // The covariance, row-major over [x_c, theta_c, f_c, k_s].
        let p = est.covariance();
        for (k, g) in r.covariance.iter().enumerate() {
            let want = p[(k / 4, k % 4)];
            assert!(
                (g - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "sample {i}, covariance {k}: engine {g} vs {want}"
            );
        }
        // The contact force on the object, in the surface's axes: -f_c along n = z.
        assert_eq!(out.contact_force, Vector3::new(0.0, 0.0, -r.f_c));
        assert_eq!(r.initialised, est.is_initialised());
        prev = Some((t, m));
        plant.apply(&tw, DT);
    }
    assert!(est.is_initialised());
    assert!(moved < 1e-6, "the grasp moved at the twist's rate: {moved}");
}

#[test]
fn the_surface_frame_is_low_passed_between_samples() {
    let mut cfg = Config::default();
    cfg.surface.filter_time = 0.25;
    let mut e = Engine::new(cfg);
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    e.step(&plant.sample(0.0));
    let x0 = e.report().x_e;
    assert!((x0 - 0.26).abs() < 1e-12);
    // The tag moves 4 mm along t; 62.5 ms is a quarter of filter_time: the
    // frame follows a quarter of the way.
    let moved = Isometry3::translation(0.004, 0.0, 0.0);
    let mut s = plant.sample(0.0625);
    s.surface_pose = moved;
    e.step(&s);
    assert!(
        (e.report().x_e - (x0 - 0.001)).abs() < 1e-12,
        "{}",
        e.report().x_e
    );
    // After a gap longer than estimator.max_dt: the raw frame.
    let mut s = plant.sample(1.0);
    s.surface_pose = moved;
    e.step(&s);
    assert!(
        (e.report().x_e - (x0 - 0.004)).abs() < 1e-12,
        "{}",
        e.report().x_e
    );
}

#[test]
fn after_a_gap_the_command_is_ramped_over_one_nominal_period() {
    let cfg = Config::default();
    let mut e = Engine::new(cfg.clone());
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    e.step(&plant.sample(0.0));
    e.start_goal(goal()).unwrap();
    // A gap longer than estimator.max_dt: no interval, the acceleration
    // bound over one nominal period, from rest.
    let out = e.step(&plant.sample(0.5));
    assert_eq!(e.mode(), Mode::Approach);
    let step = cfg.safety.max_linear_acceleration / cfg.estimator.nominal_rate;
    assert!(step < cfg.approach.speed, "the case needs the bound");
    let n = Vector3::z();
    assert!(
        (out.twist.linear - (-step) * n).norm() < 1e-12,
        "{:?}",
        out.twist
    );
    // Only the final limiter bounded it (no controller command while
    // approaching, nothing clamped): reported as saturated all the same.
    assert!(out.report.saturated);
    // The next interval, 1 ms: one more step.
    let out = e.step(&plant.sample(0.501));
    let dv = cfg.safety.max_linear_acceleration * (0.501 - 0.5);
    assert!(
        (out.twist.linear - (-(step + dv)) * n).norm() < 1e-12,
        "{:?}",
        out.twist
    );
}

#[test]
fn the_idle_output_is_the_last_report_at_rest() {
    // Regulating with a command small enough to saturate.
    let mut cfg = Config::default();
    cfg.controller.max_twist = nalgebra::Vector3::new(1e-4, 1e-4, 1e-4);
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    let mut e = Engine::new(cfg);
    let mut t = 0.0;
    for _ in 0..300 {
        e.step(&plant.sample(t));
        t += DT;
    }
    e.start_goal(Goal {
        approach: false,
        ..goal()
    })
    .unwrap();
    for _ in 0..50 {
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        t += DT;
    }
    let last = *e.report();
    assert_eq!(last.mode, Mode::Regulate);
    assert!(last.saturated && last.command != [0.0; 3], "{last:?}");
    // No sample can be formed at t + 0.5: zero twist, the stamp given, no
    // command; the estimate as it was.
    let out = e.idle_output(t + 0.5);
    assert!(out.twist.is_zero());
    let r = out.report;
    assert_eq!(r.stamp, t + 0.5);
    assert_eq!(r.command, [0.0; 3]);
    assert!(!r.saturated);
    assert_eq!(r.mode, Mode::Regulate);
    assert_eq!(
        (r.x_c, r.theta_c, r.f_c),
        (last.x_c, last.theta_c, last.f_c)
    );
    // After a cancel: the mode as it is now.
    e.cancel_goal();
    assert_eq!(e.idle_output(t + 0.6).report.mode, Mode::Idle);
}

#[test]
fn a_backward_stamp_is_reported_with_how_far_back_it_is() {
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    let mut e = Engine::new(Config::default());
    e.step(&plant.sample(1.0));
    let out = e.step(&plant.sample(0.75));
    assert_eq!(
        out.events.raised,
        Some(FaultKind::BadStamp(
            compliant_pivot_core::status::StampProblem::NotAfterPrevious(0.25)
        ))
    );
}

#[test]
fn the_object_pose_is_on_the_surface_frame_and_defaults_to_the_base_axes() {
    // Before any sample: the surface frame t = x, n = z, k = -y at the origin.
    let e = Engine::new(Config::default());
    let p = e.poses().object_pose;
    assert!((p.rotation * Vector3::z() - (-Vector3::y())).norm() < 1e-15);
    assert!((p.rotation * Vector3::x() - Vector3::x()).norm() < 1e-15);
    // In contact on a surface moved along its x: the pose at o + x_c t, its
    // z along k.
    let surface = Isometry3::translation(0.1, 0.0, 0.0);
    let mut plant = Plant::new(surface, 0.26, 0.08, 1.1);
    let mut e = Engine::new(Config::default());
    let mut out = e.step(&plant.sample(0.0));
    for k in 1..300 {
        out = e.step(&plant.sample(k as f64 * DT));
    }
    let r = out.report;
    assert!(r.initialised);
    let want = Vector3::new(0.1 + r.x_c, 0.0, 0.0);
    let p = e.poses().object_pose;
    assert!((p.translation.vector - want).norm() < 1e-12);
    assert!((p.rotation * Vector3::z() - (-Vector3::y())).norm() < 1e-12);
}

#[test]
fn the_first_contact_is_checked_at_the_sample_that_initialises() {
    // A pull instead of a push (fey = +1 N): the filter initialises from it
    // (init_time of one sample) and the same sample gets the geometry's verdict.
    let mut cfg = Config::default();
    cfg.estimator.init_time = DT;
    let sign = cfg.sensor.sign;
    let mut e = Engine::new(cfg);
    let s = compliant_pivot_core::engine::Sample {
        stamp: 0.0,
        wrench: compliant_pivot_core::types::Wrench::new(
            Vector3::new(0.0, 0.0, -1.0 / sign),
            Vector3::zeros(),
        ),
        ee_pose: Isometry3::translation(0.26, 0.0, 0.3),
        surface_pose: Isometry3::identity(),
    };
    e.step(&s);
    assert_eq!(e.report().f_e, 1.0);
    assert!(e.report().initialised);
    assert_eq!(
        e.health().geometry,
        Some(compliant_pivot_core::health::GeometryProblem::ForceSign(
            1.0
        ))
    );
}

#[test]
fn the_nis_check_takes_the_applied_updates() {
    // Sensor noise far beyond what the filter is told, no NIS gate, a short
    // window: once the window holds applied updates, their mean NIS is
    // beyond the bound.
    let mut cfg = Config::default();
    cfg.estimator.init_time = 20.0 * DT;
    cfg.estimator.nis_gate = 0.0;
    // The wrench rows' noise is the sensor's covariance now.
    cfg.sensor.noise_covariance *= 1e-4;
    cfg.estimator.measurement_variance *= 1e-4;
    cfg.estimator.height_variance *= 1e-4;
    // ... and the state as certain (else S is the state's covariance, not R).
    cfg.estimator.process_noise_density *= 1e-4;
    cfg.estimator.stiffness_noise_density *= 1e-4;
    cfg.estimator.initial_covariance *= 1e-4;
    // A window of 20 ms, judged from its first 20 ms on; no warm-up.
    cfg.health.nis_window_time = 20.0 * DT;
    cfg.health.nis_warmup_time = 0.0;
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    plant.force_noise = 0.1;
    plant.torque_noise = 0.005;
    let mut e = Engine::new(cfg);
    for k in 0..80 {
        e.step(&plant.sample(k as f64 * DT));
    }
    let h = e.health();
    assert!(h.updates >= 20, "{h:?}");
    assert!(
        h.problems
            .contains(compliant_pivot_core::health::Flags::NIS),
        "{h:?}"
    );
}

#[test]
fn an_approach_that_feels_contact_waits_for_the_filter_to_initialise() {
    // Already pushing on the surface, but the filter averages 400 samples
    // first: the approach's dwell (0.1 s) ends before that, and the goal
    // waits in place instead of regulating without an estimate.
    let mut cfg = Config::default();
    cfg.estimator.init_time = 400.0 * DT;
    cfg.approach.force_threshold = 0.4;
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    let mut e = Engine::new(cfg.clone());
    e.step(&plant.sample(0.0));
    assert!(-e.report().f_e > 1.5 * cfg.approach.force_threshold);
    let t = e.start_goal(goal()).unwrap();
    let mut k = 1;
    loop {
        let out = e.step(&plant.sample(k as f64 * DT));
        assert_eq!(out.events.ended, None, "sample {k}");
        if e.report().initialised {
            break;
        }
        assert_eq!(e.mode(), Mode::Approach, "sample {k}");
        assert!(out.twist.is_zero() || k < 120, "sample {k}: waits in place");
        k += 1;
        assert!(k < 1000);
    }
    assert!(k > 300, "the dwell ended long before: {k}");
    // The sample that initialises the filter starts the regulation.
    assert_eq!(e.mode(), Mode::Regulate);
    assert_eq!(e.active_goal(), Some(t));
}
