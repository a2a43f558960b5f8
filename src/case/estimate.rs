//! What a validated case will cost, estimated from its values alone (no particles are built):
//! particles, time steps, snapshots, memory and disk. `check` prints it; validation refuses a case
//! whose estimate passes one of the limits below, so that a mistyped exponent is an input error
//! and not a job that never ends or a machine that runs out of memory.

use super::{Case, Setup};

/// Most time steps a case may ask for (about a day at 10⁴ particles on two cores).
pub const MAX_STEPS: f64 = 1e8;
/// Most snapshots a case may ask for.
pub const MAX_SNAPSHOTS: f64 = 1e5;
/// Most disk a case's output may take [MB] (1 TB).
pub const MAX_DISK_MB: f64 = 1e6;

/// Memory of one particle [B]: the state and its Runge–Kutta copies, the auxiliary fields and
/// gradients, the packed records of the flux and gradient passes and their running sums
/// (≈ 1 080 B), and ≈ 46 B per neighbour for the neighbour lists and pair data. Measured on
/// Taylor–Green (h/Δ = 2, ≈ 64 neighbours in the estimate's count): 4.22 kB per particle at
/// 102 400 particles (`asphodel bench`, the growth of the peak resident set; the right-hand side's
/// list reaches 1.04 × 2h, see crate::semidiscretization); this gives 4.0 kB.
const BYTES_PER_PARTICLE: f64 = 1080.0;
const BYTES_PER_NEIGHBOUR: f64 = 46.0;
/// A free-surface case's kernel value per pair on top of that (8 B per pair).
const FREE_SURFACE_BYTES_PER_NEIGHBOUR: f64 = 4.0;
/// The IIPS matrix and Krylov vectors on top of that (2×2 blocks per pair).
const IIPS_MEMORY_FACTOR: f64 = 1.3;
/// The process itself (binary, libraries, thread stacks) [B].
const BASE_BYTES: f64 = 20e6;

/// The estimate of a run (see the module doc).
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    /// Particles at t = 0 (fluid, inlet buffer, walls).
    pub particles: f64,
    /// The most particles the run may hold (the jet fills with inflow; the other cases keep
    /// their count).
    pub peak_particles: f64,
    /// The initial stable time step, min(cfl·h/c0, h²/(8ν)) [s] (method.md (S-10) with the speed
    /// of sound as the signal speed and no acceleration bound).
    pub dt: f64,
    /// Whether the viscous limit h²/(8ν) sets `dt`.
    pub viscous_dt: bool,
    /// Steps: t_end/dt, plus one per output time (a step is shortened to land on each).
    pub steps: f64,
    pub snapshots: f64,
    pub memory_mb: f64,
    pub disk_mb: f64,
}

/// The estimate of `case`.
pub fn estimate(case: &Case) -> Estimate {
    let (dx, h) = (case.dx, case.h);
    let particles = match &case.setup {
        Setup::TaylorGreen { field, .. } => (field.length / dx).round().powi(2),
        // the lattice of the tank and its walls, less the empty part above the fill height
        Setup::Tank(t) => t.count(dx) - (t.size[0] / dx).round() * ((t.size[1] - t.fill_height) / dx).round(),
        Setup::Jet(j) => j.count(dx),
    };
    let peak_particles = match &case.setup {
        Setup::Jet(j) => {
            // what enters through the inlet, at most what fills the domain's box
            let inflow = 2.0 * j.half_width * j.velocity * case.t_end / (dx * dx);
            let (lo, hi) = j.bounds(dx);
            let full = (hi - lo).product() / (dx * dx);
            particles + inflow.min(full)
        }
        _ => particles,
    };
    let f = &case.material;
    let dt_acoustic = case.cfl * h / f.c0;
    let dt_viscous = if f.nu > 0.0 { 0.125 * h * h / f.nu } else { f64::INFINITY };
    let (dt, viscous_dt) = (dt_acoustic.min(dt_viscous), dt_viscous < dt_acoustic);
    let snapshots = snapshot_count(case.t_end, case.output_dt);
    let steps = (case.t_end / dt).ceil() + snapshots - 1.0;
    let neighbours = std::f64::consts::PI * (2.0 * h / dx + 0.5).powi(2);
    let per_neighbour =
        BYTES_PER_NEIGHBOUR + if case.free_surface.is_some() { FREE_SURFACE_BYTES_PER_NEIGHBOUR } else { 0.0 };
    let per_particle =
        (BYTES_PER_PARTICLE + per_neighbour * neighbours) * if case.iips.is_some() { IIPS_MEMORY_FACTOR } else { 1.0 };
    let memory_mb = (BASE_BYTES + peak_particles * per_particle) / 1e6;
    let bodies = match &case.setup {
        Setup::Tank(t) => t.bodies.len() as f64,
        _ => 0.0,
    };
    let stagnation = if matches!(case.setup, Setup::Jet(_)) { 1.0 } else { 0.0 };
    // CSV rows: diagnostics (≈ 200 B), forces (≈ 200 B per body), stagnation (≈ 50 B)
    let logs = steps * (200.0 / case.diagnostics_every as f64 + 200.0 * bodies + 50.0 * stagnation);
    let disk_mb = (snapshots * peak_particles * crate::output::snapshot::bytes_per_row() as f64 + logs) / 1e6;
    Estimate { particles, peak_particles, dt, viscous_dt, steps, snapshots, memory_mb, disk_mb }
}

/// Output times k·output.dt < t_end, and t_end itself (as the driver writes them).
pub fn snapshot_count(t_end: f64, output_dt: f64) -> f64 {
    let k = t_end / output_dt;
    if !k.is_finite() {
        return f64::INFINITY;
    }
    (k - 1e-12 * k.max(1.0)).ceil() + 1.0
}

/// Total memory of this machine [MB], from /proc/meminfo (None where it cannot be read).
pub fn machine_memory_mb() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0 / 1e6)
}

/// Which limit an estimate passes, as (key, value, why); `None` when the case is within them.
/// The key named is the one a user most likely mistyped: the CFL number or the viscosity for a
/// tiny time step, the output interval for too many snapshots, the resolution for memory.
pub fn refusal(case: &Case, e: &Estimate) -> Option<(&'static str, String, String)> {
    let f = &case.material;
    if !(e.snapshots <= MAX_SNAPSHOTS) {
        return Some((
            "output.dt",
            num(case.output_dt),
            format!(
                "gives {:.3e} snapshots over time.t_end = {} s; at most {MAX_SNAPSHOTS:.0e} are allowed",
                e.snapshots, case.t_end
            ),
        ));
    }
    if !(e.steps <= MAX_STEPS) {
        let why = format!(
            "gives ≈ {:.3e} time steps (dt ≈ {:.3e} s over time.t_end = {} s); at most {MAX_STEPS:.0e} are allowed",
            e.steps, e.dt, case.t_end
        );
        return Some(if case.cfl < 0.01 {
            ("time.cfl", num(case.cfl), why)
        } else if e.viscous_dt {
            ("fluid.nu", num(f.nu), format!("{why} (the viscous limit h²/(8ν) sets dt)"))
        } else {
            ("time.t_end", num(case.t_end), why)
        });
    }
    if let Some(total) = machine_memory_mb() {
        if e.memory_mb > total {
            return Some((
                "resolution.dx",
                num(case.dx),
                format!(
                    "needs ≈ {:.0} MB of memory for ≈ {:.3e} particles; this machine has {total:.0} MB",
                    e.memory_mb, e.peak_particles
                ),
            ));
        }
    }
    if e.disk_mb > MAX_DISK_MB {
        return Some((
            "output.dt",
            num(case.output_dt),
            format!(
                "writes ≈ {:.3e} MB ({:.0} snapshots of ≈ {:.3e} particles); at most {MAX_DISK_MB:.0e} MB are allowed",
                e.disk_mb, e.snapshots, e.peak_particles
            ),
        ));
    }
    None
}

/// A value as a user reads it: plain where short, in scientific notation where tiny or huge.
fn num(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}
