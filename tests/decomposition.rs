//! The domain decomposition (src/decomposition.rs) against the serial run: K ranks stepped in
//! one process, each holding its slab and a halo deep enough for a whole step, must advance the
//! state exactly as the serial run does — the same Δt at every step and the same positions,
//! volumes, masses and momenta to the bit — because every owned row reads the same rows in the
//! same order. The tolerance is zero: any difference means a rank read something the serial run
//! did not (a truncated halo) or summed in another order. A halo one stage too thin must break
//! the agreement, which shows that the comparison can fail and that the depth is needed.
mod common;
use asphodel::decomposition::{fluid_of, halo_depth, Blocks, Decomposed, Exchange};
use asphodel::kernel::Kernel;
use asphodel::particles::Fluid;
use asphodel::simulation::Simulation;

/// Taylor–Green at Δ/L = 0.00625 (25 600 particles; the support is 0.025 L, the halo 0.16 L
/// deep, so 3 or 4 ranks each hold 57–65 % of the particles), explicit shifting.
fn case() -> asphodel::case::Case {
    common::tgv(&["resolution.dx=0.00625", "shifting.kind=explicit"])
}

fn bits(f: &Fluid) -> Vec<u64> {
    let s = &f.state;
    let mut v = Vec::new();
    for i in 0..s.len() {
        v.push(f.id[i]);
        v.extend([s.x[i][0], s.x[i][1], s.vol[i], s.mass[i], s.mom[i][0], s.mom[i][1]].map(f64::to_bits));
    }
    v
}

/// The moving square at Δ/L = 0.1, explicit shifting, with `extra` overrides, stepped to
/// t ≈ 0.45 s, when the square moves at 0.3 U and accelerates.
fn square_at_045(extra: &[&str]) -> Simulation {
    let sets = [&["resolution.dx=0.1", "shifting.kind=explicit"][..], extra].concat();
    let mut s = Simulation::new(common::load("moving_box.toml", &sets));
    while s.t < 0.45 {
        s.step_once();
    }
    s
}

/// 2 and 3 ranks split from `started()` follow the serial run to the bit for `steps` steps,
/// each holding less than 90 % of the fluid; a halo of 2R × (stages − 1) differs within 4.
fn agrees_on_ranks(started: impl Fn() -> Simulation, what: &str, steps: usize) {
    for k in [2, 3] {
        let (diff, held, _, _) = compare_from(started(), k, steps, false, 1.1);
        assert_eq!(diff, None, "{what}, {k} ranks: the state differs from the serial run after step {diff:?}");
        assert!(held < k as f64 * 0.9, "{what}, {k} ranks hold {held:.2} × the fluid: the test would be vacuous");
    }
    let (diff, _, _, _) = compare_from(started(), 3, 4, true, 1.1);
    assert!(diff.is_some(), "{what}: a halo of 2R × (stages − 1) still agreed");
}

/// Steps the serial run and the decomposed one side by side; returns the step after which the
/// free fluid states first differ (None if never), the largest held-over-owned ratio and the
/// number of rebalances. With open boundaries every rank's inlet buffer and counters must be
/// the serial run's too.
fn compare(k: usize, steps: usize, thinner: bool, max_imbalance: f64) -> (Option<usize>, f64, usize, usize) {
    compare_from(Simulation::new(case()), k, steps, thinner, max_imbalance)
}

/// [`compare`] from the state of `serial`.
fn compare_from(
    mut serial: Simulation,
    k: usize,
    steps: usize,
    thinner: bool,
    max_imbalance: f64,
) -> (Option<usize>, f64, usize, usize) {
    let mut d = Decomposed::split(&serial, k).unwrap();
    d.max_imbalance = max_imbalance;
    if thinner {
        let c = &d.ranks[0].sim.case;
        let support = d.ranks[0].sim.rhs.kernel.support();
        // from the first exchange on (the first step's rows were cut with the full depth)
        d.depth = halo_depth(support, 2, c.integrator.stages() - 1, 2.0 * c.cfl * c.h, Exchange::PerStep);
    }
    let mut held: f64 = 0.0;
    for n in 1..=steps {
        let dt = serial.step_once();
        let dt_k = d.step();
        held = held.max(d.held_over_owned());
        let rows = |s: &Simulation, r: std::ops::Range<usize>| bits(&s.fluid.select(&r.collect::<Vec<_>>()));
        let free = serial.n_free();
        let inlet =
            |s: &Simulation| (rows(s, s.layout().buffer()), s.open.as_ref().map(|o| o.to_snapshot().map(f64::to_bits)));
        if dt.to_bits() != dt_k.to_bits()
            || rows(&serial, 0..free) != bits(&fluid_of(&d.gather()))
            || d.ranks.iter().any(|r| inlet(&r.sim) != inlet(&serial))
        {
            return (Some(n), held, d.rebalances, d.activations);
        }
    }
    (None, held, d.rebalances, d.activations)
}

#[test]
fn ranks_advance_the_serial_state_to_the_bit() {
    for k in [3, 4] {
        let (diff, held, _, _) = compare(k, 5, false, 1.1);
        assert_eq!(diff, None, "{k} ranks: the state differs from the serial run after step {diff:?}");
        // each rank holds less than everything, so the halo's edge is inside the box
        assert!(held < k as f64 * 0.9, "{k} ranks hold {held:.2} × the particles: the test would be vacuous");
    }
    // cutting the blocks again at every step (any imbalance) changes who owns what, not the bits
    let (diff, _, rebalances, _) = compare(3, 3, false, 1.0);
    assert_eq!(diff, None, "rebalanced at every step: the state differs after step {diff:?}");
    assert!(rebalances >= 2, "only {rebalances} rebalances");
}

/// Walls and a moving body: every rank holds all of them, the fluid is split as before. The
/// moving square at Δ/L = 0.1 (4 900 fluid and 1 236 wall particles; the halo is 1.9 m deep in
/// the 10 m box) split from its state at t ≈ 0.45 s.
#[test]
fn ranks_with_walls_and_a_moving_body_advance_the_serial_state_to_the_bit() {
    agrees_on_ranks(|| square_at_045(&[]), "walls and a body", 6);
}

/// The free surface: the moving square at Δ/L = 0.1 under a free surface 1 m above it (the tank
/// filled to 4 m, `free_surface.enabled`), split from its state at t ≈ 0.45 s. Its halo is three
/// supports per evaluation deep. (Two supports for three stages, the halo without the free
/// surface, also agreed here and on still water: the flags a truncated support falsifies lie
/// within about 0.7 R of the halo's edge, C < 0.85 or h|∇C| > 0.15 plus the band, so the third
/// support is the dependency chain's bound, not a measured need.)
#[test]
fn ranks_with_a_free_surface_advance_the_serial_state_to_the_bit() {
    agrees_on_ranks(|| square_at_045(&["setup.fill_height=4.0", "free_surface.enabled=true"]), "free surface", 6);
}

/// Inflow and outflow: the impinging jet at H/Δ = 5 (about 1 100 particles, a free surface),
/// explicit shifting, split from its state at t ≈ 0.11 s, when the outlet removes particles
/// (since t ≈ 0.1 s) and the inlet converts and creates a row every ≈ 18 steps: 40 steps on 2
/// and 3 ranks keep the free rows, every rank's inlet buffer and the inflow/outflow counters
/// (mass in and out, converted, created, removed, next id) the serial run's to the bit.
#[test]
fn ranks_with_inflow_and_outflow_advance_the_serial_state_to_the_bit() {
    let started = || {
        let mut s =
            Simulation::new(common::load("impinging_jet.toml", &["resolution.dx=0.2", "shifting.kind=explicit"]));
        while s.t < 0.11 {
            s.step_once();
        }
        s
    };
    let steps = 40;
    // the window converts, creates and removes particles
    let mut s = started();
    let before = s.open.as_ref().unwrap().flow;
    for _ in 0..steps {
        s.step_once();
    }
    let after = s.open.as_ref().unwrap().flow;
    assert!(after.converted > before.converted && after.created > before.created, "{before:?} -> {after:?}");
    assert!(after.removed > before.removed, "nothing removed in the window: {before:?} -> {after:?}");
    agrees_on_ranks(started, "inflow and outflow", steps);
}

#[test]
fn a_halo_one_stage_thinner_breaks_the_agreement() {
    let (diff, _, _, _) = compare(3, 3, true, 1.1);
    assert!(diff.is_some(), "a halo of 2R × (stages − 1) still agreed: the depth test cannot fail");
}

#[test]
fn blocks_balance_and_wrap() {
    let sim = Simulation::new(case());
    let (x, dom) = (&sim.fluid.state.x, &sim.rhs.domain);
    let s = Blocks::slabs(x, 3, dom);
    // 25 600 lattice particles in 160 columns: 3 slabs hold 53 or 54 columns
    assert!(
        s.imbalance(x.iter().copied()) < 54.0 * 3.0 / 160.0 + 1e-12,
        "imbalance {}",
        s.imbalance(x.iter().copied())
    );
    // rank 0's halo reaches across the periodic boundary to the last columns
    let rows = s.rank_rows(0, x, 0.05);
    assert!(rows.rows.iter().any(|&i| x[i][0] > 0.95), "the halo does not wrap");
    assert!(rows.rows.iter().zip(&rows.owned).all(|(&i, &o)| o == (s.owner(x[i]) == 0)));
    // the recursive bisection over 5 ranks: 2 blocks of 0.4 × 0.5 and 3 of 0.6 × 1/3 hold
    // 5 120 particles each (to a lattice row or column)
    let b = Blocks::bisected(x, 5, dom);
    assert!(b.imbalance(x.iter().copied()) < 1.03, "imbalance {}", b.imbalance(x.iter().copied()));
    let rows = b.rank_rows(0, x, 0.05);
    assert!(rows.rows.iter().any(|&i| x[i][1] > 0.95), "the bisected halo does not wrap in y");
    // a halo `depth` deep holds every particle within `depth` of an owned one (what the
    // decomposition's exactness rests on): checked on a sample of pairs across the cuts
    let depth = 0.05;
    for (n, &p) in x.iter().enumerate().step_by(37) {
        for &q in x.iter().skip(n % 11).step_by(13) {
            let d = dom.min_image(p - q).norm();
            if d < depth {
                assert!(b.gap(b.owner(q), p) <= d + 1e-12, "{p:?} is {d} from {q:?} but not in its owner's halo");
            }
        }
    }
    // the halo grows with a block's perimeter: with a thin halo the bisection holds fewer rows
    // at 8 ranks (8 blocks of 1/4 × 1/2: 1 + 12d + 32d² against 1 + 16d for slabs) and is chosen; with
    // the halo of the tests below slabs hold fewer at 4 (1 + 8d against 1 + 8d + 16d²)
    assert_eq!(Blocks::balanced(x, 8, dom, 0.02), Blocks::bisected(x, 8, dom));
    assert_eq!(Blocks::balanced(x, 4, dom, 0.16), Blocks::slabs(x, 4, dom));
}

/// Ranks on blocks of the recursive bisection (2 × 2 over the periodic box, so every block has
/// neighbours across both axes and its corners) follow the serial run to the bit.
#[test]
fn ranks_on_bisected_blocks_advance_the_serial_state_to_the_bit() {
    let mut serial = Simulation::new(case());
    let split = Decomposed::split(&serial, 4).unwrap();
    let blocks = Blocks::bisected(&serial.fluid.state.x, 4, &serial.rhs.domain);
    assert_ne!(blocks, Blocks::slabs(&serial.fluid.state.x, 4, &serial.rhs.domain), "the bisection is the slabs");
    let mut d = Decomposed::with_blocks(&serial, blocks, split.depth);
    for n in 1..=4 {
        let (dt, dt_k) = (serial.step_once(), d.step());
        assert_eq!(dt.to_bits(), dt_k.to_bits(), "Δt differs at step {n}");
        assert_eq!(bits(&serial.fluid), bits(&fluid_of(&d.gather())), "the state differs after step {n}");
        assert!(d.held_over_owned() < 4.0 * 0.9, "the ranks hold {:.2} × the particles", d.held_over_owned());
    }
    assert_eq!(d.rebalances, 0, "the blocks were cut again (as slabs)");
}

#[test]
fn more_ranks_than_particles_are_refused() {
    let err = Decomposed::new(common::tgv(&["resolution.dx=0.05"]), 401).err().expect("401 ranks for 400 particles");
    assert!(err.to_string().contains("only 400 fluid particles"), "{err}");
}

/// IIPS: the trigger is the largest level over the ranks, the pass runs on the gathered state
/// on every rank, each takes its rows of the result. Taylor–Green at Δ/L = 0.0125 (6 400
/// particles; the halo is 0.32 L deep, so 4 ranks each hold about 89 % of them and the halo's
/// edge is inside the box), IIPS-ACS, 42 steps from t = 0 with activations at steps 34 and 38:
/// the state is the serial run's to the bit, with as many activations.
#[test]
fn ranks_with_iips_advance_the_serial_state_to_the_bit() {
    let case = || common::tgv(&["resolution.dx=0.0125", "shifting.kind=iips-acs"]);
    let serial = Simulation::new(case());
    let (diff, held, _, activations) = compare_from(serial, 4, 42, false, 1.1);
    assert_eq!(diff, None, "IIPS on 4 ranks: the state differs from the serial run after step {diff:?}");
    assert!(held < 4.0 * 0.92, "4 ranks hold {held:.2} × the particles: the test would be vacuous");
    let mut s = Simulation::new(case());
    for _ in 0..42 {
        s.step_once();
    }
    let serial_activations = s.shifting.as_ref().unwrap().totals.activations as usize;
    assert!(serial_activations >= 2, "{serial_activations} activations in the window: the test would be vacuous");
    assert_eq!(activations, serial_activations);
}
