//! The control laws of docs/design.md §5, value by value on known states:
//! `u = Jt^-1(x) Gamma e` for regulation, the pivoting law, the `dx` guard,
//! the force guard's hysteresis and the saturation boundary. The property
//! tests say the command is finite and bounded; these say it is the right one.

use compliant_pivot_core::controller::{Controller, Targets, saturate};
use compliant_pivot_core::model::State;
use compliant_pivot_core::params::{Config, ControllerConfig};
use nalgebra::Vector3;

const EPS: f64 = 1e-12;

fn cfg() -> ControllerConfig {
    let mut c = Config::default().controller;
    // Large limits: these tests check the laws, not the saturation.
    c.max_twist = Vector3::new(1e3, 1e3, 1e3);
    c
}

fn targets() -> Targets {
    Targets {
        x_d: 0.25,
        theta_d: 0.4,
        f_d: -1.5,
    }
}

/// `Jt^-1 Gamma e` written out (docs/design.md §3, §5).
fn expected_full(x: &State, dx: f64, gains: &Vector3<f64>, t: &Targets) -> Vector3<f64> {
    let (th, fc, ks) = (x[1], x[2], x[3]);
    let tan = th.tan();
    let g = Vector3::new(
        gains[0] * (t.x_d - x[0]),
        gains[1] * (t.theta_d - th),
        gains[2] * (t.f_d - fc),
    );
    Vector3::new(
        g[0] - dx * tan * g[1],
        dx * g[1],
        (1.0 + dx * tan * fc / ks) * g[1] - dx / ks * g[2],
    )
}

fn close(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
    (a - b).norm() < EPS * (1.0 + b.norm())
}

#[test]
fn regulation_is_the_inverse_task_jacobian_times_gamma_e() {
    let c = cfg();
    let x = State::new(0.2, 0.3, -1.25, 0.17);
    let xe = 0.31;
    let cmd = Controller::default().regulate(&c, &x, xe, &targets());
    let want = expected_full(&x, xe - x[0], &c.regulation_gains, &targets());
    assert!(close(&cmd.u, &want), "{} vs {}", cmd.u, want);
    assert_eq!(cmd.error, Vector3::new(0.25 - 0.2, 0.4 - 0.3, -1.5 + 1.25));
    assert!(!cmd.saturated && !cmd.force_guard);
}

#[test]
fn the_dx_guard_uses_dx_min_with_the_sign_of_dx() {
    let c = cfg();
    let x = State::new(0.2, 0.3, -1.25, 0.17);
    for (xe, dx) in [
        (0.202, c.dx_min),
        (0.198, -c.dx_min),
        (0.2, c.dx_min),
        (0.25, 0.05),
    ] {
        let cmd = Controller::default().regulate(&c, &x, xe, &targets());
        let want = expected_full(&x, dx, &c.regulation_gains, &targets());
        assert!(close(&cmd.u, &want), "xe {xe}: {} vs {}", cmd.u, want);
    }
}

#[test]
fn pivoting_holds_the_hand_and_follows_its_law() {
    let c = cfg();
    // The force inside the guard's band: the pivoting law.
    let x = State::new(0.2, 0.3, -1.25, 0.17);
    let xe = 0.31;
    let dx = xe - x[0];
    let cmd = Controller::default().pivot(&c, &x, xe, &targets());
    let g = c.pivot_gains;
    let t = targets();
    let ye_dot = dx * g[1] * (t.theta_d - x[1]);
    let want = Vector3::new(g[0] * (t.x_d - x[0]) - x[1].tan() * ye_dot, ye_dot, 0.0);
    assert!(close(&cmd.u, &want), "{} vs {}", cmd.u, want);
    assert!(!cmd.force_guard);
    assert_eq!(cmd.u[2], 0.0, "the end-effector does not rotate");
}

#[test]
fn the_force_guard_switches_to_the_full_controller_with_hysteresis() {
    let c = cfg();
    let [lo, hi] = c.force_guard;
    let margin = 0.1 * (hi - lo);
    let xe = 0.31;
    let state = |f: f64| State::new(0.2, 0.3, f, 0.17);
    let full = |x: &State| {
        let gains = Vector3::new(c.pivot_gains[0], c.pivot_gains[1], c.regulation_gains[2]);
        expected_full(x, xe - x[0], &gains, &targets())
    };
    let mut ctl = Controller::default();
    // At the bounds themselves: still inside.
    assert!(!ctl.pivot(&c, &state(lo), xe, &targets()).force_guard);
    assert!(!ctl.pivot(&c, &state(hi), xe, &targets()).force_guard);
    // Outside below, then above: the full controller with the regulation force gain.
    for f in [lo - 0.01, hi + 0.01] {
        let mut ctl = Controller::default();
        let x = state(f);
        let cmd = ctl.pivot(&c, &x, xe, &targets());
        assert!(cmd.force_guard, "f {f}");
        assert!(close(&cmd.u, &full(&x)), "f {f}: {} vs {}", cmd.u, full(&x));
    }
    // Back inside but within the margin: still guarding; deeper inside: released.
    ctl.pivot(&c, &state(lo - 0.01), xe, &targets());
    assert!(
        ctl.pivot(&c, &state(lo + 0.5 * margin), xe, &targets())
            .force_guard
    );
    assert!(
        ctl.pivot(&c, &state(hi - 0.5 * margin), xe, &targets())
            .force_guard
    );
    assert!(
        !ctl.pivot(&c, &state(lo + 1.5 * margin), xe, &targets())
            .force_guard
    );
    // A reset releases it too.
    ctl.pivot(&c, &state(hi + 0.01), xe, &targets());
    ctl.reset();
    assert!(
        !ctl.pivot(&c, &state(hi - 0.5 * margin), xe, &targets())
            .force_guard
    );
}

#[test]
fn a_command_exactly_at_its_limit_is_not_saturated() {
    let lim = Vector3::new(0.1, 0.1, 0.05);
    let (u, s) = saturate(&Vector3::new(0.1, -0.05, 0.0), &lim);
    assert!(!s);
    assert_eq!(u, Vector3::new(0.1, -0.05, 0.0));
    let (u, s) = saturate(&Vector3::new(0.2, -0.05, 0.0), &lim);
    assert!(s);
    assert!((u - Vector3::new(0.1, -0.025, 0.0)).norm() < EPS);
}

#[test]
fn the_force_guard_releases_near_the_upper_bound_too() {
    let c = cfg();
    let [lo, hi] = c.force_guard;
    let margin = 0.1 * (hi - lo);
    let xe = 0.31;
    let state = |f: f64| State::new(0.2, 0.3, f, 0.17);
    let mut ctl = Controller::default();
    ctl.pivot(&c, &state(hi + 0.01), xe, &targets());
    assert!(
        !ctl.pivot(&c, &state(hi - 1.5 * margin), xe, &targets())
            .force_guard
    );
}

mod approach {
    use compliant_pivot_core::controller::{Approach, ApproachStatus};
    use compliant_pivot_core::params::{ApproachConfig, Config};
    use nalgebra::Vector3;

    fn cfg() -> ApproachConfig {
        let mut c = Config::default().approach;
        c.dwell = 0.1;
        c.timeout = 1.0;
        c.speed = 0.01;
        c.force_threshold = 1.0;
        c
    }

    #[test]
    fn it_descends_along_minus_n_until_the_force_has_held_for_the_dwell() {
        let c = cfg();
        let mut a = Approach::default();
        // Free air: moving down at the set speed.
        assert_eq!(
            a.step(&c, 0.0, 0.0),
            ApproachStatus::Moving(Vector3::new(0.0, -0.01, 0.0))
        );
        // A push of 2 N from t = 0.01 (the low-pass needs 10 ms to cross 1 N
        // from 0: it is at 2 N after one full filter step).
        let mut t = 0.0;
        let mut contact_at = None;
        for _ in 0..400 {
            t += 0.001;
            if a.step(&c, t, -2.0) == ApproachStatus::Contact {
                contact_at = Some(t);
                break;
            }
        }
        let at = contact_at.expect("contact");
        // Above the threshold from the first sample whose filtered push exceeds 1 N
        // (within the 10 ms filter), then the dwell.
        assert!(at >= c.dwell && at <= c.dwell + 0.012, "contact at {at}");
    }

    #[test]
    fn a_push_that_drops_restarts_the_dwell() {
        let c = cfg();
        let mut a = Approach::default();
        let mut t = 0.0;
        for _ in 0..80 {
            t += 0.001;
            assert!(matches!(a.step(&c, t, -2.0), ApproachStatus::Moving(_)));
        }
        // The force goes away long enough for the filter to fall under 1 N.
        for _ in 0..30 {
            t += 0.001;
            a.step(&c, t, 0.0);
        }
        let restart = t;
        let mut contact_at = None;
        for _ in 0..400 {
            t += 0.001;
            if a.step(&c, t, -2.0) == ApproachStatus::Contact {
                contact_at = Some(t);
                break;
            }
        }
        let at = contact_at.expect("contact");
        assert!(
            at - restart >= c.dwell,
            "the dwell restarted: {}",
            at - restart
        );
    }

    #[test]
    fn it_times_out_after_the_timeout_and_not_before() {
        let c = cfg();
        let mut a = Approach::default();
        assert!(matches!(a.step(&c, 10.0, 0.0), ApproachStatus::Moving(_)));
        assert!(matches!(
            a.step(&c, 10.0 + c.timeout, 0.0),
            ApproachStatus::Moving(_)
        ));
        assert_eq!(
            a.step(&c, 10.0 + c.timeout + 0.001, 0.0),
            ApproachStatus::TimedOut
        );
    }
}

mod out_of_plane {
    use compliant_pivot_core::controller::{out_of_plane, out_of_plane_reference};
    use compliant_pivot_core::measurement::SurfaceFrame;
    use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

    fn surface() -> SurfaceFrame {
        SurfaceFrame {
            o: Vector3::new(0.1, 0.2, 0.3),
            t: Vector3::x(),
            n: Vector3::z(),
            k: -Vector3::y(),
        }
    }

    #[test]
    fn it_pulls_the_grasp_back_along_k_and_the_hand_back_about_t_and_n() {
        let s = surface();
        let ee0 =
            Isometry3::from_parts(Translation3::new(0.3, 0.2, 0.4), UnitQuaternion::identity());
        let g0 = ee0.translation.vector;
        let r = out_of_plane_reference(&ee0, &s, &g0, 0.5);
        assert_eq!(r.0, (g0 - s.o).dot(&s.k));
        // At the reference: nothing to do.
        let (v, w) = out_of_plane((2.0, 3.0), &r, &ee0, &s, &g0, 0.5);
        assert_eq!(v, 0.0);
        assert!(w.norm() < 1e-15);
        // 1 cm along k and 0.1 rad about t: pulled back by the gains.
        let g1 = g0 + 0.01 * s.k;
        let tilt = UnitQuaternion::from_axis_angle(&Unit::new_normalize(s.t), 0.1);
        let ee1 = Isometry3::from_parts(Translation3::from(g1), tilt);
        let (v, w) = out_of_plane((2.0, 3.0), &r, &ee1, &s, &g1, 0.5);
        assert!((v - (-2.0 * 0.01)).abs() < 1e-12, "{v}");
        assert!((w - (-3.0 * 0.1) * s.t).norm() < 1e-12, "{w}");
        // A turn about k (the in-plane rotation) is not an error.
        let spin = UnitQuaternion::from_axis_angle(&Unit::new_normalize(s.k), 0.2);
        let ee2 = Isometry3::from_parts(Translation3::from(g0), spin);
        let (_, w) = out_of_plane((2.0, 3.0), &r, &ee2, &s, &g0, 0.7);
        assert!(w.norm() < 1e-12, "{w}");
    }

    #[test]
    fn the_orientation_error_is_taken_from_a_turned_reference() {
        // A reference orientation that is not the surface's: turned about n
        // and about t. The in-plane rotation since (0.2 rad about k) is added
        // to the reference before the error is taken.
        let s = surface();
        let about =
            |v: Vector3<f64>, a: f64| UnitQuaternion::from_axis_angle(&Unit::new_normalize(v), a);
        let r_ref = about(s.n, 0.3) * about(s.t, 0.2);
        let g = Vector3::new(0.3, 0.25, 0.4);
        let ee0 = Isometry3::from_parts(Translation3::from(g), r_ref);
        let r = out_of_plane_reference(&ee0, &s, &g, 0.5);
        assert_eq!(r.1, r_ref);
        let (_, w) = out_of_plane((2.0, 3.0), &r, &ee0, &s, &g, 0.5);
        assert!(w.norm() < 1e-15, "{w}");
        // Turned by 0.2 about k (as theta_e says) and 0.1 about t: the error is 0.1 about t.
        let target = about(s.k, 0.2) * r_ref;
        let ee1 = Isometry3::from_parts(Translation3::from(g), about(s.t, 0.1) * target);
        let (_, w) = out_of_plane((2.0, 3.0), &r, &ee1, &s, &g, 0.7);
        assert!((w - (-3.0 * 0.1) * s.t).norm() < 1e-12, "{w}");
        // Turned about k more than theta_e says as well: that part is not
        // corrected here, the command stays perpendicular to k.
        let ee2 = Isometry3::from_parts(
            Translation3::from(g),
            about(s.k, 0.05) * about(s.t, 0.1) * target,
        );
        let (_, w) = out_of_plane((2.0, 3.0), &r, &ee2, &s, &g, 0.7);
        assert!(w.dot(&s.k).abs() < 1e-15, "{w}");
        assert!((w - (-3.0 * 0.1) * s.t).norm() < 0.02, "{w}");
    }

    #[test]
    fn the_k_error_is_measured_from_the_reference_not_from_the_surface() {
        // The grasp 5 cm off the surface's plane along -k at the goal's start.
        let s = surface();
        let ee0 = Isometry3::from_parts(
            Translation3::new(0.3, 0.25, 0.4),
            UnitQuaternion::identity(),
        );
        let g0 = ee0.translation.vector;
        let r = out_of_plane_reference(&ee0, &s, &g0, 0.5);
        assert!((r.0 - (-0.05)).abs() < 1e-15, "{}", r.0);
        // Held there: nothing to do.
        let (v, _) = out_of_plane((2.0, 3.0), &r, &ee0, &s, &g0, 0.5);
        assert_eq!(v, 0.0);
        // 1 cm further along k: v_k = -2 * 0.01.
        let g1 = g0 + 0.01 * s.k;
        let ee1 = Isometry3::from_parts(Translation3::from(g1), UnitQuaternion::identity());
        let (v, _) = out_of_plane((2.0, 3.0), &r, &ee1, &s, &g1, 0.5);
        assert!((v - (-0.02)).abs() < 1e-12, "{v}");
    }
}
