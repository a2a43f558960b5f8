//! MUSCL reconstruction to the pair midpoint (method.md §4): renormalised SPH gradients (S-7)
//! and slope limiters (S-8).

use crate::lanes::{Real, F4};
use crate::neighbors::NeighborList;
use crate::pairs::PairGeometry;
use crate::{Mat2, Vec2};
use rayon::prelude::*;

/// A slope limiter Lim(a, b) of (S-8), with a the particle's own slope (∇φ_i·d) and b the
/// centred difference φ_j − φ_i.
pub trait Limiter: Copy + Send + Sync {
    /// First-order reconstruction: the gradients are not needed and are not computed.
    const FIRST_ORDER: bool = false;
    fn lim(a: f64, b: f64) -> f64;
    /// `lim` of four lanes, each the scalar result to the bit.
    #[inline(always)]
    fn lim4(a: F4, b: F4) -> F4 {
        F4::from_fn(|k| Self::lim(a.0[k], b.0[k]))
    }
}

/// van Leer (1979): (ab + |ab|)/(a + b); the default for smooth flows.
#[derive(Clone, Copy, Debug, Default)]
pub struct VanLeer;
/// minmod (Roe 1986): 0 if ab ≤ 0, else sign(a) min(|a|, |b|); for impacts.
#[derive(Clone, Copy, Debug, Default)]
pub struct Minmod;
/// Unlimited: Lim(a, b) = a (smooth studies only).
#[derive(Clone, Copy, Debug, Default)]
pub struct Unlimited;
/// First order: φ_L = φ_i, φ_R = φ_j.
#[derive(Clone, Copy, Debug, Default)]
pub struct FirstOrder;

impl Limiter for VanLeer {
    #[inline]
    fn lim(a: f64, b: f64) -> f64 {
        let ab = a * b;
        if ab > 0.0 {
            2.0 * ab / (a + b)
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn lim4(a: F4, b: F4) -> F4 {
        let ab = a * b;
        ab.gt(F4::splat(0.0)).select(2.0 * ab / (a + b), F4::splat(0.0))
    }
}
impl Limiter for Minmod {
    #[inline]
    fn lim(a: f64, b: f64) -> f64 {
        if a * b <= 0.0 {
            0.0
        } else if a.abs() < b.abs() {
            a
        } else {
            b
        }
    }
}
impl Limiter for Unlimited {
    #[inline]
    fn lim(a: f64, _b: f64) -> f64 {
        a
    }
}
impl Limiter for FirstOrder {
    const FIRST_ORDER: bool = true;
    #[inline]
    fn lim(_a: f64, _b: f64) -> f64 {
        0.0
    }
}

/// Inverse of the renormalisation matrix B_i = Σ_j ω_j ∇W_ij ⊗ (x_j − x_i) (S-7a), or zero
/// (first order at this particle) when det B_i < 0.25 det B_ref or cond(B_i) > 1e3 (§4.1).
#[inline]
pub fn renormalisation_inverse(b: &Mat2, det_ref: f64) -> Mat2 {
    let det = b.determinant();
    if det.is_nan() || det <= 0.25 * det_ref {
        return Mat2::zeros();
    }
    // cond₂ of a 2×2 matrix from its Frobenius norm and determinant.
    let f2 = b.norm_squared();
    let disc = (f2 * f2 - 4.0 * det * det).max(0.0).sqrt();
    let cond = (f2 + disc) / (2.0 * det.abs());
    if cond > 1e3 {
        return Mat2::zeros();
    }
    Mat2::new(b[(1, 1)], -b[(0, 1)], -b[(1, 0)], b[(0, 0)]) / det
}

/// What the gradient pass reads: the list and its pair geometry, ω, ρ and v of every row, and
/// det B_ref of §4.1.
#[derive(Clone, Copy)]
pub struct GradientInputs<'a> {
    pub nl: &'a NeighborList,
    pub geo: &'a PairGeometry,
    pub rows: &'a [RowFields],
    pub det_ref: f64,
}

/// ω, ρ and v of a row, side by side (half a cache line): the gradient pass reads them at each of
/// a row's ~50 neighbours, one line each instead of one line of each of three arrays.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub struct RowFields {
    pub vol: f64,
    pub rho: f64,
    pub vel: Vec2,
}

/// Where the gradient pass writes: ∇ρ, ∇v and ∇C of every row, and its scratch (one
/// [`RowSums`] per row, kept between calls so that the pass allocates nothing).
pub struct GradientOutputs<'a> {
    pub grad_rho: &'a mut [Vec2],
    pub grad_v: &'a mut [Mat2],
    pub grad_c: &'a mut [Vec2],
    pub scratch: &'a mut Vec<RowSums>,
}

/// The running sums of one row: B_i (S-7a; symmetric, three entries), the raw gradients G_ρ and
/// G_v, and ∇C, in the products and sums of nalgebra's matrix forms, in the same order (so the
/// same bits), without its loops (10 % faster).
#[derive(Clone, Copy, Debug, Default)]
pub struct RowSums {
    b: [f64; 3],
    gr: [f64; 2],
    gv: [f64; 4],
    gc: [f64; 2],
}

impl RowSums {
    /// Adds the entry of neighbour `nb` to the sums of a row whose ρ and v are `rho` and `vel`:
    /// x and fw = W'/r are the pair's (B_i's entry does not depend on the pair's orientation, as
    /// x_j − x_i = −x_ij and ∇W_ij = (W'/r) x_ij), `sfw` is fw for the pair (i, j > i) and −fw for
    /// (j, i), so that (x sfw) ω_j is ω_j ∇_i W_ij.
    #[inline(always)]
    fn add(&mut self, x: Vec2, fw: f64, sfw: f64, nb: &RowFields, rho: f64, vel: Vec2) {
        let w = nb.vol;
        let fww = fw * w;
        self.b[0] -= (x[0] * x[0]) * fww;
        self.b[1] -= (x[0] * x[1]) * fww;
        self.b[2] -= (x[1] * x[1]) * fww;
        let (g0, g1) = ((x[0] * sfw) * w, (x[1] * sfw) * w);
        self.gc = [self.gc[0] + g0, self.gc[1] + g1];
        let d_rho = nb.rho - rho;
        self.gr = [self.gr[0] + g0 * d_rho, self.gr[1] + g1 * d_rho];
        let dv = nb.vel - vel;
        let gv = &mut self.gv;
        *gv = [gv[0] + dv[0] * g0, gv[1] + dv[0] * g1, gv[2] + dv[1] * g0, gv[3] + dv[1] * g1];
    }
}

/// The gradient pass's block of rows for n rows: long enough that few of a block's entries lie
/// below it (a row's neighbours reach ~4 lattice lines back, 1 280 rows at 102 400 particles),
/// short enough for the block's running sums (88 B a row) to stay in L2 and for sixteen blocks to
/// share out among threads. Measured at 102 400 particles, 1 thread, as the gradients phase over
/// the flux phase of a step (the host's speed moved by a fifth between runs): median 0.73 row by
/// row (13 runs), 0.64 with blocks of 3 072 to 5 120 rows (28 runs; 0.55–0.76 run by run).
fn block_len(n: usize) -> usize {
    (n / 16).clamp(512, 4096)
}

/// The renormalised gradients ∇ρ_i = B_i⁻¹ Σ_j ω_j (ρ_j − ρ_i) ∇W_ij and ∇v_i (S-7) of every row,
/// and ∇C_i = Σ_j ω_j ∇W_ij (eq. 6), which is the same sum without the difference, each sum in
/// the row's order. Rows where `first_order(i)` get zero gradients (they still get ∇C).
///
/// Each pair's geometry is read once. The rows go by blocks of consecutive rows, in parallel: a
/// row adds its entries j > i to its own sums and gives the pair's entry to row j's sums when j
/// is in the block (while the pair's values are in cache: reading them again from row j, where
/// they lie in row i's part of the pair arrays, missed the cache). A row's entries j below its
/// block are added first, by the row itself. Rows sort their entries, so every row's sum is still
/// taken in its entries' order: lower block, then the block's rows in order, then j > i; the
/// same bits as the row-by-row pass, for any block length.
pub fn gradients(inp: GradientInputs, first_order: impl Fn(usize) -> bool + Sync, out: GradientOutputs) {
    let block = block_len(out.grad_rho.len());
    gradients_by_blocks(inp, first_order, out, block);
}

/// [`gradients`] by blocks of `block` rows (1: row by row, each row all its own entries).
#[inline(always)]
fn gradients_by_blocks(
    inp: GradientInputs,
    first_order: impl Fn(usize) -> bool + Sync,
    out: GradientOutputs,
    block: usize,
) {
    let GradientInputs { nl, geo, rows, det_ref } = inp;
    let GradientOutputs { grad_rho, grad_v, grad_c, scratch } = out;
    let n = grad_rho.len();
    crate::neighbors::resize_with_room(scratch, n, RowSums::default());
    let (col, pair_of) = (&nl.col[..], &nl.pair_of[..]);
    grad_rho
        .par_chunks_mut(block)
        .zip(grad_v.par_chunks_mut(block))
        .zip(grad_c.par_chunks_mut(block))
        .zip(scratch[..n].par_chunks_mut(block))
        .enumerate()
        .for_each(|(c, (((out_r, out_v), out_c), sums))| {
            let s = c * block;
            let e = s + sums.len();
            // the entries j < s, first in each row's order
            for (i, acc) in (s..e).zip(sums.iter_mut()) {
                *acc = RowSums::default();
                let (rho_i, vel_i) = (rows[i].rho, rows[i].vel);
                for en in nl.row(i) {
                    let j = col[en] as usize;
                    if j >= s {
                        break;
                    }
                    let p = pair_of[en] as usize;
                    let fw = geo.fw[p];
                    acc.add(geo.x[p], fw, -fw, &rows[j], rho_i, vel_i);
                }
            }
            for i in s..e {
                let mut acc = sums[i - s];
                let ri = &rows[i];
                let (rho_i, vel_i) = (ri.rho, ri.vel);
                for en in nl.split_row(i).1 {
                    let j = col[en] as usize;
                    let p = pair_of[en] as usize;
                    let (x, fw) = (geo.x[p], geo.fw[p]);
                    let rj = &rows[j];
                    acc.add(x, fw, fw, rj, rho_i, vel_i);
                    if j < e {
                        sums[j - s].add(x, fw, -fw, ri, rj.rho, rj.vel);
                    }
                }
                let k = i - s;
                out_c[k] = Vec2::new(acc.gc[0], acc.gc[1]);
                if first_order(i) {
                    (out_r[k], out_v[k]) = (Vec2::zeros(), Mat2::zeros());
                    continue;
                }
                let [b00, b01, b11] = acc.b;
                let (b, g_rho, g_v) = (
                    Mat2::new(b00, b01, b01, b11),
                    Vec2::new(acc.gr[0], acc.gr[1]),
                    Mat2::new(acc.gv[0], acc.gv[1], acc.gv[2], acc.gv[3]),
                );
                let binv = renormalisation_inverse(&b, det_ref);
                out_r[k] = binv * g_rho;
                // row a of ∇v is B⁻¹ G(v_a):  ∇v = G_v B⁻ᵀ
                out_v[k] = g_v * binv.transpose();
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Domain;
    use crate::kernel::{Kernel, WendlandC2};
    use crate::rng::SplitMix64;

    /// On a 20 %-jittered lattice in a walled box, the renormalised gradients of linear ρ and v
    /// are exact (to 1e-9 of the field's slope) at every particle with a full support, while the
    /// raw SPH gradient is not (the test would not notice the renormalisation missing); ∇C is
    /// `PairGeometry::grad_c` to the bit at every row; rows marked first order get zeros.
    #[test]
    fn gradients_are_exact_for_linear_fields() {
        let (n, dx) = (30usize, 1.0 / 30.0);
        let kernel = WendlandC2::new(2.0 * dx);
        let domain = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [false, false] };
        let mut g = SplitMix64(5);
        let x: Vec<Vec2> = (0..n * n)
            .map(|q| {
                let (a, b) = ((q % n) as f64, (q / n) as f64);
                Vec2::new((a + 0.5 + 0.2 * g.uniform_pm1()) * dx, (b + 0.5 + 0.2 * g.uniform_pm1()) * dx)
            })
            .collect();
        let vol: Vec<f64> = (0..n * n).map(|_| dx * dx * (1.0 + 0.1 * g.uniform_pm1())).collect();
        let (grad_rho_exact, grad_v_exact) = (Vec2::new(0.3, -0.2), Mat2::new(0.5, -1.5, 2.0, 0.25));
        let rho: Vec<f64> = x.iter().map(|p| 1.0 + grad_rho_exact.dot(p)).collect();
        let vel: Vec<Vec2> = x.iter().map(|p| Vec2::new(-0.1, 0.4) + grad_v_exact * p).collect();
        let mut nl = NeighborList::default();
        nl.build(&x, &domain, kernel.support());
        let mut geo = PairGeometry::default();
        geo.compute(&nl, &x, &domain, &kernel);
        let (mut gr, mut gv, mut gc) =
            (vec![Vec2::zeros(); n * n], vec![Mat2::zeros(); n * n], vec![Vec2::zeros(); n * n]);
        let rows: Vec<RowFields> = (0..n * n).map(|i| RowFields { vol: vol[i], rho: rho[i], vel: vel[i] }).collect();
        let inputs = GradientInputs { nl: &nl, geo: &geo, rows: &rows, det_ref: 0.0 };
        let marked = |i: usize| i % 97 == 0;
        let mut scratch = Vec::new();
        gradients(
            inputs,
            marked,
            GradientOutputs { grad_rho: &mut gr, grad_v: &mut gv, grad_c: &mut gc, scratch: &mut scratch },
        );
        let mut reference = Vec::new();
        geo.grad_c(&nl, &vol, &mut reference);
        let (mut checked, mut raw_worst) = (0, 0.0f64);
        for i in 0..n * n {
            assert_eq!(
                [gc[i][0].to_bits(), gc[i][1].to_bits()],
                [reference[i][0].to_bits(), reference[i][1].to_bits()]
            );
            if marked(i) {
                assert_eq!((gr[i], gv[i]), (Vec2::zeros(), Mat2::zeros()), "row {i}");
                continue;
            }
            if (x[i] - Vec2::new(0.5, 0.5)).amax() > 0.5 - kernel.support() {
                continue;
            }
            checked += 1;
            assert!((gr[i] - grad_rho_exact).amax() < 1e-9, "row {i}: {}", gr[i]);
            assert!((gv[i] - grad_v_exact).amax() < 1e-9, "row {i}: {}", gv[i]);
            let raw: Vec2 = nl
                .row(i)
                .map(|e| geo.grad_w(&nl, i, e) * (vol[nl.col[e] as usize] * (rho[nl.col[e] as usize] - rho[i])))
                .sum();
            raw_worst = raw_worst.max((raw - grad_rho_exact).amax());
        }
        assert!(checked > 200, "{checked} particles checked");
        // any block length gives the same bits; block 1 is the row-by-row pass (every row adds all
        // its own entries), 13 and 128 split rows' neighbours between blocks, n is one block
        for block in [1, 13, 128, n * n] {
            let (mut gr_b, mut gv_b, mut gc_b) =
                (vec![Vec2::zeros(); n * n], vec![Mat2::zeros(); n * n], vec![Vec2::zeros(); n * n]);
            let out =
                GradientOutputs { grad_rho: &mut gr_b, grad_v: &mut gv_b, grad_c: &mut gc_b, scratch: &mut scratch };
            gradients_by_blocks(inputs, marked, out, block);
            let bits = |v: &[Vec2]| v.iter().flat_map(|a| [a[0].to_bits(), a[1].to_bits()]).collect::<Vec<_>>();
            let mbits = |v: &[Mat2]| {
                v.iter().flat_map(|a| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>()).collect::<Vec<_>>()
            };
            assert_eq!((bits(&gr_b), bits(&gc_b), mbits(&gv_b)), (bits(&gr), bits(&gc), mbits(&gv)), "block {block}");
        }
        assert!(raw_worst > 1e-2, "the raw gradient is already exact ({raw_worst}): the test tests nothing");
    }

    /// TVD-type properties: the limited slope lies between 0 and both arguments when they
    /// agree in sign (so φ_L stays between φ_i and φ_j), and is 0 at extrema.
    #[test]
    fn limiters_are_tvd() {
        let vals = [-2.0, -0.7, -1e-3, 0.0, 1e-3, 0.4, 1.0, 3.0];
        for &a in &vals {
            for &b in &vals {
                for l in [VanLeer::lim(a, b), Minmod::lim(a, b)] {
                    if a * b <= 0.0 {
                        assert_eq!(l, 0.0);
                    } else {
                        assert!(l * a > 0.0);
                        // |Lim| ≤ 2 min(|a|,|b|) keeps φ_L within [φ_i, φ_j] (factor ½ in S-8).
                        assert!(l.abs() <= 2.0 * a.abs().min(b.abs()) + 1e-15);
                    }
                }
                assert!(Minmod::lim(a, b).abs() <= a.abs().min(b.abs()));
            }
        }
        assert_eq!(VanLeer::lim(1.0, 1.0), 1.0);
        assert_eq!(Unlimited::lim(0.3, -5.0), 0.3);
    }

    #[test]
    fn renormalisation_rejects_degenerate() {
        let b = Mat2::new(1.0, 0.0, 0.0, 1.0);
        assert_eq!(renormalisation_inverse(&b, 1.0), Mat2::identity());
        assert_eq!(renormalisation_inverse(&(b * 0.4), 1.0), Mat2::zeros());
        let skew = Mat2::new(1.0, 0.0, 0.0, 1e-4) * 100.0;
        assert_eq!(renormalisation_inverse(&skew, 1.0), Mat2::zeros());
    }

    /// Each lane of lim4 is lim to the bit, for every limiter, at signed zeros, infinities and NaN.
    #[test]
    fn four_lanes_are_the_scalar_limiter() {
        fn check<L: Limiter>() {
            let vals = [-2.0, -0.7, -1e-3, -0.0, 0.0, 1e-300, 0.4, 3.0, f64::INFINITY, f64::NAN];
            for &a in &vals {
                for w in vals.chunks(4).chain([&vals[6..10]]) {
                    let b = F4::from_fn(|k| w[k % w.len()]);
                    let l = L::lim4(F4::splat(a), b);
                    for k in 0..4 {
                        assert!(crate::lanes::same_bits(l, k, L::lim(a, b.0[k])), "{a} {}", b.0[k]);
                    }
                }
            }
        }
        check::<VanLeer>();
        check::<Minmod>();
        check::<Unlimited>();
        check::<FirstOrder>();
    }
}
