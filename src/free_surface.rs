//! Free-surface detection (method.md §8.7, §10.5).
//!
//! The surface set F₀ = {i : C_i < c_threshold or h|∇C_i| > grad_c_threshold},
//! C_i = ω_i W(0) + Σ_j ω_j W_ij (walls and inlet buffer count as neighbours, so fluid along a
//! wall or under the inlet is not a surface), and
//! the band F = F₀ ∪ {i : dist(i, F₀) < 2h − Δ/2} of every particle whose support is truncated.
//! F is frozen in IIPS and left out of its trigger, keeps v0 = v under explicit shifting, and F₀
//! is reconstructed to first order. SPH-ALE needs no explicit surface condition: with p0 = 0 the
//! one-sided pressure flux drives the surface pressure to zero (§10.5).
//!
//! The second test of F₀ is an addition to §8.7: at the tip of a film spreading along a wall (the
//! impinging jet's contact lines) the wall particles fill the lower half of the support, C stays
//! above 0.85, and no particle within 2h − Δ/2 was a surface; IIPS then held particles there with
//! h|∇C| ≈ 0.13–0.21 that it could not reduce (H/Δ = 10, iips-acs: 97 unconverged activations in
//! the first 290 steps, then a particle pushed through the plate). A flat surface has
//! h|∇C| = 0.632 on its top row and 0.116 one row down (§8.7's table), so the default 0.15 adds
//! nothing there.

use crate::neighbors::NeighborList;
use crate::pairs::PairGeometry;
use crate::Vec2;
use rayon::prelude::*;

/// Per-row flag: 0 interior (or not fluid), [`BAND`] truncated support, [`SURFACE`] in F₀.
pub const INTERIOR: u8 = 0;
pub const BAND: u8 = 1;
pub const SURFACE: u8 = 2;

/// True if row i is outside the band F (also when detection is off: `flags` is then empty).
#[inline]
pub fn interior(flags: &[u8], i: usize) -> bool {
    flags.get(i).is_none_or(|&f| f == INTERIOR)
}

/// True if row i is in F₀.
#[inline]
pub fn on_surface(flags: &[u8], i: usize) -> bool {
    flags.get(i) == Some(&SURFACE)
}

/// The detection parameters.
#[derive(Clone, Copy, Debug)]
pub struct FreeSurface {
    pub c_threshold: f64,
    /// On h|∇C|.
    pub grad_c_threshold: f64,
    pub h: f64,
    /// 2h − Δ/2.
    pub band: f64,
}

impl FreeSurface {
    pub fn new(c_threshold: f64, grad_c_threshold: f64, h: f64, dx: f64) -> Self {
        Self { c_threshold, grad_c_threshold, h, band: 2.0 * h - 0.5 * dx }
    }

    /// Flags of every row into `out`; rows `n_free..` (inlet buffer, walls) are [`INTERIOR`].
    /// `c` holds the kernel sums C_i and `grad_c` ∇C of every row
    /// ([`PairGeometry::grad_c_and_kernel_sum`]); `scratch` is a buffer of the pass (it is left
    /// holding F₀'s flags).
    pub fn detect(
        &self,
        nl: &NeighborList,
        geo: &PairGeometry,
        (c, grad_c): (&[f64], &[Vec2]),
        n_free: usize,
        scratch: &mut Vec<u8>,
        out: &mut Vec<u8>,
    ) {
        let n = nl.len();
        out.resize(n, INTERIOR);
        scratch.resize(n, INTERIOR);
        let (thr, gthr) = (self.c_threshold, self.grad_c_threshold / self.h);
        // F₀ first, once per row: the band's test then reads a neighbour's flag, not its C and
        // |∇C| (a square root at every entry of every row was a third of the detection's time)
        scratch.par_iter_mut().enumerate().for_each(|(i, f)| {
            *f = match i < n_free && (c[i] < thr || grad_c[i].norm() > gthr) {
                true => SURFACE,
                false => INTERIOR,
            };
        });
        let f0 = &*scratch;
        out.par_iter_mut().enumerate().for_each(|(i, f)| {
            *f = if f0[i] == SURFACE {
                SURFACE
            } else if i < n_free
                && nl.row(i).any(|e| f0[nl.col[e] as usize] == SURFACE && geo.r[nl.pair_of[e] as usize] < self.band)
            {
                BAND
            } else {
                INTERIOR
            };
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Domain;
    use crate::kernel::{Kernel, WendlandC2};

    /// A half-space of lattice fluid y < 0 (rows y = −(k + ½)Δ): method.md §8.7's table gives
    /// C = 0.752 on the surface row and 0.986 one row down at h/Δ = 1.5, so only the top row is
    /// in F₀; the band 2h − Δ/2 = 2.5Δ takes the next two rows (at Δ and 2Δ below it), and the
    /// fourth row, 3Δ down, has full support.
    #[test]
    fn flat_surface_rows() {
        let dx = 0.1;
        let kernel = WendlandC2::new(1.5 * dx);
        let (nx, ny) = (40, 12);
        let mut x = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                x.push(Vec2::new((i as f64 + 0.5) * dx, -(j as f64 + 0.5) * dx));
            }
        }
        let dom = Domain { lo: Vec2::new(0.0, -2.0), hi: Vec2::new(nx as f64 * dx, 1.0), periodic: [true, false] };
        let mut nl = NeighborList::default();
        nl.build(&x, &dom, kernel.support());
        let mut geo = PairGeometry::default();
        geo.compute(&nl, &x, &dom, &kernel);
        let vol = vec![dx * dx; x.len()];
        let (mut c, mut f, mut g) = (Vec::new(), Vec::new(), Vec::new());
        geo.grad_c_and_kernel_sum(&nl, &vol, &kernel, &mut g, &mut c);
        let fs = FreeSurface::new(0.85, 0.15, 1.5 * dx, dx);
        fs.detect(&nl, &geo, (&c, &g), x.len(), &mut Vec::new(), &mut f);
        // ∇C of the fused pass is grad_c's
        let mut g1 = Vec::new();
        geo.grad_c(&nl, &vol, &mut g1);
        assert!(g.iter().zip(&g1).all(|(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()));
        // and C is the row's sum of the scalar kernel in its entries' order, to the bit
        for (i, &ci) in c.iter().enumerate() {
            let mut sum = vol[i] * kernel.w(0.0);
            for e in nl.row(i) {
                sum += vol[nl.col[e] as usize] * kernel.w(geo.r[nl.pair_of[e] as usize]);
            }
            assert_eq!(ci.to_bits(), sum.to_bits(), "C at row {i}");
        }
        let row = |j: usize| j * nx + nx / 2;
        assert!((c[row(0)] - 0.752).abs() < 5e-4, "C on the surface row: {}", c[row(0)]);
        assert!((c[row(1)] - 0.986).abs() < 5e-4, "C one row down: {}", c[row(1)]);
        let expect = [SURFACE, BAND, BAND, INTERIOR, INTERIOR];
        for (j, want) in expect.iter().enumerate() {
            assert!((0..nx).all(|i| f[j * nx + i] == *want), "row {j}: {:?}", &f[j * nx..j * nx + 3]);
        }
        // the bottom of the slab is a surface too (nothing below it)
        assert!((0..nx).all(|i| f[(ny - 1) * nx + i] == SURFACE));
    }
}
