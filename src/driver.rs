//! The time loop: evaluate → diagnose/guard/output → time step → Runge–Kutta step. Nothing else.

use crate::case::Case;
use crate::error::{Error, Result};
use crate::kernel::WendlandC2;
use crate::output::{self, snapshot, Diagnostics, XdmfEntry};
use crate::particles::{Fluid, Rates};
use crate::semidiscretization::SemiDiscretization;
use crate::time::{self, RkWorkspace};
use crate::timing::{Phase, PhaseTimers};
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
    ws: RkWorkspace,
}

/// Reduced quantities of the current state (one diagnostics row).
#[derive(Clone, Copy, Debug, Default)]
pub struct Reduced {
    pub kinetic_energy: f64,
    pub mass: f64,
    pub momentum: [f64; 2],
    pub h_linf_grad_c: f64,
    pub max_density_deviation: f64,
    pub errors: Option<crate::case::taylor_green::ErrorNorms>,
}

impl Simulation {
    pub fn new(case: Case) -> Self {
        let eos = case.eos();
        let fluid = case.particles(&eos);
        let rhs = SemiDiscretization::new(WendlandC2::new(case.h), eos, case.domain(), case.scheme);
        Self {
            case,
            rhs,
            fluid,
            k0: Rates::default(),
            t: 0.0,
            step: 0,
            timers: PhaseTimers::default(),
            ws: RkWorkspace::default(),
        }
    }

    pub fn particles(&self) -> usize {
        self.fluid.state.len()
    }

    /// k0 = L(U) for the current state (also fills `rhs.aux`).
    pub fn evaluate(&mut self) {
        self.rhs.evaluate(&self.fluid.state, &mut self.k0);
    }

    /// The stable Δt of (S-10) for the current state; requires [`Simulation::evaluate`].
    pub fn stable_dt(&self) -> f64 {
        let nu = self.case.file.fluid.nu;
        time::stable_dt(
            self.case.cfl,
            self.case.h,
            nu,
            &self.rhs.aux,
            &self.k0,
            &self.fluid.state,
        )
    }

    /// One step of size dt from the evaluated state; positions wrapped afterwards.
    pub fn advance(&mut self, dt: f64) {
        let t0 = Instant::now();
        let before = self.rhs.timers.clone();
        time::step(
            self.case.integrator,
            &mut self.rhs,
            &mut self.fluid.state,
            &self.k0,
            dt,
            &mut self.ws,
        );
        let dom = self.rhs.domain;
        for x in &mut self.fluid.state.x {
            *x = dom.wrap(*x);
        }
        let inner: f64 = [Phase::Neighbours, Phase::Gradients, Phase::Fluxes]
            .iter()
            .map(|&p| self.rhs.timers.seconds(p) - before.seconds(p))
            .sum();
        let total = t0.elapsed().as_secs_f64();
        self.timers.stop(Phase::Integration, t0);
        // Only the part outside the right-hand side counts as integration.
        self.timers
            .add_seconds(Phase::Integration, -inner.min(total));
        self.t += dt;
        self.step += 1;
    }

    /// Evaluate, pick Δt, advance: one complete step (for tests and benches).
    pub fn step_once(&mut self) -> f64 {
        self.evaluate();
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
        for i in 0..s.len() {
            let v = aux.vel[i];
            r.kinetic_energy += 0.5 * s.mass[i] * v.norm_squared();
            r.mass += s.mass[i];
            r.momentum[0] += s.mom[i][0];
            r.momentum[1] += s.mom[i][1];
            gmax = gmax.max(aux.grad_c[i].norm());
            r.max_density_deviation = r.max_density_deviation.max((aux.rho[i] / rho0 - 1.0).abs());
        }
        r.h_linf_grad_c = self.case.h * gmax;
        r.errors = self
            .case
            .exact()
            .map(|tg| tg.errors(&s.x, &s.vol, &aux.vel, self.t));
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
        for i in 0..s.len() {
            for (q, v) in [
                ("x", s.x[i][0]),
                ("y", s.x[i][1]),
                ("vx", aux.vel[i][0]),
                ("vy", aux.vel[i][1]),
                ("volume", s.vol[i]),
            ] {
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
                    format!(
                        "outside rho0·(1 ± {band}) = [{}, {}]",
                        rho0 * (1.0 - band),
                        rho0 * (1.0 + band)
                    ),
                ));
            }
        }
        None
    }

    fn snapshot_data(&self) -> snapshot::SnapshotData<'_> {
        let s = &self.fluid.state;
        let aux = &self.rhs.aux;
        snapshot::SnapshotData {
            position: &s.x,
            velocity: &aux.vel,
            density: &aux.rho,
            pressure: &aux.p,
            volume: &s.vol,
            mass: &s.mass,
            momentum: &s.mom,
            grad_c: &aux.grad_c,
            id: &self.fluid.id,
            time: self.t,
            step: self.step,
            dx: self.case.dx,
            h: self.case.h,
            case: &self.case.name,
        }
    }
}

/// Options of `asphodel run` that are not case keys.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub quiet: bool,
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
    s.push_str(&format!(
        "┌ asphodel {} — case `{}` ({})\n",
        env!("CARGO_PKG_VERSION"),
        c.name,
        c.source.display()
    ));
    s.push_str(&format!("│ particles   {}\n", sim.particles()));
    s.push_str(&format!(
        "│ dx = {}  h = {} (h/dx = {})  c0 = {}\n",
        c.dx,
        c.h,
        c.h / c.dx,
        c.file.fluid.c0
    ));
    s.push_str(&format!(
        "│ t_end = {}  {} cfl {}  dt ≈ {:.4e}  steps ≈ {}\n",
        c.t_end,
        c.integrator.name(),
        c.cfl,
        dt,
        (c.t_end / dt).ceil()
    ));
    s.push_str(&format!(
        "│ output {} every {} s\n",
        c.output_dir.display(),
        c.output_dt
    ));
    s.push_str("│ effects:\n");
    for e in c.scheme.effects() {
        s.push_str(&format!("│   {e}\n"));
    }
    s.push_str("└");
    s
}

fn create_dir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))
}

/// Runs a validated case to t_end with full output under `case.output_dir`.
pub fn run(case: Case, opts: &RunOptions) -> Result<RunReport> {
    let wall = Instant::now();
    let out_dir = case.output_dir.clone();
    if out_dir.exists() && !out_dir.is_dir() {
        return Err(Error::Input(format!(
            "output.dir = {}: exists and is not a folder",
            out_dir.display()
        )));
    }
    let mut sim = Simulation::new(case);
    let header = describe(&mut sim);
    if !opts.quiet {
        eprintln!("{header}");
    }
    let snap_dir = out_dir.join("snapshots");
    create_dir(&snap_dir)?;
    let mut diag = Diagnostics::create(&out_dir.join("diagnostics.csv"))?;
    let mut xmf: Vec<XdmfEntry> = Vec::new();

    let t_end = sim.case.t_end;
    let out_dt = sim.case.output_dt;
    // Output times k·output.dt, and t_end itself.
    let mut next_out = 0usize;
    let out_time = |k: usize| ((k as f64) * out_dt).min(t_end);
    let eps = 1e-12 * t_end;
    let progress = progress_bar(opts.quiet, t_end);
    let mut last_dt = 0.0;
    let mut failure: Option<Error> = None;

    loop {
        sim.evaluate();
        let td = Instant::now();
        let red = sim.reduce();
        if let Some((i, q, v, why)) = sim.check() {
            let path = out_dir.join("failed_state.h5");
            let written = snapshot::write(&path, &sim.snapshot_data()).is_ok();
            failure = Some(Error::Numerical {
                step: sim.step,
                time: sim.t,
                id: sim.fluid.id[i],
                quantity: q.into(),
                value: v,
                why,
                snapshot: if written {
                    format!("; failing state in {}", path.display())
                } else {
                    String::new()
                },
            });
            diag_row(&mut diag, &sim, last_dt, &red)?;
            break;
        }
        let done = sim.t >= t_end - eps;
        if sim.step % sim.case.diagnostics_every == 0 || done {
            diag_row(&mut diag, &sim, last_dt, &red)?;
        }
        sim.timers.stop(Phase::Diagnostics, td);
        if sim.t >= out_time(next_out) - eps {
            let to = Instant::now();
            let name = format!("snap_{next_out:06}.h5");
            snapshot::write(&snap_dir.join(&name), &sim.snapshot_data())?;
            xmf.push(XdmfEntry {
                file: format!("snapshots/{name}"),
                time: sim.t,
                n: sim.particles(),
            });
            output::write_atomic(
                &out_dir.join("snapshots.xmf"),
                output::xdmf(&xmf).as_bytes(),
            )?;
            diag.flush()?;
            next_out += 1;
            sim.timers.stop(Phase::Output, to);
        }
        if done {
            break;
        }
        let dt = sim
            .stable_dt()
            .min(out_time(next_out) - sim.t)
            .min(t_end - sim.t);
        sim.advance(dt);
        last_dt = dt;
        if let Some(pb) = &progress {
            pb.set_position(((sim.t / t_end) * 1000.0) as u64);
            let sps = sim.step as f64 / wall.elapsed().as_secs_f64();
            pb.set_message(format!(
                "t = {:.4} s, step {}, {sps:.1} steps/s",
                sim.t, sim.step
            ));
        }
    }
    if let Some(pb) = progress {
        pb.finish_and_clear();
    }
    diag.flush()?;

    let red = sim.reduce();
    let mut timers = sim.timers.clone();
    timers.merge(&sim.rhs.timers);
    let phases: serde_json::Map<String, serde_json::Value> = Phase::ALL
        .iter()
        .map(|p| (p.name().to_string(), json!(timers.seconds(*p))))
        .collect();
    let status = if failure.is_some() {
        "failed"
    } else {
        "completed"
    };
    let mut summary = json!({
        "status": status,
        "case": sim.case.name,
        "case_file": sim.case.source.display().to_string(),
        "overrides": sim.case.overrides,
        "version": env!("CARGO_PKG_VERSION"),
        "particles": sim.particles(),
        "steps": sim.step,
        "t": sim.t,
        "t_end": t_end,
        "dx": sim.case.dx,
        "h": sim.case.h,
        "c0": sim.case.file.fluid.c0,
        "threads": rayon::current_num_threads(),
        "wall_time_s": wall.elapsed().as_secs_f64(),
        "particle_steps_per_s": (sim.particles() as f64) * (sim.step as f64) / wall.elapsed().as_secs_f64(),
        "phases": phases,
        "effects": sim.case.scheme.effects(),
        "conservation": {
            "mass": red.mass,
            "momentum": red.momentum,
            "kinetic_energy": red.kinetic_energy,
        },
        "h_linf_grad_c": red.h_linf_grad_c,
        "max_density_deviation": red.max_density_deviation,
        "snapshots": xmf.len(),
    });
    if let Some(e) = red.errors {
        summary["errors"] = serde_json::to_value(e).unwrap();
    }
    if let Some(f) = &failure {
        summary["failure"] = json!(f.to_string());
    }
    output::write_atomic(
        &out_dir.join("summary.json"),
        serde_json::to_string_pretty(&summary).unwrap().as_bytes(),
    )?;
    match failure {
        Some(f) => Err(f),
        None => Ok(RunReport { out_dir, summary }),
    }
}

fn diag_row(diag: &mut Diagnostics, sim: &Simulation, dt: f64, r: &Reduced) -> Result<()> {
    let e = r.errors.unwrap_or(crate::case::taylor_green::ErrorNorms {
        l2_vx: f64::NAN,
        l2_vx_rel: f64::NAN,
        linf_vx: f64::NAN,
    });
    diag.row(&[
        sim.t,
        dt,
        sim.step as f64,
        r.kinetic_energy,
        r.mass,
        r.momentum[0],
        r.momentum[1],
        r.h_linf_grad_c,
        r.max_density_deviation,
        e.l2_vx,
        e.l2_vx_rel,
        e.linf_vx,
    ])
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
