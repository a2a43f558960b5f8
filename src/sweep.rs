//! `asphodel sweep`: the cartesian product of `--vary key=v1,v2,…` lists (or of tied lists
//! `k1:k2=a1:b1,…`), each run in its own folder, collected into `sweep.csv` (one row per run)
//! with the observed order against the next-coarser run of the same scheme, and the three PNG
//! figures of [`crate::plot`].

use crate::case::Case;
use crate::driver::{self, RunOptions};
use crate::error::{Error, Result};
use crate::timing::Phase;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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

/// Columns of sweep.csv after the varied keys.
pub fn fixed_columns() -> Vec<String> {
    let mut c: Vec<String> = [
        "status",
        "particles",
        "steps",
        "wall_time_s",
        "particle_steps_per_s",
        "l2_vx",
        "l2_vx_rel",
        "linf_vx",
        "order",
        "iips_activations",
        "iips_unconverged",
        "iips_mean_outer",
        "iips_mean_inner",
        "iips_share",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    c.extend(Phase::ALL.iter().map(|p| format!("phase_{}", p.name())));
    c
}

/// Index of a fixed column among [`fixed_columns`].
pub fn column(name: &str) -> Option<usize> {
    fixed_columns().iter().position(|c| c == name)
}

/// A row of sweep.csv: the varied values, then the fixed columns as strings.
#[derive(Clone, Debug)]
pub struct Row {
    pub varied: Vec<String>,
    pub fields: Vec<String>,
}

/// A parsed sweep.csv.
#[derive(Clone, Debug)]
pub struct Table {
    pub keys: Vec<String>,
    pub rows: Vec<Row>,
}

impl Table {
    pub fn col(&self, name: &str) -> Option<usize> {
        column(name)
    }
    pub fn num(&self, row: &Row, name: &str) -> Option<f64> {
        row.fields.get(self.col(name)?)?.parse::<f64>().ok().filter(|v| v.is_finite())
    }
    /// The series a row belongs to: every varied value except resolution.dx and the keys whose
    /// value the resolution determines (one value per Δ across the table — a key tied to
    /// resolution.dx, such as a threshold refined with Δ, is part of the refinement path).
    pub fn series(&self, row: &Row) -> String {
        let s: Vec<String> = self
            .keys
            .iter()
            .enumerate()
            .zip(&row.varied)
            .filter(|((i, k), _)| k.as_str() != "resolution.dx" && !self.follows_dx(*i))
            .map(|((_, k), v)| format!("{}={v}", k.rsplit('.').next().unwrap_or(k)))
            .collect();
        if s.is_empty() {
            "run".into()
        } else {
            s.join(", ")
        }
    }
    /// Whether varied key `k` takes one value per resolution.dx in every row (and more than one
    /// value in the table): then it varies with the resolution, not as a separate series. In a
    /// cartesian product this never holds, since every value of k meets every Δ.
    fn follows_dx(&self, k: usize) -> bool {
        let Some(d) = self.keys.iter().position(|k| k == "resolution.dx") else { return false };
        let mut seen: Vec<(&str, &str)> = Vec::new();
        for r in &self.rows {
            let (dx, v) = (r.varied[d].as_str(), r.varied[k].as_str());
            match seen.iter().find(|(x, _)| *x == dx) {
                Some((_, w)) if *w != v => return false,
                Some(_) => {}
                None => seen.push((dx, v)),
            }
        }
        seen.iter().any(|(_, v)| *v != seen[0].1)
    }
    pub fn dx(&self, row: &Row) -> Option<f64> {
        let k = self.keys.iter().position(|k| k == "resolution.dx")?;
        row.varied[k].parse().ok()
    }

    pub fn to_csv(&self) -> String {
        let mut s = self.keys.join(",");
        s.push(',');
        s.push_str(&fixed_columns().join(","));
        s.push('\n');
        for r in &self.rows {
            s.push_str(&r.varied.join(","));
            s.push(',');
            s.push_str(&r.fields.join(","));
            s.push('\n');
        }
        s
    }

    pub fn read(path: &Path) -> Result<Table> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
        let nfixed = fixed_columns().len();
        if header.len() < nfixed
            || header[header.len() - nfixed..] != fixed_columns().iter().map(|s| s.as_str()).collect::<Vec<_>>()[..]
        {
            return Err(Error::Input(format!("{}: not a sweep.csv of this version (header differs)", path.display())));
        }
        let nk = header.len() - nfixed;
        let keys = header[..nk].iter().map(|s| s.to_string()).collect();
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let v: Vec<String> = l.split(',').map(|s| s.to_string()).collect();
                Row { varied: v[..nk.min(v.len())].to_vec(), fields: v[nk.min(v.len())..].to_vec() }
            })
            .collect();
        Ok(Table { keys, rows })
    }

    /// Fills the `order` column: θ = ln(e_coarse/e)/ln(Δ_coarse/Δ) against the next-coarser Δ of
    /// the same series.
    pub fn compute_orders(&mut self) {
        let oc = self.col("order").unwrap();
        let rows = self.rows.clone();
        for r in self.rows.iter_mut() {
            r.fields[oc] = String::new();
        }
        // Each row's series once: it scans the whole table (`follows_dx`).
        let series: Vec<String> = rows.iter().map(|r| self.series(r)).collect();
        for (i, r) in rows.iter().enumerate() {
            let (Some(dx), Some(e)) = (self.dx(r), self.num(r, "l2_vx")) else { continue };
            let coarser = rows
                .iter()
                .zip(&series)
                .filter(|(_, s)| **s == series[i])
                .filter_map(|(q, _)| Some((self.dx(q)?, self.num(q, "l2_vx")?)))
                .filter(|(d, _)| *d > dx * (1.0 + 1e-12))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((dc, ec)) = coarser {
                self.rows[i].fields[oc] = format!("{:.4}", (ec / e).ln() / (dc / dx).ln());
            }
        }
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
    /// `--resume`: keep the completed runs (see [`completed_run`]), run the others.
    Keep,
    /// `--collect`: run nothing; build the table and the figures from the folders as they are
    /// (a combination not completed is a row with its summary's status, or "not run").
    Collect,
}

/// Runs the sweep; returns the table (also written to `out/sweep.csv`). `existing` says what
/// happens to runs already in the folder: an interrupted sweep goes on where it stopped
/// ([`Existing::Keep`]), or the table of a sweep still running elsewhere is drawn
/// ([`Existing::Collect`]).
pub fn sweep(
    case_path: &Path,
    base: &[String],
    varies: &[Vary],
    jobs: usize,
    threads: usize,
    out: &Path,
    existing: Existing,
) -> Result<Table> {
    let keys: Vec<String> = varies.iter().flat_map(|v| v.keys.iter().cloned()).collect();
    if let Some(k) = keys.iter().enumerate().find(|(i, k)| keys[..*i].contains(k)).map(|(_, k)| k) {
        return Err(Error::Input(format!("--vary: the key {k} is varied twice (give it once; tie keys with `:`)")));
    }
    // Cartesian product of the --vary lists, last list fastest; a tied list adds its tuple.
    let mut combos: Vec<Vec<String>> = vec![vec![]];
    for v in varies {
        combos =
            combos.into_iter().flat_map(|c| v.values.iter().map(move |x| [c.clone(), x.clone()].concat())).collect();
    }
    // Validate every run before running any.
    let mut cases = Vec::new();
    for c in &combos {
        let mut o = base.to_vec();
        o.extend(keys.iter().zip(c).map(|(k, v)| format!("{k}={v}")));
        let mut case = Case::load(case_path, &o)?;
        case.output_dir = out.join("runs").join(label(&keys, c));
        cases.push(case);
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let n = cases.len();
    let queue = Mutex::new(cases.into_iter().enumerate().collect::<Vec<_>>());
    let results: Mutex<Vec<(usize, Vec<String>)>> = Mutex::new(Vec::new());
    let done = Mutex::new(0usize);
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1).min(n) {
            s.spawn(|| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().expect("thread pool");
                loop {
                    let Some((k, case)) = queue.lock().unwrap().pop() else { break };
                    let lab = label(&keys, &combos[k]);
                    let dir = case.output_dir.clone();
                    let kept = existing != Existing::Rerun && completed_run(&case);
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
                        match pool.install(|| driver::run(case, &RunOptions { quiet: true, ..Default::default() })) {
                            Ok(_) => "completed".to_string(),
                            Err(e) => status_of_error(&dir, &e),
                        }
                    };
                    let fields = row_fields(&dir, status);
                    let mut d = done.lock().unwrap();
                    *d += 1;
                    eprintln!(
                        "[{}/{n}] {lab}: {}{} ({} s, l2_vx {})",
                        *d,
                        fields[column("status").unwrap()],
                        if kept { ", kept from an earlier sweep" } else { "" },
                        fields[column("wall_time_s").unwrap()],
                        Some(&fields[column("l2_vx").unwrap()]).filter(|v| !v.is_empty()).map_or("—", |v| v.as_str())
                    );
                    results.lock().unwrap().push((k, fields));
                }
            });
        }
    });
    let mut res = results.into_inner().unwrap();
    res.sort_by_key(|r| r.0);
    let mut table =
        Table { keys, rows: res.into_iter().map(|(k, f)| Row { varied: combos[k].clone(), fields: f }).collect() };
    table.compute_orders();
    crate::output::write_atomic(&out.join("sweep.csv"), table.to_csv().as_bytes())?;
    crate::plot::all(&table, out)?;
    Ok(table)
}

/// Whether `case.output_dir` already holds a finished run of this very case: summary.json with
/// status "completed", the same case name, the same overrides (in any order) and the same
/// asphodel version. Anything else (no summary, a failed or interrupted run, other keys) is rerun.
pub fn completed_run(case: &Case) -> bool {
    let Some(s) = read_summary(&case.output_dir) else { return false };
    let Some(theirs) = s["overrides"].as_array() else { return false };
    let mut theirs: Vec<&str> = theirs.iter().filter_map(|x| x.as_str()).collect();
    let mut ours: Vec<&str> = case.overrides.iter().map(String::as_str).collect();
    theirs.sort_unstable();
    ours.sort_unstable();
    s["status"] == "completed"
        && s["case"] == case.name.as_str()
        && s["version"] == env!("CARGO_PKG_VERSION")
        && theirs == ours
}

fn read_summary(dir: &Path) -> Option<serde_json::Value> {
    std::fs::read_to_string(dir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok())
}

/// The status column of a run that returned an error: "failed" when the solver stopped it (its
/// summary says so), "error" when it could not run.
fn status_of_error(dir: &Path, e: &Error) -> String {
    match read_summary(dir) {
        Some(s) if s["status"] == "failed" => format!("failed (exit {})", e.exit_code()),
        _ => format!("error (exit {})", e.exit_code()),
    }
}

/// The fixed columns of one run, from its summary.json. The error norms only of a completed run
/// (a failed or interrupted run's are not at t_end: they would enter the orders and the figures);
/// nothing of a run that is not this combination's.
fn row_fields(dir: &Path, status: String) -> Vec<String> {
    let mut f = vec![String::new(); fixed_columns().len()];
    let at = |name: &str| column(name).expect("a sweep.csv column");
    let summary = read_summary(dir).filter(|_| !status.starts_with("not run"));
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

/// Default sweep folder: out/sweep_<case name>.
pub fn default_out(case_path: &Path) -> PathBuf {
    let stem = case_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "case".into());
    PathBuf::from("out").join(format!("sweep_{stem}"))
}
