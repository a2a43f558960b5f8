//! One-dimensional Riemann problems along n_ij between reconstructed states (method.md §3).
//!
//! Contract shared by every solver in this folder:
//! * Input: the left (i side) and right (j side) states, with normal velocity u = v·n_ij and
//!   tangential velocity u_t = v·t_ij, n_ij pointing from i to j; and σ = v0_ij·n_ij, the speed of
//!   the moving interface.
//! * A solver only supplies the star state (u*, p*); the sampling at σ (S-6d) is common.
//! * Swapping L and R together with n → −n gives the same physical state, so the pairwise fluxes
//!   of (S-5) are antisymmetric.
//!
//! Solvers: [`acoustic::AcousticLimited`] (default, Zhang–Hu–Adams 2017 low dissipation, S-6b'),
//! [`acoustic::AcousticFull`] (plain linearised acoustic, S-6b) and [`exact::ExactTait`]
//! (iterative Tait solver of §3.3, for validation).

pub mod acoustic;
pub mod exact;

use crate::eos::Tait;

/// A reconstructed state on one side of the interface, projected on the pair frame.
#[derive(Clone, Copy, Debug)]
pub struct Side {
    pub rho: f64,
    /// Normal velocity v·n_ij.
    pub u: f64,
    /// Tangential velocity v·t_ij.
    pub ut: f64,
    pub p: f64,
    pub c: f64,
}

impl Side {
    #[inline]
    pub fn new(rho: f64, u: f64, ut: f64, eos: &Tait) -> Self {
        Self { rho, u, ut, p: eos.pressure(rho), c: eos.sound_speed(rho) }
    }
}

/// The state sampled at the moving interface: (ρE, vE·n, vE·t, pE).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interface {
    pub rho: f64,
    pub un: f64,
    pub ut: f64,
    pub p: f64,
}

/// A Riemann solver for the barotropic Tait fluid.
pub trait RiemannSolver: Copy + Send + Sync {
    /// Star-region normal velocity and pressure (u*, p*).
    fn star(&self, l: &Side, r: &Side, eos: &Tait) -> (f64, f64);

    /// Sample the solution at the interface speed σ (S-6d).
    #[inline]
    fn solve(&self, l: &Side, r: &Side, sigma: f64, eos: &Tait) -> Interface {
        if sigma <= l.u - l.c {
            return Interface { rho: l.rho, un: l.u, ut: l.ut, p: l.p };
        }
        if sigma >= r.u + r.c {
            return Interface { rho: r.rho, un: r.u, ut: r.ut, p: r.p };
        }
        let (us, ps) = self.star(l, r, eos);
        let cbar = 0.5 * (l.c + r.c);
        // The tangential velocity is upwinded by the contact relative to the interface; near
        // |u* − σ| = 0 (nearly Lagrangian runs) it is averaged, the mass flux being ~0 there.
        let ut = if (us - sigma).abs() < 1e-3 * cbar {
            0.5 * (l.ut + r.ut)
        } else if us >= sigma {
            l.ut
        } else {
            r.ut
        };
        Interface { rho: eos.density(ps), un: us, ut, p: ps }
    }
}

#[cfg(test)]
mod tests {
    use super::acoustic::{AcousticFull, AcousticLimited};
    use super::exact::ExactTait;
    use super::*;

    fn eos() -> Tait {
        Tait::new(1000.0, 12.0, 7.0, 0.0)
    }

    /// Equal states: the interface state is the state itself, so the flux is the physical flux.
    #[test]
    fn consistency_equal_states() {
        let e = eos();
        let s = Side::new(1003.0, 0.3, -0.2, &e);
        for sigma in [-0.5, 0.0, 0.29, 0.31, 0.7] {
            for out in [
                AcousticLimited.solve(&s, &s, sigma, &e),
                AcousticFull.solve(&s, &s, sigma, &e),
                ExactTait::default().solve(&s, &s, sigma, &e),
            ] {
                assert!((out.un - s.u).abs() < 1e-12);
                assert!((out.p - s.p).abs() < 1e-9 * e.rho0 * e.c0 * e.c0);
                assert!((out.rho - s.rho).abs() < 1e-12 * s.rho);
                assert!((out.ut - s.ut).abs() < 1e-15);
            }
        }
    }

    /// i↔j symmetry: swapping L and R and reversing the normal gives the same physical state,
    /// bit for bit (the formulas are written symmetrically).
    #[test]
    fn swap_symmetry() {
        let e = eos();
        let l = Side::new(1001.0, 0.4, 0.1, &e);
        let r = Side::new(998.5, -0.3, -0.25, &e);
        let flip = |s: &Side| Side { u: -s.u, ut: -s.ut, ..*s };
        for sigma in [0.05, -0.2] {
            let a = AcousticLimited.solve(&l, &r, sigma, &e);
            let b = AcousticLimited.solve(&flip(&r), &flip(&l), -sigma, &e);
            assert_eq!(a.un, -b.un);
            assert_eq!(a.p, b.p);
            assert_eq!(a.ut, -b.ut);
            let a = AcousticFull.solve(&l, &r, sigma, &e);
            let b = AcousticFull.solve(&flip(&r), &flip(&l), -sigma, &e);
            assert_eq!(a.un, -b.un);
            assert_eq!(a.p, b.p);
        }
    }

    /// The plain acoustic and the exact Tait solver differ by O(Ma²) relative to the jump
    /// term ρc|Δu|: at Ma = |Δu|/c = 0.05 the difference must be ≲ a few Ma² (bound 10 Ma²).
    #[test]
    fn acoustic_agrees_with_exact_to_ma_squared() {
        let e = eos();
        for &(du, dp_frac) in &[(0.6, 0.0), (-0.6, 0.0), (0.3, 0.02), (0.0, -0.03)] {
            let rho_l = e.density(dp_frac * e.rho0 * e.c0 * e.c0);
            let l = Side::new(rho_l, 0.5 * du, 0.0, &e);
            let r = Side::new(e.rho0, -0.5 * du, 0.0, &e);
            let (ua, pa) = AcousticFull.star(&l, &r, &e);
            let (ux, px) = ExactTait::default().star(&l, &r, &e);
            let scale = e.rho0 * e.c0 * e.c0;
            let ma = (du.abs() / e.c0).max((dp_frac).abs());
            assert!((pa - px).abs() <= 10.0 * ma * ma * scale, "p: {pa} vs {px}");
            assert!((ua - ux).abs() <= 10.0 * ma * ma * e.c0, "u: {ua} vs {ux}");
        }
    }

    /// The limited form adds no dissipation in expansion and less than the full form in
    /// compression.
    #[test]
    fn limited_dissipation_is_smaller() {
        let e = eos();
        let l = Side::new(e.rho0, 0.2, 0.0, &e);
        let r = Side::new(e.rho0, -0.2, 0.0, &e);
        let (_, pl) = AcousticLimited.star(&l, &r, &e);
        let (_, pf) = AcousticFull.star(&l, &r, &e);
        assert!(pl > 0.0 && pl < pf);
        let (_, pe) = AcousticLimited.star(&r, &l, &e);
        assert_eq!(pe, 0.0);
    }
}
