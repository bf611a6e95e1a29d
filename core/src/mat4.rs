//! The 4×4 products of the EKF's covariance algebra (docs/design.md §4),
//! written out so that they inline into the filter's cycle. nalgebra's generic
//! product is a call per product (about 125 instructions each, eight a cycle:
//! 14 % of the cycle, `core/examples/cycle_count.rs`); and the symmetric
//! results are built from their upper triangle, so they are symmetric by
//! construction and the lower triangle is not computed at all. The products
//! with a Jacobian (`F`, `C`: `crate::model`'s patterns) leave out the
//! products with its zeros, about 230 instructions a cycle.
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

/// Where a 4×4 matrix may be nonzero, `[row][column]`.
pub type Pattern = [[bool; 4]; 4];

/// Every entry.
pub const FULL: Pattern = [[true; 4]; 4];

/// Zero outside `pattern`.
fn within(m: &Matrix4<f64>, pattern: &Pattern) -> bool {
    (0..16).all(|n| pattern[n / 4][n % 4] || m[(n / 4, n % 4)] == 0.0)
}

/// [`mul`] for an `a` zero outside `pa` and a `b` zero outside `pb`, the
/// patterns constants (so the products left out are known when it
/// compiles): the same numbers, as adding a zero product changes at most the
/// sign of a zero.
#[inline(always)]
pub fn mul_sparse(a: &Matrix4<f64>, pa: &Pattern, b: &Matrix4<f64>, pb: &Pattern) -> Matrix4<f64> {
    debug_assert!(within(a, pa) && within(b, pb), "{a} or {b} off its pattern");
    let mut r = Matrix4::zeros();
    for j in 0..4 {
        for i in 0..4 {
            // -0 is the neutral element of +: the first product is taken as it is.
            let mut v = -0.0;
            for k in 0..4 {
                if pa[i][k] && pb[k][j] {
                    v += a[(i, k)] * b[(k, j)];
                }
            }
            r[(i, j)] = v;
        }
    }
    r
}

/// [`mul_transpose_symmetric`] for a `b` zero outside `pb` (a constant), as
/// [`mul_sparse`].
#[inline(always)]
pub fn mul_transpose_symmetric_sparse(
    a: &Matrix4<f64>,
    b: &Matrix4<f64>,
    pb: &Pattern,
) -> Matrix4<f64> {
    debug_assert!(within(b, pb), "{b} off its pattern");
    let mut r = Matrix4::zeros();
    for i in 0..4 {
        for j in i..4 {
            let mut v = -0.0;
            for k in 0..4 {
                if pb[j][k] {
                    v += a[(i, k)] * b[(j, k)];
                }
            }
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

/// [`sandwich`] for an `m` zero outside `pattern` (a constant), as
/// [`mul_sparse`]: the prediction's `F P F^T` (§4).
#[inline(always)]
pub fn sandwich_sparse(m: &Matrix4<f64>, pattern: &Pattern, p: &Matrix4<f64>) -> Matrix4<f64> {
    mul_transpose_symmetric_sparse(&mul_sparse(m, pattern, p, &FULL), m, pattern)
}

/// `m + diag(d)`: the noise matrices of §4 added, their zeros not.
#[inline]
pub fn add_diagonal(m: &Matrix4<f64>, d: &Vector4<f64>) -> Matrix4<f64> {
    let mut r = *m;
    for i in 0..4 {
        r[(i, i)] += d[i];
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

    /// `m` with the entries outside `pattern` zeroed.
    fn masked(m: &Matrix4<f64>, pattern: &Pattern) -> Matrix4<f64> {
        Matrix4::from_fn(|i, j| if pattern[i][j] { m[(i, j)] } else { 0.0 })
    }

    #[test]
    fn the_sparse_products_are_the_dense_ones_to_the_bit() {
        #[rustfmt::skip]
        let pa = [
            [true,  false, true,  false],
            [true,  true,  true,  true],
            [false, false, true,  false],
            [true,  true,  false, false],
        ];
        let pb = [
            [true, true, false, false],
            [false, true, false, true],
            [true, true, true, true],
            [false, false, false, true],
        ];
        let (sa, sb) = (masked(&a(), &pa), masked(&b(), &pb));
        assert_eq!(mul_sparse(&sa, &pa, &sb, &pb), mul(&sa, &sb));
        assert_eq!(mul_sparse(&sa, &pa, &b(), &FULL), mul(&sa, &b()));
        assert_eq!(mul_sparse(&a(), &FULL, &sb, &pb), mul(&a(), &sb));
        let ap = mul(&sa, &spd());
        assert_eq!(
            mul_transpose_symmetric_sparse(&ap, &sa, &pa),
            mul_transpose_symmetric(&ap, &sa)
        );
        assert_eq!(sandwich_sparse(&sb, &pb, &spd()), sandwich(&sb, &spd()));
        assert!(within(&sa, &pa) && within(&a(), &FULL));
        assert!(!within(&a(), &pa) && !within(&sa, &pb), "off the pattern");
    }

    #[test]
    fn the_diagonal_is_added_as_a_diagonal_matrix() {
        let d = Vector4::new(0.5, -2.0, 3.0, 0.25);
        assert_eq!(add_diagonal(&a(), &d), a() + Matrix4::from_diagonal(&d));
    }

    #[test]
    fn the_scaled_outer_product_is_k_q_k_transposed() {
        let q = Vector4::new(0.5, 2.0, 3.0, 0.25);
        let s = scaled_outer(&a(), &q);
        close(&s, &(a() * Matrix4::from_diagonal(&q) * a().transpose()));
        assert_eq!(s, s.transpose());
    }
}
