//! Solid walls and rigid bodies as dummy-particle layers (method.md §10.2, §8.6, §9.1).
//!
//! Wall particles are stored after the fluid in the same [`State`](crate::particles::State):
//! rows `0..n_fluid` are fluid, rows `n_fluid..` walls ([`crate::particles::RowLayout`]). They are neighbours of the fluid like any
//! particle (∇C, gradients, the IIPS diagonal) but are never integrated as fluid: they move with
//! their set's prescribed velocity and carry, at each evaluation, the ghost values of Adami, Hu &
//! Adams (2012):
//!
//! ```text
//! p_w = [Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f (x_w − x_f) W_wf] / Σ_f W_wf,   ρ_w = ρ(p_w)
//! ṽ_w = Σ_f v_f W_wf / Σ_f W_wf,   v_w^ghost = 2 v_w − ṽ_w      (no-slip, viscous term only)
//! ```
//!
//! A fluid–wall pair exchanges no mass; its momentum is the mirrored acoustic Riemann pressure
//! p* = ½(p_i + p_w) + Z̄ (v_i·n − v_w·n) (first order) plus the viscous term with v_j = v_w^ghost,
//! and its volume term ω_iω_w (v_w − v0_i)·∇W_iw. The force on a body is minus the sum of its
//! pairs' momentum contributions to the fluid.
//!
//! Wall set 0 is the tank (fixed); set k ≥ 1 is body k − 1.

use crate::eos::Tait;
use crate::kernel::{Kernel, WendlandC2};
use crate::motion::Motion;
use crate::neighbors::NeighborList;
use crate::pairs::PairGeometry;
use crate::particles::Aux;
use crate::physics::Viscosity;
use crate::shifting::exact_sum::ExactSum;
use crate::Vec2;
use rayon::prelude::*;

/// Least distance, in Δ, that an IIPS displacement may leave between a fluid particle and a wall
/// particle (see [`Walls::clip_shift`]).
pub const MIN_WALL_GAP: f64 = 0.5;

/// One rigid set of wall particles.
#[derive(Clone, Debug)]
pub struct WallSet {
    pub name: String,
    pub motion: Motion,
    /// For bodies: the rectangle (centre at t = 0, half-size), which no fluid particle may enter.
    pub rect: Option<(Vec2, Vec2)>,
    /// C_D = F_x/(½ρ0U²L): U and L.
    pub u_ref: f64,
    pub l_ref: f64,
}

/// The tank interior the fluid must stay in: [lo, hi] on the sides that have a wall.
#[derive(Clone, Copy, Debug)]
pub struct TankBounds {
    pub lo: Vec2,
    pub hi: Vec2,
    /// left, right, bottom, top
    pub walled: [bool; 4],
}

/// All wall particles of a case.
#[derive(Clone, Debug)]
pub struct Walls {
    /// Wall set of wall particle k (row `layout.n_fluid + k`: the walls are the last rows of
    /// the state, see [`crate::particles::RowLayout`]).
    pub set_of: Vec<u16>,
    /// Position of wall particle k at t = 0.
    pub x0: Vec<Vec2>,
    pub sets: Vec<WallSet>,
    pub tank: Option<TankBounds>,
    /// Depth beyond a wall surface or inside a body that counts as a crossing: 0.25Δ, half way
    /// from the surface to the first layer of wall particles. The dummy-particle surface is
    /// resolved to O(Δ): at Δ/L = 0.05 a particle sliding round the front corner of the moving
    /// square sat 0.1Δ inside its face (IIPS-MLS, t = 4.85 s) and 0.01Δ inside its corner point
    /// (t = 1.97 s), pushed back out by the wall pressure at the next steps.
    pub tolerance: f64,
    /// (velocity, acceleration) of each set at the time of the last [`Walls::set_time`].
    kin: Vec<(Vec2, Vec2)>,
}

/// The momentum a fluid–wall pair gives the fluid particle, split as forces.csv reports it, and
/// its volume term.
#[derive(Clone, Copy, Debug)]
pub struct WallPair {
    /// ω_iω_w 2 p* ∇W_iw: leaves the fluid particle (dq_i/dt −= pressure).
    pub pressure: Vec2,
    /// Viscous force on the fluid particle (dq_i/dt += viscous).
    pub viscous: Vec2,
    /// ω_iω_w (v_w − v0_i)·∇W_iw, added to dω_i/dt.
    pub vol: f64,
}

/// Force of the fluid on one wall set.
#[derive(Clone, Copy, Debug, Default)]
pub struct SetForce {
    pub pressure: Vec2,
    pub viscous: Vec2,
}

impl SetForce {
    pub fn total(&self) -> Vec2 {
        self.pressure + self.viscous
    }
}

impl Walls {
    pub fn new(set_of: Vec<u16>, x0: Vec<Vec2>, sets: Vec<WallSet>, tank: Option<TankBounds>, dx: f64) -> Self {
        let kin = vec![(Vec2::zeros(), Vec2::zeros()); sets.len()];
        let mut w = Self { set_of, x0, sets, tank, tolerance: 0.25 * dx, kin };
        w.set_time(0.0);
        w
    }

    pub fn len(&self) -> usize {
        self.x0.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x0.is_empty()
    }

    /// Evaluates every set's velocity and acceleration at time t.
    pub fn set_time(&mut self, t: f64) {
        for (k, s) in self.sets.iter().enumerate() {
            self.kin[k] = (s.motion.velocity(t), s.motion.acceleration(t));
        }
    }

    /// Velocity of wall particle k at the last set time.
    #[inline]
    pub fn velocity(&self, k: usize) -> Vec2 {
        self.kin[self.set_of[k] as usize].0
    }

    /// Places the wall rows `x_walls` (the state's rows `layout.walls()`) exactly where their
    /// motion law puts them at time t.
    pub fn place(&self, t: f64, x_walls: &mut [Vec2]) {
        debug_assert_eq!(x_walls.len(), self.len());
        let disp: Vec<Vec2> = self.sets.iter().map(|s| s.motion.displacement(t)).collect();
        for (k, xw) in x_walls.iter_mut().enumerate() {
            *xw = self.x0[k] + disp[self.set_of[k] as usize];
        }
    }

    /// True if some set moves (the neighbour list then changes with the walls).
    pub fn any_moving(&self) -> bool {
        self.sets.iter().any(|s| s.motion.is_moving())
    }

    /// Ghost values of every wall row (the formulas of the module doc), from the fluid values
    /// already in `aux`; sets `aux.v0` of wall rows to their wall velocity. The wall rows
    /// start at `nf`.
    #[allow(clippy::too_many_arguments)]
    pub fn ghost_values(
        &self,
        nf: usize,
        nl: &NeighborList,
        geo: &PairGeometry,
        kernel: &WendlandC2,
        eos: &Tait,
        gravity: Option<Vec2>,
        aux: &mut Aux,
    ) {
        debug_assert_eq!(nf + self.len(), aux.rho.len());
        let g = gravity.unwrap_or_else(Vec2::zeros);
        let (rho_f, rho_w) = aux.rho.split_at_mut(nf);
        let (vel_f, vel_w) = aux.vel.split_at_mut(nf);
        let (p_f, p_w) = aux.p.split_at_mut(nf);
        let c_w = &mut aux.c[nf..];
        let (rho_f, vel_f, p_f) = (&*rho_f, &*vel_f, &*p_f);
        p_w.par_iter_mut()
            .zip(rho_w.par_iter_mut())
            .zip(vel_w.par_iter_mut().zip(c_w.par_iter_mut()))
            .enumerate()
            .for_each(|(k, ((pw, rw), (vw, cw)))| {
                let row = nf + k;
                let (v_wall, a_wall) = self.kin[self.set_of[k] as usize];
                let (mut sw, mut sp, mut sr, mut sv) = (0.0, 0.0, Vec2::zeros(), Vec2::zeros());
                for e in nl.row(row) {
                    let f = nl.col[e] as usize;
                    if f >= nf {
                        continue;
                    }
                    let p = nl.pair_of[e] as usize;
                    let w = kernel.w(geo.r[p]);
                    // sign·x_ij is x_row − x_col = x_w − x_f
                    let x_wf = geo.x[p] * nl.sign_of(row, e);
                    sw += w;
                    sp += p_f[f] * w;
                    sr += x_wf * (rho_f[f] * w);
                    sv += vel_f[f] * w;
                }
                if sw > 0.0 {
                    *pw = (sp + (g - a_wall).dot(&sr)) / sw;
                    *vw = v_wall * 2.0 - sv / sw;
                } else {
                    *pw = eos.p0;
                    *vw = v_wall;
                }
                *rw = eos.density(*pw);
                *cw = eos.sound_speed(*rw);
            });
        aux.v0.resize(aux.rho.len(), Vec2::zeros());
        for k in 0..self.len() {
            aux.v0[nf + k] = self.velocity(k);
        }
    }

    /// The fluid–wall pair (i fluid, w wall) of §10.2; `x_iw`, `r`, `fw` from the pair geometry
    /// oriented from i to w (x_iw = x_i − x_w).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn pair<V: Viscosity>(
        visc: &V,
        aux: &Aux,
        vol: &[f64],
        i: usize,
        w: usize,
        x_iw: Vec2,
        r: f64,
        fw: f64,
    ) -> WallPair {
        let grad_w = x_iw * fw;
        let n = -x_iw / r;
        let w2 = vol[i] * vol[w];
        let (rho_i, rho_w) = (aux.rho[i], aux.rho[w]);
        let v_wall = aux.v0[w];
        let z = 0.5 * (rho_i * aux.c[i] + rho_w * aux.c[w]);
        let p_star = 0.5 * (aux.p[i] + aux.p[w]) + z * (aux.vel[i].dot(&n) - v_wall.dot(&n));
        let viscous = if V::ACTIVE {
            visc.pair(w2, rho_i, rho_w, x_iw, r, grad_w, aux.vel[i] - aux.vel[w])
        } else {
            Vec2::zeros()
        };
        WallPair { pressure: grad_w * (2.0 * w2 * p_star), viscous, vol: w2 * (v_wall - aux.v0[i]).dot(&grad_w) }
    }

    /// Force of the fluid on each wall set, from the pairs of the last evaluation: the sum over
    /// its pairs with the fluid rows `mine` of (pressure − viscous) of [`Walls::pair`], as exact
    /// sums of (pressure x, y, viscous x, y), so that the parts of the fluid split over ranks add
    /// up to the whole's force to the bit; zero for the tank's set 0, which no output reports.
    /// The wall rows start at `nf`.
    #[allow(clippy::too_many_arguments)]
    pub fn force_sums<V: Viscosity>(
        &self,
        nf: usize,
        visc: &V,
        nl: &NeighborList,
        geo: &PairGeometry,
        aux: &Aux,
        vol: &[f64],
        mine: &dyn Fn(usize) -> bool,
    ) -> Vec<[ExactSum; 4]> {
        let mut out: Vec<[ExactSum; 4]> = (0..self.sets.len()).map(|_| Default::default()).collect();
        // the tank's (set 0) is never reported
        for k in (0..self.len()).filter(|&k| self.set_of[k] != 0) {
            let w = nf + k;
            let f = &mut out[self.set_of[k] as usize];
            for e in nl.row(w) {
                let i = nl.col[e] as usize;
                if i >= nf || !mine(i) {
                    continue;
                }
                let p = nl.pair_of[e] as usize;
                // the pair (i, w) with i < w: geo.x[p] = x_i − x_w
                let wp = Self::pair(visc, aux, vol, i, w, geo.x[p], geo.r[p], geo.fw[p]);
                for (s, v) in f.iter_mut().zip([wp.pressure[0], wp.pressure[1], -wp.viscous[0], -wp.viscous[1]]) {
                    s.add(v);
                }
            }
        }
        out
    }

    /// Shortens IIPS displacements that would bring a fluid particle closer than
    /// [`MIN_WALL_GAP`]·Δ = 0.5Δ to a wall particle, or closer than it already is when it is
    /// nearer than that: the shift is halved up to four times, then dropped. The wall surface lies
    /// 0.5Δ beyond the first wall layer, so a flat face is never crossed by an IIPS move.
    /// Departure from §8.6, which asks for 0.5Δ from the wall surface (Δ from the wall
    /// particles): that clip cut every IIPS move towards a wall — at Δ/L = 0.05 it shortened
    /// 1.9e5 shifts in 86 activations to t = 1.2 s and left h·L∞(∇C) up to 0.098 after the
    /// update, against 0.044 without a clip. A limit of 0.75Δ stalled IIPS at Δ/L = 0.025
    /// behind the moving square (a particle at the limit that the Newton step wanted closer:
    /// every step activated IIPS with 10 rounds ending at 0.107 from t ≈ 3.9 s); with 0.5Δ the
    /// same stretch (t = 3.5–4.1 s, restarted from the same snapshot) had 38 single-round
    /// activations, none above the threshold, no clip.
    /// `nl` is the neighbour list of the positions `x`, whose wall rows start at `nf`. Returns
    /// the number of clipped shifts.
    pub fn clip_shift(
        &self,
        nf: usize,
        x: &[Vec2],
        shift: &mut [Vec2],
        nl: &NeighborList,
        domain: &crate::geometry::Domain,
        dx: f64,
    ) -> usize {
        shift[..nf]
            .par_iter_mut()
            .enumerate()
            .map(|(i, s)| {
                // rows are sorted, so the wall neighbours (j ≥ n_fluid) are the row's tail
                let row = &nl.col[nl.row(i)];
                let walls = &row[row.partition_point(|&j| (j as usize) < nf)..];
                if walls.is_empty() || *s == Vec2::zeros() {
                    return false;
                }
                let nearest = |y: Vec2| {
                    walls.iter().map(|&w| domain.min_image(y - x[w as usize]).norm()).fold(f64::INFINITY, f64::min)
                };
                let limit = nearest(x[i]).min(MIN_WALL_GAP * dx);
                let mut f = 1.0;
                for _ in 0..5 {
                    if nearest(x[i] + *s * f) >= limit {
                        break;
                    }
                    f *= 0.5;
                }
                if f < 1.0 {
                    *s *= if nearest(x[i] + *s * f) >= limit { f } else { 0.0 };
                    return true;
                }
                false
            })
            .filter(|&c| c)
            .count()
    }

    /// The first fluid particle beyond a walled side of the tank or inside a body, deeper than
    /// [`Walls::tolerance`], at time t, among the fluid and buffer rows `x_fluid`: (index, what).
    pub fn violation(&self, x_fluid: &[Vec2], t: f64) -> Option<(usize, String)> {
        let bodies: Vec<(&str, Vec2, Vec2)> = self
            .sets
            .iter()
            .filter_map(|s| s.rect.map(|(c, hs)| (s.name.as_str(), c + s.motion.displacement(t), hs)))
            .collect();
        for (i, p) in x_fluid.iter().enumerate() {
            let tol = self.tolerance;
            if let Some(tb) = &self.tank {
                let out = [
                    tb.walled[0] && p[0] < tb.lo[0] - tol,
                    tb.walled[1] && p[0] > tb.hi[0] + tol,
                    tb.walled[2] && p[1] < tb.lo[1] - tol,
                    tb.walled[3] && p[1] > tb.hi[1] + tol,
                ];
                if let Some(k) = out.iter().position(|&o| o) {
                    let side = ["left", "right", "bottom", "top"][k];
                    return Some((i, format!("crossed the {side} wall of the tank")));
                }
            }
            for (name, c, hs) in &bodies {
                let d = p - c;
                if d[0].abs() < hs[0] - tol && d[1].abs() < hs[1] - tol {
                    return Some((i, format!("entered body `{name}`")));
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Domain;

    fn one_wall_particle(dx: f64) -> (Walls, Vec<Vec2>, NeighborList, Domain) {
        let x = vec![Vec2::new(dx, 0.0), Vec2::new(0.0, 0.0)];
        let set = WallSet { name: "w".into(), motion: Motion::Fixed, rect: None, u_ref: 1.0, l_ref: 1.0 };
        let w = Walls::new(vec![0], vec![x[1]], vec![set], None, dx);
        let dom = Domain { lo: Vec2::new(-1.0, -1.0), hi: Vec2::new(1.0, 1.0), periodic: [false; 2] };
        let mut nl = NeighborList::default();
        nl.build(&x, &dom, 3.0 * dx);
        (w, x, nl, dom)
    }

    /// A move to 0.3Δ from a wall particle is halved to stop at 0.65Δ; a move along the wall
    /// (distance growing) and a move away are left alone.
    #[test]
    fn clip_keeps_fluid_off_the_wall() {
        let dx = 0.1;
        let (w, x, nl, dom) = one_wall_particle(dx);
        let mut s = vec![Vec2::new(-0.7 * dx, 0.0), Vec2::zeros()];
        assert_eq!(w.clip_shift(1, &x, &mut s, &nl, &dom, dx), 1);
        assert!((s[0] - Vec2::new(-0.35 * dx, 0.0)).norm() < 1e-15);
        for free in [Vec2::new(0.0, 0.3 * dx), Vec2::new(0.4 * dx, 0.0)] {
            let mut s = vec![free, Vec2::zeros()];
            assert_eq!(w.clip_shift(1, &x, &mut s, &nl, &dom, dx), 0);
            assert_eq!(s[0], free);
        }
    }

    /// The ghost pressure of a wall particle under fluid in hydrostatic balance extrapolates the
    /// fluid pressure by ρ g·(x_w − x_f): with one fluid neighbour at height Δ above it and
    /// gravity −g, p_w = p_f + ρ_f g Δ exactly; the ghost velocity mirrors the fluid's.
    #[test]
    fn ghost_values_extrapolate_pressure_and_mirror_velocity() {
        let dx = 0.1;
        let x = vec![Vec2::new(0.0, dx), Vec2::new(0.0, 0.0)];
        let set = WallSet { name: "w".into(), motion: Motion::Fixed, rect: None, u_ref: 1.0, l_ref: 1.0 };
        let w = Walls::new(vec![0], vec![x[1]], vec![set], None, dx);
        let dom = Domain { lo: Vec2::new(-1.0, -1.0), hi: Vec2::new(1.0, 1.0), periodic: [false; 2] };
        let kernel = WendlandC2::new(1.5 * dx);
        let mut nl = NeighborList::default();
        nl.build(&x, &dom, kernel.support());
        let mut geo = PairGeometry::default();
        geo.compute(&nl, &x, &dom, &kernel);
        let eos = Tait::new(1000.0, 20.0, 7.0, 0.0);
        let mut aux = Aux {
            rho: vec![1001.0, 0.0],
            vel: vec![Vec2::new(0.3, -0.1), Vec2::zeros()],
            p: vec![eos.pressure(1001.0), 0.0],
            c: vec![eos.sound_speed(1001.0), 0.0],
            ..Default::default()
        };
        w.ghost_values(1, &nl, &geo, &kernel, &eos, Some(Vec2::new(0.0, -9.81)), &mut aux);
        assert!((aux.p[1] - (aux.p[0] + 1001.0 * 9.81 * dx)).abs() < 1e-9);
        assert!((aux.rho[1] - eos.density(aux.p[1])).abs() < 1e-12);
        assert!((aux.vel[1] - Vec2::new(-0.3, 0.1)).norm() < 1e-15);
        assert_eq!(aux.v0[1], Vec2::zeros());
    }
}
