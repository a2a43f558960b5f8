//! The time loop of `asphodel run`: build the [`Simulation`], then evaluate → (IIPS pass) →
//! observe → guard → snapshot → time step → Runge–Kutta step, until t_end, an interrupt or a
//! failure. What one step does is in [`crate::simulation`]; what observes a step is in
//! [`crate::output::observers`], the IIPS pass in [`crate::shifting::pass`], restart in
//! [`crate::output::restart`], the summary in [`crate::output::summary`], the snapshot's fields
//! in `output/state.rs`, the start-up box and the effects list in [`crate::output::describe`].

use crate::case::Case;
use crate::error::{Error, Result};
use crate::output::observers::{self, Snapshots, StepInfo};
use crate::output::{self, summary};
use crate::simulation::Simulation;
use crate::timing::Phase;
use std::path::{Path, PathBuf};
use std::time::Instant;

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

/// `output.dir` is refused when it exists and is not a folder.
pub(crate) fn check_out_dir(out_dir: &Path) -> Result<()> {
    if out_dir.exists() && !out_dir.is_dir() {
        return Err(Error::Input(format!("output.dir = {}: exists and is not a folder", out_dir.display())));
    }
    Ok(())
}

/// The start of a run's output: the start-up box (and the restart) logged, the snapshot folder
/// and `case.resolved.toml` written, the observers opened (their logs cut at `restart_step`).
pub(crate) fn start_output(
    sim: &mut Simulation,
    snapshots: &Snapshots,
    opts: &RunOptions,
    restart_step: Option<u64>,
) -> Result<Vec<Box<dyn observers::Observer>>> {
    let out_dir = sim.case.output_dir.clone();
    let header = output::describe::describe(sim);
    if !opts.quiet {
        log::info!("{header}");
        if let Some(p) = &opts.restart {
            log::info!("restarted from {} at t = {} s, step {}", p.display(), sim.t, sim.step);
        }
    }
    let resolved = crate::case::resolved::resolved_toml(&sim.case)?;
    create_dir(&snapshots.dir())?;
    output::write_atomic(&out_dir.join("case.resolved.toml"), resolved.as_bytes())?;
    observers::observers(sim, &out_dir, restart_step, opts.quiet)
}

/// The failure of a state the guard rejected (see [`Simulation::check`]), with the failing
/// state written to `failed_state.h5` beside the output (snapshot index `index`).
pub(crate) fn state_failure(
    sim: &Simulation,
    (i, q, v, why): (usize, &'static str, f64, String),
    index: u64,
    run_totals: &str,
) -> Error {
    let path = sim.case.output_dir.join("failed_state.h5");
    let written = sim.write_snapshot(&path, index, run_totals).is_ok();
    Error::Numerical {
        step: sim.step,
        time: sim.t,
        id: sim.fluid.id[i],
        quantity: q.into(),
        value: v,
        why,
        snapshot: if written { format!("; failing state in {}", path.display()) } else { String::new() },
    }
}

/// The guard on the time step: the failure when `stable` is NaN or below `guard.min_dt`
/// (by default 1e-3 × the first stable step, which `min_dt` keeps). `id` limits the step.
pub(crate) fn dt_failure(
    case: &Case,
    stable: f64,
    min_dt: &mut Option<f64>,
    (step, time, id): (u64, f64, u64),
) -> Option<Error> {
    let min_dt = *min_dt.get_or_insert_with(|| case.min_dt.unwrap_or(1e-3 * stable));
    (stable.is_nan() || stable < min_dt).then(|| Error::Numerical {
        step,
        time,
        id,
        quantity: "dt".into(),
        value: stable,
        why: format!("stable time step below guard.min_dt = {min_dt:e} s"),
        snapshot: String::new(),
    })
}

/// The end of a run: the summary of `sim` (with `extra` keys; `run`'s status and failure message
/// are set here from `failure`), completed by the observers and written to summary.json; the
/// run's failure, if any, is returned after that.
pub(crate) fn finish(
    sim: &Simulation,
    mut run: summary::RunFacts,
    failure: Option<Error>,
    observers: &mut [Box<dyn observers::Observer>],
    extra: &[(&str, serde_json::Value)],
) -> Result<RunReport> {
    run.status = match &failure {
        None => "completed",
        Some(Error::Interrupted { .. }) => "interrupted",
        Some(_) => "failed",
    };
    run.failure = failure.as_ref().map(|f| f.to_string());
    let mut summary = summary::summary(sim, &run);
    for (k, v) in extra {
        summary[*k] = v.clone();
    }
    for o in observers.iter_mut() {
        o.finish(sim, &mut summary)?;
    }
    let out_dir = sim.case.output_dir.clone();
    output::write_atomic(&out_dir.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap().as_bytes())?;
    match failure {
        Some(f) => Err(f),
        None => Ok(RunReport { out_dir, summary }),
    }
}

/// Runs a validated case to t_end with full output under `case.output_dir`: build, then step
/// and observe (see [`crate::output::observers`]) until t_end, an interrupt or a failure.
pub fn run(case: Case, opts: &RunOptions) -> Result<RunReport> {
    let wall = Instant::now();
    let out_dir = case.output_dir.clone();
    check_out_dir(&out_dir)?;
    let mut sim = Simulation::new(case);
    let particles_initial = sim.particles();
    let t_end = sim.case.t_end;
    let eps = 1e-12 * t_end;
    // Restart: state, clock and output index from the snapshot; the logs keep their earlier rows.
    let restart_index = match &opts.restart {
        Some(p) => Some(sim.restart_from(p)?),
        None => None,
    };
    let mut snapshots = Snapshots::new(&sim, &out_dir, restart_index);
    let restart_step = restart_index.map(|_| sim.step);
    let mut observers = start_output(&mut sim, &snapshots, opts, restart_step)?;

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
        if let Some(bad) = bad {
            let totals = sim.run_totals(wall.elapsed().as_secs_f64());
            failure = Some(state_failure(&sim, bad, snapshots.next_index(), &totals));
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
        failure = dt_failure(&sim.case, stable, &mut min_dt, (sim.step, sim.t, sim.fluid.id[limiting]));
        if failure.is_some() {
            break;
        }
        let dt = stable.min(snapshots.next_time() - sim.t).min(t_end - sim.t);
        sim.advance(dt);
        last_dt = dt;
    }
    let run = summary::RunFacts {
        status: "",
        wall_s: sim.prior_wall_s + wall.elapsed().as_secs_f64(),
        particles_initial,
        snapshots: snapshots.count(),
        restart: opts.restart.as_deref(),
        failure: None,
    };
    finish(&sim, run, failure, &mut observers, &[])
}
