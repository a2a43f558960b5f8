#![allow(dead_code)]
use asphodel::case::Case;
use asphodel::simulation::Simulation;
use std::path::PathBuf;

pub fn case_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cases").join(name)
}

/// The shipped case `name` (a file in cases/) with overrides (never a copied case).
pub fn load(name: &str, overrides: &[&str]) -> Case {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Case::load(&case_path(name), &o).expect("shipped case loads")
}

/// The shipped Taylor–Green case with overrides.
pub fn tgv(overrides: &[&str]) -> Case {
    load("taylor_green.toml", overrides)
}

/// Runs a simulation in memory to t_end (no output), returning it.
pub fn run_to_end(case: Case) -> Simulation {
    let t_end = case.t_end;
    let mut sim = Simulation::new(case);
    while sim.t < t_end - 1e-12 * t_end {
        sim.evaluate_and_regularise();
        let dt = sim.stable_dt().min(t_end - sim.t);
        sim.advance(dt);
    }
    sim.evaluate_and_regularise();
    sim
}

/// A stored regression reference: with `ASPHODEL_BLESS=1` sets `meta` and `name: value…` in the
/// file at `path` (the other names it holds kept, so that tests of one name each can bless it in
/// turn) and returns `None` (the test then stops); otherwise returns the stored file.
pub fn reference(
    path: &str,
    meta: serde_json::Value,
    values: &[(&str, serde_json::Value)],
) -> Option<serde_json::Value> {
    if std::env::var("ASPHODEL_BLESS").is_ok() {
        // the tests of one binary run in parallel: one at a time reads and writes the file
        static FILE: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _one = FILE.lock().unwrap_or_else(|e| e.into_inner());
        let mut v = std::fs::read_to_string(path)
            .ok()
            .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
            .filter(|v| v.is_object())
            .unwrap_or_else(|| serde_json::json!({}));
        v["meta"] = meta;
        for (k, x) in values {
            v[*k] = x.clone();
        }
        std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
        return None;
    }
    Some(serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap())
}
