//! Explicit Runge–Kutta schemes on U = (x, ω, m, q) and the CFL time step (method.md §6).

use crate::particles::{Aux, Rates, State};
use crate::semidiscretization::SemiDiscretization;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Shu–Osher SSP-RK3 (default).
    SspRk3,
    /// Heun's RK2 (SSP-RK2).
    Rk2,
    /// Classical RK4.
    Rk4,
}

impl Integrator {
    pub fn name(self) -> &'static str {
        match self {
            Integrator::SspRk3 => "ssp-rk3",
            Integrator::Rk2 => "rk2",
            Integrator::Rk4 => "rk4",
        }
    }
    /// Default acoustic Courant number C_a of (S-10).
    pub fn default_cfl(self) -> f64 {
        match self {
            Integrator::Rk2 => 0.25,
            _ => 0.4,
        }
    }
    pub fn stages(self) -> usize {
        match self {
            Integrator::SspRk3 => 3,
            Integrator::Rk2 => 2,
            Integrator::Rk4 => 4,
        }
    }
}

/// Scratch states reused between steps.
#[derive(Default)]
pub struct RkWorkspace {
    u1: State,
    u2: State,
    k: Rates,
    acc: Rates,
}

/// Δt of (S-10): min(C_a min_i h/(c_i + |v_i − v0_i|), 0.125 h²/ν, 0.25 sqrt(h/max|a_i|)), with
/// a_i = (dq/dt)_i/m_i from the rates of the current state; and the particle whose own bound
/// (acoustic or acceleration) is the smallest, for the guard's messages.
/// Only the rows `rows` count (the fluid rows; a rank's own).
pub fn stable_dt(
    cfl: f64,
    h: f64,
    nu: f64,
    aux: &Aux,
    k0: &Rates,
    u0: &State,
    rows: impl Iterator<Item = usize>,
) -> (f64, usize) {
    let (mut dt_p, mut limiting) = (f64::INFINITY, 0);
    for i in rows {
        let s = aux.c[i] + (aux.vel[i] - aux.v0[i]).norm();
        let a = (k0.mom[i] / u0.mass[i]).norm();
        let bound = (cfl * (h / s)).min(0.25 * (h / a).sqrt());
        if bound < dt_p {
            dt_p = bound;
            limiting = i;
        }
    }
    let dt = if nu > 0.0 { dt_p.min(0.125 * h * h / nu) } else { dt_p };
    (dt, limiting)
}

/// Advances `u` from time `t` by one step of size `dt`. `k0` must hold L(u) (evaluated by the
/// caller, which also needed it for the time step and the diagnostics). Each stage is evaluated
/// at its own time (the wall motion laws depend on it). Positions are not wrapped here.
///
/// `between` sees every stage state just before it is evaluated (a rank of a decomposed run
/// takes its halo rows' stage state from their owners there, crate::distributed); the state
/// the step ends with is not passed to it.
#[allow(clippy::too_many_arguments)]
pub fn step(
    integrator: Integrator,
    rhs: &mut SemiDiscretization,
    u: &mut State,
    k0: &Rates,
    t: f64,
    dt: f64,
    ws: &mut RkWorkspace,
    between: &mut dyn FnMut(&mut State),
) {
    let RkWorkspace { u1, u2, k, acc } = ws;
    let mut eval = |c: f64, s: &mut State, k: &mut Rates| {
        between(s);
        rhs.t = t + c * dt;
        rhs.evaluate(s, k);
    };
    match integrator {
        Integrator::SspRk3 => {
            u1.combine(0.0, u, 1.0, u, dt, k0); // U1 = U + dt L(U), at t + dt
            eval(1.0, u1, k);
            u2.combine(0.75, u, 0.25, u1, dt, k); // at t + dt/2
            eval(0.5, u2, k);
            let u0 = std::mem::take(u);
            u.combine(1.0 / 3.0, &u0, 2.0 / 3.0, u2, dt, k);
        }
        Integrator::Rk2 => {
            u1.combine(0.0, u, 1.0, u, dt, k0);
            eval(1.0, u1, k);
            let u0 = std::mem::take(u);
            u.combine(0.5, &u0, 0.5, u1, dt, k);
        }
        Integrator::Rk4 => {
            acc.assign_scaled(1.0 / 6.0, k0);
            u1.combine(0.0, u, 1.0, u, 0.5 * dt, k0);
            eval(0.5, u1, k);
            acc.add_scaled(1.0 / 3.0, k);
            u2.combine(0.0, u, 1.0, u, 0.5 * dt, k);
            eval(0.5, u2, k);
            acc.add_scaled(1.0 / 3.0, k);
            u1.combine(0.0, u, 1.0, u, dt, k);
            eval(1.0, u1, k);
            acc.add_scaled(1.0 / 6.0, k);
            let u0 = std::mem::take(u);
            u.combine(0.0, &u0, 1.0, &u0, dt, acc);
        }
    }
}
