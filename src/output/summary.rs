//! summary.json: what a finished run reports (status, provenance, sizes, times, conservation,
//! error norms, bodies, IIPS totals, the open-boundary balance; the observers add their parts,
//! the jet's plate profile among them). Sweep scripts rely on these keys; `schema_version`
//! changes when one is renamed or removed.

use crate::simulation::Simulation;
use crate::timing::Phase;
use serde_json::{json, Value};
use std::path::Path;

/// What the time loop knows of the run beside the simulation itself.
pub struct RunFacts<'a> {
    /// "completed", "failed" or "interrupted".
    pub status: &'a str,
    /// Wall time of the whole run, earlier segments of a restarted run included [s].
    pub wall_s: f64,
    pub particles_initial: usize,
    pub snapshots: usize,
    /// The snapshot a restarted run began from.
    pub restart: Option<&'a Path>,
    /// The message of a failure or an interrupt.
    pub failure: Option<String>,
}

/// The summary of `sim` at the end of a run (see the module doc).
pub fn summary(sim: &Simulation, run: &RunFacts) -> Value {
    let red = sim.reduce();
    let timers = sim.phase_timers();
    let phases: serde_json::Map<String, Value> =
        Phase::ALL.iter().map(|p| (p.name().to_string(), json!(timers.seconds(*p)))).collect();
    let mut summary = json!({
        "status": run.status,
        "case": sim.case.name,
        "case_file": sim.case.source.display().to_string(),
        "overrides": sim.case.overrides,
        "schema_version": crate::SCHEMA_VERSION,
        "version": env!("CARGO_PKG_VERSION"),
        "git_commit": crate::GIT_COMMIT,
        "particles": sim.particles(),
        "particles_initial": run.particles_initial,
        "fluid_particles": sim.n_free(),
        "inlet_particles": sim.n_fluid() - sim.n_free(),
        "wall_particles": sim.particles() - sim.n_fluid(),
        "steps": sim.step,
        "t": sim.t,
        "t_end": sim.case.t_end,
        "dx": sim.case.dx,
        "h": sim.case.h,
        "c0": sim.case.material.c0,
        "threads": rayon::current_num_threads(),
        "wall_time_s": run.wall_s,
        "particle_steps_per_s": (sim.particles() as f64) * (sim.step as f64) / run.wall_s,
        "phases": phases,
        "neighbour_rebuilds": sim.rhs.search.rebuilds,
        "effects": sim.effects(),
        "conservation": {
            "mass": red.mass,
            "momentum": red.momentum,
            "kinetic_energy": red.kinetic_energy,
        },
        "h_linf_grad_c": red.h_linf_grad_c,
        "max_density_deviation": red.max_density_deviation,
        "max_speed": red.max_speed,
        "snapshots": run.snapshots,
        "restart": run.restart.map(|p| p.display().to_string()),
        "wall_time_before_restart_s": sim.prior_wall_s,
    });
    if let Some(e) = red.errors {
        summary["errors"] = serde_json::to_value(e).unwrap();
    }
    let bodies: Vec<serde_json::Value> = red
        .forces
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
        v["mean_unknown_fraction"] = json!(t.unknowns as f64 / t.eligible.max(1) as f64);
        v["t_assemble"] = json!(timers.seconds(Phase::IipsAssemble));
        v["t_solve"] = json!(timers.seconds(Phase::IipsSolve));
        v["t_update"] = json!(timers.seconds(Phase::Acs) + timers.seconds(Phase::Mls));
        let iips_time: f64 = [Phase::Iips, Phase::IipsAssemble, Phase::IipsSolve, Phase::Acs, Phase::Mls]
            .iter()
            .map(|&p| timers.seconds(p))
            .sum();
        v["share_of_wall_time"] = json!(iips_time / run.wall_s);
        summary["iips"] = v;
    }
    if let Some(ob) = &sim.open {
        let mut v = serde_json::to_value(ob.flow).unwrap();
        v["mass"] = json!(red.mass);
        v["balance_error"] = json!(ob.flow.balance_error(red.mass));
        summary["open_boundaries"] = v;
    }
    if let Some(f) = &run.failure {
        summary["failure"] = json!(f);
    }
    summary
}
