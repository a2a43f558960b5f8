//! Taylor–Green with IIPS (method.md §8–§9, §11.1) from the shipped case with overrides, t = 1 s:
//! the paper's Table 1 as the bound for each variant and Δ, the trigger invariant, the IIPS stop
//! rate, and the observed order.
mod common;
use asphodel::driver::Simulation;

struct Outcome {
    l2: f64,
    activations: u64,
    unconverged: u64,
    /// Largest h·L∞(∇C) of the state at any step after the first activation.
    worst_after_first: f64,
    threshold: f64,
    mass_drift: f64,
}

fn run(kind: &str, dx: f64, extra: &[&str]) -> Outcome {
    let mut o = vec![format!("shifting.kind={kind}"), format!("resolution.dx={dx}")];
    o.extend(extra.iter().map(|s| s.to_string()));
    let o: Vec<&str> = o.iter().map(|s| s.as_str()).collect();
    let case = common::tgv(&o);
    let threshold = case.iips.unwrap().0.threshold;
    let t_end = case.t_end;
    let mut sim = Simulation::new(case);
    let m0: f64 = sim.fluid.state.mass.iter().sum();
    let mut worst: f64 = 0.0;
    let mut fired = false;
    loop {
        fired |= sim.evaluate_and_regularise().is_some();
        if fired {
            worst = worst.max(sim.reduce().h_linf_grad_c);
        }
        if sim.t >= t_end - 1e-12 {
            break;
        }
        let dt = sim.stable_dt().min(t_end - sim.t);
        sim.advance(dt);
    }
    let tot = sim.shifting.as_ref().unwrap().totals;
    let m1: f64 = sim.fluid.state.mass.iter().sum();
    Outcome {
        l2: sim.reduce().errors.unwrap().l2_vx,
        activations: tot.activations,
        unconverged: tot.unconverged,
        worst_after_first: worst,
        threshold,
        mass_drift: ((m1 - m0) / m0).abs(),
    }
}

/// Common checks: finite, the trigger keeps h·L∞(∇C) at or below the threshold after the first
/// activation (IIPS runs whenever it is exceeded and stops at half of it), and IIPS reaches its
/// stop level in at least 95 % of activations.
fn check(label: &str, r: &Outcome, paper: f64) {
    eprintln!(
        "{label}: l2_vx {:.5} (paper {paper}), activations {}, unconverged {}, worst h·L∞(∇C) after first {:.3e}",
        r.l2, r.activations, r.unconverged, r.worst_after_first
    );
    assert!(r.l2.is_finite() && r.l2 <= paper, "{label}: l2_vx {} above the paper's {paper}", r.l2);
    assert!(r.activations > 0);
    assert!(r.worst_after_first <= r.threshold, "{label}: h·L∞(∇C) reached {} > threshold", r.worst_after_first);
    assert!(
        (r.unconverged as f64) <= 0.05 * r.activations as f64,
        "{label}: {} of {} unconverged",
        r.unconverged,
        r.activations
    );
}

fn order(coarse: f64, fine: f64) -> f64 {
    (coarse / fine).log2()
}

#[test]
fn iips_move_only() {
    let a = run("iips", 0.05, &[]);
    check("iips 0.05", &a, 0.1139);
    let b = run("iips", 0.025, &[]);
    check("iips 0.025", &b, 0.0208);
}

#[test]
fn iips_acs() {
    let a = run("iips-acs", 0.05, &[]);
    check("iips-acs 0.05", &a, 0.1111);
    // ACS conserves mass pairwise: drift at round-off over ~250 activations (1e-12 bound).
    assert!(a.mass_drift < 1e-12, "mass drift {}", a.mass_drift);
    let b = run("iips-acs", 0.025, &[]);
    check("iips-acs 0.025", &b, 0.0189);
    assert!(b.mass_drift < 1e-12);
    eprintln!("iips-acs order 0.05→0.025: {:.2}", order(a.l2, b.l2));
}

#[test]
fn iips_mls() {
    let a = run("iips-mls", 0.05, &[]);
    check("iips-mls 0.05", &a, 0.1062);
    let b = run("iips-mls", 0.025, &[]);
    check("iips-mls 0.025", &b, 0.0218);
    // The paper's literal form, MLS of the value (Eq. 18): under the paper at 0.025.
    let c = run("iips-mls", 0.025, &["shifting.mls_form=\"value\""]);
    check("iips-mls value 0.025", &c, 0.0218);
    eprintln!("iips-mls order 0.05→0.025: {:.2}", order(a.l2, b.l2));
}
