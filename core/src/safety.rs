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
    let ratio =
        (out.linear.norm() / s.max_linear_speed).max(out.angular.norm() / s.max_angular_speed);
    if ratio > 1.0 {
        out = (1.0 / ratio) * out;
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

/// A pose that moved more than `max_distance` [m] or `max_angle` [rad] since `prev`.
pub fn check_jump(
    input: Input,
    prev: &Isometry3<f64>,
    now: &Isometry3<f64>,
    max_distance: f64,
    max_angle: f64,
) -> Result<(), FaultKind> {
    let distance = (now.translation.vector - prev.translation.vector).norm();
    let angle = prev.rotation.angle_to(&now.rotation);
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
}
