//! The table of a sweep, `sweep.csv`: the varied keys, then the [`fixed_columns`] and the columns
//! of the case kind; the series a row belongs to and the observed order against the next-coarser
//! Δ of its series.

use crate::error::{Error, Result};
use crate::timing::Phase;
use std::path::Path;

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

/// A row of sweep.csv: the varied values, then one field per [`Table::columns`].
#[derive(Clone, Debug)]
pub struct Row {
    pub varied: Vec<String>,
    pub fields: Vec<String>,
}

/// A parsed sweep.csv: the varied keys, the columns after them (the [`fixed_columns`], then
/// those of the case kind: C_D statistics per body for a tank, P(0)/ρU² for the jet), the rows.
#[derive(Clone, Debug)]
pub struct Table {
    pub keys: Vec<String>,
    pub columns: Vec<String>,
    pub rows: Vec<Row>,
}

impl Table {
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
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

    pub fn to_csv(&self) -> Result<String> {
        let mut w = csv::Writer::from_writer(Vec::new());
        let err = |e: csv::Error| Error::Input(format!("sweep.csv: {e}"));
        w.write_record(self.keys.iter().chain(&self.columns)).map_err(err)?;
        for r in &self.rows {
            w.write_record(r.varied.iter().chain(&r.fields)).map_err(err)?;
        }
        let bytes = w.into_inner().map_err(|e| Error::Input(format!("sweep.csv: {e}")))?;
        Ok(String::from_utf8(bytes).expect("UTF-8 fields"))
    }

    pub fn read(path: &Path) -> Result<Table> {
        let (header, records) = crate::output::read_records(path)?;
        let header: Vec<String> = header.iter().map(String::from).collect();
        let fixed = fixed_columns();
        let nk = header.iter().position(|h| h == "status").unwrap_or(header.len());
        if header.len() < nk + fixed.len() || header[nk..nk + fixed.len()] != fixed[..] {
            return Err(Error::Input(format!("{}: not a sweep.csv of this version (header differs)", path.display())));
        }
        let rows = records
            .iter()
            .map(|r| {
                let v: Vec<String> = r.iter().map(String::from).collect();
                Row { varied: v[..nk.min(v.len())].to_vec(), fields: v[nk.min(v.len())..].to_vec() }
            })
            .collect();
        Ok(Table { keys: header[..nk].to_vec(), columns: header[nk..].to_vec(), rows })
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
