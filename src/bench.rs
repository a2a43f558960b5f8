//! `asphodel bench`: what a case's right-hand side and time step cost on this machine.
//!
//! Builds the case (nothing is written), evaluates the right-hand side of the initial state a
//! fixed number of times, then takes a fixed number of complete time steps (with the case's
//! shifting, IIPS included), and reports microseconds per particle per right-hand side and per
//! step, the phase shares, particle-steps per second and the memory per particle. Two warm-up
//! evaluations and one warm-up step come first (they size the buffers), and are not counted.
//! Compare machines, thread counts and settings with the same case and counts.

use crate::case::Case;
use crate::simulation::Simulation;
use crate::timing::{Phase, PhaseTimers};
use std::time::Instant;

/// How much `asphodel bench` runs.
#[derive(Clone, Copy, Debug)]
pub struct BenchOptions {
    /// Right-hand sides of the initial state to time.
    pub rhs: usize,
    /// Complete time steps to time (after the right-hand sides).
    pub steps: usize,
}

/// Timings of one phase: µs per particle per right-hand side (or step) and share of the total.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PhaseCost {
    pub phase: &'static str,
    pub us_per_particle: f64,
    pub share: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    pub case: String,
    pub particles: usize,
    pub threads: usize,
    pub rhs_evaluations: usize,
    /// Wall time of one right-hand side per particle [µs].
    pub rhs_us_per_particle: f64,
    pub rhs_phases: Vec<PhaseCost>,
    pub steps: usize,
    /// Wall time of one complete step per particle [µs].
    pub step_us_per_particle: f64,
    /// Right-hand sides per step (the integrator's stages, plus one after each IIPS activation).
    pub rhs_per_step: f64,
    pub step_phases: Vec<PhaseCost>,
    pub particle_steps_per_s: f64,
    /// Growth of the peak resident memory from before the case was built to the end, per
    /// particle [bytes] (Linux; 0 where /proc/self/status is not readable).
    pub bytes_per_particle: f64,
}

/// The peak resident set size of this process [bytes], from /proc/self/status.
fn peak_rss() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// The phases that gained time since `before`, and "other" for the rest of `wall`.
fn phases(t: &PhaseTimers, before: &PhaseTimers, wall: f64, per: f64) -> Vec<PhaseCost> {
    let cost = |phase, s: f64| PhaseCost { phase, us_per_particle: 1e6 * s / per, share: s / wall };
    let mut v: Vec<PhaseCost> = Phase::ALL
        .iter()
        .map(|&p| (p, t.since(before, &[p])))
        .filter(|&(_, s)| s > 0.0)
        .map(|(p, s)| cost(p.name(), s))
        .collect();
    let rest = wall - t.since(before, &Phase::ALL);
    if rest > 0.0 {
        v.push(cost("other", rest));
    }
    v
}

/// Runs the benchmark in the current rayon pool.
pub fn bench(case: Case, opts: BenchOptions) -> BenchReport {
    let rss0 = peak_rss();
    let name = case.name.clone();
    let mut sim = Simulation::new(case);
    let n = sim.particles();
    for _ in 0..2 {
        sim.evaluate();
    }
    let before = sim.phase_timers();
    let t0 = Instant::now();
    for _ in 0..opts.rhs {
        sim.evaluate();
    }
    let rhs_wall = t0.elapsed().as_secs_f64();
    let after = sim.phase_timers();
    let per_rhs = (n * opts.rhs.max(1)) as f64;
    let rhs_phases = phases(&after, &before, rhs_wall, per_rhs);

    sim.step_once();
    let before = sim.phase_timers();
    let evals0 = sim.rhs.evaluations;
    let t0 = Instant::now();
    for _ in 0..opts.steps {
        sim.step_once();
    }
    let step_wall = t0.elapsed().as_secs_f64();
    let per_step = (n * opts.steps.max(1)) as f64;
    let step_phases = phases(&sim.phase_timers(), &before, step_wall, per_step);
    let rss1 = peak_rss();
    BenchReport {
        case: name,
        particles: n,
        threads: rayon::current_num_threads(),
        rhs_evaluations: opts.rhs,
        rhs_us_per_particle: 1e6 * rhs_wall / per_rhs,
        rhs_phases,
        steps: opts.steps,
        step_us_per_particle: 1e6 * step_wall / per_step,
        rhs_per_step: (sim.rhs.evaluations - evals0) as f64 / opts.steps.max(1) as f64,
        step_phases,
        particle_steps_per_s: if step_wall > 0.0 { per_step / step_wall } else { 0.0 },
        bytes_per_particle: match (rss0, rss1) {
            (Some(a), Some(b)) => (b - a).max(0.0) / n as f64,
            _ => 0.0,
        },
    }
}

impl BenchReport {
    /// The report as a readable table.
    pub fn table(&self) -> String {
        let mut s =
            format!("asphodel bench: case `{}`, {} particles, {} threads\n\n", self.case, self.particles, self.threads);
        let block = |s: &mut String, title: String, total: f64, ph: &[PhaseCost]| {
            s.push_str(&format!("{title}\n  {:<16} {:>10.3} µs/particle\n", "total", total));
            for p in ph {
                s.push_str(&format!(
                    "  {:<16} {:>10.3} µs/particle  {:>5.1} %\n",
                    p.phase,
                    p.us_per_particle,
                    100.0 * p.share
                ));
            }
        };
        block(
            &mut s,
            format!("right-hand side ({} evaluations of the initial state)", self.rhs_evaluations),
            self.rhs_us_per_particle,
            &self.rhs_phases,
        );
        block(
            &mut s,
            format!("\ntime step ({} steps, {:.2} right-hand sides each)", self.steps, self.rhs_per_step),
            self.step_us_per_particle,
            &self.step_phases,
        );
        s.push_str(&format!("\nparticle-steps per second  {:.4e}\n", self.particle_steps_per_s));
        s.push_str(&format!(
            "memory per particle        {:.0} bytes (growth of the peak resident set)\n",
            self.bytes_per_particle
        ));
        s
    }
}
