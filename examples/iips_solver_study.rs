//! The IIPS inner-solver study of method.md §8.4, on asphodel's IIPS: a 24×24 periodic lattice
//! with random or smooth disorder, target h·L∞(∇C) < 1e-3 (stop level), for each Krylov method
//! and tolerance. Prints outer/inner iterations, the final level and the largest displacement.
//!
//!     cargo run --release --example iips_solver_study
use asphodel::geometry::Domain;
use asphodel::kernel::WendlandC2;
use asphodel::rng::SplitMix64;
use asphodel::shifting::iips::{Iips, IipsParams};
use asphodel::shifting::krylov::KrylovSolver;
use asphodel::Vec2;

fn cloud(n: usize, jitter: f64, smooth: bool, seed: u64) -> (Vec<Vec2>, Vec<f64>, Domain, f64) {
    let dx = 1.0 / n as f64;
    let dom = Domain { lo: Vec2::zeros(), hi: Vec2::new(1.0, 1.0), periodic: [true, true] };
    let mut r = SplitMix64(seed);
    let k = 2.0 * std::f64::consts::PI;
    let modes: Vec<[f64; 4]> =
        (0..9).map(|_| [r.uniform_pm1(), r.uniform_pm1(), 3.0 * r.uniform_pm1(), 3.0 * r.uniform_pm1()]).collect();
    let mut x: Vec<Vec2> = Vec::new();
    let mut disp: Vec<Vec2> = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let p = Vec2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
            let d = if smooth {
                let mut d = Vec2::zeros();
                for (mi, md) in modes.iter().enumerate() {
                    let (m, nn) = ((mi / 3 + 1) as f64, (mi % 3 + 1) as f64);
                    let a = md[0] / (m * m + nn * nn);
                    let b = md[1] / (m * m + nn * nn);
                    d += Vec2::new(
                        a * (k * (m * p[0] + nn * p[1]) + md[2]).sin(),
                        b * (k * (nn * p[0] - m * p[1]) + md[3]).cos(),
                    );
                }
                d
            } else {
                Vec2::new(r.uniform_pm1(), r.uniform_pm1())
            };
            x.push(p);
            disp.push(d);
        }
    }
    let dmax = disp.iter().map(|d| d[0].abs().max(d[1].abs())).fold(0.0, f64::max);
    for (p, d) in x.iter_mut().zip(&disp) {
        let mut q = *p + d * (jitter * dx / dmax);
        if smooth {
            q += Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (0.02 * dx);
        }
        *p = dom.wrap(q);
    }
    (x, vec![dx * dx; n * n], dom, dx)
}

fn main() {
    println!("| disorder | h/Δ | solver | rtol | polish | outer | inner | h·L∞(∇C) end | max δx/Δ | converged |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (label, jit, smooth, hdx) in [
        ("random 5 %", 0.05, false, 1.5),
        ("random 20 %", 0.2, false, 1.5),
        ("random 20 %", 0.2, false, 2.0),
        ("smooth 20 %", 0.2, true, 1.5),
    ] {
        for (solver, rtol, polish) in [
            (KrylovSolver::Minres, 1e-2, false),
            (KrylovSolver::Minres, 1e-1, false),
            (KrylovSolver::Minres, 3e-1, false),
            (KrylovSolver::Minres, 1e-1, true),
            (KrylovSolver::Cg, 1e-1, false),
            (KrylovSolver::Bicgstab, 1e-1, false),
            (KrylovSolver::Lsmr, 1e-1, false),
            (KrylovSolver::TikhonovCg, 1e-2, false),
        ] {
            let (x, vol, dom, dx) = cloud(24, jit, smooth, 7);
            let params = IipsParams {
                threshold: 2e-3,
                stop: 1e-3,
                max_outer: 30,
                rtol,
                max_inner: 100,
                trust_region: 0.25 * dx,
                polish,
                solver,
                dx,
                damping: 0.1,
                stall: 0.0,
                inner_goal: 0.0,
            };
            let mut it = Iips::new(params, WendlandC2::new(hdx * dx));
            let (_, rep) = it.solve(
                &mut asphodel::neighbors::NeighborSearch::default(),
                &x,
                &vol,
                &vec![true; x.len()],
                &dom,
                true,
                None,
                &asphodel::shifting::across::OneProcess,
            );
            println!(
                "| {label} | {hdx} | {solver:?} | {rtol} | {polish} | {} | {} | {:.2e} | {:.2} | {} |",
                rep.outer,
                rep.inner,
                rep.after,
                rep.max_shift / dx,
                rep.converged
            );
        }
    }
}
