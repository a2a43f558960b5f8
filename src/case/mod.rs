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
mod validate;
mod validate_setup;

use crate::error::{Error, Result};
use crate::free_surface::FreeSurface;
use crate::geometry::Domain;
use crate::open_boundary::OpenBoundaries;
use crate::particles::{Fluid, RowLayout};
use crate::semidiscretization::Scheme;
use crate::shifting::iips::IipsParams;
use crate::shifting::mls::MlsForm;
use crate::shifting::Correction;
use crate::time::Integrator;
use crate::walls::Walls;
use crate::Vec2;
use jet::Jet;
use overrides::{apply_override, parse_error};
use schema::*;
use std::path::{Path, PathBuf};
use tank::Tank;
use taylor_green::TaylorGreen;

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
    /// The file as parsed, with the overrides applied (for `case.resolved.toml`; the stages
    /// read the typed values below).
    pub file: CaseFile,
    pub dx: f64,
    pub h: f64,
    pub material: Material,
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
    pub mls_volume: crate::shifting::mls::MlsVolume,
    /// IIPS + field-update rounds per activation.
    pub iips_rounds: usize,
    /// Localised IIPS (`shifting.localise`).
    pub localise: Option<crate::shifting::pass::Localise>,
    /// Free-surface detection, when `free_surface.enabled`.
    pub free_surface: Option<FreeSurface>,
}

/// The fluid's properties (`[fluid]`).
#[derive(Clone, Copy, Debug)]
pub struct Material {
    pub rho0: f64,
    pub c0: f64,
    pub gamma: f64,
    pub p0: f64,
    /// Kinematic viscosity ν [m²/s].
    pub nu: f64,
}

/// The initial particles of a case: every row's state, which rows are what, the wall sets and
/// the open boundaries.
pub struct Particles {
    pub fluid: Fluid,
    pub layout: RowLayout,
    pub walls: Option<Walls>,
    pub open: Option<OpenBoundaries>,
}

/// The particle setup and, where one exists, the exact solution.
#[derive(Clone, Debug)]
pub enum Setup {
    TaylorGreen { field: TaylorGreen, perturbation: f64, seed: u64 },
    Tank(Box<Tank>),
    Jet(Box<Jet>),
}

impl Setup {
    /// The case's velocity scale U (Taylor–Green's amplitude, the tank's reference speed, the
    /// jet's inflow speed).
    pub fn velocity_scale(&self) -> f64 {
        match self {
            Setup::TaylorGreen { field, .. } => field.velocity,
            Setup::Tank(t) => t.velocity,
            Setup::Jet(j) => j.velocity,
        }
    }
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
        validate::validate(
            file,
            name,
            path,
            overrides,
            &validate::Checker { overridden: &overridden, file_origin: &origin },
        )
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
        self.setup.velocity_scale()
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
        let m = &self.material;
        crate::eos::Tait::new(m.rho0, m.c0, m.gamma, m.p0)
    }
}
