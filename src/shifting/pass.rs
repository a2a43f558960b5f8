//! The IIPS pass of a time step (method.md §8–§9): after a complete step, when h·L∞(∇C) over the
//! active particles passes the threshold, IIPS moves the particles and ACS or MLS II updates the
//! fields, in rounds while the updated ∇C is still above the threshold. What it did is an
//! [`Activation`] (a row of iips.csv) and the run's [`IipsTotals`] (summary.json `iips`).

use crate::free_surface;
use crate::open_boundary::OpenBoundaries;
use crate::particles::State;
use crate::semidiscretization::SemiDiscretization;
use crate::shifting::across::{owns, Across};
use crate::shifting::acs::{self, Acs, AcsLines};
use crate::shifting::iips::{Iips, IipsReport};
use crate::shifting::krylov::Reductions;
use crate::shifting::mls::{self, MlsReport};
use crate::shifting::Correction;
use crate::timing::{Phase, PhaseTimers};
use std::time::Instant;

/// IIPS with its field update, run after a complete step when h·L∞(∇C) passes the threshold.
pub struct ShiftingPass {
    pub iips: Iips,
    pub correction: Correction,
    pub mls_form: mls::MlsForm,
    pub mls_volume: mls::MlsVolume,
    /// IIPS + update rounds per activation (`shifting.max_rounds`).
    pub max_rounds: usize,
    pub(crate) acs: Acs,
    /// Unknowns of the IIPS: the fluid rows outside the free-surface band, set at each trigger
    /// test (all fluid particles in the periodic cases).
    pub(crate) active: Vec<bool>,
    pub(crate) remove_mean: bool,
    /// Localised IIPS (`shifting.localise`).
    pub localise: Option<Localise>,
    /// The unknowns of the current round: `active`, or its localised part.
    unknowns: Vec<bool>,
    /// Scratch of the ring growth.
    grown: Vec<bool>,
    pub totals: IipsTotals,
}

/// Which particles a localised activation moves: the seeds h|∇C_i| > `fraction` × threshold
/// and `rings` rings of their neighbours (within the kernel support), among the active ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Localise {
    pub fraction: f64,
    pub rings: usize,
}

impl ShiftingPass {
    /// The pass of `case`'s IIPS kind over the rows of `layout`, of which the free fluid are
    /// the unknowns (walls are neighbours of the IIPS, never unknowns, §8.6); the mean
    /// displacement is removed in a bi-periodic box.
    pub fn new(
        case: &crate::case::Case,
        (params, correction): (crate::shifting::iips::IipsParams, Correction),
        kernel: crate::kernel::WendlandC2,
        layout: &crate::particles::RowLayout,
        periodic: bool,
    ) -> Self {
        ShiftingPass {
            iips: Iips::new(params, kernel),
            correction,
            mls_form: case.mls_form,
            mls_volume: case.mls_volume,
            max_rounds: case.iips_rounds,
            acs: Acs::default(),
            active: (0..layout.n).map(|i| i < layout.n_free).collect(),
            remove_mean: periodic,
            localise: case.localise,
            unknowns: Vec::new(),
            grown: Vec::new(),
            totals: IipsTotals::default(),
        }
    }
}

/// One IIPS activation, as logged in iips.csv.
#[derive(Clone, Copy, Debug)]
pub struct Activation {
    pub step: u64,
    pub t: f64,
    pub report: IipsReport,
    pub acs_substeps: usize,
    pub mls: MlsReport,
    pub t_update: f64,
    /// IIPS + update rounds in this activation.
    pub rounds: usize,
    /// h·L∞(∇C) of the updated state (volumes from the ACS/MLS volume line).
    pub after_update: f64,
    /// Displacements shortened to keep fluid 0.5Δ off the walls (§8.6).
    pub clipped: usize,
    /// Fluid mass changed by the field update: the MLS reinterpolation does not conserve it, ACS
    /// does except for its wall terms.
    pub mass_change: f64,
    /// Unknowns of the first round, and the particles eligible (free fluid outside the
    /// free-surface band): equal unless the activation is localised.
    pub unknowns: usize,
    pub eligible: usize,
}

/// Totals over the run (summary.json `iips`).
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct IipsTotals {
    pub activations: u64,
    /// Activations whose last IIPS solve ended above the stop level.
    pub unconverged: u64,
    /// Activations that left h·L∞(∇C) above the threshold once the volumes were updated.
    pub above_threshold_after_update: u64,
    pub rounds: u64,
    pub outer: u64,
    pub inner: u64,
    pub max_shift_over_dx: f64,
    /// Largest h·L∞(∇C) left by an activation (after the field update).
    pub worst_after: f64,
    pub acs_substeps: u64,
    pub mls_first_order: u64,
    pub mls_shepard: u64,
    /// Fluid mass changed by the field updates (see [`Activation::mass_change`]).
    pub correction_mass_change: f64,
    /// Sums over the activations of their first round's unknowns and eligible particles.
    pub unknowns: u64,
    pub eligible: u64,
    /// Activations ended by the stall exit (`shifting.stall`; counted as unconverged too).
    pub stalled: u64,
}

/// The marked rows, over all ranks (each counts the rows it owns).
fn count(mask: &[bool], across: &dyn Across) -> usize {
    let mine = mask.iter().enumerate().filter(|&(i, &m)| m && owns(across, i)).count();
    across.count(mine as u64) as usize
}

/// The ACS sub-steps of `shift` ([`acs::substeps`]), from its largest displacement over all
/// ranks (of the fluid rows `..nf`).
fn substeps(shift: &[crate::Vec2], across: &dyn Across, (cfl, dx): (f64, f64), nf: usize) -> usize {
    let largest =
        Reductions { across, counted: None }.max((0..nf).filter(|&i| owns(across, i)).map(|i| shift[i].norm()));
    acs::substeps(largest, cfl, dx)
}

/// The mass of the rows `..n`, over all ranks (an exact sum: the same bits on any split).
fn fluid_mass(st: &State, n: usize, across: &dyn Across) -> f64 {
    Reductions { across, counted: None }.sum((0..n).filter(|&i| owns(across, i)).map(|i| st.mass[i]))
}

/// Split over ranks: the rows another rank owns take its marks.
fn refresh_mask(across: &dyn Across, mask: &mut [bool]) {
    if across.owned().is_none() {
        return;
    }
    let mut v: Vec<f64> = mask.iter().map(|&m| m as u8 as f64).collect();
    across.refresh(1, &Some, &mut v);
    mask.iter_mut().zip(&v).for_each(|(m, &f)| *m = f != 0.0);
}

/// Split over ranks: the rows another rank owns take its state (position, volume, mass,
/// momentum).
pub fn refresh_state(across: &dyn Across, st: &mut State) {
    let (rows, got) = across.refresh_rows(6, &|i, out: &mut [f64]| {
        out.copy_from_slice(&[st.x[i][0], st.x[i][1], st.vol[i], st.mass[i], st.mom[i][0], st.mom[i][1]]);
    });
    for (&i, r) in rows.iter().zip(got.chunks_exact(6)) {
        st.x[i] = crate::Vec2::new(r[0], r[1]);
        (st.vol[i], st.mass[i]) = (r[2], r[3]);
        st.mom[i] = crate::Vec2::new(r[4], r[5]);
    }
}

/// What the pass works on: the parts of the simulation it reads and changes.
pub struct PassInputs<'a> {
    /// The right-hand side, with `aux` of the state just evaluated.
    pub rhs: &'a mut SemiDiscretization,
    pub state: &'a mut State,
    pub open: Option<&'a mut OpenBoundaries>,
    /// The solver's phase timers (IIPS, assembly, solve, ACS, MLS).
    pub timers: &'a mut PhaseTimers,
    pub step: u64,
    pub t: f64,
    pub dx: f64,
    pub cfl: f64,
    /// The other processes of a run split over ranks ([`crate::shifting::across::OneProcess`]
    /// in a serial run).
    pub across: &'a dyn Across,
}

impl ShiftingPass {
    /// When h·L∞(∇C) over the active particles of the state just evaluated exceeds the threshold
    /// (§8.5): IIPS + field update, repeated (up to `shifting.max_rounds`) while the ∇C of the
    /// updated state — with the volumes the ACS/MLS volume line has just changed — is still
    /// above the threshold. Returns the activation, if any; the caller evaluates the new state.
    pub fn regularise(&mut self, cx: &mut PassInputs) -> Option<Activation> {
        let n = cx.state.len();
        let n_free = cx.rhs.layout.n_free;
        let flags = &cx.rhs.aux.surface;
        // walls, the inlet buffer and the free-surface band are neighbours, never unknowns
        self.active.clear();
        self.active.extend((0..n).map(|i| i < n_free && free_surface::interior(flags, i)));
        let threshold = self.iips.params.threshold;
        if self.iips.h_linf(&cx.rhs.aux.grad_c, &self.active, cx.across) <= threshold {
            return None;
        }
        // split over ranks: a row another rank owns is an unknown when its owner says so
        refresh_mask(cx.across, &mut self.active);
        let rounds = self.max_rounds;
        let mut act: Option<Activation> = None;
        for _ in 0..rounds {
            let a = self.regularise_once(cx);
            act = Some(match act {
                None => a,
                Some(mut p) => {
                    let (r, q) = (&mut p.report, &a.report);
                    r.after = q.after;
                    r.converged = q.converged;
                    r.outer += q.outer;
                    r.inner += q.inner;
                    r.max_shift = r.max_shift.max(q.max_shift);
                    r.max_excursion += q.max_excursion;
                    r.worst_inner_residual = r.worst_inner_residual.max(q.worst_inner_residual);
                    r.polish_accepted += q.polish_accepted;
                    r.t_assemble += q.t_assemble;
                    r.t_solve += q.t_solve;
                    p.acs_substeps += a.acs_substeps;
                    p.mls.first_order += a.mls.first_order;
                    p.mls.shepard += a.mls.shepard;
                    p.t_update += a.t_update;
                    p.rounds += 1;
                    p.clipped += a.clipped;
                    p.mass_change += a.mass_change;
                    r.stalled = q.stalled;
                    p
                }
            });
            // ∇C of the updated state (new positions and, after ACS/MLS, new volumes).
            // prepare() times itself as neighbours and gradients; inside IIPS that time is IIPS's,
            // so it is moved out of those phases rather than counted twice.
            let (t, before) = (Instant::now(), cx.rhs.timers.clone());
            cx.rhs.prepare(cx.state);
            cx.rhs.timers.take_since(&before, &[Phase::Neighbours, Phase::Gradients]);
            cx.timers.add_seconds(Phase::Iips, t.elapsed().as_secs_f64());
            let level = self.iips.h_linf(&cx.rhs.aux.grad_c, &self.active, cx.across);
            act.as_mut().unwrap().after_update = level;
            if level <= threshold {
                break;
            }
        }
        let act = act.unwrap();
        let tot = &mut self.totals;
        let report = act.report;
        tot.activations += 1;
        tot.unconverged += (!report.converged) as u64;
        tot.above_threshold_after_update += (act.after_update > threshold) as u64;
        tot.rounds += act.rounds as u64;
        tot.outer += report.outer as u64;
        tot.inner += report.inner as u64;
        tot.max_shift_over_dx = tot.max_shift_over_dx.max(report.max_shift / cx.dx);
        tot.worst_after = tot.worst_after.max(act.after_update);
        tot.acs_substeps += act.acs_substeps as u64;
        tot.mls_first_order += act.mls.first_order as u64;
        tot.mls_shepard += act.mls.shepard as u64;
        tot.correction_mass_change += act.mass_change;
        tot.unknowns += act.unknowns as u64;
        tot.eligible += act.eligible as u64;
        tot.stalled += report.stalled as u64;
        if let Some(ob) = cx.open.as_deref_mut() {
            ob.flow.correction_mass_change += act.mass_change;
        }
        Some(act)
    }

    /// The unknowns of the last IIPS round: the active particles, or their localised part.
    pub fn unknowns(&self) -> &[bool] {
        if self.localise.is_some() {
            &self.unknowns
        } else {
            &self.active
        }
    }

    /// With `localise`, marks in `unknowns` the seeds h|∇C_i| > fraction × threshold among the
    /// active particles and `rings` rings of their neighbours in `nl` (the list of the current
    /// positions), and returns true; without, returns false (every active particle is one).
    /// Split over ranks, the rows another rank owns take its marks after the seeds and after
    /// each ring: a halo row's ∇C and neighbour row are truncated, its owner's are whole, and an
    /// owned row's ring reads its neighbours' marks (so the mask of every row within one
    /// support of an owned one is the serial run's).
    fn choose_unknowns(
        &mut self,
        grad_c: &[crate::Vec2],
        nl: &crate::neighbors::NeighborList,
        across: &dyn Across,
    ) -> bool {
        let Some(l) = self.localise else { return false };
        let level = l.fraction * self.iips.params.threshold / crate::kernel::Kernel::h(&self.iips.kernel);
        self.unknowns.clear();
        self.unknowns.extend(self.active.iter().zip(grad_c).map(|(&a, g)| a && g.norm() > level));
        refresh_mask(across, &mut self.unknowns);
        for _ in 0..l.rings {
            self.grown.clone_from(&self.unknowns);
            let (grown, active) = (&self.grown, &self.active);
            for (i, u) in self.unknowns.iter_mut().enumerate() {
                if active[i] && !*u && nl.col[nl.row(i)].iter().any(|&j| grown[j as usize]) {
                    *u = true;
                }
            }
            refresh_mask(across, &mut self.unknowns);
        }
        true
    }

    /// One IIPS solve and its field update (§9). Uses `rhs.aux` of the current state (MLS).
    fn regularise_once(&mut self, cx: &mut PassInputs) -> Activation {
        let sp = self;
        let t0 = Instant::now();
        let dom = cx.rhs.domain;
        let st = &mut *cx.state;
        // the rings, the pattern and the wall clip read the list as neighbours, not as kernel sums
        cx.rhs.tighten(st);
        let localised = sp.choose_unknowns(&cx.rhs.aux.grad_c, &cx.rhs.nl, cx.across);
        let unknowns = if localised { &sp.unknowns } else { &sp.active };
        let across = cx.across;
        let (n_unknowns, eligible) = (count(unknowns, across), count(&sp.active, across));
        // the translation null space of a periodic box exists only when nothing is frozen
        let remove_mean = sp.remove_mean && n_unknowns == eligible;
        // the right-hand side has just prepared this state (the step's evaluation, or the last
        // round's prepare): IIPS starts from its list, geometry and ∇C
        let (search, nl, geo, aux) = cx.rhs.prepared_parts();
        let start = crate::shifting::iips::Start { nl, geo, grad_c: &aux.grad_c };
        let (mut shift, report) =
            sp.iips.solve(search, &st.x, &st.vol, unknowns, &dom, remove_mean, Some(start), across);
        let mut clipped = 0;
        if let Some(w) = &cx.rhs.walls {
            // the rhs neighbour list is that of the current positions (evaluated before)
            let before = across.owned().map(|_| shift.clone());
            clipped = w.clip_shift(cx.rhs.layout.n_fluid, &st.x, &mut shift, cx.rhs.neighbors(), &dom, cx.dx);
            if let Some(b) = before {
                // the rows this rank owns, counted over the ranks
                let mine = (0..shift.len()).filter(|&i| owns(across, i) && shift[i] != b[i]).count();
                clipped = across.count(mine as u64) as usize;
            }
        }
        let layout = cx.rhs.layout;
        let nf = layout.n_fluid;
        let t_iips = t0.elapsed().as_secs_f64();
        cx.timers.add_seconds(Phase::IipsAssemble, report.t_assemble);
        cx.timers.add_seconds(Phase::IipsSolve, report.t_solve);
        cx.timers.add_seconds(Phase::Iips, (t_iips - report.t_assemble - report.t_solve).max(0.0));
        let tu = Instant::now();
        let kernel = cx.rhs.kernel;
        let mut act = Activation {
            step: cx.step,
            t: cx.t,
            report,
            acs_substeps: 0,
            mls: MlsReport::default(),
            t_update: 0.0,
            rounds: 1,
            after_update: f64::NAN,
            clipped,
            mass_change: 0.0,
            unknowns: n_unknowns,
            eligible,
        };
        let n_free = layout.n_free;
        match sp.correction {
            Correction::None => {
                for (x, s) in st.x.iter_mut().zip(&shift) {
                    *x = dom.wrap(*x + s);
                }
            }
            Correction::Acs => {
                let n = substeps(&shift, across, (cx.cfl, cx.dx), nf);
                let before = fluid_mass(st, nf, across);
                let between = &mut |s: &mut State| refresh_state(across, s);
                // the tightened list and geometry of the current positions serve the first sub-step
                let (search, nl, geo, _) = cx.rhs.prepared_parts();
                sp.acs.apply(search, st, nf, &shift, n, AcsLines::All, &dom, &kernel, Some((nl, geo)), between);
                // pairs among fluid and buffer rows conserve mass; the wall terms (§9.1) do not
                act.mass_change = fluid_mass(st, nf, across) - before;
                act.acs_substeps = n;
                if let Some(ob) = cx.open.as_deref_mut() {
                    // the pairwise ACS exchanges with the buffer are inflow (or its reverse)
                    ob.restore(st, &layout, true);
                }
            }
            Correction::Mls => {
                let aux = &cx.rhs.aux;
                let x_new: Vec<_> = st.x.iter().zip(&shift).map(|(x, s)| dom.wrap(x + s)).collect();
                let cloud = mls::Cloud { x: &st.x, vol: &st.vol, rho: &aux.rho, vel: &aux.vel };
                // the old neighbours within R of each x̄_i, from the candidates where they hold them
                let support = crate::kernel::Kernel::support(&kernel);
                let nl = cx.rhs.search.covering(&x_new, &st.x, &dom, support);
                // the rows this rank owns (the halo takes its owners' values after the update)
                let mine: Vec<bool> = (0..unknowns.len()).map(|i| unknowns[i] && owns(across, i)).collect();
                let (rho, vel, mut rep) = mls::remap(&cloud, &x_new, &mine, nl, sp.mls_form, &dom, &kernel);
                rep.first_order = across.count(rep.first_order as u64) as usize;
                rep.shepard = across.count(rep.shepard as u64) as usize;
                act.acs_substeps = match sp.mls_volume {
                    mls::MlsVolume::VolumeLine => {
                        let n = substeps(&shift, across, (cx.cfl, cx.dx), nf);
                        let between = &mut |s: &mut State| refresh_state(across, s);
                        let lines = AcsLines::VolumeOnly;
                        let (search, nl, geo, _) = cx.rhs.prepared_parts();
                        sp.acs.apply(search, st, nf, &shift, n, lines, &dom, &kernel, Some((nl, geo)), between);
                        n
                    }
                    // the volumes IIPS made ∇C vanish with stay, so the update does not re-create it
                    mls::MlsVolume::Frozen => {
                        st.x = x_new;
                        0
                    }
                };
                let before = fluid_mass(st, n_free, across);
                for i in 0..nf {
                    st.mass[i] = rho[i] * st.vol[i];
                    st.mom[i] = vel[i] * st.mass[i];
                }
                act.mass_change = fluid_mass(st, n_free, across) - before;
                if let Some(ob) = cx.open.as_deref_mut() {
                    // the buffer's volume line changed its mass, an exchange with nobody
                    ob.restore(st, &layout, false);
                }
                act.mls = rep;
            }
        }
        // the halo takes its owners' updated state
        refresh_state(across, st);
        act.t_update = tu.elapsed().as_secs_f64();
        cx.timers.add_seconds(if sp.correction == Correction::Mls { Phase::Mls } else { Phase::Acs }, act.t_update);
        act
    }
}
