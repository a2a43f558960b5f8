//! Inflow and outflow (method.md §10.3, §10.4): the inlet buffer of the impinging jet and the
//! removal of particles that leave the plate.
//!
//! Rows of the state: fluid `0..n_free`, inlet buffer `n_free..n_fluid`, walls `n_fluid..`.
//! Buffer particles carry the inflow state (ρ_in, v_in = (0, −U), ω = Δ²): the right-hand side
//! gives them v0 = v_in and no momentum or volume rate, and sees their state, not their integrated
//! one, so the fluid next to the inlet meets the ordinary pair flux of the inflow state. Their mass
//! does gather the pair mass fluxes (the buffer absorbs exactly what it gives the fluid), and
//! [`OpenBoundaries::restore`] puts it back to ρ_in Δ² after every step, adding the difference to
//! the inflow: so the balance
//!
//! ```text
//! M(t) − M(0) = M_in − M_out + ΔM_update   (ΔM_update: the mass the IIPS field update changes
//!                                           inside the fluid: MLS, and ACS's wall terms)
//! ```
//!
//! closes to round-off, and a test can say so. After each complete step
//! [`OpenBoundaries::update`] turns buffer particles below the inlet plane into fluid, adds a new
//! buffer row at the top when the last one has moved down by Δ, and removes fluid beyond
//! |x| = `x_out` or below `y_out`. New particles take fresh ids; a removed id is never reused.
//!
//! What a step adds to the counters goes through a [`Ledger`]: a serial run books it at once; a
//! rank of a decomposed run (`shared`, see crate::decomposition) keeps it, because only the
//! owner of a row may book it, and books the ledger settled over all ranks, in the serial run's
//! order, so that the counters are the serial run's to the bit.

use crate::particles::{Fluid, RowLayout, State};
use crate::Vec2;

/// The inlet buffer: rows of lattice particles over |x − x_c| < half_width above y = y_plane.
#[derive(Clone, Debug)]
pub struct Inlet {
    pub y_plane: f64,
    pub x_center: f64,
    pub half_width: f64,
    pub velocity: Vec2,
    pub rho: f64,
    pub layers: usize,
    pub dx: f64,
}

/// Counters of the open boundaries (summary.json `open_boundaries`).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Flow {
    /// Mass that entered the fluid: converted buffer particles plus the buffer's pair fluxes [kg/m].
    pub mass_in: f64,
    /// Mass of the removed particles [kg/m].
    pub mass_out: f64,
    pub created: u64,
    pub converted: u64,
    pub removed: u64,
    /// Fluid mass at t = 0 [kg/m].
    pub initial_mass: f64,
    /// Mass changed inside the fluid by the IIPS field updates: MLS does not conserve it, ACS
    /// does except for its wall terms (§9.1).
    pub correction_mass_change: f64,
}

impl Flow {
    /// The relative defect of M(t) − M(0) = M_in − M_out + ΔM_update, for the fluid mass M(t).
    pub fn balance_error(&self, mass: f64) -> f64 {
        (mass - self.initial_mass - (self.mass_in - self.mass_out + self.correction_mass_change)) / self.initial_mass
    }
}

#[derive(Clone, Debug)]
pub struct OpenBoundaries {
    pub inlet: Inlet,
    pub x_out: f64,
    pub y_out: f64,
    pub flow: Flow,
    pub next_id: u64,
    /// A rank's: the step's counts wait in `ledger` for the other ranks' (see the module doc).
    pub shared: bool,
    /// The counts of the last step, when `shared`.
    pub ledger: Ledger,
}

/// What one step's [`OpenBoundaries::restore`] and [`OpenBoundaries::update`] add to the
/// counters, row by row, in row order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ledger {
    /// Per buffer row: its position and the mass it gave the fluid (by the pair fluxes).
    pub given: Vec<(Vec2, f64)>,
    /// Per removed free row: its row before the update, its id and its mass.
    pub removed: Vec<(usize, u64, f64)>,
    /// The mass of each converted buffer row.
    pub converted: Vec<f64>,
}

impl Inlet {
    fn mass(&self) -> f64 {
        self.rho * self.dx * self.dx
    }
    /// x of the buffer columns.
    pub fn columns(&self) -> Vec<f64> {
        let n = (2.0 * self.half_width / self.dx).round() as i64;
        (0..n).map(|i| self.x_center - self.half_width + (i as f64 + 0.5) * self.dx).collect()
    }
    /// y of the initial buffer rows.
    pub fn initial_rows(&self) -> Vec<f64> {
        (0..self.layers).map(|k| self.y_plane + (k as f64 + 0.5) * self.dx).collect()
    }
    /// Appends one buffer particle at x to `st`.
    pub fn push(&self, st: &mut State, x: Vec2) {
        let m = self.mass();
        st.x.push(x);
        st.vol.push(self.dx * self.dx);
        st.mass.push(m);
        st.mom.push(self.velocity * m);
    }
}

/// A change of the rows made by [`OpenBoundaries::update`].
#[derive(Clone, Debug)]
pub struct Relayout {
    /// The new layout.
    pub layout: RowLayout,
    /// The old row of every new row, `None` for a created one (see
    /// [`crate::neighbors::NeighborSearch::carry`]).
    pub old_of_new: Vec<Option<usize>>,
}

impl OpenBoundaries {
    /// The counters a snapshot carries (`open_flow`, see crate::output::snapshot), with next_id.
    pub fn to_snapshot(&self) -> [f64; 8] {
        let f = &self.flow;
        [
            f.mass_in,
            f.mass_out,
            f.created as f64,
            f.converted as f64,
            f.removed as f64,
            self.next_id as f64,
            f.initial_mass,
            f.correction_mass_change,
        ]
    }

    /// The inverse of [`OpenBoundaries::to_snapshot`].
    pub fn from_snapshot(&mut self, v: &[f64]) -> bool {
        if v.len() != 8 {
            return false;
        }
        self.flow = Flow {
            mass_in: v[0],
            mass_out: v[1],
            created: v[2] as u64,
            converted: v[3] as u64,
            removed: v[4] as u64,
            initial_mass: v[6],
            correction_mass_change: v[7],
        };
        self.next_id = v[5] as u64;
        true
    }

    /// Puts the buffer rows back to the inflow state (their positions are left: they move with
    /// v_in exactly). With `exchanged`, the mass they lost since is what the fluid received from
    /// them and counts as inflow; without, the change was not an exchange (MLS's volume line).
    pub fn restore(&mut self, st: &mut State, layout: &RowLayout, exchanged: bool) {
        let (m, vol, q) = (self.inlet.mass(), self.inlet.dx * self.inlet.dx, self.inlet.velocity * self.inlet.mass());
        let mut given = Vec::with_capacity(layout.buffer().len());
        for i in layout.buffer() {
            given.push((st.x[i], m - st.mass[i]));
            st.mass[i] = m;
            st.vol[i] = vol;
            st.mom[i] = q;
        }
        if exchanged {
            self.record(Ledger { given, ..Ledger::default() });
        }
    }

    /// Books `l` now (a serial run) or keeps it for the settlement over the ranks (`shared`).
    fn record(&mut self, l: Ledger) {
        if self.shared {
            let k = &mut self.ledger;
            k.given.extend(l.given);
            k.removed.extend(l.removed);
            k.converted.extend(l.converted);
        } else {
            self.book(&l);
        }
    }

    /// Adds the counts of `l` to the counters: the mass each buffer row gave, in row order, then
    /// the removals and the conversions, each in its order. Each term is added to the counter
    /// on its own, so that a ledger that gathers several (a run over ranks settles an IIPS
    /// pass's rounds at once) books the serial run's bits.
    pub fn book(&mut self, l: &Ledger) {
        let f = &mut self.flow;
        for (_, g) in &l.given {
            f.mass_in += g;
        }
        for &(_, _, m) in &l.removed {
            f.mass_out += m;
            f.removed += 1;
        }
        for &m in &l.converted {
            f.mass_in += m;
            f.converted += 1;
        }
    }

    fn outside(&self, x: Vec2) -> bool {
        (x[0] - self.inlet.x_center).abs() > self.x_out || x[1] < self.y_out
    }

    /// Converts, creates and removes particles after a complete step (see the module doc).
    /// Returns the new layout if it changed.
    pub fn update(&mut self, fluid: &mut Fluid, layout: &RowLayout) -> Option<Relayout> {
        let st = &fluid.state;
        let RowLayout { n_free, n_fluid, n } = *layout;
        debug_assert_eq!(n, st.len());
        let mut keep: Vec<usize> = Vec::with_capacity(n + 64);
        let mut counts = Ledger::default();
        for i in 0..n_free {
            if self.outside(st.x[i]) {
                counts.removed.push((i, fluid.id[i], st.mass[i]));
            } else {
                keep.push(i);
            }
        }
        let mut buffer = Vec::new();
        for i in n_free..n_fluid {
            if st.x[i][1] < self.inlet.y_plane {
                counts.converted.push(st.mass[i]);
                keep.push(i);
            } else {
                buffer.push(i);
            }
        }
        self.record(counts);
        let new_free = keep.len();
        // a new row at the top once the last one has moved down by Δ
        let dx = self.inlet.dx;
        let top = (n_free..n_fluid).map(|i| st.x[i][1]).fold(f64::NEG_INFINITY, f64::max);
        let highest = self.inlet.y_plane + (self.inlet.layers as f64 - 0.5) * dx;
        let mut new_rows = Vec::new();
        let mut y = if top.is_finite() { top + dx } else { self.inlet.y_plane + 0.5 * dx };
        while y <= highest + 1e-9 * dx {
            new_rows.push(y);
            y += dx;
        }
        if new_free == n_free && buffer.len() == n_fluid - n_free && new_rows.is_empty() {
            return None;
        }
        keep.extend_from_slice(&buffer);
        let mut out = State::default();
        let mut id = Vec::with_capacity(n + 64);
        let take = |out: &mut State, id: &mut Vec<u64>, i: usize| {
            out.x.push(st.x[i]);
            out.vol.push(st.vol[i]);
            out.mass.push(st.mass[i]);
            out.mom.push(st.mom[i]);
            id.push(fluid.id[i]);
        };
        for &i in &keep {
            take(&mut out, &mut id, i);
        }
        let columns = self.inlet.columns();
        for &y in &new_rows {
            for &x in &columns {
                self.inlet.push(&mut out, Vec2::new(x, y));
                id.push(self.next_id);
                self.next_id += 1;
                self.flow.created += 1;
            }
        }
        let new_fluid = out.len();
        for i in n_fluid..n {
            take(&mut out, &mut id, i);
        }
        let layout = RowLayout { n_free: new_free, n_fluid: new_fluid, n: out.len() };
        fluid.state = out;
        fluid.id = id;
        // old row of each new row: the kept free and buffer rows, the created ones, the walls
        let created = new_fluid - keep.len();
        let old_of_new = keep
            .iter()
            .map(|&i| Some(i))
            .chain(std::iter::repeat_n(None, created))
            .chain((n_fluid..n).map(Some))
            .collect();
        Some(Relayout { layout, old_of_new })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (OpenBoundaries, Fluid, RowLayout) {
        let inlet = Inlet {
            y_plane: 1.0,
            x_center: 0.0,
            half_width: 0.2,
            velocity: Vec2::new(0.0, -1.0),
            rho: 1000.0,
            layers: 2,
            dx: 0.1,
        };
        let mut st = State::default();
        // two fluid particles, one of them beyond x_out; then the buffer; then one wall particle
        for x in [Vec2::new(0.05, 0.5), Vec2::new(3.0, 0.5)] {
            inlet.push(&mut st, x);
        }
        for &y in &inlet.initial_rows() {
            for &x in &inlet.columns() {
                inlet.push(&mut st, Vec2::new(x, y));
            }
        }
        inlet.push(&mut st, Vec2::new(0.0, -0.05));
        let n = st.len();
        let ob = OpenBoundaries {
            inlet,
            x_out: 2.0,
            y_out: -1.0,
            flow: Flow::default(),
            next_id: n as u64,
            shared: false,
            ledger: Ledger::default(),
        };
        (ob, Fluid { state: st, id: (0..n as u64).collect() }, RowLayout { n_free: 2, n_fluid: n - 1, n })
    }

    /// Moving the buffer down by Δ + ε converts its first row (4 particles: it crossed the
    /// plane), creates one new row at the top (the last one has moved down by Δ), spaced Δ, removes the particle beyond x_out, and books the
    /// masses; ids stay unique, the wall row stays last.
    #[test]
    fn converts_creates_and_removes() {
        let (mut ob, mut f, layout) = setup();
        let m = 1000.0 * 0.01;
        for i in layout.buffer() {
            f.state.x[i][1] -= 0.11;
        }
        // the buffer lost 1e-3 kg to the fluid by pair fluxes
        f.state.mass[2] -= 1e-3;
        ob.restore(&mut f.state, &layout, true);
        assert!((ob.flow.mass_in - 1e-3).abs() < 1e-15);
        let x_old = f.state.x.clone();
        let relayout = ob.update(&mut f, &layout).unwrap();
        let new = relayout.layout;
        // the kept rows map to their old rows, the created ones to none, the wall last
        let old: Vec<Option<usize>> = relayout.old_of_new;
        assert_eq!(old.len(), new.n);
        assert_eq!(old.iter().filter(|o| o.is_none()).count(), 4);
        assert!(old[new.n_fluid - 4..new.n_fluid].iter().all(|o| o.is_none()));
        assert_eq!(old[new.n - 1], Some(layout.n - 1));
        for (i, o) in old.iter().enumerate() {
            if let Some(o) = *o {
                assert_eq!(f.state.x[i], x_old[o], "row {i} is not old row {o}");
            }
        }
        assert_eq!(ob.flow.removed, 1);
        assert_eq!(ob.flow.converted, 4);
        assert_eq!(ob.flow.created, 4);
        assert_eq!(new, RowLayout { n_free: 5, n_fluid: 5 + 8, n: 5 + 8 + 1 });
        let new_nf = new.n_fluid;
        assert!((ob.flow.mass_in - (1e-3 + 4.0 * m)).abs() < 1e-12);
        assert!((ob.flow.mass_out - m).abs() < 1e-15);
        let ys: Vec<f64> = (5..new_nf).map(|i| f.state.x[i][1]).collect();
        assert!((ys[7] - ys[0] - 0.1).abs() < 1e-12, "{ys:?}");
        assert_eq!(f.state.x.last().unwrap()[1], -0.05);
        let mut ids = f.id.clone();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), f.id.len());
        // nothing to do the next time
        assert!(ob.update(&mut f, &new).is_none());
    }
}
