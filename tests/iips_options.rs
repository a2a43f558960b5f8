//! The IIPS options of issue 19: localised unknowns (`shifting.localise`) and the stall exit
//! (`shifting.stall`), on Taylor–Green with the recommended fine setting (c0 = 20, the
//! second-moment correction).
mod common;
use asphodel::simulation::Simulation;

const FINE: [&str; 3] = ["fluid.c0=20.0", "viscosity.second_moment_correction=true", "shifting.kind=iips-mls"];

fn case(extra: &[&str]) -> asphodel::case::Case {
    let mut o: Vec<&str> = FINE.to_vec();
    o.extend_from_slice(extra);
    common::tgv(&o)
}

/// A localised activation moves only its unknowns: its seeds (h|∇C_i| above 0.8 × the
/// threshold) and one ring of their neighbours, fewer than the eligible particles; every other
/// particle keeps its position to the bit. One round per activation, so that the unknowns of the
/// activation are those of its only round.
#[test]
fn localised_activation_moves_only_its_unknowns() {
    let mut sim = Simulation::new(case(&[
        "resolution.dx=0.025",
        "shifting.localise=true",
        "shifting.localise_fraction=0.8",
        "shifting.localise_rings=1",
        "shifting.max_rounds=1",
    ]));
    let mut checked = 0;
    for _ in 0..400 {
        let x0 = sim.fluid.state.x.clone();
        let Some(act) = sim.evaluate_and_regularise() else {
            let dt = sim.stable_dt();
            sim.advance(dt);
            continue;
        };
        assert!(act.unknowns > 0 && act.unknowns < act.eligible, "{} of {}", act.unknowns, act.eligible);
        let unknowns = sim.shifting.as_ref().unwrap().unknowns();
        assert_eq!(unknowns.iter().filter(|&&u| u).count(), act.unknowns);
        let moved = (0..x0.len()).filter(|&i| sim.fluid.state.x[i] != x0[i]).count();
        for i in 0..x0.len() {
            assert!(unknowns[i] || sim.fluid.state.x[i] == x0[i], "frozen particle {i} moved");
        }
        assert!(moved > 0);
        checked += 1;
        if checked == 3 {
            return;
        }
        let dt = sim.stable_dt();
        sim.advance(dt);
    }
    panic!("only {checked} activations in 400 steps");
}

/// Localising keeps Taylor–Green's accuracy: at Δ/L = 0.05 to t = 1 (seeds above 0.8 × the
/// threshold, one ring) l2_vx is within 10 % of the run without it (measured 0.00718 against
/// 0.00728), and the totals count the unknowns (measured 0.845 of the eligible; all of them
/// without localising).
#[test]
fn localised_run_keeps_accuracy() {
    let plain = common::run_to_end(case(&["resolution.dx=0.05"]));
    let local = common::run_to_end(case(&[
        "resolution.dx=0.05",
        "shifting.localise=true",
        "shifting.localise_fraction=0.8",
        "shifting.localise_rings=1",
    ]));
    let err = |s: &Simulation| s.reduce().errors.unwrap().l2_vx;
    let (a, b) = (err(&plain), err(&local));
    eprintln!("l2_vx plain {a:.5}, localised {b:.5}");
    assert!((b / a - 1.0).abs() < 0.10, "localised {b} against {a}");
    let t = local.shifting.as_ref().unwrap().totals;
    let f = t.unknowns as f64 / t.eligible as f64;
    assert!(f > 0.0 && f < 1.0, "unknown fraction {f}");
    let t = plain.shifting.as_ref().unwrap().totals;
    assert_eq!(t.unknowns, t.eligible);
}

/// The stall exit ends an activation whose outer iteration gains too little, in bounded work,
/// and counts it as unconverged: with `shifting.stall = 0.9` (an outer step must lower
/// h·L∞(∇C) by 90 %) from a 20 % perturbed lattice, activations stall, each after fewer outer
/// iterations than `max_outer`, and every stalled one is unconverged.
#[test]
fn stall_exit_is_bounded_and_counted() {
    let mut sim = Simulation::new(case(&["resolution.dx=0.05", "setup.perturbation=0.2", "shifting.stall=0.9"]));
    let mut stalled = 0;
    for _ in 0..30 {
        if let Some(act) = sim.evaluate_and_regularise() {
            if act.report.stalled {
                stalled += 1;
                assert!(!act.report.converged);
                assert!(act.report.outer < 20 * act.rounds, "{:?}", act.report);
            }
        }
        let dt = sim.stable_dt();
        sim.advance(dt);
    }
    let t = sim.shifting.as_ref().unwrap().totals;
    assert!(stalled > 0 && t.stalled == stalled as u64 && t.unconverged >= t.stalled, "{t:?}");
}
