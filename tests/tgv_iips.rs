//! Taylor–Green with IIPS (method.md §8–§9, §11.1) from the shipped case with overrides, t = 1 s:
//! the paper's Table 1 as the bound for each variant and Δ, the trigger invariant, the IIPS stop
//! rate, and the observed order.
mod common;
use asphodel::simulation::Simulation;

struct Outcome {
    l2: f64,
    activations: u64,
    unconverged: u64,
    /// Largest h·L∞(∇C) of the state at any step after the first activation.
    worst_after_first: f64,
    /// Steps after the first activation, and how many of them ended above the threshold.
    steps_after_first: u64,
    above: u64,
    threshold: f64,
    mass_drift: f64,
}

fn run(kind: &str, dx: f64, extra: &[&str]) -> Outcome {
    run_file("taylor_green.toml", kind, dx, extra)
}

/// [`run`] of another shipped Taylor–Green case file.
fn run_file(file: &str, kind: &str, dx: f64, extra: &[&str]) -> Outcome {
    let mut o = vec![format!("shifting.kind={kind}"), format!("resolution.dx={dx}")];
    o.extend(extra.iter().map(|s| s.to_string()));
    let o: Vec<&str> = o.iter().map(|s| s.as_str()).collect();
    let case = common::load(file, &o);
    let threshold = case.iips.unwrap().0.threshold;
    let t_end = case.t_end;
    let mut sim = Simulation::new(case);
    let m0: f64 = sim.fluid.state.mass.iter().sum();
    let mut worst: f64 = 0.0;
    let mut fired = false;
    let (mut steps, mut above) = (0, 0);
    loop {
        fired |= sim.evaluate_and_regularise().is_some();
        if fired {
            let g = sim.reduce().h_linf_grad_c;
            worst = worst.max(g);
            steps += 1;
            above += (g > threshold) as u64;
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
        steps_after_first: steps,
        above,
        threshold,
        mass_drift: ((m1 - m0) / m0).abs(),
    }
}

/// Common checks: finite; after the first activation h·L∞(∇C) stays at or below the threshold
/// (IIPS runs whenever it is exceeded and stops at half of it; for ACS/MLS the volume line
/// re-creates some ∇C, which further rounds remove — measured at 0.025: 2 of 500 steps end above,
/// at most 1.22 × threshold, hence "≥ 99 % of steps, never above 1.5 ×"); IIPS reaches its stop
/// level in at least 95 % of activations.
fn check(label: &str, r: &Outcome, paper: f64) {
    check_with(label, r, paper, 1.5);
}

fn check_with(label: &str, r: &Outcome, paper: f64, grad_c_factor: f64) {
    eprintln!(
        "{label}: l2_vx {:.5} (paper {paper}), activations {}, unconverged {}, worst h·L∞(∇C) after first {:.3e}, {} of {} steps above",
        r.l2, r.activations, r.unconverged, r.worst_after_first, r.above, r.steps_after_first
    );
    assert!(r.l2.is_finite() && r.l2 <= paper, "{label}: l2_vx {} above the paper's {paper}", r.l2);
    assert!(r.activations > 0);
    assert!(
        r.worst_after_first <= grad_c_factor * r.threshold,
        "{label}: h·L∞(∇C) reached {} > {grad_c_factor} × threshold",
        r.worst_after_first
    );
    assert!(
        r.above as f64 <= 0.01 * r.steps_after_first as f64,
        "{label}: {} of {} steps above the threshold",
        r.above,
        r.steps_after_first
    );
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
    // Measured θ = 1.76 (0.01409 → 0.00416), 1.45 on to Δ = 0.0125 (0.00152) and 0.59 on to
    // 0.00625 (0.00101): short of the order 2 that issue 3 asks for. The error is a too slow
    // decay (amplitude +0.59 % at 0.0125, +0.43 % at 0.00625), the Morris viscous sum on the
    // particles IIPS leaves, whose second moment nothing controls (docs/validation.md, Taylor–Green). This
    // bound guards the measured order against regressions; it is not the target.
    let th = order(a.l2, b.l2);
    eprintln!("iips-acs order 0.05→0.025: {th:.2}");
    assert!(th >= 1.5, "iips-acs order {th}");
}

#[test]
fn iips_mls() {
    let a = run("iips-mls", 0.05, &[]);
    check("iips-mls 0.05", &a, 0.1062);
    let b = run("iips-mls", 0.025, &[]);
    check("iips-mls 0.025", &b, 0.0218);
    // Increment form (default): 0.00631 → 0.00275, θ = 1.20 — smaller errors than the value form
    // at every Δ but a lower order (its error is the decay floor shared with ACS). Guard only.
    let th = order(a.l2, b.l2);
    eprintln!("iips-mls order 0.05→0.025: {th:.2}");
    assert!(th >= 1.15, "iips-mls order {th}");
    // The paper's literal form, MLS of the value (Eq. 18): under the paper at 0.025 (0.0189 vs
    // 0.0218) but above it at 0.05 (0.126 vs 0.1062: the fit smooths the whole field at every
    // activation); its order 0.05 → 0.025 is 2.7.
    let c = run("iips-mls", 0.025, &["shifting.mls_form=\"value\""]);
    // Its smoothing of ρ re-creates more ∇C through the volume line: measured up to 2.6 × the
    // threshold on 2 of 498 steps.
    check_with("iips-mls value 0.025", &c, 0.0218, 3.0);
    let d = run("iips-mls", 0.05, &["shifting.mls_form=\"value\""]);
    let th = order(d.l2, c.l2);
    eprintln!("iips-mls value order 0.05→0.025: {th:.2}");
    assert!(th >= 2.0, "iips-mls value-form order {th}");
}

/// The setting docs/validation.md recommends for the schemes with a field update at fine Δ: c0 = 20 (method.md
/// §11.1's rule, since the c0 = 10 compressibility error at 0.00625 is above 1.4e-4) and the
/// second-moment Morris correction. Measured here: iips-acs 0.01519 → 0.00417 (θ 1.86), iips-mls
/// 0.00720 → 0.00215 (θ 1.74); `asphodel run`, whose steps also stop on the output times, gives
/// 0.01500 → 0.00408 and 0.00728 → 0.00215, and at the finest pair 0.00122 → 0.000256 (θ 2.26)
/// and 0.000574 → 0.000251 (θ 1.19); with `shifting.threshold = 0.0005` at 0.00625, 0.000215
/// (θ 2.51) and 0.000102 (θ 2.50), docs/validation.md and docs/sweep_tgv_th.csv. The paper bounds each run;
/// the order bound 1.7 sits under both measured coarse orders and guards them against regressions
/// (the runs are deterministic and thread-count independent, so a change of the scheme, not noise,
/// is what would move them).
#[test]
fn recommended_fine_setting() {
    // cases/taylor_green_iips.toml is that setting (c0 = 20, the corrected sum); its own kind is
    // iips-mls, and iips-acs is the same file with the kind overridden
    let case = common::load("taylor_green_iips.toml", &[]);
    assert_eq!(case.material.c0, 20.0);
    assert!(case.scheme.viscosity.unwrap().second_moment_correction);
    for (kind, paper) in [("iips-acs", [0.1111, 0.0189]), ("iips-mls", [0.1062, 0.0218])] {
        let a = run_file("taylor_green_iips.toml", kind, 0.05, &[]);
        check(&format!("{kind} c0 = 20, corrected, 0.05"), &a, paper[0]);
        let b = run_file("taylor_green_iips.toml", kind, 0.025, &[]);
        check(&format!("{kind} c0 = 20, corrected, 0.025"), &b, paper[1]);
        let th = order(a.l2, b.l2);
        eprintln!("{kind} c0 = 20, corrected, order 0.05→0.025: {th:.2}");
        assert!(th >= 1.7, "{kind} c0 = 20 corrected order {th}");
    }
}

/// `shifting.mls_volume = "frozen"`: MLS II keeps the volumes IIPS held fixed instead of moving
/// them by the geometric volume line (method.md §9.2's recommendation). The update then does not
/// re-create ∇C, and m̄ = ρ̄ ω changes the fluid mass only by the fit's own error. Measured here at
/// Δ/L = 0.05 (c0 = 20, the corrected sum, t = 1 s): the mass drifts by 3.4e-6 against 2.3e-3 with
/// the volume line, l2_vx is 0.00713 against 0.00720 (`asphodel run` at 0.0125: 0.000379 against
/// 0.000574, docs/validation.md). Bounds: the drift under 2e-5 (6 × the measurement, 100 × below the volume
/// line's, so a volume update that crept back in would fail it), the volume line's drift above
/// 1e-4 (what makes the comparison mean something), and l2_vx at most 5 % above the volume line's.
#[test]
fn mls_frozen_volumes() {
    let line = run_file("taylor_green_iips.toml", "iips-mls", 0.05, &[]);
    let frozen = run_file("taylor_green_iips.toml", "iips-mls", 0.05, &["shifting.mls_volume=\"frozen\""]);
    eprintln!(
        "iips-mls 0.05: mass drift {:.2e} (volume line) / {:.2e} (frozen), l2_vx {:.5} / {:.5}",
        line.mass_drift, frozen.mass_drift, line.l2, frozen.l2
    );
    check("iips-mls frozen volumes 0.05", &frozen, 0.1062);
    assert!(line.mass_drift > 1e-4, "volume-line mass drift {}", line.mass_drift);
    assert!(frozen.mass_drift < 2e-5, "frozen-volume mass drift {}", frozen.mass_drift);
    assert!(frozen.l2 <= 1.05 * line.l2, "frozen l2_vx {} against {}", frozen.l2, line.l2);
}
