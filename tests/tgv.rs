//! Taylor–Green regression (method.md §11.1) from the shipped case with overrides, t = 1 s,
//! explicit Oger 2016 shifting, against the analytic field (S-16).
mod common;

fn l2(overrides: &[&str]) -> f64 {
    let sim = common::run_to_end(common::tgv(overrides));
    let r = sim.reduce();
    assert!((sim.t - 1.0).abs() < 1e-12);
    r.errors.unwrap().l2_vx
}

/// This implementation's values, measured on 2026-12-13 with cases/convergence.sh (2 threads;
/// 1 thread gives the same bits). Tolerance 1e-3 relative: round-off differences between
/// machines (libm's pow/exp/sin) were measured at ~3e-14 in l2_vx, while any change to the scheme
/// moves it by far more (η² = 0.01h² → 1e-4h² alone moved it by 13 %; the dissipation form by 9×).
const STORED_005_LIMITED: f64 = 0.017257899931694;
const STORED_005_FULL: f64 = 0.151908956035721;
const STORED_0025_LIMITED: f64 = 0.019358869085500;

fn close(a: f64, b: f64) -> bool {
    (a / b - 1.0).abs() < 1e-3
}

#[test]
fn tgv_dx005_explicit() {
    let lim = l2(&[]);
    // The numpy prototype of method.md §0 measured 0.0150 (with η² = 0.01h²); the paper's explicit
    // baseline is 0.1628. 0.03 leaves room for η² and the impedance-weighted p*, and still fails
    // on the plain dissipation form (0.15).
    assert!(lim <= 0.03, "l2_vx = {lim}");
    assert!(close(lim, STORED_005_LIMITED), "l2_vx = {lim} vs stored {STORED_005_LIMITED}");
    let full = l2(&["riemann.dissipation=\"full\""]);
    assert!(full > lim, "full {full} vs limited {lim}");
    assert!(close(full, STORED_005_FULL), "full l2_vx = {full} vs stored {STORED_005_FULL}");
}

#[test]
fn tgv_dx0025_explicit() {
    let lim = l2(&["resolution.dx=0.025"]);
    // The paper's explicit-shifting value at this Δ.
    assert!(lim <= 0.0556, "l2_vx = {lim}");
    assert!(close(lim, STORED_0025_LIMITED), "l2_vx = {lim} vs stored {STORED_0025_LIMITED}");
}
