//! A run gives the same numbers with 1 and 2 threads: rows are sorted, pair fluxes are computed
//! independently, gathers and reductions run in a fixed order.
mod common;
use asphodel::driver::Simulation;

fn run(threads: usize) -> asphodel::particles::State {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::new(common::tgv(&[
            "setup.perturbation=0.2",
            "resolution.dx=0.025",
        ]));
        for _ in 0..20 {
            sim.step_once();
        }
        sim.fluid.state.clone()
    })
}

#[test]
fn one_and_two_threads_bitwise_equal() {
    let a = run(1);
    let b = run(2);
    assert!(a == b, "states differ between 1 and 2 threads");
}
