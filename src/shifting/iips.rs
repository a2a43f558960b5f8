//! Implicit iterative particle shifting (IIPS), method.md §8 and §9.1b.
//!
//! Newton iterations on ∇C_i(x̄) = 0 for the active particles, with the volumes frozen:
//!
//! ```text
//! for k = 1..max_outer:
//!     g = ∇C(y, ω);  if h·max|g| < τ_stop: stop
//!     S d = −ω∘g,  S = D_ω A  (S-13, symmetrised: S_ij = −ω_iω_j H_ij, S_ii = ω_i Σ_j ω_j H_ij)
//!     d ← d − mean(d)  (periodic, no frozen particles: translation null space, §8.3)
//!     trust region: max|d| ≤ 0.25Δ;  y += d
//!     optional guarded local polish (§9.1b)
//! ```
//!
//! S is assembled on the neighbour pattern (filtered from the shared
//! [`NeighborSearch`]) in 2×2 symmetric blocks ([`BlockSym`]). The inner solver
//! ([`krylov::solve`]) is MINRES from zero with a loose tolerance on the true residual (§8.4): the
//! early stop regularises the ill-conditioned, indefinite system. faer's CG (S is indefinite: not safe), BiCGSTAB and LSMR
//! are available for comparison (`shifting.solver`) and measured in examples/iips_solver_study.rs.
//! Every global reduction (h·L∞ and L2 of ∇C, the mean and largest displacement, the solvers'
//! dots) goes through [`Reductions`].
//!
//! Why MINRES with rtol 0.3 (a measured departure from §8.4's 1e-2): §8.4's figures were taken
//! with SciPy's backward-error stop, which ends long before the true residual falls. On the true
//! residual, rtol 1e-2 runs to the iteration cap, excites the near-null solenoidal modes and moves
//! particles by 1.1–1.2Δ in 14–27 outer iterations on the 20 %-random lattice; rtol 0.3 needs 5–6
//! outer iterations, 31–65 inner, and moves ≤ 0.29Δ. CG needs 265–1218 inner iterations and moved
//! 1.17Δ on smooth disorder; BiCGSTAB did not converge on random 20 %; LSMR converges but needs
//! 4–10× MINRES's inner iterations (two mat-vecs each).

use super::across::{owns, Across, OneProcess};
use super::blockmat::{Block, BlockSym};
use super::krylov::{self, InnerSettings, KrylovSolver, LinfGoal, MinresWorkspace, Reductions};
use crate::geometry::Domain;
use crate::kernel::{Kernel, WendlandC2};
use crate::neighbors::{rows_near, NeighborList, NeighborSearch};
use crate::pairs::PairGeometry;
use crate::Vec2;
use rayon::prelude::*;
use std::time::Instant;

#[derive(Clone, Copy, Debug)]
pub struct IipsParams {
    /// Trigger τ_trig on h·L∞(∇C).
    pub threshold: f64,
    /// Stop level τ_stop (default τ_trig/2).
    pub stop: f64,
    pub max_outer: usize,
    pub rtol: f64,
    pub max_inner: usize,
    /// Largest displacement of one outer step [m] (0.25Δ).
    pub trust_region: f64,
    /// Guarded 2×2 Newton polish after each outer step (§9.1b).
    pub polish: bool,
    pub solver: KrylovSolver,
    /// Initial spacing Δ [m] (for the polish step cap 0.1Δ).
    pub dx: f64,
    /// Tikhonov damping μ of `TikhonovCg`, relative to the mean |diagonal| of S.
    pub damping: f64,
    /// Stall exit: stop when an outer iteration lowers h·L∞(∇C) by less than this fraction.
    pub stall: f64,
    /// Goal of the inner solves, as a fraction of `stop`: MINRES also stops once the linearised
    /// h·L∞(∇C) after the step is below `inner_goal × stop` ([`krylov::LinfGoal`]); 0: off.
    pub inner_goal: f64,
}

/// Statistics of one activation.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct IipsReport {
    pub before: f64,
    pub after: f64,
    pub outer: usize,
    pub inner: usize,
    /// Largest total displacement |δx| [m].
    pub max_shift: f64,
    pub converged: bool,
    /// Largest true relative residual ‖S d − b‖/‖b‖ of the inner solves.
    pub worst_inner_residual: f64,
    pub polish_accepted: usize,
    /// The (last) solve ended by the stall exit.
    pub stalled: bool,
    /// Largest distance of an unknown from where the solve started it, over every outer
    /// iterate [m] (≥ `max_shift`; the trust region can take a particle further and back).
    /// Over several rounds, the sum of the rounds' (a bound on the excursion from the pass's
    /// start): how far the pass reads beyond the supports of the rows' first positions
    /// (crate::distributed checks its halo against it).
    pub max_excursion: f64,
    pub t_assemble: f64,
    pub t_solve: f64,
}

/// What the right-hand side has computed for the positions IIPS starts from (see
/// [`Iips::solve`]).
#[derive(Clone, Copy)]
pub struct Start<'a> {
    pub nl: &'a NeighborList,
    pub geo: &'a PairGeometry,
    pub grad_c: &'a [Vec2],
}

/// IIPS with its workspace.
pub struct Iips {
    pub params: IipsParams,
    pub(super) kernel: WendlandC2,
    /// The neighbour list of the iterated positions `y` (filtered from the shared service).
    pub(super) nl: NeighborList,
    geo: PairGeometry,
    pub(super) g: Vec<Vec2>,
    pub(super) y: Vec<Vec2>,
    hess: Vec<[f64; 3]>,
    /// S of the current outer iteration, and the particle of each unknown.
    mat: BlockSym,
    actives: Vec<usize>,
    rhs: Vec<f64>,
    sol: Vec<f64>,
    /// h/ω of each unknown (the inner goal's scale), set once per [`Iips::solve`].
    goal_scale: Vec<f64>,
    ws: MinresWorkspace,
    /// The neighbour service of a solve on the rows near its unknowns ([`Iips::solve`]), and
    /// those rows.
    near: NeighborSearch,
    near_rows: Vec<usize>,
}

/// A solve runs on the rows near its unknowns when those are fewer than this share of all rows.
const NEAR_SHARE: f64 = 0.5;
/// How far an unknown may move from its start in a solve on the rows near it, in trust-region
/// steps (the rows within the support and this of every unknown are held). The square's
/// localised activations at Δ/L = 0.025 move their unknowns by up to 0.6 Δ (2.4 steps).
const NEAR_STEPS: f64 = 3.0;

/// The active rows this process owns (all of them in one process).
fn counted_rows<'a>(active: &'a [bool], across: &'a dyn Across) -> impl Iterator<Item = usize> + 'a {
    (0..active.len()).filter(move |&i| active[i] && owns(across, i))
}

/// Hessian entries (H_xx, H_xy, H_yy) of pair p.
#[inline]
fn hess_entries(k: &WendlandC2, x: Vec2, r: f64) -> [f64; 3] {
    let h = k.hessian(x, r);
    [h[(0, 0)], h[(0, 1)], h[(1, 1)]]
}

/// Assembles S (S-13, row-scaled by ω) into `mat` on the neighbour pattern `nl` (with its pair
/// geometry `geo`) of the current positions: block row k (unknown k = particle `actives[k]`,
/// numbered by [`Iips::number_unknowns`]) holds the blocks of its active neighbours and its
/// diagonal block, block columns ascending. The rows of the unknowns `red` does not count are empty
/// (another process assembles them).
#[allow(clippy::too_many_arguments)]
fn assemble(
    hess: &mut Vec<[f64; 3]>,
    mat: &mut BlockSym,
    actives: &[usize],
    (nl, geo, k): (&NeighborList, &PairGeometry, &WendlandC2),
    vol: &[f64],
    active: &[bool],
    unk: &[u32],
    red: &Reductions,
) {
    hess.resize(nl.pairs.len(), [0.0; 3]);
    hess.par_iter_mut()
        .zip(geo.x.par_iter().zip(geo.r.par_iter()))
        .for_each(|(hp, (&x, &r))| *hp = hess_entries(k, x, r));
    let hess = &*hess;
    mat.set_layout(actives.iter().enumerate().map(|(kk, &i)| {
        if red.counts(kk) {
            1 + nl.col[nl.row(i)].iter().filter(|&&j| active[j as usize]).count()
        } else {
            0
        }
    }));
    mat.fill_rows(&|kk, row: &mut [Block]| {
        if row.is_empty() {
            return;
        }
        let i = actives[kk];
        // Diagonal block ω_i Σ_j ω_j H_ij over all neighbours (active or not).
        let mut diag = [0.0f64; 3];
        for e in nl.row(i) {
            let h = hess[nl.pair_of[e] as usize];
            let w = vol[nl.col[e] as usize];
            (0..3).for_each(|c| diag[c] += h[c] * w);
        }
        diag.iter_mut().for_each(|d| *d *= vol[i]);
        let ki = unk[i];
        let mut slot = 0;
        let mut diag_done = false;
        for e in nl.row(i) {
            let j = nl.col[e] as usize;
            if !active[j] {
                continue;
            }
            let kj = unk[j];
            if !diag_done && kj > ki {
                row[slot] = Block { v: diag, col: ki };
                slot += 1;
                diag_done = true;
            }
            let (h, w) = (hess[nl.pair_of[e] as usize], -vol[i] * vol[j]);
            row[slot] = Block { v: [h[0] * w, h[1] * w, h[2] * w], col: kj };
            slot += 1;
        }
        if !diag_done {
            row[slot] = Block { v: diag, col: ki };
        }
    });
}

impl Iips {
    pub fn new(params: IipsParams, kernel: WendlandC2) -> Self {
        Self {
            params,
            kernel,
            nl: NeighborList::default(),
            geo: PairGeometry::default(),
            g: Vec::new(),
            y: Vec::new(),
            hess: Vec::new(),
            mat: BlockSym::default(),
            actives: Vec::new(),
            rhs: Vec::new(),
            sol: Vec::new(),
            goal_scale: Vec::new(),
            ws: MinresWorkspace::default(),
            near: NeighborSearch::default(),
            near_rows: Vec::new(),
        }
    }

    /// h·max_i |∇C_i| over the active particles (of every process: `across`), for ∇C in `g`.
    pub fn h_linf(&self, g: &[Vec2], active: &[bool], across: &dyn Across) -> f64 {
        let red = Reductions { across, counted: None };
        self.kernel.h() * red.max(counted_rows(active, across).map(|i| g[i].norm()))
    }

    /// ‖∇C‖₂ over the active particles of one process (the polish's measure).
    pub(super) fn l2(&self, g: &[Vec2], active: &[bool]) -> f64 {
        Reductions::default().sum(g.iter().zip(active).filter(|(_, &a)| a).map(|(v, _)| v.norm_squared())).sqrt()
    }

    pub(super) fn update_grad_c(&mut self, search: &mut NeighborSearch, domain: &Domain, vol: &[f64]) {
        search.update(&self.y, domain, self.kernel.support(), &mut self.nl);
        self.geo.compute(&self.nl, &self.y, domain, &self.kernel);
        self.geo.grad_c(&self.nl, vol, &mut self.g);
    }

    /// Runs the Newton loop from positions `x` with frozen volumes `vol`; `active[i]` marks the
    /// unknowns (the others are neighbours with δx = 0). Returns the total displacement (minimum
    /// image, zero for inactive particles) and the report. `remove_mean` removes the translation
    /// null space (periodic box, no frozen particles). Neighbours come from `search`.
    /// `start`, when given, holds the neighbour list, pair geometry and ∇C of `x` with the
    /// volumes `vol` for this kernel's support, as the right-hand side has just computed them: the
    /// first outer iteration copies them instead of computing them again (the same bits).
    ///
    /// Split over processes (`across`), `active` holds the unknowns of every row this process
    /// holds, as their owners mark them; the rows of the unknowns this one owns are assembled
    /// and reduced, the others take their owners' values at each product and displacement
    /// ([`Across::refresh`]). The polish is one process's only.
    ///
    /// In one process, when the unknowns are few (a localised activation), the solve runs on
    /// the rows near them only ([`Iips::solve_near`]): the same bits at a fraction of the cost.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        search: &mut NeighborSearch,
        x: &[Vec2],
        vol: &[f64],
        active: &[bool],
        domain: &Domain,
        remove_mean: bool,
        start: Option<Start>,
        across: &dyn Across,
    ) -> (Vec<Vec2>, IipsReport) {
        let few = (active.iter().filter(|&&a| a).count() as f64) < NEAR_SHARE * x.len() as f64;
        if across.owned().is_none() && !self.params.polish && few {
            if let Some(done) = self.solve_near(x, vol, active, domain, remove_mean) {
                return done;
            }
        }
        self.solve_on(search, x, vol, active, domain, remove_mean, start, across)
    }

    /// [`Iips::solve`] in one process on the rows within the support and an allowance of an
    /// unknown ([`rows_near`]), in their order. Every row is sorted, so while no unknown has
    /// moved further than the allowance each unknown's neighbour row holds the same entries in
    /// the same order as over all rows: its ∇C, its rows of S and the solve are the same to
    /// the bit (the other rows' ∇C is not read). The allowance is [`NEAR_STEPS`] trust-region
    /// steps; a solve whose unknowns went further is done again once with twice their
    /// excursion. `None` when the rows are not few, or when that too fell short (then the
    /// caller solves over all rows).
    fn solve_near(
        &mut self,
        x: &[Vec2],
        vol: &[f64],
        active: &[bool],
        domain: &Domain,
        remove_mean: bool,
    ) -> Option<(Vec<Vec2>, IipsReport)> {
        let support = self.kernel.support();
        let box_len = domain.length();
        let mut allowance = NEAR_STEPS * self.params.trust_region;
        let mut rows = std::mem::take(&mut self.near_rows);
        let mut result = None;
        for _ in 0..2 {
            let radius = support + allowance;
            let narrow = (0..2).any(|a| domain.periodic[a] && 2.0 * radius >= box_len[a]);
            if narrow {
                break;
            }
            rows_near(x, domain, active, radius, &mut rows);
            if rows.len() as f64 >= NEAR_SHARE * x.len() as f64 {
                break;
            }
            let xs: Vec<Vec2> = rows.iter().map(|&i| x[i]).collect();
            let vs: Vec<f64> = rows.iter().map(|&i| vol[i]).collect();
            let act: Vec<bool> = rows.iter().map(|&i| active[i]).collect();
            // other rows than the last solve's: the service builds its cell list again
            let mut near = std::mem::take(&mut self.near);
            near.invalidate();
            let (s, rep) = self.solve_on(&mut near, &xs, &vs, &act, domain, remove_mean, None, &OneProcess);
            self.near = near;
            if support + rep.max_excursion < radius * (1.0 - 1e-9) {
                let mut shift = vec![Vec2::zeros(); x.len()];
                rows.iter().zip(s).for_each(|(&i, d)| shift[i] = d);
                result = Some((shift, rep));
                break;
            }
            allowance = 2.0 * rep.max_excursion;
        }
        self.near_rows = rows;
        result
    }

    #[allow(clippy::too_many_arguments)]
    fn solve_on(
        &mut self,
        search: &mut NeighborSearch,
        x: &[Vec2],
        vol: &[f64],
        active: &[bool],
        domain: &Domain,
        remove_mean: bool,
        start: Option<Start>,
        across: &dyn Across,
    ) -> (Vec<Vec2>, IipsReport) {
        let p = self.params;
        let n = x.len();
        let mut rep = IipsReport::default();
        self.y.clear();
        self.y.extend_from_slice(x);
        // the first outer iteration reads the start where there is one (no copy); every update
        // after it writes this workspace's own list, geometry and ∇C
        let mut start = start;
        match &start {
            Some(s) => debug_assert_eq!(s.grad_c.len(), n),
            None => self.update_grad_c(search, domain, vol),
        }
        rep.before = self.h_linf(start.as_ref().map_or(&self.g[..], |s| s.grad_c), active, across);
        let mut cur = rep.before;
        let unk = self.number_unknowns(active);
        // the unknowns this process owns (all in one process): its rows of S and its reductions
        let counted: Vec<bool> = self.actives.iter().map(|&i| owns(across, i)).collect();
        let red = Reductions { across, counted: across.owned().is_some().then_some(&counted[..]) };
        if p.inner_goal > 0.0 {
            // the unknowns and their volumes are fixed for the whole activation; another
            // process's unknowns have no part in this one's goal
            let h = self.kernel.h();
            self.goal_scale.clear();
            self.goal_scale.extend(self.actives.iter().zip(&counted).map(|(&i, &c)| if c { h / vol[i] } else { 0.0 }));
        }
        while cur >= p.stop && rep.outer < p.max_outer {
            rep.outer += 1;
            self.newton_step(start.take(), vol, active, &unk, domain, remove_mean, &red, &mut rep);
            self.update_grad_c(search, domain, vol);
            let prev = cur;
            cur = self.h_linf(&self.g, active, across);
            if p.polish && across.owned().is_none() && cur >= p.stop {
                rep.polish_accepted += self.polish(search, vol, active, domain, &mut cur) as usize;
            }
            let far = red.max(counted_rows(active, across).map(|i| domain.min_image(self.y[i] - x[i]).norm()));
            rep.max_excursion = rep.max_excursion.max(far);
            if p.stall > 0.0 && cur >= p.stop && cur > (1.0 - p.stall) * prev {
                rep.stalled = true;
                break;
            }
        }
        rep.after = cur;
        rep.converged = cur < p.stop;
        let shift: Vec<Vec2> =
            (0..n).map(|i| if active[i] { domain.min_image(self.y[i] - x[i]) } else { Vec2::zeros() }).collect();
        rep.max_shift = red.max(counted_rows(active, across).map(|i| shift[i].norm()));
        rep.max_excursion = rep.max_excursion.max(rep.max_shift);
        (shift, rep)
    }

    /// One outer iteration on the unknowns `active` (numbered `unk`, [`Iips::number_unknowns`]) from
    /// the current positions `y` and their ∇C `g`: assemble S, solve S d = −ω∘g, remove the mean
    /// (`remove_mean`), cap by the trust region, move `y`. The list, geometry and ∇C of `y` are
    /// `start`'s when given, else this workspace's. The caller updates ∇C. With `red` over
    /// several processes, the unknowns of the others take their owners' displacements.
    #[allow(clippy::too_many_arguments)]
    fn newton_step(
        &mut self,
        start: Option<Start>,
        vol: &[f64],
        active: &[bool],
        unk: &[u32],
        domain: &Domain,
        remove_mean: bool,
        red: &Reductions,
        rep: &mut IipsReport,
    ) {
        let p = self.params;
        let (n, na) = (active.len(), self.actives.len());
        let (nl, geo, g) = match start {
            Some(s) => (s.nl, s.geo, s.grad_c),
            None => (&self.nl, &self.geo, &self.g[..]),
        };
        let t = Instant::now();
        let kernel = self.kernel;
        assemble(&mut self.hess, &mut self.mat, &self.actives, (nl, geo, &kernel), vol, active, unk, red);
        rep.t_assemble += t.elapsed().as_secs_f64();
        // b = −ω∘g on the unknowns.
        self.rhs.clear();
        self.rhs.resize(2 * na, 0.0);
        for (k, &i) in self.actives.iter().enumerate() {
            self.rhs[2 * k] = -vol[i] * g[i][0];
            self.rhs[2 * k + 1] = -vol[i] * g[i][1];
        }
        self.sol.clear();
        self.sol.resize(2 * na, 0.0);
        let t = Instant::now();
        let sync = |v: &mut [f64]| red.across.refresh(2, &|i| (unk[i] != u32::MAX).then(|| unk[i] as usize), v);
        let (its, res) = self.inner_solve(red, &sync);
        sync(&mut self.sol);
        rep.t_solve += t.elapsed().as_secs_f64();
        rep.inner += its;
        rep.worst_inner_residual = rep.worst_inner_residual.max(res);
        let mut d: Vec<Vec2> = (0..na).map(|k| Vec2::new(self.sol[2 * k], self.sol[2 * k + 1])).collect();
        let mine = |k: &usize| red.counts(*k);
        if remove_mean && na > 0 {
            let owned = (0..na).filter(mine).count();
            let mean = red.sum_vec2((0..na).filter(mine).map(|k| d[k])) / red.count(owned) as f64;
            d.iter_mut().for_each(|v| *v -= mean);
        }
        let dmax = red.max((0..na).filter(mine).map(|k| d[k].norm()));
        if dmax > p.trust_region {
            let f = p.trust_region / dmax;
            d.iter_mut().for_each(|v| *v *= f);
        }
        for i in 0..n {
            if active[i] {
                self.y[i] = domain.wrap(self.y[i] + d[unk[i] as usize]);
            }
        }
    }

    /// Numbers the unknowns: the active particles in index order. Returns the unknown of each
    /// particle (u32::MAX for the others) and leaves the particle of each unknown in `actives`.
    fn number_unknowns(&mut self, active: &[bool]) -> Vec<u32> {
        self.actives.clear();
        self.actives.extend((0..active.len()).filter(|&i| active[i]));
        let mut unk = vec![u32::MAX; active.len()];
        for (k, &i) in self.actives.iter().enumerate() {
            unk[i] = k as u32;
        }
        unk
    }

    /// Solves S sol = rhs for the assembled S; returns (iterations, true relative residual).
    /// `sync` refreshes the entries of other processes' unknowns before each product.
    fn inner_solve(&mut self, red: &Reductions, sync: &dyn Fn(&mut [f64])) -> (usize, f64) {
        let p = self.params;
        let set = InnerSettings { rtol: p.rtol, max_iter: p.max_inner, damping: p.damping };
        let goal = (p.inner_goal > 0.0).then(|| LinfGoal { scale: &self.goal_scale, target: p.inner_goal * p.stop });
        let op = krylov::Synced { s: &self.mat, sync };
        krylov::solve(p.solver, &op, &self.rhs, &mut self.sol, set, red, &mut self.ws, goal)
    }

    /// S at the positions `x`, every particle an unknown in index order (for tests and benches).
    pub fn matrix_at(&mut self, search: &mut NeighborSearch, x: &[Vec2], vol: &[f64], domain: &Domain) -> &BlockSym {
        let active = vec![true; x.len()];
        let unk = self.number_unknowns(&active);
        self.y.clear();
        self.y.extend_from_slice(x);
        self.update_grad_c(search, domain, vol);
        let src = (&self.nl, &self.geo, &self.kernel);
        assemble(&mut self.hess, &mut self.mat, &self.actives, src, vol, &active, &unk, &Reductions::default());
        &self.mat
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use faer::sparse::SparseColMat;

    fn cloud(n: usize, jitter: f64, seed: u64) -> (Vec<Vec2>, Vec<f64>, Domain, f64) {
        let dx = 1.0 / n as f64;
        let dom = Domain { lo: Vec2::zeros(), hi: Vec2::new(1.0, 1.0), periodic: [true, true] };
        let mut r = SplitMix64(seed);
        let mut x = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let p = Vec2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx)
                    + Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (jitter * dx);
                x.push(dom.wrap(p));
            }
        }
        let vol = vec![dx * dx; n * n];
        (x, vol, dom, dx)
    }

    fn iips(dx: f64, hdx: f64) -> Iips {
        let params = IipsParams {
            threshold: 1e-3,
            stop: 5e-4,
            max_outer: 20,
            rtol: 0.3,
            max_inner: 100,
            trust_region: 0.25 * dx,
            polish: false,
            solver: KrylovSolver::Minres,
            dx,
            damping: 0.1,
            stall: 0.0,
            inner_goal: 0.0,
        };
        Iips::new(params, WendlandC2::new(hdx * dx))
    }

    fn dense_apply(s: &SparseColMat<u32, f64>, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; x.len()];
        let s = s.as_ref();
        for c in 0..s.ncols() {
            for (r, v) in s.row_idx_of_col(c).zip(s.val_of_col(c)) {
                out[r] += v * x[c];
            }
        }
        out
    }

    /// S at the positions `x`, every particle an unknown (numbered in index order).
    fn assembled(it: &mut Iips, x: &[Vec2], vol: &[f64], dom: &Domain) -> SparseColMat<u32, f64> {
        it.matrix_at(&mut NeighborSearch::default(), x, vol, dom).to_csc()
    }

    /// (S-12): A δx equals the directional finite difference of ∇C to 1e-4 relative
    /// (ε = 1e-6Δ: truncation ~ε², round-off ~1e-16/ε, both far below 1e-4).
    #[test]
    fn linearisation_matches_finite_differences() {
        let (x, vol, dom, dx) = cloud(16, 0.15, 5);
        let mut it = iips(dx, 1.5);
        let n = x.len();
        let s = assembled(&mut it, &x, &vol, &dom);
        let mut r = SplitMix64(9);
        let d: Vec<Vec2> = (0..n).map(|_| Vec2::new(r.uniform_pm1(), r.uniform_pm1())).collect();
        let flat: Vec<f64> = d.iter().flat_map(|v| [v[0], v[1]]).collect();
        let sd = dense_apply(&s, &flat);
        let eps = 1e-6 * dx;
        let grad_at = |it: &mut Iips, sign: f64| {
            it.y = x.iter().zip(&d).map(|(p, q)| dom.wrap(p + q * (sign * eps))).collect();
            it.update_grad_c(&mut NeighborSearch::default(), &dom, &vol);
            it.g.clone()
        };
        let gp = grad_at(&mut it, 1.0);
        let gm = grad_at(&mut it, -1.0);
        let mut err: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for i in 0..n {
            let fd = (gp[i] - gm[i]) / (2.0 * eps);
            let lin = Vec2::new(sd[2 * i], sd[2 * i + 1]) / vol[i]; // A = D_ω⁻¹ S
            err = err.max((fd - lin).norm());
            scale = scale.max(fd.norm());
        }
        assert!(err / scale < 1e-4, "relative error {}", err / scale);
    }

    /// S is symmetric to 1e-12 (relative to its largest entry) and S·[t, t, …] = 0 for a uniform
    /// translation t in a periodic box (the null space of §8.3).
    #[test]
    fn symmetric_with_translation_null_space() {
        let (x, mut vol, dom, dx) = cloud(12, 0.2, 3);
        let mut r = SplitMix64(1);
        vol.iter_mut().for_each(|v| *v *= 1.0 + 0.1 * r.uniform_pm1()); // non-uniform volumes
        let mut it = iips(dx, 1.5);
        let n = x.len();
        let s = assembled(&mut it, &x, &vol, &dom);
        let sr = s.as_ref();
        let mut dense = vec![vec![0.0; 2 * n]; 2 * n];
        let mut maxv: f64 = 0.0;
        for c in 0..2 * n {
            for (row, v) in sr.row_idx_of_col(c).zip(sr.val_of_col(c)) {
                dense[row][c] = *v;
                maxv = maxv.max(v.abs());
            }
        }
        for a in 0..2 * n {
            for b in 0..a {
                assert!((dense[a][b] - dense[b][a]).abs() <= 1e-12 * maxv, "S[{a},{b}]");
            }
        }
        for t in [[1.0, 0.0], [0.3, -0.7]] {
            let flat: Vec<f64> = (0..n).flat_map(|_| t).collect();
            let st = dense_apply(&s, &flat);
            assert!(st.iter().all(|v| v.abs() <= 1e-12 * maxv * n as f64), "translation not in null space");
        }
    }

    /// The block product of the assembled S equals faer's sparse × dense product.
    #[test]
    fn symmetric_matvec_matches_faer() {
        use faer::{MatMut, MatRef, Par};
        let (x, vol, dom, dx) = cloud(10, 0.2, 8);
        let mut it = iips(dx, 2.0);
        let n = x.len();
        let s = assembled(&mut it, &x, &vol, &dom);
        let mut r = SplitMix64(4);
        let v: Vec<f64> = (0..2 * n).map(|_| r.uniform_pm1()).collect();
        let mut a = vec![0.0; 2 * n];
        let mut b = vec![0.0; 2 * n];
        it.mat.apply(&v, &mut a);
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            MatMut::from_column_major_slice_mut(&mut b, 2 * n, 1),
            faer::Accum::Replace,
            s.as_ref(),
            MatRef::from_column_major_slice(&v, 2 * n, 1),
            1.0,
            Par::Seq,
        );
        let scale = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(a.iter().zip(&b).all(|(p, q)| (p - q).abs() <= 1e-13 * scale));
    }

    /// The inner goal (`inner_goal`) ends the inner solves once the linearised h·L∞(∇C) is below
    /// the goal: on the 20 %-random lattice with a tight rtol (1e-2, which runs MINRES long) the
    /// activation still ends below the stop level, with fewer inner iterations in all.
    #[test]
    fn inner_goal_ends_inner_solves_early() {
        let (x, vol, dom, dx) = cloud(24, 0.2, 7);
        let run = |goal: f64| {
            let mut it = iips(dx, 2.0);
            it.params.rtol = 1e-2;
            it.params.inner_goal = goal;
            it.solve(&mut NeighborSearch::default(), &x, &vol, &vec![true; x.len()], &dom, true, None, &OneProcess).1
        };
        let (plain, goal) = (run(0.0), run(0.9));
        eprintln!("without goal: {plain:?}\nwith goal 0.9: {goal:?}");
        assert!(plain.converged && goal.converged && goal.after < 5e-4, "{goal:?}");
        assert!(goal.inner < plain.inner, "inner {} with the goal, {} without", goal.inner, plain.inner);
    }

    /// A localised solve (unknowns: the particles of a disordered disc in a perfect lattice)
    /// runs on the rows near its unknowns, and gives the same shift and report, to the bit, as
    /// the solve over all rows.
    #[test]
    fn a_solve_on_the_rows_near_its_unknowns_is_the_solve_over_all_rows() {
        let n = 40;
        let (lattice, vol, dom, dx) = cloud(n, 0.0, 1);
        let (jittered, ..) = cloud(n, 0.15, 11);
        let c = Vec2::new(0.5, 0.5);
        let inside = |p: &Vec2| (p - c).norm() < 0.15;
        let x: Vec<Vec2> = lattice.iter().zip(&jittered).map(|(a, b)| if inside(a) { *b } else { *a }).collect();
        let active: Vec<bool> = lattice.iter().map(|a| (a - c).norm() < 0.2).collect();
        let mut near = iips(dx, 1.5);
        let (s1, r1) = near.solve(&mut NeighborSearch::default(), &x, &vol, &active, &dom, false, None, &OneProcess);
        let rows = near.near_rows.len();
        assert!(rows > 0 && rows < x.len() / 2, "solved on {rows} of {} rows", x.len());
        assert!(r1.outer > 0 && r1.converged, "{r1:?}");
        let mut all = iips(dx, 1.5);
        let (s2, r2) = all.solve_on(&mut NeighborSearch::default(), &x, &vol, &active, &dom, false, None, &OneProcess);
        assert!(s1.iter().zip(&s2).all(|(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()));
        assert_eq!((r1.outer, r1.inner, r1.converged), (r2.outer, r2.inner, r2.converged));
        let bits = |r: &IipsReport| {
            [r.before, r.after, r.max_shift, r.max_excursion, r.worst_inner_residual].map(f64::to_bits)
        };
        assert_eq!(bits(&r1), bits(&r2));
    }

    /// A perfect lattice has ∇C = 0: no outer iteration and no shift.
    #[test]
    fn perfect_lattice_gives_zero_shift() {
        let (x, vol, dom, dx) = cloud(16, 0.0, 1);
        let mut it = iips(dx, 2.0);
        let (shift, rep) =
            it.solve(&mut NeighborSearch::default(), &x, &vol, &vec![true; x.len()], &dom, true, None, &OneProcess);
        assert!(rep.before < 1e-12, "h|∇C| = {}", rep.before);
        assert_eq!(rep.outer, 0);
        assert!(shift.iter().all(|v| v.norm() == 0.0));
    }

    /// A periodic lattice with 20 % random perturbation ends below the stop level within 20 outer
    /// iterations, moving no particle by more than 0.5Δ (method.md §8.4 measured 9–11 outer
    /// iterations and ≤ 0.45Δ at h/Δ = 1.5; 6–7 and ≤ 0.32Δ at h/Δ = 2; asphodel with the default
    /// rtol 0.3 on the true residual: 6 and 0.29Δ, 5 and 0.28Δ, examples/iips_solver_study.rs).
    #[test]
    fn perturbed_lattice_converges() {
        for hdx in [1.5, 2.0] {
            for polish in [false, true] {
                let (x, vol, dom, dx) = cloud(24, 0.2, 7);
                let mut it = iips(dx, hdx);
                it.params.polish = polish;
                let (shift, rep) = it.solve(
                    &mut NeighborSearch::default(),
                    &x,
                    &vol,
                    &vec![true; x.len()],
                    &dom,
                    true,
                    None,
                    &OneProcess,
                );
                eprintln!("h/dx {hdx} polish {polish}: {rep:?}, max shift {:.3} dx", rep.max_shift / dx);
                assert!(rep.converged && rep.after < 5e-4, "{rep:?}");
                assert!(rep.outer <= 20);
                assert!(rep.max_shift < 0.5 * dx, "max shift {} dx", rep.max_shift / dx);
                // The returned shift is the displacement that reproduces the final positions.
                let y: Vec<Vec2> = x.iter().zip(&shift).map(|(p, s)| dom.wrap(p + s)).collect();
                it.y = y;
                it.update_grad_c(&mut NeighborSearch::default(), &dom, &vol);
                assert!(it.h_linf(&it.g, &vec![true; x.len()], &OneProcess) < 5e-4);
            }
        }
    }
}
