//! The bias's drift, learnt from two tares (docs/design.md §4, "The bias
//! the filter considers"): the bias moves between them by the drift plus
//! both tares' own errors, so a move beyond those errors is drift, and its
//! size over the time between them sets `sensor.bias_drift`.
//!
//! Two tares are compared only when they measured the same thing: the hand
//! in the same orientation (else an untold tool weight turns in the sensor
//! frame and reads as a move) and the same tool told.

use super::vec6;
use crate::types::Wrench;
use nalgebra::{Matrix6, UnitQuaternion, Vector3};

/// Chi-square with 3 degrees of freedom at 99.9 %: a group's move in units
/// of its tares' errors beyond which it is drift.
pub const CHI2_3: f64 = 16.27;
/// Tares closer in time than this [s] are not compared: the move is then
/// mostly the tares' own error.
pub const MIN_SPAN: f64 = 10.0;
/// Largest turn of the hand between two tares compared [rad].
pub const SAME_POSE: f64 = 0.05;
/// The largest drift taken as one, per minute `[N, N m]`: a strain gauge's
/// drift is some 0.01 N a minute; a faster move is a jump (a knock, a
/// regrasp, a tool changed untold), not a drift to expect in every goal.
pub const MAX_RATE: [f64; 2] = [0.2, 0.02];

/// Where a tare left the bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TareMark {
    /// The middle of the tare's samples [s]: its mean's time.
    pub time: f64,
    pub bias: Wrench,
    /// The covariance of the bias (the tare's mean).
    pub covariance: Matrix6<f64>,
    /// The hand's orientation, and the tool told (mass, centre of mass).
    pub rotation: UnitQuaternion<f64>,
    pub tool: (f64, Vector3<f64>),
}

/// How far the bias moved between two tares, and the drift it implies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    /// The bias's move (sensor frame).
    pub moved: Wrench,
    /// The time between the two tares' means [s].
    pub over: f64,
    /// Per group `[force, torque]`: the drift, one sigma per axis and
    /// minute of a random walk [N, N m], where the move is beyond the
    /// tares' errors (`None`: it is not).
    pub rate: [Option<f64>; 2],
    /// Per group: the move was beyond [`MAX_RATE`], a jump, not a drift.
    pub jumped: [bool; 2],
    /// The `sensor.bias_drift` it sets: the groups with a drift replaced
    /// (`None`: neither has one, the parameter stays).
    pub set: Option<[f64; 2]>,
}

/// The drift between `before` and `after` (with `current` the
/// `sensor.bias_drift` in force), or `None` when they cannot be
/// compared (too close in time, out of order, another pose or tool). A
/// random walk of variance `s^2` per axis and second moves each axis by a
/// variance `s^2 dt`; the tares add theirs, `C_1 + C_2`, which is taken
/// off: `s^2 = (sum_i db_i^2 - tr(C_1 + C_2)) / (3 dt)` over a group's
/// three axes, reported per minute.
pub fn between(before: &TareMark, after: &TareMark, current: &[f64; 2]) -> Option<Drift> {
    let dt = after.time - before.time;
    let comparable = dt >= MIN_SPAN
        && dt.is_finite()
        && before.rotation.angle_to(&after.rotation) <= SAME_POSE
        && before.tool == after.tool;
    if !comparable {
        return None;
    }
    let db = vec6(&after.bias) - vec6(&before.bias);
    let c = before.covariance + after.covariance;
    let group = |first: usize| {
        let rows = first..first + 3;
        let z: f64 = rows
            .clone()
            .map(|i| db[i] * db[i] / c[(i, i)].max(1e-300))
            .sum();
        let excess: f64 = rows.map(|i| db[i] * db[i] - c[(i, i)]).sum::<f64>() / 3.0;
        (z > CHI2_3).then(|| (excess.max(0.0) / dt * 60.0).sqrt())
    };
    let moved = [group(0), group(3)];
    let jumped = [0, 1].map(|g| moved[g].is_some_and(|r| r > MAX_RATE[g]));
    let rate = [0, 1].map(|g| moved[g].filter(|_| !jumped[g]));
    let set = rate
        .iter()
        .any(Option::is_some)
        .then(|| [rate[0].unwrap_or(current[0]), rate[1].unwrap_or(current[1])]);
    Some(Drift {
        moved: after.bias - before.bias,
        over: dt,
        rate,
        jumped,
        set,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mark(time: f64, force: Vector3<f64>) -> TareMark {
        TareMark {
            time,
            bias: Wrench {
                force,
                torque: Vector3::zeros(),
            },
            covariance: Matrix6::from_diagonal_element(1e-6),
            rotation: UnitQuaternion::identity(),
            tool: (0.0, Vector3::zeros()),
        }
    }

    #[test]
    fn a_move_beyond_the_tares_errors_is_a_drift_of_its_size() {
        let (a, b) = (
            mark(0.0, Vector3::zeros()),
            mark(120.0, Vector3::new(0.03, 0.04, 0.0)),
        );
        let d = between(&a, &b, &[0.0, 0.007]).expect("comparable");
        assert_eq!(d.over, 120.0);
        assert_eq!(d.moved.force, Vector3::new(0.03, 0.04, 0.0));
        // (0.05^2 - 3 x 2e-6) / 3 per 120 s, per minute.
        let want = ((0.0025 - 6e-6) / 3.0 / 120.0 * 60.0_f64).sqrt();
        assert!((d.rate[0].unwrap() - want).abs() < 1e-12, "{:?}", d.rate);
        // The torque did not move: its drift stays what it was.
        assert_eq!(d.rate[1], None);
        assert_eq!(d.set, Some([d.rate[0].unwrap(), 0.007]));
    }

    #[test]
    fn the_move_is_the_later_bias_less_the_earlier() {
        let (a, b) = (
            mark(0.0, Vector3::new(0.5, 0.0, 0.0)),
            mark(60.0, Vector3::new(0.52, 0.0, 0.0)),
        );
        let d = between(&a, &b, &[0.0, 0.0]).expect("comparable");
        assert!((d.moved.force.x - 0.02).abs() < 1e-12, "{:?}", d.moved);
        let want = ((0.0004 - 6e-6) / 3.0_f64).sqrt();
        assert!((d.rate[0].unwrap() - want).abs() < 1e-12, "{:?}", d.rate);
    }

    #[test]
    fn a_move_within_the_tares_errors_is_no_drift() {
        // 3 sigma of two tares' errors on one axis: chi-square 9 < 16.27.
        let step = 3.0 * (2e-6_f64).sqrt();
        let (a, b) = (
            mark(0.0, Vector3::zeros()),
            mark(600.0, Vector3::new(step, 0.0, 0.0)),
        );
        let d = between(&a, &b, &[0.0, 0.0]).expect("comparable");
        assert_eq!((d.rate, d.set), ([None, None], None));
    }

    #[test]
    fn a_move_faster_than_any_drift_is_a_jump_and_sets_nothing() {
        // 0.5 N in a minute on the force, 0.01 N m in a minute on the torque.
        let a = mark(0.0, Vector3::zeros());
        let mut b = mark(60.0, Vector3::new(0.5, 0.0, 0.0));
        b.bias.torque = Vector3::new(0.01, 0.0, 0.0);
        let d = between(&a, &b, &[0.0, 0.0]).expect("comparable");
        assert_eq!(d.jumped, [true, false]);
        assert_eq!(d.rate[0], None);
        let torque = d.rate[1].expect("a torque drift");
        assert_eq!(d.set, Some([0.0, torque]));
    }

    #[test]
    fn an_absurd_or_non_finite_bias_sets_no_drift() {
        let a = mark(0.0, Vector3::zeros());
        let d = between(&a, &mark(60.0, Vector3::new(1e300, 0.0, 0.0)), &[0.0; 2]).unwrap();
        assert_eq!((d.jumped, d.set), ([true, false], None));
        let d = between(&a, &mark(60.0, Vector3::new(f64::NAN, 0.0, 0.0)), &[0.0; 2]).unwrap();
        assert_eq!((d.rate, d.set), ([None, None], None));
    }

    #[test]
    fn tares_of_another_pose_tool_or_too_close_are_not_compared() {
        let a = mark(0.0, Vector3::zeros());
        let moved = Vector3::new(1.0, 0.0, 0.0);
        let mut b = mark(120.0, moved);
        b.rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.06);
        assert_eq!(between(&a, &b, &[0.0; 2]), None);
        b.rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.04);
        assert!(between(&a, &b, &[0.0; 2]).is_some());
        let mut c = mark(120.0, moved);
        c.tool = (0.4, Vector3::zeros());
        assert_eq!(between(&a, &c, &[0.0; 2]), None);
        assert_eq!(between(&a, &mark(9.0, moved), &[0.0; 2]), None);
        assert!(between(&a, &mark(10.0, moved), &[0.0; 2]).is_some());
        assert_eq!(between(&mark(120.0, moved), &a, &[0.0; 2]), None);
        assert_eq!(between(&a, &mark(f64::INFINITY, moved), &[0.0; 2]), None);
    }
}
