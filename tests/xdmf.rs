//! The XDMF index that ParaView opens: `snapshots.xmf` parsed with a real XML parser and checked
//! against the HDF5 files it points at, for the three kinds of case (periodic Taylor–Green, the
//! tank with a moving body, the jet with inflow and outflow, whose row count and ids change).
mod common;
use asphodel::case::Case;
use asphodel::driver::{self, RunOptions};
use std::path::Path;

/// (NumberType, Precision) of an HDF5 dataset's element type, as XDMF spells it.
fn xdmf_type(ds: &hdf5::Dataset) -> (String, String) {
    use hdf5::types::{FloatSize, IntSize, TypeDescriptor as T};
    let (ty, p) = match ds.dtype().unwrap().to_descriptor().unwrap() {
        T::Float(FloatSize::U8) => ("Float", 8),
        T::Float(FloatSize::U4) => ("Float", 4),
        T::Unsigned(IntSize::U1) => ("UChar", 1),
        T::Unsigned(IntSize::U4) => ("UInt", 4),
        T::Unsigned(IntSize::U8) => ("UInt", 8),
        T::Integer(IntSize::U1) => ("Char", 1),
        T::Integer(IntSize::U4) => ("Int", 4),
        T::Integer(IntSize::U8) => ("Int", 8),
        other => panic!("{}: unexpected element type {other:?}", ds.name()),
    };
    (ty.to_string(), p.to_string())
}

/// Checks every grid of `dir/snapshots.xmf`: each DataItem names an existing dataset whose shape
/// equals its Dimensions and whose type equals its NumberType/Precision; the topology has N
/// elements and every connectivity entry is a row < N; each row is in exactly one cell; the
/// grid's time is the file's. Returns the number of grids and their row counts.
fn check_index(dir: &Path) -> Vec<usize> {
    let text = std::fs::read_to_string(dir.join("snapshots.xmf")).unwrap();
    let opts = roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() };
    let doc = roxmltree::Document::parse_with_options(&text, opts).expect("snapshots.xmf is well-formed XML");
    let collection = doc
        .descendants()
        .find(|n| n.has_tag_name("Grid") && n.attribute("GridType") == Some("Collection"))
        .expect("a temporal collection");
    assert_eq!(collection.attribute("CollectionType"), Some("Temporal"));
    let mut counts = Vec::new();
    for grid in collection.children().filter(|n| n.has_tag_name("Grid")) {
        let topo = grid.children().find(|n| n.has_tag_name("Topology")).expect("a topology");
        assert_eq!(topo.attribute("TopologyType"), Some("Polyvertex"));
        let n: usize = topo.attribute("NumberOfElements").unwrap().parse().unwrap();
        let time: f64 =
            grid.children().find(|c| c.has_tag_name("Time")).unwrap().attribute("Value").unwrap().parse().unwrap();
        let items: Vec<_> = grid.descendants().filter(|d| d.has_tag_name("DataItem")).collect();
        assert!(items.len() >= 12, "a grid with {} data items", items.len());
        let (file, _) = items[0].text().unwrap().split_once(':').unwrap();
        let h5 = hdf5::File::open(dir.join(file)).unwrap();
        assert_eq!(h5.attr("time").unwrap().read_scalar::<f64>().unwrap(), time, "{file}: time");
        for item in &items {
            let (f, name) = item.text().unwrap().trim().split_once(":/").unwrap();
            assert_eq!(f, file, "one file per grid");
            assert_eq!(item.attribute("Format"), Some("HDF"));
            let ds = h5.dataset(name).unwrap_or_else(|_| panic!("{file}: no dataset {name}"));
            let dims: Vec<usize> =
                item.attribute("Dimensions").unwrap().split_whitespace().map(|d| d.parse().unwrap()).collect();
            assert_eq!(dims, ds.shape(), "{file}:/{name} Dimensions");
            assert_eq!(dims[0], n, "{file}:/{name}: rows of a grid of {n}");
            let (ty, p) = xdmf_type(&ds);
            assert_eq!(item.attribute("NumberType"), Some(ty.as_str()), "{file}:/{name} NumberType");
            assert_eq!(item.attribute("Precision"), Some(p.as_str()), "{file}:/{name} Precision");
        }
        let conn_item = topo.children().find(|c| c.has_tag_name("DataItem")).unwrap();
        let conn_name = conn_item.text().unwrap().trim().split_once(":/").unwrap().1;
        let conn: Vec<u64> = match xdmf_type(&h5.dataset(conn_name).unwrap()).1.as_str() {
            "4" => h5.dataset(conn_name).unwrap().read_raw::<u32>().unwrap().into_iter().map(u64::from).collect(),
            _ => h5.dataset(conn_name).unwrap().read_raw::<u64>().unwrap(),
        };
        let mut seen = vec![false; n];
        for &c in &conn {
            assert!((c as usize) < n, "{file}: connectivity entry {c} ≥ N = {n}");
            assert!(!seen[c as usize], "{file}: row {c} in two cells");
            seen[c as usize] = true;
        }
        assert!(seen.iter().all(|&s| s), "{file}: a row in no cell");
        counts.push(n);
    }
    counts
}

fn run(case: &str, overrides: &[&str], dir: &Path) -> serde_json::Value {
    let mut o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    o.push(format!("output.dir=\"{}\"", dir.display()));
    let case = Case::load(&common::case_path(case), &o).expect("shipped case loads");
    driver::run(case, &RunOptions { quiet: true, ..Default::default() }).expect("run completes").summary
}

/// The jet at H/Δ = 5 to tU/L = 2.5: particles leave through the outflow, so the ids run past
/// the row count (the case that made ParaView abort); the index must still be exact.
#[test]
fn jet_index_is_valid_at_every_snapshot() {
    let tmp = tempfile::tempdir().unwrap();
    let s = run("impinging_jet.toml", &["resolution.dx=0.2", "shifting.kind=\"none\"", "time.t_end=0.125"], tmp.path());
    let removed = s["open_boundaries"]["removed"].as_u64().unwrap();
    assert!(removed > 0, "the outflow removed nothing: the test would not test the id gap");
    let counts = check_index(tmp.path());
    assert_eq!(counts.len(), s["snapshots"].as_u64().unwrap() as usize);
    // the last snapshot's ids run past its row count: `id` is an attribute, not the topology
    let last = tmp.path().join(format!("snapshots/snap_{:06}.h5", counts.len() - 1));
    let ids: Vec<u64> = hdf5::File::open(&last).unwrap().dataset("id").unwrap().read_raw().unwrap();
    assert!(*ids.iter().max().unwrap() as usize >= ids.len(), "ids stayed below N: no gap to test");
}

/// The moving square at Δ = 0.1 m for 0.2 s (walls and one body: kinds 0, 1, 2).
#[test]
fn tank_index_is_valid_at_every_snapshot() {
    let tmp = tempfile::tempdir().unwrap();
    let s = run("moving_box.toml", &["resolution.dx=0.1", "time.t_end=0.2", "output.dt=0.1"], tmp.path());
    let counts = check_index(tmp.path());
    assert_eq!(counts.len(), 3);
    assert!(counts.iter().all(|&n| n == s["particles"].as_u64().unwrap() as usize));
}

#[test]
fn taylor_green_index_is_valid_at_every_snapshot() {
    let tmp = tempfile::tempdir().unwrap();
    run("taylor_green.toml", &["time.t_end=0.1", "output.dt=0.05"], tmp.path());
    assert_eq!(check_index(tmp.path()), vec![400; 3]);
}
