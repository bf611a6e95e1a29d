//! The EKF of docs/design.md §4, step by step on known cases: the
//! initialisation formula, one prediction and one Kalman update against the
//! equations written out here (Joseph form, the Ks row held without
//! adaptation), and every guard at its boundary.

use compliant_pivot_core::ekf::{Ekf, EkfError, InitStatus, Initialiser, Skip};
use compliant_pivot_core::measurement::Planar;
use compliant_pivot_core::model::{self, Input, MeasurementForm, State};
use compliant_pivot_core::params::{Config, EstimatorConfig};
use nalgebra::{Matrix4, Vector4};

const EPS: f64 = 1e-12;

fn cfg() -> EstimatorConfig {
    Config::default().estimator
}

/// A measurement consistent with a bar in contact: `tau = dx fcy`.
fn meas() -> Planar {
    Planar {
        xe: 0.31,
        ye: 0.05,
        theta_e: 0.9,
        fey: -1.2,
        fex: 0.0,
        tau_e: -0.132,
    }
}

/// The old diagonal noise of one sample: what `Ekf::update` used before it
/// took the noise as an argument.
fn diagonal_noise(c: &EstimatorConfig) -> Matrix4<f64> {
    let q1 = match c.measurement_form {
        MeasurementForm::Ratio => c.measurement_variance[0],
        MeasurementForm::Torque => c.torque_variance,
    };
    let mv = &c.measurement_variance;
    Matrix4::from_diagonal(&Vector4::new(q1, mv[1], mv[2], c.height_variance))
}

/// A full noise: the diagonal one with a cross term between the wrench rows
/// (y1, fey) and one to the height row (which a missing height row drops).
fn full_noise(c: &EstimatorConfig) -> Matrix4<f64> {
    let mut q = diagonal_noise(c);
    let r02 = 0.4 * (q[(0, 0)] * q[(2, 2)]).sqrt();
    let r03 = 0.2 * (q[(0, 0)] * q[(3, 3)]).sqrt();
    q[(0, 2)] = r02;
    q[(2, 0)] = r02;
    q[(0, 3)] = r03;
    q[(3, 0)] = r03;
    q
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() <= EPS * (1.0 + b.abs())
}

#[test]
fn initialisation_solves_h_for_the_state() {
    let mut c = cfg();
    c.theta_0 = 0.02;
    let mut ekf = Ekf::new(c.clone());
    let m = meas();
    ekf.initialise(&m, &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
        .unwrap();
    let x = ekf.state();
    assert!(near(x[0], m.xe - m.tau_e / m.fey), "{x}");
    assert!(
        near(x[1], m.theta_e - c.theta_0 + m.tau_e / c.ks_initial),
        "{x}"
    );
    assert!(near(x[2], m.fey) && near(x[3], c.ks_initial), "{x}");
    assert_eq!(
        *ekf.covariance(),
        Matrix4::from_diagonal(&c.initial_covariance)
    );
}

/// `P0 = diag(initial_covariance) + J R J^T` with `J` the initialisation's
/// Jacobian in the update's rows `[y1, theta_e, f_ey, y_e]`, here by central
/// differences of the initialisation itself, in both measurement forms.
#[test]
fn initial_covariance_carries_the_measurements_noise() {
    for form in [MeasurementForm::Torque, MeasurementForm::Ratio] {
        let mut c = cfg();
        c.measurement_form = form;
        let m = meas();
        let y1 = match form {
            MeasurementForm::Torque => m.tau_e,
            MeasurementForm::Ratio => m.tau_e / m.fey,
        };
        // The measurement with row `k` moved by `d`.
        let moved = |k: usize, d: f64| {
            let mut p = m;
            match k {
                0 => {
                    p.tau_e = match form {
                        MeasurementForm::Torque => m.tau_e + d,
                        MeasurementForm::Ratio => (y1 + d) * m.fey,
                    }
                }
                1 => p.theta_e += d,
                2 => {
                    p.fey += d;
                    if form == MeasurementForm::Ratio {
                        p.tau_e = y1 * p.fey;
                    }
                }
                _ => p.ye += d,
            }
            let mut e = Ekf::new(c.clone());
            e.initialise(&p, &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
                .unwrap();
            *e.state()
        };
        let h = 1e-6;
        let j = Matrix4::from_fn(|i, k| (moved(k, h)[i] - moved(k, -h)[i]) / (2.0 * h));
        #[rustfmt::skip]
        let r = Matrix4::new(
            4e-4, 0.0,  2e-4, 0.0,
            0.0,  1e-6, 0.0,  0.0,
            2e-4, 0.0,  9e-3, 0.0,
            0.0,  0.0,  0.0,  1e-6,
        );
        let mut ekf = Ekf::new(c.clone());
        ekf.initialise(&m, &r, &nalgebra::Matrix4x6::zeros())
            .unwrap();
        let want = Matrix4::from_diagonal(&c.initial_covariance) + j * r * j.transpose();
        let got = ekf.covariance();
        assert!(
            (got - want).abs().max() < 1e-8 * (1.0 + want.abs().max()),
            "{form:?}: {got} vs {want}"
        );
        // The noise adds to the prior: x_c's variance grows by (R00 + ...)/f^2.
        assert!(
            got[(0, 0)] > c.initial_covariance[0] * 1.5,
            "{form:?}: {got}"
        );
    }
}

#[test]
fn initialisation_guards() {
    let c = cfg();
    // At the contact threshold exactly: accepted; just below: no contact.
    let mut ekf = Ekf::new(c.clone());
    let at = Planar {
        fey: -c.contact_force_min,
        tau_e: -0.01,
        ..meas()
    };
    assert!(
        ekf.initialise(&at, &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
            .is_ok()
    );
    let mut ekf = Ekf::new(c.clone());
    let below = Planar {
        fey: -0.9 * c.contact_force_min,
        ..at
    };
    assert_eq!(
        ekf.initialise(&below, &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros()),
        Err(Skip::NoContact)
    );
    assert!(!ekf.is_initialised());
    // A non-finite state is refused.
    let nan = Planar {
        xe: f64::NAN,
        ..meas()
    };
    assert_eq!(
        ekf.initialise(&nan, &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros()),
        Err(Skip::NoContact)
    );
    assert!(!ekf.is_initialised());
}

#[test]
fn a_new_tuning_clamps_ks_into_its_new_bounds() {
    let mut ekf = Ekf::new(cfg());
    ekf.initialise(&meas(), &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
        .unwrap();
    let mut c = cfg();
    c.ks_max = 0.1;
    c.ks_min = 0.05;
    ekf.set_config(c);
    assert_eq!(ekf.state()[3], 0.1);
}

#[test]
fn one_prediction_is_euler_with_f_equal_i_plus_a_dt() {
    let mut c = cfg();
    c.adapt_stiffness = true;
    let mut ekf = Ekf::new(c.clone());
    ekf.initialise(&meas(), &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
        .unwrap();
    let x0: State = *ekf.state();
    let p0 = *ekf.covariance();
    let u = Input::new(0.004, -0.003, 0.002);
    let (xe, dt) = (0.312, 0.002);
    ekf.predict(&u, xe, dt).unwrap();
    let dx = model::guard_dx(xe - x0[0], c.dx_min);
    let x1 = x0 + model::process(&x0, &u, dx) * dt;
    let f = Matrix4::identity() + model::process_jacobian(&x0, &u, dx) * dt;
    let q = c.process_noise_density;
    let r = Matrix4::from_diagonal(&Vector4::new(q[0], q[1], q[2], c.stiffness_noise_density)) * dt;
    let p1 = f * p0 * f.transpose() + r;
    for i in 0..4 {
        assert!(
            near(ekf.state()[i], x1[i]),
            "x[{i}]: {} vs {}",
            ekf.state()[i],
            x1[i]
        );
    }
    assert!(
        (ekf.covariance() - p1).norm() < EPS,
        "{}\nvs\n{p1}",
        ekf.covariance()
    );
}

fn expected_update(
    c: &EstimatorConfig,
    x: &State,
    p: &Matrix4<f64>,
    m: &Planar,
    q: &Matrix4<f64>,
) -> (State, Matrix4<f64>, f64) {
    let form = c.measurement_form;
    let dx = m.xe - x[0];
    let y1 = match form {
        MeasurementForm::Ratio => m.tau_e / m.fey,
        MeasurementForm::Torque => m.tau_e,
    };
    let y = Vector4::new(y1, m.theta_e - c.theta_0, m.fey, m.ye);
    let mut cm = model::measurement_jacobian(x, dx, form);
    let mut nu = y - model::measurement(x, dx, form);
    // The noise of the sample as given; a missing height row has unit
    // variance and no cross term.
    let mut q = *q;
    if !c.use_height {
        cm.row_mut(3).fill(0.0);
        nu[3] = 0.0;
        q.row_mut(3).fill(0.0);
        q.column_mut(3).fill(0.0);
        q[(3, 3)] = 1.0;
    }
    let s = cm * p * cm.transpose() + q;
    let s_inv = s.try_inverse().unwrap();
    let nis = (nu.transpose() * s_inv * nu)[0];
    let mut k = p * cm.transpose() * s_inv;
    if !c.adapt_stiffness {
        k.row_mut(3).fill(0.0);
    }
    let i_kc = Matrix4::identity() - k * cm;
    (
        x + k * nu,
        i_kc * p * i_kc.transpose() + k * q * k.transpose(),
        nis,
    )
}

#[test]
fn one_update_is_the_kalman_update_in_joseph_form() {
    // The noise is now the caller's: the old diagonal one, and a full one
    // (cross terms) in each configuration.
    for (adapt, form, height, full) in [
        (false, MeasurementForm::Ratio, false, false),
        (true, MeasurementForm::Ratio, false, false),
        (true, MeasurementForm::Torque, true, false),
        (false, MeasurementForm::Ratio, false, true),
        (true, MeasurementForm::Torque, true, true),
    ] {
        let mut c = cfg();
        c.adapt_stiffness = adapt;
        c.measurement_form = form;
        c.use_height = height;
        c.theta_0 = 0.01;
        let mut ekf = Ekf::new(c.clone());
        ekf.initialise(&meas(), &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
            .unwrap();
        let x0 = *ekf.state();
        let p0 = *ekf.covariance();
        // A measurement off the prior so the innovation is not zero.
        let m = Planar {
            xe: 0.315,
            ye: 0.052,
            theta_e: 0.93,
            fey: -1.25,
            fex: 0.0,
            tau_e: -0.14,
        };
        let q = if full {
            full_noise(&c)
        } else {
            diagonal_noise(&c)
        };
        let info = ekf.update(&m, &q, &nalgebra::Matrix4x6::zeros()).unwrap();
        assert_eq!(info.skipped, None);
        let (x1, p1, nis) = expected_update(&c, &x0, &p0, &m, &q);
        for i in 0..4 {
            assert!(
                near(ekf.state()[i], x1[i]),
                "{adapt} {form:?}: x[{i}] {} vs {}",
                ekf.state()[i],
                x1[i]
            );
        }
        assert!((ekf.covariance() - p1).norm() < 1e-10, "{adapt} {form:?}");
        assert!(near(info.nis, nis), "{} vs {nis}", info.nis);
        // The innovation's four rows and C P- C^T, for the adaptation.
        let dx = m.xe - x0[0];
        let mut cm = model::measurement_jacobian(&x0, dx, form);
        if !height {
            cm.row_mut(3).fill(0.0);
        }
        let predicted = cm * p0 * cm.transpose();
        for i in 0..3 {
            assert_eq!(info.nu[i], info.innovation[i]);
        }
        if !height {
            assert_eq!(info.nu[3], 0.0);
        } else {
            assert!(near(
                info.nu[3],
                m.ye - model::measurement(&x0, dx, form)[3]
            ));
        }
        let rel = (info.predicted - predicted).norm() / predicted.norm();
        assert!(rel < 1e-12, "predicted {rel:e}");
        assert_eq!(info.predicted, info.predicted.transpose());
        if !adapt {
            assert_eq!(ekf.state()[3], x0[3], "Ks held without adaptation");
        }
    }
}

#[test]
fn update_guards_at_their_boundaries() {
    let c = cfg();
    let init = || {
        let mut ekf = Ekf::new(c.clone());
        ekf.initialise(&meas(), &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
            .unwrap();
        ekf
    };
    let q = diagonal_noise(&c);
    let skipped = |m: &Planar| {
        init()
            .update(m, &q, &nalgebra::Matrix4x6::zeros())
            .unwrap()
            .skipped
    };
    assert!(matches!(
        init().predict(&Input::zeros(), 0.31, -0.001),
        Err(EkfError::BadStep(_))
    ));
    // |fey| exactly at the contact threshold is contact.
    let at = Planar {
        fey: -c.contact_force_min,
        ..meas()
    };
    assert_eq!(skipped(&at), None);
    let below = Planar {
        fey: -0.99 * c.contact_force_min,
        ..meas()
    };
    assert_eq!(skipped(&below), Some(Skip::NoContact));
    // |dx| exactly at dx_min is updated; below it is skipped.
    let ekf = init();
    let xc = ekf.state()[0];
    // Just above dx_min: updated. (Exactly at it is out of reach in floating
    // point: xe - xc steps over dx_min; docs/mutants.md lists the boundary.)
    let at = Planar {
        xe: xc + 1.0001 * c.dx_min,
        ..meas()
    };
    assert_eq!(skipped(&at), None);
    let close = Planar {
        xe: xc + 0.5 * c.dx_min,
        ..meas()
    };
    assert_eq!(skipped(&close), Some(Skip::NearSingularity));
    // The NIS gate: off at 0; a gate below the NIS skips, above applies.
    let m = Planar {
        tau_e: -0.2,
        ..meas()
    };
    let nis = init()
        .update(&m, &q, &nalgebra::Matrix4x6::zeros())
        .unwrap()
        .nis;
    assert!(nis > 0.0);
    for (gate, skipped) in [(0.0, false), (0.5 * nis, true), (2.0 * nis, false)] {
        let mut cg = c.clone();
        cg.nis_gate = gate;
        let mut ekf = Ekf::new(cg);
        ekf.initialise(&meas(), &Matrix4::zeros(), &nalgebra::Matrix4x6::zeros())
            .unwrap();
        let info = ekf.update(&m, &q, &nalgebra::Matrix4x6::zeros()).unwrap();
        assert_eq!(info.skipped.is_some(), skipped, "gate {gate}, nis {nis}");
    }
}

/// `(contact_force_min, init_force)` [N].
const F: (f64, f64) = (0.2, 0.5);

#[test]
fn the_initialiser_averages_consecutive_in_contact_samples() {
    let mut init = Initialiser::default();
    let a = meas();
    let b = Planar {
        xe: 0.33,
        ye: 0.07,
        theta_e: 1.0,
        fey: -1.4,
        fex: 0.3,
        tau_e: -0.2,
    };
    assert_eq!(
        init.add(&a, F, 3),
        InitStatus::Averaging { count: 1, of: 3 }
    );
    assert_eq!(
        init.add(&b, F, 3),
        InitStatus::Averaging { count: 2, of: 3 }
    );
    match init.add(&b, F, 3) {
        InitStatus::Ready(m) => {
            assert!(near(m.xe, (a.xe + 2.0 * b.xe) / 3.0));
            assert!(near(m.ye, (a.ye + 2.0 * b.ye) / 3.0));
            assert!(near(m.theta_e, (a.theta_e + 2.0 * b.theta_e) / 3.0));
            assert!(near(m.fey, (a.fey + 2.0 * b.fey) / 3.0));
            assert!(near(m.tau_e, (a.tau_e + 2.0 * b.tau_e) / 3.0));
        }
        other => panic!("{other:?}"),
    }
    // After a result it starts over; a sample at the contact force counts,
    // one below it restarts the count.
    let at = Planar { fey: -0.2, ..a };
    assert_eq!(
        init.add(&at, F, 3),
        InitStatus::Averaging { count: 1, of: 3 }
    );
    let below = Planar { fey: -0.19, ..a };
    assert_eq!(init.add(&below, F, 3), InitStatus::NoContact);
    assert_eq!(
        init.add(&a, F, 3),
        InitStatus::Averaging { count: 1, of: 3 }
    );
    // A full window whose mean force is below init_force is dropped; one at
    // it is taken, a light sample inside it included.
    let light = Planar { fey: -0.3, ..a };
    init.reset();
    for _ in 0..2 {
        init.add(&light, F, 3);
    }
    assert_eq!(init.add(&at, F, 3), InitStatus::NoContact);
    let strong = Planar { fey: -0.6, ..a };
    init.add(&light, F, 3);
    init.add(&strong, F, 3);
    assert!(matches!(init.add(&strong, F, 3), InitStatus::Ready(m) if near(m.fey, -0.5)));
    init.reset();
    assert_eq!(
        init.add(&a, F, 3),
        InitStatus::Averaging { count: 1, of: 3 }
    );
    // One sample is enough when one is asked.
    assert!(matches!(
        Initialiser::default().add(&a, F, 1),
        InitStatus::Ready(_)
    ));
}

/// A filter made sure by 20 s of a still contact, without process noise,
/// when the contact point moves 5 mm: every innovation stays within its
/// noise but their mean does not. With the bias test on (§4 "Fading
/// memory") `P` fades and the estimate follows the data in 3 s; with it off
/// (`bias_window_time` 0) it has moved a seventh of the way (a running
/// mean), and the fading never takes `P` past the prior.
#[test]
fn a_biased_innovation_mean_fades_an_overconfident_covariance() {
    let run = |window: f64| {
        let mut c = cfg();
        c.bias_window_time = window;
        c.process_noise_density = nalgebra::Vector3::zeros();
        c.stiffness_noise_density = 0.0;
        let q = diagonal_noise(&c);
        let mut e = Ekf::new(c.clone());
        let m = meas();
        let mut before = m;
        before.tau_e = m.tau_e + 0.005 * m.fey; // dx 5 mm longer: x_c 5 mm less
        e.initialise(&before, &q, &nalgebra::Matrix4x6::zeros())
            .unwrap();
        let step = |e: &mut Ekf, y: &Planar| {
            e.predict(&Input::zeros(), m.xe, 0.001).unwrap();
            let info = e.update(y, &q, &nalgebra::Matrix4x6::zeros()).unwrap();
            assert!(info.skipped.is_none());
            info.bias
        };
        for _ in 0..20_000 {
            step(&mut e, &before);
        }
        let x0 = e.state()[0];
        let (mut largest, mut bias) = (0.0f64, 0.0f64);
        for _ in 0..3000 {
            bias = bias.max(step(&mut e, &m));
            largest = largest.max(e.covariance()[(0, 0)]);
        }
        ((e.state()[0] - x0).abs(), largest, bias)
    };
    let (moved_off, p_off, bias_off) = run(0.0);
    let (moved_on, p_on, bias_on) = run(2.0);
    assert!(moved_off < 1.5e-3, "without the test: moved {moved_off}");
    assert!(moved_on > 4e-3, "with the test: moved {moved_on}");
    assert!(p_on > 10.0 * p_off, "P {p_on} against {p_off}");
    assert!(
        p_on <= cfg().initial_covariance[0],
        "P {p_on} passed the prior"
    );
    assert_eq!(bias_off, 0.0);
    assert!(
        bias_on > compliant_pivot_core::fading::BIAS_BOUND,
        "{bias_on}"
    );
}

/// The tare's bias (docs/design.md §4, "The bias the filter considers"):
/// it enters `P0` through the initialisation's map, and no number of
/// samples averages it away, since every sample carries the same one.
#[test]
fn a_considered_bias_enters_p0_and_is_never_averaged_away() {
    let mut c = cfg();
    c.measurement_form = MeasurementForm::Torque;
    c.use_height = false;
    c.process_noise_density = nalgebra::Vector3::zeros();
    c.adapt_stiffness = false;
    c.fade_time = 1e-3;
    c.bias_window_time = 0.0;
    let m = meas();
    // A torque bias of 0.005 N m seen one to one on the tau_e row.
    let pbb = 0.005f64.powi(2);
    let mut d = nalgebra::Matrix4x6::zeros();
    d[(0, 5)] = 1.0;
    let run = |d: &nalgebra::Matrix4x6<f64>| {
        let mut ekf = Ekf::new(c.clone());
        ekf.tared(&nalgebra::Matrix6::from_diagonal_element(pbb));
        ekf.initialise(&m, &Matrix4::zeros(), d).unwrap();
        let p0 = ekf.covariance()[(0, 0)];
        let q = diagonal_noise(&c);
        let u = Input::zeros();
        for _ in 0..5000 {
            ekf.predict(&u, m.xe, 1e-3).unwrap();
            ekf.update(&m, &q, d).unwrap();
        }
        (p0, ekf.covariance()[(0, 0)], *ekf.considered_bias())
    };
    let floor = pbb / (m.fey * m.fey);
    let (p0, p_end, bias) = run(&d);
    // x_c = xe - tau_e / f_ey: the bias moves it by b / f_ey.
    assert!((p0 - c.initial_covariance[0] - floor).abs() < 1e-12, "{p0}");
    assert!(p_end > 0.98 * floor, "{p_end} under the bias's {floor}");
    assert_eq!(bias.p_bb[(5, 5)], pbb, "the bias is never updated");
    // Without the bias considered the same samples collapse P.
    let (_, p_plain, _) = run(&nalgebra::Matrix4x6::zeros());
    assert!(p_plain < 0.1 * floor, "{p_plain}");
}
