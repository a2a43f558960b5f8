//! Exact (iterative) Riemann solver for the Tait fluid, method.md §3.3 — for validation.
//!
//! Solves f_L(p) + f_R(p) + (u_R − u_L) = 0 with
//!   f_K(p) = 2/(γ−1) (c(ρ(p)) − c_K)                       (rarefaction, p ≤ p_K)
//!   f_K(p) = sqrt((p − p_K)(ρ(p) − ρ_K)/(ρ(p) ρ_K))          (shock, p > p_K)
//! and u* = ½(u_L + u_R) + ½(f_R(p*) − f_L(p*)). Newton iterations from the acoustic guess;
//! the derivative is analytic on the rarefaction branch (1/(ρc)) and a central difference on
//! the shock branch.

use super::acoustic::AcousticFull;
use super::{RiemannSolver, Side};
use crate::eos::Tait;

#[derive(Clone, Copy, Debug)]
pub struct ExactTait {
    pub max_iter: usize,
}

impl Default for ExactTait {
    fn default() -> Self {
        Self { max_iter: 30 }
    }
}

#[inline]
fn f_k(p: f64, s: &Side, eos: &Tait) -> f64 {
    let rho = eos.density(p);
    if p <= s.p {
        2.0 / (eos.gamma - 1.0) * (eos.sound_speed(rho) - s.c)
    } else {
        ((p - s.p) * (rho - s.rho) / (rho * s.rho)).max(0.0).sqrt()
    }
}

#[inline]
fn df_k(p: f64, s: &Side, eos: &Tait) -> f64 {
    if p <= s.p {
        let rho = eos.density(p);
        1.0 / (rho * eos.sound_speed(rho))
    } else {
        let d = 1e-7 * (p - s.p).abs().max(1e-6 * eos.rho0 * eos.c0 * eos.c0);
        (f_k(p + d, s, eos) - f_k((p - d).max(s.p), s, eos)) / (p + d - (p - d).max(s.p))
    }
}

impl RiemannSolver for ExactTait {
    fn star(&self, l: &Side, r: &Side, eos: &Tait) -> (f64, f64) {
        let (_, mut p) = AcousticFull.star(l, r, eos);
        let scale = eos.rho0 * eos.c0 * eos.c0;
        // Cavitation floor: ρ(p) clamps below this pressure.
        let p_min = eos.p0 - scale + 1e-9 * scale;
        for _ in 0..self.max_iter {
            let g = f_k(p, l, eos) + f_k(p, r, eos) + (r.u - l.u);
            let dg = df_k(p, l, eos) + df_k(p, r, eos);
            let step = g / dg;
            p = (p - step).max(p_min);
            if step.abs() < 1e-13 * scale {
                break;
            }
        }
        let us = 0.5 * (l.u + r.u) + 0.5 * (f_k(p, r, eos) - f_k(p, l, eos));
        (us, p)
    }
}
