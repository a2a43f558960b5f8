//! Physical effects other than the inviscid ALE flux: viscosity (a pair term, generic so that
//! "off" costs nothing) and body forces (a per-particle pass, absent when not configured).

use crate::lanes::{F4, V4};
use crate::Vec2;

/// A viscous pair term: the momentum exchanged by the pair (i, j), added to i and subtracted
/// from j.
pub trait Viscosity: Copy + Send + Sync {
    const ACTIVE: bool;
    /// ω_iω_j-weighted pair force on i.
    #[allow(clippy::too_many_arguments)] // the pair's geometry and states, on the hot path: no struct
    fn pair(&self, w2: f64, rho_i: f64, rho_j: f64, x_ij: Vec2, r_ij: f64, grad_w_ij: Vec2, v_ij: Vec2) -> Vec2;
    /// `pair` of four lanes, each the scalar result to the bit.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn pair4(&self, w2: F4, rho_i: F4, rho_j: F4, x_ij: V4, r_ij: F4, grad_w_ij: V4, v_ij: V4) -> V4 {
        let f: [Vec2; 4] = std::array::from_fn(|k| {
            self.pair(w2.0[k], rho_i.0[k], rho_j.0[k], x_ij.lane(k), r_ij.0[k], grad_w_ij.lane(k), v_ij.lane(k))
        });
        V4::gather(|k| f[k])
    }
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
    /// `viscosity.second_moment_correction`: each fluid pair is scaled by (c_i + c_j)/2, c from
    /// [`Morris1997::second_moment_scale`] (pairwise symmetric: momentum is still conserved).
    pub second_moment_correction: bool,
}

impl Morris1997 {
    /// c_i = 2 / tr M_i with tr M_i = −Σ_j ω_j (x_ij·∇W_ij) r_ij²/(r_ij² + η²), from the pairs
    /// (r_ij, W'(r_ij)/r_ij, ω_j) of particle i. The Morris sum applied to a quadratic field
    /// ½xᵀAx gives A : M_i; in the continuum (η → 0) M = I, so c_i restores the trace on a
    /// disordered distribution (and removes the η² bias). Clamped to [0.5, 2] (a truncated
    /// support, e.g. next to a free surface, would otherwise blow it up).
    pub fn second_moment_scale(&self, pairs: impl Iterator<Item = (f64, f64, f64)>) -> f64 {
        let tr: f64 = pairs.map(|(r, fw, w_j)| -w_j * fw * r * r * r * r / (r * r + self.eta2)).sum();
        if tr > 0.0 {
            (2.0 / tr).clamp(0.5, 2.0)
        } else {
            1.0
        }
    }
}

impl Viscosity for Morris1997 {
    const ACTIVE: bool = true;
    #[inline]
    fn pair(&self, w2: f64, rho_i: f64, rho_j: f64, x_ij: Vec2, r_ij: f64, grad_w_ij: Vec2, v_ij: Vec2) -> Vec2 {
        let mu = self.nu * 0.5 * (rho_i + rho_j);
        v_ij * (w2 * 2.0 * mu * x_ij.dot(&grad_w_ij) / (r_ij * r_ij + self.eta2))
    }
    #[inline(always)]
    fn pair4(&self, w2: F4, rho_i: F4, rho_j: F4, x_ij: V4, r_ij: F4, grad_w_ij: V4, v_ij: V4) -> V4 {
        let mu = self.nu * 0.5 * (rho_i + rho_j);
        v_ij * (w2 * 2.0 * mu * x_ij.dot(grad_w_ij) / (r_ij * r_ij + self.eta2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{Kernel, WendlandC2};
    use crate::rng::SplitMix64;

    /// On a 20 %-jittered lattice (h/Δ = 2), the corrected Morris sum c_i Σ_j ω_j F_ij (φ_i − φ_j)
    /// of φ = |x − x_i|²/2 (whose Laplacian is 2 and whose gradient vanishes at x_i) is 2 to
    /// round-off at every interior particle; the plain sum is not (its error is the disorder
    /// and the η² bias that the correction removes).
    #[test]
    fn second_moment_scale_makes_the_quadratic_exact() {
        let (n, dx) = (24usize, 1.0 / 24.0);
        let h = 2.0 * dx;
        let k = WendlandC2::new(h);
        let m = Morris1997 { nu: 1.0, eta2: 1e-4 * h * h, second_moment_correction: true };
        let mut rng = SplitMix64(7);
        let x: Vec<Vec2> = (0..n * n)
            .map(|q| {
                let (i, j) = ((q % n) as f64, (q / n) as f64);
                Vec2::new((i + 0.5 + 0.2 * rng.uniform_pm1()) * dx, (j + 0.5 + 0.2 * rng.uniform_pm1()) * dx)
            })
            .collect();
        let w = dx * dx;
        let mut worst_plain: f64 = 0.0;
        for (i, xi) in x.iter().enumerate() {
            if (xi - Vec2::new(0.5, 0.5)).amax() > 0.5 - 2.5 * h {
                continue; // full support only
            }
            let nb: Vec<(f64, f64)> = x
                .iter()
                .enumerate()
                .filter(|&(j, xj)| j != i && (xi - xj).norm() < k.support())
                .map(|(_, xj)| ((xi - xj).norm(), k.dw_over_r((xi - xj).norm())))
                .collect();
            let c = m.second_moment_scale(nb.iter().map(|&(r, fw)| (r, fw, w)));
            // F_ij = 2 x_ij·∇W_ij/(r² + η²) = 2 fw r²/(r² + η²); φ_i − φ_j = −r²/2
            let sum: f64 = nb.iter().map(|&(r, fw)| w * 2.0 * fw * r * r / (r * r + m.eta2) * (-0.5 * r * r)).sum();
            assert!((c * sum - 2.0).abs() < 1e-12, "particle {i}: {}", c * sum);
            worst_plain = worst_plain.max((sum - 2.0).abs());
        }
        assert!(worst_plain > 1e-3, "the plain sum is already exact ({worst_plain}): the test tests nothing");
    }

    /// Each lane of Morris1997::pair4 is pair to the bit.
    #[test]
    fn four_lanes_are_the_scalar_pair() {
        type Arg = (f64, f64, f64, Vec2, Vec2, Vec2); // w2, ρ_i, ρ_j, x_ij, ∇W_ij, v_ij
        let visc = Morris1997 { nu: 0.01, eta2: 1.0e-4, second_moment_correction: false };
        let mut g = SplitMix64(7);
        for _ in 0..200 {
            let mut u = || g.uniform_pm1();
            let arg: [Arg; 4] = std::array::from_fn(|_| {
                let x = Vec2::new(u(), u()) * 0.1;
                (
                    1e-4 * (1.5 + u()),
                    1000.0 + 30.0 * u(),
                    1000.0 + 30.0 * u(),
                    x,
                    x * (-50.0 + u()),
                    Vec2::new(u(), u()),
                )
            });
            let l = |f: fn(&Arg) -> f64| F4::from_fn(|k| f(&arg[k]));
            let v = |f: fn(&Arg) -> Vec2| V4::gather(|k| f(&arg[k]));
            let x = v(|a| a.3);
            let r = F4::from_fn(|k| arg[k].3.norm());
            let f4 = visc.pair4(l(|a| a.0), l(|a| a.1), l(|a| a.2), x, r, v(|a| a.4), v(|a| a.5));
            for (k, a) in arg.iter().enumerate() {
                let f = visc.pair(a.0, a.1, a.2, a.3, a.3.norm(), a.4, a.5);
                assert_eq!((f4.x.0[k].to_bits(), f4.y.0[k].to_bits()), (f[0].to_bits(), f[1].to_bits()));
            }
        }
    }
}
