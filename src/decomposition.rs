//! Domain decomposition for runs over several ranks (issue 21; the first part, in one process).
//!
//! Each rank owns the particles of one block of the domain, the blocks holding about the same
//! number of particles ([`Blocks::balanced`]: slabs along x, or recursive coordinate bisection
//! when that makes the ranks hold fewer rows). A rank holds its own rows and a halo of the
//! other ranks' particles near its block, and steps them with the unchanged engine: a
//! [`Simulation`] over its rows. Its rows keep the global row order (the order of the ids), so
//! every neighbour row, pair orientation and row sum of an owned particle is the serial run's
//! restricted to what it reads, and the owned rows advance exactly as in the serial run, to the
//! bit.
//!
//! The halo covers what the owned rows read ([`halo_depth`]): an evaluation of particle i reads
//! the state within two supports (its neighbours' MUSCL gradients, ∇C and transport velocities
//! reach one support further), three with the free surface (a neighbour's flag depends on
//! whether a particle within its band, itself within one support, is on the surface, which reads
//! that particle's kernel sum and ∇C: one support more). The halo's own rows read a truncated
//! support, so their evaluations are wrong from its outer edge inwards by reach·R per stage.
//! Two ways keep the owned rows exact:
//! - [`Exchange::PerStep`]: a halo of reach·R·stages plus the step's travel, one exchange per
//!   step; [`Decomposed`] (the ranks in turn, in one process) does this;
//! - [`Exchange::PerStage`]: a halo of reach·R plus the step's travel whose rows take their
//!   owners' stage state before each stage ([`Rank::advance`]'s `between`); the MPI run
//!   (crate::distributed) does this, so a rank holds about a third of the halo the other way
//!   needs, for one all-to-all of the halo's state per stage.
//!
//! After each step the owned rows go to whoever holds them next (their new owners by
//! position). The rows a rank keeps through an exchange keep their neighbour candidates
//! (carried by id), so the cell list is rebuilt as rarely as in the serial run.
//!
//! [`Decomposed`] runs K ranks in turn in one process with exactly that data flow — persistent
//! ranks, a Δt offered by each and the smallest taken, messages of particles between them — the
//! reference the MPI transport must reproduce (its messages become one all-to-all per step), and
//! what tests/decomposition.rs checks against the serial run. Walls and bodies are held whole by
//! every rank (their ghost values read the fluid within one support, so the halo's depth is
//! unchanged), and so is the jet's inlet buffer: its rows move with the inflow and are put back
//! to the inflow state after every step, so every rank has them to the bit, converts the same
//! ones into fluid and creates the same new rows with the same ids; only the rank that owns a
//! buffer row by position books the mass it gave the fluid, and only the owner of a removed
//! particle books its removal ([`Rank::advance`], [`settle`]). Under the per-stage exchange a
//! buffer row's stage state is its owner's by position too (its mass gathers the fluxes of the
//! fluid near it, which only its owner holds whole).
//!
//! IIPS is split over the ranks ([`split_iips`], crate::distributed): every rank runs the pass
//! on its rows, assembles the rows of S of the unknowns it owns, takes the entries of the other
//! unknowns from their owners before each product (the halo of the Lanczos vector) and after each
//! solve (of the displacement), refreshes its halo's state before each ACS sub-step and after the
//! update, and reduces over the ranks; it reads one support around a row, so its moves have the
//! halo's depth less one support as room ([`pass_room`]), and a pass that moves particles
//! further runs again from its start on a deeper halo (crate::distributed). Every sum of the
//! pass is exact before its one rounding (crate::shifting::exact_sum), so the order of the
//! terms does not matter: the result is the serial run's to the bit on any rank count
//! (localised unknowns too: the halo takes its owners' marks after the seeds and after each
//! ring). The cases the split pass does not cover (the solvers other than MINRES, the polish)
//! run it on the whole state, the
//! same on every rank: when the trigger level h·L∞(∇C) (the largest over the ranks' owned
//! unknowns, [`Rank::iips_level`]) passes the threshold, every rank gathers all owned
//! particles, regularises that global state with the serial pass ([`regularise_global`]) and
//! takes its rows of the result ([`Rank::take_from`]), also the serial run's to the bit but with
//! each rank doing all of the IIPS work. [`Decomposed`] (in one process) runs that gathered form.

use crate::case::Case;
use crate::error::Result;
use crate::geometry::Domain;
use crate::open_boundary::Ledger;
use crate::particles::State;
use crate::shifting::pass::Activation;
use crate::simulation::Simulation;
use crate::Vec2;

/// The ranks' blocks: rank r owns the (wrapped) positions p with lo ≤ p < hi on both axes of
/// `parts[r] = [lo, hi]`. The blocks tile the domain (±∞ beyond a bounded axis's particles, the
/// domain's bounds on a periodic one) and are cut at particle-count quantiles, so each holds as
/// many particles: as slabs along x ([`Blocks::slabs`]) or by recursive coordinate bisection
/// ([`Blocks::bisected`]); [`Blocks::balanced`] keeps the one whose ranks hold fewer rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Blocks {
    parts: Vec<[Vec2; 2]>,
    /// Per block: how many of the positions it was cut from it holds, and their extent.
    fill: Vec<(usize, Vec2)>,
    /// Length of each periodic axis (None when the axis is bounded).
    period: [Option<f64>; 2],
    /// Cut by the recursive bisection (else slabs along x).
    bisected: bool,
}

impl Blocks {
    /// `k` blocks over the positions `x` for a halo `depth` deep: slabs along x or the
    /// recursive bisection, whichever makes the ranks hold fewer rows in all (the halo grows
    /// with a block's perimeter: slabs hold 1 + 2dK/L_x × the particles, bisected blocks about
    /// 1 + 4d√K/L, so the bisection wins from a few ranks on; ties keep the slabs).
    pub fn balanced(x: &[Vec2], k: usize, domain: &Domain, depth: f64) -> Self {
        let slabs = Self::slabs(x, k, domain);
        if k == 1 {
            return slabs;
        }
        let bisected = Self::bisected(x, k, domain);
        if bisected.held_estimate(depth) < slabs.held_estimate(depth) {
            bisected
        } else {
            slabs
        }
    }

    /// `k` slabs along x, each with as many of the positions `x`.
    pub fn slabs(x: &[Vec2], k: usize, domain: &Domain) -> Self {
        Self::cut(x, k, domain, Some(0))
    }

    /// `k` blocks by recursive coordinate bisection of the positions `x`: a block of k ranks is
    /// cut across its particles' longer extent (x on a tie) into blocks of ⌊k/2⌋ and ⌈k/2⌉
    /// ranks with as many particles per rank.
    pub fn bisected(x: &[Vec2], k: usize, domain: &Domain) -> Self {
        Self::cut(x, k, domain, None)
    }

    fn cut(x: &[Vec2], k: usize, domain: &Domain, axis: Option<usize>) -> Self {
        assert!(k >= 1 && x.len() >= k, "{} particles cannot fill {k} blocks", x.len());
        let mut xs: Vec<Vec2> = x.iter().map(|p| domain.wrap(*p)).collect();
        let (mut lo, mut hi) = (Vec2::repeat(f64::NEG_INFINITY), Vec2::repeat(f64::INFINITY));
        for a in 0..2 {
            if domain.periodic[a] {
                (lo[a], hi[a]) = (domain.lo[a], domain.hi[a]);
            }
        }
        let mut cut = Vec::with_capacity(k);
        bisect(&mut xs, k, [lo, hi], axis, &mut cut);
        let (parts, fill) = cut.into_iter().unzip();
        let period = [0, 1].map(|a| domain.periodic[a].then(|| domain.hi[a] - domain.lo[a]));
        Blocks { parts, fill, period, bisected: axis.is_none() }
    }

    pub fn ranks(&self) -> usize {
        self.parts.len()
    }

    /// How the blocks were cut: "slabs" (along x) or "bisection" (recursive coordinate
    /// bisection), as the log and summary.json name it.
    pub fn kind(&self) -> &'static str {
        if self.bisected {
            "bisection"
        } else {
            "slabs"
        }
    }

    /// The rank that owns a particle at the (wrapped) position `p`.
    pub fn owner(&self, p: Vec2) -> usize {
        let inside = |b: &[Vec2; 2]| (0..2).all(|a| b[0][a] <= p[a] && p[a] < b[1][a]);
        self.parts.iter().position(inside).expect("the blocks tile the domain")
    }

    /// Distance from `p` to block `r` (0 inside), across the period of a periodic axis.
    pub fn gap(&self, r: usize, p: Vec2) -> f64 {
        let [lo, hi] = self.parts[r];
        let along = |a: usize| {
            let direct = |v: f64| {
                if v < lo[a] {
                    lo[a] - v
                } else if v >= hi[a] {
                    v - hi[a]
                } else {
                    0.0
                }
            };
            match self.period[a] {
                Some(l) => direct(p[a]).min(direct(p[a] - l)).min(direct(p[a] + l)),
                None => direct(p[a]),
            }
        };
        along(0).hypot(along(1))
    }

    /// The rows all ranks hold with a halo `depth` deep, estimated from each block's particles
    /// in O(K) (counting them would be O(N K) on every rank at every cut): a block of n
    /// particles spread over w × h holds about n (1 + a_x d/w)(1 + a_y d/h), with a its sides
    /// that face another block along each axis (none along a periodic axis it spans, two along
    /// one it does not, its cut sides along a bounded one).
    fn held_estimate(&self, depth: f64) -> f64 {
        let facing = |b: &[Vec2; 2], a: usize| match self.period[a] {
            Some(l) if b[1][a] - b[0][a] >= l * (1.0 - 1e-12) => 0.0,
            Some(_) => 2.0,
            None => (b[0][a].is_finite() as u8 + b[1][a].is_finite() as u8) as f64,
        };
        let grown = |b: &[Vec2; 2], ext: Vec2, a: usize| 1.0 + facing(b, a) * depth / ext[a].max(1e-12 * depth);
        self.parts.iter().zip(&self.fill).map(|(b, &(n, ext))| n as f64 * grown(b, ext, 0) * grown(b, ext, 1)).sum()
    }

    /// The rows rank `r` holds for the positions `x`: its own and every particle within `depth`
    /// of its block, ascending, with which of them it owns.
    pub fn rank_rows(&self, r: usize, x: &[Vec2], depth: f64) -> RankRows {
        let mut rows = Vec::new();
        let mut owned = Vec::new();
        for (i, p) in x.iter().enumerate() {
            let own = self.owner(*p) == r;
            if own || self.gap(r, *p) < depth {
                rows.push(i);
                owned.push(own);
            }
        }
        RankRows { rows, owned }
    }

    /// Largest block population of the positions `x` over the mean (1 when balanced).
    pub fn imbalance(&self, x: impl Iterator<Item = Vec2>) -> f64 {
        let mut count = vec![0usize; self.ranks()];
        x.for_each(|p| count[self.owner(p)] += 1);
        let total: usize = count.iter().sum();
        let most = *count.iter().max().unwrap_or(&0) as f64;
        most * self.ranks() as f64 / total.max(1) as f64
    }
}

/// A block's bounds, and how many particles it was cut with and their extent.
type Cut = ([Vec2; 2], (usize, Vec2));

/// Cuts `part`, which holds the positions `xs`, into `k` blocks appended to `out` with their
/// particle counts and extents: across `axis`, or across the positions' longer extent when None
/// (x on a tie), between two particles so that none sits on a cut.
fn bisect(xs: &mut [Vec2], k: usize, part: [Vec2; 2], axis: Option<usize>, out: &mut Vec<Cut>) {
    let extent = |a: usize| {
        let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[a]), h.max(p[a])));
        hi - lo
    };
    let ext = Vec2::new(extent(0), extent(1));
    if k == 1 {
        out.push((part, (xs.len(), ext)));
        return;
    }
    let a = axis.unwrap_or((ext[1] > ext[0]) as usize);
    xs.sort_by(|p, q| p[a].total_cmp(&q[a]));
    let k1 = k / 2;
    let q = k1 * xs.len() / k;
    let c = 0.5 * (xs[q - 1][a] + xs[q][a]);
    let (mut first, mut second) = (part, part);
    first[1][a] = c;
    second[0][a] = c;
    let (left, right) = xs.split_at_mut(q);
    bisect(left, k1, first, axis, out);
    bisect(right, k - k1, second, axis, out);
}

/// The rows of one rank: global row indices, ascending, and whether it owns each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RankRows {
    pub rows: Vec<usize>,
    pub owned: Vec<bool>,
}

/// Depth of a halo that keeps the owned rows exact through one step in which no particle moves
/// further than `travel`, each evaluation reading the state within `reach` supports of size
/// `support`, when the halo's rows are exchanged once per step (`Exchange::PerStep`: the
/// `stages` evaluations of the step read reach·stages supports) or take their owners' state
/// before every stage (`Exchange::PerStage`: reach supports).
pub fn halo_depth(support: f64, reach: usize, stages: usize, travel: f64, exchange: Exchange) -> f64 {
    let evaluations = match exchange {
        Exchange::PerStep => stages,
        Exchange::PerStage => 1,
    };
    support * (reach * evaluations) as f64 + travel
}

/// The room a halo leaves beyond the supports it must cover: the fastest particle moves by
/// u_max Δt ≤ cfl·h per step, and 2 × that is a bound with room (two particles closing in).
pub fn halo_travel(case: &Case) -> f64 {
    2.0 * case.cfl * case.h
}

/// The room a halo `depth` deep leaves an IIPS pass split over the ranks: every operation of
/// the pass reads one support around a row (∇C and the rows of S at the iterated positions,
/// ACS's pairs at each sub-step, MLS's fit around the new position, the wall clip), and the
/// halo's rows take their owners' values before each, so an owned row reads every particle it
/// would read in the serial run while no two particles close in by more than
/// `depth − support`: while twice the pass's largest excursion
/// ([`crate::shifting::iips::IipsReport::max_excursion`]) stays within it.
pub fn pass_room(depth: f64, support: f64) -> f64 {
    depth - support
}

/// The halo depth an IIPS pass whose particles move at most `excursion` from where it started
/// them needs ([`pass_room`]), with a quarter more for a pass run again on it (its excursion
/// is its own, not that of the pass read on the shallower halo).
pub fn pass_depth(support: f64, excursion: f64) -> f64 {
    support + 2.5 * excursion
}

/// How often a rank's halo rows take their owners' state (see [`halo_depth`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exchange {
    /// Once per step, with the exchange of the particles ([`Decomposed`] in one process).
    PerStep,
    /// Also before every Runge–Kutta stage (the MPI run, crate::distributed).
    PerStage,
}

/// How many supports one evaluation of `sim` reads (see the module doc): 2, or 3 with the free
/// surface.
pub fn evaluation_reach(sim: &Simulation) -> usize {
    if sim.rhs.free_surface.is_some() {
        3
    } else {
        2
    }
}

/// One particle in a message between ranks: its id and integrated state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Particle {
    pub id: u64,
    pub x: Vec2,
    pub vol: f64,
    pub mass: f64,
    pub mom: Vec2,
}

/// One rank: a simulation over its rows (ascending ids) and which of its free fluid rows it
/// owns. Every rank holds every inlet-buffer and wall row: they are few, move by their law and
/// carry no integrated state, so they are never sent.
pub struct Rank {
    pub sim: Simulation,
    /// For each free fluid row (rows `0..sim.n_free()`), whether this rank owns it.
    pub owned: Vec<bool>,
    /// This rank's number.
    pub me: usize,
}

impl Rank {
    /// Rank `r`'s rows of the state of `global` (its block of `blocks` and the halo `depth` deep).
    pub fn new(global: &Simulation, blocks: &Blocks, r: usize, depth: f64) -> Self {
        let rows = blocks.rank_rows(r, &global.fluid.state.x[..global.n_free()], depth);
        let mut sim = global.restricted(&rows.rows);
        // the IIPS pass is the global state's (see the module doc)
        sim.shifting = None;
        Rank { sim, owned: rows.owned, me: r }
    }

    /// Gives this rank its own IIPS pass, for an IIPS split over the ranks ([`split_iips`]),
    /// with the run's totals so far (those of a restart).
    pub fn keep_pass(&mut self, global: &Simulation) {
        let s = &mut self.sim;
        s.shifting = s.fresh_pass();
        if let (Some(p), Some(g)) = (&mut s.shifting, &global.shifting) {
            p.totals = g.totals;
        }
    }

    /// The IIPS trigger level h·L∞(∇C) over this rank's owned unknowns (the free rows outside
    /// the free-surface band) of the evaluated state; the largest over the ranks is the serial
    /// run's (a maximum is exact in any order).
    pub fn iips_level(&self) -> f64 {
        let aux = &self.sim.rhs.aux;
        let g = self
            .owned_rows()
            .filter(|&i| crate::free_surface::interior(&aux.surface, i))
            .map(|i| aux.grad_c[i].norm())
            .fold(0.0, f64::max);
        self.sim.case.h * g
    }

    /// Takes this rank's rows of the regularised `global` (its block and the halo, owned by
    /// position) and its open-boundary counters (the pass books ACS's exchanges with the
    /// buffer), and evaluates them.
    pub fn take_from(&mut self, global: &Simulation, blocks: &Blocks, depth: f64) {
        let rows = blocks.rank_rows(self.me, &global.fluid.state.x[..global.n_free()], depth).rows;
        self.incoming(rows.iter().map(|&i| particle(global, i)).collect(), blocks);
        if let (Some(r), Some(g)) = (&mut self.sim.open, &global.open) {
            r.flow = g.flow;
        }
        self.sim.evaluate();
    }

    /// Advances the rows by `dt` ([`Simulation::advance_between`], `between` seeing each stage
    /// state before its evaluation) and, with open boundaries, returns this rank's share of the
    /// step's [`Ledger`]: the mass given by the buffer rows in its block (zero for the others) and
    /// the removal of the particles it owned. The particles converted from the buffer are owned
    /// by position.
    pub fn advance(&mut self, dt: f64, blocks: &Blocks, between: &mut dyn FnMut(&mut State)) -> Option<Ledger> {
        if self.sim.open.is_none() {
            // no row is created or removed: the owned rows stay as they are
            self.sim.advance_between(dt, between);
            return None;
        }
        let ids_before: Vec<u64> = self.sim.fluid.id[..self.sim.n_free()].to_vec();
        debug_assert!(ids_before.windows(2).all(|w| w[0] < w[1]), "free rows out of id order");
        self.sim.advance_between(dt, between);
        let mut share = self.ledger_share(blocks)?;
        share.removed.retain(|&(row, _, _)| self.owned[row]);
        let (id, x) = (&self.sim.fluid.id, &self.sim.fluid.state.x);
        let owned: Vec<bool> = (0..self.sim.rhs.layout.n_free)
            .map(|i| match ids_before.binary_search(&id[i]) {
                Ok(k) => self.owned[k],
                Err(_) => blocks.owner(x[i]) == self.me,
            })
            .collect();
        self.owned = owned;
        Some(share)
    }

    /// This rank's share of the [`Ledger`] its rows recorded since the last one (a step's, or
    /// an IIPS pass's: ACS's exchanges with the inlet buffer): the mass given by the buffer rows
    /// in its block, zero for the others. `None` without open boundaries.
    pub fn ledger_share(&mut self, blocks: &Blocks) -> Option<Ledger> {
        let ob = self.sim.open.as_mut()?;
        let mut share = std::mem::take(&mut ob.ledger);
        for (x, g) in &mut share.given {
            if blocks.owner(*x) != self.me {
                *g = 0.0;
            }
        }
        Some(share)
    }

    /// Books the step's ledger settled over all ranks (the serial run's, [`settle`]).
    pub fn book(&mut self, settled: &Ledger) {
        if let Some(ob) = &mut self.sim.open {
            ob.book(settled);
        }
    }

    fn owned_rows(&self) -> impl Iterator<Item = usize> + '_ {
        self.owned.iter().enumerate().filter(|(_, &o)| o).map(|(i, _)| i)
    }

    /// Whether this rank owns fluid row `i`: its own free rows, and the inlet buffer's rows
    /// (which every rank holds) in its block.
    pub fn owns(&self, i: usize, blocks: &Blocks) -> bool {
        self.owned.get(i).copied().unwrap_or_else(|| blocks.owner(self.sim.fluid.state.x[i]) == self.me)
    }

    /// Rows held and rows owned (of the free fluid).
    pub fn held_and_owned(&self) -> (usize, usize) {
        (self.owned.len(), self.owned_rows().count())
    }

    /// What an IIPS pass changes on this rank, as it is before the pass: to run the pass again
    /// from the same start ([`Rank::back_to`]).
    pub fn pass_start(&self) -> PassStart {
        let s = &self.sim;
        let l = s.rhs.layout;
        PassStart {
            free: (0..l.n_free).map(|i| particle(s, i)).collect(),
            buffer: (l.n_free..l.n_fluid).map(|i| particle(s, i)).collect(),
            open: s.open.clone(),
            totals: s.shifting.as_ref().map(|p| p.totals),
        }
    }

    /// Back to the rows and counters of `start` ([`Rank::pass_start`]); the caller evaluates.
    pub fn back_to(&mut self, start: &PassStart, blocks: &Blocks) {
        self.incoming(start.free.clone(), blocks);
        let n_free = self.sim.n_free();
        let (id, st) = (&self.sim.fluid.id, &mut self.sim.fluid.state);
        for (k, p) in start.buffer.iter().enumerate() {
            let i = n_free + k;
            assert_eq!(id[i], p.id, "the inlet buffer changed in an IIPS pass");
            (st.x[i], st.vol[i], st.mass[i], st.mom[i]) = (p.x, p.vol, p.mass, p.mom);
        }
        self.sim.open.clone_from(&start.open);
        if let (Some(p), Some(t)) = (&mut self.sim.shifting, start.totals) {
            p.totals = t;
        }
    }

    /// The particles this rank owns, in id order.
    pub fn owned_particles(&self) -> Vec<Particle> {
        self.owned_rows().map(|i| particle(&self.sim, i)).collect()
    }

    /// The stable Δt of the owned rows of the evaluated state (the halo's outer rows read a
    /// truncated support); the minimum over the ranks is the serial run's Δt, exactly.
    pub fn offer(&self) -> f64 {
        self.sim.stable_dt_of(self.owned_rows()).0
    }

    /// The owned particles each rank needs for its next step: those it will own and those
    /// within `depth` of its block.
    pub fn outgoing(&self, blocks: &Blocks, depth: f64) -> Vec<Vec<Particle>> {
        let x = &self.sim.fluid.state.x;
        let owners: Vec<(usize, usize)> = self.owned_rows().map(|i| (i, blocks.owner(x[i]))).collect();
        (0..blocks.ranks())
            .map(|to| {
                owners
                    .iter()
                    .filter(|&&(i, owner)| owner == to || blocks.gap(to, x[i]) < depth)
                    .map(|&(i, _)| particle(&self.sim, i))
                    .collect()
            })
            .collect()
    }

    /// Takes the particles received (from every rank) as this rank's free rows, in id order
    /// (so the neighbour candidates are carried through by id, [`Simulation::replace_free`]).
    /// The clock stays: every rank advanced it by the same Δt.
    pub fn incoming(&mut self, mut got: Vec<Particle>, blocks: &Blocks) {
        got.sort_by_key(|p| p.id);
        self.owned = got.iter().map(|p| blocks.owner(p.x) == self.me).collect();
        self.sim.replace_free(fluid_of(&got));
    }
}

/// A rank's rows and counters before an IIPS pass ([`Rank::pass_start`]).
pub struct PassStart {
    free: Vec<Particle>,
    buffer: Vec<Particle>,
    open: Option<crate::open_boundary::OpenBoundaries>,
    totals: Option<crate::shifting::pass::IipsTotals>,
}

/// The serial run's ledger of a step from the ranks' shares ([`Rank::advance`]): each buffer
/// row's mass given is its owner's (the other ranks' are zero, so the sum over ranks is exact),
/// the removals in id order (the free rows' order in the serial run), the conversions from any
/// rank (they are the same on every rank).
pub fn settle(shares: &[Ledger]) -> Ledger {
    let mut given = shares[0].given.clone();
    for s in &shares[1..] {
        debug_assert_eq!(s.given.len(), given.len());
        for ((_, a), (_, b)) in given.iter_mut().zip(&s.given) {
            *a += b;
        }
    }
    let removed = shares.iter().flat_map(|s| s.removed.iter().copied()).collect();
    settled(given, removed, shares[0].converted.clone())
}

/// The serial run's ledger of a step from its parts: the buffer rows' given masses summed over
/// the ranks, every rank's removals (in any order) and the conversions.
pub fn settled(given: Vec<(Vec2, f64)>, mut removed: Vec<(usize, u64, f64)>, converted: Vec<f64>) -> Ledger {
    removed.sort_by_key(|&(_, id, _)| id);
    Ledger { given, removed, converted }
}

/// Row i of `sim` as a particle of a message.
fn particle(sim: &Simulation, i: usize) -> Particle {
    let s = &sim.fluid.state;
    Particle { id: sim.fluid.id[i], x: s.x[i], vol: s.vol[i], mass: s.mass[i], mom: s.mom[i] }
}

/// Whether a decomposed run splits the IIPS pass of `global` over its ranks
/// ([`crate::shifting::across`]): every rank its rows, the reductions exact over the ranks, so
/// the result is the serial run's to the bit (the inlet buffer's rows are owned by position
/// too, and ACS's exchanges with them are settled over the ranks like a step's; localised
/// unknowns take their owners' marks between the rings). The solvers other than MINRES and the
/// polish (an order-dependent sweep) run on the gathered state instead.
pub fn split_iips(global: &Simulation) -> bool {
    global.shifting.as_ref().is_some_and(|sp| {
        let p = &sp.iips.params;
        p.solver == crate::shifting::krylov::KrylovSolver::Minres && !p.polish
    })
}

/// Whether the IIPS pass of `global` runs at the evaluated state of the ranks whose largest
/// trigger level is `level` (as [`Simulation::evaluate_and_regularise`] decides it).
pub fn iips_due(global: &Simulation, level: f64, step: u64) -> bool {
    global.shifting.as_ref().is_some_and(|sp| level > sp.iips.params.threshold)
        && global.skip_regularise_at != Some(step)
}

/// The global state from every rank's owned particles (`all`, in any order) and the inlet
/// buffer and walls of `rank`, at its clock, regularised by the IIPS pass of `global`: the
/// serial run's regularised state. Returns the activation.
pub fn regularise_global(global: &mut Simulation, mut all: Vec<Particle>, rank: &Simulation) -> Option<Activation> {
    all.sort_by_key(|p| p.id);
    global.assemble(fluid_of(&all), rank);
    global.set_clock(rank.t, rank.step);
    global.evaluate_and_regularise()
}

/// The rows of a list of particles, in its order.
pub fn fluid_of(p: &[Particle]) -> crate::particles::Fluid {
    crate::particles::Fluid {
        state: crate::particles::State {
            x: p.iter().map(|p| p.x).collect(),
            vol: p.iter().map(|p| p.vol).collect(),
            mass: p.iter().map(|p| p.mass).collect(),
            mom: p.iter().map(|p| p.mom).collect(),
        },
        id: p.iter().map(|p| p.id).collect(),
    }
}

/// The global simulation of a decomposed run (from `restart` when given, see
/// [`Simulation::restart_from`]), its blocks and its halo depth: what every rank starts from.
/// Refused when the ranks outnumber the fluid particles ([`cut`]). Returns the restart's output
/// index too.
pub fn plan(
    case: Case,
    k: usize,
    restart: Option<&std::path::Path>,
    exchange: Exchange,
) -> Result<(Simulation, Blocks, f64, Option<usize>)> {
    let mut global = Simulation::new(case);
    let index = match restart {
        Some(p) => Some(global.restart_from(p)?),
        None => None,
    };
    let (blocks, depth) = cut(&global, k, exchange)?;
    Ok((global, blocks, depth, index))
}

/// The blocks of `k` ranks over the free fluid of `global` and the halo depth for `exchange`;
/// refused when the ranks outnumber the particles (a block would be empty).
pub fn cut(global: &Simulation, k: usize, exchange: Exchange) -> Result<(Blocks, f64)> {
    let n_free = global.n_free();
    if n_free < k {
        return Err(crate::error::Error::Input(format!(
            "decomposition over {k} ranks: only {n_free} fluid particles (at least one per rank)"
        )));
    }
    let c = &global.case;
    let travel = halo_travel(c);
    let support = crate::kernel::Kernel::support(&global.rhs.kernel);
    let depth = halo_depth(support, evaluation_reach(global), c.integrator.stages(), travel, exchange);
    // the rank rows keep the global order, which is the ids' for the free rows
    // (tests/decomposition.rs)
    debug_assert!(global.fluid.id[..n_free].windows(2).all(|w| w[0] < w[1]), "rows out of id order");
    Ok((Blocks::balanced(&global.fluid.state.x[..n_free], k, &global.rhs.domain, depth), depth))
}

/// K ranks stepped in turn in one process, with the data flow of a distributed run. Each step,
/// every rank evaluates its rows, offers the stable Δt of the rows it owns, advances by the
/// smallest offer, and sends each rank the owned particles that rank will own or needs for its
/// halo ([`Rank::outgoing`]); a rank's rows are then what it received, in id order (the global
/// row order of the periodic cases). The blocks are cut again when the population of one exceeds
/// the mean by more than `max_imbalance`.
pub struct Decomposed {
    pub ranks: Vec<Rank>,
    pub blocks: Blocks,
    /// Halo depth [m].
    pub depth: f64,
    /// The largest block population over the mean that is kept (default 1.1).
    pub max_imbalance: f64,
    /// Times the blocks were cut again.
    pub rebalances: usize,
    /// With IIPS: the global state the pass regularises (see the module doc).
    pub global: Option<Simulation>,
    /// IIPS activations so far.
    pub activations: usize,
}

impl Decomposed {
    /// `case` over `k` ranks (see [`plan`] for what is refused).
    pub fn new(case: Case, k: usize) -> Result<Self> {
        Self::split(&Simulation::new(case), k)
    }

    /// The state and clock of `global` over `k` ranks (see [`cut`] for what is refused).
    pub fn split(global: &Simulation, k: usize) -> Result<Self> {
        let (blocks, depth) = cut(global, k, Exchange::PerStep)?;
        Ok(Self::with_blocks(global, blocks, depth))
    }

    /// The state and clock of `global` over the ranks of `blocks`, with a halo `depth` deep.
    pub fn with_blocks(global: &Simulation, blocks: Blocks, depth: f64) -> Self {
        let k = blocks.ranks();
        let ranks = (0..k).map(|r| Rank::new(global, &blocks, r, depth)).collect();
        // a copy of the global state with a fresh IIPS pass (its counters start at zero)
        let copy = global.shifting.is_some().then(|| {
            let mut g = global.restricted(&(0..global.n_free()).collect::<Vec<_>>());
            if let Some(ob) = &mut g.open {
                ob.shared = false;
            }
            g
        });
        Decomposed { ranks, blocks, depth, max_imbalance: 1.1, rebalances: 0, global: copy, activations: 0 }
    }

    /// Rows held by all ranks over the rows owned (the halo overhead + 1).
    pub fn held_over_owned(&self) -> f64 {
        let (held, owned) = self.ranks.iter().map(Rank::held_and_owned).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        held as f64 / owned as f64
    }

    /// The owned particles of every rank, in id order: the global state.
    pub fn gather(&self) -> Vec<Particle> {
        let mut all: Vec<Particle> = self.ranks.iter().flat_map(|r| r.owned_particles()).collect();
        all.sort_by_key(|p| p.id);
        all
    }

    /// One step of every rank, then the exchange. Returns Δt.
    pub fn step(&mut self) -> f64 {
        self.ranks.iter_mut().for_each(|r| r.sim.evaluate());
        let level = self.ranks.iter().map(|r| r.iips_level()).fold(0.0, f64::max);
        let step = self.ranks[0].sim.step;
        if self.global.as_ref().is_some_and(|g| iips_due(g, level, step)) {
            let all = self.gather();
            let g = self.global.as_mut().unwrap();
            self.activations += regularise_global(g, all, &self.ranks[0].sim).is_some() as usize;
            self.ranks.iter_mut().for_each(|r| r.take_from(g, &self.blocks, self.depth));
        }
        let dt = self.ranks.iter().map(|r| r.offer()).fold(f64::INFINITY, f64::min);
        // every rank advances (a collect into Option would stop at the first None)
        let shares: Vec<Option<Ledger>> =
            self.ranks.iter_mut().map(|r| r.advance(dt, &self.blocks, &mut |_| {})).collect();
        if let Some(shares) = shares.into_iter().collect::<Option<Vec<Ledger>>>() {
            let settled = settle(&shares);
            self.ranks.iter_mut().for_each(|r| r.book(&settled));
        }
        let owned_x = self.ranks.iter().flat_map(|r| r.owned_rows().map(|i| r.sim.fluid.state.x[i]));
        if self.blocks.imbalance(owned_x) > self.max_imbalance {
            let x: Vec<Vec2> = self.gather().iter().map(|p| p.x).collect();
            self.blocks = Blocks::balanced(&x, self.ranks.len(), &self.ranks[0].sim.rhs.domain, self.depth);
            self.rebalances += 1;
        }
        // messages[from][to], then each rank's new rows from what it received
        let messages: Vec<Vec<Vec<Particle>>> =
            self.ranks.iter().map(|r| r.outgoing(&self.blocks, self.depth)).collect();
        for (to, rank) in self.ranks.iter_mut().enumerate() {
            let got: Vec<Particle> = messages.iter().flat_map(|m| m[to].iter().copied()).collect();
            rank.incoming(got, &self.blocks);
        }
        dt
    }
}
