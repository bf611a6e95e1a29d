//! Measurement forming (docs/design.md §2): frames, sensor mounts, gravity,
//! tare, and the planar-to-3D twist.

mod common;

use common::{Plant, tilted};
use compliant_pivot_core::filter::Tare;
use compliant_pivot_core::measurement::{Planar, SurfaceFrame, ToolGeometry};
use compliant_pivot_core::params::{Axis, Config, TwistFrame, TwistPoint};
use compliant_pivot_core::types::{Twist, Wrench};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

fn form(cfg: &Config, plant: &mut Plant) -> Planar {
    let g = ToolGeometry::from_config(cfg);
    let s = SurfaceFrame::from_pose(
        &plant.surface,
        cfg.surface.tangent_axis,
        cfg.surface.normal_axis,
    );
    let w = plant.wrench();
    g.planar(
        &g.compensate(&w, &Wrench::default(), &plant.ee),
        &plant.ee,
        &s,
    )
}

fn close(a: &Planar, b: &Planar, tol: f64) -> bool {
    [
        a.xe - b.xe,
        a.ye - b.ye,
        a.theta_e - b.theta_e,
        a.fey - b.fey,
        a.tau_e - b.tau_e,
    ]
    .iter()
    .all(|d| d.abs() < tol)
}

#[test]
fn planar_measurements_follow_the_statics() {
    let cfg = Config::default();
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.09, 1.1);
    let tr = plant.truth();
    assert!(tr.in_contact);
    let m = form(&cfg, &mut plant);
    // fey = fcy < 0 pushing down; tau_e = dx fcy; tau_e = Ks (theta_c - theta_e).
    assert!(m.fey < 0.0 && m.tau_e < 0.0);
    assert!((m.fey - tr.f_c).abs() < 1e-12);
    assert!((m.tau_e - (tr.x_e - tr.x_c) * tr.f_c).abs() < 1e-12);
    assert!((m.tau_e - 0.17 * (tr.theta_c - tr.theta_e)).abs() < 1e-12);
    assert!((m.theta_e - 1.1).abs() < 1e-12 && (m.xe - 0.26).abs() < 1e-12);
}

#[test]
fn a_tilted_surface_and_a_rotated_offset_sensor_change_nothing_planar() {
    let cfg = Config::default();
    let mut aligned = Plant::new(Isometry3::identity(), 0.26, 0.09, 1.0);
    let reference = form(&cfg, &mut aligned);
    let surfaces = [
        tilted(Vector3::new(0.6, 0.0, 0.75), Vector3::x(), 0.3),
        tilted(
            Vector3::new(0.5, -0.2, 0.8),
            Vector3::new(1.0, 1.0, 0.2),
            -0.5,
        ),
        tilted(Vector3::new(0.0, 0.0, 0.0), Vector3::z(), 2.0),
    ];
    let mounts = [
        ([-0.18, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([-0.05, 0.03, 0.12], [0.4, -0.3, 1.2]),
        ([0.1, -0.1, 0.0], [3.0, 0.2, -2.0]),
    ];
    for surface in surfaces {
        for (xyz, rpy) in mounts {
            let mut cfg = cfg.clone();
            let mut plant = Plant::new(surface, 0.26, 0.09, 1.0);
            common::mount_sensor(&mut cfg, &mut plant, xyz, rpy);
            let m = form(&cfg, &mut plant);
            assert!(close(&m, &reference, 1e-10), "{m:?} vs {reference:?}");
        }
    }
}

#[test]
fn a_wrong_sensor_mount_is_detected_by_the_same_comparison() {
    // The check above can fail: a mount the configuration does not know shifts tau_e.
    let cfg = Config::default();
    let mut aligned = Plant::new(Isometry3::identity(), 0.26, 0.09, 1.0);
    let reference = form(&cfg, &mut aligned);
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.09, 1.0);
    plant.sensor_in_ee = Isometry3::translation(-0.10, 0.0, 0.05);
    assert!(!close(&form(&cfg, &mut plant), &reference, 1e-6));
}

#[test]
fn other_surface_axes_and_sensor_sign() {
    // A tag whose y axis is the normal and -x the tangent, and a sensor reporting the opposite sign.
    let mut cfg = Config::default();
    cfg.surface.tangent_axis = Axis::parse("-x").unwrap();
    cfg.surface.normal_axis = Axis::parse("y").unwrap();
    cfg.sensor.sign = -1.0;
    // The same physical plane: rotate the tag so that (-x, y) of it are (x, z) of the aligned one.
    let rot =
        nalgebra::Rotation3::from_basis_unchecked(&[-Vector3::x(), Vector3::z(), Vector3::y()]);
    let tag = Isometry3::from_parts(
        Vector3::zeros().into(),
        UnitQuaternion::from_rotation_matrix(&rot),
    );
    let mut aligned = Plant::new(Isometry3::identity(), 0.26, 0.09, 1.0);
    let reference = form(&Config::default(), &mut aligned);
    let g = ToolGeometry::from_config(&cfg);
    let s = SurfaceFrame::from_pose(&tag, cfg.surface.tangent_axis, cfg.surface.normal_axis);
    let mut w = aligned.wrench();
    w.force = -w.force;
    w.torque = -w.torque;
    let m = g.planar(
        &g.compensate(&w, &Wrench::default(), &aligned.ee),
        &aligned.ee,
        &s,
    );
    assert!(close(&m, &reference, 1e-10), "{m:?} vs {reference:?}");
}

#[test]
fn gravity_compensation_and_tare_remove_the_tool_weight_and_bias() {
    let mut cfg = Config::default();
    cfg.sensor.tool_mass = 0.8;
    cfg.sensor.tool_com = Vector3::new(0.05, 0.0, 0.01);
    let g = ToolGeometry::from_config(&cfg);
    let ee = Isometry3::from_parts(
        Vector3::new(0.5, 0.1, 0.9).into(),
        UnitQuaternion::from_euler_angles(0.3, 0.9, -0.4),
    );
    let bias = Wrench {
        force: Vector3::new(0.5, -1.0, 2.0),
        torque: Vector3::new(0.01, 0.02, -0.03),
    };
    // In free air the sensor reads the weight plus its bias.
    let weight = g.gravity_wrench(&ee);
    assert!((weight.force.norm() - 0.8 * 9.81).abs() < 1e-9);
    let raw = Wrench {
        force: weight.force + bias.force,
        torque: weight.torque + bias.torque,
    };
    let mut tare = Tare::start(10);
    let mut got = None;
    for _ in 0..10 {
        // What the engine feeds the tare: raw minus the modelled weight.
        got = tare.add(&Wrench {
            force: raw.force - weight.force,
            torque: raw.torque - weight.torque,
        });
    }
    let b = got.expect("tare done after 10 samples");
    assert!((b.force - bias.force).norm() < 1e-12 && (b.torque - bias.torque).norm() < 1e-12);
    let w = g.compensate(&raw, &b, &ee);
    assert!(w.force.norm() < 1e-9 && w.torque.norm() < 1e-9, "{w:?}");
}

#[test]
fn planar_twist_to_3d_round_trips_in_every_frame_and_point() {
    let mut cfg = Config::default();
    cfg.end_effector.grasp_offset = Vector3::new(0.02, -0.01, 0.05);
    let g = ToolGeometry::from_config(&cfg);
    let surface = tilted(
        Vector3::new(0.6, 0.1, 0.75),
        Vector3::new(0.3, 1.0, 0.1),
        0.4,
    );
    let s = SurfaceFrame::from_pose(&surface, Axis::X, Axis::Z);
    let ee = Isometry3::from_parts(
        Vector3::new(0.5, 0.2, 0.9).into(),
        UnitQuaternion::from_euler_angles(0.2, 1.0, 0.3),
    );
    let planar = Vector3::new(0.03, -0.02, 0.04);
    let oop = (0.005, Vector3::new(0.0, 0.0, 0.0));
    for frame in [TwistFrame::Base, TwistFrame::EndEffector] {
        for point in [TwistPoint::EndEffector, TwistPoint::Grasp] {
            let tw: Twist = g.twist_3d(&planar, oop, &ee, &s, frame, point);
            let back = g.grasp_twist(&tw, &ee, frame, point);
            let got = Vector3::new(
                back.linear.dot(&s.t),
                back.linear.dot(&s.n),
                back.angular.dot(&s.k),
            );
            assert!(
                (got - planar).norm() < 1e-12,
                "{frame:?} {point:?}: {got} vs {planar}"
            );
            assert!((back.linear.dot(&s.k) - 0.005).abs() < 1e-12);
        }
    }
    // The end-effector origin moves differently from the grasp point when the hand turns.
    let at_ee = g.twist_3d(
        &planar,
        oop,
        &ee,
        &s,
        TwistFrame::Base,
        TwistPoint::EndEffector,
    );
    let at_grasp = g.twist_3d(&planar, oop, &ee, &s, TwistFrame::Base, TwistPoint::Grasp);
    assert!((at_ee.linear - at_grasp.linear).norm() > 1e-4);
}
