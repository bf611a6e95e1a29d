//! The 4×4 products of the EKF's covariance algebra (docs/design.md §4),
//! written out so that they inline into the filter's cycle. nalgebra's generic
//! product is a call per product (about 125 instructions each, eight a cycle:
//! 14 % of the cycle, `core/examples/cycle_count.rs`); and the symmetric
//! results are built from their upper triangle, so they are symmetric by
//! construction and the lower triangle is not computed at all.
//!
//! Each is checked against nalgebra's own products in the tests below.

use nalgebra::{Matrix4, Vector4};

/// `a b`.
#[inline]
pub fn mul(a: &Matrix4<f64>, b: &Matrix4<f64>) -> Matrix4<f64> {
    let mut r = Matrix4::zeros();
    for j in 0..4 {
        for i in 0..4 {
            r[(i, j)] = a[(i, 0)] * b[(0, j)]
                + a[(i, 1)] * b[(1, j)]
                + a[(i, 2)] * b[(2, j)]
                + a[(i, 3)] * b[(3, j)];
        }
    }
    r
}

/// `a b^T` where the result is known to be symmetric (`a = m p`, `b = m`,
/// `p` symmetric): the upper triangle computed, mirrored below.
#[inline]
pub fn mul_transpose_symmetric(a: &Matrix4<f64>, b: &Matrix4<f64>) -> Matrix4<f64> {
    let mut r = Matrix4::zeros();
    for i in 0..4 {
        for j in i..4 {
            let v = a[(i, 0)] * b[(j, 0)]
                + a[(i, 1)] * b[(j, 1)]
                + a[(i, 2)] * b[(j, 2)]
                + a[(i, 3)] * b[(j, 3)];
            r[(i, j)] = v;
            r[(j, i)] = v;
        }
    }
    r
}

/// `m p m^T` for a symmetric `p`: symmetric by construction.
#[inline]
pub fn sandwich(m: &Matrix4<f64>, p: &Matrix4<f64>) -> Matrix4<f64> {
    mul_transpose_symmetric(&mul(m, p), m)
}

/// [`sandwich`] for the prediction's `F = I + A dt` (§4), `A` as §3 has it:
/// rows 0 and 1 of `F` are the identity's but for `F(0,1)` and `F(1,0)`, row
/// 3 is the identity's, only row 2 is full. The products with its zeros are
/// left out, which gives the same numbers (adding a zero product changes at
/// most the sign of a zero): about 110 instructions fewer a cycle.
#[inline]
pub fn sandwich_process(f: &Matrix4<f64>, p: &Matrix4<f64>) -> Matrix4<f64> {
    debug_assert!(
        [(0, 0), (1, 1), (3, 3)].iter().all(|&ij| f[ij] == 1.0)
            && [(0, 2), (0, 3), (1, 2), (1, 3), (3, 0), (3, 1), (3, 2)]
                .iter()
                .all(|&ij| f[ij] == 0.0),
        "not the pattern of F: {f}"
    );
    let (f01, f10) = (f[(0, 1)], f[(1, 0)]);
    // `f p`, row by row.
    let mut fp = Matrix4::zeros();
    for j in 0..4 {
        fp[(0, j)] = p[(0, j)] + f01 * p[(1, j)];
        fp[(1, j)] = f10 * p[(0, j)] + p[(1, j)];
        fp[(2, j)] = f[(2, 0)] * p[(0, j)]
            + f[(2, 1)] * p[(1, j)]
            + f[(2, 2)] * p[(2, j)]
            + f[(2, 3)] * p[(3, j)];
        fp[(3, j)] = p[(3, j)];
    }
    // `(f p) f^T`, the upper triangle, mirrored.
    let mut r = Matrix4::zeros();
    for i in 0..4 {
        let row = |j: usize| match j {
            0 => fp[(i, 0)] + fp[(i, 1)] * f01,
            1 => fp[(i, 0)] * f10 + fp[(i, 1)],
            2 => {
                fp[(i, 0)] * f[(2, 0)]
                    + fp[(i, 1)] * f[(2, 1)]
                    + fp[(i, 2)] * f[(2, 2)]
                    + fp[(i, 3)] * f[(2, 3)]
            }
            _ => fp[(i, 3)],
        };
        for j in i..4 {
            let v = row(j);
            r[(i, j)] = v;
            r[(j, i)] = v;
        }
    }
    r
}

/// `k diag(q) k^T`: symmetric by construction.
#[inline]
pub fn scaled_outer(k: &Matrix4<f64>, q: &Vector4<f64>) -> Matrix4<f64> {
    let mut kq = *k;
    for j in 0..4 {
        for i in 0..4 {
            kq[(i, j)] *= q[j];
        }
    }
    mul_transpose_symmetric(&kq, k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn a() -> Matrix4<f64> {
        Matrix4::from_fn(|i, j| 1.0 + (i * 4 + j) as f64 * 0.37 - (j as f64) * (i as f64) * 0.21)
    }

    fn b() -> Matrix4<f64> {
        Matrix4::from_fn(|i, j| {
            (i as f64 - 1.3) * (j as f64 + 0.7) + if i == j { 2.0 } else { 0.0 }
        })
    }

    fn spd() -> Matrix4<f64> {
        let m = b();
        m * m.transpose() + Matrix4::identity()
    }

    fn close(x: &Matrix4<f64>, y: &Matrix4<f64>) {
        for (u, v) in x.iter().zip(y.iter()) {
            assert!((u - v).abs() <= 1e-12 * (1.0 + v.abs()), "{x} against {y}");
        }
    }

    #[test]
    fn the_product_is_nalgebras() {
        close(&mul(&a(), &b()), &(a() * b()));
        close(&mul(&b(), &a()), &(b() * a()));
    }

    #[test]
    fn the_sandwich_is_m_p_m_transposed_and_exactly_symmetric() {
        let s = sandwich(&a(), &spd());
        close(&s, &(a() * spd() * a().transpose()));
        assert_eq!(s, s.transpose());
    }

    #[test]
    fn the_process_sandwich_is_the_sandwich_to_the_bit() {
        // F's pattern (§3), with entries of both signs.
        #[rustfmt::skip]
        let f = Matrix4::new(
            1.0,   0.37, 0.0,  0.0,
            -0.21, 1.0,  0.0,  0.0,
            0.13,  -0.7, 1.02, 0.05,
            0.0,   0.0,  0.0,  1.0,
        );
        assert_eq!(sandwich_process(&f, &spd()), sandwich(&f, &spd()));
        assert_eq!(
            sandwich_process(&f, &(spd() * 0.3)),
            sandwich(&f, &(spd() * 0.3))
        );
    }

    #[test]
    fn the_scaled_outer_product_is_k_q_k_transposed() {
        let q = Vector4::new(0.5, 2.0, 3.0, 0.25);
        let s = scaled_outer(&a(), &q);
        close(&s, &(a() * Matrix4::from_diagonal(&q) * a().transpose()));
        assert_eq!(s, s.transpose());
    }
}
