//! Cross-check against the numpy prototype of the specification
//! (shared/reference/tgv_ale_prototype.py, via scripts/prototype_reference.py, stored in
//! tests/data/prototype_tgv.json with its meta block): one right-hand side at t = 0 and the state
//! after 10 steps of TGV at Δ = 0.05, explicit shifting, van Leer.
mod common;
use asphodel::simulation::Simulation;
use serde_json::Value;

fn data() -> Value {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/prototype_tgv.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn arr1(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}
fn arr2(v: &Value) -> Vec<[f64; 2]> {
    v.as_array().unwrap().iter().map(|x| [x[0].as_f64().unwrap(), x[1].as_f64().unwrap()]).collect()
}

/// max |a − b| / max(max |b|, floor)
fn rel_floor(a: impl Iterator<Item = f64>, b: impl Iterator<Item = f64> + Clone, floor: f64) -> f64 {
    let scale = b.clone().map(f64::abs).fold(floor, f64::max);
    a.zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

/// max |a − b| / max |b|
fn rel(a: impl Iterator<Item = f64>, b: impl Iterator<Item = f64> + Clone) -> f64 {
    let scale = b.clone().map(f64::abs).fold(0.0, f64::max);
    a.zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

fn compare(diss: &str, key: &str, tol_rhs: f64, tol_state: f64) {
    let d = &data()[key];
    let sim_case = common::tgv(&[&format!("riemann.dissipation=\"{diss}\"")]);
    let mut sim = Simulation::new(sim_case);
    sim.evaluate();
    let r = &d["rhs0"];
    let e_m = rel(sim.k0.mass.iter().copied(), arr1(&r["dmass"]).into_iter());
    // dω/dt = ω ∇·v0 is round-off (1e-16) on the initial lattice, where the field is discretely
    // divergence-free: compare against its natural scale ω·2πU/L instead of its own size.
    let floor = 0.05 * 0.05 * 2.0 * std::f64::consts::PI;
    let e_v = rel_floor(sim.k0.vol.iter().copied(), arr1(&r["dvol"]).into_iter(), floor);
    let dq = arr2(&r["dmom"]);
    let e_q = rel(sim.k0.mom.iter().flat_map(|q| [q[0], q[1]]), dq.iter().flat_map(|q| q.iter().copied()));
    eprintln!("{diss}: rhs rel. diff: mass {e_m:.2e}, vol {e_v:.2e}, mom {e_q:.2e}");
    assert!(e_m < tol_rhs && e_v < tol_rhs && e_q < tol_rhs);

    let a = &d["after10"];
    let dts = arr1(&a["dt"]);
    let mut sim = Simulation::new(common::tgv(&[&format!("riemann.dissipation=\"{diss}\"")]));
    for &dt_ref in &dts {
        sim.evaluate();
        let dt = sim.stable_dt();
        assert!((dt / dt_ref - 1.0).abs() < tol_state, "dt {dt} vs {dt_ref}");
        sim.advance(dt);
    }
    let s = &sim.fluid.state;
    let mom = arr2(&a["mom"]);
    let e_q = rel(s.mom.iter().flat_map(|q| [q[0], q[1]]), mom.iter().flat_map(|q| q.iter().copied()));
    let e_m = rel(s.mass.iter().copied(), arr1(&a["mass"]).into_iter());
    let e_v = rel(s.vol.iter().copied(), arr1(&a["vol"]).into_iter());
    let x = arr2(&a["x"]);
    let e_x =
        s.x.iter().zip(&x).map(|(p, q)| ((p[0] - q[0]).abs()).max((p[1] - q[1]).abs())).fold(0.0, f64::max) / 0.05;
    eprintln!("{diss}: after 10 steps: mom {e_q:.2e}, mass {e_m:.2e}, vol {e_v:.2e}, x/dx {e_x:.2e}");
    assert!(e_q < tol_state && e_m < tol_state && e_v < tol_state && e_x < tol_state);
}

/// The plain acoustic form is the same formula in both codes: agreement to round-off (1e-10
/// relative allows for a different summation order over ~25 pairs and 10 steps).
#[test]
fn full_dissipation_matches_prototype() {
    compare("full", "full", 1e-10, 1e-10);
}

/// The limited form differs by construction: the prototype uses the equal-impedance expression
/// ½(p_L + p_R) + ½ρ̄β(u_L − u_R) of (S-6b'), asphodel the impedance-weighted one
/// (Z_R p_L + Z_L p_R + Z_L Z_R (β/c̄)(u_L − u_R))/(Z_L + Z_R). The two differ by
/// (Z_R − Z_L)(p_L − p_R)/(2(Z_L + Z_R)) ~ 4(Δρ/ρ)Δp/4 per pair, measured at 1.1e-4 of the
/// largest momentum rate and 1.1e-6 of the mass rate. 1e-3 bounds that with margin; a sign or
/// factor error in any term would show at O(1).
#[test]
fn limited_dissipation_matches_prototype() {
    compare("limited", "zhang", 1e-3, 1e-3);
}
