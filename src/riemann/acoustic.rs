//! Impedance-weighted linearised acoustic solver (PVRS), method.md §3.2.
//!
//! u* = (Z_L u_L + Z_R u_R + p_L − p_R)/(Z_L + Z_R)                      (S-6a)
//! p* = (Z_R p_L + Z_L p_R + Z_L Z_R κ (u_L − u_R))/(Z_L + Z_R)           (S-6b / S-6b')
//! with Z = ρc and κ = 1 (plain form) or κ = β/c̄, β = min(3 max(u_L − u_R, 0), c̄) — the
//! low-dissipation limiter of Zhang, Hu & Adams (2017, JCP 335, 605–620).
//!
//! Waves: two acoustic waves u ∓ c and the contact u*; no rarefaction fan is resolved.

use super::{solve4_with, Interface4, RiemannSolver, Side, Side4};
use crate::eos::Tait;
use crate::lanes::{Real, F4};

/// (S-6) with the Zhang–Hu–Adams 2017 limited dissipation (S-6b'), the default.
#[derive(Clone, Copy, Debug, Default)]
pub struct AcousticLimited;

/// (S-6) with the plain acoustic dissipation (S-6b): `riemann.dissipation = "full"`.
#[derive(Clone, Copy, Debug, Default)]
pub struct AcousticFull;

/// (S-6a, b) with dissipation factor κ, for one pair (f64) or four ([`F4`]), the same operations
/// in the same order.
#[inline(always)]
fn star_with<T: Real>(l: &Side<T>, r: &Side<T>, kappa: T) -> (T, T) {
    let zl = l.rho * l.c;
    let zr = r.rho * r.c;
    let inv = T::splat(1.0) / (zl + zr);
    let us = (zl * l.u + zr * r.u + (l.p - r.p)) * inv;
    let ps = (zr * l.p + zl * r.p + zl * zr * kappa * (l.u - r.u)) * inv;
    (us, ps)
}

impl RiemannSolver for AcousticLimited {
    #[inline]
    fn star(&self, l: &Side, r: &Side, _eos: &Tait) -> (f64, f64) {
        let cbar = 0.5 * (l.c + r.c);
        let beta = (3.0 * (l.u - r.u).max(0.0)).min(cbar);
        star_with(l, r, beta / cbar)
    }
    #[inline(always)]
    fn solve4(&self, l: &Side4, r: &Side4, sigma: F4, eos: &Tait) -> Interface4 {
        solve4_with(l, r, sigma, eos, |l, r| {
            let cbar = 0.5 * (l.c + r.c);
            let beta = (3.0 * (l.u - r.u).max(F4::splat(0.0))).min(cbar);
            star_with(l, r, beta / cbar)
        })
    }
}

impl RiemannSolver for AcousticFull {
    #[inline]
    fn star(&self, l: &Side, r: &Side, _eos: &Tait) -> (f64, f64) {
        star_with(l, r, 1.0)
    }
    #[inline(always)]
    fn solve4(&self, l: &Side4, r: &Side4, sigma: F4, eos: &Tait) -> Interface4 {
        solve4_with(l, r, sigma, eos, |l, r| star_with(l, r, F4::splat(1.0)))
    }
}
