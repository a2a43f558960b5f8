//! A run gives the same numbers with 1 and 2 threads: rows are sorted, pair fluxes are computed
//! independently, gathers and reductions run in a fixed order.
mod common;
use asphodel::driver::Simulation;

fn run(threads: usize, kind: &str) -> asphodel::particles::State {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let k = format!("shifting.kind={kind}");
        let mut sim = Simulation::new(common::tgv(&["setup.perturbation=0.2", "resolution.dx=0.025", &k]));
        for _ in 0..20 {
            sim.step_once();
        }
        sim.fluid.state.clone()
    })
}

#[test]
fn one_and_two_threads_bitwise_equal() {
    // With IIPS the perturbed start triggers it at once, so assembly, the inner solves, ACS and
    // MLS are all exercised.
    for kind in ["explicit", "iips-acs", "iips-mls"] {
        let a = run(1, kind);
        let b = run(2, kind);
        assert!(a == b, "{kind}: states differ between 1 and 2 threads");
    }
}
