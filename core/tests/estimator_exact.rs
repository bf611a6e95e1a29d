//! The estimator around the EKF (docs/design.md §4), sample by sample: when
//! a contact counts as lost and when the filter is reset for it, the
//! counters of `/diagnostics`, a new tuning taking effect, the prediction of
//! a long interval in steps of one nominal period, and the re-initialisation
//! each time updates are skipped for `health.skip_time`.

use compliant_pivot_core::ekf::{Ekf, Skip};
use compliant_pivot_core::estimator::Estimator;
use compliant_pivot_core::measurement::Planar;
use compliant_pivot_core::model::Input;
use compliant_pivot_core::params::{Config, EstimatorConfig, HealthConfig};
use compliant_pivot_core::status::UpdateStatus;
use nalgebra::{Matrix4, Matrix4x6, Vector4};

/// Powers of two, so that stamp differences are exact.
const LOSS_TIME: f64 = 0.0625;

fn cfg() -> EstimatorConfig {
    let mut c = Config::default().estimator;
    // One sample (init_time is a time now: one nominal period).
    c.init_time = 0.001;
    c.init_force = 0.5;
    c.contact_force_min = 0.2;
    c.contact_loss_time = LOSS_TIME;
    c
}

/// In contact: `tau_e = dx fey` with `dx = 0.11`.
fn touching() -> Planar {
    Planar {
        xe: 0.31,
        ye: 0.05,
        theta_e: 0.9,
        fey: -1.2,
        fex: 0.0,
        tau_e: -0.132,
    }
}

fn free() -> Planar {
    Planar {
        fey: 0.0,
        tau_e: 0.0,
        ..touching()
    }
}

/// The diagonal noise of one sample from the parameters (the torque form),
/// as the EKF used before it took the noise as an argument.
/// No bias considered: these tests are of the estimator's bookkeeping.
const NO_BIAS: Matrix4x6<f64> = Matrix4x6::new(
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
);

fn noise() -> Matrix4<f64> {
    let c = cfg();
    let mv = &c.measurement_variance;
    Matrix4::from_diagonal(&Vector4::new(
        c.torque_variance,
        mv[1],
        mv[2],
        c.height_variance,
    ))
}

/// Skipping for `health.skip_time` re-initialises: 1.5 ms, so that three
/// skips 1 ms apart (spanning 2 ms) do, two do not (was max_skips = 3).
fn skip_health() -> HealthConfig {
    HealthConfig {
        skip_time: 0.0015,
        ..HealthConfig::default()
    }
}

/// No motion.
const STILL: Input = Input::new(0.0, 0.0, 0.0);

#[test]
fn not_in_contact_before_the_first_initialisation() {
    let mut e = Estimator::new(cfg());
    assert!(!e.in_contact(), "no contact before any sample");
    // A sample too light to initialise from: still not in contact.
    e.step(1.0, &STILL, &free(), None, (&noise(), &NO_BIAS));
    assert!(!e.is_initialised());
    assert!(!e.in_contact());
}

#[test]
fn a_contact_lost_for_contact_loss_time_resets_the_filter_not_before() {
    let mut e = Estimator::new(cfg());
    assert_eq!(
        e.step(1.0, &STILL, &touching(), None, (&noise(), &NO_BIAS))
            .0,
        UpdateStatus::Initialised
    );
    assert!(e.in_contact() && e.is_initialised());
    // 0.5 s later (longer than the 10 ms low-pass: the filtered force is the
    // sample's) the normal force is gone: no longer in contact at once, but
    // the estimate is kept for contact_loss_time.
    let lost = 1.5;
    e.step(lost, &STILL, &free(), Some(0.5), (&noise(), &NO_BIAS));
    assert!(!e.in_contact(), "the force is gone");
    assert!(e.is_initialised(), "kept for contact_loss_time");
    e.step(
        lost + 0.5 * LOSS_TIME,
        &STILL,
        &free(),
        Some(0.5 * LOSS_TIME),
        (&noise(), &NO_BIAS),
    );
    assert!(e.is_initialised(), "half of contact_loss_time: kept");
    // Exactly contact_loss_time after the loss: reset.
    e.step(
        lost + LOSS_TIME,
        &STILL,
        &free(),
        Some(0.5 * LOSS_TIME),
        (&noise(), &NO_BIAS),
    );
    assert!(!e.is_initialised(), "contact_loss_time reached: reset");
    assert!(!e.in_contact());
    // The next in-contact sample initialises again (init_time: one sample).
    assert_eq!(
        e.step(2.0, &STILL, &touching(), None, (&noise(), &NO_BIAS))
            .0,
        UpdateStatus::Initialised
    );
    assert!(e.in_contact());
}

#[test]
fn a_contact_regained_in_time_keeps_the_filter() {
    let mut e = Estimator::new(cfg());
    e.step(1.0, &STILL, &touching(), None, (&noise(), &NO_BIAS));
    e.step(1.5, &STILL, &free(), None, (&noise(), &NO_BIAS));
    assert!(!e.in_contact());
    // Back before contact_loss_time: in contact, and the loss clock restarts.
    e.step(
        1.5 + 0.5 * LOSS_TIME,
        &STILL,
        &touching(),
        None,
        (&noise(), &NO_BIAS),
    );
    assert!(e.in_contact());
    e.step(2.0, &STILL, &free(), None, (&noise(), &NO_BIAS));
    e.step(
        2.0 + 0.5 * LOSS_TIME,
        &STILL,
        &free(),
        None,
        (&noise(), &NO_BIAS),
    );
    assert!(
        e.is_initialised(),
        "lost since 2.0, not since 1.5: not yet reset"
    );
}

#[test]
fn the_counters_count_applied_and_skipped_updates() {
    let mut e = Estimator::new(cfg());
    let c = e.counters();
    assert_eq!((c.updates, c.skipped, c.last_skip), (0, 0, None));
    // Waiting for contact: a skip.
    let (s, _) = e.step(0.0, &STILL, &free(), None, (&noise(), &NO_BIAS));
    assert_eq!(s, UpdateStatus::WaitingForContact);
    assert_eq!((e.counters().updates, e.counters().skipped), (0, 1));
    // The initialisation is neither.
    e.step(
        0.001,
        &STILL,
        &touching(),
        Some(0.001),
        (&noise(), &NO_BIAS),
    );
    assert_eq!((e.counters().updates, e.counters().skipped), (0, 1));
    // Two applied updates.
    for k in 2..4 {
        let (s, info) = e.step(
            0.001 * k as f64,
            &STILL,
            &touching(),
            Some(0.001),
            (&noise(), &NO_BIAS),
        );
        assert_eq!(s, UpdateStatus::Applied);
        assert_eq!(e.counters().nis, info.nis);
    }
    assert_eq!((e.counters().updates, e.counters().skipped), (2, 1));
    // A sample without a normal force (contact not yet lost): skipped.
    let (s, _) = e.step(0.004, &STILL, &free(), Some(0.001), (&noise(), &NO_BIAS));
    assert_eq!(s, UpdateStatus::Skipped(Skip::NoContact));
    let c = e.counters();
    assert_eq!((c.updates, c.skipped), (2, 2));
    assert_eq!(c.last_skip, Some(UpdateStatus::Skipped(Skip::NoContact)));
    // A sample after a gap: skipped too.
    let (s, _) = e.step(0.005, &STILL, &touching(), None, (&noise(), &NO_BIAS));
    assert_eq!(s, UpdateStatus::AfterGap);
    assert_eq!((e.counters().updates, e.counters().skipped), (2, 3));
    assert_eq!(e.counters().last_skip, Some(UpdateStatus::AfterGap));
}

#[test]
fn a_new_tuning_takes_effect_for_the_next_sample() {
    let mut c = cfg();
    c.init_time = 0.003;
    let mut e = Estimator::new(c.clone());
    assert_eq!(
        e.step(0.0, &STILL, &touching(), None, (&noise(), &NO_BIAS))
            .0,
        UpdateStatus::Initialising { count: 1, of: 3 }
    );
    // Now one sample is enough.
    e.set_config(cfg());
    assert_eq!(
        e.step(0.001, &STILL, &touching(), None, (&noise(), &NO_BIAS))
            .0,
        UpdateStatus::Initialised
    );
    // A longer contact_loss_time: a loss of 0.0625 s no longer resets.
    let mut slow = cfg();
    slow.contact_loss_time = 4.0 * LOSS_TIME;
    e.set_config(slow);
    e.step(1.0, &STILL, &free(), None, (&noise(), &NO_BIAS));
    e.step(1.0 + LOSS_TIME, &STILL, &free(), None, (&noise(), &NO_BIAS));
    assert!(e.is_initialised(), "the new contact_loss_time applies");
}

#[test]
fn a_long_interval_is_predicted_in_steps_of_one_period() {
    let c = cfg();
    let m = touching();
    let u = Input::new(0.01, -0.02, 0.1);
    let mut e = Estimator::new(c.clone());
    let mut ekf = Ekf::new(c.clone());
    e.step(0.0, &u, &m, None, (&noise(), &NO_BIAS));
    ekf.initialise(&m, &noise(), &NO_BIAS).unwrap();
    // Two samples 1 ms apart: the period is 1 ms; one prediction each.
    for k in 1..3 {
        e.step(0.001 * k as f64, &u, &m, Some(0.001), (&noise(), &NO_BIAS));
        ekf.predict(&u, m.xe, 0.001).unwrap();
        ekf.update(&m, &noise(), &NO_BIAS).unwrap();
    }
    assert_eq!(e.period(), Some(0.001));
    // A 3 ms interval: the period moves by 1 % of the interval clipped to
    // twice the period, and the interval is predicted in three 1 ms steps.
    let (s, _) = e.step(0.005, &u, &m, Some(0.003), (&noise(), &NO_BIAS));
    assert_eq!(s, UpdateStatus::Applied);
    let period = 0.001 + 0.01 * (0.002 - 0.001);
    assert_eq!(e.period(), Some(period));
    let mut one_step = ekf.clone();
    for _ in 0..3 {
        ekf.predict(&u, m.xe, 0.003 / 3.0).unwrap();
    }
    ekf.update(&m, &noise(), &NO_BIAS).unwrap();
    assert_eq!(e.state(), ekf.state());
    assert_eq!(e.covariance(), ekf.covariance());
    // The test sees the difference: one 3 ms step lands elsewhere.
    one_step.predict(&u, m.xe, 0.003).unwrap();
    one_step.update(&m, &noise(), &NO_BIAS).unwrap();
    assert_ne!(e.state(), one_step.state());
}

/// The grasp point right above the estimated contact point (`x_c = 0.2` after
/// initialising from `touching`): `|dx|` under `dx_min`, the update skipped,
/// while the sample itself is one the filter can initialise from.
fn above_the_contact() -> Planar {
    Planar {
        xe: 0.2,
        ..touching()
    }
}

/// `k` samples 1 ms apart from `t0`, each `m`: their statuses.
fn feed(e: &mut Estimator, t0: f64, k: usize, m: &Planar) -> Vec<UpdateStatus> {
    (1..=k)
        .map(|i| {
            e.step(
                t0 + 0.001 * i as f64,
                &STILL,
                m,
                Some(0.001),
                (&noise(), &NO_BIAS),
            )
            .0
        })
        .collect()
}

#[test]
fn updates_skipped_for_skip_time_re_initialise_from_the_sample() {
    let mut e = Estimator::new(cfg());
    e.set_health(&skip_health());
    assert_eq!(
        e.step(0.0, &STILL, &touching(), None, (&noise(), &NO_BIAS))
            .0,
        UpdateStatus::Initialised
    );
    let s = feed(&mut e, 0.0, 3, &above_the_contact());
    let skip = UpdateStatus::Skipped(Skip::NearSingularity);
    assert_eq!(s, [skip, skip, UpdateStatus::Reinitialised(3)]);
    assert_eq!(e.counters().reinitialisations, 1);
    assert_eq!(e.initialised_from(), Some(&above_the_contact()));
    // From that sample: x_c = 0.2 - 0.11.
    assert!((e.state()[0] - 0.09).abs() < 1e-12, "{}", e.state()[0]);
}

#[test]
fn an_applied_update_restarts_the_count_of_skips() {
    let mut e = Estimator::new(cfg());
    e.set_health(&skip_health());
    e.step(0.0, &STILL, &touching(), None, (&noise(), &NO_BIAS));
    let skip = UpdateStatus::Skipped(Skip::NearSingularity);
    assert_eq!(feed(&mut e, 0.0, 2, &above_the_contact()), [skip, skip]);
    assert_eq!(feed(&mut e, 0.002, 1, &touching()), [UpdateStatus::Applied]);
    // Two more skips are not three in a row; the third is.
    assert_eq!(feed(&mut e, 0.003, 2, &above_the_contact()), [skip, skip]);
    assert_eq!(e.counters().reinitialisations, 0);
    let third = feed(&mut e, 0.005, 1, &above_the_contact());
    assert_eq!(third, [UpdateStatus::Reinitialised(3)]);
}

#[test]
fn stuck_only_after_a_re_initialisation_did_not_help() {
    let mut e = Estimator::new(cfg());
    e.set_health(&skip_health());
    e.step(0.0, &STILL, &touching(), None, (&noise(), &NO_BIAS));
    // Too light to update or to initialise from: skip_time of skips in a row,
    // no re-initialisation, so not stuck (the loss clock, 62.5 ms, has not run out).
    let light = Planar {
        fey: -0.1,
        tau_e: -0.011,
        ..touching()
    };
    let s = feed(&mut e, 0.0, 4, &light);
    assert!(
        s.iter()
            .all(|s| *s == UpdateStatus::Skipped(Skip::NoContact)),
        "{s:?}"
    );
    assert!(e.is_initialised());
    assert_eq!(e.stuck(), None);
    // Re-initialised, then skip_time of skips again: stuck.
    let mut e = Estimator::new(cfg());
    e.set_health(&skip_health());
    e.step(0.0, &STILL, &touching(), None, (&noise(), &NO_BIAS));
    feed(&mut e, 0.0, 3, &above_the_contact());
    assert_eq!(e.stuck(), None, "just re-initialised");
    let near = Planar {
        xe: 0.09,
        ..touching()
    };
    feed(&mut e, 0.003, 2, &near);
    assert_eq!(e.stuck(), None, "two skips of three");
    // New: skipping for skip_time re-initialises every time, the second
    // one included (it is then stuck).
    assert_eq!(
        feed(&mut e, 0.005, 1, &near),
        [UpdateStatus::Reinitialised(3)]
    );
    assert_eq!(e.stuck(), Some(3));
    assert_eq!(e.counters().reinitialisations, 2);
    // An applied update ends it (x_c is now 0.09 - 0.11: `near` is 0.11 away).
    assert_eq!(feed(&mut e, 0.006, 1, &near), [UpdateStatus::Applied]);
    assert_eq!(e.stuck(), None);
}

#[test]
fn skipping_is_timed_by_the_stamps_not_counted() {
    // Samples 10 ms apart: the second skip is already 10 ms after the first,
    // past a skip_time of 5 ms (a count of samples would need more of them).
    let mut e = Estimator::new(cfg());
    e.set_health(&HealthConfig {
        skip_time: 0.005,
        ..HealthConfig::default()
    });
    e.step(0.0, &STILL, &touching(), None, (&noise(), &NO_BIAS));
    let skip = UpdateStatus::Skipped(Skip::NearSingularity);
    let s: Vec<_> = (1..=2)
        .map(|i| {
            e.step(
                0.01 * i as f64,
                &STILL,
                &above_the_contact(),
                Some(0.01),
                (&noise(), &NO_BIAS),
            )
            .0
        })
        .collect();
    assert_eq!(s, [skip, UpdateStatus::Reinitialised(2)]);
}
