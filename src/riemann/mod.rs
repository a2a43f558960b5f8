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
use crate::lanes::{F4, M4};

/// A reconstructed state on one side of the interface, projected on the pair frame; `T` is f64,
/// or [`F4`] for four pairs at once ([`Side4`]).
#[derive(Clone, Copy, Debug)]
pub struct Side<T = f64> {
    pub rho: T,
    /// Normal velocity v·n_ij.
    pub u: T,
    /// Tangential velocity v·t_ij.
    pub ut: T,
    pub p: T,
    pub c: T,
}

impl Side {
    #[inline]
    pub fn new(rho: f64, u: f64, ut: f64, eos: &Tait) -> Self {
        Self { rho, u, ut, p: eos.pressure(rho), c: eos.sound_speed(rho) }
    }
}

/// Four [`Side`]s, one per lane.
pub type Side4 = Side<F4>;

impl Side4 {
    #[inline(always)]
    pub fn new4(rho: F4, u: F4, ut: F4, eos: &Tait) -> Self {
        Self { rho, u, ut, p: eos.pressure4(rho), c: eos.sound_speed4(rho) }
    }
    /// Lane k.
    #[inline(always)]
    pub fn lane(&self, k: usize) -> Side {
        Side { rho: self.rho.0[k], u: self.u.0[k], ut: self.ut.0[k], p: self.p.0[k], c: self.c.0[k] }
    }
}

/// The state sampled at the moving interface: (ρE, vE·n, vE·t, pE); [`Interface4`] for four lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interface<T = f64> {
    pub rho: T,
    pub un: T,
    pub ut: T,
    pub p: T,
}

/// Four [`Interface`]s, one per lane.
pub type Interface4 = Interface<F4>;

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

    /// `solve` of four lanes, each the scalar result to the bit; by default one lane at a time.
    #[inline(always)]
    fn solve4(&self, l: &Side4, r: &Side4, sigma: F4, eos: &Tait) -> Interface4 {
        let o: [Interface; 4] = std::array::from_fn(|k| self.solve(&l.lane(k), &r.lane(k), sigma.0[k], eos));
        Interface4 {
            rho: F4::from_fn(|k| o[k].rho),
            un: F4::from_fn(|k| o[k].un),
            ut: F4::from_fn(|k| o[k].ut),
            p: F4::from_fn(|k| o[k].p),
        }
    }
}

/// [`RiemannSolver::solve`] of four lanes for a solver whose star state `star4` is defined for
/// every input (the acoustic ones): the star state and the sampling of every lane are computed
/// and each lane keeps what the scalar branches would have returned.
#[inline(always)]
pub fn solve4_with(
    l: &Side4,
    r: &Side4,
    sigma: F4,
    eos: &Tait,
    star4: impl Fn(&Side4, &Side4) -> (F4, F4),
) -> Interface4 {
    let left_wave = sigma.le(l.u - l.c);
    let right_wave = sigma.ge(r.u + r.c);
    let (us, ps) = star4(l, r);
    let cbar = 0.5 * (l.c + r.c);
    let upwind = us.ge(sigma).select(l.ut, r.ut);
    let ut = (us - sigma).abs().lt(1e-3 * cbar).select(0.5 * (l.ut + r.ut), upwind);
    let star = Interface4 { rho: eos.density4(ps), un: us, ut, p: ps };
    let pick = |m: M4, a: &Interface4, b: &Interface4| Interface4 {
        rho: m.select(a.rho, b.rho),
        un: m.select(a.un, b.un),
        ut: m.select(a.ut, b.ut),
        p: m.select(a.p, b.p),
    };
    let from_r = Interface4 { rho: r.rho, un: r.u, ut: r.ut, p: r.p };
    let from_l = Interface4 { rho: l.rho, un: l.u, ut: l.ut, p: l.p };
    pick(left_wave, &from_l, &pick(right_wave, &from_r, &star))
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

    /// Each lane of solve4 is solve to the bit, for every solver: random subsonic pairs, interfaces
    /// moving faster than either wave (sampled left or right states), the tangential average at
    /// the contact, strong compression and expansion, and NaN input in one lane.
    #[test]
    fn four_lanes_are_the_scalar_solve() {
        use crate::lanes::same_bits;
        use crate::rng::SplitMix64;
        fn check<R: RiemannSolver>(solver: R) {
            let e = Tait::new(1000.0, 12.0, 7.0, 0.0);
            let mut g = SplitMix64(11);
            for case in 0..400 {
                let mut u = || g.uniform_pm1();
                let (amp, sig) = match case % 4 {
                    0 => (0.01, 0.5),
                    1 => (0.01, 30.0),
                    2 => (0.2, 2.0),
                    _ => (0.0, 0.0),
                };
                let mut side = || Side::new(1000.0 * (1.0 + amp * u()), 3.0 * u(), u(), &e);
                let (l, r): ([Side; 4], [Side; 4]) = (std::array::from_fn(|_| side()), std::array::from_fn(|_| side()));
                let mut sigma = F4::from_fn(|_| sig * u());
                if case % 4 == 3 {
                    // the contact moving with the interface: u* = σ, ut averaged
                    sigma = F4::from_fn(|k| solver.star(&l[k], &r[k], &e).0);
                }
                let (mut l4, r4) = (lanes4(&l), lanes4(&r));
                if case == 5 {
                    l4.rho.0[2] = f64::NAN;
                    l4.p.0[2] = f64::NAN;
                }
                let o = solver.solve4(&l4, &r4, sigma, &e);
                for k in 0..4 {
                    let s = solver.solve(&l4.lane(k), &r4.lane(k), sigma.0[k], &e);
                    let same = same_bits(o.rho, k, s.rho) && same_bits(o.un, k, s.un);
                    assert!(same && same_bits(o.ut, k, s.ut) && same_bits(o.p, k, s.p), "{case} {k}: {o:?} {s:?}");
                }
            }
        }
        fn lanes4(s: &[Side; 4]) -> Side4 {
            Side4 {
                rho: F4::from_fn(|k| s[k].rho),
                u: F4::from_fn(|k| s[k].u),
                ut: F4::from_fn(|k| s[k].ut),
                p: F4::from_fn(|k| s[k].p),
                c: F4::from_fn(|k| s[k].c),
            }
        }
        check(AcousticLimited);
        check(AcousticFull);
        check(ExactTait::default());
    }
}
