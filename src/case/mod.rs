//! Case files: the TOML schema, `--set` overrides, validation into a [`Case`], and the particle
//! setups. Everything is checked here, before any output is created, so that the solver proper
//! cannot fail on its input.

pub mod estimate;
pub mod jet;
pub mod resolved;
pub mod schema;
pub mod tank;
pub mod taylor_green;
pub mod taylor_jet;

use crate::error::{Error, Result};
use crate::free_surface::FreeSurface;
use crate::geometry::Domain;
use crate::motion::{Motion, VelocityTable};
use crate::open_boundary::OpenBoundaries;
use crate::particles::{Fluid, State};
use crate::physics::Morris1997;
use crate::semidiscretization::{LimiterKind, RiemannKind, Scheme};
use crate::shifting::iips::{IipsParams, KrylovSolver};
use crate::shifting::mls::MlsForm;
use crate::shifting::{Correction, Transport};
use crate::time::Integrator;
use crate::walls::Walls;
use crate::Vec2;
use jet::Jet;
use schema::*;
use std::path::{Path, PathBuf};
use tank::{BodySpec, Tank};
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
    pub fn particles(&self, eos: &crate::eos::Tait) -> (Fluid, Option<Walls>, Option<OpenBoundaries>) {
        match &self.setup {
            Setup::Tank(t) => {
                let (f, w) = t.particles(self.dx, eos, self.scheme.gravity);
                (f, Some(w), None)
            }
            Setup::Jet(j) => {
                let (f, w, ob) = j.particles(self.dx, eos);
                (f, Some(w), Some(ob))
            }
            &Setup::TaylorGreen { field, perturbation, seed } => {
                let n = (field.length / self.dx).round() as usize;
                let mut rng = SplitMix64(seed);
                let mut st = State::default();
                let dom = self.domain();
                for j in 0..n {
                    for i in 0..n {
                        let mut x = Vec2::new((i as f64 + 0.5) * self.dx, (j as f64 + 0.5) * self.dx);
                        if perturbation > 0.0 {
                            x += Vec2::new(rng.uniform_pm1(), rng.uniform_pm1()) * (perturbation * self.dx);
                            x = dom.wrap(x);
                        }
                        let (v, p) = field.field(x, 0.0);
                        let rho = eos.density(p);
                        let vol = self.dx * self.dx;
                        st.x.push(x);
                        st.vol.push(vol);
                        st.mass.push(rho * vol);
                        st.mom.push(v * (rho * vol));
                    }
                }
                let id = (0..st.len() as u64).collect();
                (Fluid { state: st, id }, None, None)
            }
        }
    }

    pub fn eos(&self) -> crate::eos::Tait {
        let f = &self.file.fluid;
        crate::eos::Tait::new(f.rho0, f.c0, f.gamma, f.p0)
    }
}

/// A small deterministic generator for lattice perturbations (SplitMix64).
pub struct SplitMix64(pub u64);
impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [−1, 1).
    pub fn uniform_pm1(&mut self) -> f64 {
        2.0 * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

fn parse_error(origin: &str, msg: &str) -> Error {
    let mut m = format!("{origin}: {}", msg.trim_end());
    if let Some(hint) = did_you_mean(msg) {
        m.push_str(&format!("\n  did you mean `{hint}`?"));
    }
    Error::Input(m)
}

/// From serde's "unknown field `x`, expected one of `a`, `b`", the nearest expected name.
fn did_you_mean(msg: &str) -> Option<String> {
    let rest = msg.split("unknown field `").nth(1)?;
    let (unknown, rest) = rest.split_once('`')?;
    let expected: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    expected
        .into_iter()
        .map(|e| (strsim::jaro_winkler(unknown, e), e))
        .filter(|(s, _)| *s > 0.7)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, e)| e.to_string())
}

/// Applies one `key.path=value` to the table; returns the key path.
fn apply_override(table: &mut toml::Table, o: &str) -> Result<String> {
    let (key, raw) = o
        .split_once('=')
        .ok_or_else(|| Error::Input(format!("--set {o}: expected key.path=value, e.g. --set resolution.dx=0.025")))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return Err(Error::Input(format!("--set {o}: the key path `{key}` is malformed")));
    }
    // The value in TOML syntax; a bare word (no quotes) is taken as a string.
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap(),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    // Walk tables by name and arrays of tables by index (`setup.body.0.motion.kind=fixed`).
    let mut root = toml::Value::Table(std::mem::take(table));
    let walked = set_path(&mut root, &parts, value, o);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    walked?;
    Ok(key.to_string())
}

fn set_path(root: &mut toml::Value, parts: &[&str], value: toml::Value, o: &str) -> Result<()> {
    let mut cur = root;
    for (k, part) in parts.iter().enumerate() {
        let path = || parts[..=k].join(".");
        let last = k + 1 == parts.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    break;
                }
                t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = part.parse().map_err(|_| {
                    Error::Input(format!(
                        "--set {o}: `{}` is a list; name an element by its index, e.g. `{}.0`",
                        parts[..k].join("."),
                        parts[..k].join(".")
                    ))
                })?;
                let len = a.len();
                let el = a.get_mut(idx).ok_or_else(|| {
                    Error::Input(format!(
                        "--set {o}: `{}` has {len} element(s); index {idx} is out of range",
                        parts[..k].join(".")
                    ))
                })?;
                if last {
                    *el = value;
                    break;
                }
                el
            }
            _ => return Err(Error::Input(format!("--set {o}: `{}` is a value, not a section", parts[..k].join(".")))),
        };
        if !(cur.is_table() || cur.is_array()) {
            return Err(Error::Input(format!("--set {o}: `{}` is a value, not a section", path())));
        }
    }
    Ok(())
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

/// Validates the tank section: sizes, fill height, wall layers, bodies inside the tank, motion
/// laws (a table file is read here, relative to the case file's folder).
fn validate_tank(
    tk: &TankSetup,
    dx: f64,
    h: f64,
    case_path: &Path,
    bad: &dyn Fn(&str, String, &str) -> Error,
) -> Result<Tank> {
    let [w, ht] = tk.size;
    if !(w.is_finite() && ht.is_finite() && w > 0.0 && ht > 0.0) {
        return Err(bad("setup.size", format!("{:?}", tk.size), "must be two finite numbers > 0 [m]"));
    }
    if w < 2.0 * h || ht < 2.0 * h {
        return Err(bad(
            "setup.size",
            format!("{:?}", tk.size),
            &format!("each side must be at least one kernel support 2h = {}", 2.0 * h),
        ));
    }
    let fill = tk.fill_height.unwrap_or(ht);
    if !(fill > 0.0 && fill <= ht) {
        return Err(bad("setup.fill_height", fill.to_string(), &format!("must lie in (0, setup.size[1] = {ht}]")));
    }
    let min_layers = (2.0 * h / dx - 1e-9).ceil() as u64;
    let layers = tk.wall_layers.unwrap_or(min_layers);
    if layers < min_layers || layers > 20 {
        return Err(bad(
            "setup.wall_layers",
            layers.to_string(),
            &format!("must lie in [⌈2h/dx⌉ = {min_layers}, 20] (fewer layers truncate the fluid's kernel support)"),
        ));
    }
    let velocity = tk.velocity;
    if !(velocity.is_finite() && velocity > 0.0) {
        return Err(bad("setup.velocity", velocity.to_string(), "must be a finite number > 0 [m/s]"));
    }
    let mut walled = [false; 4];
    for s in &tk.walls {
        walled[*s as usize] = true;
    }
    let mut bodies = Vec::new();
    for (k, b) in tk.body.iter().enumerate() {
        let key = |f: &str| format!("setup.body.{k}.{f}");
        if b.name.trim().is_empty() {
            return Err(bad(&key("name"), format!("{:?}", b.name), "must be non-empty"));
        }
        if tk.body[..k].iter().any(|o| o.name == b.name) {
            return Err(bad(&key("name"), format!("{:?}", b.name), "must differ from the other bodies' names"));
        }
        let c = Vec2::new(b.center[0], b.center[1]);
        let half = Vec2::new(b.size[0], b.size[1]) * 0.5;
        if !(half[0] > 0.0 && half[1] > 0.0 && half.iter().all(|v| v.is_finite())) {
            return Err(bad(&key("size"), format!("{:?}", b.size), "must be two finite numbers > 0 [m]"));
        }
        if !(c.iter().all(|v| v.is_finite())
            && c[0] - half[0] > 0.0
            && c[0] + half[0] < w
            && c[1] - half[1] > 0.0
            && c[1] + half[1] < ht)
        {
            return Err(bad(
                &key("center"),
                format!("{:?}", b.center),
                &format!("the body must lie inside the tank [0, {w}]×[0, {ht}]"),
            ));
        }
        let motion = match &b.motion {
            MotionSection::Fixed => Motion::Fixed,
            MotionSection::Constant { velocity } => {
                if !velocity.iter().all(|v| v.is_finite()) {
                    return Err(bad(
                        &key("motion.velocity"),
                        format!("{velocity:?}"),
                        "must be two finite numbers [m/s]",
                    ));
                }
                Motion::Constant(Vec2::new(velocity[0], velocity[1]))
            }
            MotionSection::Spheric6 { direction } => {
                let d = Vec2::new(direction[0], direction[1]);
                if !(d.norm() > 0.0 && d.norm().is_finite()) {
                    return Err(bad(&key("motion.direction"), format!("{direction:?}"), "must be a non-zero vector"));
                }
                Motion::Spheric6 { dir: d / d.norm(), u: velocity }
            }
            MotionSection::Table { file } => {
                let p = case_path.parent().unwrap_or(Path::new(".")).join(file);
                let t = VelocityTable::read(&p).map_err(|e| bad(&key("motion.file"), file.clone(), &e))?;
                Motion::Table(t)
            }
        };
        let l_ref = b.reference_length.unwrap_or(b.size[1]);
        if !(l_ref.is_finite() && l_ref > 0.0) {
            return Err(bad(&key("reference_length"), l_ref.to_string(), "must be a finite number > 0 [m]"));
        }
        bodies.push(BodySpec { name: b.name.clone(), center: c, half, motion, l_ref });
    }
    let tank = Tank { size: Vec2::new(w, ht), fill_height: fill, walled, layers: layers as usize, velocity, bodies };
    let n = tank.count(dx);
    particle_cap(n, dx, bad)?;
    Ok(tank)
}

/// Refuses a resolution that gives more than [`MAX_PARTICLES`] particles.
fn particle_cap(n: f64, dx: f64, bad: &dyn Fn(&str, String, &str) -> Error) -> Result<()> {
    if n > MAX_PARTICLES {
        return Err(bad(
            "resolution.dx",
            dx.to_string(),
            &format!("gives {n:.3e} particles; at most {MAX_PARTICLES:.0e} are allowed"),
        ));
    }
    Ok(())
}

/// Validates the jet section (method.md §11.3): lengths multiples of Δ, the defaults in units of
/// H, the outflow inside the plate (beyond its end fluid would fall past the walls).
fn validate_jet(js: &JetSetup, dx: f64, h: f64, bad: &dyn Fn(&str, String, &str) -> Error) -> Result<Jet> {
    let lattice = |key: &str, v: f64| -> Result<f64> {
        let k = v / dx;
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(key, v.to_string(), "must be a finite number > 0 [m]"));
        }
        if (k - k.round()).abs() > 1e-9 * k.max(1.0) {
            return Err(bad(
                key,
                v.to_string(),
                &format!("must be a whole multiple of resolution.dx = {dx} (ratio {k})"),
            ));
        }
        Ok(v)
    };
    let hw = lattice("setup.half_width", js.half_width)?;
    let u = js.velocity;
    if !(u.is_finite() && u > 0.0) {
        return Err(bad("setup.velocity", u.to_string(), "must be a finite number > 0 [m/s]"));
    }
    let inlet_height = lattice("setup.inlet_height", js.inlet_height.unwrap_or(5.0 * hw))?;
    if inlet_height < 2.0 * h {
        return Err(bad("setup.inlet_height", inlet_height.to_string(), &format!("must be at least 2h = {}", 2.0 * h)));
    }
    let plate = lattice("setup.plate_half_length", js.plate_half_length.unwrap_or(10.0 * hw))?;
    if plate < hw {
        return Err(bad(
            "setup.plate_half_length",
            plate.to_string(),
            &format!("must be at least setup.half_width = {hw}"),
        ));
    }
    let x_out = js.outflow_x.unwrap_or(plate);
    if !(x_out > hw && x_out <= plate) {
        return Err(bad(
            "setup.outflow_x",
            x_out.to_string(),
            &format!("must lie in (setup.half_width, setup.plate_half_length] = ({hw}, {plate}] [m]"),
        ));
    }
    let min_layers = (2.0 * h / dx - 1e-9).ceil() as u64;
    let layers = js.wall_layers.unwrap_or(min_layers);
    if layers < min_layers || layers > 20 {
        return Err(bad("setup.wall_layers", layers.to_string(), &format!("must lie in [⌈2h/dx⌉ = {min_layers}, 20]")));
    }
    let buffer = js.buffer_layers.unwrap_or(min_layers + 1);
    if buffer < min_layers + 1 || buffer > 20 {
        return Err(bad(
            "setup.buffer_layers",
            buffer.to_string(),
            &format!(
                "must lie in [⌈2h/dx⌉ + 1 = {}, 20] (the buffer must cover the support of the fluid below it)",
                min_layers + 1
            ),
        ));
    }
    let l_ref = js.reference_length.unwrap_or(5.0 * hw);
    if !(l_ref.is_finite() && l_ref > 0.0) {
        return Err(bad("setup.reference_length", l_ref.to_string(), "must be a finite number > 0 [m]"));
    }
    let [w0, w1] = js.average_window;
    if !(w0.is_finite() && w1.is_finite() && 0.0 <= w0 && w0 < w1) {
        return Err(bad(
            "setup.average_window",
            format!("{:?}", js.average_window),
            "must be [t0, t1] in tU/L with 0 ≤ t0 < t1",
        ));
    }
    let jet = Jet {
        half_width: hw,
        velocity: u,
        inlet_height,
        plate_half_length: plate,
        outflow_x: x_out,
        wall_layers: layers as usize,
        buffer_layers: buffer as usize,
        l_ref,
        window: [w0, w1],
    };
    let n = jet.count(dx);
    particle_cap(n, dx, bad)?;
    Ok(jet)
}
