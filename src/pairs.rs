//! Per-pair geometry on a neighbour list: x_ij (minimum image), r_ij and W'(r_ij)/r_ij, computed
//! once per list and shared by every pass that loops over pairs (fluxes, ∇C, IIPS, ACS).

use crate::geometry::Domain;
use crate::kernel::Kernel;
use crate::neighbors::NeighborList;
use crate::Vec2;
use rayon::prelude::*;

#[derive(Clone, Debug, Default)]
pub struct PairGeometry {
    /// x_ij = x_i − x_j for the pair (i, j), i < j.
    pub x: Vec<Vec2>,
    pub r: Vec<f64>,
    /// W'(r)/r, so that ∇_i W_ij = fw · x_ij.
    pub fw: Vec<f64>,
}

impl PairGeometry {
    pub fn compute(&mut self, nl: &NeighborList, x: &[Vec2], domain: &Domain, kernel: &impl Kernel) {
        let np = nl.pairs.len();
        self.x.resize(np, Vec2::zeros());
        self.r.resize(np, 0.0);
        self.fw.resize(np, 0.0);
        self.x.par_iter_mut().zip(self.r.par_iter_mut()).zip(self.fw.par_iter_mut()).zip(nl.pairs.par_iter()).for_each(
            |(((xp, rp), fp), &[a, b])| {
                let x_ij = domain.min_image(x[a as usize] - x[b as usize]);
                let r = x_ij.norm();
                *xp = x_ij;
                *rp = r;
                *fp = kernel.dw_over_r(r);
            },
        );
    }

    /// ∇_i W_ij for CSR entry e of row i.
    #[inline]
    pub fn grad_w(&self, nl: &NeighborList, i: usize, e: usize) -> Vec2 {
        let p = nl.pair_of[e] as usize;
        self.x[p] * (nl.sign_of(i, e) * self.fw[p])
    }

    /// ∇C_i = Σ_j ω_j ∇W_ij (eq. 6), for every particle.
    pub fn grad_c(&self, nl: &NeighborList, vol: &[f64], out: &mut Vec<Vec2>) {
        out.resize(nl.len(), Vec2::zeros());
        out.par_iter_mut().enumerate().for_each(|(i, g)| {
            let mut acc = Vec2::zeros();
            for e in nl.row(i) {
                acc += self.grad_w(nl, i, e) * vol[nl.col[e] as usize];
            }
            *g = acc;
        });
    }
}
