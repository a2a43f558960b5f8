//! Generated and mutated case files: loading never panics, and every rejection is an input error
//! (exit code 2) with a message.
mod common;
use asphodel::case::Case;
use proptest::prelude::*;
use std::path::Path;

fn shipped() -> String {
    std::fs::read_to_string(common::case_path("taylor_green.toml")).unwrap()
}

/// Keys a mutation may target (including ones that do not exist).
const KEYS: &[&str] = &[
    "resolution.dx",
    "resolution.h_over_dx",
    "fluid.c0",
    "fluid.nu",
    "fluid.rho0",
    "fluid.gamma",
    "time.t_end",
    "time.cfl",
    "time.integrator",
    "shifting.kind",
    "shifting.threshold",
    "shifting.stop",
    "shifting.max_outer",
    "shifting.rtol",
    "shifting.localise",
    "shifting.localise_fraction",
    "shifting.localise_rings",
    "shifting.stall",
    "shifting.inner_goal",
    "output.dt",
    "output.diagnostics_every",
    "setup.kind",
    "setup.length",
    "setup.perturbation",
    "riemann.dissipation",
    "reconstruction.limiter",
    "guard.density_band",
    "resolution.dxx",
    "bogus.key",
];

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| format!("{v:?}")),
        (-1e3f64..1e3).prop_map(|v| format!("{v}")),
        any::<i64>().prop_map(|v| v.to_string()),
        Just("true".to_string()),
        "[a-z-]{0,12}".prop_map(|s| format!("\"{s}\"")),
        Just("[1.0, 2.0]".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-0.0".to_string()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Overrides of any key with any value: Ok, or an input error; never a panic.
    #[test]
    fn overrides_never_panic(k in proptest::sample::select(KEYS), v in value(), k2 in proptest::sample::select(KEYS), v2 in value()) {
        let o = vec![format!("{k}={v}"), format!("{k2}={v2}")];
        match Case::from_str(&shipped(), Path::new("taylor_green.toml"), &o) {
            Ok(c) => prop_assert!(c.dx > 0.0 && c.t_end > 0.0 && c.cfl > 0.0),
            Err(e) => {
                prop_assert_eq!(e.exit_code(), 2, "{}", e);
                prop_assert!(!e.to_string().is_empty());
            }
        }
    }

    /// The shipped file with a line deleted, duplicated or cut short, or random bytes inserted.
    #[test]
    fn mutated_files_never_panic(line in 0usize..40, cut in 0usize..30, op in 0u8..4, junk in "[ -~]{0,20}") {
        let text = shipped();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let l = line % lines.len();
        match op {
            0 => { lines.remove(l); }
            1 => { let d = lines[l].clone(); lines.insert(l, d); }
            2 => { let s = &lines[l]; let n = s.char_indices().nth(cut).map(|(i, _)| i).unwrap_or(s.len()); lines[l] = s[..n].to_string(); }
            _ => { lines.insert(l, junk.clone()); }
        }
        let mutated = lines.join("\n");
        if let Err(e) = Case::from_str(&mutated, Path::new("mutated.toml"), &[]) {
            prop_assert_eq!(e.exit_code(), 2, "{}", e);
            prop_assert!(e.to_string().contains("mutated.toml") || e.to_string().contains("--set"), "{}", e);
        }
    }
}
