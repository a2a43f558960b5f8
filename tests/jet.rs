//! The impinging jet (method.md §11.3, §10.3–§10.5) from the shipped `impinging_jet.toml`:
//! inflow, outflow, free surface and the plate pressure against Taylor's solution.
mod common;
use asphodel::case::Case;
use asphodel::driver::{self, RunOptions};
use serde_json::{json, Value};

const REFERENCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/jet_plate.json");

/// The plate profile kept as the regression quantity: x/H ∈ [−2, 2] (the stagnation region,
/// where the film is several particles thick), every H/4.
fn profile(summary: &Value) -> Vec<(f64, f64)> {
    let x: Vec<f64> = serde_json::from_value(summary["plate"]["x_over_h"].clone()).unwrap();
    let p: Vec<f64> = serde_json::from_value(summary["plate"]["p_over_rho_u2"].clone()).unwrap();
    x.into_iter().zip(p).filter(|(x, _)| x.abs() <= 2.0 + 1e-9 && (x * 4.0 - (x * 4.0).round()).abs() < 1e-9).collect()
}

fn run_jet(kind: &str, dir: &std::path::Path) -> Value {
    let o = vec![format!("shifting.kind={kind}"), format!("output.dir=\"{}\"", dir.display()), "output.dt=0.15".into()];
    let case = Case::load(&common::case_path("impinging_jet.toml"), &o).expect("shipped case loads");
    let report = driver::run(case, &RunOptions { quiet: true, ..Default::default() })
        .unwrap_or_else(|e| panic!("{kind}: the jet run failed: {e}"));
    report.summary
}

/// A jet at H/Δ = 10 to tU/L = 3 for one kind of shifting (a test each for explicit shifting,
/// IIPS-ACS and IIPS-MLS, so that two run at once: a run of ~3 300 particles keeps two cores
/// only partly busy):
/// * every step passes the guard (finite, density in band, nothing through the plate): the run
///   completes;
/// * the mass balance M(t) − M(0) = M_in − M_out + ΔM_update closes to 1e-10 of M(0) (each term
///   is booked where it happens, so only round-off is left: measured ~1e-13);
/// * particles did enter and leave (the inlet and the outlet worked);
/// * P(0)/ρU², averaged over tU/L ∈ [2, 3], within 5 % of Taylor's 0.5 for iips-acs and iips-mls
///   (the bound);
/// * the averaged plate profile at x/H ∈ [−2, 2] matches the stored reference within 0.025
///   (5 % of the stagnation value). Measured on 2026-12-17: a round-off change (ρ(p*) by its
///   own series-and-Newton root instead of `powf`, within 1 ulp; tried and not kept) moved the profile by up to
///   0.011 (iips-acs at x/H = −1.75, the film's edge; explicit 0.003, iips-mls 0.004), because
///   the run passes through thresholds that amplify round-off (inlet creation, outlet removal,
///   free-surface detection, the IIPS trigger); the plain acoustic dissipation instead of the
///   limited one, a change of the scheme, moves it by up to 0.051. Thread counts do not move it
///   at all (the run is bitwise the same). The IIPS kinds were blessed again on 2026-12-25 when
///   the case file took `shifting.inner_goal = 0.9` and `max_inner = 1000`, a solver setting
///   that moved iips-acs by up to 0.029 (x/H = −2, the film's edge) and iips-mls by 0.009.
///   `ASPHODEL_BLESS=1` rewrites the kind's reference.
fn impinging_jet_coarse(kind: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let s = run_jet(kind, &tmp.path().join(kind));
    let ob = &s["open_boundaries"];
    let balance = ob["balance_error"].as_f64().unwrap();
    let p0 = s["plate"]["stagnation_p_over_rho_u2"].as_f64().unwrap();
    eprintln!(
        "{kind}: balance {balance:.2e}, in {} out {} particles, P(0)/ρU² = {p0:.4}, wall {:.1} s",
        ob["converted"], ob["removed"], s["wall_time_s"]
    );
    assert!(balance.abs() < 1e-10, "{kind}: mass balance off by {balance:e} of M(0)");
    assert!(ob["converted"].as_u64().unwrap() > 0 && ob["removed"].as_u64().unwrap() > 0, "{kind}: {ob}");
    if kind != "explicit" {
        assert!((p0 - 0.5).abs() < 0.05 * 0.5, "{kind}: P(0)/ρU² = {p0}");
    }
    let csv = std::fs::read_to_string(tmp.path().join(kind).join("plate_pressure.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 81, "{kind}: plate_pressure.csv rows");
    let p = profile(&s);
    let meta = json!({
        "version": env!("CARGO_PKG_VERSION"),
        "date": "2026-12-25",
        "produced_by": "ASPHODEL_BLESS=1 cargo test --release --test jet impinging_jet_coarse",
        "case": "cases/impinging_jet.toml (H/Δ = 10, to tU/L = 3)",
        "quantity": "p/(ρU²) on the plate averaged over tU/L ∈ [2, 3], at x/H = −2 … 2 every 0.25"
    });
    let Some(reference) = common::reference(REFERENCE, meta, &[(kind, json!(p))]) else { return };
    let r: Vec<(f64, f64)> = serde_json::from_value(reference[kind].clone()).unwrap();
    assert_eq!(r.len(), p.len());
    for ((x, a), (_, b)) in p.iter().zip(&r) {
        assert!((a - b).abs() <= 0.025, "{kind}: p/(ρU²) at x/H = {x}: {a} against the reference {b}");
    }
}

#[test]
fn impinging_jet_coarse_explicit() {
    impinging_jet_coarse("explicit");
}

#[test]
fn impinging_jet_coarse_iips_acs() {
    impinging_jet_coarse("iips-acs");
}

#[test]
fn impinging_jet_coarse_iips_mls() {
    impinging_jet_coarse("iips-mls");
}
