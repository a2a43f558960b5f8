//! Total mass and momentum are conserved to round-off: every pair flux is computed once and
//! gathered with opposite signs (method.md §2.3).
mod common;
use asphodel::simulation::Simulation;

fn totals(sim: &Simulation) -> (f64, [f64; 2], f64) {
    let s = &sim.fluid.state;
    let m: f64 = s.mass.iter().sum();
    let qx: f64 = s.mom.iter().map(|q| q[0]).sum();
    let qy: f64 = s.mom.iter().map(|q| q[1]).sum();
    let qabs: f64 = s.mom.iter().map(|q| q.norm()).sum();
    (m, [qx, qy], qabs)
}

/// 100 steps on a randomly perturbed (25 % of Δ) periodic cloud, for each Riemann solver and
/// reconstruction. Bound 1e-12 relative: 100 steps × 3 stages of sums over ~50 pair terms each
/// accumulate ~1e-14; 1e-12 leaves room and still catches any non-antisymmetric term (which
/// would show at the 1e-4 level of the fluxes themselves).
#[test]
fn mass_and_momentum_conserved_on_random_cloud() {
    for extra in [
        &[][..],
        &["riemann.dissipation=\"full\"", "reconstruction.limiter=\"minmod\""][..],
        &["riemann.solver=\"exact\"", "reconstruction.scheme=\"first-order\"", "shifting.kind=\"none\""][..],
    ] {
        let mut o = vec!["setup.perturbation=0.25", "setup.seed=42", "time.t_end=1.0"];
        o.extend_from_slice(extra);
        let mut sim = Simulation::new(common::tgv(&o));
        let (m0, q0, qabs0) = totals(&sim);
        for _ in 0..100 {
            sim.step_once();
        }
        let (m1, q1, _) = totals(&sim);
        assert!(((m1 - m0) / m0).abs() < 1e-12, "{extra:?}: mass drift {}", (m1 - m0) / m0);
        for a in 0..2 {
            assert!(((q1[a] - q0[a]) / qabs0).abs() < 1e-12, "{extra:?}: momentum drift {}", (q1[a] - q0[a]) / qabs0);
        }
        assert!(sim.fluid.state.x.iter().all(|x| x.iter().all(|v| v.is_finite())));
    }
}
