//! Neighbour search: a cell list (periodic minimum image) that produces a flat CSR list.
//!
//! Contract:
//! * `rows`: for every particle i, the sorted indices j ≠ i with r_ij < R (strictly), where
//!   r_ij is the minimum-image distance.
//! * `pairs`: every unordered pair {i, j} once, as (i, j) with i < j, in row order of i.
//! * `pair_of[e]`: for CSR entry e = (i, j), the index of the pair {i, j}; `sign_of(e)` is +1 if
//!   i is the first member of that pair and −1 otherwise. Pair quantities computed once are thus
//!   gathered by both particles, which makes fluxes exactly antisymmetric (method.md §2.3).
//!
//! The build is O(N) for a bounded neighbour count; rows are built in parallel and sorted, so
//! the result does not depend on the number of threads.
//!
//! [`NeighborSearch`] is the one neighbour service of a simulation: it keeps a candidate list of
//! radius R + skin from a cell-list build and filters from it the exact list each caller asks
//! for (the right-hand side's, IIPS's, ACS's and MLS's, each for its own positions and into its
//! own reused buffer). The cell list is rebuilt only when some particle has moved further than
//! half the margin since, so every list is exactly the list of a fresh build. A re-layout of the
//! rows goes through [`NeighborSearch::carry`] or [`NeighborSearch::invalidate`], once, for
//! every stage. With warm buffers a filter allocates nothing (tests/allocations.rs).

use crate::geometry::Domain;
use crate::Vec2;
use rayon::prelude::*;

#[derive(Default, Clone, Debug)]
pub struct NeighborList {
    pub row_ptr: Vec<usize>,
    pub col: Vec<u32>,
    pub pair_of: Vec<u32>,
    pub pairs: Vec<[u32; 2]>,
    /// Per particle: number of row entries with j < i (entries with j > i follow them).
    lower: Vec<u32>,
    /// Per particle: index of its first pair (i, j > i) (scratch of the pair numbering).
    pair_start: Vec<usize>,
    cells: CellGrid,
}

/// Scratch of [`NeighborList::filter_from`], sized by the candidates, so kept with them (in
/// [`NeighborSearch`]) and warm for every list filtered from them: per candidate pair, its index
/// in the filtered list (`DROPPED` if it is not kept); the kept pairs before each chunk of
/// `FILTER_CHUNK` candidate pairs.
#[derive(Default, Clone, Debug)]
struct FilterScratch {
    pair_new: Vec<u32>,
    chunk_ptr: Vec<usize>,
}

#[derive(Default, Clone, Debug)]
struct CellGrid {
    n: [usize; 2],
    origin: Vec2,
    size: Vec2,
    start: Vec<usize>,
    items: Vec<u32>,
    cell_of: Vec<u32>,
    /// Scratch of the counting sort.
    fill: Vec<usize>,
    periodic: [bool; 2],
    /// The positions in cell order (`items`' order), wrapped into the box on periodic axes.
    xs: Vec<Vec2>,
    /// The box's length (the shift of a periodic image).
    len: Vec2,
}

/// The columns of a row of a neighbour build: `scan(i, f)` calls `f(j)` once for every j ≠ i
/// within the build's radius of i, in any order.
trait RowScan {
    fn scan(&self, i: usize, f: &mut impl FnMut(u32));
}

impl<F: Fn(usize, &mut dyn FnMut(u32))> RowScan for F {
    fn scan(&self, i: usize, f: &mut impl FnMut(u32)) {
        self(i, f)
    }
}

/// The cell-list scan of a grid whose 3 × 3 stencil holds distinct cells (at least 3 cells on
/// every periodic axis): each stencil cell carries the shift of its periodic image, so a
/// candidate's test is a subtraction from positions read in cell order, with no minimum image.
/// A test within a relative 1e-7 of the radius falls back on the minimum image of the original
/// positions, so the rows are exactly those of `r_ij < R` (the contract at the top).
struct CellScan<'a> {
    grid: &'a CellGrid,
    x: &'a [Vec2],
    domain: &'a Domain,
    r2: f64,
    /// Squared distances in [lo, hi) are decided by the exact test.
    lo: f64,
    hi: f64,
}

impl<'a> CellScan<'a> {
    fn new(grid: &'a CellGrid, x: &'a [Vec2], domain: &'a Domain, radius: f64) -> Self {
        let r2 = radius * radius;
        Self { grid, x, domain, r2, lo: r2 * (1.0 - 1e-7), hi: r2 * (1.0 + 1e-7) }
    }
}

impl RowScan for CellScan<'_> {
    #[inline]
    fn scan(&self, i: usize, f: &mut impl FnMut(u32)) {
        let g = self.grid;
        let c = g.cell_of[i] as usize;
        let (cx, cy) = ((c % g.n[0]) as isize, (c / g.n[0]) as isize);
        let xi = self.domain.wrap(self.x[i]);
        for oy in -1isize..=1 {
            let Some((yy, sy)) = g.shifted(1, cy + oy) else { continue };
            for ox in -1isize..=1 {
                let Some((xx, sx)) = g.shifted(0, cx + ox) else { continue };
                let cell = xx + g.n[0] * yy;
                let (a, b) = (g.start[cell], g.start[cell + 1]);
                // x_i − (x_j − shift) for the image of cell (xx, yy) beside i's
                let (px, py) = (xi[0] + sx, xi[1] + sy);
                for (xj, &j) in g.xs[a..b].iter().zip(&g.items[a..b]) {
                    let (dx, dy) = (px - xj[0], py - xj[1]);
                    let d2 = dx * dx + dy * dy;
                    if d2 < self.lo {
                        if j as usize != i {
                            f(j);
                        }
                    } else if d2 < self.hi
                        && self.domain.min_image(self.x[i] - self.x[j as usize]).norm_squared() < self.r2
                    {
                        f(j);
                    }
                }
            }
        }
    }
}

/// Runs `f(i, row)` for every row i in `rows` of the CSR layout `ptr` over `data` (which starts
/// at row `rows.start`), in parallel by halving, without allocating.
pub(crate) fn for_each_row_mut<T: Send>(
    data: &mut [T],
    ptr: &[usize],
    rows: std::ops::Range<usize>,
    f: &(impl Fn(usize, &mut [T]) + Sync),
) {
    // a slice of () is free: one splitting routine serves one array and two
    let mut none = vec![(); data.len()];
    for_each_row_mut2(data, &mut none, ptr, rows, 512, &|i, a: &mut [T], _: &mut [()]| f(i, a));
}

/// [`for_each_row_mut`] over two arrays of the same layout at once, `f(i, row_a, row_b)`, with at
/// most `grain` rows run in sequence.
pub(crate) fn for_each_row_mut2<A: Send, B: Send>(
    a: &mut [A],
    b: &mut [B],
    ptr: &[usize],
    rows: std::ops::Range<usize>,
    grain: usize,
    f: &(impl Fn(usize, &mut [A], &mut [B]) + Sync),
) {
    if rows.len() <= grain {
        let base = ptr[rows.start];
        for i in rows {
            let r = ptr[i] - base..ptr[i + 1] - base;
            f(i, &mut a[r.clone()], &mut b[r]);
        }
    } else {
        let mid = rows.start + rows.len() / 2;
        let at = ptr[mid] - ptr[rows.start];
        let ((a0, a1), (b0, b1)) = (a.split_at_mut(at), b.split_at_mut(at));
        rayon::join(
            || for_each_row_mut2(a0, b0, ptr, rows.start..mid, grain, f),
            || for_each_row_mut2(a1, b1, ptr, mid..rows.end, grain, f),
        );
    }
}

/// `v.resize(n, fill)`, but a buffer that must grow takes twice the room asked: the pair and
/// entry counts of the lists drift as particles move, and a buffer sized exactly by its first use
/// would then grow again after warm-up (tests/allocations.rs). The room beyond n is never
/// written, so it takes no resident memory.
pub(crate) fn resize_with_room<T: Clone>(v: &mut Vec<T>, n: usize, fill: T) {
    if v.capacity() < n {
        v.reserve(2 * n - v.len());
    }
    v.resize(n, fill);
}

/// Whether `x` is not a move of `reference` (another row count) or some particle has moved
/// further than `d` from it (minimum image).
fn moved_beyond(x: &[Vec2], reference: &[Vec2], domain: &Domain, d: f64) -> bool {
    reference.len() != x.len()
        || x.par_iter().zip(reference.par_iter()).any(|(a, b)| domain.min_image(a - b).norm_squared() > d * d)
}

/// The rows within `radius` of a marked row (the marked rows among them), in ascending order,
/// written to `rows`: the marked positions binned in cells of `radius`, every row tested
/// against those of its cell's stencil. Its cost is a pass over the rows, whatever the
/// neighbour service holds. `radius` is below half a periodic box.
pub fn rows_near(x: &[Vec2], domain: &Domain, marked: &[bool], radius: f64, rows: &mut Vec<usize>) {
    debug_assert_eq!(marked.len(), x.len());
    rows.clear();
    let xm: Vec<Vec2> = x.iter().zip(marked).filter(|&(_, &m)| m).map(|(p, _)| *p).collect();
    if xm.is_empty() {
        return;
    }
    let mut grid = CellGrid::default();
    grid.bin(&xm, domain, radius);
    let r2 = radius * radius;
    let near = |k: usize| {
        let mut hit = marked[k];
        if !hit {
            grid.for_each_in_stencil(grid.locate(x[k], domain), &mut |u| {
                hit = hit || domain.min_image(x[k] - xm[u]).norm_squared() < r2;
            });
        }
        hit
    };
    // rayon keeps the order of a filtered range: the rows stay ascending
    rows.par_extend((0..x.len()).into_par_iter().filter(|&k| near(k)));
}

/// Candidate pairs per parallel task of [`NeighborList::filter_from`].
const FILTER_CHUNK: usize = 4096;
/// `pair_new` of a candidate pair that is not kept.
const DROPPED: u32 = u32::MAX;

impl NeighborList {
    pub fn len(&self) -> usize {
        self.row_ptr.len().saturating_sub(1)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    #[inline]
    pub fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.row_ptr[i]..self.row_ptr[i + 1]
    }
    /// The entries of row i with j < i (pairs (j, i)), then those with j > i (pairs (i, j)): rows
    /// are sorted, and each list keeps its rows' counts of entries j < i.
    #[inline]
    pub fn split_row(&self, i: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let e = self.row(i);
        let mid = e.start + self.lower[i] as usize;
        debug_assert_eq!(mid - e.start, self.col[e.clone()].partition_point(|&j| (j as usize) < i));
        (e.start..mid, mid..e.end)
    }
    /// +1 if the CSR entry e of row i is the pair (i, j) with i < j, −1 otherwise.
    #[inline]
    pub fn sign_of(&self, i: usize, e: usize) -> f64 {
        if (self.col[e] as usize) > i {
            1.0
        } else {
            -1.0
        }
    }

    /// Rebuilds the list for positions `x` and cut-off radius `radius` from a cell list.
    pub fn build(&mut self, x: &[Vec2], domain: &Domain, radius: f64) {
        self.cells.bin(x, domain, radius);
        let grid = std::mem::take(&mut self.cells);
        if grid.stencil_is_distinct() {
            self.fill_scan(x.len(), &CellScan::new(&grid, x, domain, radius));
        } else {
            let r2 = radius * radius;
            let within = |i: usize, j: usize| j != i && domain.min_image(x[i] - x[j]).norm_squared() < r2;
            self.fill_scan(x.len(), &|i: usize, f: &mut dyn FnMut(u32)| {
                grid.for_each_candidate(i, &mut |j| {
                    if within(i, j) {
                        f(j as u32)
                    }
                })
            });
        }
        self.cells = grid;
    }

    /// The rows of `scan` (each row's columns j ≠ i within the radius, in any order) as sorted
    /// rows, then the pair numbering: one pass to count, one to fill and sort.
    fn fill_scan(&mut self, n: usize, scan: &(impl RowScan + Sync)) {
        self.row_ptr.clear();
        self.row_ptr.resize(n + 1, 0);
        self.row_ptr[1..].par_iter_mut().enumerate().for_each(|(i, c)| {
            let mut k = 0;
            scan.scan(i, &mut |_| k += 1);
            *c = k;
        });
        for i in 0..n {
            self.row_ptr[i + 1] += self.row_ptr[i];
        }
        let acc = self.row_ptr[n];
        // every entry below is overwritten: resize without clearing (no memset)
        resize_with_room(&mut self.col, acc, 0);
        for_each_row_mut(&mut self.col, &self.row_ptr, 0..n, &|i, row: &mut [u32]| {
            let mut k = 0;
            scan.scan(i, &mut |j| {
                row[k] = j;
                k += 1;
            });
            row.sort_unstable();
        });
        self.number_pairs(n);
    }

    /// Rebuilds the list from `cand`, a list of a larger radius: one distance test per candidate
    /// pair, then the kept pairs in their order and each row's kept entries in theirs. A subset
    /// keeps the order of the candidates' sorted rows and row-ordered pairs, so this is the list a
    /// cell-list build gives, numbering included, at a fraction of its cost (no cell stencil,
    /// half the tests, no search for the pair of an entry).
    fn filter_from(
        &mut self,
        cand: &NeighborList,
        scratch: &mut FilterScratch,
        x: &[Vec2],
        domain: &Domain,
        radius: f64,
    ) {
        let FilterScratch { pair_new, chunk_ptr } = scratch;
        let n = x.len();
        debug_assert_eq!(cand.len(), n, "candidates of another layout");
        let r2 = radius * radius;
        let cp = &cand.pairs;
        let nch = cp.len().div_ceil(FILTER_CHUNK);
        // 1. the test (1 kept, 0 not) and the kept count of each chunk, then the offsets. The
        // candidates' count drifts as particles move: the scratch takes room for more at once,
        // so that a drift past its first size allocates nothing (tests/allocations.rs)
        resize_with_room(pair_new, cp.len(), 0);
        chunk_ptr.clear();
        resize_with_room(chunk_ptr, nch + 1, 0);
        pair_new.par_chunks_mut(FILTER_CHUNK).zip(chunk_ptr[1..].par_iter_mut()).enumerate().for_each(
            |(c, (flags, count))| {
                let mut k = 0;
                for (o, &[i, j]) in flags.iter_mut().zip(&cp[c * FILTER_CHUNK..]) {
                    let kept = domain.min_image(x[i as usize] - x[j as usize]).norm_squared() < r2;
                    *o = kept as u32;
                    k += kept as usize;
                }
                *count = k;
            },
        );
        for c in 0..nch {
            chunk_ptr[c + 1] += chunk_ptr[c];
        }
        // 2. the new index of each candidate pair and the kept pairs, chunk by chunk
        resize_with_room(&mut self.pairs, chunk_ptr[nch], [0, 0]);
        let chunk_ptr: &[usize] = chunk_ptr;
        pair_new.par_chunks_mut(FILTER_CHUNK).enumerate().for_each(|(c, ids)| {
            let mut next = chunk_ptr[c] as u32;
            for id in ids.iter_mut() {
                *id = if *id == 1 {
                    next += 1;
                    next - 1
                } else {
                    DROPPED
                };
            }
        });
        let pn: &[u32] = pair_new;
        // the kept pairs of chunk c fill its segment chunk_ptr[c]..chunk_ptr[c + 1]
        let mut none = vec![(); self.pairs.len()];
        for_each_row_mut2(&mut self.pairs, &mut none, chunk_ptr, 0..nch, 1, &|c, out, _| {
            let chunk = c * FILTER_CHUNK..((c + 1) * FILTER_CHUNK).min(cp.len());
            for (o, p) in out.iter_mut().zip(chunk.filter(|&p| pn[p] != DROPPED)) {
                *o = cp[p];
            }
        });
        // 3. rows: the candidate entries whose pair is kept
        self.row_ptr.clear();
        self.row_ptr.resize(n + 1, 0);
        // with each row's count of kept entries j < i (rows stay sorted), for `split_row`
        self.lower.resize(n, 0);
        self.row_ptr[1..].par_iter_mut().zip(self.lower.par_iter_mut()).enumerate().for_each(|(i, (count, low))| {
            let e = cand.row(i);
            let kept = cand.col[e.clone()].iter().zip(&cand.pair_of[e]).filter(|(_, &p)| pn[p as usize] != DROPPED);
            let (mut k, mut below) = (0usize, 0u32);
            for (&j, _) in kept {
                k += 1;
                below += ((j as usize) < i) as u32;
            }
            (*count, *low) = (k, below);
        });
        for i in 0..n {
            self.row_ptr[i + 1] += self.row_ptr[i];
        }
        let acc = self.row_ptr[n];
        // every entry below is overwritten: resize without clearing (no memset)
        resize_with_room(&mut self.col, acc, 0);
        resize_with_room(&mut self.pair_of, acc, 0);
        for_each_row_mut2(&mut self.col, &mut self.pair_of, &self.row_ptr, 0..n, 512, &|i, col, pair_of| {
            let e = cand.row(i);
            let kept = cand.col[e.clone()].iter().zip(&cand.pair_of[e]).filter(|(_, &p)| pn[p as usize] != DROPPED);
            for ((c, q), (&j, &p)) in col.iter_mut().zip(pair_of.iter_mut()).zip(kept) {
                *c = j;
                *q = pn[p as usize];
            }
        });
    }

    /// From sorted rows: the count of entries j < i per row, the pairs (i, j > i) in row order
    /// and every entry's pair.
    fn number_pairs(&mut self, n: usize) {
        let acc = self.row_ptr[n];
        let mut lower = std::mem::take(&mut self.lower);
        lower.resize(n, 0);
        lower.par_iter_mut().enumerate().for_each(|(i, low)| {
            let e = self.row(i);
            *low = self.col[e].partition_point(|&j| (j as usize) < i) as u32;
        });
        self.lower = lower;

        // Pair numbering: pairs (i, j > i) in row order; pair_start[i]..pair_start[i + 1] are i's.
        self.pair_start.clear();
        self.pair_start.reserve(n + 1);
        let mut np = 0usize;
        for i in 0..n {
            self.pair_start.push(np);
            np += self.row_ptr[i + 1] - self.row_ptr[i] - self.lower[i] as usize;
        }
        self.pair_start.push(np);
        resize_with_room(&mut self.pairs, np, [0, 0]);
        resize_with_room(&mut self.pair_of, acc, 0);
        let (row_ptr, col, lower, pair_start) = (&self.row_ptr, &self.col, &self.lower, &self.pair_start);
        for_each_row_mut(&mut self.pairs, pair_start, 0..n, &|i, out: &mut [[u32; 2]]| {
            let upper = &col[row_ptr[i] + lower[i] as usize..row_ptr[i + 1]];
            for (o, &j) in out.iter_mut().zip(upper) {
                *o = [i as u32, j];
            }
        });
        for_each_row_mut(&mut self.pair_of, row_ptr, 0..n, &|i, out: &mut [u32]| {
            let lo = lower[i] as usize;
            for (k, o) in out.iter_mut().enumerate() {
                let j = col[row_ptr[i] + k] as usize;
                *o = if k >= lo {
                    (pair_start[i] + (k - lo)) as u32
                } else {
                    let rj = &col[row_ptr[j]..row_ptr[j + 1]];
                    let kk = rj.binary_search(&(i as u32)).expect("neighbour rows are symmetric");
                    (pair_start[j] + (kk - lower[j] as usize)) as u32
                };
            }
        });
    }
}

impl CellGrid {
    /// Bins `x` into cells of at least `radius` (the box on periodic axes, the positions' span
    /// on the others), in index order within a cell.
    fn bin(&mut self, x: &[Vec2], domain: &Domain, radius: f64) {
        let g = self;
        let mut lo = domain.lo;
        let mut hi = domain.hi;
        for a in 0..2 {
            if !domain.periodic[a] {
                // Non-periodic axis: the grid spans the particles.
                lo[a] = x.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min);
                hi[a] = x.iter().map(|p| p[a]).fold(f64::NEG_INFINITY, f64::max) + 1e-12;
            }
            let len = (hi[a] - lo[a]).max(radius);
            g.n[a] = ((len / radius).floor() as usize).max(1);
            if domain.periodic[a] {
                // With fewer than 3 cells the stencil visits every cell once (see `axis_cells`);
                // the minimum image stays unique while the radius is below half the box.
                assert!(2.0 * radius < len, "periodic box narrower than two search radii");
            }
            g.size[a] = len / g.n[a] as f64;
        }
        g.origin = lo;
        let ncell = g.n[0] * g.n[1];
        let mut cells = std::mem::take(&mut g.cell_of);
        cells.clear();
        cells.extend(x.iter().map(|p| g.locate(*p, domain) as u32));
        g.cell_of = cells;
        // Counting sort into cells.
        g.start.clear();
        g.start.resize(ncell + 1, 0);
        for &c in &g.cell_of {
            g.start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            g.start[c + 1] += g.start[c];
        }
        g.items.clear();
        g.items.resize(x.len(), 0);
        g.fill.clear();
        g.fill.extend_from_slice(&g.start);
        for (i, &c) in g.cell_of.iter().enumerate() {
            g.items[g.fill[c as usize]] = i as u32;
            g.fill[c as usize] += 1;
        }
        g.periodic = domain.periodic;
        g.len = domain.length();
        g.xs.clear();
        g.xs.extend(g.items.iter().map(|&i| domain.wrap(x[i as usize])));
    }

    /// The cell of `p`: wrapped on periodic axes, the nearest one off the grid's span on the
    /// others (a cell is at least the binning radius wide, so every binned position within
    /// that radius of `p` is in its stencil).
    #[inline]
    fn locate(&self, p: Vec2, domain: &Domain) -> usize {
        let p = domain.wrap(p);
        let cx = (((p[0] - self.origin[0]) / self.size[0]).floor().max(0.0) as usize).min(self.n[0] - 1);
        let cy = (((p[1] - self.origin[1]) / self.size[1]).floor().max(0.0) as usize).min(self.n[1] - 1);
        cx + self.n[0] * cy
    }

    /// Calls `f(j)` for every binned j in the 3 × 3 stencil of cell `c`.
    #[inline]
    fn for_each_in_stencil(&self, c: usize, f: &mut dyn FnMut(usize)) {
        let (cx, cy) = (c % self.n[0], c / self.n[0]);
        let (xs, nx) = self.axis_cells(0, cx);
        let (ys, ny) = self.axis_cells(1, cy);
        for &yy in &ys[..ny] {
            for &xx in &xs[..nx] {
                let cell = xx + self.n[0] * yy;
                for &j in &self.items[self.start[cell]..self.start[cell + 1]] {
                    f(j as usize);
                }
            }
        }
    }

    /// Calls `f(j)` for every candidate j of binned position i (its cell's stencil).
    #[inline]
    fn for_each_candidate(&self, i: usize, f: &mut dyn FnMut(usize)) {
        self.for_each_in_stencil(self.cell_of[i] as usize, f)
    }

    /// Whether the stencil k−1, k, k+1 holds three distinct cells on every periodic axis (the
    /// grid of [`CellScan`]).
    fn stencil_is_distinct(&self) -> bool {
        (0..2).all(|a| !self.periodic[a] || self.n[a] >= 3)
    }

    /// Cell k along axis a and the shift that takes a wrapped position in it to the image beside
    /// cells 0..n (k = −1 or n on a periodic axis); `None` off a non-periodic axis.
    #[inline]
    fn shifted(&self, a: usize, k: isize) -> Option<(usize, f64)> {
        let n = self.n[a] as isize;
        if k < 0 {
            self.periodic[a].then(|| ((k + n) as usize, self.len[a]))
        } else if k >= n {
            self.periodic[a].then(|| ((k - n) as usize, -self.len[a]))
        } else {
            Some((k as usize, 0.0))
        }
    }

    /// The distinct cells k−1, k, k+1 along axis a (wrapped on periodic axes, clipped otherwise).
    #[inline]
    fn axis_cells(&self, a: usize, k: usize) -> ([usize; 3], usize) {
        let mut out = [0usize; 3];
        let mut m = 0;
        for d in -1isize..=1 {
            if let Some(c) = self.axis(a, k as isize + d) {
                if !out[..m].contains(&c) {
                    out[m] = c;
                    m += 1;
                }
            }
        }
        (out, m)
    }

    #[inline]
    fn axis(&self, a: usize, k: isize) -> Option<usize> {
        let n = self.n[a] as isize;
        if self.periodic[a] {
            Some(k.rem_euclid(n) as usize)
        } else if k < 0 || k >= n {
            None
        } else {
            Some(k as usize)
        }
    }
}

/// The neighbour service: a candidate list with a Verlet skin, shared by every stage, from which
/// each call filters the exact list of its positions and radius. The cell list is rebuilt only
/// when the candidates cannot be trusted for a call (see [`NeighborSearch::update`]).
#[derive(Default, Clone, Debug)]
pub struct NeighborSearch {
    candidates: NeighborList,
    /// Positions of the last cell-list build.
    x_ref: Vec<Vec2>,
    /// Radius of the candidate list.
    radius: f64,
    /// Number of cell-list rebuilds so far.
    pub rebuilds: u64,
    scratch: RelabelScratch,
    filter: FilterScratch,
    /// Positions of the last filter of [`NeighborSearch::update_loose`] (empty: none valid),
    /// and its radius (also the least radius a rebuild is made for, see `update`).
    loose_ref: Vec<Vec2>,
    loose_radius: f64,
}

impl NeighborSearch {
    /// Skin as a fraction of the cut-off radius of the call that rebuilds.
    pub const SKIN: f64 = 0.15;

    /// Writes into `out` the exact list of the positions `x` for the cut-off `radius`. The
    /// candidates (radius R_c, built at x_ref) hold every pair closer than `radius` while no
    /// particle has moved further than (R_c − radius)/2 from x_ref; otherwise they are rebuilt
    /// first, at `x` with R_c = (1 + SKIN)·max(radius, the loose list's radius).
    pub fn update(&mut self, x: &[Vec2], domain: &Domain, radius: f64, out: &mut NeighborList) {
        let margin = 0.5 * (self.radius - radius);
        let stale = margin < 0.0 || moved_beyond(x, &self.x_ref, domain, margin);
        if stale {
            self.rebuild(x, domain, radius);
        }
        out.filter_from(&self.candidates, &mut self.filter, x, domain, radius);
    }

    /// Writes into `out` a list that holds every pair closer than `radius` at `x`, and may hold
    /// pairs up to `radius + slack`: the exact list of radius + slack at positions no particle
    /// has moved more than slack/2 from. `out` is kept as it is while that holds, so that the
    /// stages of a time step share one filter; `out` must be the list of the last such call
    /// (the right-hand side's). A caller must accept the pairs at r ≥ radius: the kernel and its
    /// derivatives vanish there, so each adds an exact zero to every kernel sum. Returns whether
    /// `out` was filtered again.
    pub fn update_loose(
        &mut self,
        x: &[Vec2],
        domain: &Domain,
        radius: f64,
        slack: f64,
        out: &mut NeighborList,
    ) -> bool {
        let wide = radius + slack;
        let valid =
            self.loose_radius == wide && out.len() == x.len() && !moved_beyond(x, &self.loose_ref, domain, 0.5 * slack);
        if valid {
            return false;
        }
        self.update(x, domain, wide, out);
        self.loose_ref.clear();
        self.loose_ref.extend_from_slice(x);
        self.loose_radius = wide;
        true
    }

    /// A list whose row i holds, in ascending order, every j ≠ i with |p_i − q_j| < `radius`, and
    /// possibly more (up to the candidates' radius): the candidates as they are, when they hold
    /// all such pairs, else the candidates rebuilt at `q`. For a caller that tests the distance of
    /// each entry itself: the MLS fit at moved positions `p` over the old positions `q`. Every
    /// such pair is a candidate when max_i |p_i − x_ref,i| + max_j |q_j − x_ref,j| + radius is
    /// below the candidates' radius (the triangle inequality).
    pub fn covering(&mut self, p: &[Vec2], q: &[Vec2], domain: &Domain, radius: f64) -> &NeighborList {
        debug_assert_eq!(p.len(), q.len());
        let far = |y: &[Vec2], z: &[Vec2]| {
            y.par_iter().zip(z.par_iter()).map(|(a, b)| domain.min_image(a - b).norm()).reduce(|| 0.0, f64::max)
        };
        let held = self.x_ref.len() == q.len()
            && far(p, &self.x_ref) + far(q, &self.x_ref) < (self.radius - radius) * (1.0 - 1e-9);
        if !held {
            // at q, as wide as the farthest pair asked for
            self.rebuild(q, domain, radius + far(p, q));
        }
        &self.candidates
    }

    /// Rebuilds the candidates at `x` for pairs up to `reach`, with the skin: R_c = (1 + SKIN)·
    /// max(reach, the loose list's radius). Every rebuild is at least as wide as the loose list's,
    /// whoever asks: the candidates (and the buffers sized by them) do not depend on which caller
    /// found them stale.
    fn rebuild(&mut self, x: &[Vec2], domain: &Domain, reach: f64) {
        let rc = reach.max(self.loose_radius) * (1.0 + Self::SKIN);
        self.candidates.build(x, domain, rc);
        self.x_ref.clear();
        self.x_ref.extend_from_slice(x);
        self.radius = rc;
        self.rebuilds += 1;
    }

    /// Forgets the list of [`NeighborSearch::update_loose`]: its next call filters again (for a
    /// caller that has written another list into it).
    pub fn forget_loose(&mut self) {
        self.loose_ref.clear();
    }

    /// Forgets the candidate list: the next update rebuilds it. For a change of the rows that
    /// the position test cannot see (rows removed and others added in their place).
    pub fn invalidate(&mut self) {
        self.x_ref.clear();
        self.loose_ref.clear();
    }

    /// Carries the candidate list through a re-layout of the rows that may remove, reorder and
    /// add rows (an inlet's or outlet's step, a rank's rows after an exchange): new row i was old
    /// row `old_of_new[i]`, or is new (`None`) at `x[i]`. Kept rows stay candidates of each
    /// other. A new row's candidates are the rows within the candidate radius of it at the
    /// reference positions (the kept rows' positions of the last build, its own now), found in a
    /// cell list of those and added to both rows; then no pair closer than the call's radius is missing
    /// while no row has moved by more than the margin from its reference position, the test
    /// [`NeighborSearch::update`] makes, so its list is still exactly a fresh build's.
    pub fn carry(&mut self, old_of_new: &[Option<usize>], x: &[Vec2], domain: &Domain) {
        let (n, old) = (old_of_new.len(), |i: usize| old_of_new[i]);
        // the rows the loose list numbers are gone
        self.loose_ref.clear();
        let n_old = self.x_ref.len();
        if n_old == 0 || self.candidates.len() != n_old {
            self.x_ref.clear();
            return;
        }
        let (s, c) = (&mut self.scratch, &mut self.candidates);
        s.new_of_old.clear();
        s.new_of_old.resize(n_old, u32::MAX);
        for i in 0..n {
            if let Some(o) = old(i) {
                s.new_of_old[o] = i as u32;
            }
        }
        s.x.clear();
        s.x.reserve(self.x_ref.capacity());
        s.x.extend((0..n).map(|i| match old(i) {
            Some(o) => self.x_ref[o],
            None => x[i],
        }));
        // the new rows' candidates, as (row, column) entries of both rows
        s.added.clear();
        if (0..n).any(|i| old(i).is_none()) {
            let r2 = self.radius * self.radius;
            c.cells.bin(&s.x, domain, self.radius);
            let (xr, added) = (&s.x, &mut s.added);
            for i in (0..n).filter(|&i| old(i).is_none()) {
                c.cells.for_each_candidate(i, &mut |j| {
                    if j != i && domain.min_image(xr[i] - xr[j]).norm_squared() < r2 {
                        added.push([i as u32, j as u32]);
                        if old(j).is_some() {
                            added.push([j as u32, i as u32]);
                        }
                    }
                });
            }
            added.sort_unstable();
        }
        // the buffers swap with the candidates' below: each keeps at least the other's room, so
        // that neither has to grow at the next build (tests/allocations.rs)
        s.row_ptr.clear();
        s.row_ptr.reserve(c.row_ptr.capacity());
        s.col.clear();
        s.col.reserve(c.col.capacity());
        s.row_ptr.push(0);
        let mut a = 0;
        for i in 0..n {
            if let Some(o) = old(i) {
                s.col.extend(c.col[c.row(o)].iter().map(|&j| s.new_of_old[j as usize]).filter(|&j| j != u32::MAX));
            }
            while a < s.added.len() && s.added[a][0] as usize == i {
                s.col.push(s.added[a][1]);
                a += 1;
            }
            s.row_ptr.push(s.col.len());
        }
        // a reordering map or added rows leave rows unsorted; `filter_from` reads sorted rows
        // and their pairs
        for_each_row_mut(&mut s.col, &s.row_ptr, 0..n, &|_, row: &mut [u32]| row.sort_unstable());
        // the swap keeps every buffer for the next build
        std::mem::swap(&mut c.row_ptr, &mut s.row_ptr);
        std::mem::swap(&mut c.col, &mut s.col);
        std::mem::swap(&mut self.x_ref, &mut s.x);
        c.number_pairs(n);
    }
}

/// Buffers of [`NeighborSearch::carry`], kept between calls.
#[derive(Default, Clone, Debug)]
struct RelabelScratch {
    new_of_old: Vec<u32>,
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    x: Vec<Vec2>,
    added: Vec<[u32; 2]>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(x: &[Vec2], d: &Domain, r: f64) -> Vec<Vec<u32>> {
        (0..x.len())
            .map(|i| {
                (0..x.len())
                    .filter(|&j| j != i && d.min_image(x[i] - x[j]).norm_squared() < r * r)
                    .map(|j| j as u32)
                    .collect()
            })
            .collect()
    }

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
    }

    /// After removing and reordering rows, a carried Verlet list gives exactly the list of a
    /// fresh build, without a cell-list rebuild.
    #[test]
    fn carry_through_removal_and_reordering_is_exact() {
        let d = Domain { lo: Vec2::zeros(), hi: Vec2::new(1.0, 1.0), periodic: [false, false] };
        let mut seed = 7u64;
        let x: Vec<Vec2> = (0..400).map(|_| Vec2::new(lcg(&mut seed), lcg(&mut seed))).collect();
        let r = 0.12;
        let (mut v, mut list) = (NeighborSearch::default(), NeighborList::default());
        v.update(&x, &d, r, &mut list);
        // drop every 7th row, move the last 20 rows to the front
        let mut order: Vec<usize> = (0..x.len()).filter(|i| i % 7 != 3).collect();
        order.rotate_right(20);
        let y: Vec<Vec2> = order.iter().map(|&o| x[o] + Vec2::new(0.001, -0.002)).collect();
        let before = v.rebuilds;
        v.carry(&order.iter().map(|&o| Some(o)).collect::<Vec<_>>(), &y, &d);
        v.update(&y, &d, r, &mut list);
        assert_eq!(v.rebuilds, before, "carry forced a rebuild");
        let b = brute(&y, &d, r);
        for i in 0..y.len() {
            assert_eq!(&list.col[list.row(i)], &b[i][..], "row {i}");
        }
        v.invalidate();
        v.update(&y, &d, r, &mut list);
        assert_eq!(v.rebuilds, before + 1);
    }

    /// Through a re-layout that removes, keeps and adds rows (a rank's exchange), a carried
    /// Verlet list gives exactly a fresh build's list, numbering included, without a cell-list
    /// rebuild; also after the rows move on by nearly the margin.
    #[test]
    fn carry_through_removal_and_addition_is_exact() {
        let d = Domain { lo: Vec2::zeros(), hi: Vec2::new(1.0, 1.0), periodic: [true, false] };
        let mut seed = 9u64;
        let x: Vec<Vec2> = (0..600).map(|_| Vec2::new(lcg(&mut seed), lcg(&mut seed))).collect();
        let r = 0.1;
        let (mut v, mut list) = (NeighborSearch::default(), NeighborList::default());
        v.update(&x, &d, r, &mut list);
        let margin = 0.5 * r * NeighborSearch::SKIN;
        // every rows moves by up to margin/3; rows i % 5 == 1 leave; 80 new rows arrive,
        // interleaved with the kept ones
        let step = |s: &mut u64| Vec2::new(lcg(s) - 0.5, lcg(s) - 0.5) * (margin / 1.5);
        let mut map = Vec::new();
        let mut y = Vec::new();
        for (i, p) in x.iter().enumerate() {
            if i % 5 != 1 {
                map.push(Some(i));
                y.push(d.wrap(p + step(&mut seed)));
            }
            if i % 7 == 2 && y.len() < 700 {
                map.push(None);
                y.push(Vec2::new(lcg(&mut seed), lcg(&mut seed)));
            }
        }
        let added = map.iter().filter(|o| o.is_none()).count();
        assert!(added > 50, "{added} rows added");
        let before = v.rebuilds;
        v.carry(&map, &y, &d);
        for k in 0..2 {
            v.update(&y, &d, r, &mut list);
            assert_eq!(v.rebuilds, before, "the carried list was rebuilt (move {k})");
            let mut fresh = NeighborList::default();
            fresh.build(&y, &d, r);
            assert_same(&list, &fresh);
            // the kept rows move on, to at most 2/3 of the margin from where they were built,
            // the new ones by up to 1/3 of it from where they arrived
            for p in &mut y {
                *p = d.wrap(*p + step(&mut seed) * 0.5);
            }
        }
    }

    fn check(x: &[Vec2], d: &Domain, r: f64) {
        let mut nl = NeighborList::default();
        nl.build(x, d, r);
        let b = brute(x, d, r);
        for i in 0..x.len() {
            assert_eq!(&nl.col[nl.row(i)], &b[i][..], "row {i}");
        }
        // Every pair appears once, and pair_of/sign_of are consistent.
        let mut seen = vec![0u8; nl.pairs.len()];
        for i in 0..x.len() {
            for e in nl.row(i) {
                let p = nl.pairs[nl.pair_of[e] as usize];
                let j = nl.col[e];
                if nl.sign_of(i, e) > 0.0 {
                    assert_eq!(p, [i as u32, j]);
                } else {
                    assert_eq!(p, [j, i as u32]);
                }
                seen[nl.pair_of[e] as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&s| s == 2));
    }

    #[test]
    fn equals_brute_force_periodic_random() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 0.7), periodic: [true, true] };
        let mut s = 7;
        let x: Vec<Vec2> = (0..500).map(|_| Vec2::new(lcg(&mut s), 0.7 * lcg(&mut s))).collect();
        check(&x, &d, 0.21);
        let d2 = Domain { periodic: [true, false], ..d };
        check(&x, &d2, 0.13);
        let d3 = Domain { periodic: [false, false], ..d };
        check(&x, &d3, 0.3);
    }

    /// Runge–Kutta stage positions lie up to a step's travel outside the box, and a lattice whose
    /// spacing and offset are not binary-exact puts many pairs within round-off of the cut-off:
    /// the cell scan (image shifts from wrapped positions) still gives brute force's minimum-image
    /// rows, the band near the cut-off decided by the exact test.
    #[test]
    fn cell_scan_outside_the_box_and_at_the_cutoff() {
        let d = Domain { lo: Vec2::new(-0.3, 0.1), hi: Vec2::new(0.7, 0.8), periodic: [true, true] };
        let mut s = 11;
        let x: Vec<Vec2> = (0..600).map(|_| Vec2::new(-0.35 + 1.1 * lcg(&mut s), 0.05 + 0.8 * lcg(&mut s))).collect();
        check(&x, &d, 0.19);
        check(&x, &Domain { periodic: [false, true], ..d }, 0.19);
        let dx = 0.1 / 3.0;
        let (nx, ny) = (30, 21);
        let lattice = Domain {
            lo: Vec2::new(-0.3, 0.1),
            hi: Vec2::new(-0.3 + nx as f64 * dx, 0.1 + ny as f64 * dx),
            periodic: [true, true],
        };
        let x: Vec<Vec2> = (0..nx * ny)
            .map(|k| Vec2::new(-0.3 + (k % nx) as f64 * dx + 0.5 * dx, 0.1 + (k / nx) as f64 * dx + 0.5 * dx))
            .collect();
        for r in [2.0 * dx, 3.0 * dx, 5f64.sqrt() * dx] {
            check(&x, &lattice, r);
        }
    }

    /// Boxes only 2–3 search radii wide (one or two cells per axis) still match brute force.
    #[test]
    fn narrow_periodic_boxes() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [true, true] };
        let mut s = 5;
        let x: Vec<Vec2> = (0..200).map(|_| Vec2::new(lcg(&mut s), lcg(&mut s))).collect();
        check(&x, &d, 0.49);
        check(&x, &d, 0.4);
        check(&x, &d, 0.34);
    }

    /// Lattice points at exactly the cut-off distance are excluded (r < R strictly), also across
    /// periodic edges; points just inside are included.
    #[test]
    fn cutoff_and_periodic_edges() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [true, true] };
        let dx = 0.125; // binary-exact spacing: r = 2dx is exactly representable
        let mut x = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                x.push(Vec2::new(i as f64 * dx, j as f64 * dx));
            }
        }
        let r = 2.0 * dx;
        let mut nl = NeighborList::default();
        nl.build(&x, &d, r);
        // In a square lattice, neighbours with r < 2dx are the 8 of the 3x3 block (r = dx, √2 dx).
        for i in 0..x.len() {
            assert_eq!(nl.row(i).len(), 8, "particle {i}");
        }
        check(&x, &d, r);
        check(&x, &d, r * (1.0 + 1e-12));
        // Particle 0 at the corner sees particle at (7dx, 7dx) across both edges.
        assert!(nl.col[nl.row(0)].contains(&63));
    }

    fn assert_same(a: &NeighborList, b: &NeighborList) {
        assert_eq!(a.row_ptr, b.row_ptr);
        assert_eq!(a.col, b.col);
        assert_eq!(a.pair_of, b.pair_of);
        assert_eq!(a.pairs, b.pairs);
    }

    /// The service's list equals a fresh build after every move, with and without rebuilds.
    #[test]
    fn search_equals_fresh_build() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [true, true] };
        let mut s = 3;
        let mut x: Vec<Vec2> = (0..400).map(|_| Vec2::new(lcg(&mut s), lcg(&mut s))).collect();
        let v: Vec<Vec2> = (0..400).map(|_| Vec2::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5)).collect();
        let (mut search, mut list) = (NeighborSearch::default(), NeighborList::default());
        for _ in 0..30 {
            search.update(&x, &d, 0.2, &mut list);
            let mut fresh = NeighborList::default();
            fresh.build(&x, &d, 0.2);
            assert_same(&list, &fresh);
            for (p, w) in x.iter_mut().zip(&v) {
                *p = d.wrap(*p + w * 0.01);
            }
        }
        assert!(search.rebuilds > 1 && search.rebuilds < 30, "rebuilds {}", search.rebuilds);
    }

    /// `covering`: every pair (i, j) with |p_i − q_j| < r is in row i, rows ascending, both while
    /// the candidates built earlier hold it (no rebuild) and when they do not (a rebuild at q).
    #[test]
    fn covering_holds_every_old_neighbour_of_the_moved_positions() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [true, false] };
        let mut s = 17;
        let r = 0.1;
        let x: Vec<Vec2> = (0..600).map(|_| Vec2::new(lcg(&mut s), lcg(&mut s))).collect();
        let (mut search, mut out) = (NeighborSearch::default(), NeighborList::default());
        search.update(&x, &d, r, &mut out);
        let built = search.rebuilds;
        let check = |list: &NeighborList, p: &[Vec2], q: &[Vec2]| {
            for (i, pi) in p.iter().enumerate() {
                let row = &list.col[list.row(i)];
                assert!(row.windows(2).all(|w| w[0] < w[1]), "row {i} not ascending");
                for (j, qj) in q.iter().enumerate() {
                    if j != i && d.min_image(pi - qj).norm() < r {
                        assert!(row.binary_search(&(j as u32)).is_ok(), "row {i} lacks {j}");
                    }
                }
            }
        };
        // old positions drifted a little from the build, new ones a little more: held as they are
        let shift = |z: &[Vec2], s: &mut u64, by: f64| -> Vec<Vec2> {
            z.iter().map(|a| d.wrap(a + Vec2::new(lcg(s) - 0.5, lcg(s) - 0.5) * by)).collect()
        };
        let q = shift(&x, &mut s, 0.004);
        let p = shift(&q, &mut s, 0.008);
        check(search.covering(&p, &q, &d, r), &p, &q);
        assert_eq!(search.rebuilds, built, "held by the candidates, yet rebuilt");
        // moved by more than the skin: rebuilt at q, and it still holds them
        let p = shift(&q, &mut s, 0.08);
        check(search.covering(&p, &q, &d, r), &p, &q);
        assert_eq!(search.rebuilds, built + 1);
    }

    /// `rows_near` holds exactly the rows within its radius of a marked row, in ascending
    /// order, in a box periodic on one axis, with marked rows by both edges.
    #[test]
    fn rows_near_are_the_rows_within_the_radius_of_a_marked_one() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [true, false] };
        let mut s = 23;
        let x: Vec<Vec2> = (0..800).map(|_| Vec2::new(lcg(&mut s), lcg(&mut s))).collect();
        let marked: Vec<bool> = x.iter().map(|p| p[0] < 0.05 || p[0] > 0.97 || (p[1] > 0.6 && p[1] < 0.65)).collect();
        let mut rows = Vec::new();
        for r in [0.03, 0.11] {
            rows_near(&x, &d, &marked, r, &mut rows);
            let want: Vec<usize> = (0..x.len())
                .filter(|&k| marked[k] || (0..x.len()).any(|u| marked[u] && d.min_image(x[u] - x[k]).norm() < r))
                .collect();
            assert_eq!(rows, want, "radius {r}");
            assert!(rows.len() < x.len());
        }
    }

    /// The right-hand side's loose list: the list of r + slack when filtered; kept while no
    /// particle has moved more than slack/2, and then still holding every pair closer than r;
    /// filtered again when one has, after a re-layout, for another slack, or when forgotten.
    #[test]
    fn loose_list_holds_every_pair_while_valid_and_is_filtered_again_after() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [true, true] };
        let mut s = 13;
        let x: Vec<Vec2> = (0..600).map(|_| Vec2::new(lcg(&mut s), lcg(&mut s))).collect();
        let (r, slack) = (0.1, 0.004);
        let mut search = NeighborSearch::default();
        let mut out = NeighborList::default();
        assert!(search.update_loose(&x, &d, r, slack, &mut out), "the first call filters");
        let mut wide = NeighborList::default();
        wide.build(&x, &d, r + slack);
        assert_same(&out, &wide);
        // every particle moved by less than slack/2: the list is kept and still holds every pair
        // closer than r
        let mut moved = 0.0f64;
        let y: Vec<Vec2> = x
            .iter()
            .map(|p| {
                let m = Vec2::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5) * (0.99 * slack / 2.0_f64.sqrt());
                moved = moved.max(m.norm());
                d.wrap(p + m)
            })
            .collect();
        assert!(moved < 0.5 * slack && moved > 0.3 * slack, "moved {moved}");
        assert!(!search.update_loose(&y, &d, r, slack, &mut out), "kept within slack/2");
        let b = brute(&y, &d, r);
        for (i, near) in b.iter().enumerate() {
            let row = &out.col[out.row(i)];
            assert!(near.iter().all(|j| row.binary_search(j).is_ok()), "row {i} lost a pair closer than r");
        }
        // one particle beyond slack/2: filtered again, exactly the list of r + slack
        let mut z = y.clone();
        z[7] = d.wrap(x[7] + Vec2::new(0.51 * slack, 0.0));
        assert!(search.update_loose(&z, &d, r, slack, &mut out));
        wide.build(&z, &d, r + slack);
        assert_same(&out, &wide);
        // a re-layout forgets it, and so does another radius
        search.carry(&(0..z.len()).map(Some).collect::<Vec<_>>(), &z, &d);
        assert!(search.update_loose(&z, &d, r, slack, &mut out));
        assert!(search.update_loose(&z, &d, r, 2.0 * slack, &mut out));
        assert!(!search.update_loose(&z, &d, r, 2.0 * slack, &mut out));
        search.forget_loose();
        assert!(search.update_loose(&z, &d, r, 2.0 * slack, &mut out));
    }

    /// Callers sharing the service with their own positions and radii (the right-hand side at
    /// x, IIPS at shifted positions y, MLS at a larger radius) each get a fresh build's list,
    /// in any order of calls.
    #[test]
    fn shared_by_callers_with_other_positions_and_radii() {
        let d = Domain { lo: Vec2::new(0.0, 0.0), hi: Vec2::new(1.0, 1.0), periodic: [true, false] };
        let mut s = 11;
        let x: Vec<Vec2> = (0..500).map(|_| Vec2::new(lcg(&mut s), lcg(&mut s))).collect();
        let y: Vec<Vec2> =
            x.iter().map(|p| d.wrap(p + Vec2::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5) * 0.008)).collect();
        let mut search = NeighborSearch::default();
        let (mut a, mut b, mut c) = (NeighborList::default(), NeighborList::default(), NeighborList::default());
        for (pos, r, out) in [(&x, 0.1, &mut a), (&y, 0.1, &mut b), (&x, 0.125, &mut c)] {
            search.update(pos, &d, r, out);
            let mut fresh = NeighborList::default();
            fresh.build(pos, &d, r);
            assert_same(out, &fresh);
        }
        // y is within 0.0057 of x, less than (0.115 − 0.1)/2: IIPS's call reused the candidates;
        // MLS's larger radius rebuilt them
        assert_eq!(search.rebuilds, 2);
    }
}
