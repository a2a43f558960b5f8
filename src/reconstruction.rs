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

/// Where the gradient pass writes: ∇ρ, ∇v and ∇C of every row.
pub struct GradientOutputs<'a> {
    pub grad_rho: &'a mut [Vec2],
    pub grad_v: &'a mut [Mat2],
    pub grad_c: &'a mut [Vec2],
}

/// The renormalised gradients ∇ρ_i = B_i⁻¹ Σ_j ω_j (ρ_j − ρ_i) ∇W_ij and ∇v_i (S-7) of every row,
/// and ∇C_i = Σ_j ω_j ∇W_ij (eq. 6), which is the same sum without the difference, in one pass
/// over the rows, each sum in the row's order. Rows where `first_order(i)` get zero gradients
/// (they still get ∇C).
///
/// Fused, the pass costs about 0.3 µs per particle against 0.17 + 0.30 for ∇C and the gradients
/// apart (102 400 particles, 1 thread). Four rows at a time in vector lanes (each lane walking its
/// own row) was slower than either: the gathers dominate, not the arithmetic.
pub fn gradients(inp: GradientInputs, first_order: impl Fn(usize) -> bool + Sync, out: GradientOutputs) {
    let GradientInputs { nl, geo, rows, det_ref } = inp;
    let GradientOutputs { grad_rho, grad_v, grad_c } = out;
    grad_rho.par_iter_mut().zip(grad_v.par_iter_mut()).zip(grad_c.par_iter_mut()).enumerate().for_each(
        |(i, ((gr, gv), gc))| {
            // B_i = Σ_j ω_j ∇W_ij ⊗ (x_j − x_i) (S-7a; with x_j − x_i = −x_ij and ∇W_ij = (W'/r) x_ij
            // the entry does not depend on the pair's orientation, and B is symmetric), the raw
            // gradients G_ρ, G_v and ∇C, entry by entry: the products and sums of nalgebra's
            // matrix forms, in the same order (so the same bits), without its loops (10 % faster)
            let [mut b00, mut b01, mut b11] = [0.0; 3];
            let ([mut gr0, mut gr1], [mut gv00, mut gv01, mut gv10, mut gv11], [mut gc0, mut gc1]) =
                ([0.0; 2], [0.0; 4], [0.0; 2]);
            let (rho_i, vel_i) = (rows[i].rho, rows[i].vel);
            for e in nl.row(i) {
                let j = nl.col[e] as usize;
                let p = nl.pair_of[e] as usize;
                let rj = &rows[j];
                let (x, fw, w) = (geo.x[p], geo.fw[p], rj.vol);
                let fww = fw * w;
                b00 -= (x[0] * x[0]) * fww;
                b01 -= (x[0] * x[1]) * fww;
                b11 -= (x[1] * x[1]) * fww;
                // ω_j ∇_i W_ij: W'/r x_ij for the pair (i, j > i), its opposite for (j, i)
                let sfw = if j > i { fw } else { -fw };
                let (g0, g1) = ((x[0] * sfw) * w, (x[1] * sfw) * w);
                (gc0, gc1) = (gc0 + g0, gc1 + g1);
                let d_rho = rj.rho - rho_i;
                (gr0, gr1) = (gr0 + g0 * d_rho, gr1 + g1 * d_rho);
                let dv = rj.vel - vel_i;
                (gv00, gv01, gv10, gv11) = (gv00 + dv[0] * g0, gv01 + dv[0] * g1, gv10 + dv[1] * g0, gv11 + dv[1] * g1);
            }
            let g_c = Vec2::new(gc0, gc1);
            let (b, g_rho, g_v) =
                (Mat2::new(b00, b01, b01, b11), Vec2::new(gr0, gr1), Mat2::new(gv00, gv01, gv10, gv11));
            *gc = g_c;
            if first_order(i) {
                (*gr, *gv) = (Vec2::zeros(), Mat2::zeros());
                return;
            }
            let binv = renormalisation_inverse(&b, det_ref);
            *gr = binv * g_rho;
            // row a of ∇v is B⁻¹ G(v_a):  ∇v = G_v B⁻ᵀ
            *gv = g_v * binv.transpose();
        },
    );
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
        gradients(inputs, marked, GradientOutputs { grad_rho: &mut gr, grad_v: &mut gv, grad_c: &mut gc });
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
