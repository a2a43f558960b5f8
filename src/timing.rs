//! Per-phase wall-clock timers (a handful of `Instant::now()` calls per right-hand side).

use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Neighbours,
    Gradients,
    Fluxes,
    Integration,
    Diagnostics,
    Output,
    /// IIPS outer loop outside assembly and solve: neighbour updates, ∇C, trust region, polish.
    Iips,
    IipsAssemble,
    IipsSolve,
    Acs,
    Mls,
}

impl Phase {
    pub const ALL: [Phase; 11] = [
        Phase::Neighbours,
        Phase::Gradients,
        Phase::Fluxes,
        Phase::Integration,
        Phase::Diagnostics,
        Phase::Output,
        Phase::Iips,
        Phase::IipsAssemble,
        Phase::IipsSolve,
        Phase::Acs,
        Phase::Mls,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Phase::Neighbours => "neighbours",
            Phase::Gradients => "gradients",
            Phase::Fluxes => "fluxes",
            Phase::Integration => "integration",
            Phase::Diagnostics => "diagnostics",
            Phase::Output => "output",
            Phase::Iips => "iips",
            Phase::IipsAssemble => "iips_assemble",
            Phase::IipsSolve => "iips_solve",
            Phase::Acs => "acs",
            Phase::Mls => "mls",
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct PhaseTimers {
    acc: [Duration; 11],
}

impl PhaseTimers {
    #[inline]
    pub fn start(&self) -> Instant {
        Instant::now()
    }
    #[inline]
    pub fn stop(&mut self, phase: Phase, t: Instant) {
        self.acc[phase as usize] += t.elapsed();
    }
    pub fn seconds(&self, phase: Phase) -> f64 {
        self.acc[phase as usize].as_secs_f64()
    }
    pub fn merge(&mut self, other: &PhaseTimers) {
        for k in 0..self.acc.len() {
            self.acc[k] += other.acc[k];
        }
    }
    /// Adds (or, with a negative value, removes) seconds from a phase.
    pub fn add_seconds(&mut self, phase: Phase, s: f64) {
        let d = &mut self.acc[phase as usize];
        if s >= 0.0 {
            *d += Duration::from_secs_f64(s);
        } else {
            *d = d.saturating_sub(Duration::from_secs_f64(-s));
        }
    }
    /// Seconds added to `phases` since `before` (a clone taken earlier).
    pub fn since(&self, before: &PhaseTimers, phases: &[Phase]) -> f64 {
        phases.iter().map(|&p| self.seconds(p) - before.seconds(p)).sum()
    }
    /// Moves what `phases` gained since `before` out of them (the caller books it elsewhere):
    /// for a span timed by an outer phase that already contains it.
    pub fn take_since(&mut self, before: &PhaseTimers, phases: &[Phase]) {
        for &p in phases {
            self.add_seconds(p, -self.since(before, &[p]));
        }
    }
}
