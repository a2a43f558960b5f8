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

criterion_group!(benches, rhs);
criterion_main!(benches);
