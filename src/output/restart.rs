//! Restart: what a snapshot carries beyond the state (the run's totals so far), loading a
//! snapshot back into a [`Simulation`], and the logs a restarted run keeps.

use crate::error::{Error, Result};
use crate::output::{self, snapshot};
use crate::particles::RowLayout;
use crate::shifting::pass::IipsTotals;
use crate::simulation::Simulation;
use crate::timing::Phase;
use std::path::Path;

/// What a snapshot carries of the run so far (attribute `run_totals`, JSON), so that the summary
/// of a restarted run counts the whole run and its first step is not regularised twice.
#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct RunTotals {
    wall_time_s: f64,
    phases: std::collections::BTreeMap<String, f64>,
    iips: Option<IipsTotals>,
    last_activation_step: Option<u64>,
}

impl Simulation {
    /// The `run_totals` attribute of a snapshot written `segment_s` seconds into this run.
    pub(crate) fn run_totals(&self, segment_s: f64) -> String {
        let timers = self.phase_timers();
        let totals = RunTotals {
            wall_time_s: self.prior_wall_s + segment_s,
            phases: Phase::ALL.iter().map(|p| (p.name().to_string(), timers.seconds(*p))).collect(),
            iips: self.shifting.as_ref().map(|sp| sp.totals),
            last_activation_step: self.last_activation_step,
        };
        serde_json::to_string(&totals).expect("run totals serialise")
    }

    /// Loads the state of a snapshot written by this case (same particle count, Δ and h).
    /// Returns the snapshot's output index.
    pub fn restart_from(&mut self, path: &Path) -> Result<usize> {
        let r = snapshot::read(path)?;
        let c = &self.case;
        let bad = |what: String| Error::Input(format!("--restart {}: {what}", path.display()));
        // With inflow and outflow the row count changes: the snapshot's kinds give the layout
        // (fluid, inlet buffer, walls), and its `open_flow` the counters.
        let open_layout = match &self.open {
            Some(_) => {
                let n_walls = self.layout().walls().len();
                let n_free = r.kind.iter().take_while(|&&k| k == 0).count();
                let n_buf = r.kind[n_free..].iter().take_while(|&&k| k == snapshot::KIND_INLET).count();
                let tail_ok = r.kind.len() == n_free + n_buf + n_walls
                    && r.kind[n_free + n_buf..].iter().all(|&k| k != 0 && k != snapshot::KIND_INLET);
                if !tail_ok {
                    return Err(bad(format!(
                        "its rows are not fluid, inlet buffer, then the case's {n_walls} wall particles"
                    )));
                }
                let Some(flow) = &r.open_flow else {
                    return Err(bad("has no open_flow attribute (written by a case without inflow)".into()));
                };
                let layout = RowLayout { n_free, n_fluid: n_free + n_buf, n: r.kind.len() };
                Some((layout, flow.clone()))
            }
            None => None,
        };
        if open_layout.is_none() && r.position.len() != self.particles() {
            return Err(bad(format!("has {} particles, the case has {}", r.position.len(), self.particles())));
        }
        if (r.dx / c.dx - 1.0).abs() > 1e-12 || (r.h / c.h - 1.0).abs() > 1e-12 {
            return Err(bad(format!(
                "was written with dx = {}, h = {}; the case has dx = {}, h = {}",
                r.dx, r.h, c.dx, c.h
            )));
        }
        if r.time > c.t_end {
            return Err(bad(format!("is at t = {} s, past time.t_end = {}", r.time, c.t_end)));
        }
        let st = &mut self.fluid.state;
        st.x = r.position;
        st.vol = r.volume;
        st.mass = r.mass;
        st.mom = r.momentum;
        self.fluid.id = r.id;
        self.t = r.time;
        self.step = r.step;
        if let Some(text) = &r.run_totals {
            let totals: RunTotals = serde_json::from_str(text)
                .map_err(|e| bad(format!("its run_totals attribute is not readable: {e}")))?;
            self.prior_wall_s = totals.wall_time_s;
            for p in Phase::ALL {
                self.timers.add_seconds(p, totals.phases.get(p.name()).copied().unwrap_or(0.0));
            }
            if let (Some(sp), Some(t)) = (&mut self.shifting, totals.iips) {
                sp.totals = t;
            }
            self.last_activation_step = totals.last_activation_step;
            self.skip_regularise_at = totals.last_activation_step.filter(|&s| s == r.step);
        }
        if let (Some((layout, flow)), Some(ob)) = (open_layout, &mut self.open) {
            if !ob.from_snapshot(&flow) {
                return Err(bad(format!("open_flow has {} entries, 8 expected", flow.len())));
            }
            self.rhs.layout = layout;
        }
        Ok(r.output_index as usize)
    }
}

/// The rows of a log whose integer column `col` is below `step` (the rows a restarted run will
/// write again are dropped); `None` when there is no log. A last line a kill cut short is dropped
/// too (a row at or after the snapshot's step, which the restarted run writes again).
pub(crate) fn truncate_log(path: &Path, col: &str, step: u64) -> Result<Option<Vec<csv::StringRecord>>> {
    if !path.is_file() {
        return Ok(None);
    }
    let (header, rows, cut) = output::read_whole_records(path)?;
    if cut > 0 {
        // a restart writes that step's row again
        log::warn!("{}: its last line was cut short ({cut} bytes without a line end); dropped", path.display());
    }
    let c = output::column_of(path, &header, col)?;
    let keep = |r: &csv::StringRecord| r.get(c).and_then(|v| v.parse::<f64>().ok()).is_some_and(|s| (s as u64) < step);
    Ok(Some(rows.into_iter().filter(keep).collect()))
}
