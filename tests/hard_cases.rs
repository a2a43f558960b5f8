//! Hard cases stay numerically stable (TGV at Δ/L = 0.05 pushed in one direction at a time),
//! each with explicit shifting and with IIPS-ACS. Every case is the shipped case plus the
//! overrides listed, so a user can repeat it with `asphodel run cases/taylor_green.toml --set …`.
mod common;
use asphodel::simulation::Simulation;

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

/// Bounds of one hard case, stated beside the measured values (2026-12-13, this implementation;
/// `cargo test --release --test hard_cases -- --nocapture` prints them).
struct Bounds {
    /// max |ρ/ρ0 − 1|. The physical density variation of the TGV is ½Ma² (0.5 % at Ma 0.1, 2 % at
    /// Ma 0.2); a disturbed start, a small support or IIPS moves add noise on top. The bounds are
    /// the measured values with about 50 % margin: they catch a blow-up (the guard trips at 50 %)
    /// or a regression long before it matters.
    density: f64,
    /// Largest step-to-step relative rise of the kinetic energy. Every term of the semi-discrete
    /// scheme is conservative or dissipative, and explicit shifting at h/Δ ≥ 1.5 measured no rise
    /// at all (1e-9 allows only round-off); the ACS remap (S-14) is conservative for m and q but
    /// not monotone for Σ q²/2m (measured rises up to 1.3e-3 at one activation), and at h/Δ = 1.2
    /// particle noise makes the energy jitter (6.5e-3).
    ke_rise: f64,
    /// h·L∞(∇C) after the first activation, in units of the threshold: IIPS brings it below the
    /// stop level, but the ACS volume line re-creates some ∇C, which up to `max_rounds` further
    /// IIPS rounds remove; from strongly disturbed starts some steps stay above.
    grad_c: f64,
}

fn assert_stable(st: &Stats, kind: &str, b: &Bounds) {
    assert!(st.max_density_deviation < b.density, "max |ρ/ρ0 − 1| = {} ≥ {}", st.max_density_deviation, b.density);
    assert!(st.max_ke_rise < b.ke_rise, "kinetic energy rose by {} in one step (bound {})", st.max_ke_rise, b.ke_rise);
    if kind == "iips-acs" {
        // ACS moves mass between pairs antisymmetrically: round-off only.
        assert!(st.mass_drift < 1e-12, "mass drift {}", st.mass_drift);
        assert!(st.activations > 0);
        assert!(
            st.worst_after_first <= b.grad_c * st.threshold,
            "h·L∞(∇C) = {} after the first activation (bound {} × threshold)",
            st.worst_after_first,
            b.grad_c
        );
    }
}

/// 25 % random lattice perturbation: strong initial ∇C (h·L∞ ≈ 0.3) and acoustic transients.
/// Measured: explicit 1.16 %, no KE rise; iips-acs 5.08 %, no KE rise, ∇C ≤ 3.9 × threshold.
#[test]
fn perturbed_lattice() {
    let st = run(&["setup.perturbation=0.25", "time.t_end=0.5"], "explicit");
    assert_stable(&st, "explicit", &Bounds { density: 0.02, ke_rise: 1e-9, grad_c: 1.0 });
    let st = run(&["setup.perturbation=0.25", "time.t_end=0.5"], "iips-acs");
    assert_stable(&st, "iips-acs", &Bounds { density: 0.08, ke_rise: 1e-9, grad_c: 6.0 });
}

/// Re = 1000: ten times less viscosity, so less damping of the particle noise.
/// Measured: explicit 1.86 %, no KE rise; iips-acs 0.94 %, KE rise 1.3e-3, ∇C ≤ 1.0 × threshold.
#[test]
fn high_reynolds() {
    let st = run(&["fluid.nu=0.001", "time.t_end=1.0"], "explicit");
    assert_stable(&st, "explicit", &Bounds { density: 0.03, ke_rise: 1e-9, grad_c: 1.0 });
    let st = run(&["fluid.nu=0.001", "time.t_end=1.0"], "iips-acs");
    assert_stable(&st, "iips-acs", &Bounds { density: 0.015, ke_rise: 2e-3, grad_c: 1.5 });
}

/// h/Δ = 1.2: the smallest support in use (≈ 18 neighbours), the least robust gradients.
/// Measured: explicit 5.02 %, KE rise 6.5e-3 (particle noise: l2_vx 0.12); iips-acs 0.68 %, no
/// KE rise, ∇C ≤ 1.59 × threshold — IIPS keeps this case clean where explicit shifting does not.
#[test]
fn small_support() {
    let st = run(&["resolution.h_over_dx=1.2", "time.t_end=1.0"], "explicit");
    assert_stable(&st, "explicit", &Bounds { density: 0.08, ke_rise: 1e-2, grad_c: 1.0 });
    let st = run(&["resolution.h_over_dx=1.2", "time.t_end=1.0"], "iips-acs");
    assert_stable(&st, "iips-acs", &Bounds { density: 0.012, ke_rise: 2e-3, grad_c: 2.5 });
}

/// c0 = 5 m/s, Ma = 0.2: four times the density variation.
/// Measured: explicit 2.84 %, no KE rise; iips-acs 2.02 %, no KE rise, ∇C ≤ 1.0 × threshold.
#[test]
fn high_mach() {
    let st = run(&["fluid.c0=5.0", "time.t_end=1.0"], "explicit");
    assert_stable(&st, "explicit", &Bounds { density: 0.045, ke_rise: 1e-9, grad_c: 1.0 });
    let st = run(&["fluid.c0=5.0", "time.t_end=1.0"], "iips-acs");
    assert_stable(&st, "iips-acs", &Bounds { density: 0.035, ke_rise: 2e-3, grad_c: 1.5 });
}

/// To t = 5 s (the vortex decays to 2 % of its energy): long-time drift.
/// Measured: explicit 1.67 %, no KE rise; iips-acs 0.49 %, no KE rise, mass drift 6.6e-14,
/// ∇C ≤ 1.0 × threshold over 546 activations.
#[test]
fn long_run() {
    let st = run(&["time.t_end=5.0"], "explicit");
    assert_stable(&st, "explicit", &Bounds { density: 0.025, ke_rise: 1e-9, grad_c: 1.0 });
    let st = run(&["time.t_end=5.0"], "iips-acs");
    assert_stable(&st, "iips-acs", &Bounds { density: 0.01, ke_rise: 2e-3, grad_c: 1.5 });
}
