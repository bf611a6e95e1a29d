//! The tool's weight from static readings in free space (docs/design.md
//! §11, "Tool mass and centre of mass"): linear least squares on the
//! gravity wrench of §2 over `N >= 3` orientations,
//!
//! ```text
//!   F_i   = m g_i + b_f                    g_i = R_s,i^T g  (sensor frame)
//!   tau_i = c x (m g_i) + b_tau = q x g_i + b_tau,   q = m c
//! ```
//!
//! `F_i`, `tau_i` the mean of `sign * raw` at orientation `i`. Both are
//! linear in their unknowns: `(m, b_f)` from the forces, `(q, b_tau)` from
//! the torques (`q x g = -[g]x q`), then `c = q / m`.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, Matrix6, SymmetricEigen, Vector3};

/// The mean reading held still at one orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticMean {
    /// Gravity in the sensor frame, `R_s^T g` [m/s^2].
    pub gravity: Vector3<f64>,
    /// Mean of `sign * raw` force [N] and torque [N m], sensor frame.
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
    /// Variance of the mean of one force / torque channel (the channels' average).
    pub var_force: f64,
    pub var_torque: f64,
}

/// What the gravity fit found, all in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityFit {
    /// Tool mass [kg] and its standard deviation.
    pub mass: f64,
    pub mass_std: f64,
    /// Centre of mass [m] and its covariance (meaningless when the mass is
    /// not significant: [`GravityFit::com_identified`]).
    pub com: Vector3<f64>,
    pub com_cov: Matrix3<f64>,
    /// `q = m c` [kg m], determined whatever the mass.
    pub moment: Vector3<f64>,
    /// The bias of the reading (what a tare removes), and its std per channel.
    pub bias_force: Vector3<f64>,
    pub bias_torque: Vector3<f64>,
    pub bias_std: [f64; 6],
    /// `chi2 / dof` of the force and torque residuals against the means'
    /// noise (about 1 when the model holds; the covariances are inflated by
    /// it when above 1).
    pub force_fit: f64,
    pub torque_fit: f64,
    /// The largest torque residual [N m].
    pub max_torque_residual: f64,
    /// The directions' spread: see [`spread`].
    pub spread: f64,
    /// Covariances of the force unknowns `(m, b_f)` and of the torque
    /// unknowns `(q, b_tau)`, `q = m c`.
    pub force_cov: Matrix4<f64>,
    pub torque_cov: Matrix6<f64>,
}

impl GravityFit {
    /// The covariance of the weight alone, `(m g, q x g)`, at gravity `g` in
    /// the sensor frame (force and torque taken as independent): what a
    /// bias measured there less this weight is off by, beyond its own noise.
    pub fn weight_covariance(&self, g: &Vector3<f64>) -> Matrix6<f64> {
        let mut c = Matrix6::zeros();
        c.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(g * g.transpose() * self.force_cov[(0, 0)]));
        let m = cross_matrix(g);
        let cov_q = self.torque_cov.fixed_view::<3, 3>(0, 0).into_owned();
        c.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(m * cov_q * m.transpose()));
        c
    }

    /// What this fit says `sign * raw` reads in free space where gravity in
    /// the sensor frame is `g`: `(m g + b_f, q x g + b_tau)` (the bias in
    /// the sign of the compensated wrench; with `q = m c`, so it holds
    /// whether or not the mass is significant).
    pub fn free_reading(&self, g: &Vector3<f64>) -> crate::types::Wrench {
        crate::types::Wrench::new(
            self.mass * g + self.bias_force,
            self.moment.cross(g) + self.bias_torque,
        )
    }

    /// The covariance of the weight and bias this fit subtracts from a
    /// reading where gravity in the sensor frame is `g`: `(m g + b_f,
    /// q x g + b_tau)`, `[fx fy fz tx ty tz]` (force and torque taken
    /// as independent). At the orientations of the fit it is much smaller
    /// than the bias's own: `m` and `b_f` are anti-correlated along the
    /// mean gravity direction.
    pub fn compensation_covariance(&self, g: &Vector3<f64>) -> Matrix6<f64> {
        let mut af = nalgebra::Matrix3x4::zeros();
        af.set_column(0, g);
        af.fixed_view_mut::<3, 3>(0, 1)
            .copy_from(&Matrix3::identity());
        let mut at = nalgebra::Matrix3x6::zeros();
        at.fixed_view_mut::<3, 3>(0, 0).copy_from(&cross_matrix(g));
        at.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        let mut c = Matrix6::zeros();
        c.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(af * self.force_cov * af.transpose()));
        c.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(at * self.torque_cov * at.transpose()));
        c
    }

    /// The mass is above three standard deviations: the centre of mass means something.
    pub fn com_identified(&self) -> bool {
        self.mass > 3.0 * self.mass_std
    }
}

/// Why the gravity fit refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GravityError {
    /// Fewer than three orientations.
    TooFew(usize),
    /// The gravity directions are (nearly) coplanar: [`spread`] below the minimum.
    Coplanar { spread: f64, min: f64 },
    /// Non-finite input, or a singular system.
    Singular,
}

impl std::fmt::Display for GravityError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GravityError::TooFew(n) => write!(f, "{n} orientations, at least 3 needed"),
            GravityError::Coplanar { spread, min } => write!(
                f,
                "the gravity directions are nearly coplanar (spread {spread:.3} < {min:.3}): \
                 rotate about two axes"
            ),
            GravityError::Singular => write!(f, "the gravity least squares is singular"),
        }
    }
}

/// How far the unit gravity directions `u_i` are from lying in one plane
/// through the origin: `sqrt(lambda_min)` of `(1/N) sum u_i u_i^T`, the RMS
/// distance of the directions from their best plane (0: coplanar, at most
/// `1/sqrt(3)`).
pub fn spread(directions: impl Iterator<Item = Vector3<f64>>) -> f64 {
    let mut m = Matrix3::zeros();
    let mut n = 0.0;
    for g in directions {
        let u = g / g.norm();
        m += u * u.transpose();
        n += 1.0;
    }
    if n == 0.0 {
        return 0.0;
    }
    let e = SymmetricEigen::new(m / n);
    e.eigenvalues.min().max(0.0).sqrt()
}

/// `q x g` as `M(g) q`.
fn cross_matrix(g: &Vector3<f64>) -> Matrix3<f64> {
    #[rustfmt::skip]
    let m = Matrix3::new(
        0.0,  g.z, -g.y,
        -g.z, 0.0,  g.x,
        g.y, -g.x,  0.0,
    );
    m
}

/// Ordinary least squares `y = A p`: the estimate, its covariance
/// `s^2 (A^T A)^-1` with `s^2 = var * max(1, chi2/dof)`, and `chi2/dof`.
fn ols(a: &DMatrix<f64>, y: &DVector<f64>, var: f64) -> Option<(DVector<f64>, DMatrix<f64>, f64)> {
    let ata = a.transpose() * a;
    let chol = ata.clone().cholesky()?;
    let p = chol.solve(&(a.transpose() * y));
    let r = y - a * &p;
    let dof = a.nrows().saturating_sub(a.ncols());
    let fit = if dof > 0 && var > 0.0 {
        r.norm_squared() / var / dof as f64
    } else {
        1.0
    };
    let cov = chol.inverse() * (var * fit.max(1.0));
    p.iter()
        .chain(cov.iter())
        .all(|x| x.is_finite())
        .then_some((p, cov, fit))
}

/// The fit of the module documentation; refused with fewer than three
/// orientations or a [`spread`] below `min_spread`.
pub fn fit_gravity(means: &[StaticMean], min_spread: f64) -> Result<GravityFit, GravityError> {
    let sp = check_means(means, min_spread)?;
    let n = means.len();
    let var_f = means.iter().map(|s| s.var_force).sum::<f64>() / n as f64;
    let var_t = means.iter().map(|s| s.var_torque).sum::<f64>() / n as f64;
    let (a, y) = force_system(means);
    let (pf, cf, force_fit) = ols(&a, &y, var_f).ok_or(GravityError::Singular)?;
    let (a, y) = torque_system(means);
    let (pt, ct, torque_fit) = ols(&a, &y, var_t).ok_or(GravityError::Singular)?;
    let r = &y - &a * &pt;
    let max_torque_residual = r.amax();
    let mass = pf[0];
    let var_m = cf[(0, 0)];
    let q = Vector3::new(pt[0], pt[1], pt[2]);
    let cov_q = ct.fixed_view::<3, 3>(0, 0).into_owned();
    let (com, com_cov) = centre_of_mass(&q, &cov_q, mass, var_m);
    Ok(GravityFit {
        mass,
        mass_std: var_m.sqrt(),
        com,
        com_cov,
        moment: q,
        bias_force: Vector3::new(pf[1], pf[2], pf[3]),
        bias_torque: Vector3::new(pt[3], pt[4], pt[5]),
        bias_std: [
            cf[(1, 1)].sqrt(),
            cf[(2, 2)].sqrt(),
            cf[(3, 3)].sqrt(),
            ct[(3, 3)].sqrt(),
            ct[(4, 4)].sqrt(),
            ct[(5, 5)].sqrt(),
        ],
        force_fit,
        torque_fit,
        max_torque_residual,
        spread: sp,
        force_cov: Matrix4::from_fn(|i, j| cf[(i, j)]),
        torque_cov: Matrix6::from_fn(|i, j| ct[(i, j)]),
    })
}

/// The means' [`spread`], refused with fewer than three, a non-finite or
/// zero gravity or reading, or a spread below `min_spread`.
fn check_means(means: &[StaticMean], min_spread: f64) -> Result<f64, GravityError> {
    let n = means.len();
    if n < 3 {
        return Err(GravityError::TooFew(n));
    }
    let finite = means.iter().all(|s| {
        s.gravity
            .iter()
            .chain(&s.force)
            .chain(&s.torque)
            .all(|x| x.is_finite())
            && s.gravity.norm() > 0.0
    });
    if !finite {
        return Err(GravityError::Singular);
    }
    let sp = spread(means.iter().map(|s| s.gravity));
    if sp.is_nan() || sp < min_spread {
        return Err(GravityError::Coplanar {
            spread: sp,
            min: min_spread,
        });
    }
    Ok(sp)
}

/// The forces' system `F_i = m g_i + b_f` as `y = A [m, b_f]`.
fn force_system(means: &[StaticMean]) -> (DMatrix<f64>, DVector<f64>) {
    let n = means.len();
    let mut a = DMatrix::zeros(3 * n, 4);
    let mut y = DVector::zeros(3 * n);
    for (i, s) in means.iter().enumerate() {
        for j in 0..3 {
            a[(3 * i + j, 0)] = s.gravity[j];
            a[(3 * i + j, 1 + j)] = 1.0;
            y[3 * i + j] = s.force[j];
        }
    }
    (a, y)
}

/// The torques' system `tau_i = q x g_i + b_tau` as `y = A [q, b_tau]`.
fn torque_system(means: &[StaticMean]) -> (DMatrix<f64>, DVector<f64>) {
    let n = means.len();
    let mut a = DMatrix::zeros(3 * n, 6);
    let mut y = DVector::zeros(3 * n);
    for (i, s) in means.iter().enumerate() {
        let m = cross_matrix(&s.gravity);
        for j in 0..3 {
            for k in 0..3 {
                a[(3 * i + j, k)] = m[(j, k)];
            }
            a[(3 * i + j, 3 + j)] = 1.0;
            y[3 * i + j] = s.torque[j];
        }
    }
    (a, y)
}

/// `c = q / m` and its covariance: `dc = dq / m - q dm / m^2` (q and m from
/// different channels, taken as independent); zero and infinite at `m = 0`.
fn centre_of_mass(
    q: &Vector3<f64>,
    cov_q: &Matrix3<f64>,
    mass: f64,
    var_m: f64,
) -> (Vector3<f64>, Matrix3<f64>) {
    if mass != 0.0 {
        (
            q / mass,
            cov_q / (mass * mass) + q * q.transpose() * (var_m / mass.powi(4)),
        )
    } else {
        (
            Vector3::zeros(),
            Matrix3::from_diagonal_element(f64::INFINITY),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};

    /// A deterministic normal sample (Box-Muller on an LCG).
    struct Lcg(u64);
    impl Lcg {
        fn uniform(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let (u, v) = (self.uniform(), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

    /// The sensor orientations: a start, two turns about its x axis and one about base y.
    fn orientations(beta: f64) -> Vec<Rotation3<f64>> {
        let r0 = Rotation3::from_euler_angles(0.3, 2.0, -0.4);
        let x = Unit::new_normalize(r0 * Vector3::x());
        vec![
            r0,
            Rotation3::from_axis_angle(&x, beta) * r0,
            Rotation3::from_axis_angle(&x, -beta) * r0,
            Rotation3::from_axis_angle(&Vector3::y_axis(), -beta) * r0,
        ]
    }

    fn means(
        rs: &[Rotation3<f64>],
        m: f64,
        c: Vector3<f64>,
        bf: Vector3<f64>,
        bt: Vector3<f64>,
        sd: (f64, f64),
        rng: &mut Lcg,
    ) -> Vec<StaticMean> {
        rs.iter()
            .map(|r| {
                let g = r.inverse() * G;
                let noise = |s: f64, rng: &mut Lcg| {
                    Vector3::new(rng.normal(), rng.normal(), rng.normal()) * s
                };
                StaticMean {
                    gravity: g,
                    force: m * g + bf + noise(sd.0, rng),
                    torque: c.cross(&(m * g)) + bt + noise(sd.1, rng),
                    var_force: sd.0 * sd.0,
                    var_torque: sd.1 * sd.1,
                }
            })
            .collect()
    }

    #[test]
    fn noise_free_readings_give_the_truth() {
        let (m, c) = (0.8, Vector3::new(0.05, -0.01, 0.02));
        let (bf, bt) = (Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.1, 0.02, -0.05));
        let mut rng = Lcg(1);
        let s = means(&orientations(0.35), m, c, bf, bt, (0.0, 0.0), &mut rng);
        let f = fit_gravity(&s, 0.05).unwrap();
        assert!((f.mass - m).abs() < 1e-9, "{f:?}");
        assert!((f.com - c).norm() < 1e-9, "{f:?}");
        assert!((f.bias_force - bf).norm() < 1e-9 && (f.bias_torque - bt).norm() < 1e-9);
        assert!(f.com_identified());
    }

    /// Over many noisy draws, the errors are of the size of the reported stds.
    #[test]
    fn the_reported_uncertainty_is_the_error() {
        let (m, c) = (0.5, Vector3::new(0.08, 0.0, -0.01));
        let (bf, bt) = (Vector3::new(0.3, 0.1, -4.0), Vector3::new(0.01, -0.2, 0.0));
        let mut rng = Lcg(7);
        let (mut z_m, mut z_c, mut n) = (0.0, 0.0, 0.0);
        for _ in 0..400 {
            let s = means(&orientations(0.35), m, c, bf, bt, (4e-3, 2e-4), &mut rng);
            let f = fit_gravity(&s, 0.05).unwrap();
            z_m += ((f.mass - m) / f.mass_std).powi(2);
            z_c += ((f.com.x - c.x) / f.com_cov[(0, 0)].sqrt()).powi(2);
            n += 1.0;
        }
        // The residual inflation makes the stds at least right, at most ~1.5x too large.
        let (rm, rc) = ((z_m / n).sqrt(), (z_c / n).sqrt());
        assert!((0.6..1.1).contains(&rm), "mass z rms {rm}");
        assert!((0.6..1.1).contains(&rc), "com z rms {rc}");
    }

    /// The compensation's spread over draws is what it reports, at the
    /// start orientation: far below the bias's own.
    #[test]
    fn the_compensation_covariance_is_its_spread() {
        let (m, c) = (0.5, Vector3::new(0.08, 0.0, -0.01));
        let z = Vector3::zeros();
        let rs = orientations(0.3);
        let g0 = rs[0].inverse() * G;
        let mut rng = Lcg(5);
        let (mut e2, mut var, mut b2) = (0.0, 0.0, 0.0);
        for _ in 0..400 {
            let s = means(&rs, m, c, z, z, (4e-3, 2e-4), &mut rng);
            let f = fit_gravity(&s, 0.05).unwrap();
            let e = f.mass * g0 + f.bias_force - m * g0;
            e2 += e.z * e.z;
            var += f.compensation_covariance(&g0)[(2, 2)];
            b2 += f.bias_std[2].powi(2);
        }
        let ratio = (e2 / var).sqrt();
        assert!((0.7..1.3).contains(&ratio), "{ratio}");
        assert!(var < 0.5 * b2, "{var} {b2}");
    }

    #[test]
    fn coplanar_directions_and_too_few_are_refused() {
        let r0 = Rotation3::from_euler_angles(0.0, 1.2, 0.0);
        // All turns about one axis perpendicular to gravity: coplanar directions.
        let rs: Vec<_> = [-0.4, 0.0, 0.4, 0.8]
            .iter()
            .map(|a| Rotation3::from_axis_angle(&Vector3::y_axis(), *a) * r0)
            .collect();
        let mut rng = Lcg(3);
        let z = Vector3::zeros();
        let s = means(&rs, 0.5, Vector3::x() * 0.05, z, z, (1e-3, 1e-4), &mut rng);
        assert!(matches!(
            fit_gravity(&s, 0.05),
            Err(GravityError::Coplanar { spread, .. }) if spread < 1e-9
        ));
        assert_eq!(fit_gravity(&s[..2], 0.05), Err(GravityError::TooFew(2)));
        let good = means(&orientations(0.35), 0.5, z, z, z, (0.0, 0.0), &mut rng);
        assert!(spread(good.iter().map(|s| s.gravity)) > 0.05);
        assert!(fit_gravity(&good, 0.05).is_ok());
    }

    #[test]
    fn no_tool_is_a_mass_within_its_noise() {
        let mut rng = Lcg(11);
        let z = Vector3::zeros();
        let s = means(&orientations(0.35), 0.0, z, z, z, (4e-3, 2e-4), &mut rng);
        let f = fit_gravity(&s, 0.05).unwrap();
        assert!(f.mass.abs() < 4.0 * f.mass_std, "{f:?}");
    }
}
