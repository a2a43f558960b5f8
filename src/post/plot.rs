//! PNG figures of a sweep (plotters): L2 error against Δ with reference slopes 1 and 2, L2 error
//! against wall time (the accuracy-cost front), and the per-phase time of every run, stacked.

use crate::error::{Error, Result};
use crate::post::table::Table;
use crate::timing::Phase;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A labelled line: (label, [(x, y)]).
pub type Series = (String, Vec<(f64, f64)>);

fn perr<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> Error + '_ {
    move |e| Error::Input(format!("{}: cannot draw: {e}", path.display()))
}

/// Points per series, (x, l2) with x taken from `xcol` ("dx" or a numeric column).
fn series(t: &Table, xcol: &str) -> BTreeMap<String, Vec<(f64, f64)>> {
    let mut m: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for r in &t.rows {
        let x = if xcol == "dx" { t.dx(r) } else { t.num(r, xcol) };
        if let (Some(x), Some(e)) = (x, t.num(r, "l2_vx")) {
            if x > 0.0 && e > 0.0 {
                m.entry(t.series(r)).or_default().push((x, e));
            }
        }
    }
    for v in m.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    m
}

fn bounds(m: &BTreeMap<String, Vec<(f64, f64)>>) -> Option<((f64, f64), (f64, f64))> {
    let pts: Vec<&(f64, f64)> = m.values().flatten().collect();
    if pts.is_empty() {
        return None;
    }
    let f = |g: fn(&(f64, f64)) -> f64| {
        let lo = pts.iter().map(|p| g(p)).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(|p| g(p)).fold(f64::NEG_INFINITY, f64::max);
        (lo / 1.6, hi * 1.6)
    };
    Some((f(|p| p.0), f(|p| p.1)))
}

fn loglog(
    path: &Path,
    t: &Table,
    xcol: &str,
    title: &str,
    xdesc: &str,
    slopes: bool,
    legend: SeriesLabelPosition,
) -> Result<bool> {
    let m = series(t, xcol);
    let e = perr(path);
    let Some(((x0, x1), (y0, y1))) = bounds(&m) else {
        // no run with an L2 error (a tank or jet sweep, or none completed): no empty figure
        let _ = std::fs::remove_file(path);
        log::info!("{}: not drawn (no completed run has an L2 error of vx)", path.display());
        return Ok(false);
    };
    let root = BitMapBackend::new(path, (900, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(xdesc)
        .y_desc("L2 error of vx")
        .x_label_formatter(&|v| format!("{v:.3}"))
        .y_label_formatter(&|v| format!("{v:.1e}"))
        .draw()
        .map_err(&e)?;
    if slopes {
        // Reference slopes through the geometric middle of the data.
        let (xm, ym) = ((x0 * x1).sqrt(), (y0 * y1).sqrt());
        for (p, style) in [(1.0, BLACK.mix(0.5)), (2.0, BLACK.mix(0.8))] {
            let pts: Vec<(f64, f64)> = [x0, x1].iter().map(|&x| (x, ym * (x / xm).powf(p))).collect();
            chart
                .draw_series(LineSeries::new(pts, style.stroke_width(1)))
                .map_err(&e)?
                .label(format!("slope {p}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
    }
    for (k, (name, pts)) in m.iter().enumerate() {
        let c = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(&e)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, c.filled()))).map_err(&e)?;
    }
    finish(chart, &root, legend, path)?;
    Ok(true)
}

/// Per-phase time of every run as shares of its wall time, stacked to 100 % (the rest, "other",
/// is set-up, output and what no timer covers), with the run's wall time written over its bar.
/// Shares rather than seconds: a sweep spans three decades of wall time, and on a linear axis in
/// seconds the finest run hides all the others.
fn phases(path: &Path, t: &Table) -> Result<()> {
    let e = perr(path);
    let root = BitMapBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let n = t.rows.len();
    // Per row: the share of each phase and of "other", and the wall time.
    let bars: Vec<(Vec<f64>, f64)> = t
        .rows
        .iter()
        .map(|r| {
            let secs: Vec<f64> =
                Phase::ALL.iter().map(|p| t.num(r, &format!("phase_{}", p.name())).unwrap_or(0.0)).collect();
            let timed: f64 = secs.iter().sum();
            let wall = t.num(r, "wall_time_s").unwrap_or(timed).max(timed);
            let mut share: Vec<f64> = secs.iter().map(|s| 100.0 * s / wall.max(1e-12)).collect();
            share.push(if wall > 0.0 { 100.0 * (wall - timed) / wall } else { 0.0 });
            (share, wall)
        })
        .collect();
    // Each bar is labelled by its varied values: the non-resolution ones under the bar, the
    // resolution over it (with the wall time); the empty slots on the right hold the legend.
    let ix = t.keys.iter().position(|k| k == "resolution.dx");
    let part = |r: &crate::post::table::Row, want_dx: bool| -> String {
        let v: Vec<&str> =
            r.varied.iter().enumerate().filter(|(i, _)| (Some(*i) == ix) == want_dx).map(|(_, v)| v.as_str()).collect();
        v.join(" ")
    };
    let labels: Vec<String> = t.rows.iter().map(|r| part(r, false)).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption("Share of each run's wall time per phase", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..(n as f64 + 2.0).max(0.5), 0.0..112.0)
        .map_err(&e)?;
    let label_at = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            labels.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .y_desc("% of wall time")
        .x_desc("run: the varied values, resolution and wall time over each bar")
        .x_labels(n.max(1) * 2 + 6)
        .x_label_formatter(&label_at)
        .x_label_style(("sans-serif", 12))
        .disable_x_mesh()
        .draw()
        .map_err(&e)?;
    let names: Vec<&str> = Phase::ALL.iter().map(|p| p.name()).chain(["other"]).collect();
    for (k, name) in names.iter().enumerate() {
        let c = if k == Phase::ALL.len() { RGBColor(200, 200, 200).to_rgba() } else { Palette99::pick(k).to_rgba() };
        if bars.iter().all(|(s, _)| s[k] <= 0.0) {
            continue;
        }
        let rects: Vec<Rectangle<(f64, f64)>> = bars
            .iter()
            .enumerate()
            .map(|(i, (s, _))| {
                let lo: f64 = s[..k].iter().sum();
                Rectangle::new([(i as f64 - 0.4, lo), (i as f64 + 0.4, lo + s[k])], c.filled())
            })
            .collect();
        chart
            .draw_series(rects)
            .map_err(&e)?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.filled()));
    }
    let style = TextStyle::from(("sans-serif", 12).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom));
    let tops = t.rows.iter().zip(&bars).enumerate().flat_map(|(i, (r, (_, w)))| {
        let time = if *w > 0.0 { wall_label(*w) } else { "not run".into() };
        [(part(r, true), 106.0), (time, 101.0)].map(|(s, y)| Text::new(s, (i as f64, y), style.clone()))
    });
    chart.draw_series(tops).map_err(&e)?;
    finish(chart, &root, SeriesLabelPosition::UpperRight, path)
}

/// Wall time for a bar label: "0.84 s", "27 s", "6213 s".
fn wall_label(w: f64) -> String {
    if w < 10.0 {
        format!("{w:.2} s")
    } else {
        format!("{w:.0} s")
    }
}

/// Draws the legend and writes the PNG.
fn finish<'a, 'b: 'a, X: Ranged, Y: Ranged>(
    mut chart: ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, Y>>,
    root: &DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    pos: SeriesLabelPosition,
    path: &Path,
) -> Result<()> {
    let e = perr(path);
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// Names of the figure files, as written into a sweep folder.
pub const FIGURES: [&str; 3] = ["l2_vs_dx.png", "l2_vs_wall_time.png", "phases.png"];

/// Draws the figures that have data into `dir`; returns the names of those drawn.
pub fn all(t: &Table, dir: &Path) -> Result<Vec<&'static str>> {
    let (lr, ur) = (SeriesLabelPosition::LowerRight, SeriesLabelPosition::UpperRight);
    let mut drawn = Vec::new();
    if loglog(&dir.join(FIGURES[0]), t, "dx", "L2 error of vx against resolution", "particle spacing dx [m]", true, lr)?
    {
        drawn.push(FIGURES[0]);
    }
    if loglog(&dir.join(FIGURES[1]), t, "wall_time_s", "Accuracy against cost", "wall time [s]", false, ur)? {
        drawn.push(FIGURES[1]);
    }
    if t.rows.iter().any(|r| t.num(r, "wall_time_s").is_some()) {
        phases(&dir.join(FIGURES[2]), t)?;
        drawn.push(FIGURES[2]);
    } else {
        log::info!("{}: not drawn (no run has timings)", dir.join(FIGURES[2]).display());
    }
    Ok(drawn)
}

/// One body's C_D(t) from a run folder's forces.csv: (label, points).
pub fn read_cd(dir: &Path) -> Result<Vec<Series>> {
    let path = dir.join("forces.csv");
    // (a running run's last line may be half written)
    let (header, rows, _) = crate::output::read_whole_records(&path)?;
    let col = |name: &str| crate::output::column_of(&path, &header, name);
    let (ct, cb, cc) = (col("t")?, col("body")?, col("cd")?);
    let mut m: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for r in &rows {
        if let (Some(t), Some(b), Some(c)) = (r.get(ct), r.get(cb), r.get(cc)) {
            if let (Ok(t), Ok(c)) = (t.parse::<f64>(), c.parse::<f64>()) {
                m.entry(b.to_string()).or_default().push((t, c));
            }
        }
    }
    Ok(m.into_iter().collect())
}

/// C_D against time, one line per (label, series).
pub fn cd_history(path: &Path, series: &[(String, Vec<(f64, f64)>)]) -> Result<()> {
    lines(path, "Drag coefficient C_D = −F·e / (½ρ0U²L)", "t [s]", "C_D", series)
}

/// Numeric columns of a CSV file with a header row (rows with an unparsable field are skipped).
pub fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>> {
    let (header, rows) = crate::output::read_records(path)?;
    let cols = names.iter().map(|n| crate::output::column_of(path, &header, n)).collect::<Result<Vec<usize>>>()?;
    let mut out = vec![Vec::new(); names.len()];
    for r in &rows {
        let v: Option<Vec<f64>> = cols.iter().map(|&c| r.get(c).and_then(|x| x.parse().ok())).collect();
        if let Some(v) = v {
            for (o, x) in out.iter_mut().zip(v) {
                o.push(x);
            }
        }
    }
    Ok(out)
}

/// The jet's plate pressure p/(ρU²) against x/H for each (label, run folder), with Taylor's
/// solution (S-17).
pub fn plate_pressure(path: &Path, runs: &[(String, PathBuf)]) -> Result<()> {
    let mut series = run_series(runs, "plate_pressure.csv", "x_over_h", "p_over_rho_u2")?;
    let taylor: Vec<(f64, f64)> =
        (-200..=200).map(|k| k as f64 / 40.0).map(|x| (x, crate::case::taylor_jet::pressure(x))).collect();
    series.push(("Taylor (1966), S-17".into(), taylor));
    lines(path, "Plate pressure, averaged over setup.average_window", "x/H", "p/(ρU²)", &series)
}

/// (label, points (x, y)) of each run, from columns `x` and `y` of the run folder's `file`.
fn run_series(runs: &[(String, PathBuf)], file: &str, x: &str, y: &str) -> Result<Vec<Series>> {
    runs.iter()
        .map(|(label, dir)| {
            let c = read_columns(&dir.join(file), &[x, y])?;
            Ok((label.clone(), c[0].iter().copied().zip(c[1].iter().copied()).collect()))
        })
        .collect()
}

/// The jet's stagnation pressure p(0)/(ρU²) against tU/L for each (label, run folder).
pub fn stagnation(path: &Path, runs: &[(String, PathBuf)]) -> Result<()> {
    let series = run_series(runs, "stagnation.csv", "t_u_over_l", "p_over_rho_u2")?;
    lines(path, "Stagnation pressure p(0)/(ρU²)", "tU/L", "p/(ρU²)", &series)
}

/// Lines y(x), one per (label, series), on linear axes fitted to the data.
pub fn lines(
    path: &Path,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    let e = perr(path);
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let pts = series.iter().flat_map(|s| s.1.iter());
    let (mut t0, mut t1, mut c0, mut c1) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for p in pts {
        t0 = t0.min(p.0);
        t1 = t1.max(p.0);
        c0 = c0.min(p.1);
        c1 = c1.max(p.1);
    }
    let pad = 0.05 * (c1 - c0).max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1.max(t0 + 1e-9), (c0 - pad)..(c1 + pad))
        .map_err(&e)?;
    chart.configure_mesh().x_desc(x_desc).y_desc(y_desc).draw().map_err(&e)?;
    for (k, (name, p)) in series.iter().enumerate() {
        let c = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(p.clone(), c.stroke_width(2)))
            .map_err(&e)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    finish(chart, &root, SeriesLabelPosition::UpperRight, path)
}

/// A map of |v|/U over the particles of a snapshot (the paper's Fig. 12 view): each particle a
/// square of side 1.5Δ (so that a disordered cloud leaves no white gaps), colour by |v|/U on
/// [0, vmax] (viridis); wall and body particles grey, drawn first.
pub fn speed_map(snapshot: &Path, path: &Path, vmax: Option<f64>) -> Result<()> {
    field_map(snapshot, path, MapField::SpeedRatio, vmax)
}

/// What [`field_map`] colours the fluid particles by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapField {
    /// |v|/U (`v_over_u`).
    SpeedRatio,
    /// p/(ρ0U²) (`pressure` over the `pressure_scale` attribute), negative values as 0.
    Pressure,
}

/// A map of one snapshot: fluid particles coloured by `field` (viridis, 0 … vmax; vmax defaults
/// to the fluid's largest value), walls grey, the inlet buffer light grey.
pub fn field_map(snapshot: &Path, path: &Path, field: MapField, vmax: Option<f64>) -> Result<()> {
    use plotters::style::colors::colormaps::ViridisRGB;
    // (x, y, kind, value, …) of the map
    type MapData = (Vec<f64>, Vec<f64>, Vec<u8>, f64, f64);
    let r = (|| -> hdf5::Result<MapData> {
        let f = hdf5::File::open(snapshot)?;
        let values = match field {
            MapField::SpeedRatio => f.dataset("v_over_u")?.read_raw()?,
            MapField::Pressure => {
                let scale: f64 = f.attr("pressure_scale")?.read_scalar()?;
                f.dataset("pressure")?.read_raw::<f64>()?.into_iter().map(|p| p / scale).collect()
            }
        };
        Ok((
            f.dataset("position")?.read_raw()?,
            values,
            f.dataset("kind")?.read_raw()?,
            f.attr("dx")?.read_scalar()?,
            f.attr("time")?.read_scalar()?,
        ))
    })()
    .map_err(|source| Error::Hdf5 { path: snapshot.to_path_buf(), source })?;
    let (x, s, kind, dx, time) = r;
    let title = match field {
        MapField::SpeedRatio => "|v|/U",
        MapField::Pressure => "p/(ρ0U²)",
    };
    let e = perr(path);
    let n = s.len();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for i in 0..n {
        for a in 0..2 {
            lo[a] = lo[a].min(x[2 * i + a]);
            hi[a] = hi[a].max(x[2 * i + a]);
        }
    }
    let vmax = vmax.unwrap_or_else(|| (0..n).filter(|&i| kind[i] == 0).map(|i| s[i]).fold(0.0, f64::max).max(1e-12));
    let aspect = (hi[1] - lo[1] + dx) / (hi[0] - lo[0] + dx);
    let width = 1400u32;
    let height = ((width as f64 - 120.0) * aspect + 90.0) as u32;
    let root = BitMapBackend::new(path, (width, height.clamp(200, 2000))).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (main, bar) = root.split_horizontally(width - 110);
    let mut chart = ChartBuilder::on(&main)
        .caption(format!("{title} at t = {time:.4} s"), ("sans-serif", 24))
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d((lo[0] - dx)..(hi[0] + dx), (lo[1] - dx)..(hi[1] + dx))
        .map_err(&e)?;
    chart.configure_mesh().disable_mesh().x_desc("x [m]").y_desc("y [m]").draw().map_err(&e)?;
    let h = 0.75 * dx;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| kind[i] == 0);
    chart
        .draw_series(order.into_iter().map(|i| {
            let (px, py) = (x[2 * i], x[2 * i + 1]);
            let c = if kind[i] == 0 {
                ViridisRGB::get_color_normalized(s[i].clamp(0.0, vmax), 0.0, vmax)
            } else if kind[i] == crate::output::snapshot::KIND_INLET {
                RGBColor(210, 210, 210)
            } else {
                RGBColor(150, 150, 150)
            };
            Rectangle::new([(px - h, py - h), (px + h, py + h)], c.filled())
        }))
        .map_err(&e)?;
    // colour bar
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(45)
        .margin_right(10)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..1.0, 0.0..vmax)
        .map_err(&e)?;
    cb.configure_mesh().disable_mesh().disable_x_axis().y_label_formatter(&|v| format!("{v:.2}")).draw().map_err(&e)?;
    let k = 100;
    cb.draw_series((0..k).map(|j| {
        let (a, b) = (vmax * j as f64 / k as f64, vmax * (j + 1) as f64 / k as f64);
        Rectangle::new([(0.0, a), (1.0, b)], ViridisRGB::get_color_normalized(0.5 * (a + b), 0.0, vmax).filled())
    }))
    .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}
