//! Typed errors. Input errors (exit 2) are found while the case loads, before anything is
//! written; numerical failures (exit 3) are found by the per-step guard.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A case file or override that cannot be read, parsed or validated.
    #[error("{0}")]
    Input(String),
    /// A value out of its allowed range.
    #[error("{origin}: key `{key}` = {value}: {allowed}")]
    InvalidValue { origin: String, key: String, value: String, allowed: String },
    /// The state left the admissible set (non-finite value, density outside its band).
    #[error("numerical failure at step {step} (t = {time:.6e} s): particle {id}: {quantity} = {value:e} ({why}); last good snapshot kept{snapshot}")]
    Numerical { step: u64, time: f64, id: u64, quantity: String, value: f64, why: String, snapshot: String },
    /// SIGINT/SIGTERM: the run stopped after a complete step and wrote a snapshot.
    #[error(
        "interrupted at step {step} (t = {time:.6e} s); state saved in {snapshot} (continue with --restart {snapshot})"
    )]
    Interrupted { step: u64, time: f64, snapshot: String },
    #[error("interrupted: {done} of {total} runs of the sweep finished; sweep.csv in {out} holds them (continue with --resume)")]
    SweepInterrupted { done: usize, total: usize, out: String },
    /// Some runs of a sweep failed (the table and the other runs are written).
    #[error("{failed} of {total} runs of the sweep did not complete: {which}")]
    SweepFailed { failed: usize, total: usize, which: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: HDF5: {source}")]
    Hdf5 { path: PathBuf, source: hdf5::Error },
}

impl Error {
    /// Process exit code: 2 invalid input, 3 numerical failure, 130 interrupted, 1 anything else.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) | Error::InvalidValue { .. } => 2,
            Error::Numerical { .. } => 3,
            Error::Interrupted { .. } | Error::SweepInterrupted { .. } => 130,
            _ => 1,
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
