//! Shared set-up of the benches: the Taylor–Green layout with a 20 % perturbed lattice.
use asphodel::case::Case;
use asphodel::simulation::Simulation;
use std::path::PathBuf;

pub const RESOLUTIONS: [f64; 2] = [0.0125, 0.00625];

pub fn sim(dx: f64, extra: &[&str]) -> Simulation {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green.toml");
    let mut o = vec![format!("resolution.dx={dx}"), "setup.perturbation=0.2".to_string()];
    o.extend(extra.iter().map(|s| s.to_string()));
    let mut s = Simulation::new(Case::load(&path, &o).unwrap());
    s.evaluate();
    s
}

/// The IIPS displacement of the 20 % perturbed layout (the field ACS and MLS are benched on),
/// with the IIPS report.
#[allow(dead_code)]
pub fn iips_shift(s: &Simulation) -> (Vec<asphodel::Vec2>, asphodel::shifting::iips::IipsReport) {
    let (params, _) = s.case.iips.expect("an IIPS kind");
    let st = &s.fluid.state;
    asphodel::shifting::iips::Iips::new(params, s.rhs.kernel).solve(
        &mut asphodel::neighbors::NeighborSearch::default(),
        &st.x,
        &st.vol,
        &vec![true; st.len()],
        &s.rhs.domain,
        true,
        None,
        &asphodel::shifting::across::OneProcess,
    )
}
