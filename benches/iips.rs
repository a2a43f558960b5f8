//! One IIPS activation (assembly + inner solves, the whole Newton loop) from the 20 % perturbed
//! TGV lattice, with the case's IIPS settings, at the two resolutions of `common::RESOLUTIONS`
//! (4 × the particles apart). Criterion prints the time per activation and, as its throughput,
//! unknowns (particles) per second: their ratio between the sizes is the growth of the cost with N.
//! `matvec` times one product with the assembled S, `minres_100` a hundred MINRES iterations
//! on it, `minres_100_goal` the same with the inner goal's residual test (never met).
//! `sum_25600` times one exact sum of a dot product's terms against the plain f64 sum.
use asphodel::neighbors::NeighborSearch;
use asphodel::shifting::iips::Iips;
use asphodel::shifting::krylov::{minres, LinfGoal, MinresWorkspace, Reductions};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
mod common;

fn iips(c: &mut Criterion) {
    for dx in common::RESOLUTIONS {
        let mut g = c.benchmark_group(format!("iips_dx{dx}"));
        g.sample_size(10);
        let s = common::sim(dx, &["shifting.kind=\"iips-acs\""]);
        let (params, _) = s.case.iips.unwrap();
        let dom = s.rhs.domain;
        let st = s.fluid.state.clone();
        let active = vec![true; st.len()];
        g.throughput(Throughput::Elements(st.len() as u64));
        let (mut it, mut search) = (Iips::new(params, s.rhs.kernel), NeighborSearch::default());
        g.bench_function("activation", |b| {
            b.iter(|| {
                it.solve(
                    &mut search,
                    &st.x,
                    &st.vol,
                    &active,
                    &dom,
                    true,
                    None,
                    &asphodel::shifting::across::OneProcess,
                )
            })
        });
        // One product S x (the inner solve's cost per iteration is this and a few vector updates).
        let m = it.matrix_at(&mut search, &st.x, &st.vol, &dom).clone();
        let v: Vec<f64> = (0..m.dim()).map(|k| (k as f64 * 0.37).sin()).collect();
        let mut out = vec![0.0; m.dim()];
        g.bench_function("matvec", |b| b.iter(|| m.apply(&v, &mut out)));
        // 100 MINRES iterations on it (rtol 0: the cap ends the solve), as at the cap in the
        // fine runs: against 100 products, the cost of the vector updates and the reductions.
        let mut y = vec![0.0; m.dim()];
        let mut ws = MinresWorkspace::default();
        let op = |x: &[f64], o: &mut [f64]| m.apply(x, o);
        g.bench_function("minres_100", |b| {
            b.iter(|| minres(&op, &Reductions::default(), &v, &mut y, 0.0, 100, &mut ws, None))
        });
        // The same with an L∞ goal that is never met: what the goal's residual recurrence and
        // its test add per iteration.
        let scale = vec![1.0; m.dim() / 2];
        let goal = || Some(LinfGoal { scale: &scale, target: 0.0 });
        g.bench_function("minres_100_goal", |b| {
            b.iter(|| minres(&op, &Reductions::default(), &v, &mut y, 0.0, 100, &mut ws, goal()))
        });
        g.finish();
    }
}

/// The exact sum of MINRES's dot products against the plain f64 sum, one thread, 25 600 terms
/// (one dot product at Δ/L = 0.00625, each unknown's x and y terms added first).
fn exact_sum(c: &mut Criterion) {
    use asphodel::shifting::exact_sum::ExactSum;
    let terms: Vec<f64> = (0..25_600).map(|k| (k as f64 * 0.37).sin() * (k as f64 * 0.11).cos()).collect();
    let mut g = c.benchmark_group("sum_25600");
    g.throughput(Throughput::Elements(terms.len() as u64));
    g.bench_function("f64", |b| b.iter(|| std::hint::black_box(&terms).iter().sum::<f64>()));
    g.bench_function("exact", |b| {
        b.iter(|| std::hint::black_box(&terms).iter().copied().collect::<ExactSum>().value())
    });
    g.finish();
}

criterion_group!(benches, iips, exact_sum);
criterion_main!(benches);
