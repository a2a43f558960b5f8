//! Smoothing kernels (method.md §1).
//!
//! A kernel is exposed through three radial functions — W(r), W'(r)/r and W''(r) — from which the
//! gradient (S-2) and the Hessian (S-3) follow. W'(r)/r is used instead of W'(r) because it is
//! regular at r = 0 and because ∇_i W_ij = (W'/r) x_ij needs no division by r.

use crate::lanes::{Real, F4};
use crate::{Mat2, Vec2};

/// A radial smoothing kernel in 2-D with compact support.
pub trait Kernel: Sync + Send {
    /// Smoothing length h.
    fn h(&self) -> f64;
    /// Support radius R (W = 0 for r ≥ R).
    fn support(&self) -> f64;
    /// W(r).
    fn w(&self, r: f64) -> f64;
    /// W'(r)/r, regular at r = 0.
    fn dw_over_r(&self, r: f64) -> f64;
    /// W''(r).
    fn d2w(&self, r: f64) -> f64;
    /// `dw_over_r` of four lanes, each the scalar result to the bit.
    #[inline(always)]
    fn dw_over_r4(&self, r: F4) -> F4 {
        r.map(|r| self.dw_over_r(r))
    }
    /// `w` of four lanes, each the scalar result to the bit.
    #[inline(always)]
    fn w4(&self, r: F4) -> F4 {
        r.map(|r| self.w(r))
    }

    /// ∇_i W(x_i − x_j) = (W'/r) x_ij (S-2). Points from i towards j because W' < 0.
    #[inline]
    fn grad(&self, x_ij: Vec2, r_ij: f64) -> Vec2 {
        x_ij * self.dw_over_r(r_ij)
    }

    /// Hessian of W with respect to x_i at x_ij (S-3):
    /// H = (W'/r) I + (W'' − W'/r) e eᵀ, with the e eᵀ term taken as 0 at r = 0.
    #[inline]
    fn hessian(&self, x_ij: Vec2, r_ij: f64) -> Mat2 {
        let f = self.dw_over_r(r_ij);
        if r_ij <= 0.0 {
            return Mat2::identity() * f;
        }
        let e = x_ij / r_ij;
        Mat2::identity() * f + (e * e.transpose()) * (self.d2w(r_ij) - f)
    }
}

/// Wendland C2 kernel in 2-D with support 2h (method.md §1.2, (S-1)–(S-3)):
/// W = α (1 − q/2)⁴ (2q + 1), α = 7/(4π h²), q = r/h.
#[derive(Clone, Copy, Debug)]
pub struct WendlandC2 {
    h: f64,
    alpha: f64,
    inv_h: f64,
}

impl WendlandC2 {
    pub fn new(h: f64) -> Self {
        assert!(h > 0.0, "smoothing length must be positive");
        Self { h, alpha: 7.0 / (4.0 * std::f64::consts::PI * h * h), inv_h: 1.0 / h }
    }
}

impl Kernel for WendlandC2 {
    #[inline]
    fn h(&self) -> f64 {
        self.h
    }
    #[inline]
    fn support(&self) -> f64 {
        2.0 * self.h
    }
    #[inline]
    fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let a = 1.0 - 0.5 * q;
        self.alpha * a * a * a * a * (2.0 * q + 1.0)
    }
    #[inline]
    fn dw_over_r(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let a = 1.0 - 0.5 * q;
        -5.0 * self.alpha * self.inv_h * self.inv_h * a * a * a
    }
    #[inline(always)]
    fn dw_over_r4(&self, r: F4) -> F4 {
        let q = r * self.inv_h;
        let a = 1.0 - 0.5 * q;
        // the scalar product is evaluated left to right, so its constant head is one f64
        let c = -5.0 * self.alpha * self.inv_h * self.inv_h;
        q.ge(F4::splat(2.0)).select(F4::splat(0.0), c * a * a * a)
    }
    #[inline(always)]
    fn w4(&self, r: F4) -> F4 {
        let q = r * self.inv_h;
        let a = 1.0 - 0.5 * q;
        q.ge(F4::splat(2.0)).select(F4::splat(0.0), self.alpha * a * a * a * a * (2.0 * q + 1.0))
    }
    #[inline]
    fn d2w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let a = 1.0 - 0.5 * q;
        -5.0 * self.alpha * self.inv_h * self.inv_h * a * a * (1.0 - 2.0 * q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫W dA = 1: midpoint rule on a lattice of spacing h/200 (quadrature error ~1e-6).
    #[test]
    fn normalisation() {
        let k = WendlandC2::new(0.7);
        let n = 600;
        let d = 2.0 * k.support() / n as f64;
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let x = -k.support() + (i as f64 + 0.5) * d;
                let y = -k.support() + (j as f64 + 0.5) * d;
                s += k.w((x * x + y * y).sqrt()) * d * d;
            }
        }
        assert!((s - 1.0).abs() < 1e-5, "∫W = {s}");
    }

    /// Gradient and Hessian against central differences (ε = 1e-6 h: truncation ~1e-12,
    /// round-off ~1e-10 relative to the kernel scale; 1e-6 relative is a safe bound).
    #[test]
    fn gradient_and_hessian_match_finite_differences() {
        let h = 0.3;
        let k = WendlandC2::new(h);
        let scale_g = k.w(0.0) / h;
        let scale_h = k.w(0.0) / (h * h);
        let eps = 1e-6 * h;
        for &(x, y) in &[(0.1, 0.05), (-0.2, 0.31), (0.45, -0.1), (0.02, 0.0), (0.0, -0.5)] {
            let p = Vec2::new(x, y);
            let wv = |p: Vec2| k.w(p.norm());
            let g = k.grad(p, p.norm());
            let hm = k.hessian(p, p.norm());
            for a in 0..2 {
                let mut e = Vec2::zeros();
                e[a] = eps;
                let fd = (wv(p + e) - wv(p - e)) / (2.0 * eps);
                assert!((fd - g[a]).abs() < 1e-6 * scale_g, "grad {a} at {p:?}: {fd} vs {}", g[a]);
                let gp = k.grad(p + e, (p + e).norm());
                let gm = k.grad(p - e, (p - e).norm());
                for b in 0..2 {
                    let fdh = (gp[b] - gm[b]) / (2.0 * eps);
                    assert!((fdh - hm[(b, a)]).abs() < 1e-6 * scale_h, "hess {b}{a} at {p:?}: {fdh} vs {}", hm[(b, a)]);
                }
            }
        }
        // H(0) = −(5α/h²) I
        let h0 = k.hessian(Vec2::zeros(), 0.0);
        let alpha = 7.0 / (4.0 * std::f64::consts::PI * h * h);
        assert!((h0[(0, 0)] + 5.0 * alpha / (h * h)).abs() < 1e-12 * scale_h);
        assert_eq!(h0[(0, 1)], 0.0);
        assert_eq!(k.w(2.0 * h), 0.0);
        assert_eq!(k.dw_over_r(2.0 * h + 1e-12), 0.0);
    }
}
