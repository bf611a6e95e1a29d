//! Tests of the excitation: its schedule of levels and the turn, the floor,
//! the pressing and the plateaus it holds.

use super::super::{Calibration, CalibrationInput, FreeSpace, MIN_LEVELS};
use crate::calibrate::grasp::Plateau;
use crate::calibrate::gravity::GravityFit;
use crate::calibrate::{CalibrationRequest, CheckFailure, Phase};
use crate::measurement::{SurfaceFrame, ToolGeometry, angle_diff, wrench_covariance};
use crate::noise::MeasuredNoise;
use crate::params::Config;
use crate::types::Wrench;
use nalgebra::{
    Isometry3, Matrix2, Matrix3, Matrix4, Matrix6, Translation3, Unit, UnitQuaternion, Vector3,
};

/// A sample of the default geometry against the surface at the origin
/// (`t = x`, `n = z`): the hand at `ee`, reading `raw`.
fn input(geom: &ToolGeometry, ee: Isometry3<f64>, raw: Wrench, stamp: f64) -> CalibrationInput<'_> {
    let cfg = Config::default();
    CalibrationInput {
        stamp,
        raw,
        ee,
        surface: SurfaceFrame::from_pose(
            &Isometry3::identity(),
            cfg.surface.tangent_axis,
            cfg.surface.normal_axis,
        ),
        geom,
        ks_prior: 0.3,
        period: 0.25,
        floor: -1.0,
        tag_noise: [1e-6, 4e-6],
    }
}

/// The free-space results of a tool of 0.2 kg with a bias, every
/// covariance non-zero.
fn free_space(geom: &ToolGeometry) -> FreeSpace {
    let fit = GravityFit {
        mass: 0.2,
        mass_std: 0.001,
        com: Vector3::new(0.1, 0.0, 0.0),
        com_cov: Matrix3::identity() * 1e-6,
        moment: Vector3::new(0.02, 0.0, 0.0),
        bias_force: Vector3::new(0.1, -0.2, 0.3),
        bias_torque: Vector3::new(0.01, 0.02, -0.01),
        bias_std: [0.01; 6],
        force_fit: 1.0,
        torque_fit: 1.0,
        max_torque_residual: 1e-4,
        spread: 0.3,
        force_cov: Matrix4::from_diagonal(&nalgebra::Vector4::new(1e-4, 2e-4, 3e-4, 4e-4)),
        torque_cov: Matrix6::from_diagonal(&nalgebra::Vector6::new(
            1e-5, 2e-5, 3e-5, 4e-5, 5e-5, 6e-5,
        )),
    };
    let sigma = Matrix6::from_diagonal(&nalgebra::Vector6::new(
        0.01, 0.02, 0.03, 0.001, 0.002, 0.003,
    ));
    FreeSpace {
        fit,
        noise: MeasuredNoise {
            bias: Wrench::default(),
            covariance: sigma,
            correlation_time: [0.001; 6],
            period: 0.001,
            samples: 2000,
            rejected: 0,
            drift: None,
        },
        sigma,
        geom: *geom,
    }
}

/// The hand above the surface, turned about `k` (`y`), the grasp point
/// 0.3 m from the hand along the tool, the sensor mounted turned.
fn hand() -> (ToolGeometry, Isometry3<f64>) {
    let mut geom = ToolGeometry::from_config(&Config::default());
    geom.grasp_offset = Vector3::new(-0.3, 0.0, 0.0);
    // A turned mount: the sensor frame is not the hand's.
    geom.sensor_in_ee.rotation = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
    let ee = Isometry3::from_parts(
        Translation3::new(0.1, 0.2, 0.15),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.4),
    );
    (geom, ee)
}

/// Every hand angle, the second set falls through the same levels with
/// the hand turned by `contact_turn` about `k` the way that lowers the
/// tip (the tool's axis further along `n`: `|sin theta_e|` grows), also
/// past a right angle (`cos theta_e < 0`); without a turn, one set.
#[test]
fn the_turned_set_falls_with_the_tip_lowered_at_every_hand_angle() {
    let geom = ToolGeometry::from_config(&Config::default());
    let req = CalibrationRequest::default();
    let n = req.force_levels.len();
    let cal = Calibration::new(req.clone());
    let i = input(&geom, Isometry3::identity(), Wrench::default(), 0.0);
    let k = Unit::new_normalize(i.surface.k);
    let axis = geom.angle_axis.unit();
    let at_identity = i.surface.angle_of(&axis);
    for want in [0.3, -0.3, 2.5, -2.5] {
        let q0 = UnitQuaternion::from_axis_angle(&k, want - at_identity);
        let start = i.surface.angle_of(&(q0 * axis));
        assert!(angle_diff(start, want).abs() < 1e-9, "{start} for {want}");
        let s = cal.schedule(&i, q0);
        assert_eq!(s.len(), 2 * n, "{want}");
        for (j, l) in s.iter().enumerate() {
            let (force, set) = if j < n {
                (req.force_levels[j], 0)
            } else {
                (req.force_levels[2 * n - 1 - j], 1)
            };
            assert_eq!((l.force, l.set), (force, set), "{want}: level {j}");
        }
        assert!(s[..n].iter().all(|l| l.target == q0), "{want}");
        let target = s[n].target;
        assert!(s[n..].iter().all(|l| l.target == target), "{want}");
        let turn = target * q0.inverse();
        assert!((turn.angle() - req.contact_turn).abs() < 1e-12, "{want}");
        assert!(turn.axis().unwrap().dot(&k).abs() > 1.0 - 1e-12, "{want}");
        let turned = i.surface.angle_of(&(target * axis));
        assert!(
            (angle_diff(turned, start).abs() - req.contact_turn).abs() < 1e-9,
            "{want}: {start} -> {turned}"
        );
        assert!(
            turned.sin().abs() > start.sin().abs(),
            "{want}: the tip raised, {start} -> {turned}"
        );
    }
    let one = Calibration::new(CalibrationRequest {
        contact_turn: 0.0,
        ..req.clone()
    });
    let s = one.schedule(&i, UnitQuaternion::identity());
    assert_eq!(s.len(), n, "no turn: one set");
    assert!(
        s.iter()
            .all(|l| l.set == 0 && l.target == UnitQuaternion::identity())
    );
}

/// At the floor, a level of the rising set goes on to the turned set's
/// first; one of the falling set to the next (a lower push); the last
/// to none.
#[test]
fn at_the_floor_the_next_level_is_the_turned_sets_first_or_a_lower_push() {
    let geom = ToolGeometry::from_config(&Config::default());
    let req = CalibrationRequest::default();
    let n = req.force_levels.len();
    let mut cal = Calibration::new(req);
    let i = input(&geom, Isometry3::identity(), Wrench::default(), 0.0);
    cal.schedule = cal.schedule(&i, UnitQuaternion::identity());
    for index in 0..n {
        assert_eq!(cal.after_floor(index), Some(n), "level {index}");
    }
    for index in n..2 * n - 1 {
        assert_eq!(cal.after_floor(index), Some(index + 1), "level {index}");
    }
    assert_eq!(cal.after_floor(2 * n - 1), None);
}

/// The contact is lost below half the contact force, not at it.
#[test]
fn the_contact_is_lost_below_half_the_contact_force() {
    let (geom, ee) = hand();
    let req = CalibrationRequest::default();
    let half = 0.5 * req.contact_force;
    for (push, lost) in [
        (half - 1e-9, true),
        (half, false),
        (2.0 * half, false),
        (0.0, true),
    ] {
        let mut cal = Calibration::new(req.clone());
        let i = input(&geom, ee, Wrench::default(), 1.0);
        cal.schedule = cal.schedule(&i, ee.rotation);
        cal.push = push;
        let grasp = geom.grasp_point(&ee);
        let step = cal.excite(&i, 1.0, &grasp, 0, 8, true);
        let want = lost.then_some(Err(CheckFailure::ContactLost));
        assert_eq!(step.end, want, "push {push}");
    }
}

/// A level held: still for the settling time (from the sample at its
/// end), then averaged for the dwell time; the plateau is the samples'
/// mean, its covariance one sample's over their number, the tag's
/// variances its densities over the time held; the compensation's
/// covariance the plateaus share at this pose; then the next level.
#[test]
fn a_held_level_is_the_mean_of_its_dwell_after_the_settling() {
    let (geom, ee) = hand();
    let req = CalibrationRequest {
        settle_time: 0.5,
        dwell_time: 1.5,
        ..CalibrationRequest::default()
    };
    let mut cal = Calibration::new(req.clone());
    let raw = Wrench::new(
        Vector3::new(0.3, -0.5, -1.2),
        Vector3::new(0.05, -0.2, 0.03),
    );
    let i0 = input(&geom, ee, raw, 1.0);
    cal.schedule = cal.schedule(&i0, ee.rotation);
    let of = cal.schedule.len();
    let fs = free_space(&geom);
    cal.free = Some(fs);
    cal.push = 1.0;
    cal.phase = Phase::Excite {
        index: 0,
        of,
        holding: true,
    };
    cal.since = 1.0;
    let grasp = geom.grasp_point(&ee);
    // Samples every 0.25 s from 1 s (exact in binary): settled at 1.5,
    // the dwell from then to 3.0, seven samples.
    let mut ended = None;
    for k in 0..=12 {
        let now = 1.0 + 0.25 * k as f64;
        let i = input(&geom, ee, raw, now);
        let step = cal.excite(&i, now, &grasp, 0, of, true);
        assert_eq!(step.end, None, "at {now}");
        assert_eq!(step.twist, Default::default(), "at {now}");
        let settled = cal.sums.first.is_some();
        assert_eq!(settled, now >= 1.5, "at {now}");
        if !cal.plateaus.is_empty() {
            ended = Some(now);
            break;
        }
    }
    assert_eq!(ended, Some(3.0));
    assert_eq!(cal.sums.n, 7.0);
    assert_eq!(
        cal.phase,
        Phase::Excite {
            index: 1,
            of,
            holding: false
        }
    );
    assert_eq!(cal.since, 3.0);
    let p = cal.plateaus[0];
    let w = geom.sign * raw - fs.fit.free_reading(&gravity_in_sensor(&geom, &ee));
    let m = geom.planar_at(&w, &ee, &i0.surface, &grasp);
    for (name, got, want) in [
        ("tau_e", p.tau_e, m.tau_e),
        ("f_ey", p.f_ey, m.fey),
        ("y_e", p.y_e, m.ye),
        ("theta_e", p.theta_e, m.theta_e),
    ] {
        assert!(want.abs() > 1e-3, "{name} {want}: not a test");
        assert!(
            (got - want).abs() < 1e-12 * want.abs().max(1.0),
            "{name}: {got} vs {want}"
        );
    }
    let j = geom.wrench_rows(&ee, &i0.surface, &grasp);
    let one: Matrix2<f64> = wrench_covariance(&j, &fs.sigma);
    assert!(
        ((p.cov - one / 7.0).norm()) < 1e-12 * one.norm(),
        "{} vs {}",
        p.cov,
        one / 7.0
    );
    assert!((p.var_ye - 1e-6 / 1.5).abs() < 1e-18, "{}", p.var_ye);
    assert!(
        (p.var_theta_e - 4e-6 / 1.5).abs() < 1e-18,
        "{}",
        p.var_theta_e
    );
    let g = gravity_in_sensor(&geom, &ee);
    let common = wrench_covariance(&j, &fs.fit.compensation_covariance(&g));
    assert!(common.norm() > 0.0);
    assert!(
        (cal.common - common).norm() < 1e-12 * common.norm(),
        "{}",
        cal.common
    );
}

/// Pressing: along `n` at `press_gain` times the push's error (down
/// when the push is short), at most `press_speed`; a level not reached
/// within `press_timeout` of the pressing's start fails, not before.
#[test]
fn the_pressing_follows_the_push_error_until_its_timeout() {
    let (geom, ee) = hand();
    let req = CalibrationRequest::default();
    let grasp = geom.grasp_point(&ee);
    let press = |push: f64, index: usize, since: f64, now: f64| {
        let mut cal = Calibration::new(req.clone());
        let i = input(&geom, ee, Wrench::default(), now);
        cal.schedule = cal.schedule(&i, ee.rotation);
        cal.anchor = grasp;
        cal.push = push;
        cal.since = since;
        let of = cal.schedule.len();
        let step = cal.excite(&i, now, &grasp, index, of, false);
        (step, i.surface.n)
    };
    // Level 0.4 N 0.2 N and 0.25 N short, 0.6 N over; level 1.3 N 1.1 N
    // short (beyond the speed).
    for (push, index, want) in [
        (0.2, 0, -req.press_gain * 0.2),
        (0.15, 0, -req.press_gain * 0.25),
        (1.0, 0, req.press_speed),
        (0.2, 3, -req.press_speed),
    ] {
        let (step, n) = press(push, index, 0.5, 5.5);
        assert_eq!(step.end, None, "push {push}");
        let v = step.twist.linear.dot(&n);
        assert!((v - want).abs() < 1e-12, "push {push}: {v}, want {want}");
    }
    // 10 s from the start at 0.5 s: still pressing; after it, a failure.
    let (step, _) = press(0.2, 0, 0.5, 10.5);
    assert_eq!(step.end, None, "at the timeout itself");
    assert!(step.twist.linear.norm() > 0.0);
    let (step, _) = press(0.2, 0, 0.5, 10.75);
    assert_eq!(
        step.end,
        Some(Err(CheckFailure::LevelNotReached {
            index: 0,
            push: 0.2
        }))
    );
    assert_eq!(step.twist, Default::default());
}

/// At the floor with no level left: the fits when at least
/// `MIN_LEVELS` are held, else the level not reached.
#[test]
fn at_the_floor_the_last_level_goes_to_the_fits_with_enough_held() {
    let (geom, ee) = hand();
    let req = CalibrationRequest::default();
    for held in [MIN_LEVELS - 1, MIN_LEVELS, MIN_LEVELS + 1] {
        let mut cal = Calibration::new(req.clone());
        let i = input(&geom, ee, Wrench::default(), 2.0);
        cal.schedule = cal.schedule(&i, ee.rotation);
        let last = cal.schedule.len() - 1;
        cal.push = 0.7;
        cal.plateaus = vec![plateau(); held];
        let step = cal.at_floor(&i, 2.0, last, last + 1);
        let not_reached = Some(Err(CheckFailure::LevelNotReached {
            index: last,
            push: 0.7,
        }));
        assert_eq!(
            step.end == not_reached,
            held < MIN_LEVELS,
            "{held} held: {step:?}"
        );
        assert!(
            step.end.is_some(),
            "{held} held: the fits fail here (no free space)"
        );
    }
}

fn plateau() -> Plateau {
    Plateau {
        tau_e: -0.1,
        f_ey: -1.0,
        y_e: 0.1,
        theta_e: 0.3,
        cov: Matrix2::identity() * 1e-6,
        var_ye: 1e-6,
        var_theta_e: 1e-6,
    }
}

fn gravity_in_sensor(geom: &ToolGeometry, ee: &Isometry3<f64>) -> Vector3<f64> {
    (ee * geom.sensor_in_ee).rotation.inverse() * geom.gravity
}
