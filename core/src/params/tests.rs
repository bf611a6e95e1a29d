use super::*;

#[test]
fn every_default_round_trips_through_its_setter_and_passes_its_check() {
    let d = Config::default();
    d.validate().unwrap();
    for p in PARAMS {
        let mut c = d.clone();
        c.set(p.name, &p.get(&d))
            .unwrap_or_else(|e| panic!("{}: {e}", p.name));
        assert_eq!(c, d, "{}", p.name);
        assert_eq!(p.get(&d).kind(), p.kind, "{}", p.name);
    }
}

#[test]
fn names_are_unique_and_documented() {
    for (i, a) in PARAMS.iter().enumerate() {
        assert!(
            PARAMS[i + 1..].iter().all(|b| b.name != a.name),
            "{}",
            a.name
        );
        assert!(!a.doc().is_empty(), "{}", a.name);
    }
}

#[test]
fn a_type_change_is_refused_as_rcl_refuses_it() {
    let mut c = Config::default();
    let e = c
        .set("estimator.max_dt", &ParamValue::Integer(1))
        .unwrap_err();
    assert!(matches!(
        e,
        ParamError::WrongType {
            expected: ParamKind::Double,
            got: ParamKind::Integer,
            ..
        }
    ));
    assert_eq!(c, Config::default());
}

#[test]
fn an_approach_threshold_under_the_initialisation_force_is_refused() {
    let mut c = Config::default();
    c.approach.force_threshold = c.estimator.init_force;
    c.validate().unwrap();
    c.approach.force_threshold = c.estimator.init_force * 0.99;
    let e = c.validate().unwrap_err().to_string();
    assert!(
        e.contains("approach.force_threshold") && e.contains("init_force"),
        "{e}"
    );
}

#[test]
fn ranges_are_closed_and_bound_every_timeout() {
    let mut c = Config::default();
    c.set("timeouts.wrench", &ParamValue::Double(1.0)).unwrap();
    let e = c
        .set("timeouts.wrench", &ParamValue::Double(1.0 + 1e-9))
        .unwrap_err();
    assert!(matches!(e, ParamError::Invalid { .. }), "{e}");
    for name in [
        "timeouts.wrench",
        "timeouts.ee_pose",
        "timeouts.surface_pose",
    ] {
        let (_, hi) = find(name).unwrap().check.range().unwrap();
        assert!(hi.is_finite() && hi <= 5.0, "{name}");
    }
}

#[test]
fn the_edit_distance_is_levenshtein_s() {
    for (a, b, d) in [
        ("", "", 0),
        ("", "abc", 3),
        ("abc", "", 3),
        ("abc", "abc", 0),
        ("kitten", "sitting", 3),
        ("flaw", "lawn", 2),
        ("theta0", "theta_0", 1),
    ] {
        assert_eq!(levenshtein(a, b), d, "{a} / {b}");
        assert_eq!(levenshtein(b, a), d, "{b} / {a}");
    }
}

#[test]
fn an_unknown_name_is_told_the_nearest_declared_one_if_near() {
    let ParamError::Unknown { key, hint } = unknown("estimator.theta0") else {
        panic!("not Unknown")
    };
    assert_eq!(key, "estimator.theta0");
    assert_eq!(hint, " (did you mean 'estimator.theta_0'?)");
    let ParamError::Unknown { hint, .. } = unknown("zzzz") else {
        panic!("not Unknown")
    };
    assert_eq!(hint, "", "nothing is near");
    // A long name may be further off: a quarter of its length.
    let long = "estimator.process_noise_densityxyzw";
    assert_eq!(levenshtein(long, "estimator.process_noise_density"), 4);
    let ParamError::Unknown { hint, .. } = unknown(long) else {
        panic!("not Unknown")
    };
    assert_eq!(hint, " (did you mean 'estimator.process_noise_density'?)");
}
