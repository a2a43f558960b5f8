//! A run gives the same numbers with 1 and 2 threads: rows are sorted, pair fluxes are computed
//! independently, gathers and reductions run in a fixed order. And what an IIPS activation reuses
//! from the right-hand side gives the same bits as recomputing it.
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

fn vec2_bits(v: &[asphodel::Vec2]) -> Vec<u64> {
    v.iter().flat_map(|a| [a[0].to_bits(), a[1].to_bits()]).collect()
}

fn rate_bits(r: &asphodel::particles::Rates) -> Vec<u64> {
    let s = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
    [vec2_bits(&r.x), s(&r.vol), s(&r.mass), vec2_bits(&r.mom)].concat()
}

/// The work an IIPS activation takes from the right-hand side is the same to the bit as the work
/// it replaces: the evaluation after an activation reuses the pass's last prepare
/// (`evaluate_prepared`), and IIPS starts from the right-hand side's list, geometry and ∇C
/// (`Iips::solve` with a `Start`). Checked on Taylor–Green (periodic) and the jet (walls,
/// inflow, free surface), with ACS and with MLS, at the first activation.
#[test]
fn activation_reuse_equals_recomputation() {
    for (file, sets) in [
        ("taylor_green.toml", ["resolution.dx=0.05", "setup.perturbation=0.2"]),
        ("impinging_jet.toml", ["resolution.dx=0.2", "time.t_end=0.15"]),
    ] {
        for kind in ["iips-acs", "iips-mls"] {
            let k = format!("shifting.kind={kind}");
            let o: Vec<&str> = sets.iter().copied().chain([k.as_str()]).collect();
            let mut sim = Simulation::new(common::load(file, &o));
            let mut fired = false;
            for _ in 0..50 {
                if sim.evaluate_and_regularise().is_some() {
                    fired = true;
                    break;
                }
                let dt = sim.stable_dt();
                sim.advance(dt);
            }
            assert!(fired, "{file} {kind}: no activation in 50 steps");
            let reused = rate_bits(&sim.k0);
            sim.evaluate();
            assert!(rate_bits(&sim.k0) == reused, "{file} {kind}: the evaluation after the activation differs");

            // IIPS from the right-hand side's start against IIPS from scratch, on this state
            let sp = sim.shifting.as_ref().unwrap();
            let active = sp.unknowns().to_vec();
            let (mut params, kernel, dom) = (sp.iips.params, sim.rhs.kernel, sim.rhs.domain);
            // the state is regularised already: two outer iterations whatever its ∇C
            (params.stop, params.max_outer) = (0.0, 2);
            let st = sim.fluid.state.clone();
            let mut a = asphodel::shifting::iips::Iips::new(params, kernel);
            let mut b = asphodel::shifting::iips::Iips::new(params, kernel);
            let mut fresh = asphodel::neighbors::NeighborSearch::default();
            let (shift_b, rep_b) = b.solve(
                &mut fresh,
                &st.x,
                &st.vol,
                &active,
                &dom,
                false,
                None,
                &asphodel::shifting::across::OneProcess,
            );
            let (search, nl, geo, aux) = sim.rhs.prepared_parts();
            let start = asphodel::shifting::iips::Start { nl, geo, grad_c: &aux.grad_c };
            let (shift_a, rep_a) = a.solve(
                search,
                &st.x,
                &st.vol,
                &active,
                &dom,
                false,
                Some(start),
                &asphodel::shifting::across::OneProcess,
            );
            assert!(rep_a.outer == 2 && (rep_a.outer, rep_a.inner) == (rep_b.outer, rep_b.inner), "{file} {kind}");
            assert!(vec2_bits(&shift_a) == vec2_bits(&shift_b), "{file} {kind}: IIPS from the start differs");
        }
    }
}

/// The right-hand side's list is filtered once for several stages with a slack and holds pairs
/// beyond the support, which add exact zeros (`semidiscretization::LOOSE_SLACK`): runs with it are
/// the runs with the exact list at every stage, to the bit, through IIPS activations (which make
/// the list exact first), walls, a moving body, inflow and a free surface.
#[test]
fn loose_neighbour_list_is_the_exact_one_to_the_bit() {
    for (file, sets, steps) in [
        ("taylor_green.toml", vec!["resolution.dx=0.05", "setup.perturbation=0.2", "shifting.kind=iips-mls"], 60),
        ("moving_box.toml", vec!["resolution.dx=0.1", "shifting.kind=iips-acs"], 300),
        ("impinging_jet.toml", vec!["resolution.dx=0.2", "shifting.kind=iips-mls"], 120),
    ] {
        let mut loose = Simulation::new(common::load(file, &sets));
        let mut exact = Simulation::new(common::load(file, &sets));
        exact.rhs.loose_slack = 0.0;
        let mut wider = 0;
        for step in 0..steps {
            loose.step_once();
            exact.step_once();
            let (a, b) = (&loose.fluid.state, &exact.fluid.state);
            assert!(
                vec2_bits(&a.x) == vec2_bits(&b.x) && vec2_bits(&a.mom) == vec2_bits(&b.mom),
                "{file}: step {step} differs"
            );
            assert!(rate_bits(&loose.k0) == rate_bits(&exact.k0), "{file}: rates of step {step} differ");
            wider += (loose.rhs.neighbors().pairs.len() > exact.rhs.neighbors().pairs.len()) as usize;
        }
        let (a, b) = (&loose.fluid.state, &exact.fluid.state);
        let f = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(f(&a.vol) == f(&b.vol) && f(&a.mass) == f(&b.mass), "{file}: volumes or masses differ");
        assert!(loose.shifting.as_ref().unwrap().totals.activations > 0, "{file}: no IIPS activation");
        // the loose list held pairs beyond the support at most steps, so the comparison tested it
        assert!(wider > steps / 2, "{file}: the loose list was wider at only {wider} of {steps} steps");
    }
}

/// The flux pass goes by blocks of rows and stores only the pairs that leave their block
/// (`semidiscretization::flux_blocks`): any block length gives the same bits, a block of one row
/// being the pass that stores every pair's flux and then gathers row by row. Through walls, a
/// moving body, inflow, the free surface and IIPS activations.
#[test]
fn flux_pass_blocks_of_any_length_are_the_same_to_the_bit() {
    for (file, sets, steps) in [
        ("taylor_green.toml", vec!["resolution.dx=0.05", "setup.perturbation=0.2", "shifting.kind=iips-mls"], 30),
        ("moving_box.toml", vec!["resolution.dx=0.1", "shifting.kind=iips-acs"], 150),
        ("impinging_jet.toml", vec!["resolution.dx=0.2", "shifting.kind=iips-mls"], 60),
    ] {
        let mut sims: Vec<_> = [Some(1), Some(13), Some(128), None]
            .into_iter()
            .map(|b| {
                let mut s = Simulation::new(common::load(file, &sets));
                s.rhs.flux_block = b;
                s
            })
            .collect();
        for step in 0..steps {
            for s in sims.iter_mut() {
                s.step_once();
            }
            let (a, rest) = sims.split_first().unwrap();
            for (k, b) in rest.iter().enumerate() {
                assert!(rate_bits(&a.k0) == rate_bits(&b.k0), "{file}: rates of step {step} differ (block {k})");
                let (x, y) = (&a.fluid.state, &b.fluid.state);
                assert!(x == y, "{file}: step {step} differs (block {k})");
            }
        }
        assert!(sims[0].shifting.as_ref().unwrap().totals.activations > 0, "{file}: no IIPS activation");
    }
}
