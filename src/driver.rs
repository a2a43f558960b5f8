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
