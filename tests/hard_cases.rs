//! Hard cases stay numerically stable (TGV at Δ/L = 0.05 pushed in one direction at a time),
//! each with explicit shifting and with IIPS-ACS. Every case is the shipped case plus the
//! overrides listed, so a user can repeat it with `asphodel run cases/taylor_green.toml --set …`.
mod common;
use asphodel::driver::Simulation;

struct Stats {
    max_density_deviation: f64,
    /// Largest relative increase of the kinetic energy from one step to the next.
    max_ke_rise: f64,
    mass_drift: f64,
    worst_after_first: f64,
    threshold: f64,
    activations: u64,
}

fn run(overrides: &[&str], kind: &str) -> Stats {
    let k = format!("shifting.kind={kind}");
    let mut o = overrides.to_vec();
    o.push(&k);
    let case = common::tgv(&o);
    let t_end = case.t_end;
    let threshold = case.iips.map(|p| p.0.threshold).unwrap_or(f64::INFINITY);
    let mut sim = Simulation::new(case);
    let m0: f64 = sim.fluid.state.mass.iter().sum();
    let mut st = Stats {
        max_density_deviation: 0.0,
        max_ke_rise: f64::NEG_INFINITY,
        mass_drift: 0.0,
        worst_after_first: 0.0,
        threshold,
        activations: 0,
    };
    let mut ke_prev = f64::INFINITY;
    let mut fired = false;
    loop {
        fired |= sim.evaluate_and_regularise().is_some();
        assert!(sim.check().is_none(), "{o:?}: guard tripped at step {}: {:?}", sim.step, sim.check());
        let r = sim.reduce();
        st.max_density_deviation = st.max_density_deviation.max(r.max_density_deviation);
        if ke_prev.is_finite() {
            st.max_ke_rise = st.max_ke_rise.max((r.kinetic_energy - ke_prev) / ke_prev);
        }
        ke_prev = r.kinetic_energy;
        if fired {
            st.worst_after_first = st.worst_after_first.max(r.h_linf_grad_c);
        }
        if sim.t >= t_end - 1e-12 {
            break;
        }
        let dt = sim.stable_dt().min(t_end - sim.t);
        sim.advance(dt);
    }
    let m1: f64 = sim.fluid.state.mass.iter().sum();
    st.mass_drift = ((m1 - m0) / m0).abs();
    st.activations = sim.shifting.as_ref().map(|s| s.totals.activations).unwrap_or(0);
    eprintln!(
        "{o:?}: max |ρ/ρ0−1| {:.3e}, max KE rise {:.2e}, mass drift {:.1e}, iips {} activations, worst h·L∞(∇C) after first {:.2e}",
        st.max_density_deviation, st.max_ke_rise, st.mass_drift, st.activations, st.worst_after_first
    );
    st
}

/// The assertions shared by every hard case. Bounds:
/// * density: the TGV pressure amplitude is ρU²/2 at most, i.e. |ρ/ρ0 − 1| ≈ ½Ma² (0.5 % at
///   Ma 0.1, 2 % at Ma 0.2) plus acoustic transients from a disturbed start; `band` is stated per
///   case, a few times that estimate.
/// * kinetic energy never increases: every term is dissipative or conservative; the measured
///   step-to-step rises are round-off (< 1e-12 relative) except where noted, so 1e-9 allows
///   only round-off.
/// * IIPS-ACS: mass conserved pairwise (1e-12), and h·L∞(∇C) at or below the trigger after the
///   first activation.
fn assert_stable(st: &Stats, kind: &str, band: f64) {
    assert!(st.max_density_deviation < band, "max |ρ/ρ0 − 1| = {} ≥ {band}", st.max_density_deviation);
    assert!(st.max_ke_rise < 1e-9, "kinetic energy rose by {} in one step", st.max_ke_rise);
    if kind == "iips-acs" {
        assert!(st.mass_drift < 1e-12, "mass drift {}", st.mass_drift);
        assert!(st.activations > 0);
        assert!(st.worst_after_first <= st.threshold, "h·L∞(∇C) = {} after the first activation", st.worst_after_first);
    }
}

const KINDS: [&str; 2] = ["explicit", "iips-acs"];

/// 25 % random lattice perturbation: strong initial ∇C (h·L∞ ≈ 0.3) and acoustic transients.
#[test]
fn perturbed_lattice() {
    for kind in KINDS {
        let st = run(&["setup.perturbation=0.25", "time.t_end=0.5"], kind);
        assert_stable(&st, kind, 0.05);
    }
}

/// Re = 1000: ten times less viscosity, so less damping of the particle noise.
#[test]
fn high_reynolds() {
    for kind in KINDS {
        let st = run(&["fluid.nu=0.001", "time.t_end=1.0"], kind);
        assert_stable(&st, kind, 0.02);
    }
}

/// h/Δ = 1.2: the smallest support in use (≈ 18 neighbours), the least robust gradients.
#[test]
fn small_support() {
    for kind in KINDS {
        let st = run(&["resolution.h_over_dx=1.2", "time.t_end=1.0"], kind);
        assert_stable(&st, kind, 0.02);
    }
}

/// c0 = 5 m/s, Ma = 0.2: four times the density variation.
#[test]
fn high_mach() {
    for kind in KINDS {
        let st = run(&["fluid.c0=5.0", "time.t_end=1.0"], kind);
        assert_stable(&st, kind, 0.06);
    }
}

/// To t = 5 s (the vortex decays to 2 % of its energy): long-time drift.
#[test]
fn long_run() {
    for kind in KINDS {
        let st = run(&["time.t_end=5.0"], kind);
        assert_stable(&st, kind, 0.02);
    }
}
