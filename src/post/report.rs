//! `asphodel report DIR`: a readable table of a finished run (summary.json) or sweep (sweep.csv),
//! or how far a run without a summary has come (diagnostics.csv, forces.csv).

use crate::error::{Error, Result};
use crate::post::table::Table;
use crate::timing::Phase;
use std::fmt::Write;
use std::path::Path;

/// The report text for a run or sweep folder; `cd_window` [s] is the width of the windows of the
/// C_D means of a run with bodies.
pub fn report(dir: &Path, cd_window: f64) -> Result<String> {
    if !(cd_window.is_finite() && cd_window > 0.0) {
        return Err(Error::Input(format!("--cd-window = {cd_window}: a window width in seconds > 0 is expected")));
    }
    if dir.join("sweep.csv").exists() {
        return sweep_report(&Table::read(&dir.join("sweep.csv"))?);
    }
    let mut text = if dir.join("summary.json").exists() {
        let p = dir.join("summary.json");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?)
            .map_err(|e| Error::Input(format!("{}: {e}", p.display())))?;
        run_report(&s)
    } else if dir.join("diagnostics.csv").exists() {
        // a run still going (or killed before it could write its summary)
        progress_report(dir)?
    } else {
        return Err(Error::Input(format!(
            "{}: neither sweep.csv, summary.json nor diagnostics.csv found",
            dir.display()
        )));
    };
    if dir.join("forces.csv").exists() {
        text.push_str(&body_history(&crate::post::plot::read_cd(dir)?, cd_window));
    }
    Ok(text)
}

/// How far a run without summary.json has come: its last diagnostics row, t_end from
/// case.resolved.toml, its IIPS activations so far (iips.csv) and the last snapshot to restart
/// from. Each log's last line may be one the run is writing; it is left out.
fn progress_report(dir: &Path) -> Result<String> {
    let mut o = String::new();
    let path = dir.join("diagnostics.csv");
    let (header, rows, _) = crate::output::read_whole_records(&path)?;
    let col = |name: &str| crate::output::column_of(&path, &header, name);
    let (ct, cs, ch) = (col("t")?, col("step")?, col("h_linf_grad_c")?);
    let num = |r: &csv::StringRecord, c: usize| r.get(c).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    let t_end = std::fs::read_to_string(dir.join("case.resolved.toml"))
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .and_then(|c| c.get("time")?.get("t_end")?.as_float());
    let _ = writeln!(o, "no summary.json: the run is still going, or stopped before it could write one");
    match rows.last() {
        Some(r) => {
            let end = t_end.map_or(String::new(), |e| format!(" of {e} s ({:.1} %)", 100.0 * num(r, ct) / e));
            let _ = writeln!(
                o,
                "last diagnostics row: t {:.6} s{end}  step {}  h·L∞(∇C) {:.4e}",
                num(r, ct),
                num(r, cs),
                num(r, ch)
            );
        }
        None => {
            let _ = writeln!(o, "no diagnostics row yet");
        }
    }
    let iips = dir.join("iips.csv");
    if iips.exists() {
        let (header, rows, _) = crate::output::read_whole_records(&iips)?;
        let c = crate::output::column_of(&iips, &header, "converged")?;
        let unconverged = rows.iter().filter(|r| r.get(c).is_some_and(|v| v != "1")).count();
        let _ = writeln!(o, "iips: {} activations so far ({unconverged} unconverged)", rows.len());
    }
    if let Some(p) = crate::output::last_snapshot(dir) {
        let _ = writeln!(o, "last snapshot: {} (to go on: asphodel run CASE --out DIR --restart it)", p.display());
    }
    Ok(o)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn run_report(s: &serde_json::Value) -> String {
    let mut o = String::new();
    let wall = f(&s["wall_time_s"]);
    let _ = writeln!(o, "case {}  status {}  overrides {}", s["case"], s["status"], s["overrides"]);
    let _ = writeln!(
        o,
        "particles {}  steps {}  t {} s  wall {:.2} s  {:.3e} particle-steps/s  threads {}",
        s["particles"],
        s["steps"],
        s["t"],
        wall,
        f(&s["particle_steps_per_s"]),
        s["threads"]
    );
    if s.get("errors").is_some() {
        let e = &s["errors"];
        let _ = writeln!(
            o,
            "l2_vx {:.4e}  l2_vx_rel {:.4e}  linf_vx {:.4e}",
            f(&e["l2_vx"]),
            f(&e["l2_vx_rel"]),
            f(&e["linf_vx"])
        );
    }
    if let Some(w) = s.get("wall_particles").and_then(|w| w.as_u64()).filter(|&w| w > 0) {
        let _ = writeln!(o, "fluid particles {}  wall particles {w}", s["fluid_particles"]);
    }
    if let Some(ob) = s.get("open_boundaries") {
        let _ = writeln!(
            o,
            "open boundaries: {} converted, {} removed; mass in {:.6e}, out {:.6e}, balance error {:.2e} of M0",
            ob["converted"],
            ob["removed"],
            f(&ob["mass_in"]),
            f(&ob["mass_out"]),
            f(&ob["balance_error"])
        );
    }
    if let Some(pl) = s.get("plate") {
        // the stations of the paper's Table 2 (x/L = 0 … −0.4) with Taylor's value (S-17)
        let x: Vec<f64> = serde_json::from_value(pl["x_over_h"].clone()).unwrap_or_default();
        let p: Vec<f64> = serde_json::from_value(pl["p_over_rho_u2"].clone()).unwrap_or_default();
        let _ = writeln!(o, "plate pressure, window average:  x/H   p/(ρU²)  Taylor  error %");
        for (xh, pv) in x.iter().zip(&p).filter(|(xh, _)| **xh <= 0.0 && **xh >= -2.0 - 1e-9) {
            if ((xh * 4.0) - (xh * 4.0).round()).abs() < 1e-9 {
                let t = crate::case::taylor_jet::pressure(*xh);
                let _ = writeln!(o, "  {xh:6.2}  {pv:.4}  {t:.4}  {:+.2}", 100.0 * (pv - t) / t);
            }
        }
    }
    for b in s.get("bodies").and_then(|b| b.as_array()).into_iter().flatten() {
        let _ = writeln!(
            o,
            "body {} at t_end: C_D {:.4}  C_L {:.4}  F = ({:.4e}, {:.4e}) N/m",
            b["name"],
            f(&b["cd"]),
            f(&b["cl"]),
            f(&b["fx"]),
            f(&b["fy"])
        );
    }
    let _ = writeln!(o, "phases (share of wall time):");
    for p in Phase::ALL {
        let t = f(&s["phases"][p.name()]);
        if t > 0.0 {
            let _ = writeln!(o, "  {:<14} {:>9.3} s  {:>5.1} %", p.name(), t, 100.0 * t / wall);
        }
    }
    if let Some(i) = s.get("iips") {
        let _ = writeln!(
            o,
            "iips: {} activations ({} unconverged), mean outer {:.2}, mean inner {:.1}, max shift {:.3} dx, share {:.1} %",
            i["activations"],
            i["unconverged"],
            f(&i["mean_outer"]),
            f(&i["mean_inner"]),
            f(&i["max_shift_over_dx"]),
            100.0 * f(&i["share_of_wall_time"])
        );
    }
    if let Some(x) = s.get("failure") {
        let _ = writeln!(o, "failure: {}", x.as_str().unwrap_or(""));
    }
    o
}

/// Default width of the windows of the C_D means [s]. C_D of the moving square oscillates by ±1.5
/// with the tank's acoustic sloshing (the pressure wave of the start-up; its strongest period over
/// 1–5 s is 0.75–0.79 s at c0 = 12 m/s), so an instantaneous value measures mostly the phase of
/// that wave; a window of at least one period averages it out. 1 s is a little longer than the
/// period, which errs on the side of smoothing.
pub const DEFAULT_CD_WINDOW: f64 = 1.0;

/// C_D statistics of one body (see [`cd_stats`]).
#[derive(Clone, Debug)]
pub struct CdStats {
    pub name: String,
    /// (t, instantaneous C_D, mean over the window around t) at each whole second.
    pub windows: Vec<(f64, f64, f64)>,
    /// (t, C_D) of the largest C_D.
    pub peak: Option<(f64, f64)>,
    /// (a, b, mean over [a, b]): the last 60 % of the run.
    pub late: (f64, f64, f64),
}

/// C_D of each body from forces.csv: at every whole second (every tenth of the run if it is
/// longer than 10 s), instantaneous and the mean over a window of width `window` centred on t (the
/// last `window` of the run where it would reach beyond the end), the peak, and the mean over the
/// last 60 % of the run (2–5 s of a 5 s run).
pub fn cd_stats(series: &[crate::post::plot::Series], window: f64) -> Vec<CdStats> {
    let mut out = Vec::new();
    for (name, h) in series {
        let Some(&(t_last, _)) = h.last() else { continue };
        let mean = |a: f64, b: f64| {
            let v: Vec<f64> = h.iter().filter(|(t, _)| *t >= a - 1e-9 && *t <= b + 1e-9).map(|p| p.1).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let at = |t: f64| h.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).map_or(f64::NAN, |p| p.1);
        let every = if t_last > 10.0 { t_last / 10.0 } else { 1.0 };
        let mut windows = Vec::new();
        let mut k = 1;
        while (k as f64) * every <= t_last + 1e-9 {
            let t = (k as f64) * every;
            let (a, b) = if t + 0.5 * window > t_last + 1e-9 {
                (t_last - window, t_last)
            } else {
                (t - 0.5 * window, t + 0.5 * window)
            };
            windows.push((t, at(t), mean(a.max(0.0), b)));
            k += 1;
        }
        let peak = h.iter().max_by(|a, b| a.1.total_cmp(&b.1)).copied();
        let a = 0.4 * t_last;
        out.push(CdStats { name: name.clone(), windows, peak, late: (a, t_last, mean(a, t_last)) });
    }
    out
}

/// [`cd_stats`] as text.
fn body_history(series: &[crate::post::plot::Series], window: f64) -> String {
    let mut o = String::new();
    for b in cd_stats(series, window) {
        let _ = writeln!(o, "body {}: C_D (instantaneous, mean over a window of {window} s centred on t)", b.name);
        for (t, c, m) in &b.windows {
            let _ = writeln!(o, "  t {t:7.3} s  {c:8.4}  {m:8.4}");
        }
        if let Some((tp, cp)) = b.peak {
            let (a, t_last, m) = b.late;
            let _ = writeln!(o, "  peak {cp:.4} at t = {tp:.3} s;  mean over [{a:.3}, {t_last:.3}] s {m:.4}");
        }
    }
    o
}

fn sweep_report(t: &Table) -> Result<String> {
    let mut o = String::new();
    let mut head: Vec<String> = t.keys.clone();
    head.extend(
        ["status", "particles", "steps", "wall [s]", "l2_vx", "order", "p-steps/s", "iips act.", "iips share"]
            .map(String::from),
    );
    let mut rows: Vec<Vec<String>> = Vec::new();
    for r in &t.rows {
        let g = |c: &str| r.fields.get(t.col(c).unwrap()).cloned().unwrap_or_default();
        let short = |c: &str, prec: usize| t.num(r, c).map(|v| format!("{v:.prec$e}")).unwrap_or_else(|| "—".into());
        let mut v = r.varied.clone();
        v.push(g("status"));
        v.push(g("particles"));
        v.push(g("steps"));
        v.push(g("wall_time_s"));
        v.push(short("l2_vx", 3));
        v.push(if g("order").is_empty() { "—".into() } else { g("order") });
        v.push(short("particle_steps_per_s", 2));
        v.push(if g("iips_activations").is_empty() { "—".into() } else { g("iips_activations") });
        v.push(t.num(r, "iips_share").map(|s| format!("{:.0} %", 100.0 * s)).unwrap_or_else(|| "—".into()));
        rows.push(v);
    }
    let w: Vec<usize> = (0..head.len())
        .map(|k| rows.iter().map(|r| r[k].chars().count()).chain([head[k].chars().count()]).max().unwrap())
        .collect();
    let line = |cells: &[String]| cells.iter().zip(&w).map(|(c, w)| format!("{c:<w$}")).collect::<Vec<_>>().join("  ");
    let _ = writeln!(o, "{}", line(&head));
    for r in &rows {
        let _ = writeln!(o, "{}", line(r));
    }
    Ok(o)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// C_D = 2 + sin(2πt/0.5) sampled every 1 ms to t = 5 s with 0.5 s windows: each window spans
    /// one period, so its mean is 2 to the sampling error (the 501 samples weigh one end twice:
    /// 1/501 of an amplitude at most), the last one (4.5–5 s) included; one spike of 4 at
    /// t = 0.7 s (outside every window) is the peak.
    #[test]
    fn body_history_windows_and_peak() {
        let h: Vec<(f64, f64)> = (0..=5000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                (t, if k == 700 { 4.0 } else { 2.0 + (2.0 * std::f64::consts::PI * t / 0.5).sin() })
            })
            .collect();
        let text = body_history(&[("square".to_string(), h)], 0.5);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 1 + 5 + 1, "{text}");
        for (k, l) in lines[1..6].iter().enumerate() {
            let v: Vec<f64> = l.split_whitespace().filter_map(|w| w.parse().ok()).collect();
            assert!((v[0] - (k + 1) as f64).abs() < 1e-12, "{l}");
            assert!((v[1] - 2.0).abs() < 1e-3, "instantaneous {l}");
            assert!((v[2] - 2.0).abs() < 2.0 / 501.0 + 1e-9, "window mean {l}");
        }
        assert!(lines[6].contains("peak 4.0000 at t = 0.700 s"), "{}", lines[6]);
        let m: f64 = lines[6].rsplit(' ').next().unwrap().parse().unwrap();
        assert!(lines[6].contains("mean over [2.000, 5.000] s") && (m - 2.0).abs() < 1e-3, "{}", lines[6]);
    }
}
