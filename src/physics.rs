//! Physical effects other than the inviscid ALE flux: viscosity (a pair term, generic so that
//! "off" costs nothing) and body forces (a per-particle pass, absent when not configured).

use crate::Vec2;

/// A viscous pair term: the momentum exchanged by the pair (i, j), added to i and subtracted
/// from j.
pub trait Viscosity: Copy + Send + Sync {
    const ACTIVE: bool;
    /// ω_iω_j-weighted pair force on i.
    #[allow(clippy::too_many_arguments)] // the pair's geometry and states, on the hot path: no struct
    fn pair(&self, w2: f64, rho_i: f64, rho_j: f64, x_ij: Vec2, r_ij: f64, grad_w_ij: Vec2, v_ij: Vec2) -> Vec2;
}

/// Inviscid: no viscous work at all.
#[derive(Clone, Copy, Debug, Default)]
pub struct Inviscid;

impl Viscosity for Inviscid {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn pair(&self, _: f64, _: f64, _: f64, _: Vec2, _: f64, _: Vec2, _: Vec2) -> Vec2 {
        Vec2::zeros()
    }
}

/// Morris, Fox & Zhu (1997) laminar viscosity in conservative form (S-9):
/// (dq_i/dt)_visc = ω_i Σ_j ω_j 2 μ_ij (x_ij·∇W_ij)/(r_ij² + η²) (v_i − v_j),
/// μ_ij = ν (ρ_i + ρ_j)/2, η² = 1e-4 h² by default (method.md §5).
#[derive(Clone, Copy, Debug)]
pub struct Morris1997 {
    pub nu: f64,
    pub eta2: f64,
}

impl Viscosity for Morris1997 {
    const ACTIVE: bool = true;
    #[inline]
    fn pair(&self, w2: f64, rho_i: f64, rho_j: f64, x_ij: Vec2, r_ij: f64, grad_w_ij: Vec2, v_ij: Vec2) -> Vec2 {
        let mu = self.nu * 0.5 * (rho_i + rho_j);
        v_ij * (w2 * 2.0 * mu * x_ij.dot(&grad_w_ij) / (r_ij * r_ij + self.eta2))
    }
}
