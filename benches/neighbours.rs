//! One cell-list rebuild of the neighbour list (and one Verlet filter) on the TGV layout.
use asphodel::neighbors::{NeighborList, NeighborSearch};
use criterion::{criterion_group, criterion_main, Criterion};
mod common;

fn neighbours(c: &mut Criterion) {
    for dx in common::RESOLUTIONS {
        let mut g = c.benchmark_group(format!("neighbours_dx{dx}"));
        g.sample_size(10);
        let s = common::sim(dx, &[]);
        let dom = s.rhs.domain;
        let x = s.fluid.state.x.clone();
        let r = 2.0 * s.case.h;
        let mut nl = NeighborList::default();
        g.bench_function("cell_list_build", |b| b.iter(|| nl.build(&x, &dom, r)));
        let mut search = NeighborSearch::default();
        search.update(&x, &dom, r, &mut nl);
        g.bench_function("verlet_filter", |b| b.iter(|| search.update(&x, &dom, r, &mut nl)));
        g.finish();
    }
}

criterion_group!(benches, neighbours);
criterion_main!(benches);
