//! Prescribed rigid translations of wall sets (method.md §10.2, §11.2): velocity, acceleration
//! and the exact displacement since t = 0, so that wall particles are placed exactly after each
//! step instead of accumulating the integrator's error.

use crate::Vec2;

/// A rigid translation law.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    Fixed,
    Constant(Vec2),
    /// SPHERIC benchmark 6 start-up, scaled to the velocity `u` along the unit vector `dir`.
    Spheric6 {
        dir: Vec2,
        u: f64,
    },
    Table(VelocityTable),
}

/// SPHERIC test 6 acceleration fitted to its `Motion.dat` (method.md §11.2):
/// a(t) = A_PEAK exp(−(t − B)²/(2C²)); the fit's constant −2.556e−8 m/s² is dropped (it moves the
/// square by 3e−7 m in 5 s) so that a, u and x are exact integrals of one another.
const A_PEAK: f64 = 2.8209512;
const B: f64 = 0.525652151;
const C: f64 = 0.14142151;

impl Motion {
    pub fn velocity(&self, t: f64) -> Vec2 {
        match self {
            Motion::Fixed => Vec2::zeros(),
            Motion::Constant(v) => *v,
            Motion::Spheric6 { dir, u } => dir * (u * spheric6_u(t)),
            Motion::Table(tab) => tab.velocity(t),
        }
    }

    pub fn acceleration(&self, t: f64) -> Vec2 {
        match self {
            Motion::Fixed | Motion::Constant(_) => Vec2::zeros(),
            Motion::Spheric6 { dir, u } => dir * (u * A_PEAK * (-(t - B).powi(2) / (2.0 * C * C)).exp()),
            Motion::Table(tab) => tab.acceleration(t),
        }
    }

    /// x(t) − x(0).
    pub fn displacement(&self, t: f64) -> Vec2 {
        match self {
            Motion::Fixed => Vec2::zeros(),
            Motion::Constant(v) => v * t,
            Motion::Spheric6 { dir, u } => dir * (u * spheric6_x(t)),
            Motion::Table(tab) => tab.displacement(t),
        }
    }

    /// The direction drag is measured against: the direction of motion of a constant-velocity or
    /// SPHERIC-6 law, +x otherwise.
    pub fn drag_direction(&self) -> Vec2 {
        match self {
            Motion::Spheric6 { dir, .. } => *dir,
            Motion::Constant(v) if v.norm() > 0.0 => v / v.norm(),
            _ => Vec2::new(1.0, 0.0),
        }
    }

    /// A short description for the start-up box.
    pub fn describe(&self) -> String {
        match self {
            Motion::Fixed => "fixed".into(),
            Motion::Constant(v) => format!("constant velocity ({}, {}) m/s", v[0], v[1]),
            Motion::Spheric6 { dir, u } => format!("spheric6 start-up to {u} m/s along ({}, {})", dir[0], dir[1]),
            Motion::Table(t) => {
                format!("velocity table, {} rows over t ∈ [{}, {}] s", t.t.len(), t.t[0], t.t[t.t.len() - 1])
            }
        }
    }

    /// False for a fixed set.
    pub fn is_moving(&self) -> bool {
        !matches!(self, Motion::Fixed)
    }
}

/// u(t) = ½ A [erf((t − B)/(√2 C)) + erf(B/(√2 C))], A = A_PEAK √(2π) C (= 1.000 m/s).
fn spheric6_u(t: f64) -> f64 {
    let s = std::f64::consts::SQRT_2 * C;
    0.5 * amplitude() * (libm::erf((t - B) / s) + libm::erf(B / s))
}

/// x(t) = ∫₀ᵗ u: with z = (τ − B)/s, ∫ erf(z) dτ = s [z erf z + e^{−z²}/√π].
fn spheric6_x(t: f64) -> f64 {
    let s = std::f64::consts::SQRT_2 * C;
    let f = |z: f64| z * libm::erf(z) + (-z * z).exp() / std::f64::consts::PI.sqrt();
    0.5 * amplitude() * (s * (f((t - B) / s) - f(-B / s)) + t * libm::erf(B / s))
}

fn amplitude() -> f64 {
    A_PEAK * (2.0 * std::f64::consts::PI).sqrt() * C
}

/// Velocity samples (t_k, v_k): linear in between, v_0 before t_0 and v_last after the last time.
#[derive(Clone, Debug, PartialEq)]
pub struct VelocityTable {
    t: Vec<f64>,
    v: Vec<Vec2>,
    /// Displacement at t_k from t = 0 (trapezoids: exact for a piecewise-linear velocity).
    x: Vec<Vec2>,
}

impl VelocityTable {
    /// `t` strictly increasing, t_0 ≥ 0, at least one row.
    pub fn new(t: Vec<f64>, v: Vec<Vec2>) -> Result<Self, String> {
        if t.is_empty() || t.len() != v.len() {
            return Err("needs at least one row of t,vx,vy".into());
        }
        if t[0] < 0.0 {
            return Err(format!("times must be ≥ 0 (first is {})", t[0]));
        }
        if let Some(k) = (1..t.len()).find(|&k| t[k].partial_cmp(&t[k - 1]) != Some(std::cmp::Ordering::Greater)) {
            return Err(format!("times must increase strictly (row {}: {} after {})", k + 1, t[k], t[k - 1]));
        }
        let mut x = vec![v[0] * t[0]];
        for k in 1..t.len() {
            x.push(x[k - 1] + (v[k] + v[k - 1]) * (0.5 * (t[k] - t[k - 1])));
        }
        Ok(Self { t, v, x })
    }

    /// Reads `t,vx,vy` rows (CSV; `#` starts a comment line); a first row that does not parse
    /// as numbers is a header.
    pub fn read(path: &std::path::Path) -> Result<Self, String> {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .comment(Some(b'#'))
            .flexible(true)
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let (mut t, mut v) = (Vec::new(), Vec::new());
        for (k, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
            let line = rec.position().map_or(k as u64 + 1, |p| p.line());
            if rec.iter().all(|c| c.is_empty()) {
                continue;
            }
            let nums: Result<Vec<f64>, _> = rec.iter().map(|c| c.parse::<f64>()).collect();
            match nums {
                Ok(n) if n.len() == 3 && n.iter().all(|x| x.is_finite()) => {
                    t.push(n[0]);
                    v.push(Vec2::new(n[1], n[2]));
                }
                _ if k == 0 => continue,
                _ => return Err(format!("{} line {line}: expected three numbers t,vx,vy", path.display())),
            }
        }
        Self::new(t, v)
    }

    /// The segment k with t_k ≤ t < t_{k+1}, or None outside [t_0, t_last).
    fn segment(&self, t: f64) -> Option<usize> {
        if t < self.t[0] || t >= *self.t.last().unwrap() {
            return None;
        }
        Some(self.t.partition_point(|&tk| tk <= t) - 1)
    }

    fn velocity(&self, t: f64) -> Vec2 {
        match self.segment(t) {
            Some(k) => {
                let f = (t - self.t[k]) / (self.t[k + 1] - self.t[k]);
                self.v[k] * (1.0 - f) + self.v[k + 1] * f
            }
            None if t < self.t[0] => self.v[0],
            None => *self.v.last().unwrap(),
        }
    }

    fn acceleration(&self, t: f64) -> Vec2 {
        match self.segment(t) {
            Some(k) => (self.v[k + 1] - self.v[k]) / (self.t[k + 1] - self.t[k]),
            None => Vec2::zeros(),
        }
    }

    fn displacement(&self, t: f64) -> Vec2 {
        match self.segment(t) {
            Some(k) => self.x[k] + (self.v[k] + self.velocity(t)) * (0.5 * (t - self.t[k])),
            None if t < self.t[0] => self.v[0] * t,
            None => {
                let k = self.t.len() - 1;
                self.x[k] + self.v[k] * (t - self.t[k])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The checks of method.md §11.2: u(0.5) = 0.428, u(1) = 0.9995, peak a = 2.82 m/s²,
    /// x(1 s) = 0.474 m, x(5 s) = 4.47 m (three significant figures as printed there).
    #[test]
    fn spheric6_matches_the_benchmark_figures() {
        let m = Motion::Spheric6 { dir: Vec2::new(1.0, 0.0), u: 1.0 };
        assert!((m.velocity(0.5)[0] - 0.428).abs() < 5e-4);
        assert!((m.velocity(1.0)[0] - 0.9995).abs() < 5e-5);
        assert!((m.acceleration(B)[0] - 2.82).abs() < 5e-3);
        assert!((m.displacement(1.0)[0] - 0.474).abs() < 5e-4);
        assert!((m.displacement(5.0)[0] - 4.47).abs() < 5e-3);
        assert!(m.velocity(0.0)[0].abs() < 1e-6);
    }

    /// a = du/dt and u = dx/dt, by central differences (truncation ~1e-8 at ε = 1e-4).
    #[test]
    fn laws_are_consistent_integrals() {
        let tab =
            VelocityTable::new(vec![0.0, 1.0, 2.0], vec![Vec2::zeros(), Vec2::new(1.0, 0.5), Vec2::new(0.5, 0.0)])
                .unwrap();
        for m in [
            Motion::Spheric6 { dir: Vec2::new(0.6, 0.8), u: 2.0 },
            Motion::Table(tab),
            Motion::Constant(Vec2::new(1.0, -2.0)),
        ] {
            for &t in &[0.3, 0.55, 0.9, 1.5, 3.0] {
                let e = 1e-4;
                let du = (m.velocity(t + e) - m.velocity(t - e)) / (2.0 * e);
                let dx = (m.displacement(t + e) - m.displacement(t - e)) / (2.0 * e);
                assert!((du - m.acceleration(t)).norm() < 1e-6, "{m:?} t={t}");
                assert!((dx - m.velocity(t)).norm() < 1e-7, "{m:?} t={t}");
            }
        }
    }

    #[test]
    fn table_rejects_bad_rows() {
        assert!(VelocityTable::new(vec![0.0, 0.0], vec![Vec2::zeros(); 2]).is_err());
        assert!(VelocityTable::new(vec![], vec![]).is_err());
        assert!(VelocityTable::new(vec![-1.0], vec![Vec2::zeros()]).is_err());
    }
}
