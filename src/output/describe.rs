//! What a run is: the start-up box (`asphodel run`, `asphodel check`) and the list of the
//! effects the case switches on (also in summary.json), so a user sees that the solver
//! simulates only what the scene calls for.

use crate::shifting::Correction;
use crate::simulation::Simulation;

impl Simulation {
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
            let localise = match &self.case.localise {
                Some(l) => format!(", localise={}x threshold + {} rings", l.fraction, l.rings),
                None => String::new(),
            };
            let stall = if p.stall > 0.0 { format!(", stall={}", p.stall) } else { String::new() };
            let goal = if p.inner_goal > 0.0 { format!(", inner_goal={}", p.inner_goal) } else { String::new() };
            let frozen = *c == Correction::Mls && self.case.mls_volume == crate::shifting::mls::MlsVolume::Frozen;
            let volume = if frozen { ", mls_volume=frozen" } else { "" };
            e.push(format!(
                "iips(correction={}, threshold={}, stop={}, max_outer={}, solver={:?}, rtol={}, polish={}{localise}{stall}{goal}{volume})",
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
    s.push_str(&format!("│ dx = {}  h = {} (h/dx = {})  c0 = {}\n", c.dx, c.h, c.h / c.dx, c.material.c0));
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
