//! The guarded local polish of IIPS (method.md §9.1b, `shifting.polish`): after an outer
//! iteration, exact 2×2 Newton steps on single particles, kept only where they lower ∇C.

use super::iips::Iips;
use crate::geometry::Domain;
use crate::kernel::Kernel;
use crate::{Mat2, Vec2};

impl Iips {
    /// Guarded local polish (§9.1b): up to 3 Gauss–Seidel sweeps of the exact 2×2 Newton step
    /// δ_i = −A_ii⁻¹ ∇C_i (neighbours fixed, |δ_i| ≤ 0.1Δ) over the particles still above the stop
    /// level, each move accepted only if neither |∇C_i| nor the largest |∇C_j| of its neighbours
    /// grows (∇C updated incrementally). The polished positions are kept only if both L∞ and L2
    /// of ∇C fell (recomputed exactly). Returns whether they were kept.
    pub(super) fn polish(
        &mut self,
        search: &mut crate::neighbors::NeighborSearch,
        vol: &[f64],
        active: &[bool],
        domain: &Domain,
        cur: &mut f64,
    ) -> bool {
        let p = self.params;
        let h = self.kernel.h();
        let y0 = self.y.clone();
        let linf0 = *cur;
        let l20 = self.l2(&self.g, active);
        let k = self.kernel;
        let cap = 0.1 * p.dx;
        for _sweep in 0..3 {
            let nl = &self.nl;
            let mut g = self.g.clone();
            let band: Vec<usize> = (0..nl.len()).filter(|&i| active[i] && h * g[i].norm() >= p.stop).collect();
            if band.is_empty() {
                break;
            }
            for &i in &band {
                // A_ii = Σ_j ω_j H_ij at the current positions.
                let mut a = Mat2::zeros();
                for e in nl.row(i) {
                    let j = nl.col[e] as usize;
                    let xij = domain.min_image(self.y[i] - self.y[j]);
                    a += k.hessian(xij, xij.norm()) * vol[j];
                }
                let Some(ainv) = spd_inverse(&a) else {
                    continue;
                };
                let mut delta = -(ainv * g[i]);
                let dn = delta.norm();
                if dn > cap {
                    delta *= cap / dn;
                }
                // New ∇C_i and neighbours' ∇C_j with i moved.
                let xi_new = self.y[i] + delta;
                let mut gi_new = Vec2::zeros();
                let mut worst_old: f64 = 0.0;
                let mut worst_new: f64 = 0.0;
                let mut dj: Vec<(usize, Vec2)> = Vec::new();
                for e in nl.row(i) {
                    let j = nl.col[e] as usize;
                    let xo = domain.min_image(self.y[i] - self.y[j]);
                    let xn = domain.min_image(xi_new - self.y[j]);
                    let go = k.grad(xo, xo.norm());
                    let gn = k.grad(xn, xn.norm());
                    gi_new += gn * vol[j];
                    // ∇C_j contains ω_i ∇W(x_j − x_i) = −ω_i ∇W(x_i − x_j)
                    let change = (go - gn) * vol[i];
                    if active[j] {
                        worst_old = worst_old.max(g[j].norm());
                        worst_new = worst_new.max((g[j] + change).norm());
                    }
                    dj.push((j, change));
                }
                if gi_new.norm() < g[i].norm() && worst_new <= worst_old.max(g[i].norm()) {
                    self.y[i] = domain.wrap(xi_new);
                    g[i] = gi_new;
                    for (j, c) in dj {
                        g[j] += c;
                    }
                }
            }
            self.update_grad_c(search, domain, vol);
        }
        let linf = self.h_linf(&self.g, active, &super::across::OneProcess);
        let l2 = self.l2(&self.g, active);
        if linf < linf0 && l2 <= l20 {
            *cur = linf;
            true
        } else {
            self.y = y0;
            self.update_grad_c(search, domain, vol);
            false
        }
    }
}

/// Inverse of a symmetric 2×2 matrix if it is positive definite.
fn spd_inverse(a: &Mat2) -> Option<Mat2> {
    let det = a.determinant();
    if a[(0, 0)] > 0.0 && det > 0.0 {
        Some(Mat2::new(a[(1, 1)], -a[(0, 1)], -a[(1, 0)], a[(0, 0)]) / det)
    } else {
        None
    }
}
