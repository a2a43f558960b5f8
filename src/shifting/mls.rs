//! MLS II reinterpolation (method.md §9.2, (S-15) with the typo T8 corrected): for each moved
//! particle, ρ and v at the new position x̄_i from the old neighbours' values by a second-order
//! moving-least-squares fit,
//!
//! ```text
//! ψ_ij = [1, Δx, Δy, ΔxΔy, Δx², Δy²],  Δ = (x̄_i − x_j)/h
//! M_i = Σ_j ω_j W(x̄_i − x_j) ψ ψᵀ,  b_i = Σ_j ω_j W(x̄_i − x_j) φ_j ψ,  M_i a = b_i,  φ̄_i = a_0
//! ```
//!
//! solved by Cholesky on M + 1e-12 tr(M)/6 I. Fall-backs when ill-conditioned (rcond estimated
//! from the Cholesky pivots, (min L_kk / max L_kk)²): below 1e-6 or with fewer than 6 neighbours,
//! first-order MLS [1, Δx, Δy]; below 1e-8 there too, Shepard Σ ωWφ / Σ ωW.

use crate::geometry::Domain;
use crate::kernel::{Kernel, WendlandC2};
use crate::neighbors::NeighborList;
use crate::Vec2;
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

/// Counts of fall-backs in one remap.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct MlsReport {
    pub first_order: usize,
    pub shepard: usize,
}

#[derive(Clone, Copy)]
enum Fit {
    Second,
    First,
    Shepard,
}

/// Solves the N×N MLS system for the three fields (ρ, v_x, v_y); returns the values a_0 or None
/// if the estimated reciprocal condition number is below `rcond_min`.
fn solve<const N: usize>(m: SMatrix<f64, N, N>, b: [SVector<f64, N>; 3], rcond_min: f64) -> Option<[f64; 3]> {
    let tr = m.trace();
    let mut reg = m;
    for k in 0..N {
        reg[(k, k)] += 1e-12 * tr / N as f64;
    }
    let ch = reg.cholesky()?;
    let l = ch.l();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..N {
        lo = lo.min(l[(k, k)]);
        hi = hi.max(l[(k, k)]);
    }
    if hi.is_nan() || hi <= 0.0 || (lo / hi).powi(2) < rcond_min {
        return None;
    }
    Some([ch.solve(&b[0])[0], ch.solve(&b[1])[0], ch.solve(&b[2])[0]])
}

/// How the fit is used (`shifting.mls_form`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MlsForm {
    /// φ̄_i = MLS(x̄_i): the paper's Eq. (18).
    Value,
    /// φ̄_i = φ_i + MLS(x̄_i) − MLS(x_i): the fit's own smoothing cancels, so a particle that does
    /// not move keeps its values exactly (an asphodel option, not in the paper).
    Increment,
}

/// What MLS II does with the volumes (`shifting.mls_volume`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MlsVolume {
    /// The geometric volume line of ACS, sub-stepped (method.md §9.2's recommendation).
    VolumeLine,
    /// The volumes IIPS held fixed are kept, so m̄ = ρ̄ ω (an asphodel option: see
    /// docs/validation.md, "IIPS at Δ/L = 0.00625, one window").
    Frozen,
}

/// The old cloud the fields are remapped from.
pub struct Cloud<'a> {
    pub x: &'a [Vec2],
    pub vol: &'a [f64],
    pub rho: &'a [f64],
    pub vel: &'a [Vec2],
}

/// The moment sums of a fit at one point: the upper triangle of M = Σ ω_j W ψ ψᵀ and the three
/// b = Σ ω_j W φ_j ψ, and the count of neighbours with W > 0. The first-order system and the
/// Shepard sums are parts of these: ψ_0 = 1 and the first-order basis is ψ_0..ψ_2, so each of
/// their entries is summed here from the same products in the same order (the same bits as
/// summing them apart, which the tests check).
struct Moments {
    m: [[f64; 6]; 6],
    b: [[f64; 6]; 3],
    count: usize,
}

fn moments(
    point: Vec2,
    cands: impl Iterator<Item = usize>,
    c: &Cloud,
    domain: &Domain,
    kernel: &WendlandC2,
) -> Moments {
    let h = kernel.h();
    let mut mo = Moments { m: [[0.0; 6]; 6], b: [[0.0; 6]; 3], count: 0 };
    for j in cands {
        let d = domain.min_image(point - c.x[j]);
        let w = kernel.w(d.norm());
        if w <= 0.0 {
            continue;
        }
        mo.count += 1;
        let ww = c.vol[j] * w;
        let (dx, dy) = (d[0] / h, d[1] / h);
        let psi = [1.0, dx, dy, dx * dy, dx * dx, dy * dy];
        let phi = [c.rho[j], c.vel[j][0], c.vel[j][1]];
        for (a, row) in mo.m.iter_mut().enumerate() {
            for b in a..6 {
                row[b] += psi[a] * psi[b] * ww;
            }
        }
        for (bf, &p) in mo.b.iter_mut().zip(&phi) {
            let wp = ww * p;
            for (ba, &s) in bf.iter_mut().zip(&psi) {
                *ba += s * wp;
            }
        }
    }
    mo
}

/// The symmetric N×N matrix of the leading block of the upper triangle `m`.
fn leading<const N: usize>(m: &[[f64; 6]; 6]) -> SMatrix<f64, N, N> {
    SMatrix::from_fn(|a, b| m[a.min(b)][a.max(b)])
}

/// Fit of (ρ, v_x, v_y) at `point` over the old particles `cands`, with the fall-backs.
fn fit(
    point: Vec2,
    cands: impl Iterator<Item = usize>,
    c: &Cloud,
    domain: &Domain,
    kernel: &WendlandC2,
    own: usize,
) -> ([f64; 3], Fit) {
    let mo = moments(point, cands, c, domain, kernel);
    let b = |f: usize| SVector::<f64, 6>::from(mo.b[f]);
    let b3 = |f: usize| SVector::<f64, 3>::from([mo.b[f][0], mo.b[f][1], mo.b[f][2]]);
    // ψ_0 = 1: the Shepard sums Σ ω_j W and Σ ω_j W φ_j are M_00 and b_0
    let sw = mo.m[0][0];
    match (mo.count >= 6).then(|| solve(leading::<6>(&mo.m), [b(0), b(1), b(2)], 1e-6)).flatten() {
        Some(v) => (v, Fit::Second),
        None => match (mo.count >= 3).then(|| solve(leading::<3>(&mo.m), [b3(0), b3(1), b3(2)], 1e-8)).flatten() {
            Some(v) => (v, Fit::First),
            None if sw > 0.0 => ([mo.b[0][0] / sw, mo.b[1][0] / sw, mo.b[2][0] / sw], Fit::Shepard),
            None => ([c.rho[own], c.vel[own][0], c.vel[own][1]], Fit::Shepard),
        },
    }
}

/// Remaps (ρ, v) from the old cloud to the new positions `x_new` of the particles with
/// `moved[i]`; the others keep their values. Row i of `nl` holds, in ascending order, every old
/// particle j ≠ i within R of x̄_i, and may hold more (the fit skips those: W = 0): the list of the
/// old positions for a radius of R + max|x_new − x_old|, or a candidate list that covers it
/// ([`crate::neighbors::NeighborSearch::covering`]), gives the same sums in the same order.
pub fn remap(
    c: &Cloud,
    x_new: &[Vec2],
    moved: &[bool],
    nl: &NeighborList,
    form: MlsForm,
    domain: &Domain,
    kernel: &WendlandC2,
) -> (Vec<f64>, Vec<Vec2>, MlsReport) {
    let res: Vec<(f64, Vec2, Fit)> = (0..c.x.len())
        .into_par_iter()
        .map(|i| {
            if !moved[i] {
                return (c.rho[i], c.vel[i], Fit::Second);
            }
            let cands = || std::iter::once(i).chain(nl.col[nl.row(i)].iter().map(|&j| j as usize));
            let (new, f_new) = fit(x_new[i], cands(), c, domain, kernel, i);
            let (vals, f) = match form {
                MlsForm::Value => (new, f_new),
                MlsForm::Increment => {
                    let (old, f_old) = fit(c.x[i], cands(), c, domain, kernel, i);
                    let own = [c.rho[i], c.vel[i][0], c.vel[i][1]];
                    let worst = if matches!(f_new, Fit::Shepard) || matches!(f_old, Fit::Shepard) {
                        Fit::Shepard
                    } else if matches!(f_new, Fit::First) || matches!(f_old, Fit::First) {
                        Fit::First
                    } else {
                        Fit::Second
                    };
                    ([own[0] + new[0] - old[0], own[1] + new[1] - old[1], own[2] + new[2] - old[2]], worst)
                }
            };
            (vals[0], Vec2::new(vals[1], vals[2]), f)
        })
        .collect();
    let mut rep = MlsReport::default();
    let mut rho: Vec<f64> = Vec::with_capacity(res.len());
    let mut vel = Vec::with_capacity(res.len());
    for (r, v, f) in res {
        match f {
            Fit::First => rep.first_order += 1,
            Fit::Shepard => rep.shepard += 1,
            Fit::Second => {}
        }
        rho.push(r);
        vel.push(v);
    }
    (rho, vel, rep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// The list [`remap`] needs for shifts up to `max_shift`.
    fn list(x: &[Vec2], dom: &Domain, k: &WendlandC2, max_shift: f64) -> NeighborList {
        let mut nl = NeighborList::default();
        nl.build(x, dom, k.support() + max_shift * (1.0 + 1e-9));
        nl
    }

    /// Exact on quadratic fields to 1e-10 (the basis spans them; round-off of the 6×6 solve).
    #[test]
    fn exact_on_quadratics() {
        let dx = 0.1;
        let n = 24;
        let dom = Domain { lo: Vec2::zeros(), hi: Vec2::new(2.4, 2.4), periodic: [false, false] };
        let k = WendlandC2::new(1.5 * dx);
        let mut r = SplitMix64(2);
        let x: Vec<Vec2> = (0..n * n)
            .map(|i| {
                Vec2::new(((i % n) as f64 + 0.5) * dx, ((i / n) as f64 + 0.5) * dx)
                    + Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (0.2 * dx)
            })
            .collect();
        let f = |p: Vec2| 1.0 + 0.3 * p[0] - 0.7 * p[1] + 0.5 * p[0] * p[1] + 0.2 * p[0] * p[0] - 0.4 * p[1] * p[1];
        let g = |p: Vec2| Vec2::new(-0.1 + p[0] * p[0], 0.3 * p[0] * p[1] - p[1]);
        let rho: Vec<f64> = x.iter().map(|&p| f(p)).collect();
        let vel: Vec<Vec2> = x.iter().map(|&p| g(p)).collect();
        let x_new: Vec<Vec2> =
            x.iter().map(|&p| p + Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (0.25 * dx)).collect();
        let vol = vec![dx * dx; n * n];
        let cloud = Cloud { x: &x, vol: &vol, rho: &rho, vel: &vel };
        let (rn, vn, rep) =
            remap(&cloud, &x_new, &vec![true; n * n], &list(&x, &dom, &k, 0.36 * dx), MlsForm::Value, &dom, &k);
        let (ri, vi, _) =
            remap(&cloud, &x_new, &vec![true; n * n], &list(&x, &dom, &k, 0.36 * dx), MlsForm::Increment, &dom, &k);
        let mut worst: f64 = 0.0;
        for i in 0..n * n {
            let p = x_new[i];
            let m = k.support() + dx;
            if p[0] > m && p[0] < 2.4 - m && p[1] > m && p[1] < 2.4 - m {
                worst = worst.max((rn[i] - f(p)).abs()).max((vn[i] - g(p)).norm());
                worst = worst.max((ri[i] - f(p)).abs()).max((vi[i] - g(p)).norm());
            }
        }
        assert!(worst < 1e-10, "max error {worst}");
        assert_eq!(rep.shepard, 0);
    }

    /// The fit as it was first written: the second-order, first-order and Shepard sums each
    /// accumulated on their own, with nalgebra's outer products.
    fn fit_separate(
        point: Vec2,
        cands: &[usize],
        c: &Cloud,
        domain: &Domain,
        kernel: &WendlandC2,
        own: usize,
    ) -> [f64; 3] {
        let h = kernel.h();
        let mut m6 = SMatrix::<f64, 6, 6>::zeros();
        let mut b6 = [SVector::<f64, 6>::zeros(); 3];
        let mut m3 = SMatrix::<f64, 3, 3>::zeros();
        let mut b3 = [SVector::<f64, 3>::zeros(); 3];
        let (mut sw, mut swphi) = (0.0, [0.0; 3]);
        let mut count = 0;
        for &j in cands {
            let d = domain.min_image(point - c.x[j]);
            let w = kernel.w(d.norm());
            if w <= 0.0 {
                continue;
            }
            count += 1;
            let ww = c.vol[j] * w;
            let (dx, dy) = (d[0] / h, d[1] / h);
            let psi = SVector::<f64, 6>::from([1.0, dx, dy, dx * dy, dx * dx, dy * dy]);
            let psi3 = SVector::<f64, 3>::from([1.0, dx, dy]);
            let phi = [c.rho[j], c.vel[j][0], c.vel[j][1]];
            m6 += psi * psi.transpose() * ww;
            m3 += psi3 * psi3.transpose() * ww;
            for f in 0..3 {
                b6[f] += psi * (ww * phi[f]);
                b3[f] += psi3 * (ww * phi[f]);
                swphi[f] += ww * phi[f];
            }
            sw += ww;
        }
        match (count >= 6).then(|| solve(m6, b6, 1e-6)).flatten() {
            Some(v) => v,
            None => match (count >= 3).then(|| solve(m3, b3, 1e-8)).flatten() {
                Some(v) => v,
                None if sw > 0.0 => [swphi[0] / sw, swphi[1] / sw, swphi[2] / sw],
                None => [c.rho[own], c.vel[own][0], c.vel[own][1]],
            },
        }
    }

    /// The shared moment sums give the separate sums' fits to the bit: on a disordered lattice
    /// (second order), on thinned clouds (first order, Shepard) and on a lone particle.
    #[test]
    fn shared_moments_equal_separate_sums_to_the_bit() {
        let dx = 0.1;
        let n = 16;
        let dom = Domain { lo: Vec2::zeros(), hi: Vec2::new(1.6, 1.6), periodic: [true, false] };
        let k = WendlandC2::new(1.5 * dx);
        let mut r = SplitMix64(7);
        let (mut fits, mut kinds) = (0, [0usize; 3]);
        for keep in [1.0, 0.3, 0.12, 0.05] {
            let mut x = Vec::new();
            for i in 0..n * n {
                let p = Vec2::new(((i % n) as f64 + 0.5) * dx, ((i / n) as f64 + 0.5) * dx)
                    + Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (0.3 * dx);
                if r.uniform_pm1().abs() <= keep {
                    x.push(p);
                }
            }
            let m = x.len();
            let rho: Vec<f64> = (0..m).map(|_| 1000.0 + r.uniform_pm1()).collect();
            let vel: Vec<Vec2> = (0..m).map(|_| Vec2::new(r.uniform_pm1(), r.uniform_pm1())).collect();
            let vol: Vec<f64> = (0..m).map(|_| dx * dx * (1.0 + 0.1 * r.uniform_pm1())).collect();
            let cloud = Cloud { x: &x, vol: &vol, rho: &rho, vel: &vel };
            let nl = list(&x, &dom, &k, 0.3 * dx);
            for (i, &xi) in x.iter().enumerate() {
                let cands: Vec<usize> =
                    std::iter::once(i).chain(nl.col[nl.row(i)].iter().map(|&j| j as usize)).collect();
                let p = xi + Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (0.3 * dx);
                let (a, kind) = fit(p, cands.iter().copied(), &cloud, &dom, &k, i);
                let b = fit_separate(p, &cands, &cloud, &dom, &k, i);
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "particle {i} of {m}: {a:?} against {b:?}");
                fits += 1;
                kinds[kind as usize] += 1;
            }
        }
        assert!(
            fits > 300 && kinds.iter().all(|&c| c > 0),
            "{fits} fits of kinds {kinds:?}: not every fall-back reached"
        );
    }

    /// A particle with fewer than 6 neighbours falls back (first order, then Shepard) without NaN.
    #[test]
    fn sparse_neighbourhood_falls_back() {
        let dom = Domain { lo: Vec2::zeros(), hi: Vec2::new(10.0, 10.0), periodic: [false, false] };
        let k = WendlandC2::new(1.0);
        let x = vec![Vec2::new(5.0, 5.0), Vec2::new(5.5, 5.0), Vec2::new(5.0, 5.6), Vec2::new(8.0, 8.0)];
        let rho = vec![1.0, 2.0, 3.0, 4.0];
        let vel = vec![Vec2::new(1.0, 0.0); 4];
        let x_new = vec![Vec2::new(5.1, 5.1), x[1], x[2], Vec2::new(8.2, 8.0)];
        let moved = vec![true, false, false, true];
        let cloud = Cloud { x: &x, vol: &[1.0; 4], rho: &rho, vel: &vel };
        let (rn, vn, rep) = remap(&cloud, &x_new, &moved, &list(&x, &dom, &k, 0.3), MlsForm::Value, &dom, &k);
        assert!(rn.iter().all(|v| v.is_finite()) && vn.iter().all(|v| v.iter().all(|c| c.is_finite())));
        assert!(rep.first_order + rep.shepard == 2, "{rep:?}");
        assert_eq!(rn[3], 4.0); // alone: Shepard on itself
        assert!(rn[0] > 1.0 && rn[0] < 3.0);
    }

    /// The increment form leaves a particle that does not move exactly unchanged, whatever the
    /// field; the value form smooths it.
    #[test]
    fn increment_form_is_exact_at_zero_shift() {
        let dx = 0.1;
        let n = 12;
        let dom = Domain { lo: Vec2::zeros(), hi: Vec2::new(1.2, 1.2), periodic: [true, true] };
        let k = WendlandC2::new(2.0 * dx);
        let x: Vec<Vec2> =
            (0..n * n).map(|i| Vec2::new(((i % n) as f64 + 0.5) * dx, ((i / n) as f64 + 0.5) * dx)).collect();
        let rho: Vec<f64> = x.iter().map(|p| 1.0 + 0.01 * (10.0 * p[0]).sin()).collect();
        let vel = vec![Vec2::new(0.5, 0.0); n * n];
        let cloud = Cloud { x: &x, vol: &vec![dx * dx; n * n], rho: &rho, vel: &vel };
        let (ri, _, _) = remap(&cloud, &x, &vec![true; n * n], &list(&x, &dom, &k, 0.0), MlsForm::Increment, &dom, &k);
        let (rv, _, _) = remap(&cloud, &x, &vec![true; n * n], &list(&x, &dom, &k, 0.0), MlsForm::Value, &dom, &k);
        let di = ri.iter().zip(&rho).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let dv = rv.iter().zip(&rho).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(di < 1e-14, "increment form changed an unmoved particle by {di}");
        assert!(dv > 1e-6, "value form expected to smooth a short wave ({dv})");
    }
}
