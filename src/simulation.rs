//! A case in memory: its particles, right-hand side and clock, and what one step does —
//! evaluate, the IIPS pass, the stable Δt, the Runge–Kutta step, the open boundaries' re-layout —
//! with the reductions and the guard a step is observed by. No file is read or written here:
//! [`crate::driver::run`] adds the output, and tests and benches drive a [`Simulation`] directly.

use crate::case::Case;
use crate::free_surface;
use crate::kernel::WendlandC2;
use crate::open_boundary::OpenBoundaries;
use crate::particles::{Fluid, Rates, RowLayout, State};
use crate::semidiscretization::{InflowState, SemiDiscretization};
use crate::shifting::pass::{Activation, PassInputs, ShiftingPass};
use crate::time::{self, RkWorkspace};
use crate::timing::{Phase, PhaseTimers};
use crate::Vec2;
use std::time::Instant;

/// A case set up in memory: particles, right-hand side and clock. Tests and benches drive it
/// directly; [`run`] adds the output.
pub struct Simulation {
    pub case: Case,
    pub rhs: SemiDiscretization,
    pub fluid: Fluid,
    /// L(U) of the current state, valid after [`Simulation::evaluate`].
    pub k0: Rates,
    pub t: f64,
    pub step: u64,
    pub timers: PhaseTimers,
    /// The IIPS pass, for the IIPS kinds.
    pub shifting: Option<ShiftingPass>,
    /// Inflow and outflow, for the jet.
    pub open: Option<OpenBoundaries>,
    /// Wall time of the run before a restart, from the snapshot's `run_totals` [s].
    pub prior_wall_s: f64,
    /// Step of the last IIPS activation (a snapshot written at that step is already regularised).
    pub(crate) last_activation_step: Option<u64>,
    /// Set by a restart from a regularised snapshot: its step is not regularised again.
    pub(crate) skip_regularise_at: Option<u64>,
    ws: RkWorkspace,
}

/// The force on one body (a row of forces.csv).
#[derive(Clone, Debug)]
pub struct BodyForce {
    pub name: String,
    pub force: crate::walls::SetForce,
    pub cd: f64,
    pub cl: f64,
}

/// Reduced quantities of the current state (one diagnostics row, the bodies' forces and the
/// jet's plate pressure), over the free fluid.
#[derive(Clone, Debug, Default)]
pub struct Reduced {
    pub kinetic_energy: f64,
    pub mass: f64,
    pub momentum: [f64; 2],
    pub h_linf_grad_c: f64,
    pub max_density_deviation: f64,
    /// max |v| over the fluid.
    pub max_speed: f64,
    pub errors: Option<crate::case::taylor_green::ErrorNorms>,
    /// The force on each body (wall sets 1…).
    pub forces: Vec<BodyForce>,
    /// The jet's p/(ρ0U²) at its plate probe points (crate::plate).
    pub plate: Option<Vec<f64>>,
}

/// What [`Reduced`] is made of, over some of the free rows ([`Simulation::partial`]): sums
/// and maxima. The sums are exact (crate::shifting::exact_sum), so the parts of a run split
/// over ranks, added digit by digit (crate::distributed), are the whole's sums to the bit, and
/// [`Partial::finish`] gives the serial run's [`Reduced`] without gathering the state.
#[derive(Clone, Debug)]
pub struct Partial {
    /// Kinetic energy, mass, momentum x and y; Taylor–Green's error sums
    /// ([`crate::case::taylor_green::TaylorGreen::add_error_terms`]); then four per wall set
    /// (pressure x and y, viscous x and y; [`crate::walls::Walls::force_sums`]; zero for the
    /// tank's set 0, which no output reports, and without bodies none).
    pub sums: Vec<crate::shifting::exact_sum::ExactSum>,
    /// max |v|, max |∇C| outside the free-surface band, max |ρ/ρ0 − 1|, max |v_x − u_x|
    /// (Taylor–Green).
    pub maxima: [f64; 4],
    /// The jet's fluid near the plate ([`crate::plate::PlateProbe::near`]): few particles, so
    /// gathered rather than summed (the probes sum them in id order).
    pub plate: Vec<crate::plate::NearPlate>,
}

/// The sums of [`Partial`] before the wall sets'.
const STATE_SUMS: usize = 7;

impl Partial {
    /// The reduced quantities of `sim`'s case at its clock from the sums of all free rows.
    pub fn finish(&mut self, sim: &Simulation) -> Reduced {
        let v = |k: usize| self.sums[k].value();
        let [max_speed, g, dd, linf] = self.maxima;
        let forces = sim.rhs.walls.as_ref().filter(|w| w.sets.len() > 1).map_or(Vec::new(), |w| {
            let sets = w.sets.len();
            let rho0 = sim.case.material.rho0;
            (1..sets)
                .map(|k| {
                    let b = STATE_SUMS + 4 * k;
                    let f = crate::walls::SetForce {
                        pressure: Vec2::new(v(b), v(b + 1)),
                        viscous: Vec2::new(v(b + 2), v(b + 3)),
                    };
                    let s = &w.sets[k];
                    let tot = f.total();
                    let q = 0.5 * rho0 * s.u_ref * s.u_ref * s.l_ref;
                    let e = s.motion.drag_direction();
                    let e_perp = Vec2::new(-e[1], e[0]);
                    BodyForce { name: s.name.clone(), force: f, cd: -tot.dot(&e) / q, cl: tot.dot(&e_perp) / q }
                })
                .collect()
        });
        let plate = sim.case.jet().map(|j| {
            let probe = crate::plate::PlateProbe::new(j, sim.case.material.rho0);
            probe.sample(&mut self.plate, &sim.rhs.kernel)
        });
        Reduced {
            kinetic_energy: v(0),
            mass: v(1),
            momentum: [v(2), v(3)],
            h_linf_grad_c: sim.case.h * g,
            max_density_deviation: dd,
            max_speed,
            errors: sim.case.exact().map(|_| crate::case::taylor_green::ErrorNorms::of(&self.sums[4..7], linf)),
            forces,
            plate,
        }
    }
}

impl Simulation {
    pub fn new(case: Case) -> Self {
        let particles = case.particles(&case.eos());
        Self::with_particles(case, particles)
    }

    /// The case set up with the given particles instead of its own initial ones.
    pub fn with_particles(case: Case, particles: crate::case::Particles) -> Self {
        let eos = case.eos();
        let crate::case::Particles { fluid, layout, walls, open } = particles;
        let kernel = WendlandC2::new(case.h);
        let mut rhs = SemiDiscretization::new(kernel, eos, case.domain(), case.scheme, case.dx);
        rhs.layout = layout;
        rhs.walls = walls;
        rhs.free_surface = case.free_surface;
        rhs.inflow = open.as_ref().map(|ob| InflowState { velocity: ob.inlet.velocity, rho: ob.inlet.rho });
        let mut sim = Self {
            case,
            rhs,
            fluid,
            k0: Rates::default(),
            t: 0.0,
            step: 0,
            timers: PhaseTimers::default(),
            shifting: None,
            open,
            prior_wall_s: 0.0,
            last_activation_step: None,
            skip_regularise_at: None,
            ws: RkWorkspace::default(),
        };
        sim.shifting = sim.fresh_pass();
        sim
    }

    /// A new IIPS pass for this simulation's case and rows (`None` without IIPS); the mean
    /// displacement is removed in a bi-periodic box.
    pub fn fresh_pass(&self) -> Option<ShiftingPass> {
        let periodic = self.rhs.domain.periodic == [true, true];
        let case = &self.case;
        case.iips.map(|iips| ShiftingPass::new(case, iips, self.rhs.kernel, &self.rhs.layout, periodic))
    }

    /// Which rows are fluid, inlet buffer and walls (the right-hand side holds the one copy).
    pub fn layout(&self) -> RowLayout {
        self.rhs.layout
    }

    /// Number of fluid and inlet-buffer rows (`0..n_fluid` of the state; walls follow).
    pub fn n_fluid(&self) -> usize {
        self.rhs.layout.n_fluid
    }

    /// Number of integrated fluid particles (rows `0..n_free`; the inlet buffer follows).
    pub fn n_free(&self) -> usize {
        self.rhs.layout.n_free
    }

    /// The phase times of the solver and of its right-hand side together.
    pub fn phase_timers(&self) -> PhaseTimers {
        let mut timers = self.timers.clone();
        timers.merge(&self.rhs.timers);
        timers
    }

    /// Force of the fluid on each body of the evaluated state, with (C_D, C_L) (see
    /// [`ForceRow`]).
    pub fn body_forces(&self) -> Vec<BodyForce> {
        self.reduce().forces
    }

    pub fn particles(&self) -> usize {
        self.fluid.state.len()
    }

    /// k0 = L(U) for the current state (also fills `rhs.aux`).
    pub fn evaluate(&mut self) {
        self.rhs.t = self.t;
        self.rhs.evaluate(&self.fluid.state, &mut self.k0);
    }

    /// The stable Δt of (S-10) for the current state; requires [`Simulation::evaluate`].
    pub fn stable_dt(&self) -> f64 {
        self.stable_dt_limit().0
    }

    /// The stable Δt and the particle that limits it most.
    pub fn stable_dt_limit(&self) -> (f64, usize) {
        self.stable_dt_of(0..self.n_free())
    }

    /// The stable Δt of the given rows and the one that limits it most (a rank's own rows).
    pub fn stable_dt_of(&self, rows: impl Iterator<Item = usize>) -> (f64, usize) {
        let nu = self.case.material.nu;
        time::stable_dt(self.case.cfl, self.case.h, nu, &self.rhs.aux, &self.k0, &self.fluid.state, rows)
    }

    /// Replaces the free fluid rows of this simulation with `free` (a rank's rows after an
    /// exchange); the inlet buffer and the wall rows stay as they are. The neighbour candidates
    /// are carried through by id when both the old and the new free rows ascend in id (a rank's
    /// do: [`crate::decomposition`]), forgotten otherwise; everything else is sized at the next
    /// evaluation.
    pub fn replace_free(&mut self, free: Fluid) {
        let l = self.rhs.layout;
        let old = &self.fluid.id[..l.n_free];
        let ascending = |v: &[u64]| v.windows(2).all(|w| w[0] < w[1]);
        let map: Option<Vec<Option<usize>>> = (ascending(old) && ascending(&free.id)).then(|| {
            let kept = (l.n_free..l.n).map(Some);
            free.id.iter().map(|id| old.binary_search(id).ok()).chain(kept).collect()
        });
        let rest = self.non_free_rows();
        self.set_rows(free, rest, l.buffer().len());
        match map {
            Some(m) => self.rhs.search.carry(&m, &self.fluid.state.x, &self.rhs.domain),
            None => self.rhs.search.invalidate(),
        }
    }

    /// The gathered state of a decomposed run: the free rows `free` and, from `rank` (every rank
    /// holds the same), the inlet buffer with its counters and the wall rows.
    pub fn assemble(&mut self, free: Fluid, rank: &Simulation) {
        self.set_rows(free, rank.non_free_rows(), rank.rhs.layout.buffer().len());
        self.rhs.search.invalidate();
        self.open.clone_from(&rank.open);
        if let Some(ob) = &mut self.open {
            ob.shared = false;
        }
    }

    /// The rows after the free fluid: the inlet buffer and the walls.
    fn non_free_rows(&self) -> Fluid {
        let l = self.rhs.layout;
        self.fluid.select(&(l.n_free..l.n).collect::<Vec<_>>())
    }

    /// The rows `free`, then `rest` (`n_buffer` buffer rows and the walls).
    fn set_rows(&mut self, mut free: Fluid, rest: Fluid, n_buffer: usize) {
        let n_free = free.state.len();
        free.extend(rest);
        self.rhs.layout = RowLayout { n_free, n_fluid: n_free + n_buffer, n: free.state.len() };
        self.fluid = free;
    }

    /// Sets the clock (after a step, or for a decomposed run's gathered state) and places the
    /// walls where their motion laws put them at that time.
    pub fn set_clock(&mut self, t: f64, step: u64) {
        (self.t, self.step) = (t, step);
        if let Some(w) = &self.rhs.walls {
            w.place(t, &mut self.fluid.state.x[self.rhs.layout.walls()]);
        }
    }

    /// A copy of this simulation's clock and case holding only the free fluid `rows`
    /// (ascending), every inlet-buffer row and every wall row, with fresh buffers: a rank's part
    /// of the state ([`crate::decomposition`]), whose open boundaries are `shared`. The rows keep
    /// their global order: the free rows', the buffer's, the walls'.
    pub fn restricted(&self, rows: &[usize]) -> Simulation {
        let layout = self.rhs.layout;
        debug_assert!(rows.windows(2).all(|w| w[0] < w[1]), "rows must ascend");
        debug_assert!(rows.last().is_none_or(|&r| r < layout.n_free), "only free rows are chosen");
        let all: Vec<usize> = rows.iter().copied().chain(layout.n_free..layout.n).collect();
        let fluid = self.fluid.select(&all);
        let n_fluid = rows.len() + layout.buffer().len();
        let layout = RowLayout { n_free: rows.len(), n_fluid, n: all.len() };
        let mut open = self.open.clone();
        if let Some(ob) = &mut open {
            ob.shared = true;
        }
        let particles = crate::case::Particles { fluid, layout, walls: self.rhs.walls.clone(), open };
        let mut local = Simulation::with_particles(self.case.clone(), particles);
        local.t = self.t;
        local.step = self.step;
        local
    }

    /// One step of size dt from the evaluated state; positions wrapped afterwards.
    pub fn advance(&mut self, dt: f64) {
        self.advance_between(dt, &mut |_| {});
    }

    /// [`Simulation::advance`] with `between` called on each stage state before its evaluation
    /// (see [`time::step`]).
    pub fn advance_between(&mut self, dt: f64, between: &mut dyn FnMut(&mut State)) {
        let t0 = Instant::now();
        let before = self.rhs.timers.clone();
        let (u, ws) = (&mut self.fluid.state, &mut self.ws);
        time::step(self.case.integrator, &mut self.rhs, u, &self.k0, self.t, dt, ws, between);
        let dom = self.rhs.domain;
        for x in &mut self.fluid.state.x {
            *x = dom.wrap(*x);
        }
        // the clock moves on, and the walls go exactly where their motion laws put them (the
        // stages integrated them to O(dt⁴))
        self.set_clock(self.t + dt, self.step + 1);
        if let Some(ob) = &mut self.open {
            ob.restore(&mut self.fluid.state, &self.rhs.layout, true);
            if let Some(r) = ob.update(&mut self.fluid, &self.rhs.layout) {
                self.rhs.layout = r.layout;
                // the neighbour candidates are indexed by row: carried through a removal (nearly
                // every step once particles leave) and a creation (the created rows' candidates
                // searched at their positions); every stage's list is filtered from them, so
                // this is the one place a re-layout touches
                self.rhs.search.carry(&r.old_of_new, &self.fluid.state.x, &self.rhs.domain);
            }
        }
        let inner = self.rhs.timers.since(&before, &[Phase::Neighbours, Phase::Gradients, Phase::Fluxes]);
        let total = t0.elapsed().as_secs_f64();
        self.timers.stop(Phase::Integration, t0);
        // Only the part outside the right-hand side counts as integration.
        self.timers.add_seconds(Phase::Integration, -inner.min(total));
    }

    /// Evaluates L(U) and, when IIPS is on and h·L∞(∇C) over its active particles exceeds the
    /// threshold (§8.5), runs the IIPS pass ([`ShiftingPass::regularise`]), then evaluates the
    /// new state. Returns the activation, if any.
    pub fn evaluate_and_regularise(&mut self) -> Option<Activation> {
        self.evaluate();
        if self.skip_regularise_at.take() == Some(self.step) {
            return None;
        }
        let act = self.regularise_across(&crate::shifting::across::OneProcess)?;
        // the pass ends with a prepare of the regularised state: reuse it
        self.rhs.evaluate_prepared(&self.fluid.state, &mut self.k0);
        Some(act)
    }

    /// The IIPS pass on the evaluated state, its reductions and halo over the processes of
    /// `across` (a rank's rows of a decomposed run, crate::distributed); the caller evaluates the
    /// new state. Returns the activation, if any.
    pub fn regularise_across(&mut self, across: &dyn crate::shifting::across::Across) -> Option<Activation> {
        let sp = self.shifting.as_mut()?;
        let mut cx = PassInputs {
            rhs: &mut self.rhs,
            state: &mut self.fluid.state,
            open: self.open.as_mut(),
            timers: &mut self.timers,
            step: self.step,
            t: self.t,
            dx: self.case.dx,
            cfl: self.case.cfl,
            across,
        };
        let act = sp.regularise(&mut cx)?;
        self.last_activation_step = Some(self.step);
        Some(act)
    }

    /// Books, in the gathered state of a decomposed run, an activation that `rank` (rank 0's
    /// part) ran split over the ranks at `step`: the run's IIPS totals are `rank`'s.
    pub fn record_activation(&mut self, rank: &Simulation, step: u64) {
        self.last_activation_step = Some(step);
        if let (Some(g), Some(r)) = (&mut self.shifting, &rank.shifting) {
            g.totals = r.totals;
        }
    }

    pub fn step_once(&mut self) -> f64 {
        self.evaluate_and_regularise();
        let dt = self.stable_dt();
        self.advance(dt);
        dt
    }

    /// Reductions of the evaluated state over the free fluid ([`Simulation::partial`] of all
    /// its rows).
    pub fn reduce(&self) -> Reduced {
        self.partial(&|_| true).finish(self)
    }

    /// The sums and maxima of [`Reduced`] over the free rows `mine` of the evaluated state
    /// (a rank's own rows; their owned values are the serial run's, so the ranks' parts merge
    /// into its totals). The free-surface band, whose support is truncated, is left out of the
    /// largest |∇C|, as from the IIPS trigger.
    pub fn partial(&self, mine: &(dyn Fn(usize) -> bool + Sync)) -> Partial {
        use crate::shifting::exact_sum::ExactSum;
        use rayon::prelude::*;
        let s = &self.fluid.state;
        let aux = &self.rhs.aux;
        let rho0 = self.case.material.rho0;
        let flags = &aux.surface;
        let tg = self.case.exact();
        // In parallel over the rows: the sums are exact and the maxima are maxima, so neither
        // depends on how the rows are split or merged (the same bits on any number of threads).
        // Serial, this was 2 % of an explicit Taylor–Green step on one thread and 4 % on two.
        type Acc = (Vec<ExactSum>, [f64; 4]);
        let empty = || -> Acc { (vec![ExactSum::new(); STATE_SUMS], [0.0f64; 4]) };
        let (mut sums, m) = (0..self.n_free())
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| mine(i))
            .fold(empty, |(mut sums, mut m): Acc, i| {
                let v = aux.vel[i];
                for (k, x) in
                    [0.5 * s.mass[i] * v.norm_squared(), s.mass[i], s.mom[i][0], s.mom[i][1]].into_iter().enumerate()
                {
                    sums[k].add(x);
                }
                m[0] = m[0].max(v.norm());
                if free_surface::interior(flags, i) {
                    m[1] = m[1].max(aux.grad_c[i].norm());
                }
                m[2] = m[2].max((aux.rho[i] / rho0 - 1.0).abs());
                if let Some(tg) = &tg {
                    m[3] = m[3].max(tg.add_error_terms(s.x[i], s.vol[i], v[0], self.t, &mut sums[4..7]));
                }
                (sums, m)
            })
            .reduce(empty, |(mut sa, mut ma), (sb, mb)| {
                sa.iter_mut().zip(&sb).for_each(|(a, b)| a.merge(b));
                ma.iter_mut().zip(mb).for_each(|(a, b)| *a = a.max(b));
                (sa, ma)
            });
        if self.rhs.walls.as_ref().is_some_and(|w| w.sets.len() > 1) {
            sums.extend(self.rhs.wall_force_sums(s, mine).into_iter().flatten());
        }
        let plate = match self.case.jet() {
            Some(j) => {
                let probe = crate::plate::PlateProbe::new(j, rho0);
                let rows = (&s.x[..], &aux.p[..], &s.vol[..], &self.fluid.id[..]);
                probe.near(rows, self.n_free(), mine, &self.rhs.kernel)
            }
            None => Vec::new(),
        };
        Partial { sums, maxima: m, plate }
    }

    /// The per-step guard (cheap reductions): positions, velocities and densities finite, the
    /// density within its band. Returns the first offending particle, as (index, quantity,
    /// value, reason).
    pub fn check(&self) -> Option<(usize, &'static str, f64, String)> {
        let s = &self.fluid.state;
        let aux = &self.rhs.aux;
        let rho0 = self.case.material.rho0;
        let band = self.case.density_band;
        if let Some((i, what)) =
            self.rhs.walls.as_ref().and_then(|w| w.violation(&s.x[..self.rhs.layout.n_fluid], self.t))
        {
            return Some((i, "position", s.x[i][0], format!("{what} at ({}, {})", s.x[i][0], s.x[i][1])));
        }
        for i in 0..self.n_free() {
            for (q, v) in
                [("x", s.x[i][0]), ("y", s.x[i][1]), ("vx", aux.vel[i][0]), ("vy", aux.vel[i][1]), ("volume", s.vol[i])]
            {
                if !v.is_finite() {
                    return Some((i, q, v, "not finite".into()));
                }
            }
            let rho = aux.rho[i];
            if !rho.is_finite() || (rho / rho0 - 1.0).abs() > band {
                return Some((
                    i,
                    "density",
                    rho,
                    format!("outside rho0·(1 ± {band}) = [{}, {}]", rho0 * (1.0 - band), rho0 * (1.0 + band)),
                ));
            }
        }
        None
    }
}
