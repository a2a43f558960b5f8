//! Output: HDF5 snapshots with an XDMF index, the diagnostics CSV and the run summary JSON.
//! Every file that a reader might open while the run goes on is written under a temporary name
//! and renamed into place, so an interrupted run never leaves a half-written file.

pub mod describe;
pub mod observers;
pub mod restart;
pub mod snapshot;
mod state;
pub mod summary;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = tmp_path(path);
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    f.sync_all().map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

pub fn tmp_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// One entry of the XDMF temporal collection.
#[derive(Clone, Debug)]
pub struct XdmfEntry {
    pub file: String,
    pub time: f64,
    pub n: usize,
}

/// The XDMF index `snapshots.xmf`: a temporal collection of Polyvertex grids. The connectivity
/// is each snapshot's `connectivity` dataset, the rows 0..N−1 (u32), so that it stays valid when
/// outflow removes particles and the ids run past the row count; `id` is a node attribute like
/// every other field. Each DataItem's NumberType and Precision are those of its HDF5 dataset
/// ([`snapshot::Dataset`]). ParaView's XDMF readers open it directly.
pub fn xdmf(entries: &[XdmfEntry]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n <Domain>\n  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
    );
    for e in entries {
        let (f, n) = (&e.file, e.n);
        let item = |d: &snapshot::Dataset| {
            let dims = if d.vector { format!("{n} 2") } else { format!("{n}") };
            let (ty, precision) = d.ty.xdmf();
            format!(
                "<DataItem Dimensions=\"{dims}\" NumberType=\"{ty}\" Precision=\"{precision}\" Format=\"HDF\">{f}:/{}</DataItem>",
                d.name
            )
        };
        s.push_str(&format!(
            "   <Grid Name=\"t{:.6e}\" GridType=\"Uniform\">\n    <Time Value=\"{:.17e}\"/>\n    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\">\n     {}\n    </Topology>\n    <Geometry GeometryType=\"XY\">\n     {}\n    </Geometry>\n",
            e.time,
            e.time,
            item(&snapshot::CONNECTIVITY),
            item(&snapshot::POSITION),
        ));
        for d in snapshot::ATTRIBUTES {
            let ty = if d.vector { "Vector" } else { "Scalar" };
            s.push_str(&format!(
                "    <Attribute Name=\"{}\" AttributeType=\"{ty}\" Center=\"Node\">\n     {}\n    </Attribute>\n",
                d.name,
                item(d)
            ));
        }
        s.push_str("   </Grid>\n");
    }
    s.push_str("  </Grid>\n </Domain>\n</Xdmf>\n");
    s
}

/// The last snapshot of a run folder.
pub fn last_snapshot(run: &Path) -> Option<PathBuf> {
    let mut snaps: Vec<PathBuf> = std::fs::read_dir(run.join("snapshots"))
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path())).filter(|f| f.extension().is_some_and(|x| x == "h5")).collect()
        })
        .unwrap_or_default();
    snaps.sort();
    snaps.pop()
}

/// A row of a CSV table asphodel writes: a serde struct whose fields, in order, are the columns
/// `HEADER` names (a unit test per row type holds the two together). Integers are written as
/// integers, floats in the shortest form that reads back to the same bits, text quoted where it
/// needs to be (a body name may hold any character).
pub trait CsvRow: serde::Serialize {
    const HEADER: &'static [&'static str];
}

/// A CSV table written row by row (diagnostics.csv, iips.csv, forces.csv, stagnation.csv).
pub struct CsvLog {
    w: csv::Writer<std::fs::File>,
    path: PathBuf,
}

fn csv_error(path: &Path, e: csv::Error) -> Error {
    match e.into_kind() {
        csv::ErrorKind::Io(io) => Error::io(path, io),
        other => Error::Input(format!("{}: {other:?}", path.display())),
    }
}

impl CsvLog {
    /// Creates the table with the header of `R`; when continuing a run, the `kept` records (the
    /// earlier rows, see [`read_records`]) are written after it.
    pub fn create<R: CsvRow>(path: &Path, kept: Option<&[csv::StringRecord]>) -> Result<Self> {
        let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let w = csv::WriterBuilder::new().has_headers(false).from_writer(f);
        let mut d = Self { w, path: path.to_path_buf() };
        d.w.write_record(R::HEADER).map_err(|e| csv_error(path, e))?;
        for r in kept.unwrap_or_default() {
            d.w.write_record(r).map_err(|e| csv_error(path, e))?;
        }
        Ok(d)
    }
    /// Appends one row.
    pub fn row<R: CsvRow>(&mut self, row: &R) -> Result<()> {
        self.w.serialize(row).map_err(|e| csv_error(&self.path, e))
    }
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// A whole table as text, header first (for files written at once, such as plate_pressure.csv).
pub fn csv_text<R: CsvRow>(rows: &[R]) -> Result<String> {
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    let err = |e: csv::Error| Error::Input(format!("CSV: {e}"));
    w.write_record(R::HEADER).map_err(err)?;
    for r in rows {
        w.serialize(r).map_err(err)?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Input(format!("CSV: {e}")))?;
    Ok(String::from_utf8(bytes).expect("CSV of UTF-8 fields"))
}

/// The header and records of a CSV file with a header row.
pub fn read_records(path: &Path) -> Result<(csv::StringRecord, Vec<csv::StringRecord>)> {
    let r = csv::ReaderBuilder::new().from_path(path).map_err(|e| csv_error(path, e))?;
    records_of(path, r)
}

/// The header and the whole rows of a log that a run is writing or a killed run left, and the
/// bytes of a last line without its line end (the middle of a buffered write), which is left
/// out.
pub fn read_whole_records(path: &Path) -> Result<(csv::StringRecord, Vec<csv::StringRecord>, usize)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let (header, rows) = records_of(path, csv::ReaderBuilder::new().from_reader(&bytes[..whole]))?;
    Ok((header, rows, bytes.len() - whole))
}

fn records_of<R: std::io::Read>(
    path: &Path,
    mut r: csv::Reader<R>,
) -> Result<(csv::StringRecord, Vec<csv::StringRecord>)> {
    let header = r.headers().map_err(|e| csv_error(path, e))?.clone();
    let rows = r.records().collect::<std::result::Result<Vec<_>, _>>().map_err(|e| csv_error(path, e))?;
    Ok((header, rows))
}

/// The position of column `name` in `header`, or an error naming the file.
pub fn column_of(path: &Path, header: &csv::StringRecord, name: &str) -> Result<usize> {
    header.iter().position(|h| h == name).ok_or_else(|| Error::Input(format!("{}: no column `{name}`", path.display())))
}

/// One diagnostics.csv row (NaN where a value does not apply: the error norms of a case without
/// an exact solution, dt of step 0).
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct DiagnosticsRow {
    pub t: f64,
    pub dt: f64,
    pub step: u64,
    pub kinetic_energy: f64,
    pub total_mass: f64,
    pub momentum_x: f64,
    pub momentum_y: f64,
    pub h_linf_grad_c: f64,
    pub max_density_deviation: f64,
    pub l2_vx: f64,
    pub l2_vx_rel: f64,
    pub linf_vx: f64,
}

impl CsvRow for DiagnosticsRow {
    const HEADER: &'static [&'static str] = &[
        "t",
        "dt",
        "step",
        "kinetic_energy",
        "total_mass",
        "momentum_x",
        "momentum_y",
        "h_linf_grad_c",
        "max_density_deviation",
        "l2_vx",
        "l2_vx_rel",
        "linf_vx",
    ];
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The header a serde row writes is `R::HEADER`: the two cannot drift apart.
    pub fn header_matches<R: CsvRow + Default>() {
        let mut w = csv::WriterBuilder::new().has_headers(true).from_writer(Vec::new());
        w.serialize(R::default()).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), R::HEADER.join(","));
    }

    #[test]
    fn diagnostics_header() {
        header_matches::<DiagnosticsRow>();
    }

    /// A row reads back bitwise (shortest round-trip floats), the step as an integer, NaN as NaN.
    #[test]
    fn rows_round_trip() {
        let row = DiagnosticsRow { t: 0.1 + 0.2, step: 12, l2_vx: f64::NAN, ..Default::default() };
        let text = csv_text(&[row]).unwrap();
        assert!(text.lines().nth(1).unwrap().contains(",12,"), "{text}");
        let back: DiagnosticsRow = csv::Reader::from_reader(text.as_bytes()).deserialize().next().unwrap().unwrap();
        assert_eq!(back.t.to_bits(), row.t.to_bits());
        assert_eq!(back.step, 12);
        assert!(back.l2_vx.is_nan());
    }
}
