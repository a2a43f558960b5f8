//! One right-hand side on the Taylor–Green layout (20 % perturbed lattice), with each effect on
//! and off: an effect that is off must cost nothing (compare the ratios in one run).
use criterion::{criterion_group, criterion_main, Criterion};
mod common;

fn rhs(c: &mut Criterion) {
    for dx in common::RESOLUTIONS {
        let mut g = c.benchmark_group(format!("rhs_dx{dx}"));
        g.sample_size(10);
        for (name, extra) in [
            ("default", &[][..]),
            ("inviscid", &["fluid.nu=0.0"][..]),
            ("first_order", &["reconstruction.scheme=\"first-order\""][..]),
            ("lagrangian", &["shifting.kind=\"none\""][..]),
            ("gravity", &["body_force.gravity=[0.0, -9.81]"][..]),
            ("exact_riemann", &["riemann.solver=\"exact\""][..]),
        ] {
            let mut s = common::sim(dx, extra);
            let state = s.fluid.state.clone();
            let mut k = s.k0.clone();
            g.bench_function(name, |b| b.iter(|| s.rhs.evaluate(&state, &mut k)));
        }
        g.finish();
    }
}

/// One right-hand side on the moving-box layout (walls and the square, Δ/L = 0.025, ~8.4e4
/// particles): what the walls' ghost pass and wall pairs cost, against the per-particle cost of
/// the periodic layout above.
fn rhs_walls(c: &mut Criterion) {
    let mut g = c.benchmark_group("rhs_moving_box_dx0.025");
    g.sample_size(10);
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cases/moving_box.toml");
    let case = asphodel::case::Case::load(&path, &["resolution.dx=0.025".to_string()]).unwrap();
    let mut s = asphodel::simulation::Simulation::new(case);
    s.evaluate();
    let state = s.fluid.state.clone();
    let mut k = s.k0.clone();
    g.bench_function("default", |b| b.iter(|| s.rhs.evaluate(&state, &mut k)));
    g.finish();
}

/// The per-phase timers: one right-hand side starts and stops five of them (neighbours, two
/// gradient passes, two flux passes). Against `rhs_dx*/default` this is the timing overhead of
/// summary.json's `phases` (issue: under 1 %).
fn phase_timers(c: &mut Criterion) {
    use asphodel::timing::{Phase, PhaseTimers};
    let mut t = PhaseTimers::default();
    c.bench_function("phase_timers_one_rhs", |b| {
        b.iter(|| {
            for p in [Phase::Neighbours, Phase::Gradients, Phase::Gradients, Phase::Fluxes, Phase::Fluxes] {
                let s = t.start();
                t.stop(p, std::hint::black_box(s));
            }
        })
    });
}

criterion_group!(benches, rhs, rhs_walls, phase_timers);
criterion_main!(benches);
