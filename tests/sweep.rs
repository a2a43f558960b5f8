//! `asphodel sweep`, `plot` and `report` on a small sweep (two resolutions × two schemes,
//! coarse and short).
mod common;
use std::process::Command;

#[test]
fn small_sweep_table_figures_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let case = common::case_path("taylor_green.toml");
    // A coarse, short TGV sweep over `kinds` into `out`, with `extra` arguments.
    let sweep = |kinds: &str, extra: &[&str]| {
        let kinds = format!("shifting.kind={kinds}");
        Command::new(env!("CARGO_BIN_EXE_asphodel"))
            .args(["sweep", case.to_str().unwrap(), "--vary", "resolution.dx=0.05,0.025", "--vary", &kinds])
            .args(["--set", "time.t_end=0.05", "--set", "output.dt=0.05", "--threads", "1"])
            .args(["--out", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = sweep("explicit,iips-acs", &["--jobs", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let t = asphodel::post::table::Table::read(&out.join("sweep.csv")).unwrap();
    assert_eq!(t.keys, vec!["resolution.dx", "shifting.kind"]);
    assert_eq!(t.rows.len(), 4);
    let combos: Vec<(String, String)> = t.rows.iter().map(|r| (r.varied[0].clone(), r.varied[1].clone())).collect();
    for c in [("0.05", "explicit"), ("0.05", "iips-acs"), ("0.025", "explicit"), ("0.025", "iips-acs")] {
        assert!(combos.contains(&(c.0.to_string(), c.1.to_string())), "missing {c:?}");
    }
    for r in &t.rows {
        assert_eq!(r.fields.len(), asphodel::post::table::fixed_columns().len());
        assert_eq!(r.fields[0], "completed");
        assert!(t.num(r, "l2_vx").unwrap() > 0.0 && t.num(r, "wall_time_s").unwrap() > 0.0);
        let kind = &r.varied[1];
        assert_eq!(t.num(r, "iips_activations").is_some(), kind == "iips-acs", "{kind}");
        // The observed order against the next-coarser run of the same scheme, from its own columns.
        if r.varied[0] == "0.025" {
            let coarse = t.rows.iter().find(|q| q.varied[0] == "0.05" && &q.varied[1] == kind).unwrap();
            let expect = (t.num(coarse, "l2_vx").unwrap() / t.num(r, "l2_vx").unwrap()).ln() / 2f64.ln();
            assert!((t.num(r, "order").unwrap() - expect).abs() < 1e-3, "order {:?} vs {expect}", t.num(r, "order"));
        } else {
            assert!(t.num(r, "order").is_none());
        }
    }
    for f in asphodel::post::plot::FIGURES {
        let m = std::fs::metadata(out.join(f)).unwrap();
        assert!(m.len() > 1000, "{f} is {} bytes", m.len());
    }
    // Every run has its own folder with a summary.
    assert_eq!(std::fs::read_dir(out.join("runs")).unwrap().count(), 4);

    // report prints every run; plot redraws the figures.
    let rep = Command::new(env!("CARGO_BIN_EXE_asphodel")).args(["report", out.to_str().unwrap()]).output().unwrap();
    let text = String::from_utf8_lossy(&rep.stdout);
    assert_eq!(rep.status.code(), Some(0));
    assert_eq!(text.lines().count(), 5, "{text}");
    assert!(text.contains("iips-acs") && text.contains("0.025"));
    std::fs::remove_file(out.join("phases.png")).unwrap();
    let p = Command::new(env!("CARGO_BIN_EXE_asphodel")).args(["plot", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(p.status.code(), Some(0));
    assert!(out.join("phases.png").exists());
    // --resume keeps the four completed runs (same case, overrides, version) and runs only the
    // two new ones; the kept rows carry the first sweep's numbers unchanged.
    let mtime = |p: &std::path::Path| std::fs::metadata(p.join("summary.json")).unwrap().modified().unwrap();
    let kept_dir = out.join("runs").join("resolution.dx=0.05__shifting.kind=iips-acs");
    let before = mtime(&kept_dir);
    let o = sweep("explicit,iips-acs,iips", &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert_eq!(err.matches("kept from an earlier sweep").count(), 4, "{err}");
    assert_eq!(mtime(&kept_dir), before);
    let t2 = asphodel::post::table::Table::read(&out.join("sweep.csv")).unwrap();
    assert_eq!(t2.rows.len(), 6);
    for r in &t.rows {
        let q = t2.rows.iter().find(|q| q.varied == r.varied).unwrap();
        assert_eq!(q.fields, r.fields, "{:?}", r.varied);
    }
    assert!(t2.rows.iter().filter(|q| q.varied[1] == "iips").all(|q| q.fields[0] == "completed"));

    // report on a single run
    let run_dir = std::fs::read_dir(out.join("runs")).unwrap().next().unwrap().unwrap().path();
    let rep =
        Command::new(env!("CARGO_BIN_EXE_asphodel")).args(["report", run_dir.to_str().unwrap()]).output().unwrap();
    let text = String::from_utf8_lossy(&rep.stdout);
    assert!(text.contains("particles") && text.contains("l2_vx") && text.contains("phases"), "{text}");
    // a window that is not a positive width is an input error
    let rep = Command::new(env!("CARGO_BIN_EXE_asphodel"))
        .args(["report", run_dir.to_str().unwrap(), "--cd-window", "0"])
        .output()
        .unwrap();
    assert_eq!(rep.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&rep.stderr).contains("--cd-window = 0"));
}

/// A sweep with an invalid value anywhere is rejected before anything runs or is created.
#[test]
fn invalid_sweep_value_creates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let case = common::case_path("taylor_green.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_asphodel"))
        .args(["sweep", case.to_str().unwrap(), "--vary", "resolution.dx=0.05,-1", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("resolution.dx"));
    assert!(!out.exists());
}

/// A run that fails is a row with its status (and no error norms: they are not at t_end), not a
/// crashed sweep, and the sweep exits 1 once everything is written; `--collect` runs nothing and
/// tabulates the folders as they are (exit 0).
#[test]
fn failed_rows_and_collect() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let case = common::case_path("taylor_green.toml");
    // a 45 % jitter without shifting leaves a 1 % density band before t = 1 (exit 3, as in
    // tests/robustness.rs) and stays inside a 50 % band
    let sweep = |bands: &str, extra: &[&str]| {
        let bands = format!("guard.density_band={bands}");
        Command::new(env!("CARGO_BIN_EXE_asphodel"))
            .args(["sweep", case.to_str().unwrap(), "--vary", &bands, "--threads", "1"])
            .args(["--set", "setup.perturbation=0.45", "--set", "shifting.kind=none"])
            .args(["--set", "output.dt=0.5", "--out", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    // the failed run makes the sweep exit 1 (after the table is written), naming it
    let o = sweep("0.01,0.5", &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("1 of 2 runs of the sweep did not complete: guard.density_band=0.01 (failed (exit 3))"),
        "{err}"
    );
    let t = asphodel::post::table::Table::read(&out.join("sweep.csv")).unwrap();
    let row = |t: &asphodel::post::table::Table, v: &str| t.rows.iter().find(|r| r.varied[0] == v).unwrap().clone();
    let (bad, good) = (row(&t, "0.01"), row(&t, "0.5"));
    assert_eq!(bad.fields[0], "failed (exit 3)");
    assert!(t.num(&bad, "l2_vx").is_none() && t.num(&bad, "steps").unwrap() > 0.0);
    assert_eq!(good.fields[0], "completed");
    assert!(t.num(&good, "l2_vx").unwrap() > 0.0);

    let o = sweep("0.01,0.5,0.9", &["--collect"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let t2 = asphodel::post::table::Table::read(&out.join("sweep.csv")).unwrap();
    assert_eq!(t2.rows.len(), 3);
    assert_eq!(row(&t2, "0.5").fields, good.fields);
    assert_eq!(row(&t2, "0.01").fields[0], "failed");
    assert_eq!(row(&t2, "0.9").fields[0], "not run");
    assert!(row(&t2, "0.9").fields[1..].iter().all(|f| f.is_empty()));
    assert!(!out.join("runs/guard.density_band=0.9").exists(), "--collect ran something");
}

/// A tied `--vary` (`k1:k2=a1:b1,…`) runs one case per tuple, crossed with the other lists; the key
/// tied to resolution.dx is part of the refinement path, so the order is still taken against the
/// next-coarser Δ of the same scheme. Malformed tuples and a key varied twice are input errors.
#[test]
fn tied_vary_refines_a_key_with_the_resolution() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let case = common::case_path("taylor_green.toml");
    let sweep = |out: &std::path::Path, vary: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_asphodel"));
        c.args(["sweep", case.to_str().unwrap()]);
        for v in vary {
            c.args(["--vary", v]);
        }
        c.args(["--set", "time.t_end=0.05", "--set", "output.dt=0.05", "--threads", "1"])
            .args(["--out", out.to_str().unwrap()])
            .output()
            .unwrap()
    };
    let o =
        sweep(&out, &["resolution.dx:shifting.threshold=0.05:0.004,0.025:0.002", "shifting.kind=iips-acs,iips-mls"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let t = asphodel::post::table::Table::read(&out.join("sweep.csv")).unwrap();
    assert_eq!(t.keys, vec!["resolution.dx", "shifting.threshold", "shifting.kind"]);
    // 2 tuples × 2 kinds, not the 2 × 2 × 2 of a cartesian product
    assert_eq!(t.rows.len(), 4);
    for r in &t.rows {
        assert_eq!(r.fields[0], "completed");
        let dir = out.join("runs").join(format!(
            "resolution.dx={}__shifting.threshold={}__shifting.kind={}",
            r.varied[0], r.varied[1], r.varied[2]
        ));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        let ov: Vec<&str> = s["overrides"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
        assert!(ov.contains(&format!("shifting.threshold={}", r.varied[1]).as_str()), "{ov:?}");
        assert_eq!(t.series(r), format!("kind={}", r.varied[2]));
        if r.varied[0] == "0.025" {
            assert_eq!(r.varied[1], "0.002");
            let coarse = t.rows.iter().find(|q| q.varied[0] == "0.05" && q.varied[2] == r.varied[2]).unwrap();
            let expect = (t.num(coarse, "l2_vx").unwrap() / t.num(r, "l2_vx").unwrap()).ln() / 2f64.ln();
            assert!((t.num(r, "order").unwrap() - expect).abs() < 1e-3, "order {:?} vs {expect}", t.num(r, "order"));
        }
    }
    // input errors: exit 2, a message naming the flag, nothing created
    let out2 = dir.path().join("none");
    for (vary, msg) in [
        (vec!["resolution.dx:shifting.threshold=0.05:0.004,0.025"], "has 1 part(s) for the 2 key(s)"),
        (vec!["resolution.dx=0.05", "resolution.dx:shifting.threshold=0.05:0.004"], "varied twice"),
    ] {
        let o = sweep(&out2, &vary);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(msg), "{err}");
        assert!(!out2.exists());
    }
}

/// Every dataset of a snapshot file, as raw bytes per name (for bitwise comparisons).
fn snapshot_bytes(path: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let f = hdf5::File::open(path).unwrap();
    let mut names = f.member_names().unwrap();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let d = f.dataset(&n).unwrap();
            let bytes = match d.dtype().unwrap().size() {
                1 => d.read_raw::<u8>().unwrap(),
                4 => d.read_raw::<u32>().unwrap().iter().flat_map(|v| v.to_le_bytes()).collect(),
                _ => d.read_raw::<u64>().unwrap().iter().flat_map(|v| v.to_le_bytes()).collect(),
            };
            (n, bytes)
        })
        .collect()
}

/// SIGINT in the middle of a sweep stops its run the way `run` does (exit 130, the run's status
/// "interrupted", the rest "not run", sweep.csv written); `--resume` continues the interrupted run
/// from its last snapshot and runs the rest; every run then equals, bit for bit, the same run of
/// an uninterrupted sweep (final snapshot datasets, steps, error norms, conservation sums).
#[test]
fn interrupted_sweep_resumes_bitwise() {
    let dir = tempfile::tempdir().unwrap();
    let case = common::case_path("taylor_green.toml");
    let args = |out: &std::path::Path| -> Vec<String> {
        ["sweep", case.to_str().unwrap(), "--vary", "shifting.kind=explicit,iips-acs", "--threads", "1"]
            .iter()
            .map(|s| s.to_string())
            .chain(
                ["--set", "resolution.dx=0.025", "--set", "time.t_end=0.6", "--set", "output.dt=0.05"]
                    .map(String::from),
            )
            .chain(["--out".to_string(), out.display().to_string()])
            .collect()
    };
    let bin = env!("CARGO_BIN_EXE_asphodel");
    let full = dir.path().join("full");
    let o = Command::new(bin).args(args(&full)).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));

    let cut = dir.path().join("cut");
    let child = Command::new(bin).args(args(&cut)).stderr(std::process::Stdio::piped()).spawn().unwrap();
    // wait until the first run has written its third snapshot, then interrupt
    let first = cut.join("runs/shifting.kind=explicit/snapshots/snap_000002.h5");
    let t0 = std::time::Instant::now();
    while !first.exists() {
        assert!(t0.elapsed().as_secs() < 120, "the first run never reached its third snapshot");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let t = asphodel::post::table::Table::read(&cut.join("sweep.csv")).unwrap();
    let status =
        |t: &asphodel::post::table::Table, k: &str| t.rows.iter().find(|r| r.varied[0] == k).unwrap().fields[0].clone();
    assert_eq!(status(&t, "explicit"), "interrupted", "{err}");
    assert_eq!(status(&t, "iips-acs"), "not run");

    let o = Command::new(bin).args(args(&cut)).arg("--resume").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("continued from its last snapshot"), "{err}");
    for kind in ["explicit", "iips-acs"] {
        let (a, b) = (full.join(format!("runs/shifting.kind={kind}")), cut.join(format!("runs/shifting.kind={kind}")));
        let sum = |d: &std::path::Path| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
        };
        let (sa, sb) = (sum(&a), sum(&b));
        assert_eq!(sb["status"], "completed");
        for k in ["steps", "errors", "conservation", "h_linf_grad_c"] {
            assert_eq!(sa[k], sb[k], "{kind}: {k}");
        }
        let last = "snapshots/snap_000012.h5";
        assert_eq!(snapshot_bytes(&a.join(last)), snapshot_bytes(&b.join(last)), "{kind}: final snapshot");
    }
    let resumed = asphodel::post::table::Table::read(&cut.join("sweep.csv")).unwrap();
    assert!(resumed.rows.iter().all(|r| r.fields[0] == "completed"));
}

/// A tank sweep: sweep.csv has the C_D columns of its body (window means, peak, late mean), and
/// the L2 figures, which have no data for a case without an exact solution, are not written.
#[test]
fn tank_sweep_has_cd_columns_and_no_empty_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let case = common::case_path("moving_box.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_asphodel"))
        .args(["sweep", case.to_str().unwrap(), "--vary", "shifting.kind=explicit,none", "--threads", "1"])
        .args(["--set", "resolution.dx=0.1", "--set", "time.t_end=1.2", "--set", "output.dt=0.6"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let t = asphodel::post::table::Table::read(&out.join("sweep.csv")).unwrap();
    for c in ["cd_square_t1", "cd_square_peak", "cd_square_late"] {
        assert!(t.col(c).is_some(), "no column {c} in {:?}", t.columns);
    }
    for r in &t.rows {
        let runs = out.join("runs").join(format!("shifting.kind={}", r.varied[0]));
        let series = asphodel::post::plot::read_cd(&runs).unwrap();
        let peak = series[0].1.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        assert!((t.num(r, "cd_square_peak").unwrap() / peak - 1.0).abs() < 1e-6, "peak from forces.csv");
        assert!(t.num(r, "cd_square_t1").unwrap().is_finite());
    }
    assert!(!out.join("l2_vs_dx.png").exists() && !out.join("l2_vs_wall_time.png").exists());
    assert!(out.join("phases.png").exists());
    assert!(err.contains("l2_vs_dx.png: not drawn"), "{err}");
}

/// `--print-commands` prints one `asphodel run` line per combination and runs nothing; a printed
/// line run by the shell makes the same run as the sweep would (same folder, same overrides), and
/// `--collect` then tabulates it.
#[test]
fn print_commands_runs_nothing_and_the_lines_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let case = common::case_path("taylor_green.toml");
    let base = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_asphodel"))
            .args(["sweep", case.to_str().unwrap(), "--vary", "shifting.kind=explicit,iips-mls"])
            .args(["--vary", "resolution.dx=0.05", "--set", "time.t_end=0.05", "--set", "output.dt=0.05"])
            .args(["--out", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = base(&["--print-commands"]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(!out.exists(), "--print-commands created the sweep folder");
    assert!(lines.iter().all(|l| l.starts_with("asphodel run ") && l.contains("--set shifting.kind=")));
    // run the first line as a shell would, with this build's binary
    let line = lines[0].replacen("asphodel", env!("CARGO_BIN_EXE_asphodel"), 1);
    let o = Command::new("sh").args(["-c", &format!("{line} --quiet")]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{line}: {}", String::from_utf8_lossy(&o.stderr));
    let o = base(&["--collect"]);
    assert_eq!(o.status.code(), Some(0));
    let t = asphodel::post::table::Table::read(&out.join("sweep.csv")).unwrap();
    let row = |k: &str| t.rows.iter().find(|r| r.varied[0] == k).unwrap().fields[0].clone();
    assert_eq!(row("explicit"), "completed");
    assert_eq!(row("iips-mls"), "not run");
}
