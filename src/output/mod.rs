//! Output: HDF5 snapshots with an XDMF index, the diagnostics CSV and the run summary JSON.
//! Every file that a reader might open while the run goes on is written under a temporary name
//! and renamed into place, so an interrupted run never leaves a half-written file.

pub mod snapshot;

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

/// A CSV table written row by row (diagnostics.csv, iips.csv).
pub struct CsvLog {
    w: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
}

pub const DIAGNOSTICS_HEADER: &str =
    "t,dt,step,kinetic_energy,total_mass,momentum_x,momentum_y,h_linf_grad_c,max_density_deviation,l2_vx,l2_vx_rel,linf_vx";

impl CsvLog {
    /// Creates the table with `header`; when continuing a run, `kept` (its header included) is
    /// written instead.
    pub fn create(path: &Path, header: &str, kept: Option<&str>) -> Result<Self> {
        let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut d = Self { w: std::io::BufWriter::new(f), path: path.to_path_buf() };
        match kept {
            Some(k) => write!(d.w, "{k}"),
            None => writeln!(d.w, "{header}"),
        }
        .map_err(|e| Error::io(path, e))?;
        Ok(d)
    }
    /// Appends one row of numbers (in the header's order; NaN where a value does not apply).
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        let line: Vec<String> = values.iter().map(|v| format!("{v:.10e}")).collect();
        self.line(&line.join(","))
    }
    /// Appends one preformatted row.
    pub fn line(&mut self, line: &str) -> Result<()> {
        writeln!(self.w, "{line}").map_err(|e| Error::io(&self.path, e))
    }
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}
