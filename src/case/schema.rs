//! The TOML schema of a case file. Every section and key is documented in README.md ("Case
//! reference"); unknown keys are errors (`deny_unknown_fields`).

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// Case name (output folder `out/<name>`); default: the file stem.
    pub name: Option<String>,
    pub setup: SetupSection,
    pub resolution: Resolution,
    pub fluid: Fluid,
    pub time: Time,
    #[serde(default)]
    pub riemann: Riemann,
    #[serde(default)]
    pub reconstruction: Reconstruction,
    #[serde(default)]
    pub viscosity: ViscositySection,
    #[serde(default)]
    pub shifting: Shifting,
    #[serde(default)]
    pub body_force: BodyForce,
    #[serde(default)]
    pub output: Output,
    #[serde(default)]
    pub guard: Guard,
    #[serde(default)]
    pub free_surface: FreeSurfaceSection,
}

/// Free-surface detection (method.md §8.7): C_i < `c_threshold`, plus the band of particles with
/// truncated support; off unless the case switches it on.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FreeSurfaceSection {
    #[serde(default)]
    pub enabled: bool,
    #[serde(default = "c_threshold")]
    pub c_threshold: f64,
    #[serde(default = "grad_c_threshold")]
    pub grad_c_threshold: f64,
}
impl Default for FreeSurfaceSection {
    fn default() -> Self {
        Self { enabled: false, c_threshold: c_threshold(), grad_c_threshold: grad_c_threshold() }
    }
}
fn grad_c_threshold() -> f64 {
    0.15
}
fn c_threshold() -> f64 {
    0.85
}

impl CaseFile {
    pub fn deserialize_table(t: toml::Table) -> Result<CaseFile, String> {
        toml::Value::Table(t).try_into::<CaseFile>().map_err(|e| e.to_string())
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SetupSection {
    TaylorGreen(TaylorGreenSetup),
    Tank(TankSetup),
    Jet(JetSetup),
}

/// A plane jet impinging on a flat plate (method.md §11.3): the plate y = 0, |x| ≤
/// `plate_half_length`, with dummy walls below; the jet of width 2H centred on x = 0 enters through
/// the inlet plane y = `inlet_height` at (0, −U); particles beyond |x| = `outflow_x` are removed.
/// Lengths in m; `None` means the default of §11.3 in units of H.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JetSetup {
    #[serde(default = "one")]
    pub half_width: f64,
    pub velocity: f64,
    pub inlet_height: Option<f64>,
    pub plate_half_length: Option<f64>,
    pub outflow_x: Option<f64>,
    pub wall_layers: Option<u64>,
    pub buffer_layers: Option<u64>,
    /// L of tU/L and x/L (default 5H, method.md §11.3).
    pub reference_length: Option<f64>,
    /// The plate pressure is averaged over tU/L in this window.
    #[serde(default = "jet_window")]
    pub average_window: [f64; 2],
}

fn jet_window() -> [f64; 2] {
    [2.0, 3.0]
}

/// A rectangular tank [0, W]×[0, H] with dummy-particle walls (method.md §10.2), partly or wholly
/// filled with fluid at rest (hydrostatic when there is gravity), and rigid bodies inside.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TankSetup {
    /// Interior width W and height H [m].
    pub size: [f64; 2],
    /// The fluid fills 0 ≤ y < fill_height [m]; default: the whole height.
    pub fill_height: Option<f64>,
    /// The sides that carry a wall; default all four.
    #[serde(default = "all_sides")]
    pub walls: Vec<WallSide>,
    /// Velocity scale U [m/s], for |v|/U in the snapshots and the bodies' C_D.
    #[serde(default = "one")]
    pub velocity: f64,
    /// Layers of wall particles; default ⌈2h/Δ⌉ (the least that gives full support).
    pub wall_layers: Option<u64>,
    /// Rigid bodies (rectangles) with a prescribed motion.
    #[serde(default)]
    pub body: Vec<BodySection>,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum WallSide {
    Left,
    Right,
    Bottom,
    Top,
}

fn all_sides() -> Vec<WallSide> {
    vec![WallSide::Left, WallSide::Right, WallSide::Bottom, WallSide::Top]
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodySection {
    /// Name in forces.csv.
    pub name: String,
    /// Centre of the rectangle at t = 0 [m].
    pub center: [f64; 2],
    /// Width and height [m].
    pub size: [f64; 2],
    #[serde(default)]
    pub motion: MotionSection,
    /// Length L of C_D = F_x/(½ρ0U²L) [m]; default the height (size[1]).
    pub reference_length: Option<f64>,
}

/// Prescribed rigid translation of a body.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MotionSection {
    #[default]
    Fixed,
    /// Constant velocity from t = 0 [m/s].
    Constant { velocity: [f64; 2] },
    /// The SPHERIC benchmark-6 start-up (method.md §11.2) along `direction`, to the setup's
    /// velocity scale U.
    Spheric6 {
        #[serde(default = "x_axis")]
        direction: [f64; 2],
    },
    /// Velocity from a CSV file of `t,vx,vy` rows (header optional), linear in between and held
    /// constant outside; a relative path is taken from the case file's folder.
    Table { file: String },
}

fn x_axis() -> [f64; 2] {
    [1.0, 0.0]
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TaylorGreenSetup {
    /// Periodic box side L [m].
    #[serde(default = "one")]
    pub length: f64,
    /// Velocity scale U [m/s].
    #[serde(default = "one")]
    pub velocity: f64,
    /// Random lattice jitter, uniform in ±perturbation·Δ per axis.
    #[serde(default)]
    pub perturbation: f64,
    #[serde(default = "seed")]
    pub seed: u64,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// Initial particle spacing Δ [m].
    pub dx: f64,
    /// h/Δ, in [1, 3].
    #[serde(default = "two")]
    pub h_over_dx: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    #[serde(default = "one")]
    pub rho0: f64,
    /// Artificial sound speed c0 [m/s].
    pub c0: f64,
    /// Kinematic viscosity ν [m²/s]; 0 = inviscid.
    #[serde(default)]
    pub nu: f64,
    #[serde(default = "seven")]
    pub gamma: f64,
    /// Background pressure p0 [Pa].
    #[serde(default)]
    pub p0: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    pub t_end: f64,
    /// Acoustic Courant number C_a of (S-10); default 0.4 (0.25 for rk2).
    pub cfl: Option<f64>,
    #[serde(default)]
    pub integrator: IntegratorKey,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKey {
    #[default]
    SspRk3,
    Rk2,
    Rk4,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Riemann {
    #[serde(default)]
    pub solver: RiemannSolverKey,
    #[serde(default)]
    pub dissipation: Dissipation,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum RiemannSolverKey {
    #[default]
    Acoustic,
    Exact,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Dissipation {
    #[default]
    Limited,
    Full,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Reconstruction {
    #[serde(default)]
    pub scheme: ReconstructionKey,
    #[serde(default)]
    pub limiter: LimiterKey,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ReconstructionKey {
    #[default]
    Muscl,
    FirstOrder,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum LimiterKey {
    #[default]
    VanLeer,
    Minmod,
    None,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ViscositySection {
    /// η²/h² in the Morris term (S-9).
    #[serde(default = "eta2")]
    pub eta2_over_h2: f64,
    /// Scale each fluid pair of the Morris term by (c_i + c_j)/2, c_i = 2/tr M_i, M_i the second
    /// moment −½ Σ_j ω_j F_ij x_ij⊗x_ij that the Morris sum needs to be the identity (docs/validation.md,
    /// Taylor–Green); default false (the plain Morris form of method.md §5).
    #[serde(default)]
    pub second_moment_correction: bool,
}
impl Default for ViscositySection {
    fn default() -> Self {
        Self { eta2_over_h2: eta2(), second_moment_correction: false }
    }
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Shifting {
    #[serde(default)]
    pub kind: ShiftingKind,
    /// U_ref of the Oger 2016 law [m/s]; default: the setup's velocity scale.
    pub u_ref: Option<f64>,
    /// IIPS trigger on h·L∞(∇C); default 0.001 (the paper's Taylor–Green value).
    pub threshold: Option<f64>,
    /// IIPS stop level on h·L∞(∇C); default threshold/2.
    pub stop: Option<f64>,
    /// Outer (Newton) iterations per activation; default 20.
    pub max_outer: Option<u64>,
    /// Relative tolerance of the inner solve on the true residual; default 0.3.
    pub rtol: Option<f64>,
    /// Inner iterations per outer iteration; default 100.
    pub max_inner: Option<u64>,
    /// Largest displacement per outer iteration, in Δ; default 0.25.
    pub trust_region: Option<f64>,
    /// Guarded local 2×2 Newton polish after each outer iteration (§9.1b); default false.
    pub polish: Option<bool>,
    /// Inner Krylov solver; default "minres".
    pub solver: Option<SolverKey>,
    /// IIPS + field-update rounds per activation while the updated ∇C is above the threshold; default 10.
    pub max_rounds: Option<u64>,
    /// Tikhonov damping of solver = "tikhonov-cg", relative to the mean |diagonal| of S; default 0.1.
    pub damping: Option<f64>,
    /// MLS II: "increment" (default) or "value" (the paper's Eq. 18).
    pub mls_form: Option<MlsFormKey>,
    /// The volumes after an MLS II update: "volume-line" (default, method.md §9.2: the geometric
    /// volume line of ACS) or "frozen" (the volumes IIPS held fixed are kept).
    pub mls_volume: Option<MlsVolumeKey>,
    /// Localised IIPS: the unknowns of an activation are the particles with h|∇C_i| above
    /// `localise_fraction` × the threshold, grown by `localise_rings` rings of neighbours; the
    /// others are frozen neighbours. Default false.
    pub localise: Option<bool>,
    /// Seeds of a localised activation: h|∇C_i| > fraction × threshold; default 0.5.
    pub localise_fraction: Option<f64>,
    /// Rings of neighbours (within the kernel support) added to the seeds; default 2.
    pub localise_rings: Option<u64>,
    /// Stall exit: an activation stops when an outer iteration lowers h·L∞(∇C) by less than this
    /// fraction (and counts as unconverged); default 0 (off).
    pub stall: Option<f64>,
    /// Inner-solve goal: MINRES also stops once the linearised h·L∞(∇C) after the step is below
    /// this fraction of `stop`; default 0 (off: the relative-residual test only).
    pub inner_goal: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum MlsFormKey {
    Value,
    #[default]
    Increment,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum MlsVolumeKey {
    #[default]
    VolumeLine,
    Frozen,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ShiftingKind {
    #[default]
    None,
    Explicit,
    Iips,
    IipsAcs,
    IipsMls,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKey {
    #[default]
    Minres,
    Cg,
    Bicgstab,
    Lsmr,
    TikhonovCg,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodyForce {
    /// Gravity [m/s²].
    #[serde(default)]
    pub gravity: [f64; 2],
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Output folder; default out/<name>.
    pub dir: Option<String>,
    /// Snapshot interval [s]; default t_end/10.
    pub dt: Option<f64>,
    /// A diagnostics row every this many steps.
    #[serde(default = "one_u64")]
    pub diagnostics_every: u64,
}
impl Default for Output {
    fn default() -> Self {
        Self { dir: None, dt: None, diagnostics_every: 1 }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Guard {
    /// The run stops if |ρ/ρ0 − 1| exceeds this anywhere.
    #[serde(default = "half")]
    pub density_band: f64,
    /// The run stops if the stable time step falls below this [s]; default 1e-3 × the initial one.
    pub min_dt: Option<f64>,
}
impl Default for Guard {
    fn default() -> Self {
        Self { density_band: half(), min_dt: None }
    }
}

fn one() -> f64 {
    1.0
}
fn two() -> f64 {
    2.0
}
fn seven() -> f64 {
    7.0
}
fn half() -> f64 {
    0.5
}
fn eta2() -> f64 {
    1e-4
}
fn seed() -> u64 {
    1
}
fn one_u64() -> u64 {
    1
}
