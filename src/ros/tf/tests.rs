//! The TF buffer's tests: histories, chains, lookups in time.

use super::history::JUMP_BACK;
use super::*;
use crate::ros::clock::NodeTime;
use crate::ros::msg::Time;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn iso(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

const T0: i64 = 1_000_000_000_000;
const MS: i64 = 1_000_000;
const WINDOW: Window = Window {
    tolerance: 0.0,
    cache_time: 10.0,
};

fn at(ms: i64) -> At {
    At::Stamp(Time::from_nanos(T0 + ms * MS))
}

fn close(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    (a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-9
}

/// base -> tool, dynamic, with samples (ms, x, yaw).
fn buffer(samples: &[(i64, f64, f64)]) -> TfBuffer {
    let mut tf = TfBuffer::new();
    for &(ms, x, yaw) in samples {
        let t = Time::from_nanos(T0 + ms * MS);
        tf.insert(
            "base",
            "tool",
            iso(x, 0.0, 0.0, yaw),
            false,
            t,
            NodeTime::from_msg(t),
        )
        .unwrap();
    }
    tf
}

#[test]
fn chains_through_a_common_ancestor() {
    let now = NodeTime::from_nanos(T0);
    let st = now.msg();
    let mut tf = TfBuffer::new();
    tf.insert("odom", "base_link", iso(1.0, 0.0, 0.0, 0.3), false, st, now)
        .unwrap();
    tf.insert("base_link", "arm", iso(0.0, 0.5, 0.2, -0.2), true, st, now)
        .unwrap();
    tf.insert("arm", "tool", iso(0.3, 0.0, 0.0, 0.1), false, st, now)
        .unwrap();
    tf.insert("odom", "camera", iso(2.0, 1.0, 1.0, 1.0), true, st, now)
        .unwrap();
    tf.insert("camera", "tag", iso(0.0, 0.0, 0.5, 0.0), false, st, now)
        .unwrap();
    let ee = tf.lookup("base_link", "tool", At::Latest, WINDOW).unwrap();
    let expected = iso(0.0, 0.5, 0.2, -0.2) * iso(0.3, 0.0, 0.0, 0.1);
    assert!(close(&ee.pose, &expected));
    let tag = tf.lookup("/base_link", "tag", At::Latest, WINDOW).unwrap();
    let expected =
        iso(1.0, 0.0, 0.0, 0.3).inverse() * iso(2.0, 1.0, 1.0, 1.0) * iso(0.0, 0.0, 0.5, 0.0);
    assert!(close(&tag.pose, &expected));
    assert_eq!(tag.oldest, Some(now));
    let at_stamp = tf.lookup("/base_link", "tag", at(0), WINDOW).unwrap();
    assert!(close(&at_stamp.pose, &expected), "exact at the one stamp");
    assert!(matches!(
        tf.lookup("base_link", "nowhere", At::Latest, WINDOW),
        Err(LookupError::Chain(_))
    ));
    tf.insert(
        "elsewhere",
        "lonely",
        iso(0.0, 0.0, 0.0, 0.0),
        true,
        st,
        now,
    )
    .unwrap();
    assert!(
        tf.lookup("base_link", "lonely", At::Latest, WINDOW)
            .unwrap_err()
            .to_string()
            .contains("not connected")
    );
}

#[test]
fn static_chain_has_no_age_or_time_and_loops_are_caught() {
    let now = NodeTime::from_nanos(T0);
    let mut tf = TfBuffer::new();
    tf.insert("a", "b", iso(1.0, 0.0, 0.0, 0.0), true, now.msg(), now)
        .unwrap();
    let l = tf.lookup("a", "b", At::Latest, WINDOW).unwrap();
    assert!(l.oldest.is_none());
    // A static transform holds at any stamp, even with no tolerance.
    for ms in [-3_600_000, 0, 3_600_000] {
        let l = tf.lookup("a", "b", at(ms), WINDOW).unwrap();
        assert!(close(&l.pose, &iso(1.0, 0.0, 0.0, 0.0)), "at {ms} ms");
    }
    // A new static sample replaces the old one.
    tf.insert(
        "a",
        "b",
        iso(2.0, 0.0, 0.0, 0.0),
        true,
        Time::from_nanos(T0 - MS),
        now,
    )
    .unwrap();
    let l = tf.lookup("a", "b", at(5), WINDOW).unwrap();
    assert!(close(&l.pose, &iso(2.0, 0.0, 0.0, 0.0)));
    tf.insert("b", "a", iso(1.0, 0.0, 0.0, 0.0), true, now.msg(), now)
        .unwrap();
    assert!(tf.lookup("a", "c", At::Latest, WINDOW).is_err());
    assert!(
        tf.insert("x", "x", iso(0.0, 0.0, 0.0, 0.0), true, now.msg(), now)
            .is_err()
    );
}

#[test]
fn interpolates_translation_and_rotation_between_the_samples_around_the_stamp() {
    let tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.4), (20, 5.0, -1.0)]);
    // 3 ms after the first sample: 30 % of the way to the second.
    let l = tf.lookup("base", "tool", at(3), WINDOW).unwrap();
    assert!(
        (l.pose.translation.x - 0.3).abs() < 1e-12,
        "{}",
        l.pose.translation.x
    );
    assert!((l.pose.rotation.angle() - 0.12).abs() < 1e-12);
    assert!(close(&l.pose, &iso(0.3, 0.0, 0.0, 0.12)));
    // Between the second and third: 20 %, the slerp of 0.4 and -1.0 rad.
    let l = tf.lookup("base", "tool", at(12), WINDOW).unwrap();
    assert!(close(&l.pose, &iso(1.8, 0.0, 0.0, 0.4 - 0.28)));
    // The inverse direction is the inverse.
    let inv = tf.lookup("tool", "base", at(12), WINDOW).unwrap();
    assert!(close(&inv.pose, &iso(1.8, 0.0, 0.0, 0.12).inverse()));
}

#[test]
fn slerps_the_shorter_way_across_the_quaternion_sign() {
    let mut tf = TfBuffer::new();
    // Both with w > 0: their dot product is negative.
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 3.0);
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -3.0);
    assert!(q.coords.dot(&r.coords) < 0.0);
    for (ms, rot) in [(0, q), (10, r)] {
        let t = Time::from_nanos(T0 + ms * MS);
        let pose = Isometry3::from_parts(Translation3::identity(), rot);
        tf.insert("base", "tool", pose, false, t, NodeTime::from_msg(t))
            .unwrap();
    }
    // 3.0 and -3.0 rad are 0.283 rad apart through pi: halfway is pi.
    let l = tf.lookup("base", "tool", at(5), WINDOW).unwrap();
    assert!((l.pose.rotation.angle() - std::f64::consts::PI).abs() < 1e-9);
}

#[test]
fn exact_at_a_sample() {
    let tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.4), (20, 5.0, -1.0)]);
    for (ms, x, yaw) in [(0, 0.0, 0.0), (10, 1.0, 0.4), (20, 5.0, -1.0)] {
        let l = tf.lookup("base", "tool", at(ms), WINDOW).unwrap();
        assert!(close(&l.pose, &iso(x, 0.0, 0.0, yaw)), "at {ms} ms");
    }
    // A second sample of a stamp replaces the first.
    let mut tf = tf;
    let t = Time::from_nanos(T0 + 10 * MS);
    tf.insert(
        "base",
        "tool",
        iso(7.0, 0.0, 0.0, 0.0),
        false,
        t,
        NodeTime::from_msg(t),
    )
    .unwrap();
    let l = tf.lookup("base", "tool", at(10), WINDOW).unwrap();
    assert!(close(&l.pose, &iso(7.0, 0.0, 0.0, 0.0)));
}

#[test]
fn extrapolation_holds_the_nearest_sample_within_the_tolerance_only() {
    let tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.4)]);
    let window = Window {
        tolerance: 0.005,
        ..WINDOW
    };
    // Within: the nearest sample, unchanged (no linear extrapolation).
    let l = tf.lookup("base", "tool", at(15), window).unwrap();
    assert!(close(&l.pose, &iso(1.0, 0.0, 0.0, 0.4)));
    let l = tf.lookup("base", "tool", at(-5), window).unwrap();
    assert!(close(&l.pose, &iso(0.0, 0.0, 0.0, 0.0)));
    // Beyond, either way: refused, with tf2's words.
    match tf.lookup("base", "tool", at(16), window) {
        Err(LookupError::Extrapolation { why, oldest }) => {
            assert!(why.contains("into the future"), "{why}");
            assert!(why.contains("6.0 ms"), "{why}");
            assert_eq!(oldest, Some(NodeTime::from_nanos(T0 + 10 * MS)));
        }
        other => panic!("{other:?}"),
    }
    match tf.lookup("base", "tool", at(-6), window) {
        Err(LookupError::Extrapolation { why, .. }) => {
            assert!(why.contains("into the past"), "{why}")
        }
        other => panic!("{other:?}"),
    }
    // tf2's default: no tolerance, no extrapolation at all.
    assert!(tf.lookup("base", "tool", at(11), WINDOW).is_err());
    // The latest is never refused.
    let l = tf.lookup("base", "tool", At::Latest, WINDOW).unwrap();
    assert!(close(&l.pose, &iso(1.0, 0.0, 0.0, 0.4)));
}

#[test]
fn a_chain_of_three_frames_with_different_stamps() {
    // base -> torso at 0 and 10 ms; torso -> arm static; arm -> tool at 4 and 8 ms.
    let mut tf = TfBuffer::new();
    let ins = |tf: &mut TfBuffer, p: &str, c: &str, ms: i64, pose, is_static| {
        let t = Time::from_nanos(T0 + ms * MS);
        tf.insert(p, c, pose, is_static, t, NodeTime::from_msg(t))
            .unwrap();
    };
    ins(&mut tf, "base", "torso", 0, iso(0.0, 0.0, 1.0, 0.0), false);
    ins(&mut tf, "base", "torso", 10, iso(0.0, 0.0, 2.0, 0.5), false);
    ins(
        &mut tf,
        "torso",
        "arm",
        -1000,
        iso(0.5, 0.0, 0.0, 0.0),
        true,
    );
    ins(&mut tf, "arm", "tool", 4, iso(0.1, 0.0, 0.0, 0.0), false);
    ins(&mut tf, "arm", "tool", 8, iso(0.3, 0.0, 0.0, 0.2), false);
    // At 6 ms: torso 60 % of the way, tool halfway.
    let l = tf.lookup("base", "tool", at(6), WINDOW).unwrap();
    let expected = iso(0.0, 0.0, 1.6, 0.3) * iso(0.5, 0.0, 0.0, 0.0) * iso(0.2, 0.0, 0.0, 0.1);
    assert!(close(&l.pose, &expected));
    // The chain is as old as the tool's last message (arrived at 8 ms).
    assert_eq!(l.oldest, Some(NodeTime::from_nanos(T0 + 8 * MS)));
    // At 9 ms the tool link would extrapolate, though the torso has data.
    assert!(tf.lookup("base", "tool", at(9), WINDOW).is_err());
    // The latest common time is the tool's 8 ms: torso interpolated there.
    let l = tf.lookup("base", "tool", At::Latest, WINDOW).unwrap();
    let expected = iso(0.0, 0.0, 1.8, 0.4) * iso(0.5, 0.0, 0.0, 0.0) * iso(0.3, 0.0, 0.0, 0.2);
    assert!(close(&l.pose, &expected));
    // Between two frames below a common ancestor, both sides at 6 ms.
    let l = tf.lookup("torso", "tool", at(6), WINDOW).unwrap();
    assert!(close(
        &l.pose,
        &(iso(0.5, 0.0, 0.0, 0.0) * iso(0.2, 0.0, 0.0, 0.1))
    ));
}

#[test]
fn history_is_evicted_by_cache_time_and_by_length() {
    let tf = buffer(&[
        (0, 0.0, 0.0),
        (10, 1.0, 0.0),
        (20, 2.0, 0.0),
        (30, 3.0, 0.0),
    ]);
    let short = Window {
        tolerance: 0.0,
        cache_time: 0.015,
    };
    // Within 15 ms of the newest (30 ms): 20 and 30 only.
    assert!(tf.lookup("base", "tool", at(25), short).is_ok());
    assert!(tf.lookup("base", "tool", at(20), short).is_ok());
    match tf.lookup("base", "tool", at(12), short) {
        Err(LookupError::Extrapolation { why, .. }) => {
            assert!(why.contains("into the past"), "{why}")
        }
        other => panic!("{other:?}"),
    }
    assert!(tf.lookup("base", "tool", at(12), WINDOW).is_ok());
    // Length: the oldest samples go past HISTORY_LEN, inserted in order
    // or not; an older one into a full history is dropped.
    let mut h = History::new(false);
    for k in 0..(HISTORY_LEN as i64 + 10) {
        h.insert(2 * k, iso(k as f64, 0.0, 0.0, 0.0));
    }
    assert_eq!(h.len(), HISTORY_LEN);
    let cap = h.samples.capacity();
    h.insert(41, iso(-1.0, 0.0, 0.0, 0.0));
    h.insert(0, iso(-2.0, 0.0, 0.0, 0.0));
    assert_eq!(h.len(), HISTORY_LEN);
    assert_eq!(h.samples.capacity(), cap, "no reallocation");
    assert_eq!(h.samples.front().unwrap().stamp, 22);
    assert!(
        h.samples
            .iter()
            .zip(h.samples.iter().skip(1))
            .all(|(a, b)| a.stamp < b.stamp)
    );
    let w = Window {
        tolerance: 0.0,
        cache_time: 1.0,
    };
    assert!(h.at(Some(21), w).is_err(), "evicted");
    assert!(close(
        &h.at(Some(41), w).unwrap(),
        &iso(-1.0, 0.0, 0.0, 0.0)
    ));
    // A jump back in time starts anew.
    h.insert(-JUMP_BACK, iso(5.0, 0.0, 0.0, 0.0));
    assert_eq!(h.len(), 1);
    assert_eq!(h.samples.capacity(), cap, "no reallocation");
}

#[test]
fn a_new_parent_or_kind_starts_a_new_history() {
    let mut tf = buffer(&[(0, 0.0, 0.0), (10, 1.0, 0.0)]);
    let t = Time::from_nanos(T0 + 20 * MS);
    tf.insert(
        "odom",
        "tool",
        iso(9.0, 0.0, 0.0, 0.0),
        false,
        t,
        NodeTime::from_msg(t),
    )
    .unwrap();
    assert!(tf.lookup("odom", "tool", at(5), WINDOW).is_err());
    assert!(tf.lookup("base", "tool", At::Latest, WINDOW).is_err());
    // A zero stamp is the arrival's.
    let arrival = NodeTime::from_nanos(T0 + 30 * MS);
    tf.insert(
        "odom",
        "tool",
        iso(8.0, 0.0, 0.0, 0.0),
        false,
        Time::default(),
        arrival,
    )
    .unwrap();
    let l = tf.lookup("odom", "tool", at(25), WINDOW).unwrap();
    assert!(close(&l.pose, &iso(8.5, 0.0, 0.0, 0.0)));
}
