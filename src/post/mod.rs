//! Post-processing of finished runs and sweeps, from their files alone (summary.json, the CSV
//! logs, the snapshots): the sweep table, the figures, the readable reports. Nothing here runs a
//! simulation; [`crate::sweep`] runs them and uses this.

pub mod plot;
pub mod report;
pub mod table;
