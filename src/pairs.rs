//! Per-pair geometry on a neighbour list: x_ij (minimum image), r_ij and W'(r_ij)/r_ij, computed
//! once per list and shared by every pass that loops over pairs (fluxes, ∇C, IIPS, ACS).

use crate::geometry::Domain;
use crate::kernel::Kernel;
use crate::lanes::{F4, LANES, V4};
use crate::neighbors::{resize_with_room, NeighborList};
use crate::Vec2;
use rayon::prelude::*;

#[derive(Clone, Debug, Default)]
pub struct PairGeometry {
    /// x_ij = x_i − x_j for the pair (i, j), i < j.
    pub x: Vec<Vec2>,
    pub r: Vec<f64>,
    /// W'(r)/r, so that ∇_i W_ij = fw · x_ij.
    pub fw: Vec<f64>,
    /// W(r) of each pair: a buffer of [`PairGeometry::grad_c_and_kernel_sum`], the one pass that
    /// reads it (valid after that pass only).
    w: Vec<f64>,
}

impl PairGeometry {
    pub fn compute(&mut self, nl: &NeighborList, x: &[Vec2], domain: &Domain, kernel: &impl Kernel) {
        let np = nl.pairs.len();
        resize_with_room(&mut self.x, np, Vec2::zeros());
        resize_with_room(&mut self.r, np, 0.0);
        resize_with_room(&mut self.fw, np, 0.0);
        // four pairs at a time (crate::lanes), the last group of a chunk padded by repeating its
        // last pair; each lane is the scalar computation to the bit
        const CHUNK: usize = 256;
        self.x
            .par_chunks_mut(CHUNK)
            .zip(self.r.par_chunks_mut(CHUNK))
            .zip(self.fw.par_chunks_mut(CHUNK))
            .zip(nl.pairs.par_chunks(CHUNK))
            .for_each(|(((xs, rs), fs), ps)| {
                for k0 in (0..ps.len()).step_by(LANES) {
                    let q: [usize; LANES] = std::array::from_fn(|l| (k0 + l).min(ps.len() - 1));
                    let xa = V4::gather(|l| x[ps[q[l]][0] as usize]);
                    let xb = V4::gather(|l| x[ps[q[l]][1] as usize]);
                    let x_ij = domain.min_image4(xa - xb);
                    // nalgebra's norm: the square root of x₀x₀ + x₁x₁
                    let r = x_ij.dot(x_ij).sqrt();
                    let fw = kernel.dw_over_r4(r);
                    for l in 0..LANES.min(ps.len() - k0) {
                        (xs[k0 + l], rs[k0 + l], fs[k0 + l]) = (x_ij.lane(l), r.0[l], fw.0[l]);
                    }
                }
            });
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

    /// [`PairGeometry::grad_c`] and the kernel sums C_i = ω_i W(0) + Σ_j ω_j W_ij in one pass over
    /// the rows (the free-surface detection reads both), each sum in the order of its own pass.
    /// W_ij is evaluated once per pair, four at a time, before the rows read it from both ends
    /// (evaluated at each of a row's entries, with a branch at the support's edge, it took more
    /// than the pair geometry's whole pass in a profile of the jet).
    pub fn grad_c_and_kernel_sum(
        &mut self,
        nl: &NeighborList,
        vol: &[f64],
        kernel: &impl Kernel,
        grad_c: &mut Vec<Vec2>,
        c: &mut Vec<f64>,
    ) {
        let n = nl.len();
        grad_c.resize(n, Vec2::zeros());
        c.resize(n, 0.0);
        let np = self.r.len();
        resize_with_room(&mut self.w, np, 0.0);
        const CHUNK: usize = 256;
        self.w.par_chunks_mut(CHUNK).zip(self.r.par_chunks(CHUNK)).for_each(|(ws, rs)| {
            for k0 in (0..rs.len()).step_by(LANES) {
                let w = kernel.w4(F4::from_fn(|l| rs[(k0 + l).min(rs.len() - 1)]));
                let m = LANES.min(rs.len() - k0);
                ws[k0..k0 + m].copy_from_slice(&w.0[..m]);
            }
        });
        let w0 = kernel.w(0.0);
        let this = &*self;
        grad_c.par_iter_mut().zip(c.par_iter_mut()).enumerate().for_each(|(i, (g, ci))| {
            let (mut acc, mut sum) = (Vec2::zeros(), vol[i] * w0);
            for e in nl.row(i) {
                let w = vol[nl.col[e] as usize];
                acc += this.grad_w(nl, i, e) * w;
                sum += w * this.w[nl.pair_of[e] as usize];
            }
            (*g, *ci) = (acc, sum);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::WendlandC2;
    use crate::rng::SplitMix64;

    /// The four-lane pass gives every pair the scalar x_ij, r_ij and W'/r to the bit, across the
    /// periodic seams of both axes and at the support's edge, for pair counts that leave partial
    /// lane groups.
    #[test]
    fn four_lane_geometry_is_the_scalar_one() {
        let domain = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 0.7), periodic: [true, true] };
        let kernel = WendlandC2::new(0.05);
        let mut g = SplitMix64(11);
        for n in [3usize, 37, 400] {
            let x: Vec<Vec2> =
                (0..n).map(|_| Vec2::new(0.5 + 0.5 * g.uniform_pm1(), 0.35 + 0.35 * g.uniform_pm1())).collect();
            let mut nl = NeighborList::default();
            nl.build(&x, &domain, kernel.support());
            let mut geo = PairGeometry::default();
            geo.compute(&nl, &x, &domain, &kernel);
            assert!(n < 400 || nl.pairs.len() > 1000, "too few pairs to test: {}", nl.pairs.len());
            for (p, &[a, b]) in nl.pairs.iter().enumerate() {
                let d = domain.min_image(x[a as usize] - x[b as usize]);
                let r = d.norm();
                assert_eq!([geo.x[p][0].to_bits(), geo.x[p][1].to_bits()], [d[0].to_bits(), d[1].to_bits()]);
                assert_eq!(geo.r[p].to_bits(), r.to_bits(), "pair {p}");
                assert_eq!(geo.fw[p].to_bits(), kernel.dw_over_r(r).to_bits(), "pair {p}");
            }
        }
        // W'/r and W inside the support, beyond it, at its edge and at NaN
        for r in [F4([0.0999999, 0.1, 0.25, f64::NAN]), F4([0.0, 0.013, 0.05, 0.0731])] {
            let (fw, w) = (kernel.dw_over_r4(r), kernel.w4(r));
            for l in 0..LANES {
                assert_eq!(fw.0[l].to_bits(), kernel.dw_over_r(r.0[l]).to_bits(), "r = {}", r.0[l]);
                assert_eq!(w.0[l].to_bits(), kernel.w(r.0[l]).to_bits(), "r = {}", r.0[l]);
            }
        }
    }
}
