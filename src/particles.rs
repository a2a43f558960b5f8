//! Struct-of-arrays particle state (method.md §2.1).
//!
//! The integrated state of a particle is (x, ω, m, q); ρ = m/ω, v = q/m and p = p(ρ) are
//! derived, with the other per-particle fields of an evaluation, in [`Aux`]. One state holds
//! every row: the fluid, then the inlet buffer, then the walls and bodies; [`RowLayout`] says
//! where each part starts.

use crate::{Mat2, Vec2};

/// The integrated state U = (x, ω, m, q) advanced by the Runge–Kutta schemes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct State {
    pub x: Vec<Vec2>,
    pub vol: Vec<f64>,
    pub mass: Vec<f64>,
    pub mom: Vec<Vec2>,
}

/// dU/dt = L(U): (v0, dω/dt, dm/dt, dq/dt), (S-5a)–(S-5d).
#[derive(Clone, Debug, Default)]
pub struct Rates {
    pub x: Vec<Vec2>,
    pub vol: Vec<f64>,
    pub mass: Vec<f64>,
    pub mom: Vec<Vec2>,
}

impl State {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn density(&self, i: usize) -> f64 {
        self.mass[i] / self.vol[i]
    }
    pub fn velocity(&self, i: usize) -> Vec2 {
        self.mom[i] / self.mass[i]
    }

    /// self = a·A + b·(B + c·K): the one update every Runge–Kutta stage is written in.
    pub fn combine(&mut self, a: f64, sa: &State, b: f64, sb: &State, c: f64, k: &Rates) {
        use rayon::prelude::*;
        let n = sa.len();
        self.x.resize(n, Vec2::zeros());
        self.vol.resize(n, 0.0);
        self.mass.resize(n, 0.0);
        self.mom.resize(n, Vec2::zeros());
        self.x.par_iter_mut().enumerate().for_each(|(i, o)| *o = sa.x[i] * a + (sb.x[i] + k.x[i] * c) * b);
        self.vol.par_iter_mut().enumerate().for_each(|(i, o)| *o = a * sa.vol[i] + b * (sb.vol[i] + c * k.vol[i]));
        self.mass.par_iter_mut().enumerate().for_each(|(i, o)| *o = a * sa.mass[i] + b * (sb.mass[i] + c * k.mass[i]));
        self.mom.par_iter_mut().enumerate().for_each(|(i, o)| *o = sa.mom[i] * a + (sb.mom[i] + k.mom[i] * c) * b);
    }
}

impl Rates {
    pub fn resize(&mut self, n: usize) {
        self.x.resize(n, Vec2::zeros());
        self.vol.resize(n, 0.0);
        self.mass.resize(n, 0.0);
        self.mom.resize(n, Vec2::zeros());
    }
    /// self += w·k (accumulates the RK4 average).
    pub fn add_scaled(&mut self, w: f64, k: &Rates) {
        for i in 0..self.x.len() {
            self.x[i] += k.x[i] * w;
            self.vol[i] += w * k.vol[i];
            self.mass[i] += w * k.mass[i];
            self.mom[i] += k.mom[i] * w;
        }
    }
    pub fn assign_scaled(&mut self, w: f64, k: &Rates) {
        self.resize(k.x.len());
        for i in 0..self.x.len() {
            self.x[i] = k.x[i] * w;
            self.vol[i] = w * k.vol[i];
            self.mass[i] = w * k.mass[i];
            self.mom[i] = k.mom[i] * w;
        }
    }
}

/// Which rows of the state are what: free fluid `0..n_free`, the inlet buffer
/// `n_free..n_fluid`, walls and bodies `n_fluid..n`. Owned by the right-hand side
/// ([`crate::semidiscretization::SemiDiscretization::layout`]); a re-layout (the open
/// boundaries', a restart's) replaces it there, once, and every stage reads it from there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct RowLayout {
    pub n_free: usize,
    pub n_fluid: usize,
    pub n: usize,
}

impl RowLayout {
    /// `n` rows, all free fluid (the periodic cases).
    pub fn fluid(n: usize) -> Self {
        Self { n_free: n, n_fluid: n, n }
    }
    /// `n_fluid` fluid rows followed by `n_walls` wall rows, no buffer.
    pub fn with_walls(n_fluid: usize, n_walls: usize) -> Self {
        Self { n_free: n_fluid, n_fluid, n: n_fluid + n_walls }
    }
    pub fn free(&self) -> std::ops::Range<usize> {
        0..self.n_free
    }
    pub fn buffer(&self) -> std::ops::Range<usize> {
        self.n_free..self.n_fluid
    }
    pub fn walls(&self) -> std::ops::Range<usize> {
        self.n_fluid..self.n
    }
}

/// The particle set: its state and stable particle ids.
#[derive(Clone, Debug, Default)]
pub struct Fluid {
    pub state: State,
    pub id: Vec<u64>,
}

impl Fluid {
    /// The rows `rows` of this set, in that order.
    pub fn select(&self, rows: &[usize]) -> Fluid {
        let s = &self.state;
        Fluid {
            state: State {
                x: rows.iter().map(|&i| s.x[i]).collect(),
                vol: rows.iter().map(|&i| s.vol[i]).collect(),
                mass: rows.iter().map(|&i| s.mass[i]).collect(),
                mom: rows.iter().map(|&i| s.mom[i]).collect(),
            },
            id: rows.iter().map(|&i| self.id[i]).collect(),
        }
    }

    /// Appends the rows of `other`, in its order.
    pub fn extend(&mut self, other: Fluid) {
        let (s, o) = (&mut self.state, other.state);
        s.x.extend(o.x);
        s.vol.extend(o.vol);
        s.mass.extend(o.mass);
        s.mom.extend(o.mom);
        self.id.extend(other.id);
    }
}

/// Per-particle quantities derived during an evaluation; valid for the state last evaluated.
#[derive(Clone, Debug, Default)]
pub struct Aux {
    pub rho: Vec<f64>,
    pub vel: Vec<Vec2>,
    pub p: Vec<f64>,
    pub c: Vec<f64>,
    /// ∇C_i = Σ_j ω_j ∇W_ij (eq. 6).
    pub grad_c: Vec<Vec2>,
    pub grad_rho: Vec<Vec2>,
    /// ∇v_i, entry (a, b) = ∂v_a/∂x_b.
    pub grad_v: Vec<Mat2>,
    pub v0: Vec<Vec2>,
    /// Free-surface flags ([`crate::free_surface`]), when detection is on.
    pub surface: Vec<u8>,
    /// C_i = Σ_j ω_j W_ij (with j = i), when free-surface detection is on.
    pub kernel_sum: Vec<f64>,
    /// The detection's buffer of F₀'s flags.
    pub surface_scratch: Vec<u8>,
    /// c_i of `viscosity.second_moment_correction` (1 on wall rows); empty when it is off.
    pub visc_scale: Vec<f64>,
}
