//! The time loop: build the simulation, then evaluate → (IIPS pass) → observe → guard →
//! snapshot → time step → Runge–Kutta step. What observes a step is in
//! [`crate::output::observers`], the IIPS pass in [`crate::shifting::pass`], restart in
//! [`crate::output::restart`], the summary in [`crate::output::summary`], the snapshot's fields
//! in `output/state.rs`, the start-up box and the effects list in [`crate::output::describe`].

use crate::case::Case;
use crate::error::{Error, Result};
use crate::free_surface;
use crate::kernel::WendlandC2;
use crate::open_boundary::OpenBoundaries;
use crate::output::observers::{self, ForceRow, Snapshots, StepInfo};
use crate::output::{self, summary};
use crate::particles::RowLayout;
use crate::particles::{Fluid, Rates};
use crate::semidiscretization::{InflowState, SemiDiscretization};
use crate::shifting::pass::ShiftingPass;
use crate::time::{self, RkWorkspace};
use crate::timing::{Phase, PhaseTimers};
use crate::Vec2;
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
        let crate::case::Particles { fluid, layout, walls, open } = case.particles(&eos);
        let kernel = WendlandC2::new(case.h);
        let mut rhs = SemiDiscretization::new(kernel, eos, case.domain(), case.scheme, case.dx);
        rhs.layout = layout;
        rhs.walls = walls;
        rhs.free_surface = case.free_surface;
        rhs.inflow = open.as_ref().map(|ob| InflowState { velocity: ob.inlet.velocity, rho: ob.inlet.rho });
        let periodic = rhs.domain.periodic == [true, true];
        let shifting = case.iips.map(|iips| ShiftingPass::new(&case, iips, kernel, &layout, periodic));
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
            prior_wall_s: 0.0,
            last_activation_step: None,
            skip_regularise_at: None,
            ws: RkWorkspace::default(),
        }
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
        let Some(w) = &self.rhs.walls else { return Vec::new() };
        let f = self.rhs.wall_forces(&self.fluid.state);
        let rho0 = self.case.material.rho0;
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
        let nu = self.case.material.nu;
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
            w.place(self.t + dt, &mut self.fluid.state.x[self.rhs.layout.walls()]);
        }
        if let Some(ob) = &mut self.open {
            ob.restore(&mut self.fluid.state, &self.rhs.layout, true);
            if let Some(r) = ob.update(&mut self.fluid, &self.rhs.layout) {
                self.rhs.layout = r.layout;
                // the neighbour candidates are indexed by row: carried through a removal (nearly
                // every step once particles leave), rebuilt after a creation; every stage's
                // list is filtered from them, so this is the one place a re-layout touches
                match &r.old_of_new {
                    Some(map) => self.rhs.search.relabel(map),
                    None => self.rhs.search.invalidate(),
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
        let rho0 = self.case.material.rho0;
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

/// Options of `asphodel run` that are not case keys.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub quiet: bool,
    /// Continue from this snapshot (its integrated state, time, step and output index).
    pub restart: Option<PathBuf>,
    /// Set by SIGINT/SIGTERM: finish the step, write a snapshot and a summary, stop.
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What a finished run reports (also written as summary.json).
pub struct RunReport {
    pub out_dir: PathBuf,
    pub summary: serde_json::Value,
}

/// Creates an output folder; failing to (unwritable parent, a file in the way) is an input error:
/// nothing has been written yet.
fn create_dir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| Error::Input(format!("output.dir: cannot create {}: {e}", p.display())))
}

/// Runs a validated case to t_end with full output under `case.output_dir`: build, then step
/// and observe (see [`crate::output::observers`]) until t_end, an interrupt or a failure.
pub fn run(case: Case, opts: &RunOptions) -> Result<RunReport> {
    let wall = Instant::now();
    let out_dir = case.output_dir.clone();
    if out_dir.exists() && !out_dir.is_dir() {
        return Err(Error::Input(format!("output.dir = {}: exists and is not a folder", out_dir.display())));
    }
    let mut sim = Simulation::new(case);
    let particles_initial = sim.particles();
    let t_end = sim.case.t_end;
    let eps = 1e-12 * t_end;
    // Restart: state, clock and output index from the snapshot; the logs keep their earlier rows.
    let restart_index = match &opts.restart {
        Some(p) => Some(sim.restart_from(p)?),
        None => None,
    };
    let header = output::describe::describe(&mut sim);
    if !opts.quiet {
        log::info!("{header}");
        if let Some(p) = &opts.restart {
            log::info!("restarted from {} at t = {} s, step {}", p.display(), sim.t, sim.step);
        }
    }
    let resolved = crate::case::resolved::resolved_toml(&sim.case)?;
    let mut snapshots = Snapshots::new(&sim, &out_dir, restart_index);
    create_dir(&snapshots.dir())?;
    output::write_atomic(&out_dir.join("case.resolved.toml"), resolved.as_bytes())?;
    let mut observers = observers::observers(&sim, &out_dir, restart_index.map(|_| sim.step), opts.quiet)?;

    let mut last_dt = 0.0;
    let mut failure: Option<Error> = None;
    let mut min_dt: Option<f64> = None;
    loop {
        if let Some(act) = sim.evaluate_and_regularise() {
            for o in observers.iter_mut() {
                o.activation(&sim, &act)?;
            }
        }
        let td = Instant::now();
        let reduced = sim.reduce();
        let bad = sim.check();
        let done = sim.t >= t_end - eps;
        let interrupted = opts.interrupt.as_ref().is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed));
        let info = StepInfo { dt: last_dt, last: done || interrupted || bad.is_some(), reduced: &reduced };
        for o in observers.iter_mut() {
            o.state(&sim, &info)?;
        }
        if let Some((i, q, v, why)) = bad {
            let path = out_dir.join("failed_state.h5");
            let totals = sim.run_totals(wall.elapsed().as_secs_f64());
            let written = sim.write_snapshot(&path, snapshots.next_index(), &totals).is_ok();
            failure = Some(Error::Numerical {
                step: sim.step,
                time: sim.t,
                id: sim.fluid.id[i],
                quantity: q.into(),
                value: v,
                why,
                snapshot: if written { format!("; failing state in {}", path.display()) } else { String::new() },
            });
            break;
        }
        sim.timers.stop(Phase::Diagnostics, td);
        if snapshots.due(sim.t) || interrupted {
            let to = Instant::now();
            let path = snapshots.write(&sim, &sim.run_totals(wall.elapsed().as_secs_f64()))?;
            for o in observers.iter_mut() {
                o.flush()?;
            }
            sim.timers.stop(Phase::Output, to);
            if interrupted {
                failure =
                    Some(Error::Interrupted { step: sim.step, time: sim.t, snapshot: path.display().to_string() });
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
        let dt = stable.min(snapshots.next_time() - sim.t).min(t_end - sim.t);
        sim.advance(dt);
        last_dt = dt;
    }
    let status = match &failure {
        None => "completed",
        Some(Error::Interrupted { .. }) => "interrupted",
        Some(_) => "failed",
    };
    let wall_s = sim.prior_wall_s + wall.elapsed().as_secs_f64();
    let run = summary::RunFacts {
        status,
        wall_s,
        particles_initial,
        snapshots: snapshots.count(),
        restart: opts.restart.as_deref(),
        failure: failure.as_ref().map(|f| f.to_string()),
    };
    let mut summary = summary::summary(&sim, &run);
    for o in observers.iter_mut() {
        o.finish(&sim, &mut summary)?;
    }
    output::write_atomic(&out_dir.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap().as_bytes())?;
    match failure {
        Some(f) => Err(f),
        None => Ok(RunReport { out_dir, summary }),
    }
}
