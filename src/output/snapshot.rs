//! One HDF5 file per output time: the full integrated state plus derived fields.
//!
//! Datasets: `position` (N×2), `velocity` (N×2), `density`, `pressure`, `volume`, `mass`,
//! `momentum` (N×2, q = m v as integrated, so that a restart is exact), `grad_c` (N×2),
//! `v_over_u` (|v|/U), `id` (u64), `connectivity` (u32, the rows 0..N−1: the XDMF topology), `kind` (u8: 0 fluid, 1 tank wall or plate, 2 + k body k,
//! 255 inlet buffer), `surface` (u8: 0 interior, 1 band of truncated support, 2 free surface;
//! all 0 when detection is off). Wall rows carry their wall velocity and their ghost density and
//! pressure (method.md §10.2). The row count changes between the snapshots of a case with inflow
//! and outflow; `id` follows a particle.
//! Attributes: `time`, `step`, `output_index`, `dx`, `h`, `velocity_scale` (U), `pressure_scale`
//! (ρ0U²), `case`, `version`, `git_commit`,
//! and with open boundaries `open_flow` = [mass_in, mass_out, created, converted, removed,
//! next_id, initial_mass, correction_mass_change] (what a restart needs to carry the balance on);
//! `run_totals` (JSON: wall time, phase times and IIPS totals so far, the step of the last IIPS
//! activation) so that a restarted run's summary counts the whole run.

use crate::error::{Error, Result};
use crate::output::tmp_path;
use crate::Vec2;
use hdf5::types::VarLenUnicode;
use std::path::Path;

/// The element type of a snapshot dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Elem {
    F64,
    U64,
    U32,
    U8,
}

impl Elem {
    /// Bytes of one element.
    pub fn bytes(self) -> usize {
        self.xdmf().1 as usize
    }
    /// XDMF NumberType and Precision of this HDF5 type.
    pub fn xdmf(self) -> (&'static str, u8) {
        match self {
            Elem::F64 => ("Float", 8),
            Elem::U64 => ("UInt", 8),
            Elem::U32 => ("UInt", 4),
            Elem::U8 => ("UChar", 1),
        }
    }
}

/// One per-row dataset of a snapshot: name, whether it is N×2, its element type.
#[derive(Clone, Copy, Debug)]
pub struct Dataset {
    pub name: &'static str,
    pub vector: bool,
    pub ty: Elem,
}

const fn ds(name: &'static str, vector: bool, ty: Elem) -> Dataset {
    Dataset { name, vector, ty }
}

/// Rows 0..N−1, the Polyvertex connectivity of the XDMF index.
pub const CONNECTIVITY: Dataset = ds("connectivity", false, Elem::U32);
pub const POSITION: Dataset = ds("position", true, Elem::F64);
/// q = m v as integrated (a restart reads it back; not an XDMF attribute).
pub const MOMENTUM: Dataset = ds("momentum", true, Elem::F64);
/// The node fields written as XDMF attributes (every per-row dataset but `position`,
/// `momentum` and `connectivity`).
pub const ATTRIBUTES: &[Dataset] = &[
    ds("velocity", true, Elem::F64),
    ds("density", false, Elem::F64),
    ds("pressure", false, Elem::F64),
    ds("volume", false, Elem::F64),
    ds("mass", false, Elem::F64),
    ds("grad_c", true, Elem::F64),
    ds("v_over_u", false, Elem::F64),
    ds("id", false, Elem::U64),
    ds(KIND_FIELD, false, Elem::U8),
    ds(SURFACE_FIELD, false, Elem::U8),
];

/// Bytes of one row of a snapshot: every per-row dataset.
pub fn bytes_per_row() -> usize {
    [CONNECTIVITY, POSITION, MOMENTUM]
        .iter()
        .chain(ATTRIBUTES)
        .map(|d| d.ty.bytes() * if d.vector { 2 } else { 1 })
        .sum()
}

/// Integer node fields (u8).
pub const KIND_FIELD: &str = "kind";
pub const SURFACE_FIELD: &str = "surface";
/// `kind` of an inlet-buffer row.
pub const KIND_INLET: u8 = 255;

pub struct SnapshotData<'a> {
    pub position: &'a [Vec2],
    pub velocity: &'a [Vec2],
    pub density: &'a [f64],
    pub pressure: &'a [f64],
    pub volume: &'a [f64],
    pub mass: &'a [f64],
    pub momentum: &'a [Vec2],
    pub grad_c: &'a [Vec2],
    pub id: &'a [u64],
    pub kind: &'a [u8],
    pub surface: &'a [u8],
    /// The open-boundary counters (see the module doc), for a case with inflow/outflow.
    pub open_flow: Option<[f64; 8]>,
    /// The run's totals so far (JSON, see the module doc).
    pub run_totals: Option<&'a str>,
    /// U of |v|/U.
    pub velocity_scale: f64,
    /// ρ0U², for p/(ρ0U²).
    pub pressure_scale: f64,
    pub time: f64,
    pub step: u64,
    /// Index NNNNNN of the file.
    pub output_index: u64,
    pub dx: f64,
    pub h: f64,
    pub case: &'a str,
}

fn flat(v: &[Vec2]) -> Vec<f64> {
    v.iter().flat_map(|p| [p[0], p[1]]).collect()
}

/// Writes the snapshot to `path` atomically.
pub fn write(path: &Path, d: &SnapshotData) -> Result<()> {
    let tmp = tmp_path(path);
    write_inner(&tmp, d).map_err(|source| Error::Hdf5 { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

fn write_inner(path: &Path, d: &SnapshotData) -> hdf5::Result<()> {
    let n = d.position.len();
    let f = hdf5::File::create(path)?;
    let vec2 = |name: &str, v: &[Vec2]| -> hdf5::Result<()> {
        f.new_dataset::<f64>().shape((n, 2)).create(name)?.write_raw(&flat(v)[..])
    };
    let scalar =
        |name: &str, v: &[f64]| -> hdf5::Result<()> { f.new_dataset::<f64>().shape(n).create(name)?.write_raw(v) };
    vec2("position", d.position)?;
    vec2("velocity", d.velocity)?;
    scalar("density", d.density)?;
    scalar("pressure", d.pressure)?;
    scalar("volume", d.volume)?;
    scalar("mass", d.mass)?;
    vec2("momentum", d.momentum)?;
    vec2("grad_c", d.grad_c)?;
    let ratio: Vec<f64> = d.velocity.iter().map(|v| v.norm() / d.velocity_scale).collect();
    scalar("v_over_u", &ratio)?;
    f.new_dataset::<u64>().shape(n).create("id")?.write_raw(d.id)?;
    let rows: Vec<u32> = (0..n as u32).collect();
    f.new_dataset::<u32>().shape(n).create(CONNECTIVITY.name)?.write_raw(&rows)?;
    f.new_dataset::<u8>().shape(n).create(KIND_FIELD)?.write_raw(d.kind)?;
    f.new_dataset::<u8>().shape(n).create(SURFACE_FIELD)?.write_raw(d.surface)?;
    if let Some(flow) = d.open_flow {
        f.new_attr::<f64>().shape(8).create("open_flow")?.write_raw(&flow)?;
    }
    let s = |v: &str| v.parse::<VarLenUnicode>().unwrap_or_default();
    if let Some(t) = d.run_totals {
        f.new_attr::<VarLenUnicode>().create("run_totals")?.write_scalar(&s(t))?;
    }
    f.new_attr::<f64>().create("velocity_scale")?.write_scalar(&d.velocity_scale)?;
    f.new_attr::<f64>().create("pressure_scale")?.write_scalar(&d.pressure_scale)?;
    f.new_attr::<f64>().create("time")?.write_scalar(&d.time)?;
    f.new_attr::<u64>().create("step")?.write_scalar(&d.step)?;
    f.new_attr::<u64>().create("output_index")?.write_scalar(&d.output_index)?;
    f.new_attr::<f64>().create("dx")?.write_scalar(&d.dx)?;
    f.new_attr::<f64>().create("h")?.write_scalar(&d.h)?;
    f.new_attr::<VarLenUnicode>().create("case")?.write_scalar(&s(d.case))?;
    f.new_attr::<VarLenUnicode>().create("version")?.write_scalar(&s(env!("CARGO_PKG_VERSION")))?;
    f.new_attr::<VarLenUnicode>().create("git_commit")?.write_scalar(&s(crate::GIT_COMMIT))?;
    f.close()?;
    Ok(())
}

/// The integrated state read back from a snapshot: (x, ω, m, q, id, time, step).
pub struct ReadBack {
    pub position: Vec<Vec2>,
    pub volume: Vec<f64>,
    pub mass: Vec<f64>,
    pub momentum: Vec<Vec2>,
    pub id: Vec<u64>,
    pub kind: Vec<u8>,
    pub open_flow: Option<Vec<f64>>,
    pub run_totals: Option<String>,
    pub time: f64,
    pub step: u64,
    pub output_index: u64,
    pub dx: f64,
    pub h: f64,
}

pub fn read(path: &Path) -> Result<ReadBack> {
    (|| -> hdf5::Result<ReadBack> {
        let f = hdf5::File::open(path)?;
        let v2 = |name: &str| -> hdf5::Result<Vec<Vec2>> {
            let raw: Vec<f64> = f.dataset(name)?.read_raw()?;
            Ok(raw.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect())
        };
        Ok(ReadBack {
            position: v2("position")?,
            volume: f.dataset("volume")?.read_raw()?,
            mass: f.dataset("mass")?.read_raw()?,
            momentum: v2("momentum")?,
            id: f.dataset("id")?.read_raw()?,
            kind: f.dataset(KIND_FIELD)?.read_raw()?,
            open_flow: f.attr("open_flow").ok().map(|a| a.read_raw()).transpose()?,
            run_totals: f
                .attr("run_totals")
                .ok()
                .map(|a| a.read_scalar::<VarLenUnicode>().map(|v| v.as_str().to_string()))
                .transpose()?,
            time: f.attr("time")?.read_scalar()?,
            step: f.attr("step")?.read_scalar()?,
            output_index: f.attr("output_index")?.read_scalar()?,
            dx: f.attr("dx")?.read_scalar()?,
            h: f.attr("h")?.read_scalar()?,
        })
    })()
    .map_err(|source| Error::Hdf5 { path: path.to_path_buf(), source })
}
