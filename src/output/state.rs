//! What a snapshot of a running simulation holds: the integrated state, the evaluated fields,
//! and the per-row fields a reader needs (the wall velocity, the kind of every row, the
//! free-surface flags). The file format is [`super::snapshot`]'s.

use super::snapshot;
use crate::error::Result;
use crate::simulation::Simulation;
use crate::Vec2;
use std::path::Path;

impl Simulation {
    /// Snapshot fields that differ from the state's: the wall velocity (not the ghost one) of
    /// wall rows, the kind of every row, the free-surface flags.
    fn row_fields(&self) -> RowFields {
        let n = self.fluid.state.len();
        let mut vel = self.rhs.aux.vel.clone();
        let mut kind = vec![0u8; n];
        let layout = self.rhs.layout;
        if let Some(w) = &self.rhs.walls {
            for (k, row) in layout.walls().enumerate() {
                vel[row] = self.rhs.aux.v0[row];
                kind[row] = (1 + w.set_of[k]).min(snapshot::KIND_INLET as u16 - 1) as u8;
            }
        }
        kind[layout.buffer()].fill(snapshot::KIND_INLET);
        let mut surface = self.rhs.aux.surface.clone();
        surface.resize(n, 0);
        RowFields { vel, kind, surface }
    }

    /// Writes the current state as the snapshot with output index `output_index` (with the
    /// run's totals so far) to `path`.
    pub fn write_snapshot(&self, path: &Path, output_index: u64, run_totals: &str) -> Result<()> {
        let fields = self.row_fields();
        snapshot::write(path, &self.snapshot_data(output_index, &fields, Some(run_totals)))
    }

    fn snapshot_data<'a>(
        &'a self,
        output_index: u64,
        fields: &'a RowFields,
        run_totals: Option<&'a str>,
    ) -> snapshot::SnapshotData<'a> {
        let s = &self.fluid.state;
        let aux = &self.rhs.aux;
        snapshot::SnapshotData {
            position: &s.x,
            velocity: &fields.vel,
            kind: &fields.kind,
            surface: &fields.surface,
            open_flow: self.open.as_ref().map(|ob| ob.to_snapshot()),
            run_totals,
            velocity_scale: self.case.velocity_scale(),
            pressure_scale: self.case.material.rho0 * self.case.velocity_scale().powi(2),
            density: &aux.rho,
            pressure: &aux.p,
            volume: &s.vol,
            mass: &s.mass,
            momentum: &s.mom,
            grad_c: &aux.grad_c,
            id: &self.fluid.id,
            time: self.t,
            step: self.step,
            output_index,
            dx: self.case.dx,
            h: self.case.h,
            case: &self.case.name,
        }
    }
}

/// Per-row snapshot fields (see [`Simulation::row_fields`]).
struct RowFields {
    vel: Vec<Vec2>,
    kind: Vec<u8>,
    surface: Vec<u8>,
}
