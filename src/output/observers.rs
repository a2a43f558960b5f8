//! What observes a run: the time loop calls each observer at fixed points — after an IIPS
//! activation, at every evaluated state, at every snapshot, at the end — as Trixi's callbacks
//! are called. Each observer owns its file: it creates it (keeping the rows before the restart
//! step when the run continues from a snapshot), writes its rows, and adds its part to the
//! summary. The snapshots themselves are [`Snapshots`]: the loop asks them where the next output
//! time is, since each step is shortened to land on it.

use crate::error::Result;
use crate::output::restart::truncate_log;
use crate::output::{self, snapshot, CsvLog, CsvRow, DiagnosticsRow, XdmfEntry};
use crate::plate::{PlateProbe, StagnationRow};
use crate::shifting::pass::Activation;
use crate::simulation::{Reduced, Simulation};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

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
    /// Unknowns of the first round over the eligible particles (1 unless localised).
    pub unknown_fraction: f64,
    /// 1 when the stall exit ended the activation.
    pub stalled: u8,
    // wall times, kept last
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
        "unknown_fraction",
        "stalled",
        "t_assemble",
        "t_solve",
        "t_update",
    ];
}

impl IipsRow {
    /// The row of `act`, with the largest shift in units of Δ = `dx`.
    pub fn of(act: &Activation, dx: f64) -> IipsRow {
        let r = &act.report;
        IipsRow {
            step: act.step,
            t: act.t,
            before: r.before,
            after: r.after,
            after_update: act.after_update,
            rounds: act.rounds,
            outer: r.outer,
            inner: r.inner,
            max_shift_over_dx: r.max_shift / dx,
            converged: r.converged as u8,
            worst_inner_residual: r.worst_inner_residual,
            polish_accepted: r.polish_accepted,
            clipped: act.clipped,
            acs_substeps: act.acs_substeps,
            mls_first_order: act.mls.first_order,
            mls_shepard: act.mls.shepard,
            t_assemble: r.t_assemble,
            t_solve: r.t_solve,
            t_update: act.t_update,
            unknown_fraction: act.unknowns as f64 / act.eligible.max(1) as f64,
            stalled: r.stalled as u8,
        }
    }
}

/// The state an observer sees at [`Observer::state`].
pub struct StepInfo<'a> {
    /// The step that led to this state (0 at the start).
    pub dt: f64,
    /// The last state of the run: t_end, an interrupt or a failure.
    pub last: bool,
    /// The reductions of this state (as diagnostics.csv writes them).
    pub reduced: &'a Reduced,
}

/// One observer of a run (see the module doc). Every hook has a default that does nothing.
pub trait Observer {
    /// After the IIPS activation of a step.
    fn activation(&mut self, _sim: &Simulation, _act: &Activation) -> Result<()> {
        Ok(())
    }
    /// At every evaluated state (t = 0 and after every step), once the guard has looked at it.
    fn state(&mut self, _sim: &Simulation, _info: &StepInfo) -> Result<()> {
        Ok(())
    }
    /// At every snapshot: what was written so far becomes readable.
    fn flush(&mut self) -> Result<()> {
        Ok(())
    }
    /// At the end of the run (completed, failed or interrupted): the last writes and this
    /// observer's part of summary.json.
    fn finish(&mut self, _sim: &Simulation, _summary: &mut Value) -> Result<()> {
        Ok(())
    }
}

/// Creates a log, keeping the rows of an earlier segment below `keep_below` (a restart).
fn open_log<R: CsvRow>(path: &Path, keep_below: Option<u64>) -> Result<CsvLog> {
    let kept = match keep_below {
        Some(step) => truncate_log(path, "step", step)?,
        None => None,
    };
    CsvLog::create::<R>(path, kept.as_deref())
}

/// diagnostics.csv: a row every `output.diagnostics_every` steps and at the last state.
pub struct Diagnostics {
    log: CsvLog,
    every: u64,
}

impl Observer for Diagnostics {
    fn state(&mut self, sim: &Simulation, info: &StepInfo) -> Result<()> {
        if sim.step % self.every != 0 && !info.last {
            return Ok(());
        }
        let r = info.reduced;
        let e = r.errors.unwrap_or(crate::case::taylor_green::ErrorNorms {
            l2_vx: f64::NAN,
            l2_vx_rel: f64::NAN,
            linf_vx: f64::NAN,
        });
        self.log.row(&DiagnosticsRow {
            t: sim.t,
            dt: info.dt,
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
    fn flush(&mut self) -> Result<()> {
        self.log.flush()
    }
    fn finish(&mut self, _sim: &Simulation, _summary: &mut Value) -> Result<()> {
        self.log.flush()
    }
}

/// iips.csv: one row per activation; an activation that ended above the stop level is warned
/// about.
pub struct IipsLog {
    log: CsvLog,
}

impl Observer for IipsLog {
    fn activation(&mut self, sim: &Simulation, act: &Activation) -> Result<()> {
        let r = &act.report;
        if !r.converged {
            log::warn!(
                "IIPS at step {} (t = {:.6} s) stopped after {} outer iterations at h·L∞(∇C) = {:.3e}, above the stop level {:.3e}",
                act.step,
                act.t,
                r.outer,
                r.after,
                sim.shifting.as_ref().map(|s| s.iips.params.stop).unwrap_or(0.0)
            );
        }
        self.log.row(&IipsRow::of(act, sim.case.dx))
    }
    fn finish(&mut self, _sim: &Simulation, _summary: &mut Value) -> Result<()> {
        self.log.flush()
    }
}

/// forces.csv: one row per body at every state (see [`ForceRow`]).
pub struct Forces {
    log: CsvLog,
}

impl Observer for Forces {
    fn state(&mut self, sim: &Simulation, info: &StepInfo) -> Result<()> {
        for row in force_rows(sim, &info.reduced.forces) {
            self.log.row(&row)?;
        }
        Ok(())
    }
    fn finish(&mut self, _sim: &Simulation, _summary: &mut Value) -> Result<()> {
        self.log.flush()
    }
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

/// The jet's plate probes: P(0)/ρU² at every state (stagnation.csv), the profile averaged over
/// the window (plate_pressure.csv at the end, and summary.json `plate`).
pub struct Plate {
    probe: PlateProbe,
    log: CsvLog,
    out_dir: PathBuf,
}

impl Observer for Plate {
    fn state(&mut self, sim: &Simulation, info: &StepInfo) -> Result<()> {
        let pp = &mut self.probe;
        let v = info.reduced.plate.as_deref().expect("the jet's reductions sample its plate");
        let row = StagnationRow {
            step: sim.step,
            t: sim.t,
            t_u_over_l: pp.t_over_tl(sim.t),
            p_over_rho_u2: v[pp.stagnation_index()],
        };
        self.log.row(&row)?;
        pp.accumulate(sim.t, info.dt, v);
        Ok(())
    }
    fn finish(&mut self, _sim: &Simulation, summary: &mut Value) -> Result<()> {
        self.log.flush()?;
        let pp = &self.probe;
        if let Some(rows) = pp.rows() {
            output::write_atomic(&self.out_dir.join("plate_pressure.csv"), output::csv_text(&rows)?.as_bytes())?;
        }
        if let Some(mean) = pp.mean() {
            summary["plate"] = json!({
                "stagnation_p_over_rho_u2": mean[pp.stagnation_index()],
                "x_over_h": pp.x_over_h,
                "p_over_rho_u2": mean,
            });
        }
        Ok(())
    }
}

/// The progress bar of a run on a terminal (none when quiet or when stderr is not a terminal).
pub struct Progress {
    bar: indicatif::ProgressBar,
    t_end: f64,
    first_step: u64,
    start: std::time::Instant,
}

impl Progress {
    pub fn new(quiet: bool, t_end: f64, first_step: u64) -> Option<Self> {
        use std::io::IsTerminal;
        if quiet || !std::io::stderr().is_terminal() {
            return None;
        }
        let bar = indicatif::ProgressBar::new(1000);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} (eta {eta})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        crate::logging::set_progress(Some(bar.clone()));
        Some(Self { bar, t_end, first_step, start: std::time::Instant::now() })
    }
}

impl Observer for Progress {
    fn state(&mut self, sim: &Simulation, _info: &StepInfo) -> Result<()> {
        self.bar.set_position(((sim.t / self.t_end) * 1000.0) as u64);
        let sps = (sim.step - self.first_step) as f64 / self.start.elapsed().as_secs_f64();
        self.bar.set_message(format!("t = {:.4} s, step {}, {sps:.1} steps/s", sim.t, sim.step));
        Ok(())
    }
    fn finish(&mut self, _sim: &Simulation, _summary: &mut Value) -> Result<()> {
        self.bar.finish_and_clear();
        crate::logging::set_progress(None);
        Ok(())
    }
}

/// The observers of a run of `sim` into `out_dir`, in the order they are called. `restart_step`:
/// the step the run continues from (the logs keep their rows before it).
pub fn observers(
    sim: &Simulation,
    out_dir: &Path,
    restart_step: Option<u64>,
    quiet: bool,
) -> Result<Vec<Box<dyn Observer>>> {
    let mut v: Vec<Box<dyn Observer>> = Vec::new();
    if sim.shifting.is_some() {
        // an activation at the snapshot's step came before the snapshot: keep its row
        v.push(Box::new(IipsLog { log: open_log::<IipsRow>(&out_dir.join("iips.csv"), restart_step.map(|s| s + 1))? }));
    }
    if let Some(j) = sim.case.jet() {
        if restart_step.is_some() {
            // the time average restarts with the run (its partial sums are not in the snapshot)
            log::info!("note: plate_pressure.csv averages only the part of the window after the restart");
        }
        v.push(Box::new(Plate {
            probe: PlateProbe::new(j, sim.case.material.rho0),
            log: open_log::<StagnationRow>(&out_dir.join("stagnation.csv"), restart_step)?,
            out_dir: out_dir.to_path_buf(),
        }));
    }
    if sim.rhs.walls.as_ref().is_some_and(|w| w.sets.len() > 1) {
        v.push(Box::new(Forces { log: open_log::<ForceRow>(&out_dir.join("forces.csv"), restart_step)? }));
    }
    v.push(Box::new(Diagnostics {
        log: open_log::<DiagnosticsRow>(&out_dir.join("diagnostics.csv"), restart_step)?,
        every: sim.case.diagnostics_every,
    }));
    if let Some(p) = Progress::new(quiet, sim.case.t_end, sim.step) {
        v.push(Box::new(p));
    }
    Ok(v)
}

/// The snapshots of a run: one HDF5 file per output time k·output.dt (and t_end), the XDMF
/// index over them.
pub struct Snapshots {
    out_dir: PathBuf,
    xmf: Vec<XdmfEntry>,
    /// Index of the next output time.
    next: usize,
    output_dt: f64,
    t_end: f64,
    eps: f64,
}

impl Snapshots {
    /// The snapshots of `sim`'s case into `out_dir/snapshots/`. After a restart from a snapshot
    /// with output index `index`, the earlier files stay in the index; a snapshot written on
    /// SIGINT takes the index of the output time it had not reached yet, and the restarted run
    /// writes that output at its time (replacing the file), so snapshot k stays the state at
    /// k·output.dt however often the run was interrupted.
    pub fn new(sim: &Simulation, out_dir: &Path, restart_index: Option<usize>) -> Self {
        let (output_dt, t_end) = (sim.case.output_dt, sim.case.t_end);
        let mut s =
            Self { out_dir: out_dir.to_path_buf(), xmf: Vec::new(), next: 0, output_dt, t_end, eps: 1e-12 * t_end };
        if let Some(index) = restart_index {
            s.next = if sim.t >= s.time(index) - s.eps { index + 1 } else { index };
            for k in 0..s.next {
                let name = format!("snap_{k:06}.h5");
                if let Ok(r) = snapshot::read(&s.dir().join(&name)) {
                    s.xmf.push(XdmfEntry { file: format!("snapshots/{name}"), time: r.time, n: r.position.len() });
                }
            }
        }
        s
    }
    pub fn dir(&self) -> PathBuf {
        self.out_dir.join("snapshots")
    }
    /// Output time k: k·output.dt, at most t_end.
    fn time(&self, k: usize) -> f64 {
        ((k as f64) * self.output_dt).min(self.t_end)
    }
    /// The next output time.
    pub fn next_time(&self) -> f64 {
        self.time(self.next)
    }
    /// Index of the next snapshot (a failed state is written with it).
    pub fn next_index(&self) -> u64 {
        self.next as u64
    }
    /// Whether the state at `t` is the next output.
    pub fn due(&self, t: f64) -> bool {
        t >= self.next_time() - self.eps
    }
    /// Writes the next snapshot of `sim` (with the run's totals so far) and the index; returns
    /// the file.
    pub fn write(&mut self, sim: &Simulation, run_totals: &str) -> Result<PathBuf> {
        let name = format!("snap_{:06}.h5", self.next);
        let path = self.dir().join(&name);
        sim.write_snapshot(&path, self.next as u64, run_totals)?;
        self.xmf.push(XdmfEntry { file: format!("snapshots/{name}"), time: sim.t, n: sim.particles() });
        output::write_atomic(&self.out_dir.join("snapshots.xmf"), output::xdmf(&self.xmf).as_bytes())?;
        self.next += 1;
        Ok(path)
    }
    /// Moves to the next output time without writing (the ranks of a distributed run other
    /// than the one that writes keep the schedule).
    pub fn skip(&mut self) {
        self.next += 1;
    }
    /// Snapshots in the index.
    pub fn count(&self) -> usize {
        self.xmf.len()
    }
}

/// forces.csv rows of the bodies' `forces` at `sim`'s clock, one per body.
fn force_rows(sim: &Simulation, forces: &[crate::simulation::BodyForce]) -> Vec<ForceRow> {
    forces
        .iter()
        .map(|b| {
            let (f, tot) = (b.force, b.force.total());
            ForceRow {
                step: sim.step,
                t: sim.t,
                body: b.name.clone(),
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

#[cfg(test)]
mod tests {
    #[test]
    fn log_headers() {
        use crate::output::tests::header_matches;
        header_matches::<super::ForceRow>();
        header_matches::<super::IipsRow>();
        header_matches::<crate::plate::StagnationRow>();
        header_matches::<crate::plate::PlateRow>();
    }
}
