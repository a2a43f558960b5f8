//! # asphodel — SPH-ALE with implicit iterative particle shifting
//!
//! A weakly-compressible SPH-ALE solver (Vila 1999): Riemann fluxes between particle pairs,
//! MUSCL reconstruction, explicit Runge–Kutta, after Rastelli, Vacondio & Marongiu (CMAME 2023).
//! The numerical method is described in `docs/method.md`; equation tags (S-n) refer to it.
//!
//! Data flows one way: **case → particles → neighbours → right-hand side → time step →
//! shifting → output**.
//!
//! | module | stage |
//! |---|---|
//! | [`case`] | TOML schema, overrides, validation, cost estimate, resolved case, particle setups |
//! | [`particles`], [`geometry`] | struct-of-arrays state (x, ω, m, q), the row layout; the box |
//! | [`neighbors`] | the one neighbour service: a cell list with a Verlet skin, exact CSR lists for every stage |
//! | [`kernel`], [`eos`], [`pairs`] | Wendland C2, Tait, pair geometry |
//! | [`riemann`] | acoustic (limited / full) and exact Tait solvers |
//! | [`reconstruction`] | renormalised gradients, limiters |
//! | [`physics`] | viscosity; body forces |
//! | [`walls`], [`motion`] | dummy-particle walls and bodies, prescribed motion laws |
//! | [`open_boundary`], [`free_surface`] | inlet buffer and outlet; free-surface detection |
//! | [`semidiscretization`] | the right-hand side L(U) |
//! | [`time`] | Runge–Kutta schemes, CFL step |
//! | [`shifting`] | transport-velocity laws, IIPS, its Krylov solvers and reductions, ACS, MLS II, the per-step pass |
//! | [`simulation`] | a case in memory and what one step does |
//! | [`driver`] | the time loop of `asphodel run`, with the output |
//! | [`bench`] | `asphodel bench`: µs per particle per right-hand side and per step |
//! | [`output`] | HDF5 + XDMF, CSV rows, observers, restart, summary |
//! | [`plate`] | the jet's plate-pressure probes |
//! | [`sweep`] | many runs of one case |
//! | [`post`] | the sweep table, figures, reports (from files) |
//! | [`cli`], [`logging`], [`timing`], [`error`], [`rng`] | command line, messages, phase timers, errors, the seeded generator |
//!
//! docs/architecture.md says what each module owns and may not touch.

pub mod bench;
pub mod case;
pub mod cli;
pub mod decomposition;
#[cfg(feature = "mpi")]
pub mod distributed;
pub mod driver;
pub mod eos;
pub mod error;
pub mod free_surface;
pub mod geometry;
pub mod kernel;
pub mod lanes;
pub mod logging;
pub mod motion;
pub mod neighbors;
pub mod open_boundary;
pub mod output;
pub mod pairs;
pub mod particles;
pub mod physics;
pub mod plate;
pub mod post;
pub mod reconstruction;
pub mod riemann;
pub mod rng;
pub mod semidiscretization;
pub mod shifting;
pub mod simulation;
pub mod sweep;
pub mod time;
pub mod timing;
pub mod walls;

/// The git commit this binary was built from (`-dirty` with uncommitted changes; "unknown"
/// outside a checkout).
pub const GIT_COMMIT: &str = env!("ASPHODEL_GIT_COMMIT");
/// Version of the layout of summary.json (and of the other files a run folder holds); raised when
/// a key is renamed or removed.
pub const SCHEMA_VERSION: u32 = 2;

/// A 2-D vector.
pub type Vec2 = nalgebra::Vector2<f64>;
/// A 2×2 matrix.
pub type Mat2 = nalgebra::Matrix2<f64>;
