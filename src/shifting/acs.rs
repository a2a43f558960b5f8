//! Advection correction step (ACS), (S-14) with the mass and momentum signs corrected (method.md
//! §9.1, typo T5): after IIPS moves particle i by δx_i, the fields are advected consistently in N
//! sub-steps s_i = δx_i/N, N = max(1, ⌈max|δx|/(CFL·Δ)⌉) (eq. 16, T7):
//!
//! ```text
//! ω̄_i = ω_i + ω_i Σ_j ω_j (s_j − s_i)·∇W_ij
//! m̄_i = m_i + ω_i Σ_j ω_j (ρ_i s_i + ρ_j s_j)·∇W_ij
//! q̄_i = q_i + ω_i Σ_j ω_j [ρ_i v_i (s_i·∇W_ij) + ρ_j v_j (s_j·∇W_ij)]
//! ```
//!
//! with every right-hand side of a sub-step evaluated at its start. The mass and momentum terms
//! are antisymmetric per pair, so totals are conserved to round-off.
//!
//! Wall rows (index ≥ `n_fluid`, s_w = 0) are neighbours but never updated. A fluid–wall pair
//! exchanges no mass or momentum with the wall; its volume term is ΔV_i^w = ω_i Σ_w ω_w
//! (−s_i)·∇W_iw, and its mass and momentum terms are the pair lines above with the wall's ρ and
//! v taken as the fluid particle's own: m̄_i −= ρ_i ΔV_i^w, q̄_i −= ρ_i v_i ΔV_i^w.
//!
//! Departure from method.md §9.1, which adds +ρ_i ΔV_i^w and +ρ_i v_i ΔV_i^w: near a wall the
//! fluid pairs alone give 2ρ_i ω_i s_i·∇C_i^fluid = −2ρ_i ω_i s_i·∇C_i^wall for a uniform field,
//! so the "+" sign leaves ρ̄ = ρ(1 − 3a)/(1 − a), a = s_i·∇C_i^wall, while the "−" sign gives
//! ρ̄ = ρ exactly where ∇C_i = 0. Measured on the hydrostatic tank without gravity
//! (tests/walls.rs): a uniform shift of 0.1Δ changed the density next to the walls by 9.8 % with
//! "+", by <1e-3 with "−".

use crate::geometry::Domain;
use crate::kernel::WendlandC2;
use crate::neighbors::{NeighborList, NeighborSearch};
use crate::pairs::PairGeometry;
use crate::particles::State;
use crate::Vec2;
use rayon::prelude::*;

/// Which lines of (S-14) to apply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AcsLines {
    /// Volume, mass and momentum (the ACS proper).
    All,
    /// The geometric volume line only (used with MLS II, §9.2).
    VolumeOnly,
}

/// Workspace of the sub-stepped update.
#[derive(Default)]
pub struct Acs {
    /// The neighbour list of the sub-step's positions (filtered from the shared service).
    nl: NeighborList,
    geo: PairGeometry,
    pair_vol: Vec<f64>,
    pair_mass: Vec<f64>,
    pair_mom: Vec<Vec2>,
}

/// Number of sub-steps of (eq. 16): N = max(1, ⌈max_i |δx_i| / (CFL·Δ)⌉), for the largest
/// displacement `largest` = max_i |δx_i| (over every rank of a decomposed run).
pub fn substeps(largest: f64, cfl: f64, dx: f64) -> usize {
    ((largest / (cfl * dx)).ceil() as usize).max(1)
}

impl Acs {
    /// Applies the displacement `shift` to the fluid rows `0..n_fluid` of `state` in `n`
    /// sub-steps; positions end wrapped. Neighbours come from `search`; `first`, when given, is
    /// the exact list of `state.x` for the kernel's support and its pair geometry (what the
    /// right-hand side has just computed), used for the first sub-step instead of filtering and
    /// computing them again: the same list and geometry, so the same bits. `between` runs before
    /// every sub-step after the first (a rank refreshes its halo there,
    /// [`crate::shifting::pass::refresh_state`]).
    #[allow(clippy::too_many_arguments)]
    pub fn apply(
        &mut self,
        search: &mut NeighborSearch,
        state: &mut State,
        n_fluid: usize,
        shift: &[Vec2],
        n: usize,
        lines: AcsLines,
        domain: &Domain,
        kernel: &WendlandC2,
        first: Option<(&NeighborList, &PairGeometry)>,
        between: &mut dyn FnMut(&mut State),
    ) {
        use crate::kernel::Kernel;
        let np = state.len();
        debug_assert!(n_fluid <= np);
        let s: Vec<Vec2> = shift.iter().map(|v| v / n as f64).collect();
        for sub in 0..n {
            if sub > 0 {
                between(state);
            }
            let (nl, geo) = match first {
                Some(f) if sub == 0 => f,
                _ => {
                    search.update(&state.x, domain, kernel.support(), &mut self.nl);
                    self.geo.compute(&self.nl, &state.x, domain, kernel);
                    (&self.nl, &self.geo)
                }
            };
            let npairs = nl.pairs.len();
            self.pair_vol.resize(npairs, 0.0);
            self.pair_mass.resize(npairs, 0.0);
            self.pair_mom.resize(npairs, Vec2::zeros());
            let st = &*state;
            let s = &s;
            self.pair_vol
                .par_iter_mut()
                .zip(self.pair_mass.par_iter_mut().zip(self.pair_mom.par_iter_mut()))
                .zip(nl.pairs.par_iter().enumerate())
                .for_each(|((pv, (pm, pq)), (p, &[a, b]))| {
                    let (i, j) = (a as usize, b as usize);
                    let gw = geo.x[p] * geo.fw[p];
                    let w2 = st.vol[i] * st.vol[j];
                    *pv = w2 * (s[j] - s[i]).dot(&gw);
                    if j >= n_fluid {
                        // fluid–wall (s_j = 0) or wall–wall: no exchange
                        (*pm, *pq) = (0.0, Vec2::zeros());
                    } else if lines == AcsLines::All {
                        let (rho_i, rho_j) = (st.density(i), st.density(j));
                        let (si, sj) = (s[i].dot(&gw), s[j].dot(&gw));
                        *pm = w2 * (rho_i * si + rho_j * sj);
                        *pq = (st.velocity(i) * (rho_i * si) + st.velocity(j) * (rho_j * sj)) * w2;
                    }
                });
            let (pv, pm, pq) = (&self.pair_vol, &self.pair_mass, &self.pair_mom);
            let mut dvol = vec![0.0; np];
            let mut dm = vec![0.0; np];
            let mut dq = vec![Vec2::zeros(); np];
            dvol[..n_fluid].par_iter_mut().zip(dm.par_iter_mut().zip(dq.par_iter_mut())).enumerate().for_each(
                |(i, (v, (m, q)))| {
                    let mut v_wall = 0.0;
                    for e in nl.row(i) {
                        let p = nl.pair_of[e] as usize;
                        let sg = nl.sign_of(i, e);
                        *v += pv[p];
                        if nl.col[e] as usize >= n_fluid {
                            v_wall += pv[p];
                        }
                        if lines == AcsLines::All {
                            *m += sg * pm[p];
                            *q += pq[p] * sg;
                        }
                    }
                    if lines == AcsLines::All && v_wall != 0.0 {
                        // the pair line with the wall's ρ, v taken as the fluid particle's and
                        // s_w = 0: ω_iω_w ρ_i s_i·∇W_iw = −ρ_i ΔV_i^w (see the module doc)
                        let rho_i = st.density(i);
                        *m -= rho_i * v_wall;
                        *q -= st.velocity(i) * (rho_i * v_wall);
                    }
                },
            );
            for i in 0..n_fluid {
                state.vol[i] += dvol[i];
                if lines == AcsLines::All {
                    state.mass[i] += dm[i];
                    state.mom[i] += dq[i];
                }
                state.x[i] = domain.wrap(state.x[i] + s[i]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::Kernel;
    use crate::rng::SplitMix64;

    fn lattice(n: usize, dx: f64, jitter: f64, periodic: bool, seed: u64) -> (State, Domain) {
        let dom = Domain { lo: Vec2::zeros(), hi: Vec2::new(n as f64 * dx, n as f64 * dx), periodic: [periodic; 2] };
        let mut r = SplitMix64(seed);
        let mut st = State::default();
        for j in 0..n {
            for i in 0..n {
                let p = Vec2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx)
                    + Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (jitter * dx);
                st.x.push(dom.wrap(p));
                st.vol.push(dx * dx);
                st.mass.push(0.0);
                st.mom.push(Vec2::zeros());
            }
        }
        (st, dom)
    }

    /// The sign test of §9.1: translating the points by s through a frozen linear density field
    /// ρ = ρ0 + G·x changes each mass by ω ∇ρ·s; the corrected "+" form reproduces it within 5 %
    /// (the printed "−" form gives the opposite sign, a relative error of ~2).
    #[test]
    fn uniform_translation_through_linear_field() {
        let dx = 0.1;
        let (mut st, dom) = lattice(30, dx, 0.0, false, 1);
        let g = Vec2::new(0.3, -0.2);
        for i in 0..st.len() {
            let rho = 1.0 + g.dot(&st.x[i]);
            st.mass[i] = rho * st.vol[i];
        }
        let m0 = st.mass.clone();
        let x0 = st.x.clone();
        let s = Vec2::new(0.1 * dx, 0.05 * dx);
        let shift = vec![s; st.len()];
        let k = WendlandC2::new(1.5 * dx);
        let nf = st.len();
        Acs::default().apply(
            &mut NeighborSearch::default(),
            &mut st,
            nf,
            &shift,
            1,
            AcsLines::All,
            &dom,
            &k,
            None,
            &mut |_| {},
        );
        let exact = g.dot(&s) * dx * dx;
        let mut worst: f64 = 0.0;
        for i in 0..st.len() {
            let x = x0[i];
            let margin = k.support() + dx;
            if x[0] > margin && x[0] < 3.0 - margin && x[1] > margin && x[1] < 3.0 - margin {
                worst = worst.max(((st.mass[i] - m0[i]) / exact - 1.0).abs());
            }
        }
        assert!(worst < 0.05, "relative error of the mass change {worst}");
    }

    /// Total mass and momentum conserved to 1e-12 relative in a periodic box, for random shifts,
    /// fields and volumes (pairwise antisymmetric terms; the bound leaves round-off room).
    #[test]
    fn conserves_mass_and_momentum() {
        let dx = 0.05;
        let (mut st, dom) = lattice(20, dx, 0.2, true, 4);
        let mut r = SplitMix64(11);
        for i in 0..st.len() {
            st.vol[i] *= 1.0 + 0.05 * r.uniform_pm1();
            st.mass[i] = (1.0 + 0.01 * r.uniform_pm1()) * st.vol[i];
            st.mom[i] = Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * st.mass[i];
        }
        let shift: Vec<Vec2> =
            (0..st.len()).map(|_| Vec2::new(r.uniform_pm1(), r.uniform_pm1()) * (0.3 * dx)).collect();
        let m0: f64 = st.mass.iter().sum();
        let q0 = st.mom.iter().fold(Vec2::zeros(), |a, b| a + b);
        let qs: f64 = st.mom.iter().map(|q| q.norm()).sum();
        let n = substeps(shift.iter().map(|v| v.norm()).fold(0.0, f64::max), 0.4, dx);
        assert!(n >= 1);
        let nf = st.len();
        let k = WendlandC2::new(2.0 * dx);
        // the caller's list and geometry of the first sub-step give the same bits as its own
        let mut given = st.clone();
        let mut nl = NeighborList::default();
        NeighborSearch::default().update(&st.x, &dom, k.support(), &mut nl);
        let mut geo = PairGeometry::default();
        geo.compute(&nl, &st.x, &dom, &k);
        let first = Some((&nl, &geo));
        Acs::default().apply(
            &mut NeighborSearch::default(),
            &mut given,
            nf,
            &shift,
            n,
            AcsLines::All,
            &dom,
            &k,
            first,
            &mut |_| {},
        );
        Acs::default().apply(
            &mut NeighborSearch::default(),
            &mut st,
            nf,
            &shift,
            n,
            AcsLines::All,
            &dom,
            &k,
            None,
            &mut |_| {},
        );
        assert!(n >= 2, "{n} sub-steps: the later sub-steps' own lists would go unchecked");
        let bits = |s: &State| -> Vec<u64> {
            s.x.iter()
                .chain(&s.mom)
                .flat_map(|v| [v[0], v[1]])
                .chain(s.vol.iter().chain(&s.mass).copied())
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(bits(&given), bits(&st), "the given first list changed the result");
        let m1: f64 = st.mass.iter().sum();
        let q1 = st.mom.iter().fold(Vec2::zeros(), |a, b| a + b);
        assert!(((m1 - m0) / m0).abs() < 1e-12);
        assert!((q1 - q0).norm() / qs < 1e-12);
    }

    #[test]
    fn substep_count() {
        assert_eq!(substeps(0.09, 0.4, 0.1), 3);
        assert_eq!(substeps(0.0, 0.4, 0.1), 1);
    }
}
