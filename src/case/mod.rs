//! Case files: the TOML schema, `--set` overrides, validation into a [`Case`], and the particle
//! setups. Everything is checked here, before any output is created, so that the solver proper
//! cannot fail on its input.

pub mod estimate;
pub mod jet;
mod overrides;
pub mod resolved;
pub mod schema;
pub mod tank;
pub mod taylor_green;
pub mod taylor_jet;
mod validate_setup;

use crate::error::{Error, Result};
use crate::free_surface::FreeSurface;
use crate::geometry::Domain;
use crate::open_boundary::OpenBoundaries;
use crate::particles::{Fluid, RowLayout};
use crate::physics::Morris1997;
use crate::semidiscretization::{LimiterKind, RiemannKind, Scheme};
use crate::shifting::iips::IipsParams;
use crate::shifting::krylov::KrylovSolver;
use crate::shifting::mls::MlsForm;
use crate::shifting::{Correction, Transport};
use crate::time::Integrator;
use crate::walls::Walls;
use crate::Vec2;
use jet::Jet;
use overrides::{apply_override, parse_error};
use schema::*;
use std::path::{Path, PathBuf};
use tank::Tank;
use taylor_green::TaylorGreen;
use validate_setup::{particle_cap, validate_jet, validate_tank};

/// The largest particle count a case may ask for (about 10 GB of state and neighbour lists).
pub const MAX_PARTICLES: f64 = 5e7;

/// Default of `shifting.trust_region` [Δ].
pub const DEFAULT_TRUST_REGION: f64 = 0.25;

/// A validated case: every value concrete and in range.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    pub source: PathBuf,
    /// The raw `--set` overrides, as given.
    pub overrides: Vec<String>,
    pub file: CaseFile,
    pub dx: f64,
    pub h: f64,
    pub t_end: f64,
    pub cfl: f64,
    pub integrator: Integrator,
    pub scheme: Scheme,
    pub setup: Setup,
    pub output_dir: PathBuf,
    pub output_dt: f64,
    pub diagnostics_every: u64,
    pub density_band: f64,
    /// Smallest admissible stable time step [s]; `None`: 1e-3 × the initial one.
    pub min_dt: Option<f64>,
    /// IIPS and its field update, for the IIPS kinds.
    pub iips: Option<(IipsParams, Correction)>,
    pub mls_form: MlsForm,
    /// IIPS + field-update rounds per activation.
    pub iips_rounds: usize,
    /// Free-surface detection, when `free_surface.enabled`.
    pub free_surface: Option<FreeSurface>,
}

/// The particle setup and, where one exists, the exact solution.
/// The initial particles of a case: every row's state, which rows are what, the wall sets and
/// the open boundaries.
pub struct Particles {
    pub fluid: Fluid,
    pub layout: RowLayout,
    pub walls: Option<Walls>,
    pub open: Option<OpenBoundaries>,
}

#[derive(Clone, Debug)]
pub enum Setup {
    TaylorGreen { field: TaylorGreen, perturbation: f64, seed: u64 },
    Tank(Box<Tank>),
    Jet(Box<Jet>),
}

impl Case {
    /// Reads `path`, applies `overrides` (`key.path=value`, the value in TOML syntax, a bare word
    /// taken as a string) and validates the result.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Case> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::Input(format!("{}: cannot read case file: {e}", path.display())))?;
        Self::from_str(&text, path, overrides)
    }

    pub fn from_str(text: &str, path: &Path, overrides: &[String]) -> Result<Case> {
        let origin = path.display().to_string();
        // Parse the file alone first, so that its errors carry its own line numbers.
        let file: CaseFile = toml::from_str(text).map_err(|e| parse_error(&origin, &e.to_string()))?;
        let mut overridden = Vec::new();
        let file = if overrides.is_empty() {
            file
        } else {
            let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_error(&origin, &e.to_string()))?;
            for o in overrides {
                let key = apply_override(&mut table, o)?;
                overridden.push(key);
            }
            CaseFile::deserialize_table(table)
                .map_err(|e| parse_error(&format!("--set {}", overrides.join(" --set ")), &e))?
        };
        let name = file.name.clone().unwrap_or_else(|| {
            path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "case".into())
        });
        validate(file, name, path, overrides, &overridden, &origin)
    }

    /// The computational box.
    pub fn domain(&self) -> Domain {
        match &self.setup {
            Setup::TaylorGreen { field, .. } => {
                Domain { lo: Vec2::zeros(), hi: Vec2::new(field.length, field.length), periodic: [true, true] }
            }
            Setup::Tank(t) => Domain { lo: Vec2::zeros(), hi: t.size, periodic: [false, false] },
            Setup::Jet(j) => {
                let (lo, hi) = j.bounds(self.dx);
                Domain { lo, hi, periodic: [false, false] }
            }
        }
    }

    /// The exact solution, for analytic cases.
    pub fn exact(&self) -> Option<TaylorGreen> {
        match &self.setup {
            Setup::TaylorGreen { field, .. } => Some(*field),
            Setup::Tank(_) | Setup::Jet(_) => None,
        }
    }

    /// The velocity scale U of the setup (|v|/U in snapshots).
    pub fn velocity_scale(&self) -> f64 {
        match &self.setup {
            Setup::TaylorGreen { field, .. } => field.velocity,
            Setup::Tank(t) => t.velocity,
            Setup::Jet(j) => j.velocity,
        }
    }

    /// The jet setup, for the jet's outputs (plate pressure, stagnation history).
    pub fn jet(&self) -> Option<&Jet> {
        match &self.setup {
            Setup::Jet(j) => Some(j),
            _ => None,
        }
    }

    /// Builds the initial particles (method.md §2.2): lattice of spacing Δ, ω = Δ², ρ from the
    /// initial pressure through the EOS, m = ρω, q = m v; inlet-buffer rows, then wall rows, after
    /// the fluid rows.
    pub fn particles(&self, eos: &crate::eos::Tait) -> Particles {
        match &self.setup {
            Setup::Tank(t) => {
                let (fluid, layout, w) = t.particles(self.dx, eos, self.scheme.gravity);
                Particles { fluid, layout, walls: Some(w), open: None }
            }
            Setup::Jet(j) => {
                let (fluid, layout, w, ob) = j.particles(self.dx, eos);
                Particles { fluid, layout, walls: Some(w), open: Some(ob) }
            }
            &Setup::TaylorGreen { field, perturbation, seed } => {
                let fluid = field.particles(self.dx, perturbation, seed, eos, &self.domain());
                Particles { layout: RowLayout::fluid(fluid.state.len()), fluid, walls: None, open: None }
            }
        }
    }

    pub fn eos(&self) -> crate::eos::Tait {
        let f = &self.file.fluid;
        crate::eos::Tait::new(f.rho0, f.c0, f.gamma, f.p0)
    }
}

fn validate(
    file: CaseFile,
    name: String,
    path: &Path,
    overrides: &[String],
    overridden: &[String],
    file_origin: &str,
) -> Result<Case> {
    let origin = |key: &str| -> String {
        if overridden.iter().any(|k| k == key || key.starts_with(&format!("{k}."))) {
            format!("--set {key}")
        } else {
            file_origin.to_string()
        }
    };
    let bad = |key: &str, value: String, allowed: &str| Error::InvalidValue {
        origin: origin(key),
        key: key.to_string(),
        value,
        allowed: allowed.to_string(),
    };
    let pos = |key: &str, v: f64| -> Result<f64> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(key, v.to_string(), "must be a finite number > 0"))
        }
    };
    let nonneg = |key: &str, v: f64| -> Result<f64> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(bad(key, v.to_string(), "must be a finite number ≥ 0"))
        }
    };

    let dx = pos("resolution.dx", file.resolution.dx)?;
    let hdx = file.resolution.h_over_dx;
    if !(1.0..=3.0).contains(&hdx) {
        return Err(bad("resolution.h_over_dx", hdx.to_string(), "must lie in [1, 3]"));
    }
    let h = hdx * dx;
    let f = &file.fluid;
    pos("fluid.rho0", f.rho0)?;
    pos("fluid.c0", f.c0)?;
    nonneg("fluid.nu", f.nu)?;
    if !(f.gamma.is_finite() && f.gamma >= 1.0 && f.gamma <= 10.0) {
        return Err(bad("fluid.gamma", f.gamma.to_string(), "must lie in [1, 10]"));
    }
    if !f.p0.is_finite() {
        return Err(bad("fluid.p0", f.p0.to_string(), "must be finite"));
    }
    let t_end = pos("time.t_end", file.time.t_end)?;
    let integrator = match file.time.integrator {
        IntegratorKey::SspRk3 => Integrator::SspRk3,
        IntegratorKey::Rk2 => Integrator::Rk2,
        IntegratorKey::Rk4 => Integrator::Rk4,
    };
    let cfl = match file.time.cfl {
        Some(c) if c.is_finite() && c > 0.0 && c <= 1.0 => c,
        Some(c) => return Err(bad("time.cfl", c.to_string(), "must lie in (0, 1]")),
        None => integrator.default_cfl(),
    };

    let setup = match &file.setup {
        SetupSection::TaylorGreen(tg) => {
            let length = pos("setup.length", tg.length)?;
            let velocity = pos("setup.velocity", tg.velocity)?;
            let cells = length / dx;
            if (cells - cells.round()).abs() > 1e-9 * cells || cells.round() < 1.0 {
                return Err(bad(
                    "resolution.dx",
                    dx.to_string(),
                    &format!("the periodic length setup.length = {length} must be a whole multiple of dx (length/dx = {cells})"),
                ));
            }
            particle_cap(cells.round() * cells.round(), dx, &bad)?;
            if length < 3.0 * 2.0 * h {
                return Err(bad(
                    "resolution.dx",
                    dx.to_string(),
                    &format!(
                        "the periodic box (setup.length = {length}) must be at least 3 kernel supports (3·2h = {}) wide",
                        6.0 * h
                    ),
                ));
            }
            if !(0.0..0.5).contains(&tg.perturbation) {
                return Err(bad(
                    "setup.perturbation",
                    tg.perturbation.to_string(),
                    "must lie in [0, 0.5) (fraction of dx)",
                ));
            }
            Setup::TaylorGreen {
                field: TaylorGreen { length, velocity, nu: f.nu, rho0: f.rho0 },
                perturbation: tg.perturbation,
                seed: tg.seed,
            }
        }
        SetupSection::Tank(tk) => Setup::Tank(Box::new(validate_tank(tk, dx, h, path, &bad)?)),
        SetupSection::Jet(js) => Setup::Jet(Box::new(validate_jet(js, dx, h, &bad)?)),
    };
    let u_scale = match &setup {
        Setup::TaylorGreen { field, .. } => field.velocity,
        Setup::Tank(t) => t.velocity,
        Setup::Jet(j) => j.velocity,
    };
    let fs = &file.free_surface;
    if !(fs.c_threshold > 0.0 && fs.c_threshold < 1.0) {
        return Err(bad("free_surface.c_threshold", fs.c_threshold.to_string(), "must lie in (0, 1)"));
    }
    if !(fs.grad_c_threshold.is_finite() && fs.grad_c_threshold > 0.0) {
        return Err(bad(
            "free_surface.grad_c_threshold",
            fs.grad_c_threshold.to_string(),
            "must be a finite number > 0 (on h·|∇C|)",
        ));
    }
    let free_surface = fs.enabled.then(|| FreeSurface::new(fs.c_threshold, fs.grad_c_threshold, h, dx));

    let riemann = match (file.riemann.solver, file.riemann.dissipation) {
        (RiemannSolverKey::Acoustic, Dissipation::Limited) => RiemannKind::AcousticLimited,
        (RiemannSolverKey::Acoustic, Dissipation::Full) => RiemannKind::AcousticFull,
        (RiemannSolverKey::Exact, _) => RiemannKind::Exact,
    };
    let limiter = match (file.reconstruction.scheme, file.reconstruction.limiter) {
        (ReconstructionKey::FirstOrder, _) => LimiterKind::FirstOrder,
        (ReconstructionKey::Muscl, LimiterKey::VanLeer) => LimiterKind::VanLeer,
        (ReconstructionKey::Muscl, LimiterKey::Minmod) => LimiterKind::Minmod,
        (ReconstructionKey::Muscl, LimiterKey::None) => LimiterKind::Unlimited,
    };
    let eta2 = nonneg("viscosity.eta2_over_h2", file.viscosity.eta2_over_h2)?;
    let viscosity = (f.nu > 0.0).then_some(Morris1997 {
        nu: f.nu,
        eta2: eta2 * h * h,
        second_moment_correction: file.viscosity.second_moment_correction,
    });
    let sh = &file.shifting;
    let transport = match sh.kind {
        ShiftingKind::Explicit => {
            let u_ref = match sh.u_ref {
                Some(u) => pos("shifting.u_ref", u)?,
                None => u_scale,
            };
            Transport::Oger2016 { u_ref, h }
        }
        // Between IIPS activations v0 = v (method.md §2.5, ambiguity A9).
        _ => Transport::Lagrangian,
    };
    let iips = match sh.kind {
        ShiftingKind::None | ShiftingKind::Explicit => None,
        kind => {
            let threshold = pos("shifting.threshold", sh.threshold.unwrap_or(1e-3))?;
            let stop = pos("shifting.stop", sh.stop.unwrap_or(0.5 * threshold))?;
            if stop >= threshold {
                return Err(bad(
                    "shifting.stop",
                    stop.to_string(),
                    &format!("must be below shifting.threshold = {threshold}"),
                ));
            }
            let max_outer = sh.max_outer.unwrap_or(20);
            if !(1..=1000).contains(&max_outer) {
                return Err(bad("shifting.max_outer", max_outer.to_string(), "must lie in [1, 1000]"));
            }
            let rtol = sh.rtol.unwrap_or(0.3);
            if !(rtol > 0.0 && rtol < 1.0) {
                return Err(bad("shifting.rtol", rtol.to_string(), "must lie in (0, 1)"));
            }
            let max_inner = sh.max_inner.unwrap_or(100);
            if !(1..=100_000).contains(&max_inner) {
                return Err(bad("shifting.max_inner", max_inner.to_string(), "must lie in [1, 100000]"));
            }
            let trust = sh.trust_region.unwrap_or(DEFAULT_TRUST_REGION);
            if !(trust > 0.0 && trust <= 1.0) {
                return Err(bad("shifting.trust_region", trust.to_string(), "must lie in (0, 1] (fraction of dx)"));
            }
            let solver = match sh.solver.unwrap_or_default() {
                SolverKey::Minres => KrylovSolver::Minres,
                SolverKey::Cg => KrylovSolver::Cg,
                SolverKey::Bicgstab => KrylovSolver::Bicgstab,
                SolverKey::Lsmr => KrylovSolver::Lsmr,
                SolverKey::TikhonovCg => KrylovSolver::TikhonovCg,
            };
            let damping = sh.damping.unwrap_or(0.1);
            if !(damping > 0.0 && damping.is_finite()) {
                return Err(bad("shifting.damping", damping.to_string(), "must be a finite number > 0"));
            }
            let correction = match kind {
                ShiftingKind::IipsAcs => Correction::Acs,
                ShiftingKind::IipsMls => Correction::Mls,
                _ => Correction::None,
            };
            let params = IipsParams {
                threshold,
                stop,
                max_outer: max_outer as usize,
                rtol,
                max_inner: max_inner as usize,
                trust_region: trust * dx,
                polish: sh.polish.unwrap_or(false),
                solver,
                dx,
                damping,
            };
            Some((params, correction))
        }
    };
    // The IIPS keys of a file are left without effect (not refused) when `--set shifting.kind`
    // selects "none" or "explicit": one case file then serves every scheme of a sweep.
    let g = file.body_force.gravity;
    if !(g[0].is_finite() && g[1].is_finite()) {
        return Err(bad("body_force.gravity", format!("{g:?}"), "must be two finite numbers [m/s²]"));
    }
    let gravity = (g != [0.0, 0.0]).then_some(Vec2::new(g[0], g[1]));

    let o = &file.output;
    let output_dt = match o.dt {
        Some(d) => pos("output.dt", d)?,
        None => t_end / 10.0,
    };
    // An interval beyond t_end (a file's output.dt with a shorter `--set time.t_end`) means
    // snapshots at t = 0 and t_end only.
    let output_dt = output_dt.min(t_end);
    if o.diagnostics_every == 0 {
        return Err(bad("output.diagnostics_every", "0".into(), "must be an integer ≥ 1 (steps)"));
    }
    let output_dir = o.dir.clone().map(PathBuf::from).unwrap_or_else(|| PathBuf::from("out").join(&name));
    let band = file.guard.density_band;
    if !(band.is_finite() && band > 0.0 && band < 1.0) {
        return Err(bad("guard.density_band", band.to_string(), "must lie in (0, 1) (fraction of rho0)"));
    }

    let case = Case {
        name,
        source: path.to_path_buf(),
        overrides: overrides.to_vec(),
        dx,
        h,
        t_end,
        cfl,
        integrator,
        scheme: Scheme { riemann, limiter, viscosity, transport, gravity },
        setup,
        output_dir,
        output_dt,
        diagnostics_every: o.diagnostics_every,
        density_band: band,
        min_dt: match file.guard.min_dt {
            Some(m) => Some(pos("guard.min_dt", m)?),
            None => None,
        },
        iips,
        iips_rounds: match sh.max_rounds.unwrap_or(10) {
            r @ 1..=20 => r as usize,
            r => return Err(bad("shifting.max_rounds", r.to_string(), "must lie in [1, 20]")),
        },
        mls_form: match sh.mls_form.unwrap_or_default() {
            MlsFormKey::Value => MlsForm::Value,
            MlsFormKey::Increment => MlsForm::Increment,
        },
        free_surface,
        file,
    };
    // Bounded work: a case whose estimate passes a limit is refused before anything is built.
    if let Some((key, value, why)) = estimate::refusal(&case, &estimate::estimate(&case)) {
        return Err(bad(key, value, &why));
    }
    Ok(case)
}
