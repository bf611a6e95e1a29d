//! The safety envelope (docs/design.md §5, "Safety"): the one final limiter
//! every published twist passes, and the plausibility checks of the inputs.
//! Pure functions of values and the `safety.*` parameters.

use crate::measurement::Planar;
use crate::modes::Goal;
use crate::params::SafetyConfig;
use crate::status::{Envelope, FaultKind, GoalRefusal, Input};
use crate::types::{Twist, Wrench};
use nalgebra::{Isometry3, Vector3};

/// A goal's targets within the envelope.
pub fn check_goal(g: &Goal, s: &SafetyConfig) -> Result<(), GoalRefusal> {
    if ![g.x_d, g.theta_d, g.f_d, g.duration]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(GoalRefusal::NonFinite);
    }
    if g.duration <= 0.0 {
        return Err(GoalRefusal::DurationNotPositive(g.duration));
    }
    if g.duration > s.max_duration {
        return Err(GoalRefusal::DurationTooLong(g.duration));
    }
    if g.theta_d.abs() >= s.max_angle {
        return Err(GoalRefusal::ThetaOutOfRange(g.theta_d));
    }
    if !(s.x_range[0]..=s.x_range[1]).contains(&g.x_d) {
        return Err(GoalRefusal::XOutOfRange(g.x_d));
    }
    // The force guard of pivoting drives the force towards f_d too: both modes push.
    if g.f_d >= 0.0 || g.f_d < -s.max_force {
        return Err(GoalRefusal::ForceOutOfRange(g.f_d));
    }
    Ok(())
}

/// What the final limiter did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    pub twist: Twist,
    /// Speed or acceleration bound reached: the command was scaled.
    pub limited: bool,
}

/// The final limiter: `tw`, after everything that contributes to it, bounded
/// in linear and angular speed (the whole 6D twist scaled, direction kept),
/// then its change from `prev` bounded by the accelerations over `dt`. A zero
/// command passes at once (stopping is never delayed); a non-finite one is
/// `None` (the caller commands zero and faults).
pub fn limit_twist(tw: &Twist, prev: &Twist, dt: f64, s: &SafetyConfig) -> Option<Limited> {
    if !tw.is_finite() {
        return None;
    }
    if tw.is_zero() {
        return Some(Limited {
            twist: *tw,
            limited: false,
        });
    }
    let ratio =
        (tw.linear.norm() / s.max_linear_speed).max(tw.angular.norm() / s.max_angular_speed);
    let mut out = if ratio > 1.0 {
        (1.0 / ratio) * *tw
    } else {
        *tw
    };
    let mut limited = ratio > 1.0;
    let step = |d: Vector3<f64>, max: f64| -> (Vector3<f64>, bool) {
        let n = d.norm();
        if n > max {
            (d * (max / n), true)
        } else {
            (d, false)
        }
    };
    let (dv, lv) = step(out.linear - prev.linear, s.max_linear_acceleration * dt);
    let (dw, lw) = step(out.angular - prev.angular, s.max_angular_acceleration * dt);
    if lv || lw {
        out = Twist::new(prev.linear + dv, prev.angular + dw);
        limited = true;
    }
    // `prev` was within the speed bounds and the steps shrink towards `tw`,
    // but a `prev` from before a parameter change may not be: bound again.
    // (A `tw` left as it is was within them: its ratio is the first one.)
    if limited {
        let ratio =
            (out.linear.norm() / s.max_linear_speed).max(out.angular.norm() / s.max_angular_speed);
        if ratio > 1.0 {
            out = (1.0 / ratio) * out;
        }
    }
    out.is_finite().then_some(Limited {
        twist: out,
        limited,
    })
}

/// The compensated wrench at the sensor within `safety.max_force` / `max_torque`.
pub fn check_wrench(w: &Wrench, s: &SafetyConfig) -> Result<(), FaultKind> {
    let (force, torque) = (w.force.norm(), w.torque.norm());
    if force > s.max_force || torque > s.max_torque {
        Err(FaultKind::ForceLimit { force, torque })
    } else {
        Ok(())
    }
}

/// [`check_jump`] clears a rotation whose half angle is surely below half
/// the bound: by a margin (a thousandth) far above the angle's rounding.
const CLEARED: f64 = 0.4995;

/// A pose that moved more than `max_distance` [m] or `max_angle` [rad] since `prev`.
pub fn check_jump(
    input: Input,
    prev: &Isometry3<f64>,
    now: &Isometry3<f64>,
    max_distance: f64,
    max_angle: f64,
) -> Result<(), FaultKind> {
    let distance = (now.translation.vector - prev.translation.vector).norm();
    // The angle is twice `atan2(|v|, |w|)` of the rotation between (`v`, `w`
    // its quaternion's vector and scalar), which is at most `|v| / |w|`: that
    // bound clears a small rotation without the `atan2` (two a cycle).
    let delta = prev.rotation.rotation_to(&now.rotation);
    let (v, w) = (delta.imag().norm(), delta.scalar().abs());
    if distance <= max_distance && v <= CLEARED * max_angle * w {
        return Ok(());
    }
    let angle = delta.angle();
    if distance > max_distance || angle > max_angle || !distance.is_finite() {
        Err(FaultKind::PoseJump {
            input,
            distance,
            angle,
        })
    } else {
        Ok(())
    }
}

/// The measured grasp inside the envelope (checked during a goal).
pub fn check_envelope(m: &Planar, s: &SafetyConfig) -> Result<(), FaultKind> {
    let [x_lo, x_hi] = s.x_range;
    let [y_lo, y_hi] = s.height_range;
    if !(x_lo..=x_hi).contains(&m.xe) {
        return Err(FaultKind::Workspace(Envelope::Tangent(m.xe)));
    }
    if !(y_lo..=y_hi).contains(&m.ye) {
        return Err(FaultKind::Workspace(Envelope::Height(m.ye)));
    }
    if m.theta_e.abs() > s.max_angle {
        return Err(FaultKind::Workspace(Envelope::Angle(m.theta_e)));
    }
    Ok(())
}

/// The planar command `[xe_dot, ye_dot, theta_e_dot]` with every component
/// that would carry the grasp past the envelope removed: at a boundary the
/// controller may move along it or back in, never out.
pub fn clamp_to_envelope(u: &Vector3<f64>, m: &Planar, s: &SafetyConfig) -> (Vector3<f64>, bool) {
    let mut out = *u;
    let outward = |v: f64, x: f64, lo: f64, hi: f64| (x <= lo && v < 0.0) || (x >= hi && v > 0.0);
    let bounds = [
        (m.xe, s.x_range[0], s.x_range[1]),
        (m.ye, s.height_range[0], s.height_range[1]),
        (m.theta_e, -s.max_angle, s.max_angle),
    ];
    let mut clamped = false;
    for (i, (x, lo, hi)) in bounds.into_iter().enumerate() {
        if outward(out[i], x, lo, hi) {
            out[i] = 0.0;
            clamped = true;
        }
    }
    (out, clamped)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> SafetyConfig {
        SafetyConfig::default()
    }

    #[test]
    fn speed_is_bounded_as_a_whole_and_the_direction_kept() {
        let s = cfg();
        let big = Twist::new(Vector3::new(0.3, 0.4, 0.0), Vector3::new(0.0, 0.0, 0.1));
        // No acceleration bound in the way: prev equals the bounded command.
        let bounded = (1.0 / 5.0) * big;
        let l = limit_twist(&big, &bounded, 1e-3, &s).unwrap();
        assert!(l.limited);
        assert!((l.twist.linear.norm() - 0.1).abs() < 1e-12);
        assert!((l.twist.linear.normalize() - big.linear.normalize()).norm() < 1e-12);
        assert!(
            (l.twist.angular.z - 0.02).abs() < 1e-12,
            "the whole 6D twist scaled"
        );
        let spin = Twist::new(Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0));
        let l = limit_twist(
            &spin,
            &Twist::new(Vector3::zeros(), Vector3::new(0.2, 0.0, 0.0)),
            1e-3,
            &s,
        )
        .unwrap();
        assert!((l.twist.angular.norm() - s.max_angular_speed).abs() < 1e-12);
        // Exactly at the bound is not limited.
        let at = Twist::new(Vector3::new(0.1, 0.0, 0.0), Vector3::zeros());
        assert!(!limit_twist(&at, &at, 1e-3, &s).unwrap().limited);
    }

    #[test]
    fn a_step_is_ramped_but_a_stop_is_immediate() {
        let s = cfg();
        let go = Twist::new(Vector3::new(0.1, 0.0, 0.0), Vector3::zeros());
        let l = limit_twist(&go, &Twist::default(), 1e-3, &s).unwrap();
        assert!(l.limited);
        assert!((l.twist.linear.x - s.max_linear_acceleration * 1e-3).abs() < 1e-12);
        let stop = limit_twist(&Twist::default(), &go, 1e-3, &s).unwrap();
        assert!(stop.twist.is_zero() && !stop.limited);
        let nan = Twist::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        assert!(limit_twist(&nan, &go, 1e-3, &s).is_none());
        let huge = Twist::new(Vector3::new(1e300, 0.0, 0.0), Vector3::zeros());
        let l = limit_twist(&huge, &go, 1e-3, &s).unwrap();
        assert!(l.twist.linear.norm() <= s.max_linear_speed);
    }

    #[test]
    fn inputs_beyond_their_bounds_are_faults() {
        let s = cfg();
        let w = Wrench::new(Vector3::new(0.0, 0.0, 1e4), Vector3::zeros());
        assert!(matches!(
            check_wrench(&w, &s),
            Err(FaultKind::ForceLimit { .. })
        ));
        let w = Wrench::new(Vector3::new(0.0, 0.0, s.max_force), Vector3::zeros());
        assert!(check_wrench(&w, &s).is_ok(), "the bound itself is allowed");
        let a = Isometry3::identity();
        let b = Isometry3::translation(0.0, 0.5, 0.0);
        assert!(check_jump(Input::EePose, &a, &b, 0.02, 0.2).is_err());
        assert!(check_jump(Input::EePose, &a, &a, 0.02, 0.2).is_ok());
        let far = Isometry3::translation(0.0, 1e300, 0.0);
        assert!(check_jump(Input::SurfacePose, &a, &far, 0.02, 0.2).is_err());
    }

    #[test]
    fn a_rotation_is_a_jump_from_its_bound_on() {
        let from = Isometry3::rotation(Vector3::new(0.7, -0.2, 0.1));
        let axis = Vector3::new(1.0, 2.0, -2.0) / 3.0;
        let turned = |angle: f64| Isometry3::rotation(axis * angle) * from;
        for max in [0.2, 1.0, 3.0] {
            for below in [0.5 * max, 0.99 * max, 0.9995 * max] {
                let r = check_jump(Input::EePose, &from, &turned(below), 0.02, max);
                assert!(r.is_ok(), "{below} of at most {max}: {r:?}");
            }
            let r = check_jump(Input::SurfacePose, &from, &turned(1.0005 * max), 0.02, max);
            assert!(
                matches!(r, Err(FaultKind::PoseJump { input: Input::SurfacePose, distance, angle })
                    if distance == 0.0 && (angle - 1.0005 * max).abs() < 1e-9),
                "{max}: {r:?}"
            );
        }
        // Moved too far, and turned within the bound: the angle is reported.
        let moved = Isometry3::translation(0.0, 0.03, 0.0) * turned(0.1);
        let r = check_jump(Input::EePose, &from, &moved, 0.02, 0.2);
        assert!(
            matches!(r, Err(FaultKind::PoseJump { distance, angle, .. })
                if (distance - 0.03).abs() < 1e-12 && (angle - 0.1).abs() < 1e-9),
            "{r:?}"
        );
    }

    #[test]
    fn the_envelope_stops_outward_motion_only() {
        let s = cfg();
        let low = Planar {
            xe: 0.2,
            ye: s.height_range[0],
            theta_e: 0.3,
            ..Default::default()
        };
        let (u, c) = clamp_to_envelope(&Vector3::new(0.01, -0.02, 0.01), &low, &s);
        assert!(c);
        assert_eq!(u, Vector3::new(0.01, 0.0, 0.01));
        let (u, c) = clamp_to_envelope(&Vector3::new(0.01, 0.02, 0.01), &low, &s);
        assert!(
            !c && u == Vector3::new(0.01, 0.02, 0.01),
            "back in is allowed"
        );
        assert!(check_envelope(&low, &s).is_ok());
        let under = Planar { ye: -0.001, ..low };
        assert_eq!(
            check_envelope(&under, &s),
            Err(FaultKind::Workspace(Envelope::Height(-0.001)))
        );
        let tilted = Planar {
            theta_e: 1.5,
            ..low
        };
        assert!(check_envelope(&tilted, &s).is_err());
    }

    /// Bounds that are powers of two, so that every value below is exact.
    fn exact() -> SafetyConfig {
        SafetyConfig {
            max_linear_speed: 0.125,
            max_angular_speed: 0.25,
            max_linear_acceleration: 2.0,
            max_angular_acceleration: 4.0,
            max_force: 32.0,
            max_torque: 4.0,
            max_angle: 1.25,
            x_range: [-0.5, 0.5],
            height_range: [0.0625, 1.0],
            ..SafetyConfig::default()
        }
    }

    fn lin(x: f64) -> Twist {
        Twist::new(Vector3::new(x, 0.0, 0.0), Vector3::zeros())
    }

    fn ang(z: f64) -> Twist {
        Twist::new(Vector3::zeros(), Vector3::new(0.0, 0.0, z))
    }

    #[test]
    fn the_speed_bound_alone_is_reported_as_limited() {
        let s = exact();
        // dt long enough that no acceleration bound is reached.
        let dt = 0.125;
        for (tw, prev, want) in [
            (ang(0.5), ang(0.25), ang(0.25)),
            (lin(0.25), lin(0.125), lin(0.125)),
        ] {
            let l = limit_twist(&tw, &prev, dt, &s).unwrap();
            assert_eq!(l.twist, want);
            assert!(l.limited, "{tw:?}: scaled to the speed bound");
        }
        // Both parts over: the whole twist by the larger ratio (2, linear).
        let both = Twist::new(Vector3::new(0.25, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.25));
        let want = Twist::new(Vector3::new(0.125, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.125));
        let l = limit_twist(&both, &want, dt, &s).unwrap();
        assert_eq!(l.twist, want);
        assert!(l.limited);
        // At the bound in both: untouched.
        let at = Twist::new(Vector3::new(0.125, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.25));
        let l = limit_twist(&at, &at, dt, &s).unwrap();
        assert_eq!(l.twist, at);
        assert!(!l.limited);
    }

    #[test]
    fn a_change_of_exactly_the_acceleration_bound_is_not_limited() {
        let s = exact();
        let dt = 0.0078125;
        // max_linear_acceleration dt = 1/64, max_angular_acceleration dt = 1/32.
        for tw in [lin(0.015625), ang(0.03125)] {
            let l = limit_twist(&tw, &Twist::default(), dt, &s).unwrap();
            assert_eq!(l.twist, tw);
            assert!(!l.limited, "{tw:?}");
        }
    }

    #[test]
    fn the_angular_change_is_bounded_by_the_angular_acceleration() {
        let s = exact();
        let dt = 0.0078125;
        let l = limit_twist(&ang(0.25), &Twist::default(), dt, &s).unwrap();
        assert!(l.limited);
        assert_eq!(l.twist, ang(4.0 * dt));
        // Both at once, each by its own bound.
        let tw = Twist::new(Vector3::new(0.0, 0.125, 0.0), Vector3::new(0.25, 0.0, 0.0));
        let l = limit_twist(&tw, &Twist::default(), dt, &s).unwrap();
        assert_eq!(
            l.twist,
            Twist::new(
                Vector3::new(0.0, 2.0 * dt, 0.0),
                Vector3::new(4.0 * dt, 0.0, 0.0)
            )
        );
    }

    #[test]
    fn a_previous_command_above_new_bounds_is_bounded_again_after_the_ramp() {
        // `prev` from before the bounds were lowered: the ramp down from it
        // by one acceleration step is still too fast, so it is scaled to the bound.
        let s = exact();
        let dt = 0.0078125;
        let l = limit_twist(&lin(0.25), &lin(0.25), dt, &s).unwrap();
        assert!(l.limited);
        assert!((l.twist.linear - Vector3::new(0.125, 0.0, 0.0)).norm() < 1e-15);
        assert_eq!(l.twist.angular, Vector3::zeros());
        let l = limit_twist(&ang(0.5), &ang(0.5), dt, &s).unwrap();
        assert!(l.limited);
        assert!((l.twist.angular - Vector3::new(0.0, 0.0, 0.25)).norm() < 1e-15);
        assert_eq!(l.twist.linear, Vector3::zeros());
    }

    #[test]
    fn the_torque_bound_itself_is_allowed() {
        let s = exact();
        let at = Wrench::new(Vector3::zeros(), Vector3::new(0.0, 4.0, 0.0));
        assert_eq!(check_wrench(&at, &s), Ok(()));
        let over = Wrench::new(Vector3::zeros(), Vector3::new(0.0, 4.0 + 1e-9, 0.0));
        assert!(matches!(
            check_wrench(&over, &s),
            Err(FaultKind::ForceLimit { .. })
        ));
        let at = Wrench::new(Vector3::new(32.0, 0.0, 0.0), Vector3::zeros());
        assert_eq!(check_wrench(&at, &s), Ok(()));
    }

    #[test]
    fn a_rotation_alone_is_a_jump() {
        let a = Isometry3::identity();
        let turned = Isometry3::rotation(Vector3::new(0.0, 0.0, 0.25));
        assert_eq!(
            check_jump(Input::EePose, &a, &turned, 0.02, 0.125),
            Err(FaultKind::PoseJump {
                input: Input::EePose,
                distance: 0.0,
                angle: a.rotation.angle_to(&turned.rotation),
            })
        );
        assert_eq!(check_jump(Input::EePose, &a, &turned, 0.02, 0.5), Ok(()));
        let moved = Isometry3::translation(0.0, 0.0, 0.03);
        assert!(check_jump(Input::SurfacePose, &a, &moved, 0.02, 0.5).is_err());
        assert_eq!(
            check_jump(Input::SurfacePose, &a, &moved, 0.04, 0.5),
            Ok(())
        );
        // Each bound itself is no jump (a distance of exactly 0.25, an angle
        // equal to the bound as computed).
        let quarter = Isometry3::translation(0.0, 0.25, 0.0);
        assert_eq!(check_jump(Input::EePose, &a, &quarter, 0.25, 0.5), Ok(()));
        let angle = a.rotation.angle_to(&turned.rotation);
        assert_eq!(check_jump(Input::EePose, &a, &turned, 0.02, angle), Ok(()));
        // Both at once: the bound on the angle does not clear it, so the
        // distance's own bound decides there too.
        let both = Isometry3::from_parts(quarter.translation, turned.rotation);
        assert_eq!(check_jump(Input::EePose, &a, &both, 0.25, angle), Ok(()));
    }

    #[test]
    fn the_envelope_bounds_themselves_are_inside() {
        let s = exact();
        let m = |xe: f64, ye: f64, theta_e: f64| Planar {
            xe,
            ye,
            theta_e,
            ..Default::default()
        };
        for th in [1.25, -1.25] {
            assert_eq!(check_envelope(&m(0.0, 0.5, th), &s), Ok(()));
        }
        assert_eq!(
            check_envelope(&m(0.0, 0.5, -1.2500001), &s),
            Err(FaultKind::Workspace(Envelope::Angle(-1.2500001)))
        );
        assert_eq!(
            check_envelope(&m(0.5000001, 0.5, 0.0), &s),
            Err(FaultKind::Workspace(Envelope::Tangent(0.5000001)))
        );
        // At a bound: outward motion removed, motion along it or inward kept.
        let u = Vector3::new(0.25, 0.0, -0.5);
        let (out, c) = clamp_to_envelope(&u, &m(0.5, 0.5, -1.25), &s);
        assert!(c);
        assert_eq!(out, Vector3::new(0.0, 0.0, 0.0));
        let (out, c) = clamp_to_envelope(&Vector3::new(0.0, 0.0, 0.5), &m(0.5, 1.0, -1.25), &s);
        assert!(!c, "zero along the upper bounds, inward from the lower one");
        assert_eq!(out, Vector3::new(0.0, 0.0, 0.5));
        let (out, c) = clamp_to_envelope(&Vector3::new(-0.25, 0.0, 0.5), &m(-0.5, 0.5, 1.25), &s);
        assert!(c);
        assert_eq!(out, Vector3::new(0.0, 0.0, 0.0));
        let (out, c) = clamp_to_envelope(&Vector3::new(0.25, 0.0, -0.5), &m(-0.5, 0.5, 1.25), &s);
        assert!(!c, "back in from both");
        assert_eq!(out, Vector3::new(0.25, 0.0, -0.5));
        // Inside, near a bound: untouched.
        let (_, c) = clamp_to_envelope(&Vector3::new(0.0, 0.0, -0.5), &m(0.0, 0.5, -1.24), &s);
        assert!(!c);
        // Standing still at every lower bound is not clamped either.
        let (out, c) = clamp_to_envelope(&Vector3::zeros(), &m(-0.5, 0.0625, -1.25), &s);
        assert!(!c, "zero at the lower bounds");
        assert_eq!(out, Vector3::zeros());
    }

    #[test]
    fn the_largest_push_itself_is_a_valid_goal() {
        use crate::modes::GoalKind;
        let s = exact();
        let g = |f_d: f64| Goal {
            kind: GoalKind::Regulate,
            approach: false,
            x_d: 0.0,
            theta_d: 0.5,
            f_d,
            duration: 1.0,
        };
        assert_eq!(check_goal(&g(-32.0), &s), Ok(()));
        assert_eq!(
            check_goal(&g(-32.000001), &s),
            Err(GoalRefusal::ForceOutOfRange(-32.000001))
        );
        assert_eq!(
            check_goal(&g(0.0), &s),
            Err(GoalRefusal::ForceOutOfRange(0.0))
        );
        let mut at = g(-1.0);
        at.theta_d = 1.25;
        assert_eq!(check_goal(&at, &s), Err(GoalRefusal::ThetaOutOfRange(1.25)));
        at.theta_d = -1.2499;
        assert_eq!(check_goal(&at, &s), Ok(()));
    }

    #[test]
    fn the_longest_goal_itself_is_valid_and_a_goal_must_last() {
        use crate::modes::GoalKind;
        let s = SafetyConfig {
            max_duration: 64.0,
            ..exact()
        };
        let g = |duration: f64| Goal {
            kind: GoalKind::Pivot,
            approach: true,
            x_d: 0.5,
            theta_d: 0.0,
            f_d: -1.0,
            duration,
        };
        assert_eq!(check_goal(&g(64.0), &s), Ok(()));
        assert_eq!(
            check_goal(&g(64.00001), &s),
            Err(GoalRefusal::DurationTooLong(64.00001))
        );
        assert_eq!(check_goal(&g(1e-9), &s), Ok(()));
        assert_eq!(
            check_goal(&g(0.0), &s),
            Err(GoalRefusal::DurationNotPositive(0.0))
        );
        assert_eq!(
            check_goal(&g(-1.0), &s),
            Err(GoalRefusal::DurationNotPositive(-1.0))
        );
        // The tangential range is closed: its ends are valid targets.
        let mut at = g(1.0);
        at.x_d = -0.5;
        assert_eq!(check_goal(&at, &s), Ok(()));
        at.x_d = 0.50001;
        assert_eq!(check_goal(&at, &s), Err(GoalRefusal::XOutOfRange(0.50001)));
        at.x_d = f64::NAN;
        assert_eq!(check_goal(&at, &s), Err(GoalRefusal::NonFinite));
    }
}
