//! The engine's tare, call by call: the contact rule (a checked contact
//! after a tare, never the reading's size), the threshold, a tool's weight,
//! the start-up tare of a fresh sensor, and the tare's length on a slow
//! sensor.

mod common;

use common::Plant;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::{Config, ParamValue};
use compliant_pivot_core::status::TareRefusal;
use nalgebra::{Isometry3, Vector3};

const DT: f64 = 0.001;

/// Steps `e` with `sample(stamp)` from `t` until the tare in progress ends;
/// the time then.
fn finish_tare(
    e: &mut Engine,
    mut sample: impl FnMut(f64) -> compliant_pivot_core::engine::Sample,
    mut t: f64,
) -> f64 {
    for _ in 0..100_000 {
        t += DT;
        if e.step(&sample(t)).events.tare_done {
            return t;
        }
    }
    panic!("the tare never ended");
}

#[test]
fn a_tare_is_refused_only_in_a_checked_contact_after_a_tare() {
    // The rule changed: the reading's size no longer refuses a tare (an
    // untared sensor's offset or the tool's weight is what it removes); only
    // an estimator in contact, after a tare, with a contact that passed its
    // first-contact check does.
    let cfg = Config::default();
    let threshold = cfg.approach.force_threshold;
    // Out of contact, not initialised; a raw push on the sensor along the
    // normal (no tool mass, identity mounts: -F_z of the sensor is -fey).
    let push = |f: f64| {
        let mut p = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
        let mut s = p.sample(0.0);
        // The raw reading in the sensor frame that gives fey = -f.
        let r = (s.ee_pose * p.sensor_in_ee).rotation;
        s.wrench.force = r.inverse() * (f * nalgebra::Vector3::z());
        s.wrench.torque = nalgebra::Vector3::zeros();
        s
    };
    for f in [1.5 * threshold, 0.5 * threshold] {
        let mut e = Engine::new(cfg.clone());
        let s = push(f);
        e.step(&s);
        let fey = e.report().f_e;
        assert!((fey + f).abs() < 1e-9, "fey {fey} for a push of {f}");
        assert_eq!(e.tare(), Ok(()), "untared, a push of {f}");
    }
    // Untared, in a real contact the filter initialised on: accepted.
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    let mut e = Engine::new(cfg.clone());
    for k in 0..300 {
        e.step(&plant.sample(k as f64 * DT));
    }
    assert!(e.report().initialised && !e.health().tared);
    assert_eq!(e.tare(), Ok(()));
    // Tared lifted clear, then in that contact: refused, with the force.
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    let mut e = Engine::new(cfg.clone());
    e.step(&plant.sample(0.0));
    e.tare().unwrap();
    let mut t = finish_tare(&mut e, |t| plant.sample(t), 0.0);
    assert!(e.health().tared);
    plant.set_planar(0.26, 0.08, 1.1);
    for _ in 0..300 {
        t += DT;
        e.step(&plant.sample(t));
    }
    assert!(e.report().initialised && e.health().geometry.is_none());
    let fey = e.report().f_e;
    assert_eq!(e.tare(), Err(TareRefusal::InContact(fey)));
    // Tared, then a "contact" that fails the first-contact check (a pull,
    // fey > 0): no evidence of contact, accepted.
    let sign = cfg.sensor.sign;
    let raw = |f: f64| {
        move |stamp: f64| compliant_pivot_core::engine::Sample {
            stamp,
            wrench: compliant_pivot_core::types::Wrench::new(
                Vector3::new(0.0, 0.0, f / sign),
                Vector3::zeros(),
            ),
            ee_pose: Isometry3::translation(0.26, 0.0, 0.3),
            surface_pose: Isometry3::identity(),
        }
    };
    let mut e = Engine::new(cfg.clone());
    e.step(&raw(0.0)(0.0));
    e.tare().unwrap();
    let mut t = finish_tare(&mut e, raw(0.0), 0.0);
    assert!(e.health().tared);
    for _ in 0..300 {
        t += DT;
        e.step(&raw(-1.0)(t));
    }
    assert_eq!(e.report().f_e, 1.0);
    assert!(e.report().initialised && e.health().geometry.is_some());
    assert_eq!(e.tare(), Ok(()));
}

#[test]
fn a_push_of_exactly_the_threshold_still_allows_a_tare() {
    // The threshold no longer bounds a tare (the rule is a checked contact
    // after a tare, above); kept: a push at it, untared, is accepted.
    // Identity rotations everywhere, so the formed fey is the raw reading exactly.
    let cfg = Config::default();
    assert_eq!(cfg.sensor.rotation_rpy, Vector3::zeros());
    let threshold = cfg.approach.force_threshold;
    let sign = cfg.sensor.sign;
    let mut e = Engine::new(cfg);
    let s = compliant_pivot_core::engine::Sample {
        stamp: 0.0,
        // fey = -(sign * F_z) = -threshold.
        wrench: compliant_pivot_core::types::Wrench::new(
            Vector3::new(0.0, 0.0, threshold / sign),
            Vector3::zeros(),
        ),
        ee_pose: Isometry3::translation(0.26, 0.0, 0.3),
        surface_pose: Isometry3::identity(),
    };
    e.step(&s);
    assert_eq!(e.report().f_e, -threshold);
    assert!(!e.report().initialised);
    assert_eq!(e.tare(), Ok(()), "at the threshold itself: not in contact");
}

#[test]
fn a_tare_with_a_tool_takes_the_reading_less_the_tool_weight() {
    // A 0.5 kg tool, its centre of mass off the sensor origin; the sensor's
    // axes are the base's (identity rotations), so its weight at the sensor
    // is m g and its moment com x m g.
    let mut cfg = Config::default();
    cfg.sensor.tool_mass = 0.5;
    cfg.sensor.tool_com = Vector3::new(0.0, 0.0, 0.25);
    cfg.sensor.gravity = Vector3::new(0.0, 0.0, -8.0);
    // A tare is a time now, and needs 20 samples to measure the noise.
    cfg.sensor.tare_time = 0.03;
    assert_eq!(cfg.sensor.rotation_rpy, Vector3::zeros());
    let sign = cfg.sensor.sign;
    let weight = Vector3::new(0.0, 0.0, -4.0);
    let moment = Vector3::new(0.0, 0.0, 0.25).cross(&weight);
    let bias = compliant_pivot_core::types::Wrench::new(
        Vector3::new(0.1, -0.2, 0.3),
        Vector3::new(0.01, 0.02, -0.03),
    );
    // What the sensor reads out of contact: its bias plus the tool's weight.
    let raw = compliant_pivot_core::types::Wrench::new(
        bias.force + sign * weight,
        bias.torque + sign * moment,
    );
    let sample = |stamp: f64| compliant_pivot_core::engine::Sample {
        stamp,
        wrench: raw,
        ee_pose: Isometry3::translation(0.26, 0.0, 0.3),
        surface_pose: Isometry3::identity(),
    };
    let mut e = Engine::new(cfg);
    e.step(&sample(0.0));
    assert_eq!(e.tare(), Ok(()));
    finish_tare(&mut e, sample, 0.0);
    let h = e.health();
    assert!(h.tared && !e.taring());
    assert!(
        (h.tare_bias.force - bias.force).norm() < 1e-12
            && (h.tare_bias.torque - bias.torque).norm() < 1e-12,
        "{:?}",
        h.tare_bias
    );
}

#[test]
fn a_start_up_tare_measures_the_offset_of_a_fresh_sensor_by_itself() {
    // A fresh sensor reads its offset (3 N along z here) in free air.
    let offset = Vector3::new(0.0, 0.0, 3.0);
    let run = |at_start: bool| {
        let mut cfg = Config::default();
        cfg.sensor.tare_at_start = at_start;
        cfg.sensor.tare_time = 0.1;
        cfg.sensor.tare_samples = 0.0;
        let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
        let mut e = Engine::new(cfg);
        for k in 0..200 {
            let mut s = plant.sample(k as f64 * DT);
            s.wrench.force += offset;
            e.step(&s);
        }
        e
    };
    let e = run(true);
    let h = e.health();
    assert!(h.tared, "{h:?}");
    assert!(
        (h.tare_bias.force - offset).norm() < 1e-9,
        "{:?}",
        h.tare_bias
    );
    assert!(matches!(e.last_tare(), Some(Ok(_))));
    // Not asked for: nothing is tared.
    let e = run(false);
    assert!(!e.health().tared && e.last_tare().is_none());
}

/// The length of one tare with `cfg`, of a white sensor sampled every
/// `period` out of contact.
fn tare_length(cfg: Config, period: f64) -> f64 {
    let mut p = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    p.force_noise = 0.1;
    p.torque_noise = 0.005;
    let mut e = Engine::new(cfg);
    e.step(&p.sample(0.0));
    e.tare().unwrap();
    let mut t = 0.0;
    for _ in 0..1_000_000 {
        t += period;
        if e.step(&p.sample(t)).events.tare_done {
            let n = e.last_tare().unwrap().as_ref().unwrap();
            // The reply's span is the tare's.
            assert!((n.samples - 1) as f64 * n.period <= t + 1e-9);
            return t;
        }
    }
    panic!("the tare never ended");
}

#[test]
fn a_slow_sensor_tares_on_until_its_bias_rests_on_enough_samples() {
    let mut cfg = Config::default();
    cfg.sensor.tare_time = 2.0;
    cfg.sensor.tare_samples = 1000.0;
    cfg.sensor.tare_time_max = 60.0;
    // 1 kHz: 2 s hold 2000 samples, the tare ends at its shortest length.
    let fast = tare_length(cfg.clone(), 1e-3);
    // (The length runs from the first sample, one period after the request.)
    assert!((2.0..2.0 + 2.5e-3).contains(&fast), "{fast}");
    // 50 Hz: 100 samples in 2 s; it lengthens once to about 1000 (white
    // noise's measured correlation time is about one period).
    let slow = tare_length(cfg.clone(), 0.02);
    assert!((16.0..26.0).contains(&slow), "{slow}");
    // Never past tare_time_max.
    cfg.sensor.tare_time_max = 5.0;
    let capped = tare_length(cfg.clone(), 0.02);
    assert!((5.0..5.0 + 0.045).contains(&capped), "{capped}");
    // A maximum below the shortest length leaves the shortest.
    cfg.sensor.tare_time_max = 1.0;
    let shortest = tare_length(cfg.clone(), 0.02);
    assert!((2.0..2.0 + 0.045).contains(&shortest), "{shortest}");
    // tare_samples 0 measures over tare_time alone.
    cfg.sensor.tare_time_max = 60.0;
    cfg.sensor.tare_samples = 0.0;
    let plain = tare_length(cfg, 0.02);
    assert!((2.0..2.0 + 0.045).contains(&plain), "{plain}");
}

/// Two tares a minute apart of a sensor in free space whose force bias
/// drifts by `drift` N per minute (`core/tests/common/sensor.rs`): what the
/// second learnt, and the `sensor.bias_drift` the engine then holds.
fn two_tares(drift: f64) -> (compliant_pivot_core::noise::MeasuredNoise, [f64; 2]) {
    use common::sensor::{Sensor, SensorNoise};
    let mut p = Plant::new(Isometry3::identity(), 0.26, 0.3, 1.1);
    p.sensor = Some(Sensor::new(
        SensorNoise {
            drift,
            ..SensorNoise::white(0.13, 0.007)
        },
        11,
    ));
    let mut cfg = Config::default();
    cfg.sensor.tare_time = 2.0;
    cfg.sensor.tare_samples = 0.0;
    let mut e = Engine::new(cfg);
    e.step(&p.sample(0.0));
    e.tare().unwrap();
    let mut t = finish_tare(&mut e, |t| p.sample(t), 0.0);
    assert!(
        e.last_tare().unwrap().as_ref().unwrap().drift.is_none(),
        "a first tare compares with nothing"
    );
    while t < 60.0 {
        t += DT;
        e.step(&p.sample(t));
    }
    // A longer second tare: the time between them is their means'.
    e.set_parameter("sensor.tare_time", &ParamValue::Double(6.0))
        .unwrap();
    e.tare().unwrap();
    finish_tare(&mut e, |t| p.sample(t), t);
    let n = *e.last_tare().unwrap().as_ref().unwrap();
    (n, e.config().sensor.bias_drift)
}

#[test]
fn a_second_tare_learns_the_bias_drift_and_sets_it() {
    // The first tare's mean at 1 s, the second's (6 s from 60 s) at 63 s:
    // 0.03 N/min moved the bias 0.031 N, against 3 mN of each tare's own
    // error per axis.
    let (n, set) = two_tares(0.03);
    let d = n.drift.expect("the tares compare");
    assert!((d.over - 62.0).abs() < 0.01, "{}", d.over);
    assert!((d.moved.force.norm() - 0.031).abs() < 0.01, "{:?}", d.moved);
    // As a random walk: sqrt(0.03^2 / 3) per minute, less the tares' errors.
    let rate = d.rate[0].expect("a force drift");
    assert!((0.012..0.024).contains(&rate), "{rate}");
    assert_eq!(d.rate[1], None, "the torque did not drift");
    assert_eq!(set, [rate, 0.0]);
    assert!(
        n.parameters()
            .iter()
            .any(|(k, _)| *k == "sensor.bias_drift")
    );
}

#[test]
fn a_second_tare_of_a_still_sensor_leaves_the_drift_alone() {
    let (n, set) = two_tares(0.0);
    let d = n.drift.expect("the tares compare");
    assert_eq!((d.rate, d.set), ([None, None], None), "{d:?}");
    assert_eq!(set, [0.0, 0.0]);
    assert_eq!(n.parameters().len(), 2);
}
