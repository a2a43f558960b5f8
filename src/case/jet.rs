//! The impinging-jet setup (method.md §11.3, §10.3, §10.4): a flat plate y = 0, |x| ≤ X_p, with
//! dummy wall layers below it; a jet of width 2H centred on x = 0 between the inlet plane
//! y = Y_in and the plate, moving at (0, −U) at t = 0; an inlet buffer of `buffer_layers` rows
//! above the plane. Every particle sits on the lattice ((i + ½)Δ, (j + ½)Δ).

use crate::eos::Tait;
use crate::motion::Motion;
use crate::open_boundary::{Flow, Inlet, OpenBoundaries};
use crate::particles::{Fluid, RowLayout, State};
use crate::walls::{TankBounds, WallSet, Walls};
use crate::Vec2;

#[derive(Clone, Debug)]
pub struct Jet {
    /// H, half the jet width [m].
    pub half_width: f64,
    /// U [m/s].
    pub velocity: f64,
    pub inlet_height: f64,
    pub plate_half_length: f64,
    pub outflow_x: f64,
    pub wall_layers: usize,
    pub buffer_layers: usize,
    /// L of tU/L and x/L [m].
    pub l_ref: f64,
    /// The plate pressure is averaged over tU/L in this window.
    pub window: [f64; 2],
}

impl Jet {
    fn columns(&self, half: f64, dx: f64) -> impl Iterator<Item = f64> {
        let n = (half / dx).round() as i64;
        (-n..n).map(move |i| (i as f64 + 0.5) * dx)
    }

    /// Particle count of the initial set (fluid, buffer, plate), for the particle cap.
    pub fn count(&self, dx: f64) -> f64 {
        let jet = 2.0 * self.half_width / dx;
        let plate = 2.0 * (self.plate_half_length / dx + self.wall_layers as f64);
        jet * (self.inlet_height / dx + self.buffer_layers as f64) + plate * self.wall_layers as f64
    }

    /// The domain's bounding box (for plots and the guard; the domain is not periodic).
    pub fn bounds(&self, dx: f64) -> (Vec2, Vec2) {
        let l = self.wall_layers as f64 * dx;
        (
            Vec2::new(-self.plate_half_length - l, -l),
            Vec2::new(self.plate_half_length + l, self.inlet_height + self.buffer_layers as f64 * dx),
        )
    }

    pub fn inlet(&self, dx: f64, eos: &Tait) -> Inlet {
        Inlet {
            y_plane: self.inlet_height,
            x_center: 0.0,
            half_width: self.half_width,
            velocity: Vec2::new(0.0, -self.velocity),
            // a free jet: ambient pressure p = 0 (method.md §10.3)
            rho: eos.density(0.0),
            layers: self.buffer_layers,
            dx,
        }
    }

    /// Rows: the fluid column, the buffer, the plate walls (set 0, fixed). Ids are row indices.
    pub fn particles(&self, dx: f64, eos: &Tait) -> (Fluid, RowLayout, Walls, OpenBoundaries) {
        let inlet = self.inlet(dx, eos);
        let mut st = State::default();
        let rows = (self.inlet_height / dx).round() as i64;
        for j in 0..rows {
            for x in self.columns(self.half_width, dx) {
                inlet.push(&mut st, Vec2::new(x, (j as f64 + 0.5) * dx));
            }
        }
        let n_free = st.len();
        for &y in &inlet.initial_rows() {
            for &x in &inlet.columns() {
                inlet.push(&mut st, Vec2::new(x, y));
            }
        }
        let nf = st.len();
        let mut wx = Vec::new();
        let l = self.wall_layers as f64 * dx;
        for k in 0..self.wall_layers {
            for x in self.columns(self.plate_half_length + l, dx) {
                wx.push(Vec2::new(x, -(k as f64 + 0.5) * dx));
            }
        }
        let m_w = eos.rho0 * dx * dx;
        for &x in &wx {
            st.x.push(x);
            st.vol.push(dx * dx);
            st.mass.push(m_w);
            st.mom.push(Vec2::zeros());
        }
        let plate =
            WallSet { name: "plate".into(), motion: Motion::Fixed, rect: None, u_ref: self.velocity, l_ref: 1.0 };
        let bounds = TankBounds {
            lo: Vec2::new(-self.plate_half_length, 0.0),
            hi: Vec2::new(self.plate_half_length, self.inlet_height),
            walled: [false, false, true, false],
        };
        let walls = Walls::new(vec![0; wx.len()], wx, vec![plate], Some(bounds), dx);
        let n = st.len();
        let ob = OpenBoundaries {
            inlet,
            x_out: self.outflow_x,
            y_out: -l,
            flow: Flow { initial_mass: st.mass[..n_free].iter().sum(), ..Flow::default() },
            next_id: n as u64,
            shared: false,
            ledger: Default::default(),
        };
        let layout = RowLayout { n_free, n_fluid: nf, n };
        (Fluid { state: st, id: (0..n as u64).collect() }, layout, walls, ob)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// H/Δ = 10 with the defaults of §11.3: a 20 × 50 column, 4 buffer rows of 20, 3 plate
    /// layers of 2·(100 + 3) particles; the fluid's first row sits Δ above the first wall row.
    #[test]
    fn layout() {
        let jet = Jet {
            half_width: 1.0,
            velocity: 100.0,
            inlet_height: 5.0,
            plate_half_length: 10.0,
            outflow_x: 10.0,
            wall_layers: 3,
            buffer_layers: 4,
            l_ref: 5.0,
            window: [2.0, 3.0],
        };
        let dx = 0.1;
        let eos = Tait::new(1000.0, 1000.0, 7.0, 0.0);
        let (f, layout, w, _) = jet.particles(dx, &eos);
        assert_eq!(layout, RowLayout { n_free: 1000, n_fluid: 1080, n: 1080 + 3 * 206 });
        assert_eq!(w.len(), 3 * 206);
        assert_eq!(f.state.len() as f64, jet.count(dx));
        let min_fluid_y = f.state.x[..1000].iter().map(|x| x[1]).fold(f64::INFINITY, f64::min);
        let max_wall_y = f.state.x[1080..].iter().map(|x| x[1]).fold(f64::NEG_INFINITY, f64::max);
        assert!((min_fluid_y - max_wall_y - dx).abs() < 1e-12);
        assert!((f.state.velocity(0) - Vec2::new(0.0, -100.0)).norm() < 1e-12);
    }
}
