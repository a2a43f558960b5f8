//! One MLS II remap (S-15) for a typical IIPS displacement of the 20 % perturbed TGV lattice.
use asphodel::kernel::Kernel;
use asphodel::neighbors::NeighborList;
use asphodel::shifting::mls::{self, Cloud, MlsForm};
use criterion::{criterion_group, criterion_main, Criterion};
mod common;

fn bench(c: &mut Criterion) {
    for dx in common::RESOLUTIONS {
        let mut g = c.benchmark_group(format!("mls_dx{dx}"));
        g.sample_size(10);
        let s = common::sim(dx, &["shifting.kind=\"iips-mls\""]);
        let dom = s.rhs.domain;
        let st = s.fluid.state.clone();
        let active = vec![true; st.len()];
        let (shift, rep) = common::iips_shift(&s);
        let x_new: Vec<_> = st.x.iter().zip(&shift).map(|(x, d)| dom.wrap(x + d)).collect();
        let aux = &s.rhs.aux;
        let cloud = Cloud { x: &st.x, vol: &st.vol, rho: &aux.rho, vel: &aux.vel };
        let mut nl = NeighborList::default();
        nl.build(&st.x, &dom, s.rhs.kernel.support() + rep.max_shift * (1.0 + 1e-9));
        for (name, form) in [("value", MlsForm::Value), ("increment", MlsForm::Increment)] {
            g.bench_function(name, |b| b.iter(|| mls::remap(&cloud, &x_new, &active, &nl, form, &dom, &s.rhs.kernel)));
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
