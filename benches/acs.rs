//! One ACS pass (S-14) for a typical IIPS displacement field (the one IIPS computes from the 20 %
//! perturbed TGV lattice).
use asphodel::shifting::acs::{self, Acs, AcsLines};
use criterion::{criterion_group, criterion_main, Criterion};
mod common;

fn bench(c: &mut Criterion) {
    for dx in common::RESOLUTIONS {
        let mut g = c.benchmark_group(format!("acs_dx{dx}"));
        g.sample_size(10);
        let s = common::sim(dx, &["shifting.kind=\"iips-acs\""]);
        let dom = s.rhs.domain;
        let st = s.fluid.state.clone();
        let (shift, _) = common::iips_shift(&s);
        let n = acs::substeps(shift.iter().map(|v| v.norm()).fold(0.0, f64::max), s.case.cfl, s.case.dx);
        let (mut a, mut search) = (Acs::default(), asphodel::neighbors::NeighborSearch::default());
        g.bench_function(format!("pass_{n}_substeps"), |b| {
            b.iter(|| {
                let mut state = st.clone();
                a.apply(
                    &mut search,
                    &mut state,
                    s.n_fluid(),
                    &shift,
                    n,
                    AcsLines::All,
                    &dom,
                    &s.rhs.kernel,
                    None,
                    &mut |_| {},
                )
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
