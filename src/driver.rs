//! The time loop: evaluate → diagnose/guard/output → time step → Runge–Kutta step. Nothing else.

use crate::case::Case;
use crate::error::{Error, Result};
use crate::free_surface;
use crate::kernel::WendlandC2;
use crate::open_boundary::OpenBoundaries;
use crate::output::{self, snapshot, CsvLog, CsvRow, DiagnosticsRow, XdmfEntry};
use crate::particles::{Fluid, Rates};
use crate::plate::PlateProbe;
use crate::semidiscretization::{BufferRows, SemiDiscretization};
use crate::shifting::acs::{self, Acs, AcsLines};
use crate::shifting::iips::{Iips, IipsReport};
use crate::shifting::mls::{self, MlsReport};
use crate::shifting::Correction;
use crate::time::{self, RkWorkspace};
use crate::timing::{Phase, PhaseTimers};
use crate::Vec2;
use serde_json::json;
use std::path::{Path, PathBuf};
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
    /// The jet's plate-pressure probes.
    pub plate: Option<PlateProbe>,
    /// Wall time of the run before a restart, from the snapshot's `run_totals` [s].
    pub prior_wall_s: f64,
    /// Step of the last IIPS activation (a snapshot written at that step is already regularised).
    last_activation_step: Option<u64>,
    /// Set by a restart from a regularised snapshot: its step is not regularised again.
    skip_regularise_at: Option<u64>,
    ws: RkWorkspace,
}

/// What a snapshot carries of the run so far (attribute `run_totals`, JSON), so that the summary
/// of a restarted run counts the whole run and its first step is not regularised twice.
#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
struct RunTotals {
    wall_time_s: f64,
    phases: std::collections::BTreeMap<String, f64>,
    iips: Option<IipsTotals>,
    last_activation_step: Option<u64>,
}

/// IIPS with its field update, run after a complete step when h·L∞(∇C) passes the threshold.
pub struct ShiftingPass {
    pub iips: Iips,
    pub correction: Correction,
    pub mls_form: mls::MlsForm,
    /// IIPS + update rounds per activation (`shifting.max_rounds`).
    pub max_rounds: usize,
    acs: Acs,
    /// Unknowns of the IIPS: the fluid rows outside the free-surface band, set at each trigger
    /// test (all fluid particles in the periodic cases).
    active: Vec<bool>,
    remove_mean: bool,
    pub totals: IipsTotals,
}

/// The force on one body (a row of forces.csv).
#[derive(Clone, Debug)]
pub struct BodyForce {
    pub name: String,
    pub force: crate::walls::SetForce,
    pub cd: f64,
    pub cl: f64,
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
}

/// Totals over the run (summary.json `iips`).
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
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
}

/// forces.csv: one row per body per step, the force of the fluid on the body [N/m] and
/// C_D = −F·e/(½ρ0U²L), C_L = F·e⊥/(½ρ0U²L), e the body's direction of motion (+x for a fixed
/// or tabulated body), so that the drag resisting the motion is positive.
#[derive(serde::Serialize, Clone, Debug, Default)]
pub struct ForceRow {
    pub step: u64,
    pub t: f64,
    pub body: String,
    pub fx: f64,
    pub fy: f64,
    pub fx_pressure: f64,
    pub fy_pressure: f64,
    pub fx_viscous: f64,
    pub fy_viscous: f64,
    pub cd: f64,
    pub cl: f64,
}

impl CsvRow for ForceRow {
    const HEADER: &'static [&'static str] =
        &["step", "t", "body", "fx", "fy", "fx_pressure", "fy_pressure", "fx_viscous", "fy_viscous", "cd", "cl"];
}

/// One row of iips.csv: an activation (`converged` 1 when its last solve reached the stop level).
#[derive(serde::Serialize, Clone, Copy, Debug, Default)]
pub struct IipsRow {
    pub step: u64,
    pub t: f64,
    pub before: f64,
    pub after: f64,
    pub after_update: f64,
    pub rounds: usize,
    pub outer: usize,
    pub inner: usize,
    pub max_shift_over_dx: f64,
    pub converged: u8,
    pub worst_inner_residual: f64,
    pub polish_accepted: usize,
    pub clipped: usize,
    pub acs_substeps: usize,
    pub mls_first_order: usize,
    pub mls_shepard: usize,
    pub t_assemble: f64,
    pub t_solve: f64,
    pub t_update: f64,
}

impl CsvRow for IipsRow {
    const HEADER: &'static [&'static str] = &[
        "step",
        "t",
        "before",
        "after",
        "after_update",
        "rounds",
        "outer",
        "inner",
        "max_shift_over_dx",
        "converged",
        "worst_inner_residual",
        "polish_accepted",
        "clipped",
        "acs_substeps",
        "mls_first_order",
        "mls_shepard",
        "t_assemble",
        "t_solve",
        "t_update",
    ];
}

impl Activation {
    pub fn csv_row(&self, dx: f64) -> IipsRow {
        let r = &self.report;
        IipsRow {
            step: self.step,
            t: self.t,
            before: r.before,
            after: r.after,
            after_update: self.after_update,
            rounds: self.rounds,
            outer: r.outer,
            inner: r.inner,
            max_shift_over_dx: r.max_shift / dx,
            converged: r.converged as u8,
            worst_inner_residual: r.worst_inner_residual,
            polish_accepted: r.polish_accepted as usize,
            clipped: self.clipped,
            acs_substeps: self.acs_substeps,
            mls_first_order: self.mls.first_order,
            mls_shepard: self.mls.shepard,
            t_assemble: r.t_assemble,
            t_solve: r.t_solve,
            t_update: self.t_update,
        }
    }
}

/// Reduced quantities of the current state (one diagnostics row).
#[derive(Clone, Copy, Debug, Default)]
pub struct Reduced {
    pub kinetic_energy: f64,
    pub mass: f64,
    pub momentum: [f64; 2],
    pub h_linf_grad_c: f64,
    pub max_density_deviation: f64,
    /// max |v| over the fluid.
    pub max_speed: f64,
    pub errors: Option<crate::case::taylor_green::ErrorNorms>,
}

impl Simulation {
    pub fn new(case: Case) -> Self {
        let eos = case.eos();
        let (fluid, walls, open) = case.particles(&eos);
        let kernel = WendlandC2::new(case.h);
        let mut rhs = SemiDiscretization::new(kernel, eos, case.domain(), case.scheme, case.dx);
        rhs.walls = walls;
        rhs.free_surface = case.free_surface;
        rhs.buffer =
            open.as_ref().map(|ob| BufferRows { start: ob.n_free, velocity: ob.inlet.velocity, rho: ob.inlet.rho });
        let plate = case.jet().map(|j| PlateProbe::new(j, case.file.fluid.rho0));
        let n = fluid.state.len();
        let nf = rhs.n_free(n);
        let shifting = case.iips.map(|(params, correction)| ShiftingPass {
            iips: Iips::new(params, kernel),
            correction,
            mls_form: case.mls_form,
            max_rounds: case.iips_rounds,
            acs: Acs::default(),
            // walls are neighbours of the IIPS, never unknowns (§8.6)
            active: (0..n).map(|i| i < nf).collect(),
            remove_mean: rhs.domain.periodic == [true, true],
            totals: IipsTotals::default(),
        });
        Self {
            case,
            rhs,
            fluid,
            k0: Rates::default(),
            t: 0.0,
            step: 0,
            timers: PhaseTimers::default(),
            shifting,
            open,
            plate,
            prior_wall_s: 0.0,
            last_activation_step: None,
            skip_regularise_at: None,
            ws: RkWorkspace::default(),
        }
    }

    /// Number of fluid and inlet-buffer rows (`0..n_fluid` of the state; walls follow).
    pub fn n_fluid(&self) -> usize {
        self.rhs.n_fluid(self.fluid.state.len())
    }

    /// Sets the row layout of a case with an inlet: fluid `0..n_free`, buffer `n_free..n_fluid`,
    /// walls after; the open boundaries, the buffer and the walls each keep one of these bounds.
    fn set_layout(&mut self, n_free: usize, n_fluid: usize) {
        if let Some(ob) = &mut self.open {
            ob.n_free = n_free;
        }
        if let Some(b) = &mut self.rhs.buffer {
            b.start = n_free;
        }
        if let Some(w) = &mut self.rhs.walls {
            w.n_fluid = n_fluid;
        }
    }

    /// Number of integrated fluid particles (rows `0..n_free`; the inlet buffer follows).
    pub fn n_free(&self) -> usize {
        self.rhs.n_free(self.fluid.state.len())
    }

    /// Active effects: the right-hand side's and the per-step passes'.
    pub fn effects(&self) -> Vec<String> {
        let mut e = self.case.scheme.effects();
        match &self.rhs.walls {
            Some(w) => {
                e.push(format!("walls(dummy particles, adami2012 ghost pressure, {} wall particles)", w.len()));
                for s in &w.sets[1..] {
                    e.push(format!("body({}: {})", s.name, s.motion.describe()));
                }
            }
            None => e.push("periodic-boundaries".into()),
        }
        if let Some(ob) = &self.open {
            let i = &ob.inlet;
            e.push(format!(
                "inlet(buffer of {} rows over |x| < {} at y > {}, v = ({}, {}))",
                i.layers, i.half_width, i.y_plane, i.velocity[0], i.velocity[1]
            ));
            e.push(format!("outlet(removed beyond |x| = {})", ob.x_out));
        }
        if let Some(fs) = &self.case.free_surface {
            e.push(format!("free-surface(C < {}, band 2h − dx/2 = {})", fs.c_threshold, fs.band));
        }
        if let Some((p, c)) = &self.case.iips {
            e.push(format!(
                "iips(correction={}, threshold={}, stop={}, max_outer={}, solver={:?}, rtol={}, polish={})",
                match c {
                    Correction::None => "none",
                    Correction::Acs => "acs",
                    Correction::Mls => "mls",
                },
                p.threshold,
                p.stop,
                p.max_outer,
                p.solver,
                p.rtol,
                p.polish
            ));
        }
        e
    }

    /// Evaluates L(U) and, when IIPS is on and h·L∞(∇C) over its active particles exceeds the
    /// threshold (§8.5), runs IIPS and its field update, then evaluates again. Returns the
    /// activation, if any.
    pub fn evaluate_and_regularise(&mut self) -> Option<Activation> {
        self.evaluate();
        if self.skip_regularise_at.take() == Some(self.step) {
            return None;
        }
        let act = self.regularise()?;
        self.last_activation_step = Some(self.step);
        self.evaluate();
        Some(act)
    }

    /// The phase times of the solver and of its right-hand side together.
    pub fn phase_timers(&self) -> PhaseTimers {
        let mut timers = self.timers.clone();
        timers.merge(&self.rhs.timers);
        timers
    }

    /// The `run_totals` attribute of a snapshot written `segment_s` seconds into this run.
    fn run_totals(&self, segment_s: f64) -> String {
        let timers = self.phase_timers();
        let totals = RunTotals {
            wall_time_s: self.prior_wall_s + segment_s,
            phases: Phase::ALL.iter().map(|p| (p.name().to_string(), timers.seconds(*p))).collect(),
            iips: self.shifting.as_ref().map(|sp| sp.totals),
            last_activation_step: self.last_activation_step,
        };
        serde_json::to_string(&totals).expect("run totals serialise")
    }

    /// IIPS + field update, repeated (up to `shifting.max_rounds`) while the ∇C of the updated
    /// state — with the volumes the ACS/MLS volume line has just changed — is still above the
    /// threshold.
    fn regularise(&mut self) -> Option<Activation> {
        let n = self.fluid.state.len();
        let n_free = self.rhs.n_free(n);
        let flags = &self.rhs.aux.surface;
        let sp = self.shifting.as_mut()?;
        // walls, the inlet buffer and the free-surface band are neighbours, never unknowns
        sp.active.clear();
        sp.active.extend((0..n).map(|i| i < n_free && free_surface::interior(flags, i)));
        let sp = self.shifting.as_ref()?;
        let threshold = sp.iips.params.threshold;
        if sp.iips.h_linf(&self.rhs.aux.grad_c, &sp.active) <= threshold {
            return None;
        }
        let rounds = sp.max_rounds;
        let mut act: Option<Activation> = None;
        for _ in 0..rounds {
            let a = self.regularise_once();
            act = Some(match act {
                None => a,
                Some(mut p) => {
                    let (r, q) = (&mut p.report, &a.report);
                    r.after = q.after;
                    r.converged = q.converged;
                    r.outer += q.outer;
                    r.inner += q.inner;
                    r.max_shift = r.max_shift.max(q.max_shift);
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
                    p
                }
            });
            // ∇C of the updated state (new positions and, after ACS/MLS, new volumes).
            // prepare() times itself as neighbours and gradients; inside IIPS that time is IIPS's,
            // so it is moved out of those phases rather than counted twice.
            let (t, before) = (Instant::now(), self.rhs.timers.clone());
            self.rhs.prepare(&self.fluid.state);
            self.rhs.timers.take_since(&before, &[Phase::Neighbours, Phase::Gradients]);
            self.timers.add_seconds(Phase::Iips, t.elapsed().as_secs_f64());
            let sp = self.shifting.as_ref().unwrap();
            let level = sp.iips.h_linf(&self.rhs.aux.grad_c, &sp.active);
            act.as_mut().unwrap().after_update = level;
            if level <= threshold {
                break;
            }
        }
        let act = act.unwrap();
        let tot = &mut self.shifting.as_mut().unwrap().totals;
        let report = act.report;
        tot.activations += 1;
        tot.unconverged += (!report.converged) as u64;
        tot.above_threshold_after_update += (act.after_update > threshold) as u64;
        tot.rounds += act.rounds as u64;
        tot.outer += report.outer as u64;
        tot.inner += report.inner as u64;
        tot.max_shift_over_dx = tot.max_shift_over_dx.max(report.max_shift / self.case.dx);
        tot.worst_after = tot.worst_after.max(act.after_update);
        tot.acs_substeps += act.acs_substeps as u64;
        tot.mls_first_order += act.mls.first_order as u64;
        tot.mls_shepard += act.mls.shepard as u64;
        tot.correction_mass_change += act.mass_change;
        if let Some(ob) = &mut self.open {
            ob.flow.correction_mass_change += act.mass_change;
        }
        Some(act)
    }

    /// One IIPS solve and its field update (§9). Uses `rhs.aux` of the current state (MLS).
    fn regularise_once(&mut self) -> Activation {
        let sp = self.shifting.as_mut().unwrap();
        let t0 = Instant::now();
        let dom = self.rhs.domain;
        let st = &mut self.fluid.state;
        let (mut shift, report) = sp.iips.solve(&st.x, &st.vol, &sp.active, &dom, sp.remove_mean);
        let mut clipped = 0;
        if let Some(w) = &self.rhs.walls {
            // the rhs neighbour list is that of the current positions (evaluated before)
            clipped = w.clip_shift(&st.x, &mut shift, self.rhs.neighbors(), &dom, self.case.dx);
        }
        let nf = self.rhs.n_fluid(st.len());
        let t_iips = t0.elapsed().as_secs_f64();
        self.timers.add_seconds(Phase::IipsAssemble, report.t_assemble);
        self.timers.add_seconds(Phase::IipsSolve, report.t_solve);
        self.timers.add_seconds(Phase::Iips, (t_iips - report.t_assemble - report.t_solve).max(0.0));
        let tu = Instant::now();
        let kernel = self.rhs.kernel;
        let mut act = Activation {
            step: self.step,
            t: self.t,
            report,
            acs_substeps: 0,
            mls: MlsReport::default(),
            t_update: 0.0,
            rounds: 1,
            after_update: f64::NAN,
            clipped,
            mass_change: 0.0,
        };
        let n_free = self.rhs.n_free(st.len());
        match sp.correction {
            Correction::None => {
                for (x, s) in st.x.iter_mut().zip(&shift) {
                    *x = dom.wrap(*x + s);
                }
            }
            Correction::Acs => {
                let n = acs::substeps(&shift, self.case.cfl, self.case.dx);
                let before: f64 = st.mass[..nf].iter().sum();
                sp.acs.apply(st, nf, &shift, n, AcsLines::All, &dom, &kernel);
                // pairs among fluid and buffer rows conserve mass; the wall terms (§9.1) do not
                act.mass_change = st.mass[..nf].iter().sum::<f64>() - before;
                act.acs_substeps = n;
                if let Some(ob) = &mut self.open {
                    // the pairwise ACS exchanges with the buffer are inflow (or its reverse)
                    ob.restore(st, nf, true);
                }
            }
            Correction::Mls => {
                let aux = &self.rhs.aux;
                let x_new: Vec<_> = st.x.iter().zip(&shift).map(|(x, s)| dom.wrap(x + s)).collect();
                let cloud = mls::Cloud { x: &st.x, vol: &st.vol, rho: &aux.rho, vel: &aux.vel };
                let (rho, vel, rep) =
                    mls::remap(&cloud, &x_new, &sp.active, report.max_shift, sp.mls_form, &dom, &kernel);
                let n = acs::substeps(&shift, self.case.cfl, self.case.dx);
                sp.acs.apply(st, nf, &shift, n, AcsLines::VolumeOnly, &dom, &kernel);
                let before: f64 = st.mass[..n_free].iter().sum();
                for i in 0..nf {
                    st.mass[i] = rho[i] * st.vol[i];
                    st.mom[i] = vel[i] * st.mass[i];
                }
                act.mass_change = st.mass[..n_free].iter().sum::<f64>() - before;
                if let Some(ob) = &mut self.open {
                    // the buffer's volume line changed its mass, an exchange with nobody
                    ob.restore(st, nf, false);
                }
                act.acs_substeps = n;
                act.mls = rep;
            }
        }
        act.t_update = tu.elapsed().as_secs_f64();
        self.timers.add_seconds(if sp.correction == Correction::Mls { Phase::Mls } else { Phase::Acs }, act.t_update);
        act
    }

    /// Force of the fluid on each body of the evaluated state, with (C_D, C_L) (see
    /// [`ForceRow`]).
    pub fn body_forces(&self) -> Vec<BodyForce> {
        let Some(w) = &self.rhs.walls else { return Vec::new() };
        let f = self.rhs.wall_forces(&self.fluid.state);
        let rho0 = self.case.file.fluid.rho0;
        (1..w.sets.len())
            .map(|k| {
                let (s, f) = (&w.sets[k], f[k]);
                let tot = f.total();
                let q = 0.5 * rho0 * s.u_ref * s.u_ref * s.l_ref;
                let e = s.motion.drag_direction();
                let e_perp = Vec2::new(-e[1], e[0]);
                BodyForce { name: s.name.clone(), force: f, cd: -tot.dot(&e) / q, cl: tot.dot(&e_perp) / q }
            })
            .collect()
    }

    /// forces.csv rows of the evaluated state, one per body.
    pub fn force_rows(&self) -> Vec<ForceRow> {
        self.body_forces()
            .into_iter()
            .map(|b| {
                let (f, tot) = (b.force, b.force.total());
                ForceRow {
                    step: self.step,
                    t: self.t,
                    body: b.name,
                    fx: tot[0],
                    fy: tot[1],
                    fx_pressure: f.pressure[0],
                    fy_pressure: f.pressure[1],
                    fx_viscous: f.viscous[0],
                    fy_viscous: f.viscous[1],
                    cd: b.cd,
                    cl: b.cl,
                }
            })
            .collect()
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
        let nu = self.case.file.fluid.nu;
        time::stable_dt(self.case.cfl, self.case.h, nu, &self.rhs.aux, &self.k0, &self.fluid.state, self.n_free())
    }

    /// One step of size dt from the evaluated state; positions wrapped afterwards.
    pub fn advance(&mut self, dt: f64) {
        let t0 = Instant::now();
        let before = self.rhs.timers.clone();
        time::step(self.case.integrator, &mut self.rhs, &mut self.fluid.state, &self.k0, self.t, dt, &mut self.ws);
        let dom = self.rhs.domain;
        for x in &mut self.fluid.state.x {
            *x = dom.wrap(*x);
        }
        if let Some(w) = &self.rhs.walls {
            // exactly where the motion laws put them (the stages integrated them to O(dt⁴))
            w.place(self.t + dt, &mut self.fluid.state.x);
        }
        if let Some(ob) = &mut self.open {
            let nf = self.rhs.n_fluid(self.fluid.state.len());
            ob.restore(&mut self.fluid.state, nf, true);
            if let Some(r) = ob.update(&mut self.fluid, nf) {
                let n_free = ob.n_free;
                self.set_layout(n_free, r.n_fluid);
                // the neighbour lists are indexed by row: carry the rhs list through a removal
                // (nearly every step once particles leave), rebuild after a creation
                match &r.old_of_new {
                    Some(map) => self.rhs.verlet.relabel(map),
                    None => self.rhs.verlet.invalidate(),
                }
                if let Some(sp) = &mut self.shifting {
                    sp.iips.invalidate_neighbours();
                    sp.acs.invalidate_neighbours();
                }
            }
        }
        let inner = self.rhs.timers.since(&before, &[Phase::Neighbours, Phase::Gradients, Phase::Fluxes]);
        let total = t0.elapsed().as_secs_f64();
        self.timers.stop(Phase::Integration, t0);
        // Only the part outside the right-hand side counts as integration.
        self.timers.add_seconds(Phase::Integration, -inner.min(total));
        self.t += dt;
        self.step += 1;
    }

    /// Evaluate, pick Δt, advance: one complete step (for tests and benches).
    pub fn step_once(&mut self) -> f64 {
        self.evaluate_and_regularise();
        let dt = self.stable_dt();
        self.advance(dt);
        dt
    }

    /// Reductions of the evaluated state, summed in particle order (deterministic).
    pub fn reduce(&self) -> Reduced {
        let s = &self.fluid.state;
        let aux = &self.rhs.aux;
        let rho0 = self.case.file.fluid.rho0;
        let mut r = Reduced::default();
        let mut gmax: f64 = 0.0;
        let flags = &aux.surface;
        for i in 0..self.n_free() {
            let v = aux.vel[i];
            r.kinetic_energy += 0.5 * s.mass[i] * v.norm_squared();
            r.max_speed = r.max_speed.max(v.norm());
            r.mass += s.mass[i];
            r.momentum[0] += s.mom[i][0];
            r.momentum[1] += s.mom[i][1];
            // the free-surface band has truncated support: left out, as from the IIPS trigger
            if free_surface::interior(flags, i) {
                gmax = gmax.max(aux.grad_c[i].norm());
            }
            r.max_density_deviation = r.max_density_deviation.max((aux.rho[i] / rho0 - 1.0).abs());
        }
        r.h_linf_grad_c = self.case.h * gmax;
        r.errors = self.case.exact().map(|tg| tg.errors(&s.x, &s.vol, &aux.vel, self.t));
        r
    }

    /// The per-step guard (cheap reductions): positions, velocities and densities finite, the
    /// density within its band. Returns the first offending particle, as (index, quantity,
    /// value, reason).
    pub fn check(&self) -> Option<(usize, &'static str, f64, String)> {
        let s = &self.fluid.state;
        let aux = &self.rhs.aux;
        let rho0 = self.case.file.fluid.rho0;
        let band = self.case.density_band;
        if let Some((i, what)) = self.rhs.walls.as_ref().and_then(|w| w.violation(&s.x, self.t)) {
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

    /// Snapshot fields that differ from the state's: the wall velocity (not the ghost one) of
    /// wall rows, the kind of every row, the free-surface flags.
    fn row_fields(&self) -> RowFields {
        let n = self.fluid.state.len();
        let mut vel = self.rhs.aux.vel.clone();
        let mut kind = vec![0u8; n];
        if let Some(w) = &self.rhs.walls {
            for k in 0..w.len() {
                vel[w.n_fluid + k] = self.rhs.aux.v0[w.n_fluid + k];
                kind[w.n_fluid + k] = (1 + w.set_of[k]).min(snapshot::KIND_INLET as u16 - 1) as u8;
            }
        }
        kind[self.n_free()..self.n_fluid()].fill(snapshot::KIND_INLET);
        let mut surface = self.rhs.aux.surface.clone();
        surface.resize(n, 0);
        RowFields { vel, kind, surface }
    }

    fn snapshot_data<'a>(
        &'a self,
        output_index: u64,
        fields: &'a RowFields,
        run_totals: Option<&'a str>,
    ) -> snapshot::SnapshotData<'a> {
        let s = &self.fluid.state;
        let aux = &self.rhs.aux;
        snapshot::SnapshotData {
            position: &s.x,
            velocity: &fields.vel,
            kind: &fields.kind,
            surface: &fields.surface,
            open_flow: self.open.as_ref().map(|ob| ob.to_snapshot()),
            run_totals,
            velocity_scale: self.case.velocity_scale(),
            pressure_scale: self.case.file.fluid.rho0 * self.case.velocity_scale().powi(2),
            density: &aux.rho,
            pressure: &aux.p,
            volume: &s.vol,
            mass: &s.mass,
            momentum: &s.mom,
            grad_c: &aux.grad_c,
            id: &self.fluid.id,
            time: self.t,
            step: self.step,
            output_index,
            dx: self.case.dx,
            h: self.case.h,
            case: &self.case.name,
        }
    }
}

/// Per-row snapshot fields (see [`Simulation::row_fields`]).
struct RowFields {
    vel: Vec<Vec2>,
    kind: Vec<u8>,
    surface: Vec<u8>,
}

/// Options of `asphodel run` that are not case keys.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub quiet: bool,
    /// Continue from this snapshot (its integrated state, time, step and output index).
    pub restart: Option<PathBuf>,
    /// Set by SIGINT/SIGTERM: finish the step, write a snapshot and a summary, stop.
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl Simulation {
    /// Loads the state of a snapshot written by this case (same particle count, Δ and h).
    /// Returns the snapshot's output index.
    pub fn restart_from(&mut self, path: &Path) -> Result<usize> {
        let r = snapshot::read(path)?;
        let c = &self.case;
        let bad = |what: String| Error::Input(format!("--restart {}: {what}", path.display()));
        // With inflow and outflow the row count changes: the snapshot's kinds give the layout
        // (fluid, inlet buffer, walls), and its `open_flow` the counters.
        let open_layout = match &self.open {
            Some(_) => {
                let n_walls = self.particles() - self.n_fluid();
                let n_free = r.kind.iter().take_while(|&&k| k == 0).count();
                let n_buf = r.kind[n_free..].iter().take_while(|&&k| k == snapshot::KIND_INLET).count();
                let tail_ok = r.kind.len() == n_free + n_buf + n_walls
                    && r.kind[n_free + n_buf..].iter().all(|&k| k != 0 && k != snapshot::KIND_INLET);
                if !tail_ok {
                    return Err(bad(format!(
                        "its rows are not fluid, inlet buffer, then the case's {n_walls} wall particles"
                    )));
                }
                let Some(flow) = &r.open_flow else {
                    return Err(bad("has no open_flow attribute (written by a case without inflow)".into()));
                };
                Some((n_free, n_free + n_buf, flow.clone()))
            }
            None => None,
        };
        if open_layout.is_none() && r.position.len() != self.particles() {
            return Err(bad(format!("has {} particles, the case has {}", r.position.len(), self.particles())));
        }
        if (r.dx / c.dx - 1.0).abs() > 1e-12 || (r.h / c.h - 1.0).abs() > 1e-12 {
            return Err(bad(format!(
                "was written with dx = {}, h = {}; the case has dx = {}, h = {}",
                r.dx, r.h, c.dx, c.h
            )));
        }
        if r.time > c.t_end {
            return Err(bad(format!("is at t = {} s, past time.t_end = {}", r.time, c.t_end)));
        }
        let st = &mut self.fluid.state;
        st.x = r.position;
        st.vol = r.volume;
        st.mass = r.mass;
        st.mom = r.momentum;
        self.fluid.id = r.id;
        self.t = r.time;
        self.step = r.step;
        if let Some(text) = &r.run_totals {
            let totals: RunTotals = serde_json::from_str(text)
                .map_err(|e| bad(format!("its run_totals attribute is not readable: {e}")))?;
            self.prior_wall_s = totals.wall_time_s;
            for p in Phase::ALL {
                self.timers.add_seconds(p, totals.phases.get(p.name()).copied().unwrap_or(0.0));
            }
            if let (Some(sp), Some(t)) = (&mut self.shifting, totals.iips) {
                sp.totals = t;
            }
            self.last_activation_step = totals.last_activation_step;
            self.skip_regularise_at = totals.last_activation_step.filter(|&s| s == r.step);
        }
        if let (Some((n_free, nf, flow)), Some(ob)) = (open_layout, &mut self.open) {
            if !ob.from_snapshot(&flow) {
                return Err(bad(format!("open_flow has {} entries, 8 expected", flow.len())));
            }
            self.set_layout(n_free, nf);
        }
        Ok(r.output_index as usize)
    }
}

/// The rows of a log whose integer column `col` is below `step` (the rows a restarted run will
/// write again are dropped); `None` when there is no log.
fn truncate_log(path: &Path, col: &str, step: u64) -> Result<Option<Vec<csv::StringRecord>>> {
    if !path.is_file() {
        return Ok(None);
    }
    let (header, rows) = output::read_records(path)?;
    let c = output::column_of(path, &header, col)?;
    let keep = |r: &csv::StringRecord| r.get(c).and_then(|v| v.parse::<f64>().ok()).is_some_and(|s| (s as u64) < step);
    Ok(Some(rows.into_iter().filter(keep).collect()))
}

/// What a finished run reports (also written as summary.json).
pub struct RunReport {
    pub out_dir: PathBuf,
    pub summary: serde_json::Value,
}

/// Printed at start-up and by `asphodel check`.
pub fn describe(sim: &mut Simulation) -> String {
    sim.evaluate();
    let dt = sim.stable_dt();
    let c = &sim.case;
    let mut s = String::new();
    s.push_str(&format!("┌ asphodel {} — case `{}` ({})\n", env!("CARGO_PKG_VERSION"), c.name, c.source.display()));
    let (n, nf, n_free) = (sim.particles(), sim.n_fluid(), sim.n_free());
    match (n - nf, nf - n_free) {
        (0, 0) => s.push_str(&format!("│ particles   {n}\n")),
        (w, 0) => s.push_str(&format!("│ particles   {n} ({nf} fluid, {w} wall)\n")),
        (w, b) => s.push_str(&format!("│ particles   {n} ({n_free} fluid, {b} inlet buffer, {w} wall)\n")),
    }
    s.push_str(&format!("│ dx = {}  h = {} (h/dx = {})  c0 = {}\n", c.dx, c.h, c.h / c.dx, c.file.fluid.c0));
    s.push_str(&format!(
        "│ t_end = {}  {} cfl {}  dt ≈ {:.4e}  steps ≈ {}\n",
        c.t_end,
        c.integrator.name(),
        c.cfl,
        dt,
        (c.t_end / dt).ceil()
    ));
    s.push_str(&format!("│ output {} every {} s\n", c.output_dir.display(), c.output_dt));
    let e = crate::case::estimate::estimate(c);
    let peak = if e.peak_particles > e.particles { format!(" (up to {:.0})", e.peak_particles) } else { String::new() };
    s.push_str(&format!(
        "│ estimate: {:.0} particles{peak}, ≈ {:.0} steps, {:.0} snapshots, ≈ {:.0} MB memory, ≈ {:.1} MB disk\n",
        e.particles, e.steps, e.snapshots, e.memory_mb, e.disk_mb
    ));
    s.push_str("│ effects:\n");
    for e in sim.effects() {
        s.push_str(&format!("│   {e}\n"));
    }
    s.push('└');
    s
}

/// Creates an output folder; failing to (unwritable parent, a file in the way) is an input error:
/// nothing has been written yet.
fn create_dir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| Error::Input(format!("output.dir: cannot create {}: {e}", p.display())))
}

/// Runs a validated case to t_end with full output under `case.output_dir`.
pub fn run(case: Case, opts: &RunOptions) -> Result<RunReport> {
    let wall = Instant::now();
    let out_dir = case.output_dir.clone();
    if out_dir.exists() && !out_dir.is_dir() {
        return Err(Error::Input(format!("output.dir = {}: exists and is not a folder", out_dir.display())));
    }
    let mut sim = Simulation::new(case);
    let particles_initial = sim.particles();
    let snap_dir = out_dir.join("snapshots");
    let t_end = sim.case.t_end;
    let out_dt = sim.case.output_dt;
    // Output times k·output.dt, and t_end itself.
    let out_time = |k: usize| ((k as f64) * out_dt).min(t_end);
    let eps = 1e-12 * t_end;
    // Restart: state, clock and output index from the snapshot; the logs keep their earlier rows.
    let mut next_out = 0usize;
    let mut xmf: Vec<XdmfEntry> = Vec::new();
    let mut kept_diag = None;
    let mut kept_iips = None;
    let mut kept_forces = None;
    let mut kept_stag = None;
    if let Some(p) = &opts.restart {
        let index = sim.restart_from(p)?;
        // A snapshot written on SIGINT takes the index of the output time it had not reached yet;
        // the restarted run writes that output at its time (replacing the file), so snapshot k
        // stays the state at k·output.dt however often the run was interrupted.
        next_out = if sim.t >= out_time(index) - eps { index + 1 } else { index };
        for k in 0..next_out {
            let name = format!("snap_{k:06}.h5");
            if let Ok(r) = snapshot::read(&snap_dir.join(&name)) {
                xmf.push(XdmfEntry { file: format!("snapshots/{name}"), time: r.time, n: r.position.len() });
            }
        }
        kept_diag = truncate_log(&out_dir.join("diagnostics.csv"), "step", sim.step)?;
        // an activation at the snapshot's step came before the snapshot: keep its row
        kept_iips = truncate_log(&out_dir.join("iips.csv"), "step", sim.step + 1)?;
        kept_forces = truncate_log(&out_dir.join("forces.csv"), "step", sim.step)?;
        kept_stag = truncate_log(&out_dir.join("stagnation.csv"), "step", sim.step)?;
    }
    let first_step = sim.step;
    let header = describe(&mut sim);
    if !opts.quiet {
        log::info!("{header}");
        if let Some(p) = &opts.restart {
            log::info!("restarted from {} at t = {} s, step {}", p.display(), sim.t, sim.step);
        }
    }
    let resolved = crate::case::resolved::resolved_toml(&sim.case)?;
    create_dir(&snap_dir)?;
    output::write_atomic(&out_dir.join("case.resolved.toml"), resolved.as_bytes())?;
    let mut diag = CsvLog::create::<DiagnosticsRow>(&out_dir.join("diagnostics.csv"), kept_diag.as_deref())?;
    let mut iips_log = match sim.shifting {
        Some(_) => Some(CsvLog::create::<IipsRow>(&out_dir.join("iips.csv"), kept_iips.as_deref())?),
        None => None,
    };

    let has_bodies = sim.rhs.walls.as_ref().is_some_and(|w| w.sets.len() > 1);
    let mut forces_log = match has_bodies {
        true => Some(CsvLog::create::<ForceRow>(&out_dir.join("forces.csv"), kept_forces.as_deref())?),
        false => None,
    };

    let mut stag_log = match sim.plate {
        Some(_) => {
            Some(CsvLog::create::<crate::plate::StagnationRow>(&out_dir.join("stagnation.csv"), kept_stag.as_deref())?)
        }
        None => None,
    };
    if opts.restart.is_some() && sim.plate.is_some() {
        // the time average restarts with the run (its partial sums are not in the snapshot)
        log::info!("note: plate_pressure.csv averages only the part of the window after the restart");
    }

    let progress = progress_bar(opts.quiet, t_end);
    crate::logging::set_progress(progress.clone());
    let mut last_dt = 0.0;
    let mut failure: Option<Error> = None;
    let mut min_dt: Option<f64> = None;

    loop {
        if let Some(act) = sim.evaluate_and_regularise() {
            let r = &act.report;
            if !r.converged {
                log::warn!(
                    "IIPS at step {} (t = {:.6} s) stopped after {} outer iterations at h·L∞(∇C) = {:.3e}, above the stop level {:.3e}",
                    act.step, act.t, r.outer, r.after, sim.shifting.as_ref().map(|s| s.iips.params.stop).unwrap_or(0.0)
                );
            }
            if let Some(log) = &mut iips_log {
                log.row(&act.csv_row(sim.case.dx))?;
            }
        }
        let td = Instant::now();
        if let Some(pp) = &mut sim.plate {
            let (st, aux) = (&sim.fluid.state, &sim.rhs.aux);
            let n_free = sim.rhs.n_free(st.len());
            let v = pp.sample(&st.x, &aux.p, &st.vol, n_free, &sim.rhs.kernel);
            if let Some(log) = &mut stag_log {
                let t = sim.t;
                let row = crate::plate::StagnationRow {
                    step: sim.step,
                    t,
                    t_u_over_l: pp.t_over_tl(t),
                    p_over_rho_u2: v[pp.stagnation_index()],
                };
                log.row(&row)?;
            }
            pp.accumulate(sim.t, last_dt, &v);
        }
        if let Some(log) = &mut forces_log {
            for row in sim.force_rows() {
                log.row(&row)?;
            }
        }
        let red = sim.reduce();
        if let Some((i, q, v, why)) = sim.check() {
            let path = out_dir.join("failed_state.h5");
            let fields = sim.row_fields();
            let totals = sim.run_totals(wall.elapsed().as_secs_f64());
            let written = snapshot::write(&path, &sim.snapshot_data(next_out as u64, &fields, Some(&totals))).is_ok();
            failure = Some(Error::Numerical {
                step: sim.step,
                time: sim.t,
                id: sim.fluid.id[i],
                quantity: q.into(),
                value: v,
                why,
                snapshot: if written { format!("; failing state in {}", path.display()) } else { String::new() },
            });
            diag_row(&mut diag, &sim, last_dt, &red)?;
            break;
        }
        let done = sim.t >= t_end - eps;
        let interrupted = opts.interrupt.as_ref().is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed));
        if sim.step % sim.case.diagnostics_every == 0 || done || interrupted {
            diag_row(&mut diag, &sim, last_dt, &red)?;
        }
        sim.timers.stop(Phase::Diagnostics, td);
        if sim.t >= out_time(next_out) - eps || interrupted {
            let to = Instant::now();
            let name = format!("snap_{next_out:06}.h5");
            let fields = sim.row_fields();
            let totals = sim.run_totals(wall.elapsed().as_secs_f64());
            snapshot::write(&snap_dir.join(&name), &sim.snapshot_data(next_out as u64, &fields, Some(&totals)))?;
            xmf.push(XdmfEntry { file: format!("snapshots/{name}"), time: sim.t, n: sim.particles() });
            output::write_atomic(&out_dir.join("snapshots.xmf"), output::xdmf(&xmf).as_bytes())?;
            diag.flush()?;
            next_out += 1;
            sim.timers.stop(Phase::Output, to);
            if interrupted {
                failure = Some(Error::Interrupted {
                    step: sim.step,
                    time: sim.t,
                    snapshot: snap_dir.join(&name).display().to_string(),
                });
                break;
            }
        }
        if done {
            break;
        }
        let (stable, limiting) = sim.stable_dt_limit();
        let min_dt = *min_dt.get_or_insert_with(|| sim.case.min_dt.unwrap_or(1e-3 * stable));
        if stable.is_nan() || stable < min_dt {
            failure = Some(Error::Numerical {
                step: sim.step,
                time: sim.t,
                id: sim.fluid.id[limiting],
                quantity: "dt".into(),
                value: stable,
                why: format!("stable time step below guard.min_dt = {min_dt:e} s"),
                snapshot: String::new(),
            });
            break;
        }
        let dt = stable.min(out_time(next_out) - sim.t).min(t_end - sim.t);
        sim.advance(dt);
        last_dt = dt;
        if let Some(pb) = &progress {
            pb.set_position(((sim.t / t_end) * 1000.0) as u64);
            let sps = (sim.step - first_step) as f64 / wall.elapsed().as_secs_f64();
            pb.set_message(format!("t = {:.4} s, step {}, {sps:.1} steps/s", sim.t, sim.step));
        }
    }
    if let Some(pb) = progress {
        pb.finish_and_clear();
        crate::logging::set_progress(None);
    }
    diag.flush()?;
    if let Some(log) = &mut iips_log {
        log.flush()?;
    }
    if let Some(log) = &mut forces_log {
        log.flush()?;
    }
    if let Some(log) = &mut stag_log {
        log.flush()?;
    }
    if let Some(rows) = sim.plate.as_ref().and_then(|p| p.rows()) {
        output::write_atomic(&out_dir.join("plate_pressure.csv"), output::csv_text(&rows)?.as_bytes())?;
    }

    let red = sim.reduce();
    let timers = sim.phase_timers();
    let wall_s = sim.prior_wall_s + wall.elapsed().as_secs_f64();
    let phases: serde_json::Map<String, serde_json::Value> =
        Phase::ALL.iter().map(|p| (p.name().to_string(), json!(timers.seconds(*p)))).collect();
    let status = match &failure {
        None => "completed",
        Some(Error::Interrupted { .. }) => "interrupted",
        Some(_) => "failed",
    };
    let mut summary = json!({
        "status": status,
        "case": sim.case.name,
        "case_file": sim.case.source.display().to_string(),
        "overrides": sim.case.overrides,
        "schema_version": crate::SCHEMA_VERSION,
        "version": env!("CARGO_PKG_VERSION"),
        "git_commit": crate::GIT_COMMIT,
        "particles": sim.particles(),
        "particles_initial": particles_initial,
        "fluid_particles": sim.n_free(),
        "inlet_particles": sim.n_fluid() - sim.n_free(),
        "wall_particles": sim.particles() - sim.n_fluid(),
        "steps": sim.step,
        "t": sim.t,
        "t_end": t_end,
        "dx": sim.case.dx,
        "h": sim.case.h,
        "c0": sim.case.file.fluid.c0,
        "threads": rayon::current_num_threads(),
        "wall_time_s": wall_s,
        "particle_steps_per_s": (sim.particles() as f64) * (sim.step as f64) / wall_s,
        "phases": phases,
        "effects": sim.effects(),
        "conservation": {
            "mass": red.mass,
            "momentum": red.momentum,
            "kinetic_energy": red.kinetic_energy,
        },
        "h_linf_grad_c": red.h_linf_grad_c,
        "max_density_deviation": red.max_density_deviation,
        "max_speed": red.max_speed,
        "snapshots": xmf.len(),
        "restart": opts.restart.as_ref().map(|p| p.display().to_string()),
        "wall_time_before_restart_s": sim.prior_wall_s,
    });
    if let Some(e) = red.errors {
        summary["errors"] = serde_json::to_value(e).unwrap();
    }
    let bodies: Vec<serde_json::Value> = sim
        .body_forces()
        .iter()
        .map(|b| json!({"name": b.name, "cd": b.cd, "cl": b.cl, "fx": b.force.total()[0], "fy": b.force.total()[1]}))
        .collect();
    if !bodies.is_empty() {
        summary["bodies"] = json!(bodies);
    }
    if let Some(sp) = &sim.shifting {
        let t = &sp.totals;
        let mut v = serde_json::to_value(t).unwrap();
        let a = t.activations.max(1) as f64;
        v["mean_outer"] = json!(t.outer as f64 / a);
        v["mean_inner"] = json!(t.inner as f64 / a);
        v["t_assemble"] = json!(timers.seconds(Phase::IipsAssemble));
        v["t_solve"] = json!(timers.seconds(Phase::IipsSolve));
        v["t_update"] = json!(timers.seconds(Phase::Acs) + timers.seconds(Phase::Mls));
        let iips_time: f64 = [Phase::Iips, Phase::IipsAssemble, Phase::IipsSolve, Phase::Acs, Phase::Mls]
            .iter()
            .map(|&p| timers.seconds(p))
            .sum();
        v["share_of_wall_time"] = json!(iips_time / wall_s);
        summary["iips"] = v;
    }
    if let Some(ob) = &sim.open {
        let mut v = serde_json::to_value(ob.flow).unwrap();
        v["mass"] = json!(red.mass);
        v["balance_error"] = json!(ob.flow.balance_error(red.mass));
        summary["open_boundaries"] = v;
    }
    if let Some(pp) = &sim.plate {
        if let Some(mean) = pp.mean() {
            summary["plate"] = json!({
                "stagnation_p_over_rho_u2": mean[pp.stagnation_index()],
                "x_over_h": pp.x_over_h,
                "p_over_rho_u2": mean,
            });
        }
    }
    if let Some(f) = &failure {
        summary["failure"] = json!(f.to_string());
    }
    output::write_atomic(&out_dir.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap().as_bytes())?;
    match failure {
        Some(f) => Err(f),
        None => Ok(RunReport { out_dir, summary }),
    }
}

fn diag_row(diag: &mut CsvLog, sim: &Simulation, dt: f64, r: &Reduced) -> Result<()> {
    let e = r.errors.unwrap_or(crate::case::taylor_green::ErrorNorms {
        l2_vx: f64::NAN,
        l2_vx_rel: f64::NAN,
        linf_vx: f64::NAN,
    });
    diag.row(&DiagnosticsRow {
        t: sim.t,
        dt,
        step: sim.step,
        kinetic_energy: r.kinetic_energy,
        total_mass: r.mass,
        momentum_x: r.momentum[0],
        momentum_y: r.momentum[1],
        h_linf_grad_c: r.h_linf_grad_c,
        max_density_deviation: r.max_density_deviation,
        l2_vx: e.l2_vx,
        l2_vx_rel: e.l2_vx_rel,
        linf_vx: e.linf_vx,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn log_headers() {
        crate::output::tests::header_matches::<ForceRow>();
        crate::output::tests::header_matches::<IipsRow>();
        crate::output::tests::header_matches::<crate::plate::StagnationRow>();
        crate::output::tests::header_matches::<crate::plate::PlateRow>();
    }
}

fn progress_bar(quiet: bool, _t_end: f64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = indicatif::ProgressBar::new(1000);
    pb.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} (eta {eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Some(pb)
}
