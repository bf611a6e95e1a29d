//! Measurement forming (docs/design.md §2) on hand-computed cases: the
//! surface frame's low-pass, the tool-gravity compensation, the sign of
//! `fex`, the out-of-plane part of the 3D twist and the angle wrap.

use compliant_pivot_core::measurement::{SurfaceFrame, ToolGeometry, angle_diff};
use compliant_pivot_core::params::{Axis, TwistFrame, TwistPoint};
use compliant_pivot_core::types::Wrench;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::f64::consts::PI;

fn near(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> bool {
    (a - b).norm() <= tol
}

/// The surface frame of the identity pose: `t = x`, `n = z`, `k = -y`.
fn flat() -> SurfaceFrame {
    SurfaceFrame {
        o: Vector3::zeros(),
        t: Vector3::x(),
        n: Vector3::z(),
        k: -Vector3::y(),
    }
}

/// A frame turned about an oblique axis and moved: filtering towards it
/// leaves the blended `n` off perpendicular to the blended `t`.
fn turned() -> SurfaceFrame {
    let r = UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 1.0, 1.0)), 0.6);
    let pose = Isometry3::from_parts(Translation3::new(0.4, -0.8, 1.2), r);
    SurfaceFrame::from_pose(&pose, Axis::X, Axis::Z)
}

#[test]
fn the_surface_low_pass_moves_a_quarter_of_the_way_for_dt_a_quarter_of_tau() {
    let (a, b) = (flat(), turned());
    let f = a.follow(&b, 0.0625, 0.25);
    // o: a quarter of the way.
    assert!(near(&f.o, &Vector3::new(0.1, -0.2, 0.3), 1e-14), "{}", f.o);
    // t: the blended tangent, normalised.
    let tb: Vector3<f64> = 0.75 * Vector3::x() + 0.25 * b.t;
    assert!(near(&f.t, &(tb / tb.norm()), 1e-14), "{}", f.t);
    // n: the blended normal made perpendicular to t (Gram-Schmidt), normalised.
    let nb: Vector3<f64> = 0.75 * Vector3::z() + 0.25 * b.n;
    assert!(
        nb.dot(&f.t).abs() > 1e-3,
        "the case needs the re-orthogonalisation"
    );
    let np = nb - nb.dot(&f.t) * f.t;
    assert!(near(&f.n, &(np / np.norm()), 1e-14), "{}", f.n);
    assert!(f.n.dot(&f.t).abs() < 1e-14 && (f.n.norm() - 1.0).abs() < 1e-14);
    assert!(near(&f.k, &f.t.cross(&f.n), 1e-14));
    // The other way round: a quarter of the way back.
    let g = b.follow(&a, 0.0625, 0.25);
    assert!(near(&g.o, &Vector3::new(0.3, -0.6, 0.9), 1e-14), "{}", g.o);
}

#[test]
fn the_surface_low_pass_reaches_the_raw_frame_after_tau_and_without_filter() {
    let (a, b) = (flat(), turned());
    // tau = 0: the raw frame as it is.
    assert_eq!(a.follow(&b, 0.0625, 0.0), b);
    // dt >= tau: the step is clipped at the whole way.
    for dt in [0.25, 1.0] {
        let f = a.follow(&b, dt, 0.25);
        for (x, y) in [(f.o, b.o), (f.t, b.t), (f.n, b.n), (f.k, b.k)] {
            assert!(near(&x, &y, 1e-14), "dt {dt}: {x} vs {y}");
        }
    }
}

/// A tool with a 0.5 kg weight under g = (0, 0, -8) (so 4 N), its centre of
/// mass 0.25 m along the sensor's z, the sensor turned 90 degrees about x.
fn heavy_tool() -> ToolGeometry {
    ToolGeometry {
        sensor_in_ee: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -0.1),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI / 2.0),
        ),
        grasp_offset: Vector3::zeros(),
        angle_axis: Axis::X,
        tangent_axis: Axis::X,
        normal_axis: Axis::Z,
        sign: -1.0,
        tool_mass: 0.5,
        tool_com: Vector3::new(0.0, 0.0, 0.25),
        gravity: Vector3::new(0.0, 0.0, -8.0),
    }
}

#[test]
fn the_tool_weight_is_removed_in_the_sensor_frame() {
    let g = heavy_tool();
    let ee = Isometry3::identity();
    // The sensor's z is the base's -y, its y the base's z: the weight (0, 0, -4)
    // in the base is (0, -4, 0) in the sensor; its moment at the sensor
    // origin is com x F = (0, 0, 0.25) x (0, -4, 0) = (1, 0, 0).
    let w = g.gravity_wrench(&ee);
    assert!(
        near(&w.force, &Vector3::new(0.0, -4.0, 0.0), 1e-14),
        "{w:?}"
    );
    assert!(
        near(&w.torque, &Vector3::new(1.0, 0.0, 0.0), 1e-14),
        "{w:?}"
    );
    // compensate = sign (raw - bias) - weight.
    let raw = Wrench::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(0.1, 0.2, 0.3));
    let bias = Wrench::new(Vector3::new(0.5, 0.5, 0.5), Vector3::zeros());
    let c = g.compensate(&raw, &bias, &ee);
    assert!(
        near(&c.force, &Vector3::new(-0.5, 2.5, -2.5), 1e-14),
        "{c:?}"
    );
    assert!(
        near(&c.torque, &Vector3::new(-1.1, -0.2, -0.3), 1e-14),
        "{c:?}"
    );
    // The end-effector turned 90 degrees about the base's y: the weight seen
    // from the sensor turns with it, and is the weight again in the base.
    let ee = Isometry3::rotation(Vector3::new(0.0, PI / 2.0, 0.0));
    let w = g.gravity_wrench(&ee);
    let r_s = (ee * g.sensor_in_ee).rotation;
    assert!(near(&(r_s * w.force), &Vector3::new(0.0, 0.0, -4.0), 1e-14));
    // No tool mass: nothing removed.
    let light = ToolGeometry {
        tool_mass: 0.0,
        ..heavy_tool()
    };
    let c = light.compensate(&raw, &bias, &ee);
    assert_eq!(c, -1.0 * (raw - bias));
}

/// Sensor at the end-effector, grasp at its origin, the surface flat.
fn bare_tool() -> ToolGeometry {
    ToolGeometry {
        sensor_in_ee: Isometry3::identity(),
        tool_mass: 0.0,
        sign: 1.0,
        ..heavy_tool()
    }
}

#[test]
fn fex_and_fey_are_minus_the_force_along_t_and_n() {
    let g = bare_tool();
    let ee = Isometry3::translation(0.2, 0.0, 0.1);
    let w = Wrench::new(Vector3::new(2.0, 0.0, 3.0), Vector3::new(0.0, 0.5, 0.0));
    let p = g.planar(&w, &ee, &flat());
    assert_eq!((p.fex, p.fey), (-2.0, -3.0));
    // M_g = M_s (sensor at the grasp point), along k = -y.
    assert_eq!(p.tau_e, -0.5);
    assert_eq!((p.xe, p.ye), (0.2, 0.1));
}

#[test]
fn the_out_of_plane_rotation_is_added_to_the_rotation_about_k() {
    let g = bare_tool();
    let ee = Isometry3::identity();
    let planar = Vector3::new(0.1, 0.2, 0.3);
    let w_out = Vector3::new(0.4, 0.0, 0.0);
    let tw = g.twist_3d(
        &planar,
        (0.05, w_out),
        &ee,
        &flat(),
        TwistFrame::Base,
        TwistPoint::Grasp,
    );
    // v = 0.1 t + 0.2 n + 0.05 k, w = 0.3 k + w_out, k = -y.
    assert!(near(&tw.linear, &Vector3::new(0.1, -0.05, 0.2), 1e-14));
    assert!(near(&tw.angular, &Vector3::new(0.4, -0.3, 0.0), 1e-14));
}

#[test]
fn angle_diff_wraps_into_minus_pi_pi() {
    assert!((angle_diff(0.5, 0.2) - 0.3).abs() < 1e-14);
    assert!((angle_diff(0.2, 0.5) + 0.3).abs() < 1e-14);
    assert!((angle_diff(3.0, -3.0) - (6.0 - 2.0 * PI)).abs() < 1e-14);
    assert!((angle_diff(-3.0, 3.0) - (2.0 * PI - 6.0)).abs() < 1e-14);
    // Inside (-pi, pi]: the difference itself, bit for bit.
    assert_eq!(angle_diff(0.5, 0.2), 0.5 - 0.2);
    assert_eq!(angle_diff(PI, 0.0), PI);
    assert_eq!(angle_diff(0.0, PI), PI, "-pi is wrapped to pi");
    assert_eq!(angle_diff(-PI, 0.0), PI);
    assert_eq!(angle_diff(0.0, 0.0), 0.0);
    // Several turns away, either sign, and the ends of the interval.
    assert!((angle_diff(7.0 * PI + 0.25, 0.0) - (0.25 - PI)).abs() < 1e-12);
    assert!((angle_diff(-7.0 * PI - 0.25, 0.0) - (PI - 0.25)).abs() < 1e-12);
    assert!((angle_diff(3.0 * PI, 0.0) - PI).abs() < 1e-12);
    assert!((angle_diff(-3.0 * PI, 0.0) - PI).abs() < 1e-12);
    assert!((angle_diff(2.0 * PI + 1e-3, 0.0) - 1e-3).abs() < 1e-12);
    for k in -20..=20 {
        let d = angle_diff(k as f64 * 0.7, -(k as f64) * 0.45);
        assert!(d > -PI && d <= PI, "{k}: {d}");
        let turns = (k as f64 * 1.15 - d) / (2.0 * PI);
        assert!((turns - turns.round()).abs() < 1e-12, "{k}: {d}");
    }
    assert!(angle_diff(f64::INFINITY, 0.0).is_nan());
    assert!(angle_diff(f64::NAN, 0.0).is_nan());
}
