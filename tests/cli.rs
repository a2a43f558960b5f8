//! The command line: bad input exits 2, names the key and creates nothing; `check` creates
//! nothing; a short run writes every output file and HDF5 reads them back.
mod common;
use std::path::Path;
use std::process::{Command, Output};

fn asphodel(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_asphodel")).args(args).current_dir(cwd).output().unwrap()
}

fn case() -> String {
    common::case_path("taylor_green.toml").display().to_string()
}

fn assert_rejected(extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut args = vec!["run", case().leak() as &str, "--quiet", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = asphodel(&args, dir.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{extra:?}: stderr {err}");
    for n in needles {
        assert!(err.contains(n), "{extra:?}: `{n}` not in: {err}");
    }
    assert!(!out.exists(), "{extra:?}: output folder created");
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "{extra:?}: something was created");
}

#[test]
fn malformed_input_exits_2_and_creates_nothing() {
    // unknown key, with a suggestion
    assert_rejected(&["--set", "resolution.dxx=0.1"], &["dxx", "did you mean `dx`"]);
    // wrong type
    assert_rejected(&["--set", "fluid.c0=\"fast\""], &["c0"]);
    // unphysical values
    assert_rejected(&["--set", "resolution.dx=-1"], &["resolution.dx", "-1", "> 0"]);
    assert_rejected(&["--set", "resolution.h_over_dx=4"], &["resolution.h_over_dx", "[1, 3]"]);
    assert_rejected(&["--set", "fluid.c0=0"], &["fluid.c0"]);
    assert_rejected(&["--set", "time.t_end=0"], &["time.t_end"]);
    // periodic length not a whole multiple of dx
    assert_rejected(&["--set", "resolution.dx=0.03"], &["resolution.dx", "whole multiple"]);
    // unknown variant names the allowed ones
    assert_rejected(&["--set", "shifting.kind=\"sideways\""], &["sideways", "explicit"]);
    assert_rejected(&["--threads", "0"], &["--threads"]);
}

#[test]
fn malformed_file_names_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("bad.toml");
    std::fs::write(&f, "[setup]\nkind = \"taylor_green\"\n[resolution]\ndx = 0.05\nh_over_dxx = 2.0\n").unwrap();
    let o = asphodel(&["run", f.to_str().unwrap(), "--quiet"], dir.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.toml") && err.contains("line 5") && err.contains("h_over_dxx"), "{err}");
    assert!(err.contains("did you mean `h_over_dx`"), "{err}");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn check_prints_summary_and_creates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let o = asphodel(&["check", &case(), "--set", "resolution.dx=0.025"], dir.path());
    let s = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0));
    for n in [
        "particles   1600",
        "dx = 0.025",
        "h = 0.05",
        "c0 = 10",
        "dt ≈",
        "steps ≈",
        "viscosity(morris1997",
        "shifting(explicit oger2016",
    ] {
        assert!(s.contains(n), "`{n}` not in: {s}");
    }
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());
}

#[test]
fn run_writes_snapshots_index_diagnostics_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = asphodel(
        &[
            "run",
            &case(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "time.t_end=0.05",
            "--set",
            "output.dt=0.025",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let xmf = std::fs::read_to_string(out.join("snapshots.xmf")).unwrap();
    for k in 0..3 {
        let name = format!("snapshots/snap_{k:06}.h5");
        assert!(xmf.contains(&name), "{name} not indexed");
        let f = hdf5::File::open(out.join(&name)).unwrap();
        let pos = f.dataset("position").unwrap();
        assert_eq!(pos.shape(), vec![400, 2]);
        for d in ["velocity", "grad_c", "momentum"] {
            assert_eq!(f.dataset(d).unwrap().shape(), vec![400, 2]);
        }
        for d in ["density", "pressure", "volume", "mass", "id"] {
            assert_eq!(f.dataset(d).unwrap().shape(), vec![400]);
        }
        let t: f64 = f.attr("time").unwrap().read_scalar().unwrap();
        assert!((t - 0.025 * k as f64).abs() < 1e-12, "snapshot {k} at t = {t}");
        let rho: Vec<f64> = f.dataset("density").unwrap().read_raw().unwrap();
        assert!(rho.iter().all(|r| (r - 1.0).abs() < 0.01));
    }
    assert!(!out.join("snapshots/snap_000003.h5").exists());
    assert_eq!(xmf.matches("<Time Value").count(), 3);
    // no temporary file left behind
    for e in std::fs::read_dir(out.join("snapshots")).unwrap() {
        assert!(!e.unwrap().file_name().to_string_lossy().ends_with(".tmp"));
    }
    let diag = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let lines: Vec<&str> = diag.lines().collect();
    use asphodel::output::CsvRow;
    assert_eq!(lines[0], asphodel::output::DiagnosticsRow::HEADER.join(","));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(
        lines.len() as u64,
        summary["steps"].as_u64().unwrap() + 2,
        "one row per step plus t = 0 and the header"
    );
    for k in
        ["case", "overrides", "version", "particles", "steps", "t_end", "wall_time_s", "phases", "effects", "errors"]
    {
        assert!(summary.get(k).is_some(), "summary lacks {k}");
    }
    assert!(summary["errors"]["l2_vx"].as_f64().unwrap() < 0.01);
}

/// Bad tank, body, jet, free-surface and IIPS input is an input error (exit 2) naming the key, before
/// anything is written.
#[test]
fn bad_body_input_is_refused() {
    let cases = [
        (
            "moving_box.toml",
            &[
                ("setup.body.0.center=[9.8, 2.5]", "setup.body.0.center"),
                ("setup.body.0.motion={kind=\"table\", file=\"no_such_file.csv\"}", "setup.body.0.motion.file"),
                ("setup.body.0.motion={kind=\"spin\"}", "kind"),
                ("setup.fill_height=6.0", "setup.fill_height"),
                ("setup.wall_layers=1", "setup.wall_layers"),
                ("setup.body.2.name=\"x\"", "setup.body"),
            ][..],
        ),
        (
            "impinging_jet.toml",
            &[
                ("setup.half_width=1.05", "setup.half_width"),
                ("setup.outflow_x=12.0", "setup.outflow_x"),
                ("setup.buffer_layers=2", "setup.buffer_layers"),
                ("setup.average_window=[3.0, 2.0]", "setup.average_window"),
                ("setup.nozzle=1.0", "nozzle"),
                ("free_surface.c_threshold=1.5", "free_surface.c_threshold"),
            ][..],
        ),
        ("taylor_green_iips.toml", &[("shifting.inner_goal=1.5", "shifting.inner_goal")][..]),
    ];
    for (file, sets) in cases {
        let case = common::case_path(file);
        let c = case.to_str().unwrap();
        for &(set, key) in sets {
            let dir = tempfile::tempdir().unwrap();
            let out = dir.path().join("o");
            let o = Command::new(env!("CARGO_BIN_EXE_asphodel"))
                .args(["run", c, "--quiet", "--out", out.to_str().unwrap(), "--set", set])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{set}: {err}");
            assert!(err.contains(key), "{set}: message does not name `{key}`: {err}");
            assert!(!out.exists(), "{set}: output created");
        }
    }
}

/// The phases of summary.json are exclusive: their sum cannot exceed the run's wall time. (It did,
/// by 2–5 % on IIPS runs, while the neighbour rebuild inside the IIPS loop was booked both as
/// IIPS and as neighbours/gradients.) Every timer runs inside the wall-time span, so the bound is
/// exact up to the clock's resolution; 1 ms covers that.
#[test]
fn phase_times_do_not_overlap() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let c = case();
    let o = asphodel(
        &[
            "run",
            &c,
            "--quiet",
            "--threads",
            "1",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "resolution.dx=0.05",
            "--set",
            "shifting.kind=iips-acs",
            "--set",
            "time.t_end=0.3",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["iips"]["activations"].as_u64().unwrap() > 0, "no IIPS activation: the test would not test");
    let phases: f64 = s["phases"].as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum();
    let wall = s["wall_time_s"].as_f64().unwrap();
    assert!(phases <= wall + 1e-3, "phases sum to {phases} s, wall time {wall} s");
    assert!(s["phases"]["iips"].as_f64().unwrap() > 0.0);
}

/// Positive but absurd values — a mistyped exponent — are refused before anything is built:
/// exit 2, the key and its value named with the estimate that passes the limit, nothing created.
#[test]
fn absurd_but_positive_input_exits_2_and_creates_nothing() {
    assert_rejected(&["--set", "time.cfl=1e-320"], &["time.cfl", "1e-320", "time steps", "at most 1e8"]);
    assert_rejected(&["--set", "time.cfl=1e-7"], &["time.cfl", "1e-7", "time steps"]);
    assert_rejected(&["--set", "output.dt=1e-320"], &["output.dt", "1e-320", "snapshots", "at most 1e5"]);
    assert_rejected(&["--set", "output.dt=1e-6"], &["output.dt", "snapshots"]);
    // t_end/dt: 1e6 s at dt ≈ 4e-3 s, with output.dt large enough not to trip the snapshot limit
    assert_rejected(
        &["--set", "time.t_end=1e6", "--set", "output.dt=1e5"],
        &["time.t_end", "1e6", "time steps", "at most 1e8"],
    );
    // a viscosity that makes h²/(8ν) the step
    assert_rejected(&["--set", "fluid.nu=1e6"], &["fluid.nu", "viscous limit"]);
    // tiny dx: 1.6e9 particles
    assert_rejected(&["--set", "resolution.dx=2.5e-5"], &["resolution.dx", "particles", "at most"]);
}

/// More memory than the machine has (the moving square at Δ = 2 mm: 1.3e7 particles, ≈ 38 GB),
/// refused by `check` as by `run`, naming the machine's memory. Skipped where /proc/meminfo says
/// the machine has more than the estimate.
#[test]
fn more_memory_than_the_machine_has_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let case = common::case_path("moving_box.toml").display().to_string();
    let o = asphodel(&["check", &case, "--set", "resolution.dx=0.002"], dir.path());
    let err = String::from_utf8_lossy(&o.stderr);
    let total = asphodel::case::estimate::machine_memory_mb().unwrap_or(f64::INFINITY);
    if total > 38_000.0 {
        eprintln!("this machine has {total:.0} MB: the refusal is not reachable here");
        return;
    }
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("resolution.dx") && err.contains("MB of memory") && err.contains("this machine has"), "{err}");
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());
}

/// `check`'s estimate against what a short run does: particles (at t = 0) and steps within 10 %
/// for Taylor–Green, the moving square, the jet and the half-filled hydrostatic tank (the estimate takes the speed of sound as the
/// signal speed; the runs' local sound speed and |v − v0| move dt by a few per cent).
#[test]
fn check_estimate_is_within_10_percent_of_a_short_run() {
    for (file, set) in [
        ("taylor_green.toml", vec!["resolution.dx=0.025", "time.t_end=0.2"]),
        ("moving_box.toml", vec!["resolution.dx=0.1", "time.t_end=0.3", "shifting.kind=\"explicit\""]),
        ("impinging_jet.toml", vec!["resolution.dx=0.2", "time.t_end=0.02", "shifting.kind=\"explicit\""]),
        ("hydrostatic.toml", vec!["time.t_end=0.05"]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let case = common::case_path(file).display().to_string();
        let mut args = vec!["check", case.as_str()];
        for s in &set {
            args.extend(["--set", s]);
        }
        let o = asphodel(&args, dir.path());
        let text = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(0), "{file}: {}", String::from_utf8_lossy(&o.stderr));
        let line = text.lines().find(|l| l.contains("estimate:")).unwrap_or_else(|| panic!("no estimate in {text}"));
        let word_before = |unit: &str| -> f64 {
            let w: Vec<&str> = line.split_whitespace().collect();
            let k = w.iter().position(|x| x.trim_end_matches(',') == unit).unwrap();
            w[k - 1].parse().unwrap()
        };
        let (particles, steps) = (word_before("particles"), word_before("steps"));
        let out = dir.path().join("run");
        args[0] = "run";
        args.extend(["--quiet", "--out", out.to_str().unwrap()]);
        let o = asphodel(&args, dir.path());
        assert_eq!(o.status.code(), Some(0), "{file}: {}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let (n, k) = (s["particles_initial"].as_f64().unwrap(), s["steps"].as_f64().unwrap());
        eprintln!("{file}: particles {particles} (run {n}), steps {steps} (run {k})");
        assert!((particles / n - 1.0).abs() < 0.10, "{file}: estimated {particles} particles, the run had {n}");
        assert!((steps / k - 1.0).abs() < 0.10, "{file}: estimated {steps} steps, the run took {k}");
    }
}

/// A body name with a comma, quotes and a non-ASCII letter goes through forces.csv (quoted by the
/// csv crate) and back through `plot::read_cd` unchanged; the step column is an integer.
#[test]
fn body_names_may_hold_any_character() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let name = r#"sq,uare "A" — ü"#;
    let case = common::case_path("moving_box.toml").display().to_string();
    let set_name = format!("setup.body.0.name={}", toml::Value::String(name.into()));
    let o = asphodel(
        &[
            "run",
            &case,
            "-q",
            "--set",
            "resolution.dx=0.1",
            "--set",
            "time.t_end=0.05",
            "--set",
            &set_name,
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let series = asphodel::post::plot::read_cd(&out).unwrap();
    assert_eq!(series.len(), 1);
    assert_eq!(series[0].0, name);
    let mut r = csv::Reader::from_path(out.join("forces.csv")).unwrap();
    let rec = r.records().next().unwrap().unwrap();
    assert_eq!(&rec[0], "0", "step written as an integer");
    assert_eq!(&rec[2], name);
}

/// `asphodel bench` writes nothing, reports the case's particle count, exactly the integrator's
/// three right-hand sides per SSP-RK3 step with explicit shifting (more with IIPS: one more
/// after each activation), phase shares that add up to the wall time (the rest is "other"), and
/// refuses zero counts with exit 2. No timing is asserted.
#[test]
fn bench_reports_consistent_counts_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for (kind, exact) in [("explicit", true), ("iips-acs", false)] {
        let set = format!("shifting.kind={kind}");
        let o = asphodel(
            &["bench", &case(), "--set", &set, "--rhs", "3", "--steps", "4", "--threads", "1", "--json"],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(r["particles"], 400);
        assert_eq!(r["threads"], 1);
        let per_step = r["rhs_per_step"].as_f64().unwrap();
        match exact {
            true => assert_eq!(per_step, 3.0),
            false => assert!((3.0..=4.0).contains(&per_step), "{per_step}"),
        }
        for key in ["rhs_phases", "step_phases"] {
            let sum: f64 = r[key].as_array().unwrap().iter().map(|p| p["share"].as_f64().unwrap()).sum();
            assert!((sum - 1.0).abs() < 0.02, "{kind} {key}: shares add up to {sum}");
        }
        assert!(r["rhs_us_per_particle"].as_f64().unwrap() > 0.0 && r["particle_steps_per_s"].as_f64().unwrap() > 0.0);
    }
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "bench created something");
    let o = asphodel(&["bench", &case(), "--rhs", "0"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--rhs"));
}
