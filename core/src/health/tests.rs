//! Unit tests of the health checks (docs/design.md §4, "Health").
use super::*;

fn cfg() -> HealthConfig {
    HealthConfig::default()
}

/// The mock's nominal first contact: grasp 0.0324 m up, the contact
/// 0.1216 m behind it, tool at 0.749 rad, pushing 1.06 N.
fn contact() -> Planar {
    Planar {
        xe: 0.3144,
        ye: 0.0324,
        theta_e: 0.749,
        fey: -1.0613,
        fex: 0.0,
        tau_e: -0.1291,
    }
}

#[test]
fn a_plausible_first_contact_passes() {
    assert_eq!(check_first_contact(&contact(), 0.0, 0.0, &cfg()), Ok(()));
}

#[test]
fn each_implausible_first_contact_is_named() {
    let c = cfg();
    let m = Planar {
        fey: 0.5,
        ..contact()
    };
    assert_eq!(
        check_first_contact(&m, 0.0, 0.0, &c),
        Err(GeometryProblem::ForceSign(0.5))
    );
    let m = Planar {
        ye: -0.001,
        ..contact()
    };
    assert_eq!(
        check_first_contact(&m, 0.0, 0.0, &c),
        Err(GeometryProblem::BelowSurface(-0.001))
    );
    // The torque's sign flipped: the contact would be ahead of the grasp point.
    let m = Planar {
        tau_e: 0.1291,
        ..contact()
    };
    assert!(matches!(
        check_first_contact(&m, 0.0, 0.0, &c),
        Err(GeometryProblem::Lever(l)) if l < 0.0
    ));
    // Too long a lever.
    let m = Planar {
        tau_e: -1.0613 * 0.6,
        ..contact()
    };
    assert!(matches!(
        check_first_contact(&m, 0.0, 0.0, &c),
        Err(GeometryProblem::Lever(_))
    ));
    // The tool angle off by pi (the wrong angle axis).
    let m = Planar {
        theta_e: 0.749 - std::f64::consts::PI,
        ..contact()
    };
    assert!(matches!(
        check_first_contact(&m, 0.0, 0.0, &c),
        Err(GeometryProblem::Deflection { deflection, .. }) if deflection.abs() > 2.0
    ));
    // A deflection within the bound but against the torque: the object
    // angle (0.26 rad) above the tool's while the surface pushes it down.
    let m = Planar {
        theta_e: 0.1,
        ..contact()
    };
    assert!(matches!(
        check_first_contact(&m, 0.0, 0.0, &c),
        Err(GeometryProblem::Deflection { deflection, .. }) if deflection > 0.0
    ));
}

#[test]
fn the_bounds_are_the_configured_ones() {
    let m = contact();
    let lever = m.tau_e / m.fey;
    let reach = lever.hypot(m.ye);
    let deflection = angle_diff(m.ye.atan2(lever), m.theta_e);
    let just = |max_lever: f64, max_deflection: f64| HealthConfig {
        max_lever,
        max_deflection,
        ..cfg()
    };
    assert_eq!(check_first_contact(&m, 0.0, 0.0, &just(reach, 3.0)), Ok(()));
    assert!(check_first_contact(&m, 0.0, 0.0, &just(reach * 0.999, 3.0)).is_err());
    assert_eq!(
        check_first_contact(&m, 0.0, 0.0, &just(1.0, deflection.abs())),
        Ok(())
    );
    assert!(check_first_contact(&m, 0.0, 0.0, &just(1.0, deflection.abs() * 0.999)).is_err());
    // theta_0 moves the tool's rest angle: the same deflection, measured from it.
    assert!(check_first_contact(&m, 0.3, 0.0, &just(1.0, deflection.abs() * 0.999)).is_ok());
}

#[test]
fn the_nis_bound_is_the_chi_square_quantile() {
    // chi2(3) 99.9 % = 16.27; chi2(300)/100 99.9 % = 3.8076 (tables).
    assert!((Monitor::nis_bound(1.0, 3) - 16.27).abs() < 0.3);
    assert!((Monitor::nis_bound(100.0, 3) - 3.8076).abs() < 0.01);
    assert!(Monitor::nis_bound(500.0, 4) > 4.0 && Monitor::nis_bound(500.0, 4) < 4.5);
}

fn state(x_c: f64, theta_c: f64, f_c: f64, k_s: f64) -> State {
    State::new(x_c, theta_c, f_c, k_s)
}

/// A sample at time 0 of the estimate `x`, `p` and the measurement `m`, with
/// no update and no skipping; tests change the fields they need.
fn observation<'a>(x: &'a State, p: &'a Matrix4<f64>, m: &'a Planar) -> Observation<'a> {
    Observation {
        now: 0.0,
        x,
        p,
        m,
        nis: None,
        skipping: None,
        settled: true,
        scale: [1.0; 2],
        saturated: false,
    }
}

#[test]
fn a_consistent_estimate_raises_nothing() {
    let est = EstimatorConfig::default();
    let c = cfg();
    let mut mon = Monitor::new(&c);
    let m = contact();
    // theta_c so that dx tan(theta_c) is the measured height.
    let dx = 0.1216;
    let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
    let p = Matrix4::identity() * 1e-4;
    for k in 0..2000 {
        let o = Observation {
            now: k as f64 * 1e-3,
            nis: Some(2.0),
            ..observation(&x, &p, &m)
        };
        assert_eq!(mon.observe(&o, &est, &c), None, "sample {k}");
        assert!(mon.flags().is_empty());
    }
}

#[test]
fn each_problem_is_flagged_at_once_and_stands_after_persist_time() {
    let est = EstimatorConfig {
        adapt_stiffness: true,
        ..EstimatorConfig::default()
    };
    let c = cfg();
    let m = contact();
    let dx = 0.1216;
    let good = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
    let p = Matrix4::identity() * 1e-4;
    let cases: [(State, u8); 4] = [
        (state(good[0], THETA_LIMIT, m.fey, 0.2), Flags::THETA_PINNED),
        (state(good[0], good[1], m.fey, est.ks_max), Flags::KS_PINNED),
        (state(good[0], good[1], m.fey - 1.5, 0.2), Flags::FORCE),
        (state(good[0], good[1] + 0.5, m.fey, 0.2), Flags::HEIGHT),
    ];
    for (x, bit) in cases {
        let mut mon = Monitor::new(&c);
        let at = |now: f64| Observation {
            now,
            ..observation(&x, &p, &m)
        };
        assert_eq!(mon.observe(&at(0.0), &est, &c), None, "bit {bit}");
        assert!(mon.flags().contains(bit), "bit {bit}: {:?}", mon.flags());
        assert_eq!(
            mon.observe(&at(c.persist_time * 0.99), &est, &c),
            None,
            "bit {bit}"
        );
        let p = mon.observe(&at(c.persist_time), &est, &c);
        assert!(p.is_some_and(|p| p.flag() == bit), "bit {bit}: {p:?}");
        // Gone for one sample: the time starts again.
        mon.observe(
            &Observation {
                x: &good,
                ..at(c.persist_time + 0.001)
            },
            &est,
            &c,
        );
        assert!(mon.flags().is_empty(), "bit {bit}");
        assert_eq!(mon.observe(&at(c.persist_time + 0.002), &est, &c), None);
    }
}

#[test]
fn the_force_bound_widens_with_the_force_variance() {
    let est = EstimatorConfig::default();
    let c = cfg();
    let m = contact();
    let dx = 0.1216;
    let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey - 1.5, 0.2);
    let p = Matrix4::identity() * 1e-4;
    // 1.5 N off: beyond 1 N + 5 sqrt(1e-4); within 1 N + 5 sqrt(0.04).
    let mut mon = Monitor::new(&c);
    let o = observation(&x, &p, &m);
    mon.observe(&o, &est, &c);
    assert!(mon.flags().contains(Flags::FORCE));
    let mut wide = p;
    wide[(FC, FC)] = 0.04;
    let mut mon = Monitor::new(&c);
    mon.observe(&Observation { p: &wide, ..o }, &est, &c);
    assert!(!mon.flags().contains(Flags::FORCE));
}

#[test]
fn skipping_stands_at_once() {
    let est = EstimatorConfig::default();
    let c = cfg();
    let m = contact();
    let dx = 0.1216;
    let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
    let p = Matrix4::identity() * 1e-4;
    let mut mon = Monitor::new(&c);
    let o = Observation {
        skipping: Some(400),
        ..observation(&x, &p, &m)
    };
    assert_eq!(mon.observe(&o, &est, &c), Some(Problem::Skipping(400)));
    assert_eq!(
        mon.flags().names().collect::<Vec<_>>(),
        vec!["updates skipped"]
    );
}

#[test]
fn a_tangential_force_beyond_the_friction_bound_is_flagged() {
    let est = EstimatorConfig::default();
    let m0 = contact();
    let dx = 0.1216;
    let x = state(m0.xe - dx, (m0.ye / dx).atan(), m0.fey, 0.2);
    let p = Matrix4::identity() * 1e-4;
    // Bound: 0.3 |f_ey| + 0.1 N = 0.4184 N; the first sample passes the
    // low-pass unchanged.
    let bound = 0.3 * m0.fey.abs() + 0.1;
    let flagged = |c: &HealthConfig, fex: f64| {
        let m = Planar { fex, ..m0 };
        let mut mon = Monitor::new(c);
        let o = observation(&x, &p, &m);
        mon.observe(&o, &est, c);
        mon.flags().contains(Flags::TANGENTIAL)
    };
    let c = cfg();
    for sign in [1.0, -1.0] {
        assert!(!flagged(&c, sign * (bound - 1e-3)), "sign {sign}");
        assert!(flagged(&c, sign * (bound + 1e-3)), "sign {sign}");
    }
    let off = HealthConfig {
        max_friction: 0.0,
        ..cfg()
    };
    assert!(!flagged(&off, 10.0));
    let mut mon = Monitor::new(&c);
    let m = Planar { fex: 1.0, ..m0 };
    let o = observation(&x, &p, &m);
    mon.observe(&o, &est, &c);
    assert_eq!(
        mon.flags().names().collect::<Vec<_>>(),
        vec!["tangential force"]
    );
    let o = Observation {
        now: c.persist_time,
        ..o
    };
    assert!(matches!(
        mon.observe(&o, &est, &c),
        Some(Problem::Tangential { .. })
    ));
}

#[test]
fn flags_are_empty_only_without_a_flag() {
    assert!(Flags::default().is_empty());
    assert!(!Flags(Flags::NIS).is_empty());
    assert!(!Flags(Flags::TANGENTIAL).is_empty());
}

/// A consistent estimate of `contact()` with a zero covariance (so the
/// force bound is `force_margin` exactly) and no NIS window or warm-up.
fn exact() -> (HealthConfig, State, Matrix4<f64>, Planar) {
    let m = contact();
    let dx = 0.1216;
    let x = state(m.xe - dx, (m.ye / dx).atan(), m.fey, 0.2);
    let c = HealthConfig {
        nis_window_time: 0.0,
        ..cfg()
    };
    (c, x, Matrix4::zeros(), m)
}

#[test]
fn each_bound_itself_is_not_a_problem() {
    let est = EstimatorConfig::default();
    let (mut c, x, p, m) = exact();
    c.max_friction = 0.25;
    c.tangential_margin = 0.125;
    let flagged = |c: &HealthConfig, x: &State, m: &Planar, nis: Option<f64>| {
        let mut mon = Monitor::new(c);
        mon.observe(
            &Observation {
                nis,
                ..observation(x, &p, m)
            },
            &est,
            c,
        );
        mon.flags()
    };
    assert!(flagged(&c, &x, &m, None).is_empty());
    // The NIS window off: no value is judged.
    assert!(flagged(&c, &x, &m, Some(1e12)).is_empty());
    // Force: |f_c - f_ey| = force_margin (1 N) exactly, P = 0. The first
    // sample of the low-pass is the sample itself.
    let m2 = Planar { fey: -1.25, ..m };
    let at = state(x[XC], x[THETA], -0.25, 0.2);
    assert!(!flagged(&c, &at, &m2, None).contains(Flags::FORCE));
    let beyond = state(x[XC], x[THETA], -0.25 + 1e-12, 0.2);
    assert!(flagged(&c, &beyond, &m2, None).contains(Flags::FORCE));
    // Height: theta_c = 0 predicts y_e = 0; y_e at the tolerance.
    let flat = state(x[XC], 0.0, x[FC], 0.2);
    let m3 = Planar {
        ye: c.height_tolerance,
        ..m
    };
    assert!(!flagged(&c, &flat, &m3, None).contains(Flags::HEIGHT));
    let m3 = Planar {
        ye: c.height_tolerance + 1e-12,
        ..m
    };
    assert!(flagged(&c, &flat, &m3, None).contains(Flags::HEIGHT));
    // Tangential: 0.25 |f_ey| + 0.125 with f_ey = -2: 0.625 N exactly.
    let push = state(x[XC], x[THETA], -2.0, 0.2);
    let m4 = Planar {
        fey: -2.0,
        fex: 0.625,
        ..m
    };
    assert!(!flagged(&c, &push, &m4, None).contains(Flags::TANGENTIAL));
    let m4 = Planar {
        fex: 0.625 + 1e-12,
        ..m4
    };
    assert!(flagged(&c, &push, &m4, None).contains(Flags::TANGENTIAL));
}

#[test]
fn restarted_timers_give_a_standing_problem_persist_time_again() {
    let est = EstimatorConfig::default();
    let (c, x, p, m) = exact();
    let mut mon = Monitor::new(&c);
    // A height far off the prediction: a problem from the first sample.
    let off = Planar { ye: 0.5, ..m };
    let at = |now: f64| Observation {
        now,
        ..observation(&x, &p, &off)
    };
    assert_eq!(mon.observe(&at(0.0), &est, &c), None);
    let t = c.persist_time;
    assert!(
        mon.observe(&at(t), &est, &c).is_some(),
        "stood persist_time"
    );
    mon.restart_timers();
    assert_eq!(mon.observe(&at(t), &est, &c), None, "a new goal's grace");
    assert!(mon.observe(&at(2.0 * t), &est, &c).is_some());
}

/// `values` as the NIS of consecutive applied updates of `exact()`'s
/// estimate, 1 ms apart: whether the NIS flag stands after each.
fn nis_flags(mon: &mut Monitor, c: &HealthConfig, values: &[f64], settled: bool) -> Vec<bool> {
    let est = EstimatorConfig::default();
    let (_, x, p, m) = exact();
    let start = mon.clock();
    values
        .iter()
        .enumerate()
        .map(|(k, nis)| {
            let o = Observation {
                now: start + k as f64 * 1e-3,
                nis: Some(*nis),
                settled,
                ..observation(&x, &p, &m)
            };
            mon.observe(&o, &est, c);
            mon.flags().contains(Flags::NIS)
        })
        .collect()
}

/// A window of 10 ms at 1 kHz: its mean is worth `2 tau / h - 1` = 19 samples.
fn windowed() -> HealthConfig {
    HealthConfig {
        nis_window_time: 0.01,
        ..cfg()
    }
}

#[test]
fn a_running_mean_of_high_nis_is_flagged_once_it_has_run_its_time() {
    let c = windowed();
    let mut mon = Monitor::new(&c);
    // The defaults measure the height too: four innovations.
    assert!(EstimatorConfig::default().use_height);
    let bound = Monitor::nis_bound(19.0, 4);
    for round in 0..2 {
        // Judged from the window's time on (the 11th value, 10 ms after the first).
        assert_eq!(
            nis_flags(&mut mon, &c, &[bound * 1.01; 12], true),
            {
                let mut v = vec![false; 10];
                v.extend([true, true]);
                v
            },
            "round {round}"
        );
        // Low values bring the mean back under the bound.
        assert!(
            !nis_flags(&mut mon, &c, &[0.0; 30], true)[29],
            "round {round}"
        );
        mon.reset();
    }
}

#[test]
fn nothing_counts_before_the_filter_has_settled() {
    let c = windowed();
    let mut mon = Monitor::new(&c);
    assert_eq!(nis_flags(&mut mon, &c, &[1e9; 30], false), vec![false; 30]);
    // Settled: the window starts then, not before.
    let flags = nis_flags(&mut mon, &c, &[1e9; 30], true);
    assert_eq!(flags.iter().position(|f| *f), Some(10));
}

#[test]
fn an_inconsistency_the_adaptation_absorbs_warns_and_one_at_its_ceiling_stops() {
    let est = EstimatorConfig::default();
    let c = windowed();
    let (_, x, p, m) = exact();
    let run = |saturated: bool| {
        let mut mon = Monitor::new(&c);
        (0..400)
            .filter_map(|k| {
                let o = Observation {
                    now: k as f64 * 1e-3,
                    nis: Some(1e3),
                    saturated,
                    scale: [3.0, 1.0],
                    ..observation(&x, &p, &m)
                };
                mon.observe(&o, &est, &c)
            })
            .next()
    };
    assert_eq!(run(false), None, "a warning only");
    let Some(Problem::Nis {
        saturated, scale, ..
    }) = run(true)
    else {
        panic!("no fault at the ceiling");
    };
    assert!(saturated);
    assert_eq!(scale, [3.0, 1.0]);
    let msg = run(true).unwrap().to_string();
    assert!(msg.contains("estimator.noise_scale_max"), "{msg}");
    assert!(msg.contains("x3.0"), "{msg}");
}
