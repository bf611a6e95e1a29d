//! Every Jacobian of the model against central finite differences (docs/design.md
//! §3), over many random valid states and inputs.

mod common;

use common::Rng;
use compliant_pivot_core::model::{self, Input, MeasurementForm, State};
use nalgebra::{Matrix3, Matrix4, Vector4};

/// A random state and input in the range the node works in.
fn random_case(rng: &mut Rng) -> (State, Input, f64) {
    let x = State::new(
        rng.range(0.1, 0.3),
        rng.range(-1.2, 1.2),
        rng.range(-5.0, -0.2),
        rng.range(0.05, 2.0),
    );
    let u = Input::new(
        rng.range(-0.1, 0.1),
        rng.range(-0.1, 0.1),
        rng.range(-0.05, 0.05),
    );
    let dx = rng.range(0.03, 0.15) * if rng.uniform() < 0.2 { -1.0 } else { 1.0 };
    (x, u, dx)
}

/// Central differences of `f(x)` where `dx = xe - xc` moves with `xc`.
fn fd_jacobian(f: impl Fn(&State, f64) -> Vector4<f64>, x: &State, dx: f64) -> Matrix4<f64> {
    let mut j = Matrix4::zeros();
    for i in 0..4 {
        let h = 1e-6 * x[i].abs().max(1e-2);
        let (mut xp, mut xm) = (*x, *x);
        xp[i] += h;
        xm[i] -= h;
        // dx = xe - xc: perturbing xc changes dx the other way.
        let (dxp, dxm) = if i == model::XC {
            (dx - h, dx + h)
        } else {
            (dx, dx)
        };
        j.set_column(i, &((f(&xp, dxp) - f(&xm, dxm)) / (2.0 * h)));
    }
    j
}

/// Largest relative mismatch between an analytic and a numeric Jacobian.
fn mismatch(analytic: &Matrix4<f64>, numeric: &Matrix4<f64>) -> f64 {
    analytic
        .iter()
        .zip(numeric.iter())
        .map(|(a, n)| (a - n).abs() / (1.0 + n.abs()))
        .fold(0.0, f64::max)
}

const TOL: f64 = 1e-5;
const CASES: usize = 2000;

#[test]
fn process_jacobian_matches_finite_differences() {
    let mut rng = Rng::new(7);
    for _ in 0..CASES {
        let (x, u, dx) = random_case(&mut rng);
        let a = model::process_jacobian(&x, &u, dx);
        let n = fd_jacobian(|x, dx| model::process(x, &u, dx), &x, dx);
        let m = mismatch(&a, &n);
        assert!(
            m < TOL,
            "A mismatch {m:e} at x={x:?} u={u:?} dx={dx}\nA={a}\nFD={n}"
        );
    }
}

/// The paper (and the authors' code) print `A(3,1) = (dx gamma - Ks ye_dot) / dx^3`.
/// The same check must reject it: this test proves the check can fail, and
/// that the correction is needed.
#[test]
fn the_papers_printed_a31_fails_the_check() {
    let mut rng = Rng::new(7);
    let mut rejected = 0;
    let mut worst: f64 = 0.0;
    for _ in 0..CASES {
        let (x, u, dx) = random_case(&mut rng);
        let mut a = model::process_jacobian(&x, &u, dx);
        let (th, fcy, ks) = (x[1], x[2], x[3]);
        let gamma = th.tan() * fcy * u[1] - ks * u[2];
        a[(2, 0)] = (dx * gamma - ks * u[1]) / dx.powi(3);
        let n = fd_jacobian(|x, dx| model::process(x, &u, dx), &x, dx);
        let m = mismatch(&a, &n);
        worst = worst.max(m);
        if m > TOL {
            rejected += 1;
        }
    }
    eprintln!(
        "paper's A(3,1): rejected in {rejected}/{CASES} cases, worst relative error {worst:.3e}"
    );
    // Only cases with ye_dot ~ 0 can slip through.
    assert!(
        rejected > CASES * 9 / 10,
        "only {rejected}/{CASES} rejected"
    );
}

#[test]
fn measurement_jacobians_match_finite_differences() {
    let mut rng = Rng::new(11);
    for form in [MeasurementForm::Ratio, MeasurementForm::Torque] {
        for _ in 0..CASES {
            let (x, _, dx) = random_case(&mut rng);
            let c = model::measurement_jacobian(&x, dx, form);
            let n = fd_jacobian(|x, dx| model::measurement(x, dx, form), &x, dx);
            let m = mismatch(&c, &n);
            assert!(
                m < TOL,
                "C ({form:?}) mismatch {m:e} at x={x:?} dx={dx}\nC={c}\nFD={n}"
            );
        }
    }
}

#[test]
fn task_jacobian_is_g_and_its_inverse_is_exact() {
    let mut rng = Rng::new(13);
    for _ in 0..CASES {
        let (x, u, dx) = random_case(&mut rng);
        let jt = model::task_jacobian(&x, dx);
        // Jt u are the first three rows of G(x) u; check by differentiating G in u.
        let g = model::process(&x, &u, dx);
        let mut numeric = Matrix3::zeros();
        for i in 0..3 {
            let h = 1e-6;
            let (mut up, mut um) = (u, u);
            up[i] += h;
            um[i] -= h;
            let d = (model::process(&x, &up, dx) - model::process(&x, &um, dx)) / (2.0 * h);
            numeric.set_column(i, &d.fixed_rows::<3>(0).into_owned());
        }
        let diff = (jt - numeric).abs().max() / (1.0 + numeric.abs().max());
        assert!(diff < TOL, "Jt mismatch {diff:e}\nJt={jt}\nFD={numeric}");
        assert!(((jt * u) - g.fixed_rows::<3>(0)).norm() < 1e-9 * (1.0 + g.norm()));
        let prod = jt * model::task_jacobian_inv(&x, dx);
        assert!(
            (prod - Matrix3::identity()).abs().max() < 1e-9,
            "Jt Jt^-1 = {prod}"
        );
    }
}
