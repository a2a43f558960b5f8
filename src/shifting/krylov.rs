//! Krylov solvers of the IIPS Newton loop: MINRES (the default), a Tikhonov-damped CG, and faer's
//! CG, BiCGSTAB and LSMR behind [`faer_solve`]; [`solve`] picks one (`shifting.solver`).
//!
//! The seam a distributed run needs: a solver sees its system only through a
//! [`LinearOperator`] (the product S x) and [`Reductions`] (every dot product, norm, sum and
//! maximum). IIPS's Newton loop takes its own reductions (h·L∞ and L2 of ∇C, the mean
//! displacement, the largest step) from the same [`Reductions`]. In one process they reduce in
//! index order; across processes, this type is the one place that adds the reduction over
//! ranks. faer's three solvers reduce inside faer and stay single-process back-ends.
//!
//! MINRES (Paige & Saunders 1975) for symmetric, possibly indefinite and singular-but-consistent
//! systems, from a zero initial guess.
//!
//! faer 0.24 ships conjugate gradients, BiCGSTAB and LSMR but no MINRES; this one is written on
//! a [`LinearOperator`] (IIPS passes the block product of [`BlockSym`]). It stops on the **true
//! relative residual** ‖b − S y‖ ≤ rtol ‖b‖ (the MINRES recurrence gives ‖r_k‖ = |η_k| exactly in
//! exact arithmetic), not on SciPy's backward-error test, which stopped the prototype's inner
//! solves with the residual barely reduced (method.md §9.1b). The true residual is recomputed once
//! at exit and reported.

use super::across::{Across, OneProcess};
use super::blockmat::BlockSym;
use super::exact_sum::ExactSum;
use crate::Vec2;
use rayon::prelude::*;

/// Krylov method for the inner solve (`shifting.solver`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KrylovSolver {
    Minres,
    /// Tikhonov-damped least squares by CG on the normal equations (see [`tikhonov_cg`]).
    TikhonovCg,
    Cg,
    Bicgstab,
    Lsmr,
}

/// Stopping and damping settings of an inner solve.
#[derive(Clone, Copy, Debug)]
pub struct InnerSettings {
    pub rtol: f64,
    pub max_iter: usize,
    /// Tikhonov damping μ of `TikhonovCg`, relative to the mean |diagonal| of S.
    pub damping: f64,
}

/// A goal on the residual's largest 2-block instead of its L2 norm (MINRES only): the solve also
/// stops once max_k scale_k ‖(r_2k, r_2k+1)‖ < target, r = b − S y. For IIPS, with b = −ω∘∇C and
/// scale_k = h/ω_k, that is the linearised h·L∞(∇C) after the step (method.md §8.2): the quantity
/// the Newton loop's stop test reads, rather than ‖r‖₂, most of which sits in near-null modes that
/// bounded moves cannot remove (§8.3).
#[derive(Clone, Copy, Debug)]
pub struct LinfGoal<'a> {
    pub scale: &'a [f64],
    pub target: f64,
}

/// The block matrix S with the refresh of other processes' entries before each product
/// ([`LinearOperator::sync`]).
pub struct Synced<'a> {
    pub s: &'a BlockSym,
    pub sync: &'a dyn Fn(&mut [f64]),
}

impl LinearOperator for Synced<'_> {
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        self.s.apply(x, out)
    }
    fn sync(&self, x: &mut [f64]) {
        (self.sync)(x)
    }
}

/// Solves S y = b (y overwritten, from zero) for the symmetric sparse S with `solver`. Returns
/// the iterations and the true relative residual ‖b − S y‖/‖b‖. `goal` applies to MINRES only;
/// only MINRES refreshes other processes' entries (the others are one process's).
#[allow(clippy::too_many_arguments)]
pub fn solve(
    solver: KrylovSolver,
    op: &Synced,
    b: &[f64],
    y: &mut [f64],
    set: InnerSettings,
    red: &Reductions,
    ws: &mut MinresWorkspace,
    goal: Option<LinfGoal>,
) -> (usize, f64) {
    let s = op.s;
    match solver {
        KrylovSolver::Minres => {
            let info = minres(op, red, b, y, set.rtol, set.max_iter, ws, goal);
            (info.iterations, info.rel_residual)
        }
        KrylovSolver::TikhonovCg => {
            let n = b.len();
            let diag = red.sum(s.abs_diagonal());
            let mu = set.damping * diag / red.count(n).max(1) as f64;
            let info = tikhonov_cg(op, red, b, y, mu, set.rtol, set.max_iter);
            (info.iterations, info.rel_residual)
        }
        KrylovSolver::Cg | KrylovSolver::Bicgstab | KrylovSolver::Lsmr => {
            let method = match solver {
                KrylovSolver::Cg => FaerMethod::Cg,
                KrylovSolver::Bicgstab => FaerMethod::Bicgstab,
                _ => FaerMethod::Lsmr,
            };
            let its = faer_solve(method, s.to_csc().as_ref(), b, y, set.rtol, set.max_iter);
            let mut sy = vec![0.0; y.len()];
            s.apply(y, &mut sy);
            let bn = red.dot(b, b).sqrt();
            (its, if bn > 0.0 { red.distance(&sy, b) / bn } else { 0.0 })
        }
    }
}

/// Outcome of one MINRES solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct MinresInfo {
    pub iterations: usize,
    /// ‖b − S y‖/‖b‖, recomputed from y at exit.
    pub rel_residual: f64,
    pub converged: bool,
}

#[derive(Default, Clone, Debug)]
pub struct MinresWorkspace {
    v_prev: Vec<f64>,
    v: Vec<f64>,
    p: Vec<f64>,
    w_prev2: Vec<f64>,
    w_prev: Vec<f64>,
    /// With a [`LinfGoal`]: the residual r = b − S y and S w of the last two directions.
    r: Vec<f64>,
    sw_prev2: Vec<f64>,
    sw_prev: Vec<f64>,
}

/// The global reductions of IIPS and its Krylov solvers. Each takes the values of this
/// process's particles or unknowns, in index order, and returns the reduction over all of them
/// and over every process ([`Across`]). Sums are exact before their one rounding
/// ([`ExactSum`]), so they do not depend on the order of the terms, on the thread count or on
/// how the terms are split over processes: a run split over ranks sums to the serial run's bits.
/// `counted` (per unknown, when given) leaves out the entries of the unknowns another process
/// owns from [`Reductions::dot`] and [`Reductions::distance`].
#[derive(Clone, Copy)]
pub struct Reductions<'a> {
    pub across: &'a dyn Across,
    pub counted: Option<&'a [bool]>,
}

impl Default for Reductions<'static> {
    fn default() -> Self {
        Reductions { across: &OneProcess, counted: None }
    }
}

impl Reductions<'_> {
    pub fn sum(&self, local: impl Iterator<Item = f64>) -> f64 {
        self.across.sum(local.collect()).value()
    }
    /// Whether unknown `k` is one this process counts (its own).
    pub fn counts(&self, k: usize) -> bool {
        self.counted.is_none_or(|c| c[k])
    }
    /// The largest of non-negative values (0 when there are none).
    pub fn max(&self, local: impl Iterator<Item = f64>) -> f64 {
        self.across.max(local.fold(0.0, f64::max))
    }
    pub fn sum_vec2(&self, local: impl Iterator<Item = Vec2>) -> Vec2 {
        let (mut x, mut y) = (ExactSum::new(), ExactSum::new());
        local.for_each(|v| {
            x.add(v[0]);
            y.add(v[1]);
        });
        Vec2::new(self.across.sum(x).value(), self.across.sum(y).value())
    }
    /// The number of items counted over all processes.
    pub fn count(&self, local: usize) -> usize {
        self.across.count(local as u64) as usize
    }
    pub fn dot(&self, a: &[f64], b: &[f64]) -> f64 {
        self.sum_pairs(a, b, |x, y| x * y)
    }
    /// ‖a − b‖₂.
    pub fn distance(&self, a: &[f64], b: &[f64]) -> f64 {
        self.sum_pairs(a, b, |x, y| (y - x) * (y - x)).sqrt()
    }
    /// Σ_c f(a_c, b_c) over the counted entries, in parallel chunks (exact, so the same bits on
    /// any thread count). The vectors hold two entries per unknown (x and y), and the two terms
    /// of an unknown are added in floating point first: a particle's pair is on one process, and
    /// the exact sum has half the terms.
    fn sum_pairs(&self, a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> f64 + Sync) -> f64 {
        debug_assert_eq!(a.len(), b.len());
        let counted = self.counted;
        let part = a
            .par_chunks(CHUNK)
            .zip(b.par_chunks(CHUNK))
            .enumerate()
            .fold(ExactSum::new, |mut s, (c, (ac, bc))| {
                // (an odd tail, outside IIPS, is a term of its own)
                let pair = |(x, y): (&[f64], &[f64])| match x.len() {
                    2 => f(x[0], y[0]) + f(x[1], y[1]),
                    _ => f(x[0], y[0]),
                };
                let terms = ac.chunks(2).zip(bc.chunks(2)).map(pair);
                match counted {
                    None => terms.for_each(|t| s.add(t)),
                    Some(m) => {
                        terms.zip(&m[c * CHUNK / 2..]).filter(|(_, &mine)| mine).for_each(|(t, _)| s.add(t));
                    }
                }
                s
            })
            .reduce(ExactSum::new, |mut s, t| {
                s.merge(&t);
                s
            });
        self.across.sum(part).value()
    }
}

/// A linear system's product out = S x (for a distributed S: of this process's rows).
pub trait LinearOperator {
    fn apply(&self, x: &[f64], out: &mut [f64]);
    /// Makes the entries of `x` that other processes own theirs (before a product); nothing in
    /// one process.
    fn sync(&self, _x: &mut [f64]) {}
}

impl<F: Fn(&[f64], &mut [f64])> LinearOperator for F {
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        self(x, out)
    }
}

/// One chunk of MINRES's goal vectors: S w_k, the residual r and the goal's scale.
type GoalChunk<'a> = (&'a mut [f64], &'a mut [f64], &'a [f64]);

/// Entries per task of MINRES's element-wise vector updates (run in parallel; the same
/// arithmetic per entry, so the same bits as in order). The dot products are exact sums ([`Reductions`]).
const CHUNK: usize = 4096;

/// Solves S y = b for y (overwritten; starts from 0) for the operator `s`, stopping on the true
/// relative residual `rtol` or, given `goal`, on the [`LinfGoal`]. The residual vector is carried by the
/// recurrence r_k = r_{k−1} − γη S w_k with S w_k = (S v_k − ρ3 S w_{k−2} − ρ2 S w_{k−1})/ρ1
/// (S v_k is the Lanczos product already computed), so the goal costs no extra product; y's
/// update is the same arithmetic with or without it.
#[allow(clippy::too_many_arguments)]
pub fn minres(
    s: &impl LinearOperator,
    red: &Reductions,
    b: &[f64],
    y: &mut [f64],
    rtol: f64,
    max_iter: usize,
    ws: &mut MinresWorkspace,
    goal: Option<LinfGoal>,
) -> MinresInfo {
    let n = b.len();
    y.iter_mut().for_each(|v| *v = 0.0);
    let beta1 = red.dot(b, b).sqrt();
    if beta1 == 0.0 {
        return MinresInfo { iterations: 0, rel_residual: 0.0, converged: true };
    }
    let MinresWorkspace { v_prev, v, p, w_prev2, w_prev, r, sw_prev2, sw_prev } = ws;
    for buf in [&mut *v_prev, &mut *v, &mut *p, &mut *w_prev2, &mut *w_prev] {
        buf.clear();
        buf.resize(n, 0.0);
    }
    if let Some(g) = &goal {
        debug_assert_eq!(2 * g.scale.len(), n);
        for buf in [&mut *sw_prev2, &mut *sw_prev] {
            buf.clear();
            buf.resize(n, 0.0);
        }
        r.clear();
        r.extend_from_slice(b);
    }
    v.iter_mut().zip(b).for_each(|(vi, bi)| *vi = bi / beta1);
    let (mut beta, mut eta) = (beta1, beta1);
    let (mut gamma_prev, mut gamma) = (1.0f64, 1.0f64);
    let (mut sigma_prev, mut sigma) = (0.0f64, 0.0f64);
    let mut it = 0;
    let mut converged = false;
    while it < max_iter {
        it += 1;
        // Lanczos step.
        s.sync(v);
        s.apply(v, p);
        let alpha = red.dot(v, p);
        p.par_chunks_mut(CHUNK).zip(v.par_chunks(CHUNK).zip(v_prev.par_chunks(CHUNK))).for_each(|(pc, (vc, uc))| {
            for k in 0..pc.len() {
                pc[k] -= alpha * vc[k] + beta * uc[k];
            }
        });
        let beta_next = red.dot(p, p).sqrt();
        // QR update of the tridiagonal matrix by Givens rotations.
        let delta = gamma * alpha - gamma_prev * sigma * beta;
        let rho1 = (delta * delta + beta_next * beta_next).sqrt();
        let rho2 = sigma * alpha + gamma_prev * gamma * beta;
        let rho3 = sigma_prev * beta;
        if rho1 == 0.0 {
            break;
        }
        let gamma_next = delta / rho1;
        let sigma_next = beta_next / rho1;
        // One pass over the vectors, chunk by chunk in parallel (element-wise: the same bits as
        // one loop after the other): w_k = (v_k − ρ3 w_{k−2} − ρ2 w_{k−1})/ρ1 into w_prev2;
        // y += γ_{k+1} η w_k; with a goal, S w_k (from S v_k = p + α v_k + β v_{k−1}, p having
        // been orthogonalised in place) into sw_prev2, r −= γ_{k+1} η S w_k and the goal's
        // measure (squared; a max: the same in any order); the next Lanczos vector p/β_{k+1}
        // into v_prev, read before it is overwritten.
        let step = gamma_next * eta;
        let next_v = beta_next > 0.0;
        let (vv, w1v, pv) = (&*v, &*w_prev, &*p);
        let update = |o: usize, wc: &mut [f64], yc: &mut [f64], uc: &mut [f64], goal: Option<GoalChunk>| -> f64 {
            let mut worst = 0.0f64;
            for k in 0..wc.len() {
                let w = (vv[o + k] - rho3 * wc[k] - rho2 * w1v[o + k]) / rho1;
                wc[k] = w;
                yc[k] += step * w;
            }
            if let Some((sc, rc, scale)) = goal {
                for k in 0..sc.len() {
                    let sv = pv[o + k] + alpha * vv[o + k] + beta * uc[k];
                    let sw = (sv - rho3 * sc[k] - rho2 * sw_prev[o + k]) / rho1;
                    sc[k] = sw;
                    rc[k] -= step * sw;
                }
                worst = scale
                    .iter()
                    .zip(rc.chunks_exact(2))
                    .fold(0.0, |m, (s, rk)| m.max(s * s * (rk[0] * rk[0] + rk[1] * rk[1])));
            }
            if next_v {
                for k in 0..uc.len() {
                    uc[k] = pv[o + k] / beta_next;
                }
            }
            worst
        };
        let chunks = w_prev2.par_chunks_mut(CHUNK).zip(y.par_chunks_mut(CHUNK)).zip(v_prev.par_chunks_mut(CHUNK));
        let goal_met = match &goal {
            Some(g) => {
                let local = chunks
                    .zip(sw_prev2.par_chunks_mut(CHUNK).zip(r.par_chunks_mut(CHUNK)))
                    .enumerate()
                    .map(|(c, (((wc, yc), uc), (sc, rc)))| {
                        let o = c * CHUNK;
                        let scale = &g.scale[o / 2..(o + rc.len()) / 2];
                        update(o, wc, yc, uc, Some((sc, rc, scale)))
                    })
                    .reduce(|| 0.0, f64::max);
                red.max(std::iter::once(local)) < g.target * g.target
            }
            None => {
                chunks.enumerate().for_each(|(c, ((wc, yc), uc))| {
                    update(c * CHUNK, wc, yc, uc, None);
                });
                false
            }
        };
        std::mem::swap(w_prev2, w_prev);
        std::mem::swap(sw_prev2, sw_prev);
        // v_prev now holds the next Lanczos vector (when β_{k+1} > 0).
        std::mem::swap(v_prev, v);
        eta *= -sigma_next;
        beta = beta_next;
        gamma_prev = gamma;
        gamma = gamma_next;
        sigma_prev = sigma;
        sigma = sigma_next;
        if eta.abs() <= rtol * beta1 || beta_next == 0.0 {
            converged = true;
            break;
        }
        if goal_met {
            break;
        }
    }
    // True residual, recomputed.
    s.sync(y);
    s.apply(y, p);
    let rel = red.distance(p, b) / beta1;
    MinresInfo { iterations: it, rel_residual: rel, converged: converged && rel <= 2.0 * rtol }
}

/// Tikhonov-damped least squares, min ‖S y − b‖² + μ²‖y‖², for symmetric S: conjugate gradients
/// on the normal equations (S² + μ²I) y = S b (SPD for μ > 0), from zero, stopping on the
/// normal-equation residual ≤ rtol ‖S b‖. Components of b along eigenvectors with |λ| ≪ μ — the
/// near-null solenoidal modes of the IIPS matrix (§8.3) — are damped instead of amplified.
/// Returns (iterations, true relative residual ‖b − S y‖/‖b‖).
pub fn tikhonov_cg(
    s: &impl LinearOperator,
    red: &Reductions,
    b: &[f64],
    y: &mut [f64],
    mu: f64,
    rtol: f64,
    max_iter: usize,
) -> MinresInfo {
    let n = b.len();
    y.iter_mut().for_each(|v| *v = 0.0);
    let mut c = vec![0.0; n];
    s.apply(b, &mut c);
    let mut r = c.clone();
    let mut p = r.clone();
    let mut t = vec![0.0; n];
    let mut q = vec![0.0; n];
    let c_norm = red.dot(&c, &c).sqrt();
    let mut rr = red.dot(&r, &r);
    let mut it = 0;
    let mut converged = c_norm == 0.0;
    while !converged && it < max_iter {
        it += 1;
        s.apply(&p, &mut t);
        s.apply(&t, &mut q);
        for k in 0..n {
            q[k] += mu * mu * p[k];
        }
        let alpha = rr / red.dot(&p, &q);
        for k in 0..n {
            y[k] += alpha * p[k];
            r[k] -= alpha * q[k];
        }
        let rr_new = red.dot(&r, &r);
        converged = rr_new.sqrt() <= rtol * c_norm;
        let beta = rr_new / rr;
        rr = rr_new;
        for k in 0..n {
            p[k] = r[k] + beta * p[k];
        }
    }
    s.apply(y, &mut t);
    let bn = red.dot(b, b).sqrt();
    let res = red.distance(&t, b);
    MinresInfo { iterations: it, rel_residual: if bn > 0.0 { res / bn } else { 0.0 }, converged }
}

/// faer's matrix-free Krylov methods, for comparison with MINRES (`shifting.solver`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaerMethod {
    /// Conjugate gradients (S is indefinite: not safe).
    Cg,
    Bicgstab,
    /// LSMR (least squares; two mat-vecs per iteration).
    Lsmr,
}

/// Solves S y = b with faer's `method` from y = 0 (no preconditioner), to relative tolerance
/// `rtol` in at most `max_iter` iterations; returns the iterations (`max_iter` when faer reports
/// failure). A non-finite result is replaced by zero. (faer's parameter structs are
/// non-exhaustive: they are built from their defaults.)
pub fn faer_solve(
    method: FaerMethod,
    s: faer::sparse::SparseColMatRef<'_, u32, f64>,
    b: &[f64],
    y: &mut [f64],
    rtol: f64,
    max_iter: usize,
) -> usize {
    use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
    use faer::matrix_free::{bicgstab, conjugate_gradient as cg, lsmr, IdentityPrecond};
    use faer::{MatMut, MatRef, Par};
    let (n, par) = (b.len(), Par::Seq);
    y.iter_mut().for_each(|v| *v = 0.0);
    let rhs = MatRef::from_column_major_slice(b, n, 1);
    let out = MatMut::from_column_major_slice_mut(y, n, 1);
    let pc = IdentityPrecond { dim: n };
    let iters = match method {
        FaerMethod::Cg => {
            let mut params = cg::CgParams::<f64>::default();
            (params.rel_tolerance, params.max_iters) = (rtol, max_iter);
            let mut mem = MemBuffer::new(cg::conjugate_gradient_scratch(pc, s, 1, par));
            cg::conjugate_gradient(out, pc, s, rhs, params, |_| {}, par, MemStack::new(&mut mem))
                .map(|i| i.iter_count)
                .ok()
        }
        FaerMethod::Bicgstab => {
            let mut params = bicgstab::BicgParams::<f64>::default();
            (params.rel_tolerance, params.max_iters) = (rtol, max_iter);
            let mut mem = MemBuffer::new(bicgstab::bicgstab_scratch(pc, pc, s, 1, par));
            bicgstab::bicgstab(out, pc, pc, s, rhs, params, |_| {}, par, MemStack::new(&mut mem))
                .map(|i| i.iter_count)
                .ok()
        }
        FaerMethod::Lsmr => {
            let mut params = lsmr::LsmrParams::<f64>::default();
            (params.rel_tolerance, params.max_iters) = (rtol, max_iter);
            // faer 0.24.4's lsmr_scratch under-reports its workspace (it panicked with a 9 kB
            // shortfall on 1152 unknowns): add room for 4 vectors.
            let mut mem = MemBuffer::new(lsmr::lsmr_scratch(pc, s, 1, par).and(StackReq::new::<f64>(4 * n)));
            lsmr::lsmr(out, pc, s, rhs, params, |_| {}, par, MemStack::new(&mut mem)).map(|i| i.iter_count).ok()
        }
    };
    if y.iter().any(|v| !v.is_finite()) {
        y.iter_mut().for_each(|v| *v = 0.0);
    }
    iters.unwrap_or(max_iter)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense_apply(a: &[Vec<f64>]) -> impl Fn(&[f64], &mut [f64]) + Sync + '_ {
        move |x, out| {
            for (i, row) in a.iter().enumerate() {
                out[i] = row.iter().zip(x).map(|(p, q)| p * q).sum();
            }
        }
    }

    /// Symmetric indefinite 3×3 and a singular consistent system: MINRES reaches the requested
    /// true residual (full convergence within n iterations in exact arithmetic).
    #[test]
    fn solves_indefinite_and_singular_consistent() {
        let a = vec![vec![2.0, 1.0, 0.0], vec![1.0, -3.0, 0.5], vec![0.0, 0.5, 1.0]];
        let b = [1.0, 2.0, -1.0];
        let mut y = [0.0; 3];
        let mut ws = MinresWorkspace::default();
        let info = minres(&dense_apply(&a), &Reductions::default(), &b, &mut y, 1e-12, 50, &mut ws, None);
        assert!(info.converged && info.rel_residual < 1e-11, "{info:?}");
        // 1-D periodic Laplacian (singular, null space = constants), consistent rhs (zero mean).
        let n = 8;
        let l: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if i == j {
                            2.0
                        } else if (i + 1) % n == j || (j + 1) % n == i {
                            -1.0
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        let mean = b.iter().sum::<f64>() / n as f64;
        let b: Vec<f64> = b.iter().map(|v| v - mean).collect();
        let mut y = vec![0.0; n];
        let info = minres(&dense_apply(&l), &Reductions::default(), &b, &mut y, 1e-10, 100, &mut ws, None);
        assert!(info.converged && info.rel_residual < 1e-9, "{info:?}");
        // Started from 0 with a zero-mean rhs, the iterate stays in the range: zero mean.
        assert!(y.iter().sum::<f64>().abs() < 1e-9);
    }

    /// The residual the L∞ goal carries by recurrence is the true b − S y (to round-off), y is
    /// the same with and without a goal, and the goal stops the solve once it holds.
    #[test]
    fn linf_goal_residual_is_true() {
        let n = 12;
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let d = (i as f64 - j as f64).abs();
                        if i == j {
                            1.5 + 0.3 * (i as f64).sin()
                        } else if d <= 3.0 {
                            0.4 / d * ((i + j) as f64).cos()
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos()).collect();
        let scale = vec![1.0; n / 2];
        let mut ws = MinresWorkspace::default();
        let (mut y0, mut y1) = (vec![0.0; n], vec![0.0; n]);
        minres(&dense_apply(&a), &Reductions::default(), &b, &mut y0, 1e-14, 7, &mut ws, None);
        let never = LinfGoal { scale: &scale, target: 0.0 };
        minres(&dense_apply(&a), &Reductions::default(), &b, &mut y1, 1e-14, 7, &mut ws, Some(never));
        assert_eq!(y0, y1);
        let mut sy = vec![0.0; n];
        dense_apply(&a)(&y1, &mut sy);
        for k in 0..n {
            assert!((ws.r[k] - (b[k] - sy[k])).abs() < 1e-12, "{k}: {} vs {}", ws.r[k], b[k] - sy[k]);
        }
        let worst = |r: &[f64]| (0..n / 2).map(|k| r[2 * k].hypot(r[2 * k + 1])).fold(0.0, f64::max);
        let target = 0.5 * worst(&b);
        let mut y2 = vec![0.0; n];
        let info = minres(
            &dense_apply(&a),
            &Reductions::default(),
            &b,
            &mut y2,
            1e-14,
            50,
            &mut ws,
            Some(LinfGoal { scale: &scale, target }),
        );
        dense_apply(&a)(&y2, &mut sy);
        let r: Vec<f64> = b.iter().zip(&sy).map(|(p, q)| p - q).collect();
        assert!(worst(&r) < target && info.iterations < n, "{info:?} {} {target}", worst(&r));
    }

    /// The damped solution of a diagonal system is λb/(λ² + μ²) component by component.
    #[test]
    fn tikhonov_matches_closed_form() {
        let lam = [3.0, -2.0, 0.01, 1.0];
        let a: Vec<Vec<f64>> = (0..4).map(|i| (0..4).map(|j| if i == j { lam[i] } else { 0.0 }).collect()).collect();
        let b = [1.0, 1.0, 1.0, -2.0];
        let mut y = [0.0; 4];
        let mu = 0.5;
        let info = tikhonov_cg(&dense_apply(&a), &Reductions::default(), &b, &mut y, mu, 1e-12, 50);
        assert!(info.converged);
        for k in 0..4 {
            let exact = lam[k] * b[k] / (lam[k] * lam[k] + mu * mu);
            assert!((y[k] - exact).abs() < 1e-10, "{k}: {} vs {exact}", y[k]);
        }
    }
}
