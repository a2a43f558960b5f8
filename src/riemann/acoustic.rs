//! Impedance-weighted linearised acoustic solver (PVRS), method.md §3.2.
//!
//! u* = (Z_L u_L + Z_R u_R + p_L − p_R)/(Z_L + Z_R)                      (S-6a)
//! p* = (Z_R p_L + Z_L p_R + Z_L Z_R κ (u_L − u_R))/(Z_L + Z_R)           (S-6b / S-6b')
//! with Z = ρc and κ = 1 (plain form) or κ = β/c̄, β = min(3 max(u_L − u_R, 0), c̄) — the
//! low-dissipation limiter of Zhang, Hu & Adams (2017, JCP 335, 605–620).
//!
//! Waves: two acoustic waves u ∓ c and the contact u*; no rarefaction fan is resolved.

use super::{RiemannSolver, Side};
use crate::eos::Tait;

/// (S-6) with the Zhang–Hu–Adams 2017 limited dissipation (S-6b'), the default.
#[derive(Clone, Copy, Debug, Default)]
pub struct AcousticLimited;

/// (S-6) with the plain acoustic dissipation (S-6b): `riemann.dissipation = "full"`.
#[derive(Clone, Copy, Debug, Default)]
pub struct AcousticFull;

#[inline]
fn star_with(l: &Side, r: &Side, kappa: f64) -> (f64, f64) {
    let zl = l.rho * l.c;
    let zr = r.rho * r.c;
    let inv = 1.0 / (zl + zr);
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
}

impl RiemannSolver for AcousticFull {
    #[inline]
    fn star(&self, l: &Side, r: &Side, _eos: &Tait) -> (f64, f64) {
        star_with(l, r, 1.0)
    }
}
