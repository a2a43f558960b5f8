//! What IIPS needs from the other processes of a run split over ranks (crate::distributed), in
//! one interface: the reductions (a maximum, an exact sum, a count) and the refresh of the rows
//! a process holds but another owns (its halo). In one process ([`OneProcess`]) every row is
//! owned, the reductions are the identity and there is nothing to refresh.
//!
//! A process runs the IIPS pass on every row it holds. The values of its owned rows are the
//! serial run's when every row within the reach of the next operation holds its owner's values:
//! the pass refreshes the halo before each product of MINRES (the Lanczos vector), after each
//! solve (the displacement), before each ACS sub-step and after the field update (the state).

use super::exact_sum::ExactSum;

pub trait Across {
    /// Which of this process's rows it owns (rows past the slice's end: none); `None`: all.
    fn owned(&self) -> Option<&[bool]>;
    /// The largest of the processes' values.
    fn max(&self, x: f64) -> f64;
    /// The exact sum of the processes' sums.
    fn sum(&self, s: ExactSum) -> ExactSum;
    /// The sum of the processes' counts.
    fn count(&self, n: u64) -> u64;
    /// The owners' values of the rows this process holds and another owns: every process
    /// packs `width` values of each of its owned rows another holds (`pack(row, out)`), and
    /// gets back each of its halo rows with the `width` values its owner packed, as
    /// (rows, values row after row). Only the rows exchanged are packed and returned. Every
    /// process calls it at the same point.
    fn refresh_rows(&self, width: usize, pack: &dyn Fn(usize, &mut [f64])) -> (&[usize], Vec<f64>);

    /// For every row this process holds and another owns, with `slot(row) = Some(s)`: writes
    /// `vals[s·width..(s + 1)·width]` with what the owner holds in its slot of that row (zeros
    /// where the owner has no slot for it). Every process calls it at the same point.
    fn refresh(&self, width: usize, slot: &dyn Fn(usize) -> Option<usize>, vals: &mut [f64]) {
        let (rows, got) = self.refresh_rows(width, &|i, out: &mut [f64]| match slot(i) {
            Some(s) => out.copy_from_slice(&vals[s * width..(s + 1) * width]),
            None => out.fill(0.0),
        });
        for (&i, w) in rows.iter().zip(got.chunks_exact(width)) {
            if let Some(s) = slot(i) {
                vals[s * width..(s + 1) * width].copy_from_slice(w);
            }
        }
    }
}

/// Whether `row` is one `across` owns.
pub fn owns(across: &dyn Across, row: usize) -> bool {
    across.owned().is_none_or(|o| o.get(row).copied().unwrap_or(false))
}

/// One process: it owns every row.
#[derive(Clone, Copy, Debug, Default)]
pub struct OneProcess;

impl Across for OneProcess {
    fn owned(&self) -> Option<&[bool]> {
        None
    }
    fn max(&self, x: f64) -> f64 {
        x
    }
    fn sum(&self, s: ExactSum) -> ExactSum {
        s
    }
    fn count(&self, n: u64) -> u64 {
        n
    }
    fn refresh_rows(&self, _width: usize, _pack: &dyn Fn(usize, &mut [f64])) -> (&[usize], Vec<f64>) {
        (&[], Vec::new())
    }
}
