//! One right-hand side on the Taylor–Green layout (20 % perturbed lattice), with each effect on
//! and off: an effect that is off must cost nothing (compare the ratios printed by criterion).
use asphodel::case::Case;
use asphodel::driver::Simulation;
use criterion::{criterion_group, criterion_main, Criterion};
use std::path::PathBuf;

fn sim(dx: f64, extra: &[&str]) -> Simulation {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green.toml");
    let mut o = vec![format!("resolution.dx={dx}"), "setup.perturbation=0.2".to_string()];
    o.extend(extra.iter().map(|s| s.to_string()));
    let mut s = Simulation::new(Case::load(&path, &o).unwrap());
    s.evaluate();
    s
}

fn rhs(c: &mut Criterion) {
    let mut g = c.benchmark_group("rhs_dx0.0125");
    g.sample_size(20);
    for (name, extra) in [
        ("default", &[][..]),
        ("inviscid", &["fluid.nu=0.0"][..]),
        ("first_order", &["reconstruction.scheme=\"first-order\""][..]),
        ("lagrangian", &["shifting.kind=\"none\""][..]),
        ("exact_riemann", &["riemann.solver=\"exact\""][..]),
    ] {
        let mut s = sim(0.0125, extra);
        let state = s.fluid.state.clone();
        let mut k = s.k0.clone();
        g.bench_function(name, |b| b.iter(|| s.rhs.evaluate(&state, &mut k)));
    }
    g.finish();
    let mut g = c.benchmark_group("neighbours_dx0.0125");
    g.sample_size(20);
    let s = sim(0.0125, &[]);
    let dom = s.rhs.domain;
    let x = s.fluid.state.x.clone();
    let mut nl = asphodel::neighbors::NeighborList::default();
    g.bench_function("cell_list_build", |b| b.iter(|| nl.build(&x, &dom, 2.0 * s.case.h)));
    g.finish();
}

criterion_group!(benches, rhs);
criterion_main!(benches);
