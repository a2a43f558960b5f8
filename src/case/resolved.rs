//! `case.resolved.toml`: the case file as a run used it — its `--set` overrides applied and every
//! default that validation chose written out — so that a run folder says exactly what made it
//! and `asphodel run case.resolved.toml` repeats it.

use super::schema::{CaseFile, MotionSection, SetupSection, ShiftingKind};
use super::{Case, Setup, DEFAULT_TRUST_REGION};
use crate::error::{Error, Result};
use crate::shifting::Transport;

/// The case file of `case` with every default filled in (see the module doc). Left out: the
/// keys whose default is decided during the run (`guard.min_dt`: 1e-3 × the initial step) and
/// the IIPS keys of a case that does not use IIPS.
pub fn resolved_file(case: &Case) -> CaseFile {
    let mut f = case.file.clone();
    f.name = Some(case.name.clone());
    f.time.cfl = Some(case.cfl);
    f.output.dt = Some(case.output_dt);
    f.output.dir = Some(case.output_dir.display().to_string());
    let sh = &mut f.shifting;
    if let Transport::Oger2016 { u_ref, .. } = case.scheme.transport {
        sh.u_ref = Some(u_ref);
    }
    if let Some((p, _)) = &case.iips {
        sh.threshold = Some(p.threshold);
        sh.stop = Some(p.stop);
        sh.max_outer = Some(p.max_outer as u64);
        sh.rtol = Some(p.rtol);
        sh.max_inner = Some(p.max_inner as u64);
        sh.trust_region = Some(sh.trust_region.unwrap_or(DEFAULT_TRUST_REGION));
        sh.polish = Some(p.polish);
        sh.solver = Some(sh.solver.unwrap_or_default());
        sh.max_rounds = Some(case.iips_rounds as u64);
        sh.damping = Some(p.damping);
        sh.mls_form = Some(sh.mls_form.unwrap_or_default());
        sh.mls_volume = Some(sh.mls_volume.unwrap_or_default());
        sh.stall = Some(p.stall);
        sh.inner_goal = Some(p.inner_goal);
        sh.localise = Some(case.localise.is_some());
        if let Some(l) = &case.localise {
            sh.localise_fraction = Some(l.fraction);
            sh.localise_rings = Some(l.rings as u64);
        }
    } else if !matches!(sh.kind, ShiftingKind::Explicit) {
        sh.u_ref = None;
    }
    match (&mut f.setup, &case.setup) {
        (SetupSection::Tank(ts), Setup::Tank(t)) => {
            ts.fill_height = Some(t.fill_height);
            ts.wall_layers = Some(t.layers as u64);
            for (b, spec) in ts.body.iter_mut().zip(&t.bodies) {
                b.reference_length = Some(spec.l_ref);
                if let MotionSection::Table { file } = &mut b.motion {
                    // relative to the case file's folder: made absolute, since this file lives
                    // in the run folder
                    let p = case.source.parent().unwrap_or(std::path::Path::new(".")).join(&*file);
                    *file = std::path::absolute(&p).unwrap_or(p).display().to_string();
                }
            }
        }
        (SetupSection::Jet(js), Setup::Jet(j)) => {
            js.inlet_height = Some(j.inlet_height);
            js.plate_half_length = Some(j.plate_half_length);
            js.outflow_x = Some(j.outflow_x);
            js.wall_layers = Some(j.wall_layers as u64);
            js.buffer_layers = Some(j.buffer_layers as u64);
            js.reference_length = Some(j.l_ref);
        }
        _ => {}
    }
    f
}

/// The text of `case.resolved.toml`: a comment saying where it came from, then the file.
pub fn resolved_toml(case: &Case) -> Result<String> {
    let body = toml::to_string(&resolved_file(case))
        .map_err(|e| Error::Input(format!("case {}: cannot write the resolved case: {e}", case.name)))?;
    let mut head = format!(
        "# The case as asphodel {} (commit {}) ran it: {}",
        env!("CARGO_PKG_VERSION"),
        crate::GIT_COMMIT,
        case.source.display()
    );
    for o in &case.overrides {
        head.push_str(&format!(" --set {o}"));
    }
    head.push_str(
        ", with every default filled in.\n# `asphodel run` of this file repeats the run into output.dir; give --out to write elsewhere.\n\n",
    );
    Ok(head + &body)
}
