//! The impinging jet's plate pressure (method.md §11.3): p/(ρU²) on the plate y = 0 at points
//! x/H ∈ [−5, 5] every H/8, each a Shepard average of the fluid pressure over the kernel support,
//! p(x_k) = Σ_j p_j W_kj ω_j / Σ_j W_kj ω_j (fluid rows only; the plate's dummy particles carry
//! an extrapolated pressure, not an independent one). The stagnation value p(0)/(ρU²) is logged
//! every step (stagnation.csv); the profile is averaged in time over the window tU/L ∈ [t0, t1]
//! (plate_pressure.csv, beside Taylor's solution (S-17)).

use crate::case::jet::Jet;
use crate::case::taylor_jet;
use crate::kernel::{Kernel, WendlandC2};
use crate::Vec2;

/// One row of stagnation.csv: P(0)/ρU² at every step.
#[derive(serde::Serialize, Clone, Copy, Debug, Default)]
pub struct StagnationRow {
    pub step: u64,
    pub t: f64,
    pub t_u_over_l: f64,
    pub p_over_rho_u2: f64,
}
impl crate::output::CsvRow for StagnationRow {
    const HEADER: &'static [&'static str] = &["step", "t", "t_u_over_l", "p_over_rho_u2"];
}

/// One row of plate_pressure.csv: the time-averaged p/ρU² at x/H, Taylor's value and the error.
#[derive(serde::Serialize, Clone, Copy, Debug, Default)]
pub struct PlateRow {
    pub x_over_h: f64,
    pub x_over_l: f64,
    pub p_over_rho_u2: f64,
    pub taylor: f64,
    pub error_percent: f64,
}
impl crate::output::CsvRow for PlateRow {
    const HEADER: &'static [&'static str] = &["x_over_h", "x_over_l", "p_over_rho_u2", "taylor", "error_percent"];
}

/// A fluid particle within a support of the plate, as the probes read it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearPlate {
    pub id: u64,
    pub x: Vec2,
    pub p: f64,
    pub vol: f64,
}

impl NearPlate {
    /// As words for a message between ranks.
    pub fn words(&self) -> [u64; 5] {
        [self.id, self.x[0].to_bits(), self.x[1].to_bits(), self.p.to_bits(), self.vol.to_bits()]
    }

    /// The inverse of [`NearPlate::words`].
    pub fn from_words(w: &[u64]) -> Self {
        let f = |k: usize| f64::from_bits(w[k]);
        NearPlate { id: w[0], x: Vec2::new(f(1), f(2)), p: f(3), vol: f(4) }
    }
}

/// Points per H: every H/8, so every x/L = 0.025 when L = 5H.
const PER_H: i64 = 8;
/// The profile reaches ±5H.
const REACH: i64 = 5;

#[derive(Clone, Debug)]
pub struct PlateProbe {
    pub x_over_h: Vec<f64>,
    half_width: f64,
    l_ref: f64,
    velocity: f64,
    /// ρ0 U².
    scale: f64,
    /// The averaging window [s].
    window: [f64; 2],
    sum: Vec<f64>,
    weight: f64,
}

impl PlateProbe {
    pub fn new(jet: &Jet, rho0: f64) -> Self {
        let x_over_h = (-REACH * PER_H..=REACH * PER_H).map(|k| k as f64 / PER_H as f64).collect::<Vec<_>>();
        let n = x_over_h.len();
        let tl = jet.l_ref / jet.velocity;
        Self {
            x_over_h,
            half_width: jet.half_width,
            l_ref: jet.l_ref,
            velocity: jet.velocity,
            scale: rho0 * jet.velocity * jet.velocity,
            window: [jet.window[0] * tl, jet.window[1] * tl],
            sum: vec![0.0; n],
            weight: 0.0,
        }
    }

    /// tU/L of time t.
    pub fn t_over_tl(&self, t: f64) -> f64 {
        t * self.velocity / self.l_ref
    }

    /// The fluid rows `x[..n]` that are `mine` within a support of the plate, with what the
    /// probes read of them ([`PlateProbe::sample`]).
    pub fn near(
        &self,
        (x, p, vol, id): (&[Vec2], &[f64], &[f64], &[u64]),
        n: usize,
        mine: &dyn Fn(usize) -> bool,
        kernel: &WendlandC2,
    ) -> Vec<NearPlate> {
        let r = kernel.support();
        (0..n)
            .filter(|&j| x[j][1] < r && mine(j))
            .map(|j| NearPlate { id: id[j], x: x[j], p: p[j], vol: vol[j] })
            .collect()
    }

    /// p/(ρ0U²) at every probe point from the fluid near the plate ([`PlateProbe::near`]),
    /// summed in id order: the same sums whether the rows came from one process or from many.
    pub fn sample(&self, near: &mut [NearPlate], kernel: &WendlandC2) -> Vec<f64> {
        near.sort_by_key(|q| q.id);
        let r = kernel.support();
        self.x_over_h
            .iter()
            .map(|&xh| {
                let xk = Vec2::new(xh * self.half_width, 0.0);
                let (mut num, mut den) = (0.0, 0.0);
                for q in near.iter() {
                    let d = (q.x - xk).norm();
                    if d < r {
                        let w = kernel.w(d) * q.vol;
                        num += q.p * w;
                        den += w;
                    }
                }
                if den > 0.0 {
                    num / den / self.scale
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Index of x = 0.
    pub fn stagnation_index(&self) -> usize {
        self.x_over_h.len() / 2
    }

    /// Adds a sample of the state at time t, reached by a step of dt, if t lies in the window
    /// (a time-weighted average over (t0, t1]).
    pub fn accumulate(&mut self, t: f64, dt: f64, values: &[f64]) {
        let [t0, t1] = self.window;
        let eps = 1e-12 * t1;
        if t > t0 + eps && t <= t1 + eps && dt > 0.0 {
            for (s, v) in self.sum.iter_mut().zip(values) {
                *s += v * dt;
            }
            self.weight += dt;
        }
    }

    /// The time-averaged profile, once the window has been sampled.
    pub fn mean(&self) -> Option<Vec<f64>> {
        (self.weight > 0.0).then(|| self.sum.iter().map(|s| s / self.weight).collect())
    }

    /// The rows of plate_pressure.csv (see [`PlateRow`]), once the window has been sampled.
    pub fn rows(&self) -> Option<Vec<PlateRow>> {
        let mean = self.mean()?;
        Some(
            self.x_over_h
                .iter()
                .zip(&mean)
                .map(|(&x_over_h, &p)| {
                    let taylor = taylor_jet::pressure(x_over_h);
                    PlateRow {
                        x_over_h,
                        x_over_l: x_over_h * self.half_width / self.l_ref,
                        p_over_rho_u2: p,
                        taylor,
                        error_percent: 100.0 * (p - taylor) / taylor,
                    }
                })
                .collect(),
        )
    }
}
