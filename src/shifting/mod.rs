//! Particle regularisation (method.md §7–§9).
//!
//! * [`transport`]: transport-velocity laws inside the right-hand side (v0 = v, Oger 2016).
//! * [`iips`]: implicit iterative particle shifting: the Newton loop and the assembly of S
//!   (its guarded local polish in `polish.rs`).
//! * [`acs`], [`mls`]: the consistent updates of the fields after an IIPS displacement.
//! * [`krylov`]: the inner solvers (MINRES, Tikhonov-damped CG, faer's CG/BiCGSTAB/LSMR) behind
//!   one operator and one set of global reductions; [`blockmat`]: the matrix S in 2×2 symmetric blocks.
//! * [`pass`]: the IIPS pass of a time step: trigger, rounds of IIPS + field update, its log and totals.

pub mod across;
pub mod acs;
pub mod blockmat;
pub mod exact_sum;
pub mod iips;
pub mod krylov;
pub mod mls;
pub mod pass;
mod polish;
pub mod transport;

pub use transport::Transport;

/// What follows an IIPS displacement (method.md §9).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Correction {
    /// Move the particles only (§9.3, "iips").
    None,
    /// Advection correction step (S-14), "iips-acs".
    Acs,
    /// MLS II reinterpolation of ρ and v (S-15) with the geometric volume line, "iips-mls".
    Mls,
}
