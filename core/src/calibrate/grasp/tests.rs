//! The grasp fit on synthetic plateaus of known truth.
use super::*;

/// Plateaus of a bar of length `l` on the surface at heights `ys`, hand at
/// `theta_e`, spring `k1 d + k3 d^3`, rest offset `theta_0`, the lever off
/// by `delta` (measured `dx` = true + delta), noise `sd` on the means of
/// `tau_e` and `f_ey` (the `j`-th draw of a fixed sequence).
#[allow(clippy::too_many_arguments)]
fn plateaus(
    l: f64,
    ys: &[f64],
    theta_e: f64,
    theta_0: f64,
    k1: f64,
    k3: f64,
    delta: f64,
    sd: (f64, f64),
    seed: u64,
) -> Vec<Plateau> {
    let mut x = seed
        .wrapping_mul(2862933555777941757)
        .wrapping_add(3037000493);
    let mut normal = || {
        let mut u = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    ys.iter()
        .map(|&y| {
            let th = (y / l).asin();
            let dx = l * th.cos();
            let d = th - theta_e + theta_0;
            let tau = k1 * d + k3 * d * d * d;
            let f = tau / dx;
            // The torque the wrong lever reports: dx_meas f = (dx + delta) f.
            let tau_m = tau + delta * f;
            Plateau {
                tau_e: tau_m + sd.0 * normal(),
                f_ey: f + sd.1 * normal(),
                y_e: y,
                theta_e,
                cov: Matrix2::new(sd.0 * sd.0, 0.0, 0.0, sd.1 * sd.1),
                var_ye: 0.0,
                var_theta_e: 0.0,
            }
        })
        .collect()
}

const YS: [f64; 6] = [0.080, 0.076, 0.072, 0.068, 0.064, 0.060];
const Z: Matrix2<f64> = Matrix2::new(0.0, 0.0, 0.0, 0.0);

/// An offset common to every plateau, told as such, keeps the reported
/// uncertainty the error; untold, the fit is overconfident.
#[test]
fn a_common_offset_is_in_the_uncertainty_when_told() {
    let common = Matrix2::new(1.5e-3f64.powi(2), 0.0, 0.0, 8e-3f64.powi(2));
    let (mut told, mut untold, mut n) = (0.0, 0.0, 0.0);
    for seed in 0..200 {
        let mut p = plateaus(0.12, &YS, 1.0, 0.1, 0.3, 0.0, 0.0, (3e-4, 2e-3), seed);
        let mut x = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
        let mut u = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        // Uniform on [-a sqrt 3, a sqrt 3]: std a.
        let (ot, of) = (1.5e-3 * 3f64.sqrt() * u(), 8e-3 * 3f64.sqrt() * u());
        for pl in &mut p {
            pl.tau_e += ot;
            pl.f_ey += of;
        }
        let a = fit_grasp(&p, &common, 1.25, false).unwrap();
        let b = fit_grasp(&p, &Z, 1.25, false).unwrap();
        told += ((a.theta_0 - 0.1) / a.theta_0_std).powi(2);
        untold += ((b.theta_0 - 0.1) / b.theta_0_std).powi(2);
        n += 1.0;
    }
    let (told, untold) = ((told / n).sqrt(), (untold / n).sqrt());
    assert!((0.7..1.3).contains(&told), "told: z rms {told}");
    assert!(untold > 1.5, "untold: z rms {untold}");
}

#[test]
fn a_linear_spring_is_found_exactly_without_noise() {
    let p = plateaus(0.12, &YS, 1.0, 0.08, 0.3, 0.0, 0.0, (1e-9, 1e-8), 1);
    let f = fit_grasp(&p, &Z, 1.25, false).unwrap();
    assert!((f.theta_0 - 0.08).abs() < 1e-6, "{f:?}");
    assert!((f.k1 - 0.3).abs() < 1e-6 && !f.stiffening, "{f:?}");
    assert!((f.length - 0.12).abs() < 1e-7, "{f:?}");
    assert!((f.secant - 0.3).abs() < 1e-6 && (f.tangent - 0.3).abs() < 1e-6);
}

#[test]
fn a_stiffening_spring_gives_secant_and_tangent_at_the_working_point() {
    let (k1, k3) = (0.17, 0.51);
    let p = plateaus(0.12, &YS, 1.0, 0.05, k1, k3, 0.0, (1e-5, 1e-4), 2);
    let f = fit_grasp(&p, &Z, 1.25, false).unwrap();
    assert!(f.stiffening, "{f:?}");
    assert!((f.theta_0 - 0.05).abs() < 4.0 * f.theta_0_std, "{f:?}");
    let d = f.working_deflection;
    let (sec, tan) = (k1 + k3 * d * d, k1 + 3.0 * k3 * d * d);
    assert!((f.secant - sec).abs() < 4.0 * f.secant_std, "{f:?} {sec}");
    assert!((f.tangent - tan).abs() < 4.0 * f.tangent_std, "{f:?} {tan}");
    assert!(f.tangent > f.secant * 1.2, "stiffening: {f:?}");
    // A linear fit of the same data is refused by the significance test only
    // when the cubic is not significant: here it is.
    let lin = plateaus(0.12, &YS, 1.0, 0.05, k1, 0.0, 0.0, (1e-5, 1e-4), 2);
    assert!(!fit_grasp(&lin, &Z, 1.25, false).unwrap().stiffening);
}

/// Over many draws, |err| / std has an RMS near 1 for theta_0 and K_s.
#[test]
fn the_reported_uncertainty_is_the_error() {
    let (mut z0, mut zk, mut n) = (0.0, 0.0, 0.0);
    for seed in 0..300 {
        let p = plateaus(0.12, &YS, 1.0, 0.1, 0.3, 0.0, 0.0, (5e-4, 4e-3), seed);
        let f = fit_grasp(&p, &Z, 1.25, false).unwrap();
        z0 += ((f.theta_0 - 0.1) / f.theta_0_std).powi(2);
        zk += ((f.secant - 0.3) / f.secant_std).powi(2);
        n += 1.0;
    }
    let (r0, rk) = ((z0 / n).sqrt(), (zk / n).sqrt());
    assert!((0.7..1.3).contains(&r0), "theta_0 z rms {r0}");
    assert!((0.7..1.3).contains(&rk), "K_s z rms {rk}");
}

/// `n` unit normal draws of the sequence `seed` (as [`plateaus`] draws them).
fn normals(seed: u64, n: usize) -> Vec<f64> {
    plateaus(
        0.12,
        &vec![0.07; n],
        1.0,
        0.0,
        0.3,
        0.0,
        0.0,
        (1.0, 0.0),
        seed,
    )
    .iter()
    .map(|p| p.tau_e - plateaus(0.12, &[0.07], 1.0, 0.0, 0.3, 0.0, 0.0, (0.0, 0.0), 0)[0].tau_e)
    .collect()
}

/// The tag's jitter on the plateaus' heights and angles (0.3 mm, 0.6
/// mrad on a mean), told to the fit: its reported uncertainty is the
/// error; untold (taken as exact), it is overconfident.
#[test]
fn the_tags_noise_on_height_and_angle_is_in_the_uncertainty_when_told() {
    let (sy, st) = (3e-4, 6e-4);
    let rms_z = |told: bool| {
        let (mut z, mut n) = (0.0, 0.0);
        for seed in 0..200u64 {
            let mut p = plateaus(0.12, &YS, 1.0, 0.1, 0.3, 0.0, 0.0, (1e-4, 1e-3), seed);
            let e = normals(seed + 1000, 2 * p.len());
            for (k, pl) in p.iter_mut().enumerate() {
                pl.y_e += sy * e[2 * k];
                pl.theta_e += st * e[2 * k + 1];
                if told {
                    (pl.var_ye, pl.var_theta_e) = (sy * sy, st * st);
                }
            }
            let Ok(f) = fit_grasp(&p, &Z, 1.25, false) else {
                continue;
            };
            z += ((f.theta_0 - 0.1) / f.theta_0_std).powi(2);
            n += 1.0;
        }
        assert!(n > 150.0, "{n} fits");
        (z / n).sqrt()
    };
    let (told, untold) = (rms_z(true), rms_z(false));
    assert!((0.6..1.4).contains(&told), "told: theta_0 z rms {told}");
    assert!(untold > 1.8, "untold: theta_0 z rms {untold}");
}

#[test]
fn a_wrong_lever_is_found_and_fitting_it_restores_theta_0() {
    let p = plateaus(0.12, &YS, 1.0, 0.05, 0.3, 0.0, 0.02, (1e-5, 1e-4), 3);
    let with = fit_grasp(&p, &Z, 1.25, true).unwrap();
    let (delta, sd) = with.delta.unwrap();
    assert!((delta - 0.02).abs() < 3.0 * sd && sd < 0.005, "{with:?}");
    assert!(
        (with.theta_0 - 0.05).abs() < 3.0 * with.theta_0_std,
        "{with:?}"
    );
    let without = fit_grasp(&p, &Z, 1.25, false).unwrap();
    assert!(
        (without.theta_0 - 0.05).abs() > 3.0 * without.theta_0_std || without.fit > 10.0,
        "an untold lever error shows: {without:?}"
    );
    // The right lever: delta within its noise.
    let ok = plateaus(0.12, &YS, 1.0, 0.05, 0.3, 0.0, 0.0, (1e-5, 1e-4), 3);
    let chosen = fit_grasp(&ok, &Z, 1.25, true).unwrap();
    assert!(
        chosen.delta.is_none(),
        "the configured lever kept: {chosen:?}"
    );
    let forced = fit_form(&ok, &Z, 1.25, true, Some((false, true))).unwrap();
    let (delta, sd) = forced.delta.unwrap();
    assert!(delta.abs() < 3.0 * sd, "{delta} ± {sd}");
}

#[test]
fn no_spread_no_contact_and_too_few_are_refused() {
    let p = plateaus(0.12, &[0.07; 5], 1.0, 0.05, 0.3, 0.0, 0.0, (1e-4, 1e-3), 4);
    assert_eq!(fit_grasp(&p, &Z, 1.25, false), Err(GraspError::NoSpread));
    let p = plateaus(0.12, &YS, 1.0, 0.05, 0.3, 0.0, 0.0, (1e-6, 1e-5), 5);
    assert_eq!(
        fit_grasp(&p[..2], &Z, 1.25, false),
        Err(GraspError::TooFew(2))
    );
    let mut q = p.clone();
    q[1].f_ey = 0.1;
    assert_eq!(
        fit_grasp(&q, &Z, 1.25, false),
        Err(GraspError::NotInContact)
    );
    // The wrenches in the reverse order of the heights: the torque falls
    // as the deflection grows, which no spring does.
    let mut r = p.clone();
    for (x, y) in r.iter_mut().zip(p.iter().rev()) {
        x.tau_e = y.tau_e;
        x.f_ey = y.f_ey;
    }
    assert!(
        matches!(fit_grasp(&r, &Z, 1.25, false), Err(GraspError::NotASpring(k)) if k < 0.0),
        "{:?}",
        fit_grasp(&r, &Z, 1.25, false)
    );
}

/// Four pushes held at the hand angle 0.75 rad, then at 0.85 rad (the
/// motion's turn), with the sensor `eps` further along the angle axis than
/// told (`delta = eps cos theta_e` at each angle); the heights those pushes
/// take on a bar of 0.12 m, a linear spring 0.3 (`k3` added) and a rest
/// offset 0.05. The means' noise is the mock's over 1 s at 1 kHz.
fn two_angles(eps: f64, k3: f64, seed: u64) -> Vec<Plateau> {
    let (l, theta_0, k1, sd) = (0.12, 0.05, 0.3, (2.2e-4, 4e-3));
    let set = |theta_e: f64, s: u64| {
        // The heights of pushes about 0.4 ... 1.3 N: the deflections |d| 0.13 ... 0.43.
        let ys: Vec<f64> = [0.13, 0.23, 0.33, 0.43]
            .iter()
            .map(|d| l * (theta_e - theta_0 - d).sin())
            .collect();
        let delta = eps * f64::cos(theta_e);
        plateaus(l, &ys, theta_e, theta_0, k1, k3, delta, sd, s)
    };
    let mut p = set(0.75, seed);
    p.extend(set(0.85, seed + 7919));
    p
}

/// A lever error with a linear spring: at two hand angles it is found and
/// not taken for a stiffening spring, theta_0 within its std; at one angle
/// (as many plateaus) the same data leave the lever several times less
/// certain: the deflection there moves with the height alone.
#[test]
fn a_lever_error_at_two_hand_angles_is_not_taken_for_a_stiffening_spring() {
    for seed in 0..20 {
        let p = two_angles(0.05, 0.0, seed);
        let f = fit_grasp(&p, &Z, 1.25, true).unwrap();
        let (eps, sd) = f.lever.expect("the lever's error chosen");
        assert!(!f.stiffening, "seed {seed}: {f:?}");
        assert!(
            (eps - 0.05).abs() < 3.0 * sd && sd < 0.005,
            "seed {seed}: {f:?}"
        );
        assert!(
            (f.theta_0 - 0.05).abs() < 3.0 * f.theta_0_std,
            "seed {seed}: {f:?}"
        );
        assert!(
            (f.secant - 0.3).abs() < 3.0 * f.secant_std,
            "seed {seed}: {f:?}"
        );
        // delta is reported at the working point's angle.
        let (delta, _) = f.delta.unwrap();
        assert!((delta - eps * f.working_point.1.cos()).abs() < 1e-12);
    }
    let one_angle = |seed: u64| {
        let (l, ys): (f64, Vec<f64>) = (0.12, (0..8).map(|k| 0.0335 + 0.0045 * k as f64).collect());
        let p = plateaus(
            l,
            &ys,
            0.75,
            0.05,
            0.3,
            0.0,
            0.05 * 0.75f64.cos(),
            (2.2e-4, 4e-3),
            seed,
        );
        fit_form(&p, &Z, 1.25, true, Some((true, true)))
            .unwrap()
            .lever
            .unwrap()
            .1
    };
    let two = |seed: u64| {
        let p = two_angles(0.05, 0.0, seed);
        fit_form(&p, &Z, 1.25, true, Some((true, true)))
            .unwrap()
            .lever
            .unwrap()
            .1
    };
    let (sd1, sd2) = (one_angle(1), two(1));
    assert!(
        sd2 < sd1 / 3.0,
        "eps std with k3 free: one angle {sd1}, two {sd2}"
    );
}

/// A stiffening spring with the lever right, at two hand angles: the cubic
/// is chosen, the configured lever kept.
#[test]
fn a_stiffening_spring_at_two_hand_angles_is_not_taken_for_a_lever_error() {
    for seed in 0..20 {
        let p = two_angles(0.0, 0.9, seed);
        let f = fit_grasp(&p, &Z, 1.25, true).unwrap();
        assert!(f.stiffening && f.lever.is_none(), "seed {seed}: {f:?}");
        assert!(
            (f.theta_0 - 0.05).abs() < 3.0 * f.theta_0_std,
            "seed {seed}: {f:?}"
        );
    }
}

/// A plateau's geometry: `dx = tau_e / f_ey + lever`, `theta_c` the angle
/// of the height over it, `phi = theta_c - theta_e`; their variances and
/// `cov(tau_e, phi)` the means' covariance carried through the gradients,
/// which finite differences of the same geometry give.
#[test]
fn a_plateaus_geometry_carries_the_means_covariance_to_first_order() {
    let p = Plateau {
        tau_e: -0.06,
        f_ey: -0.5,
        y_e: 0.07,
        theta_e: 0.3,
        cov: Matrix2::new(4e-6, 1e-6, 1e-6, 9e-6),
        var_ye: 0.0,
        var_theta_e: 0.0,
    };
    let lever = 0.01;
    let g = p.geometry(lever);
    let dx = 0.12 + lever;
    assert!((g.dx - dx).abs() < 1e-15, "{}", g.dx);
    assert!(
        (g.theta_c - (0.07f64 / dx).atan()).abs() < 1e-15,
        "{}",
        g.theta_c
    );
    assert!((g.phi - (g.theta_c - 0.3)).abs() < 1e-15, "{}", g.phi);
    let h = 1e-7;
    let grad = |f: &dyn Fn(&Geometry) -> f64| {
        let at = |dt: f64, df: f64| {
            let q = Plateau {
                tau_e: p.tau_e + dt,
                f_ey: p.f_ey + df,
                ..p
            };
            f(&q.geometry(lever))
        };
        Vector2::new(
            (at(h, 0.0) - at(-h, 0.0)) / (2.0 * h),
            (at(0.0, h) - at(0.0, -h)) / (2.0 * h),
        )
    };
    let jdx = grad(&|g| g.dx);
    let jphi = grad(&|g| g.phi);
    let near = |name: &str, got: f64, want: f64| {
        assert!(
            (got - want).abs() <= 1e-6 * want.abs() && want != 0.0,
            "{name}: {got} vs {want}"
        );
    };
    near("var_dx", g.var_dx, (jdx.transpose() * p.cov * jdx)[0]);
    near("var_phi", g.var_phi, (jphi.transpose() * p.cov * jphi)[0]);
    near("cov_tau_phi", g.cov_tau_phi, (p.cov * jphi)[0]);
}

/// The model of a plateau, the module documentation's lines, and no
/// prediction where the object is not longer than the height (or its
/// length is not a number): the tip cannot be on the surface.
#[test]
fn the_plateau_model_is_the_documented_one_and_needs_a_length_beyond_the_height() {
    let pl = Plateau {
        tau_e: 0.0,
        f_ey: 0.0,
        y_e: 0.07,
        theta_e: 0.3,
        cov: Z,
        var_ye: 0.0,
        var_theta_e: 0.0,
    };
    let (k1, theta_0, k3, l, eps) = (0.3, 0.05, 2.0, 0.12, 0.01);
    let theta_c = (0.07f64 / l).asin();
    let dx = (l * l - 0.07 * 0.07f64).sqrt();
    let d = theta_c - 0.3 + theta_0;
    let f = (k1 * d + k3 * d * d * d) / dx;
    let tau = f * (dx + eps * 0.3f64.cos());
    let (t, g) = predict(&[k1, theta_0, k3, l, eps], &pl).expect("a length beyond the height");
    assert!(
        (t - tau).abs() < 1e-15 && (g - f).abs() < 1e-15,
        "{t} {g}: {tau} {f}"
    );
    for l in [0.07, 0.05, f64::NAN] {
        assert_eq!(predict(&[k1, theta_0, k3, l, eps], &pl), None, "L {l}");
    }
    let below = Plateau { y_e: -0.07, ..pl };
    assert_eq!(
        predict(&[k1, theta_0, k3, 0.07, eps], &below),
        None,
        "L = |y_e|"
    );
    assert!(predict(&[k1, theta_0, k3, 0.0701, eps], &below).is_some());
}

/// A fit is only told when every part of it is finite: its parameters,
/// their covariance and `chi2/dof` (a cost that is not a number gives none).
#[test]
fn a_solution_is_finite_in_every_part_or_none() {
    let p = plateaus(0.12, &YS, 1.0, 0.08, 0.3, 0.0, 0.0, (1e-4, 1e-3), 1);
    let w = DMatrix::identity(2 * p.len(), 2 * p.len()) * 1e3;
    let at = [0.3, 0.08, 0.0, 0.12, 0.0];
    let (q, cov, fit) = solution(at, 12.0, &p, &w, &[0, 1, 3]).expect("a finite fit");
    assert_eq!(q, at);
    assert_eq!(fit, 12.0 / 9.0);
    assert!(cov.iter().all(|x| x.is_finite()) && cov[(0, 0)] > 0.0);
    assert_eq!(solution(at, f64::NAN, &p, &w, &[0, 1, 3]), None);
    assert_eq!(solution(at, f64::INFINITY, &p, &w, &[0, 1, 3]), None);
}

/// Three plateaus are enough for the linear spring; the working point is
/// the plateau of the push nearest the working force (its push positive);
/// the lever's `delta` there is `eps cos theta_e`, its std so scaled.
#[test]
fn three_plateaus_fit_and_the_working_point_is_the_push_nearest_the_working_force() {
    let p = plateaus(0.12, &YS, 1.0, 0.08, 0.3, 0.0, 0.02, (1e-5, 1e-4), 7);
    let right = plateaus(0.12, &YS, 1.0, 0.08, 0.3, 0.0, 0.0, (1e-6, 1e-5), 7);
    let three = fit_grasp(&right[..3], &Z, 1.25, false).expect("three plateaus");
    assert!((three.k1 - 0.3).abs() < 1e-3, "{three:?}");
    // A working force among the pushes, nearest the third's.
    let wf = -p[2].f_ey + 1e-3;
    let f = fit_form(&p, &Z, wf, true, Some((false, true))).unwrap();
    let nearest = &p[2];
    assert!(p.iter().any(|q| -q.f_ey > wf) && p.iter().any(|q| -q.f_ey < wf));
    assert_eq!(
        f.working_point,
        (nearest.y_e, nearest.theta_e, -nearest.f_ey)
    );
    assert!(f.working_point.2 > 0.0);
    let d = (nearest.y_e / f.length).asin() - nearest.theta_e + f.theta_0;
    assert!((f.working_deflection - d).abs() < 1e-12, "{f:?}");
    // Its score: chi2 (chi2/dof over 12 - 4 degrees of freedom) and 9 a
    // parameter.
    let chi2 = f.fit * 8.0;
    assert!((f.score - (chi2 + 36.0)).abs() < 1e-9 * f.score, "{f:?}");
    assert!(chi2 > 1.0, "not a test: {chi2}");
    let (eps, eps_sd) = f.lever.unwrap();
    let (delta, delta_sd) = f.delta.unwrap();
    let c = nearest.theta_e.cos();
    assert!((delta - eps * c).abs() < 1e-15 && (delta_sd - eps_sd * c.abs()).abs() < 1e-15);
    assert!(
        eps_sd > 0.0 && (c.abs() - 1.0).abs() > 0.1,
        "not a test: {c}"
    );
}

/// The contact of design §2 needs both a push (`f_ey < 0`) and the tip
/// beyond the grasp point (`dx > 0`): either alone, or at zero, is refused.
#[test]
fn a_plateau_needs_both_a_push_and_the_tip_beyond_the_grasp() {
    let p = plateaus(0.12, &YS, 1.0, 0.05, 0.3, 0.0, 0.0, (1e-6, 1e-5), 5);
    assert!(fit_grasp(&p, &Z, 1.25, false).is_ok());
    assert!(p[1].f_ey < 0.0 && p[1].tau_e < 0.0);
    for (tau_e, f_ey) in [
        (-p[1].tau_e, p[1].f_ey),  // a push, the tip behind: dx < 0
        (-p[1].tau_e, -p[1].f_ey), // dx > 0, no push
        (0.0, p[1].f_ey),          // dx = 0
        (0.01, 0.0),               // no push at all (dx infinite)
    ] {
        let mut q = p.clone();
        q[1].tau_e = tau_e;
        q[1].f_ey = f_ey;
        assert_eq!(
            fit_grasp(&q, &Z, 1.25, false),
            Err(GraspError::NotInContact),
            "tau_e {tau_e}, f_ey {f_ey}"
        );
    }
}

/// The tag's noise on `y_e` and on `theta_e` reaches the predicted
/// `(tau_e, f_ey)` each through its own gradient: `J diag(var) J^T`.
#[test]
fn the_tags_noise_is_mapped_through_the_models_gradients() {
    let pl = Plateau {
        tau_e: 0.0,
        f_ey: 0.0,
        y_e: 0.07,
        theta_e: 0.3,
        cov: Z,
        var_ye: 0.0,
        var_theta_e: 0.0,
    };
    let p = [0.3, 0.05, 2.0, 0.12, 0.01];
    let h = 1e-7;
    let grad = |dy: f64, dt: f64| {
        let at = |s: f64| {
            let q = Plateau {
                y_e: pl.y_e + s * dy,
                theta_e: pl.theta_e + s * dt,
                ..pl
            };
            let (t, f) = predict(&p, &q).unwrap();
            Vector2::new(t, f)
        };
        (at(h) - at(-h)) / (2.0 * h)
    };
    for (var_ye, var_theta_e) in [(1e-6, 0.0), (0.0, 4e-6), (1e-6, 4e-6)] {
        let q = Plateau {
            var_ye,
            var_theta_e,
            ..pl
        };
        let (jy, jt) = (grad(1.0, 0.0), grad(0.0, 1.0));
        let want = jy * jy.transpose() * var_ye + jt * jt.transpose() * var_theta_e;
        let got = geometry_noise(&p, &q).unwrap();
        assert!(
            (got - want).norm() <= 1e-6 * want.norm() && want.norm() > 0.0,
            "{var_ye} {var_theta_e}: {got} vs {want}"
        );
    }
}

/// Without noise and with a linear spring, `tau_e = k1 (phi + theta_0)`
/// holds at every plateau: the first guess's line is the truth itself,
/// and the mean length the bar's.
#[test]
fn the_first_guess_is_the_line_through_exact_plateaus() {
    let p = plateaus(0.12, &YS, 1.0, 0.08, 0.3, 0.0, 0.0, (0.0, 0.0), 1);
    let geo = in_contact(&p).unwrap();
    let g = first_guess(&p, &geo).unwrap();
    for (k, want) in [0.3, 0.08, 0.0, 0.12, 0.0].into_iter().enumerate() {
        assert!((g[k] - want).abs() < 1e-9, "{k}: {g:?}");
    }
    // Lengths that differ, known to different precision: their mean
    // weighted by 1 / var(dx).
    let mut q = p.clone();
    for (j, pl) in q.iter_mut().enumerate() {
        pl.tau_e *= 1.0 + 0.01 * j as f64;
        pl.cov = Matrix2::new(1e-8 * (1 + j) as f64, 0.0, 0.0, 1e-6);
    }
    let geo = in_contact(&q).unwrap();
    let (sw, sl) = geo.iter().zip(&q).fold((0.0, 0.0), |(sw, sl), (g, pl)| {
        (sw + 1.0 / g.var_dx, sl + g.dx.hypot(pl.y_e) / g.var_dx)
    });
    let l = first_guess(&q, &geo).unwrap()[3];
    let plain = geo
        .iter()
        .zip(&q)
        .map(|(g, pl)| g.dx.hypot(pl.y_e))
        .sum::<f64>()
        / 6.0;
    assert!(
        (l - sl / sw).abs() < 1e-12 && (l - plain).abs() > 1e-5,
        "{l} {} {plain}",
        sl / sw
    );
}

/// The propagated std is `sqrt(g^T C g)`, `g` the gradient in the free
/// parameters by central differences of steps small beside each
/// parameter's size: exact for a linear term, near for a curved one.
#[test]
fn a_propagated_std_takes_the_gradient_over_small_steps() {
    let p = [0.3, 0.05, 0.0, 0.12, 0.0];
    let cov = DMatrix::from_diagonal(&DVector::from_vec(vec![1e-4, 1e-8]));
    // d/dk1 = 1, d/deps = 1000 at eps = 0.
    let f = |q: &Params| q[0] + (q[4] * 1e3).exp();
    let got = propagated_std(&p, &[0, 4], &cov, &f);
    let want = (1e-4f64 + 1e-8 * 1e6).sqrt();
    assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
}
