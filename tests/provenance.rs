//! Provenance: every run folder holds `case.resolved.toml`, the case as it ran with every default
//! written out, which loads back into the same validated case and repeats the run bit for bit;
//! summary.json carries the schema version and the build's commit.
mod common;
use asphodel::case::resolved::{resolved_file, resolved_toml};
use asphodel::case::Case;
use asphodel::driver::{self, RunOptions};
use std::path::PathBuf;

/// The validated values of a case, without where it came from (file name, overrides) and with
/// its file resolved: two cases that print the same are the same run.
fn validated(mut c: Case) -> String {
    c.source = PathBuf::new();
    c.overrides.clear();
    c.file = resolved_file(&c);
    format!("{c:?}")
}

/// For each shipped case with overrides that exercise the defaults (IIPS keys, tank bodies, jet
/// lengths), the resolved file loads back into a case with the same validated values, and it is
/// a fixed point (resolving it again changes nothing but the comment line).
#[test]
fn resolved_case_loads_back_into_the_same_case() {
    let tmp = tempfile::tempdir().unwrap();
    for (file, set) in [
        ("taylor_green.toml", vec!["shifting.kind=\"iips-mls\"", "resolution.dx=0.025"]),
        ("taylor_green.toml", vec!["shifting.kind=\"explicit\""]),
        ("moving_box.toml", vec!["resolution.dx=0.05"]),
        ("impinging_jet.toml", vec!["resolution.dx=0.2", "shifting.kind=\"none\""]),
        ("hydrostatic.toml", vec![]),
    ] {
        let o: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let case = Case::load(&common::case_path(file), &o).unwrap();
        let text = resolved_toml(&case).unwrap();
        let path = tmp.path().join(format!("{}.resolved.toml", case.name));
        std::fs::write(&path, &text).unwrap();
        let again = Case::load(&path, &[]).unwrap_or_else(|e| panic!("{file} {set:?}: resolved case refused: {e}"));
        let text2 = resolved_toml(&again).unwrap();
        let body = |t: &str| t.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n");
        assert_eq!(body(&text), body(&text2), "{file} {set:?}: not a fixed point");
        assert_eq!(validated(case), validated(again), "{file} {set:?}: the resolved file is another case");
    }
}

/// A short Taylor–Green run with overrides writes case.resolved.toml; running that file gives
/// the same steps and bitwise the same error norms and conservation sums; summary.json names the
/// schema version and a commit.
#[test]
fn a_run_repeated_from_its_resolved_case_is_bitwise_the_same() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let set =
        ["time.t_end=0.1", "resolution.dx=0.025", "fluid.c0=20.0", format!("output.dir=\"{}\"", a.display()).leak()];
    let o: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let s1 = driver::run(
        Case::load(&common::case_path("taylor_green.toml"), &o).unwrap(),
        &RunOptions { quiet: true, ..Default::default() },
    )
    .unwrap()
    .summary;
    let resolved = a.join("case.resolved.toml");
    assert!(resolved.is_file());
    let b = tmp.path().join("b");
    let mut case = Case::load(&resolved, &[]).unwrap();
    case.output_dir = b.clone();
    let s2 = driver::run(case, &RunOptions { quiet: true, ..Default::default() }).unwrap().summary;
    assert_eq!(s1["steps"], s2["steps"]);
    assert_eq!(s1["errors"], s2["errors"]);
    assert_eq!(s1["conservation"], s2["conservation"]);
    assert_eq!(s1["schema_version"], asphodel::SCHEMA_VERSION);
    let commit = s1["git_commit"].as_str().unwrap();
    assert!(commit == "unknown" || commit.len() >= 40, "git_commit = {commit}");
    assert_eq!(commit, asphodel::GIT_COMMIT);
}
