//! Validation of a parsed case file into a [`Case`]: one function per section of the file, each
//! returning that section's typed values, and [`validate`] composing them in file order. Every
//! error names its origin (the file or the `--set` that gave the key), the key, the value and
//! what is allowed ([`Checker`]). The tank and jet sections are in `validate_setup.rs`; the
//! bounded-work refusal is [`super::estimate::refusal`], asked last.

use super::schema::{self, *};
use super::taylor_green::TaylorGreen;
use super::validate_setup::{particle_cap, validate_jet, validate_tank};
use super::{estimate, Case, Material, Setup, DEFAULT_TRUST_REGION};
use crate::error::{Error, Result};
use crate::free_surface::FreeSurface;
use crate::physics::Morris1997;
use crate::semidiscretization::{LimiterKind, RiemannKind, Scheme};
use crate::shifting::iips::IipsParams;
use crate::shifting::krylov::KrylovSolver;
use crate::shifting::mls::{MlsForm, MlsVolume};
use crate::shifting::pass::Localise;
use crate::shifting::{Correction, Transport};
use crate::time::Integrator;
use crate::Vec2;
use std::path::{Path, PathBuf};

/// Builds the errors of one case: it knows which keys a `--set` gave.
pub(super) struct Checker<'a> {
    pub overridden: &'a [String],
    pub file_origin: &'a str,
}

impl Checker<'_> {
    fn origin(&self, key: &str) -> String {
        if self.overridden.iter().any(|k| k == key || key.starts_with(&format!("{k}."))) {
            format!("--set {key}")
        } else {
            self.file_origin.to_string()
        }
    }

    /// The error for `key = value`, with what is allowed.
    pub fn bad(&self, key: &str, value: String, allowed: &str) -> Error {
        Error::InvalidValue { origin: self.origin(key), key: key.to_string(), value, allowed: allowed.to_string() }
    }

    pub fn pos(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.bad(key, v.to_string(), "must be a finite number > 0"))
        }
    }

    pub fn nonneg(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.bad(key, v.to_string(), "must be a finite number ≥ 0"))
        }
    }
}

/// The case from its parsed file; `name` is the run's name, `path` the case file.
pub(super) fn validate(file: CaseFile, name: String, path: &Path, overrides: &[String], chk: &Checker) -> Result<Case> {
    let (dx, h) = resolution(chk, &file.resolution)?;
    let material = fluid(chk, &file.fluid)?;
    let (t_end, integrator, cfl) = time(chk, &file.time)?;
    let setup = setup(chk, &file.setup, dx, h, &material, path)?;
    let free_surface = free_surface(chk, &file.free_surface, dx, h)?;
    let (riemann, limiter) = riemann_and_reconstruction(&file.riemann, &file.reconstruction);
    let viscosity = viscosity(chk, &file.viscosity, material.nu, h)?;
    let sh = shifting(chk, &file.shifting, dx, h, setup.velocity_scale())?;
    let gravity = body_force(chk, &file.body_force)?;
    let (output_dir, output_dt, diagnostics_every) = output(chk, &file.output, t_end, &name)?;
    let (density_band, min_dt) = guard(chk, &file.guard)?;
    let case = Case {
        name,
        source: path.to_path_buf(),
        overrides: overrides.to_vec(),
        dx,
        h,
        material,
        t_end,
        cfl,
        integrator,
        scheme: Scheme { riemann, limiter, viscosity, transport: sh.transport, gravity },
        setup,
        output_dir,
        output_dt,
        diagnostics_every,
        density_band,
        min_dt,
        iips: sh.iips,
        iips_rounds: sh.rounds,
        mls_form: sh.mls_form,
        mls_volume: sh.mls_volume,
        localise: sh.localise,
        free_surface,
        file,
    };
    // Bounded work: a case whose estimate passes a limit is refused before anything is built.
    if let Some((key, value, why)) = estimate::refusal(&case, &estimate::estimate(&case)) {
        return Err(chk.bad(key, value, &why));
    }
    Ok(case)
}

/// `[resolution]`: (Δ, h).
fn resolution(chk: &Checker, r: &Resolution) -> Result<(f64, f64)> {
    let dx = chk.pos("resolution.dx", r.dx)?;
    let hdx = r.h_over_dx;
    if !(1.0..=3.0).contains(&hdx) {
        return Err(chk.bad("resolution.h_over_dx", hdx.to_string(), "must lie in [1, 3]"));
    }
    Ok((dx, hdx * dx))
}

/// `[fluid]`.
fn fluid(chk: &Checker, f: &Fluid) -> Result<Material> {
    chk.pos("fluid.rho0", f.rho0)?;
    chk.pos("fluid.c0", f.c0)?;
    chk.nonneg("fluid.nu", f.nu)?;
    if !(f.gamma.is_finite() && f.gamma >= 1.0 && f.gamma <= 10.0) {
        return Err(chk.bad("fluid.gamma", f.gamma.to_string(), "must lie in [1, 10]"));
    }
    if !f.p0.is_finite() {
        return Err(chk.bad("fluid.p0", f.p0.to_string(), "must be finite"));
    }
    Ok(Material { rho0: f.rho0, c0: f.c0, gamma: f.gamma, p0: f.p0, nu: f.nu })
}

/// `[time]`: (t_end, integrator, CFL number).
fn time(chk: &Checker, t: &Time) -> Result<(f64, Integrator, f64)> {
    let t_end = chk.pos("time.t_end", t.t_end)?;
    let integrator = match t.integrator {
        IntegratorKey::SspRk3 => Integrator::SspRk3,
        IntegratorKey::Rk2 => Integrator::Rk2,
        IntegratorKey::Rk4 => Integrator::Rk4,
    };
    let cfl = match t.cfl {
        Some(c) if c.is_finite() && c > 0.0 && c <= 1.0 => c,
        Some(c) => return Err(chk.bad("time.cfl", c.to_string(), "must lie in (0, 1]")),
        None => integrator.default_cfl(),
    };
    Ok((t_end, integrator, cfl))
}

/// `[setup]`, by kind.
fn setup(chk: &Checker, s: &SetupSection, dx: f64, h: f64, m: &Material, path: &Path) -> Result<Setup> {
    Ok(match s {
        SetupSection::TaylorGreen(tg) => taylor_green(chk, tg, dx, h, m)?,
        SetupSection::Tank(tk) => Setup::Tank(Box::new(validate_tank(tk, dx, h, path, chk)?)),
        SetupSection::Jet(js) => Setup::Jet(Box::new(validate_jet(js, dx, h, chk)?)),
    })
}

/// `[setup] kind = "taylor_green"`: the periodic box must hold a whole number of Δ and at least
/// three kernel supports.
fn taylor_green(chk: &Checker, tg: &TaylorGreenSetup, dx: f64, h: f64, m: &Material) -> Result<Setup> {
    let length = chk.pos("setup.length", tg.length)?;
    let velocity = chk.pos("setup.velocity", tg.velocity)?;
    let cells = length / dx;
    if (cells - cells.round()).abs() > 1e-9 * cells || cells.round() < 1.0 {
        return Err(chk.bad(
            "resolution.dx",
            dx.to_string(),
            &format!(
                "the periodic length setup.length = {length} must be a whole multiple of dx (length/dx = {cells})"
            ),
        ));
    }
    particle_cap(cells.round() * cells.round(), dx, chk)?;
    if length < 3.0 * 2.0 * h {
        return Err(chk.bad(
            "resolution.dx",
            dx.to_string(),
            &format!(
                "the periodic box (setup.length = {length}) must be at least 3 kernel supports (3·2h = {}) wide",
                6.0 * h
            ),
        ));
    }
    if !(0.0..0.5).contains(&tg.perturbation) {
        return Err(chk.bad(
            "setup.perturbation",
            tg.perturbation.to_string(),
            "must lie in [0, 0.5) (fraction of dx)",
        ));
    }
    Ok(Setup::TaylorGreen {
        field: TaylorGreen { length, velocity, nu: m.nu, rho0: m.rho0 },
        perturbation: tg.perturbation,
        seed: tg.seed,
    })
}

/// `[free_surface]`: the detection, when enabled.
fn free_surface(chk: &Checker, fs: &FreeSurfaceSection, dx: f64, h: f64) -> Result<Option<FreeSurface>> {
    if !(fs.c_threshold > 0.0 && fs.c_threshold < 1.0) {
        return Err(chk.bad("free_surface.c_threshold", fs.c_threshold.to_string(), "must lie in (0, 1)"));
    }
    if !(fs.grad_c_threshold.is_finite() && fs.grad_c_threshold > 0.0) {
        return Err(chk.bad(
            "free_surface.grad_c_threshold",
            fs.grad_c_threshold.to_string(),
            "must be a finite number > 0 (on h·|∇C|)",
        ));
    }
    Ok(fs.enabled.then(|| FreeSurface::new(fs.c_threshold, fs.grad_c_threshold, h, dx)))
}

/// `[riemann]` and `[reconstruction]` (closed sets of keys: the schema has checked them).
fn riemann_and_reconstruction(r: &Riemann, rc: &Reconstruction) -> (RiemannKind, LimiterKind) {
    let riemann = match (r.solver, r.dissipation) {
        (RiemannSolverKey::Acoustic, Dissipation::Limited) => RiemannKind::AcousticLimited,
        (RiemannSolverKey::Acoustic, Dissipation::Full) => RiemannKind::AcousticFull,
        (RiemannSolverKey::Exact, _) => RiemannKind::Exact,
    };
    let limiter = match (rc.scheme, rc.limiter) {
        (ReconstructionKey::FirstOrder, _) => LimiterKind::FirstOrder,
        (ReconstructionKey::Muscl, LimiterKey::VanLeer) => LimiterKind::VanLeer,
        (ReconstructionKey::Muscl, LimiterKey::Minmod) => LimiterKind::Minmod,
        (ReconstructionKey::Muscl, LimiterKey::None) => LimiterKind::Unlimited,
    };
    (riemann, limiter)
}

/// `[viscosity]`: Morris's term, when ν > 0.
fn viscosity(chk: &Checker, v: &ViscositySection, nu: f64, h: f64) -> Result<Option<Morris1997>> {
    let eta2 = chk.nonneg("viscosity.eta2_over_h2", v.eta2_over_h2)?;
    Ok((nu > 0.0).then_some(Morris1997 {
        nu,
        eta2: eta2 * h * h,
        second_moment_correction: v.second_moment_correction,
    }))
}

/// What `[shifting]` sets.
struct ShiftingChoice {
    transport: Transport,
    iips: Option<(IipsParams, Correction)>,
    rounds: usize,
    mls_form: MlsForm,
    mls_volume: MlsVolume,
    localise: Option<Localise>,
}

/// `[shifting]`. The IIPS keys of a file are left without effect (not refused) when
/// `--set shifting.kind` selects "none" or "explicit": one case file then serves every scheme of
/// a sweep.
fn shifting(chk: &Checker, sh: &schema::Shifting, dx: f64, h: f64, u_scale: f64) -> Result<ShiftingChoice> {
    let transport = match sh.kind {
        ShiftingKind::Explicit => {
            let u_ref = match sh.u_ref {
                Some(u) => chk.pos("shifting.u_ref", u)?,
                None => u_scale,
            };
            Transport::Oger2016 { u_ref, h }
        }
        // Between IIPS activations v0 = v (method.md §2.5, ambiguity A9).
        _ => Transport::Lagrangian,
    };
    let iips = match sh.kind {
        ShiftingKind::None | ShiftingKind::Explicit => None,
        kind => Some(iips(chk, sh, kind, dx)?),
    };
    let rounds = match sh.max_rounds.unwrap_or(10) {
        r @ 1..=20 => r as usize,
        r => return Err(chk.bad("shifting.max_rounds", r.to_string(), "must lie in [1, 20]")),
    };
    let mls_form = match sh.mls_form.unwrap_or_default() {
        MlsFormKey::Value => MlsForm::Value,
        MlsFormKey::Increment => MlsForm::Increment,
    };
    let fraction = sh.localise_fraction.unwrap_or(0.5);
    if !(fraction > 0.0 && fraction <= 1.0) {
        return Err(chk.bad("shifting.localise_fraction", fraction.to_string(), "must lie in (0, 1]"));
    }
    let rings = sh.localise_rings.unwrap_or(2);
    if rings > 10 {
        return Err(chk.bad("shifting.localise_rings", rings.to_string(), "must lie in [0, 10]"));
    }
    let localise = sh.localise.unwrap_or(false).then_some(Localise { fraction, rings: rings as usize });
    let mls_volume = match sh.mls_volume.unwrap_or_default() {
        MlsVolumeKey::VolumeLine => MlsVolume::VolumeLine,
        MlsVolumeKey::Frozen => MlsVolume::Frozen,
    };
    Ok(ShiftingChoice { transport, iips, rounds, mls_form, mls_volume, localise })
}

/// The IIPS keys of `[shifting]`, for an IIPS kind.
fn iips(chk: &Checker, sh: &schema::Shifting, kind: ShiftingKind, dx: f64) -> Result<(IipsParams, Correction)> {
    let threshold = chk.pos("shifting.threshold", sh.threshold.unwrap_or(1e-3))?;
    let stop = chk.pos("shifting.stop", sh.stop.unwrap_or(0.5 * threshold))?;
    if stop >= threshold {
        return Err(chk.bad(
            "shifting.stop",
            stop.to_string(),
            &format!("must be below shifting.threshold = {threshold}"),
        ));
    }
    let max_outer = sh.max_outer.unwrap_or(20);
    if !(1..=1000).contains(&max_outer) {
        return Err(chk.bad("shifting.max_outer", max_outer.to_string(), "must lie in [1, 1000]"));
    }
    let rtol = sh.rtol.unwrap_or(0.3);
    if !(rtol > 0.0 && rtol < 1.0) {
        return Err(chk.bad("shifting.rtol", rtol.to_string(), "must lie in (0, 1)"));
    }
    let max_inner = sh.max_inner.unwrap_or(100);
    if !(1..=100_000).contains(&max_inner) {
        return Err(chk.bad("shifting.max_inner", max_inner.to_string(), "must lie in [1, 100000]"));
    }
    let trust = sh.trust_region.unwrap_or(DEFAULT_TRUST_REGION);
    if !(trust > 0.0 && trust <= 1.0) {
        return Err(chk.bad("shifting.trust_region", trust.to_string(), "must lie in (0, 1] (fraction of dx)"));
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
        return Err(chk.bad("shifting.damping", damping.to_string(), "must be a finite number > 0"));
    }
    let stall = sh.stall.unwrap_or(0.0);
    if !(0.0..1.0).contains(&stall) {
        return Err(chk.bad("shifting.stall", stall.to_string(), "must lie in [0, 1) (0: off)"));
    }
    let inner_goal = sh.inner_goal.unwrap_or(0.0);
    if !(0.0..=1.0).contains(&inner_goal) {
        return Err(chk.bad("shifting.inner_goal", inner_goal.to_string(), "must lie in [0, 1] (0: off)"));
    }
    if inner_goal > 0.0 && solver != KrylovSolver::Minres {
        return Err(chk.bad(
            "shifting.inner_goal",
            inner_goal.to_string(),
            "needs shifting.solver = \"minres\" (or 0)",
        ));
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
        stall,
        inner_goal,
    };
    Ok((params, correction))
}

/// `[body_force]`: gravity, when not zero.
fn body_force(chk: &Checker, b: &BodyForce) -> Result<Option<Vec2>> {
    let g = b.gravity;
    if !(g[0].is_finite() && g[1].is_finite()) {
        return Err(chk.bad("body_force.gravity", format!("{g:?}"), "must be two finite numbers [m/s²]"));
    }
    Ok((g != [0.0, 0.0]).then_some(Vec2::new(g[0], g[1])))
}

/// `[output]`: (folder, snapshot interval, diagnostics interval in steps).
fn output(chk: &Checker, o: &Output, t_end: f64, name: &str) -> Result<(PathBuf, f64, u64)> {
    let output_dt = match o.dt {
        Some(d) => chk.pos("output.dt", d)?,
        None => t_end / 10.0,
    };
    // An interval beyond t_end (a file's output.dt with a shorter `--set time.t_end`) means
    // snapshots at t = 0 and t_end only.
    let output_dt = output_dt.min(t_end);
    if o.diagnostics_every == 0 {
        return Err(chk.bad("output.diagnostics_every", "0".into(), "must be an integer ≥ 1 (steps)"));
    }
    let dir = o.dir.clone().map(PathBuf::from).unwrap_or_else(|| PathBuf::from("out").join(name));
    Ok((dir, output_dt, o.diagnostics_every))
}

/// `[guard]`: (density band, smallest admissible step).
fn guard(chk: &Checker, g: &Guard) -> Result<(f64, Option<f64>)> {
    let band = g.density_band;
    if !(band.is_finite() && band > 0.0 && band < 1.0) {
        return Err(chk.bad("guard.density_band", band.to_string(), "must lie in (0, 1) (fraction of rho0)"));
    }
    let min_dt = match g.min_dt {
        Some(m) => Some(chk.pos("guard.min_dt", m)?),
        None => None,
    };
    Ok((band, min_dt))
}
