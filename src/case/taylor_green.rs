//! The bi-periodic Taylor–Green vortex (method.md §11.1, (S-16) with the paper's signs corrected).
//! The same field serves as the initial condition and as the exact solution for the error norms.

use crate::geometry::Domain;
use crate::particles::{Fluid, State};
use crate::rng::SplitMix64;
use crate::shifting::exact_sum::ExactSum;
use crate::Vec2;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug)]
pub struct TaylorGreen {
    /// Box side L [m].
    pub length: f64,
    /// Velocity scale U [m/s].
    pub velocity: f64,
    /// Kinematic viscosity ν [m²/s].
    pub nu: f64,
    /// Reference density ρ0 [kg/m³].
    pub rho0: f64,
}

impl TaylorGreen {
    /// The initial particles (method.md §2.2): a lattice of spacing Δ over the box, each point
    /// jittered uniformly by ±perturbation·Δ per axis (SplitMix64 from `seed`), ω = Δ², ρ from the
    /// exact pressure through the EOS, m = ρω, q = m v. Ids are row indices.
    pub fn particles(&self, dx: f64, perturbation: f64, seed: u64, eos: &crate::eos::Tait, dom: &Domain) -> Fluid {
        let n = (self.length / dx).round() as usize;
        let mut rng = SplitMix64(seed);
        let mut st = State::default();
        for j in 0..n {
            for i in 0..n {
                let mut x = Vec2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
                if perturbation > 0.0 {
                    x += Vec2::new(rng.uniform_pm1(), rng.uniform_pm1()) * (perturbation * dx);
                    x = dom.wrap(x);
                }
                let (v, p) = self.field(x, 0.0);
                let rho = eos.density(p);
                let vol = dx * dx;
                st.x.push(x);
                st.vol.push(vol);
                st.mass.push(rho * vol);
                st.mom.push(v * (rho * vol));
            }
        }
        let id = (0..st.len() as u64).collect();
        Fluid { state: st, id }
    }

    /// Velocity and pressure at x, t (S-16):
    /// u = −U e^{−8π²νt/L²} cos(2πx/L) sin(2πy/L), v = +U e^{…} sin(2πx/L) cos(2πy/L),
    /// p = −(ρ0U²/4) e^{−16π²νt/L²} [cos(4πx/L) + cos(4πy/L)].
    pub fn field(&self, x: Vec2, t: f64) -> (Vec2, f64) {
        let k = 2.0 * PI / self.length;
        let e = (-2.0 * k * k * self.nu * t).exp();
        let (sx, cx) = (k * x[0]).sin_cos();
        let (sy, cy) = (k * x[1]).sin_cos();
        let u = Vec2::new(-self.velocity * e * cx * sy, self.velocity * e * sx * cy);
        let p = -(self.rho0 * self.velocity * self.velocity / 4.0)
            * e
            * e
            * ((2.0 * k * x[0]).cos() + (2.0 * k * x[1]).cos());
        (u, p)
    }
}

/// Error norms of v_x against the exact field (§11.1, ambiguity A14: both reported).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct ErrorNorms {
    /// sqrt(Σ ω (v_x − u)² / Σ ω).
    pub l2_vx: f64,
    /// l2_vx / sqrt(Σ ω u² / Σ ω).
    pub l2_vx_rel: f64,
    /// max |v_x − u|.
    pub linf_vx: f64,
}

impl TaylorGreen {
    /// Adds a particle at `x` of volume `vol` and velocity v_x = `vx` at time `t` to the sums
    /// of the error norms, (Σ ω (v_x − u)², Σ ω u², Σ ω); returns |v_x − u|.
    pub fn add_error_terms(&self, x: Vec2, vol: f64, vx: f64, t: f64, sums: &mut [ExactSum]) -> f64 {
        let (u, _) = self.field(x, t);
        let d = vx - u[0];
        sums[0].add(vol * d * d);
        sums[1].add(vol * u[0] * u[0]);
        sums[2].add(vol);
        d.abs()
    }
}

impl ErrorNorms {
    /// The norms from the sums of [`TaylorGreen::add_error_terms`] and the largest |v_x − u|.
    pub fn of(sums: &[ExactSum], linf: f64) -> Self {
        let (se, su, sw) = (sums[0].value(), sums[1].value(), sums[2].value());
        let l2 = (se / sw).sqrt();
        ErrorNorms { l2_vx: l2, l2_vx_rel: l2 / (su / sw).sqrt(), linf_vx: linf }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    /// The corrected field is divergence-free and its pressure is lowest at the vortex centres.
    #[test]
    fn divergence_free_and_pressure_sign() {
        let tg = TaylorGreen { length: 1.0, velocity: 1.0, nu: 0.01, rho0: 1.0 };
        let e = 1e-6;
        for &(x, y) in &[(0.1, 0.3), (0.77, 0.41), (0.5, 0.9)] {
            let d = |dx: f64, dy: f64| tg.field(Vec2::new(x + dx, y + dy), 0.3).0;
            let div = (d(e, 0.0)[0] - d(-e, 0.0)[0] + d(0.0, e)[1] - d(0.0, -e)[1]) / (2.0 * e);
            assert!(div.abs() < 1e-8);
        }
        // vortex centres (extrema of ψ = cos 2πx cos 2πy / 2π) at (0, 0) and (L/2, L/2):
        // pressure −ρU²/2, the minimum; stagnation point (L/4, L/4): +ρU²/2.
        for c in [Vec2::new(0.0, 0.0), Vec2::new(0.5, 0.5)] {
            let (u, pc) = tg.field(c, 0.0);
            assert!((pc + 0.5).abs() < 1e-12 && u.norm() < 1e-12);
        }
        let (_, ps) = tg.field(Vec2::new(0.25, 0.25), 0.0);
        assert!((ps - 0.5).abs() < 1e-12);
    }
}
