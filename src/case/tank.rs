//! The tank setup: a rectangular box [0, W]×[0, H] with dummy-particle walls on chosen sides,
//! fluid at rest up to a fill height (hydrostatic under gravity) and rigid rectangular bodies with
//! prescribed motion (method.md §10.2, §11.2).
//!
//! Every particle — fluid, tank wall, body — sits on one lattice (i + ½)Δ, so the gap between the
//! fluid and any wall particle is Δ and a body edge lying on a multiple of Δ is met exactly.

use crate::eos::Tait;
use crate::motion::Motion;
use crate::particles::{Fluid, RowLayout, State};
use crate::walls::{TankBounds, WallSet, Walls};
use crate::Vec2;

#[derive(Clone, Debug)]
pub struct Tank {
    pub size: Vec2,
    pub fill_height: f64,
    /// left, right, bottom, top
    pub walled: [bool; 4],
    pub layers: usize,
    pub velocity: f64,
    pub bodies: Vec<BodySpec>,
}

#[derive(Clone, Debug)]
pub struct BodySpec {
    pub name: String,
    pub center: Vec2,
    pub half: Vec2,
    pub motion: Motion,
    pub l_ref: f64,
}

/// Lattice point classes.
enum Site {
    Fluid,
    Wall(u16),
    Empty,
}

impl Tank {
    fn classify(&self, x: Vec2, dx: f64) -> Site {
        let (w, h) = (self.size[0], self.size[1]);
        let inside = x[0] > 0.0 && x[0] < w && x[1] > 0.0 && x[1] < h;
        if !inside {
            // Outside the interior: a wall particle if every side it lies beyond carries a wall
            // (the lattice range only extends beyond walled sides).
            return Site::Wall(0);
        }
        for (b, body) in self.bodies.iter().enumerate() {
            let d = x - body.center;
            let depth = (body.half[0] - d[0].abs()).min(body.half[1] - d[1].abs());
            if depth > 0.0 {
                // Only the outer `layers` rows of a body are needed for full support.
                return if depth < self.layers as f64 * dx { Site::Wall(b as u16 + 1) } else { Site::Empty };
            }
        }
        if x[1] < self.fill_height {
            Site::Fluid
        } else {
            Site::Empty
        }
    }

    /// Number of lattice columns and rows of the interior, and the extra layers on each side.
    fn lattice(&self, dx: f64) -> ([i64; 2], [i64; 4]) {
        let n = [(self.size[0] / dx).round() as i64, (self.size[1] / dx).round() as i64];
        let l = self.layers as i64;
        let e = self.walled.map(|w| if w { l } else { 0 });
        (n, e)
    }

    /// Number of particles (fluid + walls) the setup creates, for the particle cap.
    pub fn count(&self, dx: f64) -> f64 {
        let (n, e) = self.lattice(dx);
        ((n[0] + e[0] + e[1]) * (n[1] + e[2] + e[3])) as f64
    }

    /// Fluid rows first (hydrostatic pressure p0 + ρ0 (−g_y)(fill − y) when gravity points down),
    /// then wall rows (ω = Δ², m = ρ0Δ², q = 0). Ids are row indices.
    pub fn particles(&self, dx: f64, eos: &Tait, gravity: Option<Vec2>) -> (Fluid, RowLayout, Walls) {
        let (n, e) = self.lattice(dx);
        let g_down = gravity.map_or(0.0, |g| (-g[1]).max(0.0));
        let vol = dx * dx;
        let mut fluid = State::default();
        let (mut wx, mut wset) = (Vec::new(), Vec::new());
        for j in -e[2]..n[1] + e[3] {
            for i in -e[0]..n[0] + e[1] {
                let x = Vec2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
                match self.classify(x, dx) {
                    Site::Fluid => {
                        let p = eos.p0 + eos.rho0 * g_down * (self.fill_height - x[1]);
                        let rho = eos.density(p);
                        fluid.x.push(x);
                        fluid.vol.push(vol);
                        fluid.mass.push(rho * vol);
                        fluid.mom.push(Vec2::zeros());
                    }
                    Site::Wall(s) => {
                        wx.push(x);
                        wset.push(s);
                    }
                    Site::Empty => {}
                }
            }
        }
        let nf = fluid.len();
        for &x in &wx {
            fluid.x.push(x);
            fluid.vol.push(vol);
            fluid.mass.push(eos.rho0 * vol);
            fluid.mom.push(Vec2::zeros());
        }
        let mut sets =
            vec![WallSet { name: "tank".into(), motion: Motion::Fixed, rect: None, u_ref: self.velocity, l_ref: 1.0 }];
        for b in &self.bodies {
            sets.push(WallSet {
                name: b.name.clone(),
                motion: b.motion.clone(),
                rect: Some((b.center, b.half)),
                u_ref: self.velocity,
                l_ref: b.l_ref,
            });
        }
        let tank = TankBounds { lo: Vec2::zeros(), hi: self.size, walled: self.walled };
        let walls = Walls::new(wset, wx, sets, Some(tank), dx);
        let id = (0..fluid.len() as u64).collect();
        let layout = RowLayout::with_walls(nf, walls.len());
        (Fluid { state: fluid, id }, layout, walls)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tank(fill: f64, walled: [bool; 4]) -> Tank {
        Tank {
            size: Vec2::new(10.0, 5.0),
            fill_height: fill,
            walled,
            layers: 3,
            velocity: 1.0,
            bodies: vec![BodySpec {
                name: "square".into(),
                center: Vec2::new(1.5, 2.5),
                half: Vec2::new(0.5, 0.5),
                motion: Motion::Fixed,
                l_ref: 1.0,
            }],
        }
    }

    /// The moving-box layout at Δ = 0.1: 100×50 sites less the 10×10 square are fluid; the tank
    /// frame has (100+6)(50+6) − 100·50 sites; the square keeps its outer 3 rows (10² − 4²); no
    /// two particles are closer than Δ; the particle cap counts every site.
    #[test]
    fn layout_of_the_moving_box() {
        let dx = 0.1;
        let t = tank(5.0, [true; 4]);
        let eos = Tait::new(1000.0, 12.0, 7.0, 0.0);
        let (f, layout, w) = t.particles(dx, &eos, None);
        assert_eq!(layout.n_fluid, 100 * 50 - 100);
        assert_eq!((layout.n_free, layout.n), (layout.n_fluid, f.state.len()));
        let tank_walls = w.set_of.iter().filter(|&&s| s == 0).count();
        let body = w.set_of.iter().filter(|&&s| s == 1).count();
        assert_eq!(tank_walls, 106 * 56 - 100 * 50);
        assert_eq!(body, 100 - 16);
        assert_eq!(f.state.len(), layout.n_fluid + tank_walls + body);
        assert!(t.count(dx) >= f.state.len() as f64);
        let x = &f.state.x;
        let mut nl = crate::neighbors::NeighborList::default();
        let dom = crate::geometry::Domain { lo: Vec2::zeros(), hi: t.size, periodic: [false; 2] };
        nl.build(x, &dom, 0.999 * dx);
        assert_eq!(nl.col.len(), 0, "two particles closer than Δ");
    }

    /// Open top and a partial fill: no site above the fill height, none beyond the open side;
    /// the hydrostatic pressure p = ρ0 g (fill − y) through the EOS.
    #[test]
    fn partial_fill_is_hydrostatic() {
        let dx = 0.1;
        let mut t = tank(2.0, [true, true, true, false]);
        t.bodies.clear();
        let eos = Tait::new(1000.0, 20.0, 7.0, 0.0);
        let (f, layout, _) = t.particles(dx, &eos, Some(Vec2::new(0.0, -9.81)));
        assert_eq!(layout.n_fluid, 100 * 20);
        assert!(f.state.x.iter().all(|p| p[1] < 5.0));
        for i in layout.free() {
            let p = eos.pressure(f.state.density(i));
            assert!((p - 1000.0 * 9.81 * (2.0 - f.state.x[i][1])).abs() < 1e-8 * 2e4);
        }
    }
}
