//! `asphodel sweep`: the cartesian product of `--vary key=v1,v2,…` lists (or of tied lists
//! `k1:k2=a1:b1,…`), each run in its own folder, collected into `sweep.csv` (one row per run)
//! with the observed order against the next-coarser run of the same scheme, and the three PNG
//! figures of [`crate::post::plot`].

use crate::case::Case;
use crate::driver::{self, RunOptions};
use crate::error::{Error, Result};
use crate::post::table::{column, fixed_columns, Row, Table};
use crate::timing::Phase;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// One `--vary key=v1,v2,…`, or `--vary k1:k2=a1:b1,a2:b2,…`: several keys that vary together
/// (a tied variation — e.g. `resolution.dx:shifting.threshold=0.05:0.004,0.025:0.002` refines
/// the threshold with the resolution), one tuple of values per run. Separate `--vary` lists
/// combine as a cartesian product.
#[derive(Clone, Debug)]
pub struct Vary {
    pub keys: Vec<String>,
    /// One tuple per value, each as long as `keys`.
    pub values: Vec<Vec<String>>,
}

impl std::str::FromStr for Vary {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let usage = || format!("--vary {s}: expected key=v1,v2,… or key1:key2=a1:b1,a2:b2,…");
        let (k, v) = s.split_once('=').ok_or_else(usage)?;
        let keys: Vec<String> = k.split(':').map(|x| x.trim().to_string()).collect();
        if keys.iter().any(|k| k.is_empty()) {
            return Err(usage());
        }
        let mut values = Vec::new();
        for tuple in v.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            let t: Vec<String> = tuple.split(':').map(|x| x.trim().to_string()).collect();
            if t.len() != keys.len() || t.iter().any(|x| x.is_empty()) {
                return Err(format!(
                    "--vary {s}: value `{tuple}` has {} part(s) for the {} key(s) {} (tied values are separated by `:`)",
                    t.len(),
                    keys.len(),
                    keys.join(":")
                ));
            }
            values.push(t);
        }
        if values.is_empty() {
            return Err(usage());
        }
        Ok(Vary { keys, values })
    }
}

fn label(keys: &[String], values: &[String]) -> String {
    keys.iter()
        .zip(values)
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join("__")
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || "._=-".contains(c) { c } else { '_' })
        .collect()
}

/// What `sweep` does with the runs already in the sweep folder.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Existing {
    /// Run every combination again (the default).
    #[default]
    Rerun,
    /// `--resume`: keep the completed runs of this very case (see `same_run`), continue the interrupted ones
    /// from their last snapshot, run the others.
    Keep,
    /// `--collect`: run nothing; build the table and the figures from the folders as they are
    /// (a combination not completed is a row with its summary's status, or "not run").
    Collect,
}

/// How a sweep runs (the command line's options beside the case and the `--vary` lists).
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Runs side by side.
    pub jobs: usize,
    /// Threads per run.
    pub threads: usize,
    /// The sweep folder.
    pub out: PathBuf,
    pub existing: Existing,
    /// `--any-commit`: with `--resume`, keep (or continue) runs made by another build too.
    pub any_commit: bool,
    /// Set by SIGINT/SIGTERM: the runs in progress stop with a snapshot, no new run starts.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// One combination of the sweep: its varied values and its validated case (output folder set).
pub struct Combination {
    pub values: Vec<String>,
    pub case: Case,
}

/// The varied keys and every combination, validated before anything runs (the cartesian product
/// of the `--vary` lists, last list fastest; a tied list adds its tuple).
pub fn combinations(
    case_path: &Path,
    base: &[String],
    varies: &[Vary],
    out: &Path,
) -> Result<(Vec<String>, Vec<Combination>)> {
    let keys: Vec<String> = varies.iter().flat_map(|v| v.keys.iter().cloned()).collect();
    if let Some(k) = keys.iter().enumerate().find(|(i, k)| keys[..*i].contains(k)).map(|(_, k)| k) {
        return Err(Error::Input(format!("--vary: the key {k} is varied twice (give it once; tie keys with `:`)")));
    }
    let mut combos: Vec<Vec<String>> = vec![vec![]];
    for v in varies {
        combos =
            combos.into_iter().flat_map(|c| v.values.iter().map(move |x| [c.clone(), x.clone()].concat())).collect();
    }
    let mut out_combos = Vec::new();
    for c in combos {
        let mut o = base.to_vec();
        o.extend(keys.iter().zip(&c).map(|(k, v)| format!("{k}={v}")));
        let mut case = Case::load(case_path, &o)?;
        case.output_dir = out.join("runs").join(label(&keys, &c));
        out_combos.push(Combination { values: c, case });
    }
    Ok((keys, out_combos))
}

/// `--print-commands`: one `asphodel run` line per combination (shell-quoted), the same runs the
/// sweep would make into the same folders, for GNU parallel or a scheduler's job array;
/// `asphodel sweep --collect` then builds the table.
pub fn commands(case_path: &Path, base: &[String], varies: &[Vary], out: &Path) -> Result<Vec<String>> {
    let (keys, combos) = combinations(case_path, base, varies, out)?;
    Ok(combos
        .iter()
        .map(|c| {
            let mut w = vec!["asphodel".to_string(), "run".into(), shell_quote(&case_path.display().to_string())];
            for o in base.iter().cloned().chain(keys.iter().zip(&c.values).map(|(k, v)| format!("{k}={v}"))) {
                w.push("--set".into());
                w.push(shell_quote(&o));
            }
            w.push("--out".into());
            w.push(shell_quote(&c.case.output_dir.display().to_string()));
            w.join(" ")
        })
        .collect())
}

/// A word as a POSIX shell reads it back unchanged.
fn shell_quote(w: &str) -> String {
    if !w.is_empty() && w.chars().all(|c| c.is_ascii_alphanumeric() || "._-/=:,+@%".contains(c)) {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', "'\\''"))
    }
}

/// Runs the sweep; returns the table (also written to `out/sweep.csv`). `existing` says what
/// happens to runs already in the folder: an interrupted sweep goes on where it stopped
/// ([`Existing::Keep`]), or the table of a sweep still running elsewhere is drawn
/// ([`Existing::Collect`]). Interrupted (SIGINT), it writes the table of what is done and
/// returns [`Error::SweepInterrupted`].
pub fn sweep(case_path: &Path, base: &[String], varies: &[Vary], opts: &SweepOptions) -> Result<Table> {
    let out = opts.out.as_path();
    let existing = opts.existing;
    let (keys, combos) = combinations(case_path, base, varies, out)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let n = combos.len();
    let values: Vec<Vec<String>> = combos.iter().map(|c| c.values.clone()).collect();
    let queue = Mutex::new(combos.into_iter().map(|c| c.case).enumerate().rev().collect::<Vec<_>>());
    let results: Mutex<Vec<(usize, Vec<String>, Vec<(String, String)>)>> = Mutex::new(Vec::new());
    let done = Mutex::new(0usize);
    let stop = || opts.interrupt.as_ref().is_some_and(|f| f.load(Ordering::Relaxed));
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.max(1).min(n) {
            s.spawn(|| {
                let pool =
                    rayon::ThreadPoolBuilder::new().num_threads(opts.threads.max(1)).build().expect("thread pool");
                loop {
                    if stop() {
                        break;
                    }
                    let Some((k, case)) = queue.lock().unwrap().pop() else { break };
                    let lab = label(&keys, &values[k]);
                    let dir = case.output_dir.clone();
                    // the summary of an earlier run of this very case in its folder, read once
                    let earlier = match existing {
                        Existing::Rerun => None,
                        _ => same_run(&case, opts.any_commit),
                    };
                    let kept = earlier.as_ref().is_some_and(|s| s["status"] == "completed");
                    let restart = match (&earlier, existing) {
                        (Some(s), Existing::Keep) if s["status"] == "interrupted" => crate::output::last_snapshot(&dir),
                        _ => None,
                    };
                    let status = if kept {
                        "completed".to_string()
                    } else if existing == Existing::Collect {
                        match read_summary(&dir) {
                            Some(s) if s["status"] == "completed" => {
                                "not run (its folder holds another run)".to_string()
                            }
                            Some(s) => s["status"].as_str().unwrap_or("unknown").to_string(),
                            None => "not run".to_string(),
                        }
                    } else {
                        let ro =
                            RunOptions { quiet: true, restart: restart.clone(), interrupt: opts.interrupt.clone() };
                        match pool.install(|| driver::run(case, &ro)) {
                            Ok(_) => "completed".to_string(),
                            Err(Error::Interrupted { .. }) => "interrupted".to_string(),
                            Err(e) => status_of_error(&dir, &e),
                        }
                    };
                    // nothing of a run that is not this combination's
                    let summary = if status.starts_with("not run") { None } else { read_summary(&dir) };
                    let extra = match &summary {
                        Some(s) if status == "completed" => extra_fields(&dir, s),
                        _ => vec![],
                    };
                    let fields = row_fields(summary.as_ref(), status);
                    let mut d = done.lock().unwrap();
                    *d += 1;
                    log::info!(
                        "[{}/{n}] {lab}: {}{} ({} s, l2_vx {})",
                        *d,
                        fields[column("status").unwrap()],
                        if kept {
                            ", kept from an earlier sweep"
                        } else if restart.is_some() {
                            ", continued from its last snapshot"
                        } else {
                            ""
                        },
                        fields[column("wall_time_s").unwrap()],
                        Some(&fields[column("l2_vx").unwrap()]).filter(|v| !v.is_empty()).map_or("—", |v| v.as_str())
                    );
                    results.lock().unwrap().push((k, fields, extra));
                }
            });
        }
    });
    let mut res = results.into_inner().unwrap();
    // the combinations an interrupt left unstarted
    for k in 0..n {
        if !res.iter().any(|r| r.0 == k) {
            res.push((k, row_fields(None, "not run".into()), vec![]));
        }
    }
    res.sort_by_key(|r| r.0);
    let mut columns = fixed_columns();
    for (_, _, extra) in &res {
        for (c, _) in extra {
            if !columns.contains(c) {
                columns.push(c.clone());
            }
        }
    }
    let rows = res
        .into_iter()
        .map(|(k, mut f, extra)| {
            for c in &columns[f.len()..] {
                f.push(extra.iter().find(|(e, _)| e == c).map(|(_, v)| v.clone()).unwrap_or_default());
            }
            Row { varied: values[k].clone(), fields: f }
        })
        .collect();
    let mut table = Table { keys, columns, rows };
    table.compute_orders();
    crate::output::write_atomic(&out.join("sweep.csv"), table.to_csv()?.as_bytes())?;
    crate::post::plot::all(&table, out)?;
    if stop() {
        let done = table.rows.iter().filter(|r| r.fields[0] == "completed").count();
        return Err(Error::SweepInterrupted { done, total: n, out: out.display().to_string() });
    }
    Ok(table)
}

/// The summary of the run in `case.output_dir` if it is a run of this very case: the same case
/// name, the same overrides (in any order), the same asphodel version and — unless `any_commit` —
/// the same build commit. `--resume` keeps it when its status is "completed" and continues it
/// from its last snapshot when "interrupted"; anything else (no summary, a failed run, other
/// keys, another build) is rerun.
fn same_run(case: &Case, any_commit: bool) -> Option<serde_json::Value> {
    let s = read_summary(&case.output_dir)?;
    let theirs = s["overrides"].as_array()?;
    let mut theirs: Vec<&str> = theirs.iter().filter_map(|x| x.as_str()).collect();
    let mut ours: Vec<&str> = case.overrides.iter().map(String::as_str).collect();
    theirs.sort_unstable();
    ours.sort_unstable();
    let same = s["case"] == case.name.as_str()
        && s["version"] == env!("CARGO_PKG_VERSION")
        && (any_commit || s["git_commit"] == crate::GIT_COMMIT)
        && theirs == ours;
    same.then_some(s)
}

/// The columns of a case kind, from a completed run's folder: for each body of a tank, C_D
/// averaged over a window of [`crate::post::report::DEFAULT_CD_WINDOW`] around each whole second
/// (`cd_<body>_t<k>`), its peak (`cd_<body>_peak`) and its mean over the last 60 % of the run
/// (`cd_<body>_late`); for the jet, the time-averaged P(0)/ρU² (`p0_over_rho_u2`) and its error
/// against Taylor's value (`p0_error_percent`).
fn extra_fields(dir: &Path, s: &serde_json::Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let num = |x: f64| format!("{x:.6e}");
    if s.get("bodies").is_some() {
        if let Ok(series) = crate::post::plot::read_cd(dir) {
            for b in crate::post::report::cd_stats(&series, crate::post::report::DEFAULT_CD_WINDOW) {
                for (t, _, m) in &b.windows {
                    out.push((format!("cd_{}_t{t}", b.name), num(*m)));
                }
                if let Some((_, c)) = b.peak {
                    out.push((format!("cd_{}_peak", b.name), num(c)));
                }
                out.push((format!("cd_{}_late", b.name), num(b.late.2)));
            }
        }
    }
    if let Some(p0) = s["plate"]["stagnation_p_over_rho_u2"].as_f64() {
        let exact = crate::case::taylor_jet::pressure(0.0);
        out.push(("p0_over_rho_u2".into(), num(p0)));
        out.push(("p0_error_percent".into(), format!("{:.4}", 100.0 * (p0 - exact) / exact)));
    }
    out
}

fn read_summary(dir: &Path) -> Option<serde_json::Value> {
    std::fs::read_to_string(dir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok())
}

/// The status column of a run that returned an error: "failed" when the solver stopped it (its
/// summary says so), "error" when it could not run (see [`failed_runs`]).
fn status_of_error(dir: &Path, e: &Error) -> String {
    match read_summary(dir) {
        Some(s) if s["status"] == "failed" => format!("failed (exit {})", e.exit_code()),
        _ => format!("error (exit {})", e.exit_code()),
    }
}

/// The fixed columns of one run, from its summary.json (none: the status alone). The error norms
/// only of a completed run (a failed or interrupted run's are not at t_end: they would enter the
/// orders and the figures).
fn row_fields(summary: Option<&serde_json::Value>, status: String) -> Vec<String> {
    let mut f = vec![String::new(); fixed_columns().len()];
    let at = |name: &str| column(name).expect("a sweep.csv column");
    let completed = status == "completed";
    f[at("status")] = status;
    let Some(s) = summary else { return f };
    let num = |v: &serde_json::Value| v.as_f64().map(|x| format!("{x:.6e}")).unwrap_or_default();
    let int = |v: &serde_json::Value| v.as_u64().map(|x| x.to_string()).unwrap_or_default();
    f[at("particles")] = int(&s["particles"]);
    f[at("steps")] = int(&s["steps"]);
    f[at("wall_time_s")] = s["wall_time_s"].as_f64().map(|x| format!("{x:.3}")).unwrap_or_default();
    f[at("particle_steps_per_s")] = num(&s["particle_steps_per_s"]);
    for k in ["l2_vx", "l2_vx_rel", "linf_vx"] {
        if completed {
            f[at(k)] = num(&s["errors"][k]);
        }
    }
    f[at("iips_activations")] = int(&s["iips"]["activations"]);
    f[at("iips_unconverged")] = int(&s["iips"]["unconverged"]);
    f[at("iips_mean_outer")] = num(&s["iips"]["mean_outer"]);
    f[at("iips_mean_inner")] = num(&s["iips"]["mean_inner"]);
    f[at("iips_share")] = num(&s["iips"]["share_of_wall_time"]);
    for p in Phase::ALL {
        f[at(&format!("phase_{}", p.name()))] = num(&s["phases"][p.name()]);
    }
    f
}

/// The runs of a sweep table that failed or could not run (statuses of [`status_of_error`]), as
/// `key=value … (status)`.
pub fn failed_runs(table: &Table) -> Vec<String> {
    let status = column("status").expect("a sweep.csv column");
    table
        .rows
        .iter()
        .filter(|r| r.fields[status].starts_with("failed") || r.fields[status].starts_with("error"))
        .map(|r| {
            let values: Vec<String> = table.keys.iter().zip(&r.varied).map(|(k, v)| format!("{k}={v}")).collect();
            format!("{} ({})", values.join(" "), r.fields[status])
        })
        .collect()
}

/// Default sweep folder: out/sweep_<case name>.
pub fn default_out(case_path: &Path) -> PathBuf {
    let stem = case_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "case".into());
    PathBuf::from("out").join(format!("sweep_{stem}"))
}
