//! MUSCL reconstruction to the pair midpoint (method.md §4): renormalised SPH gradients (S-7)
//! and slope limiters (S-8).

use crate::lanes::{Real, F4};
use crate::Mat2;

/// A slope limiter Lim(a, b) of (S-8), with a the particle's own slope (∇φ_i·d) and b the
/// centred difference φ_j − φ_i.
pub trait Limiter: Copy + Send + Sync {
    /// First-order reconstruction: the gradients are not needed and are not computed.
    const FIRST_ORDER: bool = false;
    fn lim(a: f64, b: f64) -> f64;
    /// `lim` of four lanes, each the scalar result to the bit.
    #[inline(always)]
    fn lim4(a: F4, b: F4) -> F4 {
        F4::from_fn(|k| Self::lim(a.0[k], b.0[k]))
    }
}

/// van Leer (1979): (ab + |ab|)/(a + b); the default for smooth flows.
#[derive(Clone, Copy, Debug, Default)]
pub struct VanLeer;
/// minmod (Roe 1986): 0 if ab ≤ 0, else sign(a) min(|a|, |b|); for impacts.
#[derive(Clone, Copy, Debug, Default)]
pub struct Minmod;
/// Unlimited: Lim(a, b) = a (smooth studies only).
#[derive(Clone, Copy, Debug, Default)]
pub struct Unlimited;
/// First order: φ_L = φ_i, φ_R = φ_j.
#[derive(Clone, Copy, Debug, Default)]
pub struct FirstOrder;

impl Limiter for VanLeer {
    #[inline]
    fn lim(a: f64, b: f64) -> f64 {
        let ab = a * b;
        if ab > 0.0 {
            2.0 * ab / (a + b)
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn lim4(a: F4, b: F4) -> F4 {
        let ab = a * b;
        ab.gt(F4::splat(0.0)).select(2.0 * ab / (a + b), F4::splat(0.0))
    }
}
impl Limiter for Minmod {
    #[inline]
    fn lim(a: f64, b: f64) -> f64 {
        if a * b <= 0.0 {
            0.0
        } else if a.abs() < b.abs() {
            a
        } else {
            b
        }
    }
}
impl Limiter for Unlimited {
    #[inline]
    fn lim(a: f64, _b: f64) -> f64 {
        a
    }
}
impl Limiter for FirstOrder {
    const FIRST_ORDER: bool = true;
    #[inline]
    fn lim(_a: f64, _b: f64) -> f64 {
        0.0
    }
}

/// Inverse of the renormalisation matrix B_i = Σ_j ω_j ∇W_ij ⊗ (x_j − x_i) (S-7a), or zero
/// (first order at this particle) when det B_i < 0.25 det B_ref or cond(B_i) > 1e3 (§4.1).
#[inline]
pub fn renormalisation_inverse(b: &Mat2, det_ref: f64) -> Mat2 {
    let det = b.determinant();
    if det.is_nan() || det <= 0.25 * det_ref {
        return Mat2::zeros();
    }
    // cond₂ of a 2×2 matrix from its Frobenius norm and determinant.
    let f2 = b.norm_squared();
    let disc = (f2 * f2 - 4.0 * det * det).max(0.0).sqrt();
    let cond = (f2 + disc) / (2.0 * det.abs());
    if cond > 1e3 {
        return Mat2::zeros();
    }
    Mat2::new(b[(1, 1)], -b[(0, 1)], -b[(1, 0)], b[(0, 0)]) / det
}

#[cfg(test)]
mod tests {
    use super::*;

    /// TVD-type properties: the limited slope lies between 0 and both arguments when they
    /// agree in sign (so φ_L stays between φ_i and φ_j), and is 0 at extrema.
    #[test]
    fn limiters_are_tvd() {
        let vals = [-2.0, -0.7, -1e-3, 0.0, 1e-3, 0.4, 1.0, 3.0];
        for &a in &vals {
            for &b in &vals {
                for l in [VanLeer::lim(a, b), Minmod::lim(a, b)] {
                    if a * b <= 0.0 {
                        assert_eq!(l, 0.0);
                    } else {
                        assert!(l * a > 0.0);
                        // |Lim| ≤ 2 min(|a|,|b|) keeps φ_L within [φ_i, φ_j] (factor ½ in S-8).
                        assert!(l.abs() <= 2.0 * a.abs().min(b.abs()) + 1e-15);
                    }
                }
                assert!(Minmod::lim(a, b).abs() <= a.abs().min(b.abs()));
            }
        }
        assert_eq!(VanLeer::lim(1.0, 1.0), 1.0);
        assert_eq!(Unlimited::lim(0.3, -5.0), 0.3);
    }

    #[test]
    fn renormalisation_rejects_degenerate() {
        let b = Mat2::new(1.0, 0.0, 0.0, 1.0);
        assert_eq!(renormalisation_inverse(&b, 1.0), Mat2::identity());
        assert_eq!(renormalisation_inverse(&(b * 0.4), 1.0), Mat2::zeros());
        let skew = Mat2::new(1.0, 0.0, 0.0, 1e-4) * 100.0;
        assert_eq!(renormalisation_inverse(&skew, 1.0), Mat2::zeros());
    }

    /// Each lane of lim4 is lim to the bit, for every limiter, at signed zeros, infinities and NaN.
    #[test]
    fn four_lanes_are_the_scalar_limiter() {
        fn check<L: Limiter>() {
            let vals = [-2.0, -0.7, -1e-3, -0.0, 0.0, 1e-300, 0.4, 3.0, f64::INFINITY, f64::NAN];
            for &a in &vals {
                for w in vals.chunks(4).chain([&vals[6..10]]) {
                    let b = F4::from_fn(|k| w[k % w.len()]);
                    let l = L::lim4(F4::splat(a), b);
                    for k in 0..4 {
                        assert!(crate::lanes::same_bits(l, k, L::lim(a, b.0[k])), "{a} {}", b.0[k]);
                    }
                }
            }
        }
        check::<VanLeer>();
        check::<Minmod>();
        check::<Unlimited>();
        check::<FirstOrder>();
    }
}
