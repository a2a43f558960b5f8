//! A run gives the same numbers with 1 and 2 threads: rows are sorted, pair fluxes are computed
//! independently, gathers and reductions run in a fixed order.
mod common;
use asphodel::simulation::Simulation;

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

/// The same with walls and a moving body (ghost values, wall pairs, the wall clip, body forces),
/// from t = 0.45 s, the start-up's steepest acceleration, where IIPS fires.
#[test]
fn moving_box_one_and_two_threads_bitwise_equal() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let path = common::case_path("moving_box.toml");
            let o = ["resolution.dx=0.1", "time.t_end=0.6"].map(String::from);
            let mut sim = Simulation::new(asphodel::case::Case::load(&path, &o).unwrap());
            let mut cd = Vec::new();
            while sim.t < 0.6 {
                sim.step_once();
                sim.evaluate();
                cd.push(sim.body_forces()[0].cd);
            }
            let act = sim.shifting.as_ref().unwrap().totals.activations;
            (sim.fluid.state.clone(), cd, act)
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.2 > 0, "IIPS never fired");
    assert!(a.0 == b.0 && a.1 == b.1, "moving box: states or C_D differ between 1 and 2 threads");
}

/// The same with inflow, outflow and the free surface (buffer rows, relayout, surface flags),
/// over the jet's first 0.02 s (the impact and IIPS-MLS activations; 20 buffer rows converted).
#[test]
fn jet_one_and_two_threads_bitwise_equal() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let path = common::case_path("impinging_jet.toml");
            let o = ["shifting.kind=iips-mls", "time.t_end=0.02"].map(String::from);
            let mut sim = Simulation::new(asphodel::case::Case::load(&path, &o).unwrap());
            while sim.t < 0.02 {
                sim.step_once();
            }
            let act = sim.shifting.as_ref().unwrap().totals.activations;
            (sim.fluid.state.clone(), sim.fluid.id.clone(), sim.rhs.aux.surface.clone(), act)
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.3 > 0, "IIPS never fired");
    assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2, "jet: states, ids or surface flags differ between 1 and 2 threads");
}
