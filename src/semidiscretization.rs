//! The right-hand side L(U) of the SPH-ALE equations (S-5), as an ordered list of timed passes:
//!
//! 1. neighbours (filtered from the shared [`NeighborSearch`] into a CSR list with unordered pairs);
//! 2. pair geometry x_ij, r_ij, W'/r;
//! 3. primitives ρ, v, p, c; for wall rows (when the case has walls) the ghost values of
//!    [`crate::walls`] instead;
//! 4. ∇C (eq. 6) and, for MUSCL, the renormalised gradients ∇ρ, ∇v (S-7);
//! 5. transport velocity v0 (§2.5);
//! 6. pair fluxes: MUSCL (S-8) → Riemann (S-6) → ALE fluxes (S-5b–d) + viscosity (S-9), once per
//!    unordered pair; fluid–wall pairs by the first-order mirrored wall flux of §10.2;
//! 7. gather ± into each fluid particle; body force m g; wall rows move with their law.
//!
//! The scheme's runtime choices become concrete types once, in [`SemiDiscretization::evaluate`];
//! the pair loop is generic over them, so an effect that is off costs nothing.

use crate::eos::Tait;
use crate::free_surface;
use crate::geometry::Domain;
use crate::kernel::{Kernel, WendlandC2};
use crate::lanes::{M2x4, F4, LANES, V4};
use crate::neighbors::{resize_with_room, NeighborList, NeighborSearch};
use crate::pairs::PairGeometry;
use crate::particles::{Aux, Rates, RowLayout, State};
use crate::physics::{Inviscid, Morris1997, Viscosity};
use crate::reconstruction::{
    gradients, FirstOrder, GradientInputs, GradientOutputs, Limiter, Minmod, RowFields, RowSums, Unlimited, VanLeer,
};
use crate::riemann::acoustic::{AcousticFull, AcousticLimited};
use crate::riemann::exact::ExactTait;
use crate::riemann::{RiemannSolver, Side4};
use crate::shifting::exact_sum::ExactSum;
use crate::shifting::Transport;
use crate::timing::{Phase, PhaseTimers};
use crate::walls::Walls;
use crate::{Mat2, Vec2};
use rayon::prelude::*;
use std::ops::Range;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RiemannKind {
    AcousticLimited,
    AcousticFull,
    Exact,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimiterKind {
    VanLeer,
    Minmod,
    Unlimited,
    FirstOrder,
}

/// Every numerical choice of the right-hand side.
#[derive(Clone, Copy, Debug)]
pub struct Scheme {
    pub riemann: RiemannKind,
    pub limiter: LimiterKind,
    /// Morris viscosity, or `None` for an inviscid fluid.
    pub viscosity: Option<Morris1997>,
    pub transport: Transport,
    /// Body force per unit mass; `None` when the case has none.
    pub gravity: Option<Vec2>,
}

impl Scheme {
    /// Names of the active effects, for the start-up box and the run summary.
    pub fn effects(&self) -> Vec<String> {
        let mut e = vec![format!(
            "ale-flux(riemann={}, reconstruction={})",
            match self.riemann {
                RiemannKind::AcousticLimited => "acoustic-limited",
                RiemannKind::AcousticFull => "acoustic-full",
                RiemannKind::Exact => "exact-tait",
            },
            match self.limiter {
                LimiterKind::VanLeer => "muscl-van-leer",
                LimiterKind::Minmod => "muscl-minmod",
                LimiterKind::Unlimited => "muscl-unlimited",
                LimiterKind::FirstOrder => "first-order",
            }
        )];
        if let Some(v) = self.viscosity {
            let corrected = if v.second_moment_correction { ", second-moment corrected" } else { "" };
            e.push(format!("viscosity(morris1997, nu={}{corrected})", v.nu));
        }
        if let Some(g) = self.gravity {
            e.push(format!("gravity({}, {})", g[0], g[1]));
        }
        match self.transport {
            Transport::Lagrangian => e.push("transport(v0=v)".into()),
            Transport::Oger2016 { u_ref, .. } => e.push(format!("shifting(explicit oger2016, u_ref={u_ref})")),
        }
        e
    }
}

/// The inflow state the inlet-buffer rows (`layout.buffer()`) carry (§10.3).
#[derive(Clone, Copy, Debug)]
pub struct InflowState {
    pub velocity: Vec2,
    pub rho: f64,
}

/// The fluxes of one pair, together: the gather reads a pair's three in one place (20 % faster
/// than three arrays, 102 400 particles, 1 thread).
#[derive(Clone, Copy, Debug, Default)]
struct PairFlux {
    /// ω_iω_j 2 ρE (vE − v0_ij)·∇W_ij: leaves i, enters j.
    mass: f64,
    /// ω_iω_j (v0_j − v0_i)·∇W_ij: added to both.
    vol: f64,
    /// Inviscid momentum flux minus the viscous force: leaves i, enters j.
    mom: Vec2,
}

impl PairFlux {
    const ZERO: PairFlux = PairFlux { mass: 0.0, vol: 0.0, mom: Vec2::new(0.0, 0.0) };

    /// Adds the fluxes of a pair (j, i) to row i's running sum: they enter i.
    #[inline(always)]
    fn enter(&mut self, f: &PairFlux) {
        self.vol += f.vol;
        self.mass += f.mass;
        self.mom += f.mom;
    }

    /// Adds the fluxes of a pair (i, j) to row i's running sum: they leave i (the volume term is
    /// added to both rows).
    #[inline(always)]
    fn leave(&mut self, f: &PairFlux) {
        self.vol += f.vol;
        self.mass -= f.mass;
        self.mom -= f.mom;
    }
}

#[derive(Clone, Debug, Default)]
struct PairBuffers {
    geo: PairGeometry,
    flux: Vec<PairFlux>,
    /// What the fluid–fluid fluxes read of each fluid row, packed (see [`FluxRow`]).
    rows: Vec<FluxRow>,
    /// What the gradient pass reads of each row, packed.
    fields: Vec<RowFields>,
    /// The gradient pass's running sums, one per row.
    sums: Vec<RowSums>,
    /// The flux pass's running sums, one per row.
    flux_sums: Vec<PairFlux>,
    /// The first pair of each block of rows of the flux pass, and the end.
    block_ptr: Vec<usize>,
}

/// The fields of a fluid row that a fluid–fluid pair flux reads, side by side in two cache
/// lines: a lane's gathers at row j touch those two lines instead of one line of each of seven
/// arrays (the rows of one pair's j lie in three strips of the cell order, too many to stay in L1).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct FluxRow {
    vol: f64,
    rho: f64,
    vel: Vec2,
    v0: Vec2,
    grad_rho: Vec2,
    grad_v: Mat2,
    /// c_i of the second-moment correction (1 when it is off: then it is not read).
    visc: f64,
}

/// The right-hand side with its workspace, reused between calls: an evaluation of a state no
/// larger than one evaluated before allocates nothing (tests/allocations.rs).
pub struct SemiDiscretization {
    pub kernel: WendlandC2,
    pub eos: Tait,
    pub domain: Domain,
    pub scheme: Scheme,
    /// The simulation's one neighbour service (IIPS, ACS and MLS filter their lists from it too).
    pub search: NeighborSearch,
    /// The neighbour list of the state last prepared.
    pub nl: NeighborList,
    pub aux: Aux,
    pub timers: PhaseTimers,
    /// Right-hand sides evaluated so far (for `asphodel bench`).
    pub evaluations: u64,
    /// Which rows of the state are fluid, inlet buffer and walls: the one copy of the layout
    /// (set by [`crate::simulation::Simulation`], replaced there at a re-layout).
    pub layout: RowLayout,
    /// Wall and body particles (rows `layout.walls()` of the state), when the case has any.
    pub walls: Option<Walls>,
    /// The state of the inlet-buffer rows (`layout.buffer()`), for a case with inflow.
    pub inflow: Option<InflowState>,
    /// Free-surface detection, when the case switches it on.
    pub free_surface: Option<crate::free_surface::FreeSurface>,
    /// Time of the state being evaluated (the wall motion laws need it); set by the caller.
    pub t: f64,
    pairs: PairBuffers,
    det_b_ref: f64,
    /// Set by [`SemiDiscretization::evaluate_prepared`]: the next evaluation's state is the one
    /// [`SemiDiscretization::prepare`] last saw, so passes 1–4a are not repeated.
    reuse_prepared: bool,
    /// Whether `nl` may hold pairs at r ≥ R (see [`SemiDiscretization::tighten`]).
    loose: bool,
    /// The slack of the list as a fraction of R: `LOOSE_SLACK`, or 0 for the exact list at every
    /// stage (tests/determinism.rs compares the two).
    pub loose_slack: f64,
    /// The flux pass's block of rows; `None`: `flux_block_len` (any length gives the same bits,
    /// tests/determinism.rs compares them).
    pub flux_block: Option<usize>,
}

/// The right-hand side's list is filtered with the radius (1 + LOOSE_SLACK) R and kept while no
/// particle has moved more than LOOSE_SLACK R / 2 since ([`NeighborSearch::update_loose`]): a
/// step moves particles by about CFL · Ma / 2 ≈ 0.01 R, so one filter serves a step's stages or
/// more instead of one filter per stage. The pairs it adds (≈ 2 · LOOSE_SLACK more) lie where the
/// kernel and its derivatives are exactly zero, so every sum over them is the same to the bit.
const LOOSE_SLACK: f64 = 0.04;

impl SemiDiscretization {
    /// `dx` is the initial lattice spacing: det B_ref of §4.1 is taken on that ideal lattice.
    pub fn new(kernel: WendlandC2, eos: Tait, domain: Domain, scheme: Scheme, dx: f64) -> Self {
        Self {
            kernel,
            eos,
            domain,
            scheme,
            search: NeighborSearch::default(),
            nl: NeighborList::default(),
            aux: Aux::default(),
            timers: PhaseTimers::default(),
            evaluations: 0,
            layout: RowLayout::default(),
            walls: None,
            inflow: None,
            free_surface: None,
            t: 0.0,
            pairs: PairBuffers::default(),
            det_b_ref: lattice_det_b(&kernel, dx),
            reuse_prepared: false,
            loose: false,
            loose_slack: LOOSE_SLACK,
            flux_block: None,
        }
    }

    /// Force of the fluid on each wall set (0 = tank, k = body k − 1) from the last evaluation,
    /// over the fluid rows `mine`, as exact sums ([`Walls::force_sums`]).
    pub fn wall_force_sums(&self, s: &State, mine: &dyn Fn(usize) -> bool) -> Vec<[ExactSum; 4]> {
        let Some(w) = &self.walls else { return Vec::new() };
        let (nl, geo) = (&self.nl, &self.pairs.geo);
        let n = self.layout.n_fluid;
        match self.scheme.viscosity {
            Some(m) => w.force_sums(n, &m, nl, geo, &self.aux, &s.vol, mine),
            None => w.force_sums(n, &Inviscid, nl, geo, &self.aux, &s.vol, mine),
        }
    }

    /// The neighbour list of the state last evaluated. It may hold pairs up to (1 +
    /// `LOOSE_SLACK`) R apart, which add exact zeros to kernel sums; [`SemiDiscretization::tighten`]
    /// makes it exact.
    pub fn neighbors(&self) -> &NeighborList {
        &self.nl
    }

    /// Makes the list of the state last prepared, `s`, exactly the pairs closer than R (and its
    /// pair geometry with it), for a caller that reads the list as a set of neighbours (IIPS's
    /// rings and pattern, the wall clip) rather than through kernel sums. ∇C and the other
    /// prepared fields are kernel sums, the same to the bit either way.
    pub fn tighten(&mut self, s: &State) {
        if !std::mem::take(&mut self.loose) {
            return;
        }
        // not timed here: the caller's phase (IIPS) holds it, and phases must not overlap
        self.search.update(&s.x, &self.domain, self.kernel.support(), &mut self.nl);
        self.search.forget_loose();
        self.pairs.geo.compute(&self.nl, &s.x, &self.domain, &self.kernel);
    }

    /// Reference det B for the first-order fallback of §4.1: det B on the ideal square lattice of
    /// spacing Δ with ω = Δ². It depends on the case only, never on the state (so a restarted run
    /// is bitwise the same as an uninterrupted one).
    pub fn det_b_ref(&self) -> f64 {
        self.det_b_ref
    }

    /// Evaluates dU/dt = L(U) into `out`; fills `self.aux` for the state `s`.
    pub fn evaluate(&mut self, s: &State, out: &mut Rates) {
        self.evaluations += 1;
        match self.scheme.riemann {
            RiemannKind::AcousticLimited => self.with_limiter(AcousticLimited, s, out),
            RiemannKind::AcousticFull => self.with_limiter(AcousticFull, s, out),
            RiemannKind::Exact => self.with_limiter(ExactTait::default(), s, out),
        }
    }

    /// [`SemiDiscretization::evaluate`] of the state `s` that [`SemiDiscretization::prepare`]
    /// has just seen, unchanged since (positions, volumes, masses, momenta, layout and `t`): the
    /// neighbours, pair geometry, primitives and ∇C are kept, so the result is the same to the
    /// bit as `evaluate(s)`. The IIPS pass ends with such a prepare of the regularised state.
    pub fn evaluate_prepared(&mut self, s: &State, out: &mut Rates) {
        debug_assert_eq!(self.aux.rho.len(), s.len(), "evaluate_prepared without a prepare of this state");
        self.reuse_prepared = true;
        self.evaluate(s, out);
    }

    /// The neighbour service, with the list, pair geometry and auxiliary fields (∇C among them)
    /// of the state last prepared, borrowed together.
    pub fn prepared_parts(&mut self) -> (&mut NeighborSearch, &NeighborList, &PairGeometry, &Aux) {
        (&mut self.search, &self.nl, &self.pairs.geo, &self.aux)
    }

    fn with_limiter<R: RiemannSolver>(&mut self, r: R, s: &State, out: &mut Rates) {
        match self.scheme.limiter {
            LimiterKind::VanLeer => self.with_viscosity::<R, VanLeer>(r, s, out),
            LimiterKind::Minmod => self.with_viscosity::<R, Minmod>(r, s, out),
            LimiterKind::Unlimited => self.with_viscosity::<R, Unlimited>(r, s, out),
            LimiterKind::FirstOrder => self.with_viscosity::<R, FirstOrder>(r, s, out),
        }
    }

    fn with_viscosity<R: RiemannSolver, L: Limiter>(&mut self, r: R, s: &State, out: &mut Rates) {
        match self.scheme.viscosity {
            Some(m) => self.evaluate_with::<R, L, Morris1997>(r, m, s, out),
            None => self.evaluate_with::<R, L, Inviscid>(r, Inviscid, s, out),
        }
    }

    /// Neighbours, pair geometry, primitives and ∇C for state `s` (passes 1–4 without the MUSCL
    /// gradients). Public so that diagnostics and the shifting passes can reuse it.
    pub fn prepare(&mut self, s: &State) {
        self.prepare_fields(s, true);
    }

    /// [`SemiDiscretization::prepare`], with ∇C left to the caller when `grad_c` is false (the
    /// MUSCL gradient pass computes it with the gradients; the free-surface detection needs it
    /// first).
    fn prepare_fields(&mut self, s: &State, grad_c: bool) {
        let n = s.len();
        let RowLayout { n_free, n_fluid: nf, .. } = self.layout;
        debug_assert_eq!(self.layout.n, n, "the state and the row layout disagree");
        let t = self.timers.start();
        // one filter serves the stages of a step or more (see `LOOSE_SLACK`)
        let support = self.kernel.support();
        self.search.update_loose(&s.x, &self.domain, support, self.loose_slack * support, &mut self.nl);
        self.loose = self.loose_slack > 0.0;
        self.timers.stop(Phase::Neighbours, t);

        let t = self.timers.start();
        let pb = &mut self.pairs;
        pb.geo.compute(&self.nl, &s.x, &self.domain, &self.kernel);

        let aux = &mut self.aux;
        aux.rho.resize(n, 0.0);
        aux.vel.resize(n, Vec2::zeros());
        aux.p.resize(n, 0.0);
        aux.c.resize(n, 0.0);
        aux.grad_c.resize(n, Vec2::zeros());
        let eos = &self.eos;
        aux.rho
            .par_iter_mut()
            .zip(aux.vel.par_iter_mut())
            .zip(aux.p.par_iter_mut().zip(aux.c.par_iter_mut()))
            .enumerate()
            .for_each(|(i, ((rho, v), (p, c)))| {
                *rho = s.mass[i] / s.vol[i];
                *v = s.mom[i] / s.mass[i];
                *p = eos.pressure(*rho);
                *c = eos.sound_speed(*rho);
            });
        if let Some(b) = self.inflow {
            // the buffer carries the inflow state, whatever mass it has gathered since its last
            // restore (see crate::open_boundary)
            let (p_in, c_in) = (eos.pressure(b.rho), eos.sound_speed(b.rho));
            for i in n_free..nf {
                (aux.rho[i], aux.vel[i], aux.p[i], aux.c[i]) = (b.rho, b.velocity, p_in, c_in);
            }
        }
        if let Some(w) = &mut self.walls {
            w.set_time(self.t);
            w.ghost_values(nf, &self.nl, &pb.geo, &self.kernel, eos, self.scheme.gravity, aux);
        }
        match &self.free_surface {
            Some(fs) => {
                // the detection needs ∇C before the gradient pass: with C, in one pass
                pb.geo.grad_c_and_kernel_sum(&self.nl, &s.vol, &self.kernel, &mut aux.grad_c, &mut aux.kernel_sum);
                let sums = (&aux.kernel_sum[..], &aux.grad_c[..]);
                fs.detect(&self.nl, &pb.geo, sums, n_free, &mut aux.surface_scratch, &mut aux.surface)
            }
            None => {
                if grad_c {
                    pb.geo.grad_c(&self.nl, &s.vol, &mut aux.grad_c);
                }
                aux.surface.clear()
            }
        }
        self.timers.stop(Phase::Gradients, t);
    }

    fn evaluate_with<R: RiemannSolver, L: Limiter, V: Viscosity>(
        &mut self,
        riemann: R,
        visc: V,
        s: &State,
        out: &mut Rates,
    ) {
        let n = s.len();
        if !std::mem::take(&mut self.reuse_prepared) {
            // with MUSCL, the gradient pass below computes ∇C (again, to the same bits, where the
            // free surface needed it first)
            self.prepare_fields(s, L::FIRST_ORDER || self.free_surface.is_some());
        }
        let RowLayout { n_free, n_fluid: nf, .. } = self.layout;

        // Renormalised gradients (S-7), only for MUSCL, with ∇C in the same pass.
        let t = self.timers.start();
        let nl = &self.nl;
        let pb = &mut self.pairs;
        let aux = &mut self.aux;
        aux.grad_rho.resize(n, Vec2::zeros());
        aux.grad_v.resize(n, Mat2::zeros());
        if !L::FIRST_ORDER {
            let flags = &aux.surface;
            resize_with_room(&mut pb.fields, n, RowFields::default());
            let (rho, vel) = (&aux.rho, &aux.vel);
            pb.fields[..n].par_iter_mut().enumerate().for_each(|(i, f)| {
                *f = RowFields { vol: s.vol[i], rho: rho[i], vel: vel[i] };
            });
            let inputs = GradientInputs { nl, geo: &pb.geo, rows: &pb.fields[..n], det_ref: self.det_b_ref };
            let outputs = GradientOutputs {
                grad_rho: &mut aux.grad_rho,
                grad_v: &mut aux.grad_v,
                grad_c: &mut aux.grad_c,
                scratch: &mut pb.sums,
            };
            // wall rows: fluid–wall pairs are first order (§10.2); the inlet buffer carries a
            // uniform state; the free surface F₀ is first order (§10.5)
            gradients(inputs, |i| i >= n_free || free_surface::on_surface(flags, i), outputs);
        }
        self.timers.stop(Phase::Gradients, t);

        // The second-moment scale of the Morris term, when asked for.
        match self.scheme.viscosity.filter(|m| m.second_moment_correction && V::ACTIVE) {
            Some(m) => {
                let (pr, pfw) = (&pb.geo.r, &pb.geo.fw);
                aux.visc_scale.resize(n, 1.0);
                aux.visc_scale.par_iter_mut().enumerate().for_each(|(i, c)| {
                    *c = if i < nf {
                        m.second_moment_scale(nl.row(i).map(|e| {
                            let p = nl.pair_of[e] as usize;
                            (pr[p], pfw[p], s.vol[nl.col[e] as usize])
                        }))
                    } else {
                        1.0
                    };
                });
            }
            None => aux.visc_scale.clear(),
        }

        // Transport velocity, and the fluid rows' fields packed for the fluxes.
        aux.v0.resize(n, Vec2::zeros());
        resize_with_room(&mut pb.rows, nf, FluxRow::default());
        let tr = self.scheme.transport;
        {
            let (vel, gc, flags) = (&aux.vel, &aux.grad_c, &aux.surface);
            let (rho, gr, gv, vs) = (&aux.rho, &aux.grad_rho, &aux.grad_v, &aux.visc_scale);
            aux.v0[..nf].par_iter_mut().zip(pb.rows[..nf].par_iter_mut()).enumerate().for_each(|(i, (v0, row))| {
                // the free-surface band stays Lagrangian (§8.7); the buffer moves with the inflow
                *v0 = if i >= n_free || !free_surface::interior(flags, i) {
                    vel[i]
                } else {
                    tr.transport_velocity(vel[i], gc[i])
                };
                *row = FluxRow {
                    vol: s.vol[i],
                    rho: rho[i],
                    vel: vel[i],
                    v0: *v0,
                    grad_rho: gr[i],
                    grad_v: gv[i],
                    visc: if vs.is_empty() { 1.0 } else { vs[i] },
                };
            });
        }

        // Pair fluxes, once per unordered pair, and their sums per row.
        let t = self.timers.start();
        let np = nl.pairs.len();
        resize_with_room(&mut pb.flux, np, PairFlux::ZERO);
        let aux_r = &*aux;
        let ctx = FluxPass {
            riemann: &riemann,
            visc: &visc,
            eos: &self.eos,
            aux: aux_r,
            s,
            pairs: &nl.pairs,
            x: &pb.geo.x,
            r: &pb.geo.r,
            fw: &pb.geo.fw,
            rows: &pb.rows[..nf],
            nf,
            _l: std::marker::PhantomData::<L>,
        };
        out.resize(n);
        out.x.copy_from_slice(&aux.v0);
        let block = self.flux_block.unwrap_or_else(|| flux_block_len(n));
        let sink = RowRates { layout: self.layout, gravity: self.scheme.gravity, mass: &s.mass };
        flux_blocks(&ctx, nl, block, &mut pb.flux, &mut pb.block_ptr, &mut pb.flux_sums, &sink, out);
        self.timers.stop(Phase::Fluxes, t);
    }
}

/// det B (S-7a) on the ideal square lattice of spacing Δ, ω = Δ².
pub fn lattice_det_b(kernel: &WendlandC2, dx: f64) -> f64 {
    let m = (kernel.support() / dx).ceil() as i64 + 1;
    let mut b = Mat2::zeros();
    for a in -m..=m {
        for c in -m..=m {
            if a == 0 && c == 0 {
                continue;
            }
            let x = Vec2::new(a as f64 * dx, c as f64 * dx);
            b -= (x * x.transpose()) * (kernel.dw_over_r(x.norm()) * dx * dx);
        }
    }
    b.determinant()
}

/// The pairs of a block of the flux pass go through [`FluxPass::compute`] by this many at a time,
/// into a buffer that stays in L1.
const FLUX_CHUNK: usize = 256;

/// The flux pass's block of rows for n rows: four blocks a thread, so that the threads share the
/// work out evenly, when that makes blocks of 4 096 rows or more; else 1 (every flux stored, then
/// gathered). A pair that leaves its block is computed twice: a row's neighbours reach four
/// lattice lines on (1 280 rows at 102 400 particles, where 3–6 % of the pairs leave blocks of
/// 12 800–25 600 rows), and shorter blocks would compute a fifth of the pairs or more twice,
/// while fewer blocks than threads leave threads idle (the jet's tests at ~1 300 particles took
/// twice as long with one block). The running sums that a block's pairs add to lie within that
/// reach of the pair at hand, so they stay in L2 whatever the length.
fn flux_block_len(n: usize) -> usize {
    match n / (4 * rayon::current_num_threads()) {
        b if b >= 4096 => b,
        _ => 1,
    }
}

/// How a row's sum of its pair fluxes becomes its rates: wall rows carry nothing, the inlet
/// buffer gathers mass only, the free rows take gravity.
struct RowRates<'a> {
    layout: RowLayout,
    gravity: Option<Vec2>,
    mass: &'a [f64],
}

impl RowRates<'_> {
    #[inline(always)]
    fn rates(&self, i: usize, sum: &PairFlux) -> (f64, f64, Vec2) {
        let RowLayout { n_free, n_fluid: nf, .. } = self.layout;
        if i >= nf {
            // wall rows move with their law (out.x = v0 = v_w) and carry nothing else
            return (0.0, 0.0, Vec2::zeros());
        }
        if i >= n_free {
            // inlet buffer: moves with the inflow (out.x = v0), keeps its volume and momentum,
            // gathers the mass it gives the fluid (see crate::open_boundary)
            return (0.0, sum.mass, Vec2::zeros());
        }
        let dq = match self.gravity {
            Some(g) => sum.mom + g * self.mass[i],
            None => sum.mom,
        };
        (sum.vol, sum.mass, dq)
    }
}

/// The pair fluxes and each row's sum of them (its volume, mass and momentum rates into `out`).
///
/// The fluxes leave a pair's first particle: they enter i from the pairs (j < i, i) and leave it
/// by the pairs (i, j > i), each row's sum taken in its entries' order (a − (−m) is a + m
/// exactly: the same bits as a signed sum). The rows go by blocks of `block` consecutive rows, in
/// parallel, as in [`crate::reconstruction::gradients`]. A block computes the fluxes of its rows'
/// pairs (i, j > i) by [`FLUX_CHUNK`] at a time into a buffer in L1 and adds each to the running
/// sums of i (kept in registers while i's pairs last) and of j when j is in the block, in pair
/// order: no flux is stored and read again for the sum of row j (as a gather did, from row i's
/// part of a flux array, out of the cache). Only the pairs that leave their block are also
/// computed first and stored: the block of j adds them before anything else, since a row's
/// entries below its block come first in its order. So every row still sums in its entries'
/// order, and any block length gives the same bits (a block of one row is the pass that stores
/// every flux and gathers, and runs as such, in parallel over pairs and rows). Computing those
/// pairs twice (3–6 % of the pairs with blocks of 12 800–25 600 rows at 102 400 particles) cost
/// less than sending the block's pairs through [`FluxPass::compute`] without them (flux phase,
/// medians of 6 runs, 1 thread: stored-then-gathered 3.70, without them 3.49, twice 3.20 µs per
/// particle-step).
#[allow(clippy::too_many_arguments)]
fn flux_blocks<R: RiemannSolver, L: Limiter, V: Viscosity>(
    ctx: &FluxPass<'_, R, L, V>,
    nl: &NeighborList,
    block: usize,
    flux: &mut [PairFlux],
    block_ptr: &mut Vec<usize>,
    sums: &mut Vec<PairFlux>,
    sink: &RowRates,
    out: &mut Rates,
) {
    let n = out.vol.len();
    let np = nl.pairs.len();
    if block == 1 {
        // blocks of one row: every flux stored, in parallel over the pairs, then each row's sum,
        // in parallel over the rows
        flux[..np].par_chunks_mut(FLUX_CHUNK).enumerate().for_each(|(c, f)| {
            let p0 = c * FLUX_CHUNK;
            ctx.compute_dispatch(p0..p0 + f.len(), 0, f)
        });
        let (flux, pair_of, nf) = (&flux[..np], &nl.pair_of[..], sink.layout.n_fluid);
        out.vol.par_iter_mut().zip(out.mass.par_iter_mut()).zip(out.mom.par_iter_mut()).enumerate().for_each(
            |(i, ((dv, dm), dq))| {
                let mut a = PairFlux::ZERO;
                if i < nf {
                    let (lower, upper) = nl.split_row(i);
                    for e in lower {
                        a.enter(&flux[pair_of[e] as usize]);
                    }
                    for e in upper {
                        a.leave(&flux[pair_of[e] as usize]);
                    }
                }
                (*dv, *dm, *dq) = sink.rates(i, &a);
            },
        );
        return;
    }
    let pairs = &nl.pairs[..];
    let nb = n.div_ceil(block);
    // pairs are stored by their first rows: block c's are block_ptr[c]..block_ptr[c + 1]
    resize_with_room(block_ptr, nb + 1, 0);
    for (c, b) in block_ptr[..=nb].iter_mut().enumerate() {
        let s = (c * block).min(n);
        *b = pairs.partition_point(|p| (p[0] as usize) < s);
    }
    let block_ptr = &block_ptr[..=nb];
    // 1. the pairs leaving their block
    let mut none = vec![(); np];
    crate::neighbors::for_each_row_mut2(&mut flux[..np], &mut none, block_ptr, 0..nb, 1, &|c, f, _| {
        let e = ((c + 1) * block).min(n);
        ctx.compute_dispatch(block_ptr[c]..block_ptr[c + 1], e, f);
    });
    // 2. by blocks: the entries below the block, then the block's pairs in order
    let flux = &flux[..np];
    let (col, pair_of) = (&nl.col[..], &nl.pair_of[..]);
    resize_with_room(sums, n, PairFlux::ZERO);
    out.vol
        .par_chunks_mut(block)
        .zip(out.mass.par_chunks_mut(block))
        .zip(out.mom.par_chunks_mut(block))
        .zip(sums[..n].par_chunks_mut(block))
        .enumerate()
        .for_each(|(c, (((dv, dm), dq), acc))| {
            let s = c * block;
            let e = s + acc.len();
            for (i, a) in (s..e).zip(acc.iter_mut()) {
                *a = PairFlux::ZERO;
                for en in nl.row(i) {
                    if (col[en] as usize) >= s {
                        break;
                    }
                    a.enter(&flux[pair_of[en] as usize]);
                }
            }
            let mut done = s;
            let mut local = [PairFlux::ZERO; FLUX_CHUNK];
            let (b0, b1) = (block_ptr[c], block_ptr[c + 1]);
            for q0 in (b0..b1).step_by(FLUX_CHUNK) {
                let q1 = (q0 + FLUX_CHUNK).min(b1);
                ctx.compute_dispatch(q0..q1, 0, &mut local);
                // the row of the pairs at hand keeps its sum in registers (no row j > i writes it)
                let (mut cur, mut own) = (pairs[q0][0] as usize, acc[pairs[q0][0] as usize - s]);
                for (p, f) in (q0..q1).zip(&local) {
                    let [a, b] = pairs[p];
                    let (i, j) = (a as usize, b as usize);
                    if i != cur {
                        acc[cur - s] = own;
                        (cur, own) = (i, acc[i - s]);
                    }
                    own.leave(f);
                    if j < e {
                        acc[j - s].enter(f);
                    }
                }
                acc[cur - s] = own;
                // the rows before the next pair's have all their entries
                let ready = if q1 < b1 { pairs[q1][0] as usize } else { e };
                for i in done..ready {
                    (dv[i - s], dm[i - s], dq[i - s]) = sink.rates(i, &acc[i - s]);
                }
                done = ready;
            }
            for i in done..e {
                (dv[i - s], dm[i - s], dq[i - s]) = sink.rates(i, &acc[i - s]);
            }
        });
}

/// What the pair fluxes (S-5b–d, S-6, S-8, S-9) read: the effects, the states and the pair
/// geometry. Fluid–fluid pairs go four at a time through [`FluxPass::fluid4`] (crate::lanes),
/// wall pairs one at a time through [`Walls::pair`].
struct FluxPass<'a, R, L, V> {
    riemann: &'a R,
    visc: &'a V,
    eos: &'a Tait,
    aux: &'a Aux,
    s: &'a State,
    pairs: &'a [[u32; 2]],
    x: &'a [Vec2],
    r: &'a [f64],
    fw: &'a [f64],
    /// The fluid rows' fields.
    rows: &'a [FluxRow],
    /// Rows below this are fluid (free, then buffer), the rest walls.
    nf: usize,
    _l: std::marker::PhantomData<L>,
}

impl<R: RiemannSolver, L: Limiter, V: Viscosity> FluxPass<'_, R, L, V> {
    /// [`FluxPass::compute`] compiled for AVX2 where the processor has it, else for the baseline
    /// target. Both compute the same operations in the same order — AVX2 brings no fused
    /// multiply–add and Rust never contracts — so both give the same bits.
    #[inline]
    fn compute_dispatch(&self, ps: Range<usize>, j_from: usize, f: &mut [PairFlux]) {
        // std detects the feature once and caches it
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor runs AVX2.
            return unsafe { self.compute_avx2(ps, j_from, f) };
        }
        self.compute(ps, j_from, f)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn compute_avx2(&self, ps: Range<usize>, j_from: usize, f: &mut [PairFlux]) {
        self.compute(ps, j_from, f)
    }

    /// The fluxes of the pairs of `ps` whose second row is `j_from` or more into `f[p − ps.start]`
    /// (mass and momentum leaving the pair's first particle, the volume term of both; the other
    /// pairs' entries untouched): the fluid–fluid pairs gathered four at a time, the last group
    /// padded by repeating its last pair (computed, not stored). One range and a bound, not any
    /// iterator, so that the kernel is compiled once per effect set.
    #[inline(always)]
    fn compute(&self, ps: Range<usize>, j_from: usize, f: &mut [PairFlux]) {
        let mut queue = [0usize; LANES];
        let mut queued = 0;
        let p0 = ps.start;
        for p in ps {
            let k = p - p0;
            let [a, b] = self.pairs[p];
            let (i, j) = (a as usize, b as usize);
            if j < j_from {
                continue;
            }
            if self.fw[p] == 0.0 {
                // r ≥ R (a pair of the loose list, see `LOOSE_SLACK`): every term is an exact zero
                f[k] = PairFlux::ZERO;
            } else if j < self.nf {
                queue[queued] = k;
                queued += 1;
                if queued == LANES {
                    self.flush(p0, &queue, LANES, f);
                    queued = 0;
                }
            } else if i < self.nf {
                let w = Walls::pair(self.visc, self.aux, &self.s.vol, i, j, self.x[p], self.r[p], self.fw[p]);
                f[k] = PairFlux { mass: 0.0, vol: w.vol, mom: w.pressure - w.viscous };
            } else {
                f[k] = PairFlux::ZERO;
            }
        }
        if queued > 0 {
            self.flush(p0, &queue, queued, f);
        }
    }

    /// The fluxes of the first n queued pairs (chunk offsets), stored; the lanes past n repeat
    /// the last pair. A method, not a closure, so that it inlines into [`FluxPass::compute_avx2`]
    /// and gets its instruction set (a closure is compiled on its own, for the baseline target).
    #[inline(always)]
    fn flush(&self, p0: usize, queue: &[usize; LANES], n: usize, f: &mut [PairFlux]) {
        let q: [usize; LANES] = std::array::from_fn(|l| p0 + queue[l.min(n - 1)]);
        // pairs are stored by rows, so the first rows of a group are non-decreasing and the four
        // lanes mostly share one: then its fields are loaded once and broadcast
        let (f_m, f_q, f_v) = match self.pairs[q[0]][0] == self.pairs[q[LANES - 1]][0] {
            true => self.fluid4::<true>(q),
            false => self.fluid4::<false>(q),
        };
        for (l, &k) in queue.iter().enumerate().take(n) {
            f[k] = PairFlux { mass: f_m.0[l], vol: f_v.0[l], mom: f_q.lane(l) };
        }
    }

    /// The fluxes of four fluid–fluid pairs q (S-5b–d, S-6, S-8, S-9), lane l the pair q[l] with
    /// i its left state. Returns (mass flux leaving i, momentum flux leaving i, volume term added
    /// to both), per lane.
    #[inline(always)]
    fn fluid4<const ONE_ROW: bool>(&self, q: [usize; LANES]) -> (F4, V4, F4) {
        let (riemann, visc, eos, aux) = (self.riemann, self.visc, self.eos, self.aux);
        // the lanes' first and second rows, and the gathers of a field at them
        let fi: [usize; LANES] = std::array::from_fn(|l| self.pairs[q[l]][0] as usize);
        let fj: [usize; LANES] = std::array::from_fn(|l| self.pairs[q[l]][1] as usize);
        // One range check per lane, and the pair geometry resliced to the pairs, so that the
        // compiler can drop the checks of the gathers below (10 % of the chunk's samples were
        // bounds checks): the records hold one per fluid row, the geometry one per pair.
        let rows = self.rows;
        let n = rows.len();
        for l in 0..LANES {
            assert!(fi[l] < n && fj[l] < n, "a pair's row is out of the fluid rows");
        }
        let np = self.pairs.len();
        let (px, pr, pfw) = (&self.x[..np], &self.r[..np], &self.fw[..np]);
        let (ri, rj): ([&FluxRow; LANES], [&FluxRow; LANES]) =
            (std::array::from_fn(|l| &rows[fi[if ONE_ROW { 0 } else { l }]]), std::array::from_fn(|l| &rows[fj[l]]));
        let lanes = |r: &[&FluxRow; LANES], f: fn(&FluxRow) -> f64| F4::from_fn(|l| f(r[l]));
        let vlanes = |r: &[&FluxRow; LANES], f: fn(&FluxRow) -> Vec2| V4::gather(|l| f(r[l]));
        let x_ij = V4::gather(|l| px[q[l]]);
        let r_ij = F4::from_fn(|l| pr[q[l]]);
        let fw = F4::from_fn(|l| pfw[q[l]]);
        let grad_w_ij = x_ij * fw;
        let n_ij = -x_ij / r_ij;
        let t_ij = V4::new(-n_ij.y, n_ij.x);
        let w2 = lanes(&ri, |r| r.vol) * lanes(&rj, |r| r.vol);
        let (rho_i, rho_j) = (lanes(&ri, |r| r.rho), lanes(&rj, |r| r.rho));
        let (v_i, v_j) = (vlanes(&ri, |r| r.vel), vlanes(&rj, |r| r.vel));

        let (rho_l, rho_r, u_l, u_r, ut_l, ut_r);
        let (vi_n, vj_n, vi_t, vj_t) = (v_i.dot(n_ij), v_j.dot(n_ij), v_i.dot(t_ij), v_j.dot(t_ij));
        if L::FIRST_ORDER {
            (rho_l, rho_r, u_l, u_r, ut_l, ut_r) = (rho_i, rho_j, vi_n, vj_n, vi_t, vj_t);
        } else {
            let d = -x_ij;
            let dc = rho_j - rho_i;
            rho_l = rho_i + 0.5 * L::lim4(vlanes(&ri, |r| r.grad_rho).dot(d), dc);
            rho_r = rho_j - 0.5 * L::lim4(vlanes(&rj, |r| r.grad_rho).dot(d), dc);
            let gd_i = M2x4::gather(|l| ri[l].grad_v).mul_vec(d);
            let gd_j = M2x4::gather(|l| rj[l].grad_v).mul_vec(d);
            let dn = vj_n - vi_n;
            let dt = vj_t - vi_t;
            u_l = vi_n + 0.5 * L::lim4(gd_i.dot(n_ij), dn);
            u_r = vj_n - 0.5 * L::lim4(gd_j.dot(n_ij), dn);
            ut_l = vi_t + 0.5 * L::lim4(gd_i.dot(t_ij), dt);
            ut_r = vj_t - 0.5 * L::lim4(gd_j.dot(t_ij), dt);
        }
        let left = Side4::new4(rho_l, u_l, ut_l, eos);
        let right = Side4::new4(rho_r, u_r, ut_r, eos);
        let (v0_i, v0_j) = (vlanes(&ri, |r| r.v0), vlanes(&rj, |r| r.v0));
        let v0_ij = (v0_i + v0_j) * 0.5;
        let sol = riemann.solve4(&left, &right, v0_ij.dot(n_ij), eos);
        let v_e = n_ij * sol.un + t_ij * sol.ut;
        let rel = (v_e - v0_ij).dot(grad_w_ij);
        let f_m = w2 * 2.0 * sol.rho * rel;
        let mut f_q = (v_e * (sol.rho * rel) + grad_w_ij * sol.p) * (2.0 * w2);
        if V::ACTIVE {
            let w2v = match aux.visc_scale.is_empty() {
                true => w2,
                false => w2 * 0.5 * (lanes(&ri, |r| r.visc) + lanes(&rj, |r| r.visc)),
            };
            f_q = f_q - visc.pair4(w2v, rho_i, rho_j, x_ij, r_ij, grad_w_ij, v_i - v_j);
        }
        let f_v = w2 * (v0_j - v0_i).dot(grad_w_ij);
        (f_m, f_q, f_v)
    }
}
