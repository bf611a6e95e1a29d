//! The sensor's bias as a consider parameter (docs/design.md §4, "The bias
//! the filter considers"): the error of the tare's mean and the drift since
//! it, which no measurement in contact tells from `x_c`, kept in the
//! covariance without being estimated (S. F. Schmidt's consider filter:
//! B. D. Tapley, B. E. Schutz and G. H. Born, "Statistical Orbit
//! Determination", 2004, §6.4).
//!
//! `b` is the bias left in the compensated wrench `[fx fy fz tx ty tz]`
//! (sensor frame), `D` its map into the measurement rows `[y1, theta_e,
//! f_ey, y_e]` at a sample (the same map as the noise's). With the state's
//! error `e = x_est - x`, a sample's innovation is `-C e + D b + v`; the
//! filter carries `P_xb = E[e b^T]` beside `P`, and `P_bb` grows by the drift's
//! density; `P_bb` is never updated: the bias stays as uncertain as the
//! tare and the time since it make it.

use nalgebra::{Matrix4, Matrix4x6, Matrix6};

/// `P_bb`, `P_xb` and the drift's density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsideredBias {
    /// Covariance of the bias left after the tare [N², N² m, (N m)²].
    pub p_bb: Matrix6<f64>,
    /// Cross-covariance of the state's error with it.
    pub p_xb: Matrix4x6<f64>,
    /// The drift's spectral density (per second).
    drift: Matrix6<f64>,
}

impl Default for ConsideredBias {
    fn default() -> Self {
        ConsideredBias {
            p_bb: Matrix6::zeros(),
            p_xb: Matrix4x6::zeros(),
            drift: Matrix6::zeros(),
        }
    }
}

/// `(M + M^T) / 2`.
fn sym6(m: &Matrix6<f64>) -> Matrix6<f64> {
    0.5 * (m + m.transpose())
}

impl ConsideredBias {
    /// The drift as a random walk whose std grows by `per_minute` = `[force
    /// N, torque N m]` on every axis in a minute.
    pub fn set_drift(&mut self, per_minute: &[f64; 2]) {
        let [f, t] = per_minute.map(|v| v * v / 60.0);
        self.drift = Matrix6::from_diagonal(&nalgebra::Vector6::new(f, f, f, t, t, t));
    }

    /// A tare ended: its mean's covariance is the bias's; the state is
    /// formed anew after it.
    pub fn tared(&mut self, mean_covariance: &Matrix6<f64>) {
        self.p_bb = sym6(mean_covariance);
        self.p_xb = Matrix4x6::zeros();
    }

    /// `dt` seconds of drift.
    pub fn drift(&mut self, dt: f64) {
        self.p_bb = sym6(&(self.p_bb + self.drift * dt));
    }

    /// The prediction `x+ = F x`: `P_xb+ = F P_xb`.
    pub fn predict(&mut self, f: &Matrix4<f64>) {
        self.p_xb = f * self.p_xb;
    }

    /// The state formed from a measurement through `j` (its error `j e_y`,
    /// `e_y = D b + v`): `P_xb = j D P_bb`; the term `j D P_bb D^T j^T` of `P0`.
    pub fn initialised(&mut self, j: &Matrix4<f64>, d: &Matrix4x6<f64>) -> Matrix4<f64> {
        let jd = j * d;
        self.p_xb = jd * self.p_bb;
        jd * self.p_bb * jd.transpose()
    }

    /// `(P_xb D^T, D P_bb D^T)`: the cross term and the bias's own of the
    /// innovation's covariance `S = C P C^T - C P_xb D^T - D P_bx C^T + D P_bb D^T + Q`.
    pub fn innovation_terms(&self, d: &Matrix4x6<f64>) -> (Matrix4<f64>, Matrix4<f64>) {
        (self.p_xb * d.transpose(), d * self.p_bb * d.transpose())
    }

    /// The update `x+ = x + K nu` with `i_kc = I - K C`, whose error is
    /// `e+ = i_kc e + K D b + K v`: the covariance's terms from the bias,
    /// `K D P_bb D^T K^T + i_kc P_xb D^T K^T` and its transpose, and the
    /// new cross-covariance `i_kc P_xb + K D P_bb` (exact for any `K`, as
    /// the Joseph form).
    pub fn corrected(
        &mut self,
        i_kc: &Matrix4<f64>,
        k: &Matrix4<f64>,
        d: &Matrix4x6<f64>,
    ) -> Matrix4<f64> {
        let kd = k * d;
        let cross = i_kc * self.p_xb * kd.transpose();
        let terms = kd * self.p_bb * kd.transpose() + cross + cross.transpose();
        self.p_xb = i_kc * self.p_xb + kd * self.p_bb;
        terms
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, Vector4};

    /// A torque bias on the torque row only, a scalar check of the Schmidt
    /// update against its closed form: `y = x + b + v`, one state.
    #[test]
    fn one_update_of_a_scalar_matches_the_closed_form() {
        let (p, pbb, r) = (4.0, 1.0, 2.0);
        let mut c = ConsideredBias::default();
        c.p_bb[(3, 3)] = pbb;
        let mut d = Matrix4x6::zeros();
        d[(0, 3)] = 1.0;
        let mut cm = Matrix4::zeros();
        cm[(0, 0)] = 1.0;
        let (xd, dbd) = c.innovation_terms(&d);
        assert_eq!((xd[(0, 0)], dbd[(0, 0)]), (0.0, pbb));
        let s = p + pbb + r;
        let k = p / s;
        let mut km = Matrix4::zeros();
        km[(0, 0)] = k;
        let i_kc = Matrix4::identity() - km * cm;
        let terms = c.corrected(&i_kc, &km, &d);
        // P+ = (1-k)^2 p + k^2 (pbb + r): the bias counted as noise once.
        let p_plus = (1.0 - k) * (1.0 - k) * p + k * k * r + terms[(0, 0)];
        assert!((p_plus - ((1.0 - k) * (1.0 - k) * p + k * k * (pbb + r))).abs() < 1e-12);
        // The state's error now carries k b.
        assert!((c.p_xb[(0, 3)] - k * pbb).abs() < 1e-12);
        // A second update sees the cross term: S2 = P+ - 2 P_xb + P_bb + R.
        let (xd, _) = c.innovation_terms(&d);
        assert!((xd[(0, 0)] - k * pbb).abs() < 1e-12);
    }

    /// With a cross-covariance standing (a second update), the terms and
    /// the new `P_xb` are those of the joint error `[e; b]` carried
    /// through `e+ = i_kc e + K D b` (the noise's `K R K^T` aside).
    #[test]
    fn the_terms_are_the_joint_errors_covariance_carried_through_the_update() {
        use nalgebra::{Matrix4x6, SMatrix};
        let p = Matrix4::new(
            4.0, 0.5, 0.2, 0.0, //
            0.5, 3.0, -0.3, 0.1, //
            0.2, -0.3, 2.0, 0.0, //
            0.0, 0.1, 0.0, 1.0,
        );
        let mut c = ConsideredBias {
            p_bb: Matrix6::from_diagonal(&nalgebra::Vector6::new(1.0, 2.0, 0.5, 0.3, 0.7, 0.2)),
            p_xb: Matrix4x6::from_fn(|i, j| 0.05 * (i as f64 + 1.0) - 0.03 * j as f64),
            ..Default::default()
        };
        let d = Matrix4x6::from_fn(|i, j| {
            if (i + j) % 3 == 0 {
                0.4 + 0.1 * i as f64
            } else {
                -0.2
            }
        });
        let k = Matrix4::from_fn(|i, j| {
            0.1 * (i as f64) - 0.05 * (j as f64) + if i == j { 0.3 } else { 0.0 }
        });
        let i_kc = Matrix4::from_fn(|i, j| {
            if i == j {
                0.6
            } else {
                0.02 * (i as f64 - j as f64)
            }
        });
        let (pxb0, pbb) = (c.p_xb, c.p_bb);
        let terms = c.corrected(&i_kc, &k, &d);
        let mut joint = SMatrix::<f64, 10, 10>::zeros();
        joint.fixed_view_mut::<4, 4>(0, 0).copy_from(&p);
        joint.fixed_view_mut::<4, 6>(0, 4).copy_from(&pxb0);
        joint
            .fixed_view_mut::<6, 4>(4, 0)
            .copy_from(&pxb0.transpose());
        joint.fixed_view_mut::<6, 6>(4, 4).copy_from(&pbb);
        let mut map = SMatrix::<f64, 4, 10>::zeros();
        map.fixed_view_mut::<4, 4>(0, 0).copy_from(&i_kc);
        map.fixed_view_mut::<4, 6>(0, 4).copy_from(&(k * d));
        let want = map * joint * map.transpose() - i_kc * p * i_kc.transpose();
        assert!((terms - want).abs().max() < 1e-12, "{terms} vs {want}");
        let cross = map * joint.fixed_view::<10, 6>(0, 4);
        assert!((c.p_xb - cross).abs().max() < 1e-12);
    }

    #[test]
    fn the_drift_grows_the_bias_and_the_tare_resets_it() {
        let mut c = ConsideredBias::default();
        c.set_drift(&[0.06, 0.006]);
        c.drift(30.0);
        // (0.06 N)^2 / 60 s * 30 s on each force axis, a tenth of it on torque.
        assert!((c.p_bb[(0, 0)] - 0.0018).abs() < 1e-15);
        assert!((c.p_bb[(5, 5)] - 1.8e-5).abs() < 1e-15);
        assert_eq!(c.p_bb[(0, 1)], 0.0);
        c.p_xb[(1, 2)] = 3.0;
        let tare = Matrix6::from_diagonal_element(1e-6);
        c.tared(&tare);
        assert_eq!(c.p_bb, tare);
        assert_eq!(c.p_xb, Matrix4x6::zeros());
    }

    #[test]
    fn the_initial_cross_covariance_is_the_initialisations_map_of_the_bias() {
        let mut c = ConsideredBias {
            p_bb: Matrix6::from_diagonal_element(2.0),
            ..Default::default()
        };
        let mut d = Matrix4x6::zeros();
        d[(0, 3)] = 1.0; // the torque row sees tz
        d[(2, 1)] = -1.0; // f_ey sees -fy
        let j = Matrix4::from_diagonal(&Vector4::new(-0.5, 1.0, 1.0, 0.0));
        let p0 = c.initialised(&j, &d);
        assert_eq!(c.p_xb[(0, 3)], -1.0);
        assert_eq!(c.p_xb[(2, 1)], -2.0);
        assert_eq!(p0[(0, 0)], 0.5);
        assert_eq!(p0[(2, 2)], 2.0);
        assert_eq!(p0[(0, 2)], 0.0);
        // The prediction carries it.
        let f = Matrix4::from_diagonal_element(2.0);
        c.predict(&f);
        assert_eq!(c.p_xb[(0, 3)], -2.0);
    }
}
