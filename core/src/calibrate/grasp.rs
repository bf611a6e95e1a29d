//! The grasp from held contacts (docs/design.md §11, "Grasp"): its rest
//! offset `theta_0`, its stiffness `K_s` (secant and tangent at the working
//! point when it stiffens) and a check of the sensor-to-grasp lever, from
//! the means of `P` plateaus held at different contact forces.
//!
//! At each plateau (§2, §3; friction neglected, the tip on the surface):
//!
//! ```text
//!   dx      = tau_e / f_ey                     (moment balance, tau_e = dx f_cy)
//!   theta_c = atan2(y_e, dx)                   (geometry: y_e = dx tan theta_c)
//!   phi     = theta_c - theta_e                (so the deflection is d = phi + theta_0)
//!   tau_e   = s(phi + theta_0),   s(d) = k1 d + k3 d^3      (the spring)
//! ```
//!
//! `theta_c` comes from the height and the lever, never from the spring or
//! from `K_s`: the spring is what is being measured.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Vector2, Vector3};

/// The means of one plateau held still in contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plateau {
    /// Means of `tau_e` [N m], `f_ey` [N], `y_e` [m], `theta_e` [rad].
    pub tau_e: f64,
    pub f_ey: f64,
    pub y_e: f64,
    pub theta_e: f64,
    /// Covariance of the means of `[tau_e, f_ey]` (the kinematics' is neglected).
    pub cov: Matrix2<f64>,
}

/// `dx`, `theta_c`, `phi` of a plateau with their variances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub dx: f64,
    pub var_dx: f64,
    pub theta_c: f64,
    pub phi: f64,
    pub var_phi: f64,
    /// Covariance of `tau_e` and `phi`.
    pub cov_tau_phi: f64,
}

impl Plateau {
    /// The module documentation's first three lines, with first-order
    /// propagation of the means' noise; `lever` is added to `dx` (a
    /// correction from [`check_lever`], 0 otherwise).
    pub fn geometry(&self, lever: f64) -> Geometry {
        let (tau, f) = (self.tau_e, self.f_ey);
        // d(dx) = (d tau - dx d f) / f
        let j = Vector2::new(1.0 / f, -tau / (f * f));
        let dx = tau / f + lever;
        let var_dx = (j.transpose() * self.cov * j)[0];
        let r2 = dx * dx + self.y_e * self.y_e;
        // d theta_c / d dx = -y_e / (dx^2 + y_e^2)
        let g = -self.y_e / r2;
        let cov_tau_dx = (self.cov * j)[0];
        Geometry {
            dx,
            var_dx,
            theta_c: self.y_e.atan2(dx),
            phi: self.y_e.atan2(dx) - self.theta_e,
            var_phi: g * g * var_dx,
            cov_tau_phi: g * cov_tau_dx,
        }
    }
}

/// The spring and the rest offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringFit {
    pub theta_0: f64,
    pub theta_0_std: f64,
    /// `k1` [N m/rad] and `k3` [N m/rad^3] (0 for a linear fit).
    pub k1: f64,
    pub k3: f64,
    /// Covariance of `(k1, theta_0, k3)`.
    pub cov: Matrix3<f64>,
    /// The cubic term was significant (beyond three standard deviations).
    pub stiffening: bool,
    /// The working point's deflection [rad]: the plateau whose force is
    /// nearest the working force.
    pub working_deflection: f64,
    /// `s(d_w) / d_w` and `s'(d_w)` with their stds [N m/rad].
    pub secant: f64,
    pub secant_std: f64,
    pub tangent: f64,
    pub tangent_std: f64,
    /// `chi2 / dof` of the fit (the covariance is inflated by it above 1).
    pub fit: f64,
}

/// Why the grasp fit refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GraspError {
    /// Fewer plateaus than the fit needs (3).
    TooFew(usize),
    /// The plateaus' deflections do not differ enough to fit a slope.
    NoSpread,
    /// A plateau with no push (`f_ey >= 0`) or the tip ahead of the grasp
    /// point (`dx <= 0`): not the contact of design §2.
    NotInContact,
    /// The fitted stiffness is not positive: the torque does not follow the deflection.
    NotASpring(f64),
    Singular,
}

impl std::fmt::Display for GraspError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GraspError::TooFew(n) => write!(f, "{n} contact plateaus, at least 3 needed"),
            GraspError::NoSpread => write!(f, "the plateaus' deflections do not differ"),
            GraspError::NotInContact => {
                write!(
                    f,
                    "a plateau without the contact of design §2 (f_ey < 0, dx > 0)"
                )
            }
            GraspError::NotASpring(k) => {
                write!(f, "the torque does not follow the deflection (K_s {k:.4})")
            }
            GraspError::Singular => write!(f, "the grasp least squares is singular"),
        }
    }
}

/// `s(d)` and its derivatives in `(k1, theta_0, k3)` at `phi`.
fn model(p: &Vector3<f64>, phi: f64) -> (f64, Vector3<f64>) {
    let d = phi + p[1];
    let s = p[0] * d + p[2] * d * d * d;
    (s, Vector3::new(d, p[0] + 3.0 * p[2] * d * d, d * d * d))
}

/// Weighted Gauss-Newton on `tau_j = s(phi_j + theta_0)` with the effective
/// variance `var tau + s'^2 var phi - 2 s' cov(tau, phi)` (errors in both);
/// `cubic` false holds `k3 = 0`. The parameters, their covariance (inflated
/// by `max(1, chi2/dof)`), `chi2/dof`.
fn gauss_newton(
    g: &[(f64, Geometry, f64)],
    p0: Vector3<f64>,
    cubic: bool,
) -> Option<(Vector3<f64>, Matrix3<f64>, f64)> {
    let np = if cubic { 3 } else { 2 };
    let mut p = p0;
    let mut out = None;
    for _ in 0..50 {
        let mut a = DMatrix::zeros(g.len(), np);
        let mut r = DVector::zeros(g.len());
        for (i, (tau, geo, var_tau)) in g.iter().enumerate() {
            let (s, j) = model(&p, geo.phi);
            let slope = j[1];
            let var =
                (var_tau + slope * slope * geo.var_phi - 2.0 * slope * geo.cov_tau_phi).max(1e-30);
            let w = 1.0 / var.sqrt();
            for k in 0..np {
                a[(i, k)] = j[k] * w;
            }
            r[i] = (tau - s) * w;
        }
        let ata = a.transpose() * &a;
        let chol = ata.cholesky()?;
        let step = chol.solve(&(a.transpose() * &r));
        for k in 0..np {
            p[k] += step[k];
        }
        let dof = g.len().saturating_sub(np);
        let chi2 = r.norm_squared();
        let fit = if dof > 0 { chi2 / dof as f64 } else { 1.0 };
        let inv = chol.inverse() * fit.max(1.0);
        let mut cov = Matrix3::zeros();
        for i in 0..np {
            for j in 0..np {
                cov[(i, j)] = inv[(i, j)];
            }
        }
        out = Some((p, cov, fit));
        if step.amax() < 1e-12 * (1.0 + p.amax()) {
            break;
        }
    }
    out.filter(|(p, c, f)| p.iter().chain(c.iter()).all(|x| x.is_finite()) && f.is_finite())
}

/// The fit of the module documentation over `plateaus` (each with `lever`
/// added to its `dx`); the working point is the plateau whose push
/// `-f_ey` is nearest `working_force`. Cubic when the cubic term is
/// significant and there are at least four plateaus; linear otherwise.
pub fn fit_spring(
    plateaus: &[Plateau],
    lever: f64,
    working_force: f64,
) -> Result<SpringFit, GraspError> {
    let n = plateaus.len();
    if n < 3 {
        return Err(GraspError::TooFew(n));
    }
    let g: Vec<(f64, Geometry, f64)> = plateaus
        .iter()
        .map(|p| (p.tau_e, p.geometry(lever), p.cov[(0, 0)]))
        .collect();
    if plateaus.iter().zip(&g).any(|(p, (_, geo, _))| {
        !(p.f_ey < 0.0 && geo.dx > 0.0) || !(p.tau_e.is_finite() && p.y_e.is_finite())
    }) {
        return Err(GraspError::NotInContact);
    }
    // A first guess from the straight line tau = a + b phi (k1 = b, theta_0 = a / b).
    let (mp, mt) = g
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, geo, _)| (a + geo.phi, b + t));
    let (mp, mt) = (mp / n as f64, mt / n as f64);
    let sxx: f64 = g.iter().map(|(_, geo, _)| (geo.phi - mp).powi(2)).sum();
    let sxy: f64 = g.iter().map(|(t, geo, _)| (geo.phi - mp) * (t - mt)).sum();
    let spread_min = g
        .iter()
        .map(|(_, geo, _)| geo.var_phi.sqrt())
        .fold(1e-6, f64::max);
    if sxx.sqrt() < 3.0 * spread_min {
        return Err(GraspError::NoSpread);
    }
    let b = sxy / sxx;
    let a = mt - b * mp;
    if b <= 0.0 {
        return Err(GraspError::NotASpring(b));
    }
    let p0 = Vector3::new(b, a / b, 0.0);
    let linear = gauss_newton(&g, p0, false).ok_or(GraspError::Singular)?;
    let cubic = (n >= 4)
        .then(|| gauss_newton(&g, linear.0, true))
        .flatten()
        .filter(|(p, c, _)| p[2].abs() > 3.0 * c[(2, 2)].sqrt());
    let stiffening = cubic.is_some();
    let (p, cov, fit) = cubic.unwrap_or(linear);
    // The working point.
    let w = plateaus
        .iter()
        .zip(&g)
        .min_by(|x, y| {
            let dx = (-x.0.f_ey - working_force).abs();
            let dy = (-y.0.f_ey - working_force).abs();
            dx.total_cmp(&dy)
        })
        .map(|(_, (_, geo, _))| *geo)
        .ok_or(GraspError::TooFew(0))?;
    let d = w.phi + p[1];
    let secant = p[0] + p[2] * d * d;
    let tangent = p[0] + 3.0 * p[2] * d * d;
    if !(secant > 0.0 && p[0] > 0.0) {
        return Err(GraspError::NotASpring(secant.min(p[0])));
    }
    // Gradients in (k1, theta_0, k3) and in phi_w (its own noise).
    let var_of = |grad: Vector3<f64>, dphi: f64| {
        (grad.transpose() * cov * grad)[0] + dphi * dphi * w.var_phi
    };
    let secant_var = var_of(Vector3::new(1.0, 2.0 * p[2] * d, d * d), 2.0 * p[2] * d);
    let tangent_var = var_of(
        Vector3::new(1.0, 6.0 * p[2] * d, 3.0 * d * d),
        6.0 * p[2] * d,
    );
    Ok(SpringFit {
        theta_0: p[1],
        theta_0_std: cov[(1, 1)].sqrt(),
        k1: p[0],
        k3: p[2],
        cov,
        stiffening,
        working_deflection: d,
        secant,
        secant_std: secant_var.sqrt(),
        tangent,
        tangent_std: tangent_var.sqrt(),
        fit,
    })
}

/// The lever check: the object's length `L` is constant, so at every
/// plateau `(dx_true)^2 + y_e^2 = L^2`. A lever error moves the measured
/// `dx` by a constant `delta` (the torque error `delta x F` of a frictionless
/// contact, `F` along `n`, is `-f_ey delta`), and
///
/// ```text
///   dx^2 + y_e^2 = (L^2 - delta^2) + 2 delta dx
/// ```
///
/// is a straight line in `dx`: `delta` is half its slope. It is seen only
/// when the plateaus' `theta_c` differ (different heights), and only along
/// `t`: the lever along `n` never turns the torque in a contact pushing along `n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeverFit {
    /// Error of the measured `dx` [m] (`dx_measured = dx_true + delta`) and its std.
    pub delta: f64,
    pub delta_std: f64,
    /// The object's length `L` [m].
    pub length: f64,
}

/// The fit of [`LeverFit`]'s documentation, weighted by `var(dx^2) = 4 dx^2 var(dx)`;
/// `None` with fewer than three plateaus or no spread in `dx`.
pub fn check_lever(plateaus: &[Plateau]) -> Option<LeverFit> {
    if plateaus.len() < 3 {
        return None;
    }
    let rows: Vec<(f64, f64, f64)> = plateaus
        .iter()
        .map(|p| {
            let g = p.geometry(0.0);
            let r = g.dx * g.dx + p.y_e * p.y_e;
            (g.dx, r, (4.0 * g.dx * g.dx * g.var_dx).max(1e-30))
        })
        .collect();
    let mut a = DMatrix::zeros(rows.len(), 2);
    let mut y = DVector::zeros(rows.len());
    for (i, (dx, r, var)) in rows.iter().enumerate() {
        let w = 1.0 / var.sqrt();
        a[(i, 0)] = w;
        a[(i, 1)] = 2.0 * dx * w;
        y[i] = r * w;
    }
    let chol = (a.transpose() * &a).cholesky()?;
    let p = chol.solve(&(a.transpose() * &y));
    let res = &y - &a * &p;
    let dof = rows.len() - 2;
    let fit = res.norm_squared() / dof as f64;
    let cov = chol.inverse() * fit.max(1.0);
    let delta = p[1];
    let length = (p[0] + delta * delta).max(0.0).sqrt();
    let std = cov[(1, 1)].sqrt();
    (delta.is_finite() && std.is_finite()).then_some(LeverFit {
        delta,
        delta_std: std,
        length,
    })
}

#[cfg(test)]
mod tests {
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
                }
            })
            .collect()
    }

    const YS: [f64; 6] = [0.080, 0.076, 0.072, 0.068, 0.064, 0.060];

    #[test]
    fn a_linear_spring_is_found_exactly_without_noise() {
        let p = plateaus(0.12, &YS, 1.0, 0.08, 0.3, 0.0, 0.0, (0.0, 0.0), 1);
        let f = fit_spring(&p, 0.0, 1.25).unwrap();
        assert!((f.theta_0 - 0.08).abs() < 1e-9, "{f:?}");
        assert!((f.k1 - 0.3).abs() < 1e-9 && !f.stiffening, "{f:?}");
        assert!((f.secant - 0.3).abs() < 1e-9 && (f.tangent - 0.3).abs() < 1e-9);
    }

    #[test]
    fn a_stiffening_spring_gives_secant_and_tangent_at_the_working_point() {
        let (k1, k3) = (0.17, 0.51);
        let p = plateaus(0.12, &YS, 1.0, 0.05, k1, k3, 0.0, (1e-5, 1e-4), 2);
        let f = fit_spring(&p, 0.0, 1.25).unwrap();
        assert!(f.stiffening, "{f:?}");
        assert!((f.theta_0 - 0.05).abs() < 4.0 * f.theta_0_std, "{f:?}");
        let d = f.working_deflection;
        let (sec, tan) = (k1 + k3 * d * d, k1 + 3.0 * k3 * d * d);
        assert!((f.secant - sec).abs() < 4.0 * f.secant_std, "{f:?} {sec}");
        assert!((f.tangent - tan).abs() < 4.0 * f.tangent_std, "{f:?} {tan}");
        assert!(f.tangent > f.secant * 1.2, "stiffening: {f:?}");
    }

    /// Over many draws, |err| / std has an RMS near 1 for theta_0 and K_s.
    #[test]
    fn the_reported_uncertainty_is_the_error() {
        let (mut z0, mut zk, mut n) = (0.0, 0.0, 0.0);
        for seed in 0..300 {
            let p = plateaus(0.12, &YS, 1.0, 0.1, 0.3, 0.0, 0.0, (5e-4, 4e-3), seed);
            let f = fit_spring(&p, 0.0, 1.25).unwrap();
            z0 += ((f.theta_0 - 0.1) / f.theta_0_std).powi(2);
            zk += ((f.secant - 0.3) / f.secant_std).powi(2);
            n += 1.0;
        }
        let (r0, rk) = ((z0 / n).sqrt(), (zk / n).sqrt());
        assert!((0.6..1.3).contains(&r0), "theta_0 z rms {r0}");
        assert!((0.6..1.3).contains(&rk), "K_s z rms {rk}");
    }

    #[test]
    fn a_wrong_lever_is_found_and_its_correction_restores_theta_0() {
        let p = plateaus(0.12, &YS, 1.0, 0.05, 0.3, 0.0, 0.02, (1e-5, 1e-4), 3);
        let lf = check_lever(&p).unwrap();
        assert!(
            (lf.delta - 0.02).abs() < 3.0 * lf.delta_std + 1e-6,
            "{lf:?}"
        );
        assert!((lf.length - 0.12).abs() < 2e-3, "{lf:?}");
        let wrong = fit_spring(&p, 0.0, 1.25).unwrap();
        let right = fit_spring(&p, -lf.delta, 1.25).unwrap();
        assert!(
            (wrong.theta_0 - 0.05).abs() > 0.05,
            "the lever error biases: {wrong:?}"
        );
        assert!((right.theta_0 - 0.05).abs() < 0.01, "{right:?}");
        // The right lever: delta within its noise.
        let ok = plateaus(0.12, &YS, 1.0, 0.05, 0.3, 0.0, 0.0, (1e-5, 1e-4), 3);
        let lf = check_lever(&ok).unwrap();
        assert!(lf.delta.abs() < 3.0 * lf.delta_std + 1e-6, "{lf:?}");
    }

    #[test]
    fn no_spread_no_contact_and_too_few_are_refused() {
        let p = plateaus(0.12, &[0.07; 5], 1.0, 0.05, 0.3, 0.0, 0.0, (1e-4, 1e-3), 4);
        assert_eq!(fit_spring(&p, 0.0, 1.25), Err(GraspError::NoSpread));
        let p = plateaus(0.12, &YS, 1.0, 0.05, 0.3, 0.0, 0.0, (0.0, 0.0), 5);
        assert_eq!(fit_spring(&p[..2], 0.0, 1.25), Err(GraspError::TooFew(2)));
        let mut q = p.clone();
        q[1].f_ey = 0.1;
        assert_eq!(fit_spring(&q, 0.0, 1.25), Err(GraspError::NotInContact));
        // A torque against the deflection is not a spring.
        let mut r = p;
        for x in &mut r {
            x.tau_e = -x.tau_e * 0.0 + 0.01 * x.y_e;
        }
        assert!(fit_spring(&r, 0.0, 1.25).is_err());
    }
}
