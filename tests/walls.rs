//! Walls and moving bodies (method.md §10.2, §8.6, §9.1, §11.2), from the shipped cases
//! `hydrostatic.toml` and `moving_box.toml` with overrides.
mod common;
use asphodel::simulation::Simulation;
use serde_json::json;

use common::load;

/// Still water under gravity (Adami et al. 2012 §4.1): after 1 s the fluid is at rest to
/// 1e-3·sqrt(g d) (the bound; measured 2.9e-4 m/s against 2.2e-3), the pressure is the
/// hydrostatic ρ0 g (d − y) within 2 % of ρ0 g d everywhere (measured 0.6 %: the discrete ∇p
/// balances g only to the kernel's consistency), and every particle is inside the tank.
#[test]
fn hydrostatic_tank_stays_at_rest() {
    let case = load("hydrostatic.toml", &[]);
    let g: f64 = 9.81;
    let d = 0.5;
    let rho0 = case.file.fluid.rho0;
    let t_end = case.t_end;
    let mut sim = Simulation::new(case);
    loop {
        sim.evaluate();
        assert!(sim.check().is_none(), "guard at t = {}: {:?}", sim.t, sim.check());
        if sim.t >= t_end - 1e-12 {
            break;
        }
        let dt = sim.stable_dt().min(t_end - sim.t);
        sim.advance(dt);
    }
    let nf = sim.n_fluid();
    let r = sim.reduce();
    let bound = 1e-3 * (g * d).sqrt();
    assert!(r.max_speed < bound, "max |v| = {:.3e} m/s, bound {bound:.3e}", r.max_speed);
    let s = &sim.fluid.state;
    let mut worst: f64 = 0.0;
    for i in 0..nf {
        let exact = rho0 * g * (d - s.x[i][1]);
        worst = worst.max((sim.rhs.aux.p[i] - exact).abs() / (rho0 * g * d));
        assert!(s.x[i][0] > 0.0 && s.x[i][0] < 1.0 && s.x[i][1] > 0.0, "particle {i} at {:?} left the tank", s.x[i]);
    }
    assert!(worst < 0.02, "pressure off hydrostatic by {worst:.3e} of ρ0 g d");
    eprintln!("hydrostatic: max |v| = {:.3e} m/s, pressure error {:.3e} of ρ0 g d", r.max_speed, worst);
}

/// A fixed body in fluid at rest with a background pressure p0 = 100 Pa: the ghost pressure is
/// p0, every pair pushes with 2ω_iω_w p0 ∇W, and the lattice's symmetry cancels the sum. The net
/// force must vanish to round-off: below 1e-9 of p0·L, the force on one face (measured ~1e-12).
#[test]
fn body_at_rest_feels_no_force() {
    let case = load(
        "moving_box.toml",
        &["setup.body.0.motion={kind=\"fixed\"}", "fluid.p0=100.0", "resolution.dx=0.1", "time.t_end=0.05"],
    );
    let mut sim = Simulation::new(case);
    for _ in 0..5 {
        sim.step_once();
    }
    sim.evaluate();
    let f = &sim.body_forces()[0];
    let scale = 100.0 * 1.0;
    assert!(f.force.total().norm() < 1e-9 * scale, "net force {:?} N/m", f.force.total());
    assert!(sim.reduce().max_speed < 1e-12, "the fluid started to move");
}

/// C_D window means over 0.1 s, the regression quantity of the moving box.
fn cd_windows(samples: &[(f64, f64)], t_end: f64) -> Vec<f64> {
    let n = (t_end / 0.1).round() as usize;
    (0..n)
        .map(|k| {
            let (a, b) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
            let w: Vec<f64> = samples.iter().filter(|(t, _)| *t >= a && *t < b).map(|(_, c)| *c).collect();
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect()
}

struct BoxRun {
    cd: Vec<(f64, f64)>,
    worst_after_first: f64,
    steps_after_first: u64,
    above: u64,
    mass_drift: f64,
    activations: u64,
}

fn run_box(kind: &str, t_end: f64) -> BoxRun {
    let t = format!("time.t_end={t_end}");
    let k = format!("shifting.kind={kind}");
    let case = load("moving_box.toml", &["resolution.dx=0.05", &t, &k]);
    let threshold = case.iips.map(|(p, _)| p.threshold).unwrap_or(f64::INFINITY);
    let mut sim = Simulation::new(case);
    let nf = sim.n_fluid();
    let m0: f64 = sim.fluid.state.mass[..nf].iter().sum();
    let mut out = BoxRun {
        cd: Vec::new(),
        worst_after_first: 0.0,
        steps_after_first: 0,
        above: 0,
        mass_drift: 0.0,
        activations: 0,
    };
    let mut fired = false;
    loop {
        fired |= sim.evaluate_and_regularise().is_some();
        // finite, density in band, no fluid particle in the body or beyond a wall
        if let Some(v) = sim.check() {
            panic!("{kind}: guard at t = {}: {v:?}", sim.t);
        }
        out.cd.push((sim.t, sim.body_forces()[0].cd));
        if fired {
            let g = sim.reduce().h_linf_grad_c;
            out.worst_after_first = out.worst_after_first.max(g);
            out.steps_after_first += 1;
            out.above += (g > threshold) as u64;
        }
        if sim.t >= t_end - 1e-12 {
            break;
        }
        let dt = sim.stable_dt().min(t_end - sim.t);
        sim.advance(dt);
    }
    let m1: f64 = sim.fluid.state.mass[..nf].iter().sum();
    out.mass_drift = ((m1 - m0) / m0).abs();
    out.activations = sim.shifting.as_ref().map_or(0, |s| s.totals.activations);
    out
}

const REFERENCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/moving_box_cd.json");

/// The moving square at Δ/L = 0.05 to t = 2 s for explicit shifting, IIPS-ACS and IIPS-MLS:
/// every step passes the guard (finite, density band, no fluid in the body or beyond a wall);
/// for the IIPS variants h·L∞(∇C) stays at or below the 0.08 threshold at every step after the
/// first activation; explicit shifting conserves the fluid mass to round-off (no mass crosses a
/// wall), IIPS-ACS to 1e-3 (its wall term, §9.1) and IIPS-MLS to 1e-2 (MLS II is not
/// conservative; measured 2.1e-4 and 1.6e-3); and the window means of C_D(t) match the stored
/// reference within 2 % + 0.02: over each 0.1 s for explicit shifting, over each 0.4 s for the
/// IIPS kinds. Measured on 2026-12-17: a round-off change (ρ(p*) by a series-and-Newton root
/// within 1 ulp of `powf`, tried and not kept) left the explicit windows within 1e-3 but moved the 0.1 s windows of
/// the IIPS kinds by up to 0.21 (8.6 %, iips-acs at t = 1.4 s): the IIPS trigger is a threshold,
/// so round-off shifts the activations and the force spikes they make; their 0.4 s means moved
/// by at most 0.019 (0.8 %). Scheme changes move them by more (explicit against iips-acs: up to
/// 0.68 over 0.4 s). Thread counts move nothing (the runs are bitwise the same). Blessed again
/// on 2026-12-23 when the case file took `shifting.inner_goal = 0.9` and `max_inner = 1000`: a
/// solver setting, which moved the IIPS kinds' 0.4 s means by up to 0.116 (iips-acs over
/// [0.8, 1.2) s, 4.2 %) and left explicit shifting's the same to the bit; and on 2026-12-25
/// when it took `shifting.localise = true`, which moved them by up to 0.094 (iips-acs over
/// [0.4, 0.8) s, 0.9 %; iips-mls 0.077), within the tolerance, so the old reference held too.
/// `ASPHODEL_BLESS=1` rewrites the reference (the 0.1 s windows of every kind).
#[test]
fn moving_box_coarse() {
    let t_end = 2.0;
    let kinds = ["explicit", "iips-acs", "iips-mls"];
    let runs: Vec<BoxRun> = kinds.iter().map(|k| run_box(k, t_end)).collect();
    for (k, r) in kinds.iter().zip(&runs) {
        eprintln!(
            "{k}: activations {}, steps after first {}, above 0.08: {}, worst {:.4}, mass drift {:.2e}",
            r.activations, r.steps_after_first, r.above, r.worst_after_first, r.mass_drift
        );
        if *k == "explicit" {
            assert!(r.mass_drift < 1e-12, "explicit: mass drift {}", r.mass_drift);
        } else {
            assert!(r.activations > 0, "{k}: IIPS never activated");
            assert!(
                r.above == 0,
                "{k}: {} of {} steps above 0.08 (worst {})",
                r.above,
                r.steps_after_first,
                r.worst_after_first
            );
            let bound = if *k == "iips-acs" { 1e-3 } else { 1e-2 };
            assert!(r.mass_drift < bound, "{k}: mass drift {}", r.mass_drift);
        }
    }
    let windows: Vec<Vec<f64>> = runs.iter().map(|r| cd_windows(&r.cd, t_end)).collect();
    let meta = json!({
        "version": env!("CARGO_PKG_VERSION"),
        "date": "2026-12-25",
        "produced_by": "ASPHODEL_BLESS=1 cargo test --release --test walls moving_box_coarse",
        "case": "cases/moving_box.toml --set resolution.dx=0.05 --set time.t_end=2.0",
        "quantity": "mean of C_D over each 0.1 s window [k·0.1, (k+1)·0.1)"
    });
    let values: Vec<(&str, serde_json::Value)> = kinds.iter().zip(&windows).map(|(k, w)| (*k, json!(w))).collect();
    let Some(reference) = common::reference(REFERENCE, meta, &values) else { return };
    for (k, w) in kinds.iter().zip(&windows) {
        let r: Vec<f64> = serde_json::from_value(reference[*k].clone()).unwrap();
        assert_eq!(r.len(), w.len());
        // windows of 0.1 s (explicit) or 0.4 s (IIPS), see the doc above
        let m = if *k == "explicit" { 1 } else { 4 };
        let means = |v: &[f64]| -> Vec<f64> { v.chunks(m).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect() };
        for (n, (a, b)) in means(w).iter().zip(&means(&r)).enumerate() {
            assert!(
                (a - b).abs() <= 0.02 * b.abs() + 0.02,
                "{k}: C_D over [{:.1}, {:.1}) s: {a} against the reference {b}",
                n as f64 * 0.1 * m as f64,
                (n + 1) as f64 * 0.1 * m as f64
            );
        }
    }
}

/// ACS near walls (method.md §9.1): a uniform shift of a uniform field at rest next to the
/// bottom and side walls of the tank must leave density and velocity uniform. Checked on the
/// fluid particles within 3Δ of a wall and 3Δ below the free surface. The lattice with its wall
/// layers has ∇C = 0 there, so the change must be round-off (bound 1e-12; measured 4e-16; the
/// "+ρΔV^w" wall term printed in method.md §9.1 gives 9.8e-2).
#[test]
fn acs_keeps_a_uniform_field_uniform_at_walls() {
    use asphodel::shifting::acs::{Acs, AcsLines};
    let case = load("hydrostatic.toml", &["body_force.gravity=[0.0, 0.0]"]);
    let dx = case.dx;
    let mut sim = Simulation::new(case);
    let nf = sim.n_fluid();
    let v = asphodel::Vec2::new(0.2, -0.1);
    let st = &mut sim.fluid.state;
    for i in 0..nf {
        st.mom[i] = v * st.mass[i];
    }
    let rho0 = st.density(0);
    let s = asphodel::Vec2::new(0.05 * dx, -0.1 * dx);
    let mut shift = vec![asphodel::Vec2::zeros(); st.len()];
    shift[..nf].iter_mut().for_each(|x| *x = s);
    let x0 = st.x.clone();
    let dom = sim.rhs.domain;
    Acs::default().apply(
        &mut sim.rhs.search,
        st,
        nf,
        &shift,
        1,
        AcsLines::All,
        &dom,
        &sim.rhs.kernel,
        None,
        &mut |_| {},
    );
    let (mut worst_rho, mut worst_v, mut count): (f64, f64, usize) = (0.0, 0.0, 0);
    for i in 0..nf {
        let x = x0[i];
        let near_wall = x[0] < 3.0 * dx || x[0] > 1.0 - 3.0 * dx || x[1] < 3.0 * dx;
        if near_wall && x[1] < 0.5 - 3.0 * dx {
            count += 1;
            worst_rho = worst_rho.max((st.density(i) / rho0 - 1.0).abs());
            worst_v = worst_v.max((st.velocity(i) - v).norm() / v.norm());
        }
    }
    eprintln!("ACS at walls: {count} particles, |Δρ/ρ| ≤ {worst_rho:.3e}, |Δv|/|v| ≤ {worst_v:.3e}");
    assert!(count > 100);
    assert!(worst_rho < 1e-12 && worst_v < 1e-12, "density {worst_rho:.3e}, velocity {worst_v:.3e}");
}
