//! The grasp from held contacts (docs/design.md §11, "Grasp"): its rest
//! offset `theta_0`, its stiffness `K_s` (secant and tangent at the working
//! point when it stiffens) and a check of the sensor-to-grasp lever, from
//! the means of `P` plateaus held at different contact forces and heights.
//!
//! The model of a plateau (§2, §3; friction neglected, the tip on the
//! surface, the object of constant length `L`), with `y_e` and `theta_e`
//! from the kinematics (exact by comparison) and `tau_e`, `f_ey` measured:
//!
//! ```text
//!   theta_c = asin(y_e / L)                    (geometry: the tip on the surface)
//!   dx      = sqrt(L^2 - y_e^2)                (= L cos theta_c)
//!   d       = theta_c - theta_e + theta_0      (the deflection)
//!   f_ey    = s(d) / dx,   s(d) = k1 d + k3 d^3            (spring and statics)
//!   tau_e   = f_ey (dx + delta)                (moment balance; delta: a lever error)
//!   delta   = eps cos theta_e                  (the sensor eps further along the angle axis)
//! ```
//!
//! fitted by weighted least squares to the means of `tau_e` and `f_ey`
//! with their 2x2 covariance: unknowns `(k1, theta_0, k3, L, eps)`,
//! `k3 = 0` for a linear spring and `eps = 0` unless the lever is
//! checked. Each plateau has its own `theta_e`: with the hand turned
//! between plateaus, the deflection varies apart from the height, and a
//! wrong `L` (which a lever error otherwise hides in) no longer fits. `theta_c` thus comes from the height, with `L` learnt from the
//! moment balance (`tan theta_c = y_e / dx`, `dx = tau_e / f_ey`), never
//! from the spring or from a `K_s`: the spring is what is being measured.
//! Fitting the forces, not `tau_e` against a `theta_c` computed from each
//! plateau's noisy `dx`, leaves no error in the regressor to bias the
//! cubic. [`Plateau::geometry`] (that per-plateau `theta_c`) is the first guess.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

/// The means of one plateau held still in contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plateau {
    /// Means of `tau_e` [N m], `f_ey` [N], `y_e` [m], `theta_e` [rad].
    pub tau_e: f64,
    pub f_ey: f64,
    pub y_e: f64,
    pub theta_e: f64,
    /// Covariance of the means of `[tau_e, f_ey]`.
    pub cov: Matrix2<f64>,
    /// Variances of the means of `y_e` [m^2] and `theta_e` [rad^2]: the
    /// tag's jitter (the arm's kinematics are far better). Neglected, a
    /// 1 mm / 2 mrad tag at 20 Hz made `chi2` pick a stiffening spring and
    /// a lever error that were not there (`theta_0` 0.38 rad off).
    pub var_ye: f64,
    pub var_theta_e: f64,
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
    /// correction, 0 otherwise). The first guess of [`fit_grasp`].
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

/// The fit of the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspFit {
    pub theta_0: f64,
    pub theta_0_std: f64,
    /// `k1` [N m/rad] and `k3` [N m/rad^3] (0 for a linear fit).
    pub k1: f64,
    pub k3: f64,
    /// The object's length `L` [m].
    pub length: f64,
    pub length_std: f64,
    /// The lever error `delta` [m] (`dx` as measured minus true) at the
    /// working point and its std, when fitted.
    pub delta: Option<(f64, f64)>,
    /// The lever error `eps` along the angle axis [m] and its std, when
    /// fitted: the sensor is `eps` further along it than configured.
    pub lever: Option<(f64, f64)>,
    /// The cubic term was significant (beyond three standard deviations).
    pub stiffening: bool,
    /// The working point's deflection [rad]: at the plateau whose push
    /// `-f_ey` is nearest the working force.
    pub working_deflection: f64,
    /// That plateau's `(y_e, theta_e, -f_ey)`.
    pub working_point: (f64, f64, f64),
    /// `s(d_w) / d_w` and `s'(d_w)` with their stds [N m/rad].
    pub secant: f64,
    pub secant_std: f64,
    pub tangent: f64,
    pub tangent_std: f64,
    /// `chi2 / dof` of the fit (the covariance is inflated by it above 1).
    pub fit: f64,
    /// What the form was chosen on: `chi2 + EXTRA_PARAMETER * parameters`.
    pub score: f64,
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

/// The drop of `chi2` an extra parameter must bring to be kept: 9, the
/// square of three standard deviations (a significance test at 3 sigma).
pub const EXTRA_PARAMETER: f64 = 9.0;

/// The parameters `[k1, theta_0, k3, L, eps]`.
type Params = [f64; 5];
/// A fit: the parameters, the free ones' covariance, `chi2/dof`.
type Solution = (Params, DMatrix<f64>, f64);
/// Their typical sizes, for the finite differences.
const SCALE: Params = [0.1, 0.01, 0.1, 0.01, 0.001];

/// The module documentation's model: `(tau_e, f_ey)` at a plateau, `None`
/// where `L <= |y_e|`.
fn predict(p: &Params, pl: &Plateau) -> Option<(f64, f64)> {
    let [k1, theta_0, k3, l, eps] = *p;
    if l.is_nan() || l <= pl.y_e.abs() {
        return None;
    }
    let delta = eps * pl.theta_e.cos();
    let theta_c = (pl.y_e / l).asin();
    let dx = (l * l - pl.y_e * pl.y_e).sqrt();
    let d = theta_c - pl.theta_e + theta_0;
    let f = (k1 * d + k3 * d * d * d) / dx;
    Some((f * (dx + delta), f))
}

/// The whitened residuals `W (y - h(p))`, `y` the plateaus' `(tau_e, f_ey)`
/// stacked, `W = L^-1` for their covariance `C = L L^T`.
fn residuals(p: &Params, pls: &[Plateau], w: &DMatrix<f64>) -> Option<DVector<f64>> {
    let mut r = DVector::zeros(2 * pls.len());
    for (j, pl) in pls.iter().enumerate() {
        let (tau, f) = predict(p, pl)?;
        r[2 * j] = pl.tau_e - tau;
        r[2 * j + 1] = pl.f_ey - f;
    }
    Some(w * r)
}

/// The Jacobian of [`residuals`] in the `free` parameters at `p`, by central
/// differences (steps of `1e-6` times the parameter or its [`SCALE`]).
fn jacobian(p: &Params, pls: &[Plateau], w: &DMatrix<f64>, free: &[usize]) -> Option<DMatrix<f64>> {
    let mut j = DMatrix::zeros(2 * pls.len(), free.len());
    for (c, &k) in free.iter().enumerate() {
        let h = 1e-6 * p[k].abs().max(SCALE[k]);
        let (mut a, mut b) = (*p, *p);
        a[k] += h;
        b[k] -= h;
        // The residual is y - h(p): its derivative is -dh/dp.
        let col = (residuals(&b, pls, w)? - residuals(&a, pls, w)?) / (2.0 * h);
        j.set_column(c, &col);
    }
    Some(j)
}

/// The step of Levenberg-Marquardt with Marquardt's scaling: the solution
/// of `(A + lambda diag(A)) step = J^T r`, `A = J^T J`; `None` when singular.
fn damped_step(j: &DMatrix<f64>, r: &DVector<f64>, lambda: f64) -> Option<DVector<f64>> {
    let a = j.transpose() * j;
    let g = j.transpose() * r;
    let mut damped = a.clone();
    for i in 0..j.ncols() {
        damped[(i, i)] += lambda * a[(i, i)].max(1e-30);
    }
    damped.cholesky().map(|c| c.solve(&g))
}

/// The fit at `p` of cost `chi2`: `p`, the covariance `(J^T J)^-1` inflated
/// by `max(1, chi2/dof)`, and `chi2/dof`; `None` unless all are finite.
fn solution(
    p: Params,
    cost: f64,
    pls: &[Plateau],
    w: &DMatrix<f64>,
    free: &[usize],
) -> Option<Solution> {
    let j = jacobian(&p, pls, w, free)?;
    let inv = (j.transpose() * &j).cholesky()?.inverse();
    let dof = (2 * pls.len()).saturating_sub(free.len());
    let fit = if dof > 0 { cost / dof as f64 } else { 1.0 };
    let cov = inv * fit.max(1.0);
    (p.iter().all(|x| x.is_finite()) && cov.iter().all(|x| x.is_finite()) && fit.is_finite())
        .then_some((p, cov, fit))
}

/// The free parameters' estimate, covariance (inflated by `max(1, chi2/dof)`)
/// and `chi2/dof`, by Levenberg-Marquardt with central differences.
fn levenberg_marquardt(
    pls: &[Plateau],
    w: &DMatrix<f64>,
    p0: Params,
    free: &[usize],
) -> Option<Solution> {
    let mut p = p0;
    let mut r = residuals(&p, pls, w)?;
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let j = jacobian(&p, pls, w, free)?;
        let Some(step) = damped_step(&j, &r, lambda) else {
            lambda *= 10.0;
            continue;
        };
        let mut q = p;
        for (c, &k) in free.iter().enumerate() {
            q[k] += step[c];
        }
        match residuals(&q, pls, w) {
            Some(rq) if rq.norm_squared() <= cost => {
                let done = cost - rq.norm_squared() <= 1e-14 * (1.0 + cost);
                p = q;
                r = rq;
                cost = r.norm_squared();
                lambda = (lambda / 3.0).max(1e-12);
                if done {
                    break;
                }
            }
            _ => {
                lambda *= 4.0;
                if lambda > 1e12 {
                    break;
                }
            }
        }
    }
    solution(p, cost, pls, w, free)
}

/// The fit of the module documentation over `plateaus`; `common` the
/// covariance of an error of `(tau_e, f_ey)` shared by all of them (the
/// compensation's: bias and tool weight measured once, in free space); the
/// working point at the plateau whose push `-f_ey` is nearest
/// `working_force`. The form is chosen: linear or cubic (at least four
/// plateaus), and with `lever` the lever error `delta` may be fitted too;
/// an extra parameter is kept when it lowers `chi2` by more than
/// [`EXTRA_PARAMETER`] (a stiffening spring and a lever error both bend the
/// torque against the height, so they are chosen between by the fit).
pub fn fit_grasp(
    plateaus: &[Plateau],
    common: &Matrix2<f64>,
    working_force: f64,
    lever: bool,
) -> Result<GraspFit, GraspError> {
    fit_form(plateaus, common, working_force, lever, None)
}

/// [`fit_grasp`] in the form `force = (cubic, lever)` when given, else the form it chooses.
pub fn fit_form(
    plateaus: &[Plateau],
    common: &Matrix2<f64>,
    working_force: f64,
    lever: bool,
    force: Option<(bool, bool)>,
) -> Result<GraspFit, GraspError> {
    let geo = in_contact(plateaus)?;
    let p0 = first_guess(plateaus, &geo)?;
    let w = whitening(plateaus, common, &p0)?;
    let forms = forms(plateaus.len(), lever, force);
    let (score, free, (p, cov, fit)) = best_form(plateaus, &w, p0, forms)?;
    let stiffening = free.contains(&2);
    let lever = free.contains(&4);
    let var = |k: usize| {
        free.iter()
            .position(|&f| f == k)
            .map_or(0.0, |c| cov[(c, c)])
    };
    // The working point, and the stiffness there as functions of the parameters.
    let wp = working_plateau(plateaus, working_force)?;
    let std_of = |f: &dyn Fn(&Params) -> f64| propagated_std(&p, &free, &cov, f);
    let ks = secant(&wp, &p);
    if !(ks > 0.0 && p[0] > 0.0) {
        return Err(GraspError::NotASpring(ks.min(p[0])));
    }
    Ok(GraspFit {
        theta_0: p[1],
        theta_0_std: var(1).sqrt(),
        k1: p[0],
        k3: p[2],
        length: p[3],
        length_std: var(3).sqrt(),
        delta: lever.then(|| {
            let c = wp.theta_e.cos();
            (p[4] * c, var(4).sqrt() * c.abs())
        }),
        lever: lever.then(|| (p[4], var(4).sqrt())),
        stiffening,
        working_deflection: deflection(&wp, &p),
        working_point: (wp.y_e, wp.theta_e, -wp.f_ey),
        secant: ks,
        secant_std: std_of(&|q| secant(&wp, q)),
        tangent: tangent(&wp, &p),
        tangent_std: std_of(&|q| tangent(&wp, q)),
        fit,
        score,
    })
}

/// The plateaus' [`Plateau::geometry`], refused unless there are at least
/// three, all finite and all in the contact of design §2 (`f_ey < 0`,
/// `dx > 0`).
fn in_contact(plateaus: &[Plateau]) -> Result<Vec<Geometry>, GraspError> {
    let n = plateaus.len();
    if n < 3 {
        return Err(GraspError::TooFew(n));
    }
    let geo: Vec<Geometry> = plateaus.iter().map(|p| p.geometry(0.0)).collect();
    let finite = plateaus.iter().all(|p| {
        [p.tau_e, p.f_ey, p.y_e, p.theta_e]
            .iter()
            .all(|x| x.is_finite())
    });
    if !finite
        || plateaus
            .iter()
            .zip(&geo)
            .any(|(p, g)| !(p.f_ey < 0.0 && g.dx > 0.0))
    {
        return Err(GraspError::NotInContact);
    }
    Ok(geo)
}

/// The whitening `W = L^-1` of [`residuals`]: `C = L L^T` the covariance of
/// the stacked `(tau_e, f_ey)`, each plateau's own and the `common` one in
/// every pair of plateaus.
fn whitening(
    plateaus: &[Plateau],
    common: &Matrix2<f64>,
    p0: &Params,
) -> Result<DMatrix<f64>, GraspError> {
    let n = plateaus.len();
    let mut c = DMatrix::zeros(2 * n, 2 * n);
    for (j, pl) in plateaus.iter().enumerate() {
        let own = pl.cov + geometry_noise(p0, pl).ok_or(GraspError::Singular)?;
        for k in 0..n {
            let block = if j == k { own + common } else { *common };
            c.view_mut((2 * j, 2 * k), (2, 2)).copy_from(&block);
        }
    }
    c.cholesky()
        .and_then(|l| l.l().try_inverse())
        .ok_or(GraspError::Singular)
}

/// The noise of a plateau's `y_e` and `theta_e` mapped into its predicted
/// `(tau_e, f_ey)` at `p`: `J diag(var_ye, var_theta_e) J^T`, `J` by central
/// differences; `None` where [`predict`] is not defined.
fn geometry_noise(p: &Params, pl: &Plateau) -> Option<Matrix2<f64>> {
    let column = |dy: f64, dt: f64| -> Option<Vector2<f64>> {
        let at = |s: f64| {
            let q = Plateau {
                y_e: pl.y_e + s * dy,
                theta_e: pl.theta_e + s * dt,
                ..*pl
            };
            predict(p, &q).map(|(t, f)| Vector2::new(t, f))
        };
        Some((at(1.0)? - at(-1.0)?) / 2.0)
    };
    let (hy, ht) = (1e-6, 1e-6);
    let jy = column(hy, 0.0)? / hy;
    let jt = column(0.0, ht)? / ht;
    Some(jy * jy.transpose() * pl.var_ye + jt * jt.transpose() * pl.var_theta_e)
}

/// A first guess from the straight line `tau = a + b phi` (`k1 = b`,
/// `theta_0 = a / b`) and the mean length (weighted by `1 / var(dx)`);
/// refused when the deflections `phi` do not spread beyond their noise or
/// the slope is not positive.
fn first_guess(plateaus: &[Plateau], geo: &[Geometry]) -> Result<Params, GraspError> {
    let nf = plateaus.len() as f64;
    let mp = geo.iter().map(|g| g.phi).sum::<f64>() / nf;
    let mt = plateaus.iter().map(|p| p.tau_e).sum::<f64>() / nf;
    let sxx: f64 = geo.iter().map(|g| (g.phi - mp).powi(2)).sum();
    let sxy: f64 = geo
        .iter()
        .zip(plateaus)
        .map(|(g, p)| (g.phi - mp) * (p.tau_e - mt))
        .sum();
    let noise = geo.iter().map(|g| g.var_phi.sqrt()).fold(1e-6, f64::max);
    if sxx.sqrt() < 3.0 * noise {
        return Err(GraspError::NoSpread);
    }
    let b = sxy / sxx;
    if b <= 0.0 {
        return Err(GraspError::NotASpring(b));
    }
    let (lw, l) = geo
        .iter()
        .zip(plateaus)
        .fold((0.0, 0.0), |(sw, sl), (g, p)| {
            let wt = 1.0 / g.var_dx.max(1e-12);
            (sw + wt, sl + wt * g.dx.hypot(p.y_e))
        });
    Ok([b, (mt - b * mp) / b, 0.0, l / lw, 0.0])
}

/// The forms (their free parameters), simplest first: linear, cubic (at
/// least four plateaus), and with `lever` the same with the lever's error
/// `delta`; only the one `force = (cubic, lever)` names when given.
fn forms(n: usize, lever: bool, force: Option<(bool, bool)>) -> Vec<Vec<usize>> {
    let mut forms: Vec<Vec<usize>> = vec![vec![0, 1, 3]];
    if n >= 4 {
        forms.push(vec![0, 1, 2, 3]);
    }
    if lever {
        forms.push(vec![0, 1, 3, 4]);
        if n >= 4 {
            forms.push(vec![0, 1, 2, 3, 4]);
        }
    }
    if let Some(f) = force {
        forms.retain(|free| f == (free.contains(&2), free.contains(&4)));
    }
    forms
}

/// The chosen form's score (`chi2 + EXTRA_PARAMETER * parameters`), free
/// parameters and fit, each form started from the linear fit. An extra
/// parameter must lower chi2 by more than [`EXTRA_PARAMETER`]; of forms
/// with as many, the lower chi2 (the earlier on a tie: the configured
/// lever, the linear spring).
fn best_form(
    plateaus: &[Plateau],
    w: &DMatrix<f64>,
    p0: Params,
    forms: Vec<Vec<usize>>,
) -> Result<(f64, Vec<usize>, Solution), GraspError> {
    let n = plateaus.len();
    let linear = levenberg_marquardt(plateaus, w, p0, &[0, 1, 3]).ok_or(GraspError::Singular)?;
    let mut best: Option<(f64, Vec<usize>, Solution)> = None;
    for free in forms {
        let Some(sol) = fit_from(plateaus, w, &linear.0, &free) else {
            continue;
        };
        let dof = (2 * n).saturating_sub(free.len()).max(1);
        let score = sol.2 * dof as f64 + EXTRA_PARAMETER * free.len() as f64;
        if best.as_ref().is_none_or(|b| score < b.0 - 1e-9) {
            best = Some((score, free, sol));
        }
    }
    best.ok_or(GraspError::Singular)
}

/// Lever errors a form with `eps` free is also started from, in lengths of
/// the object: a lever error and the length trade against each other along
/// a valley of `chi2` with more than one minimum on some plateaus.
const LEVER_STARTS: [f64; 4] = [-0.5, -0.25, 0.25, 0.5];

/// The form `free` fitted from the linear fit `linear`; with the lever's
/// error free, also from the linear fits with that error held at each of
/// [`LEVER_STARTS`], the lowest `chi2` kept.
fn fit_from(
    plateaus: &[Plateau],
    w: &DMatrix<f64>,
    linear: &Params,
    free: &[usize],
) -> Option<Solution> {
    let mut best = levenberg_marquardt(plateaus, w, *linear, free);
    if !free.contains(&4) {
        return best;
    }
    for s in LEVER_STARTS {
        let mut p = *linear;
        p[4] = s * linear[3];
        let Some(held) = levenberg_marquardt(plateaus, w, p, &[0, 1, 3]) else {
            continue;
        };
        let Some(sol) = levenberg_marquardt(plateaus, w, held.0, free) else {
            continue;
        };
        if best.as_ref().is_none_or(|b| sol.2 < b.2 - 1e-12) {
            best = Some(sol);
        }
    }
    best
}

/// The working point: the plateau whose push `-f_ey` is nearest `working_force`.
fn working_plateau(plateaus: &[Plateau], working_force: f64) -> Result<Plateau, GraspError> {
    plateaus
        .iter()
        .min_by(|x, y| {
            let ex = (-x.f_ey - working_force).abs();
            let ey = (-y.f_ey - working_force).abs();
            ex.total_cmp(&ey)
        })
        .copied()
        .ok_or(GraspError::TooFew(0))
}

/// The deflection `d = asin(y_e / L) - theta_e + theta_0` at the working
/// plateau `wp` for the parameters `p`.
fn deflection(wp: &Plateau, p: &Params) -> f64 {
    (wp.y_e / p[3]).clamp(-1.0, 1.0).asin() - wp.theta_e + p[1]
}

/// The secant `s(d) / d = k1 + k3 d^2` at the working plateau.
fn secant(wp: &Plateau, p: &Params) -> f64 {
    p[0] + p[2] * deflection(wp, p).powi(2)
}

/// The tangent `s'(d) = k1 + 3 k3 d^2` at the working plateau.
fn tangent(wp: &Plateau, p: &Params) -> f64 {
    p[0] + 3.0 * p[2] * deflection(wp, p).powi(2)
}

/// The std of `f(p)` by first-order propagation of the `free` parameters'
/// covariance `cov`, the gradient by central differences.
fn propagated_std(
    p: &Params,
    free: &[usize],
    cov: &DMatrix<f64>,
    f: &dyn Fn(&Params) -> f64,
) -> f64 {
    let g = DVector::from_iterator(
        free.len(),
        free.iter().map(|&k| {
            let h = 1e-6 * p[k].abs().max(SCALE[k]);
            let (mut a, mut b) = (*p, *p);
            a[k] += h;
            b[k] -= h;
            (f(&a) - f(&b)) / (2.0 * h)
        }),
    );
    (g.transpose() * cov * g)[0].max(0.0).sqrt()
}

#[cfg(test)]
mod tests;
