//! The IIPS matrix S (S-13) in 2×2 symmetric blocks: one block row per unknown particle, one
//! block per (particle, neighbour) pair and one diagonal block, each block stored as its three
//! distinct entries (s_xx, s_xy, s_yy) beside its block column.
//!
//! Why not faer's scalar CSC (what IIPS assembled before): S = Sᵀ and every block is symmetric
//! (the kernel Hessian is), so a block costs 32 bytes here against 48 (4 values and 4 row
//! indices), the two rows of a block row are summed in one pass (two independent chains instead
//! of one), and the buffers are reused across outer iterations instead of allocated each time.
//! The product sums every row in the same order as the scalar CSC product did (block column by
//! block column, x then y), so the results are the same to the bit. [`BlockSym::to_csc`] gives
//! faer's form for faer's solvers and the tests.

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use rayon::prelude::*;

/// One stored block: its block column and (s_xx, s_xy, s_yy).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Block {
    pub v: [f64; 3],
    pub col: u32,
}

/// A square sparse matrix of 2×2 symmetric blocks, CSR by block rows (block columns ascending
/// within a row). Unknown 2k is the x component of block k, 2k + 1 its y component.
#[derive(Clone, Debug, Default)]
pub struct BlockSym {
    /// Block row k holds `blocks[row_ptr[k]..row_ptr[k + 1]]`.
    pub row_ptr: Vec<usize>,
    pub blocks: Vec<Block>,
}

impl BlockSym {
    /// Number of block rows.
    pub fn block_rows(&self) -> usize {
        self.row_ptr.len().saturating_sub(1)
    }

    /// Number of scalar unknowns (2 per block row).
    pub fn dim(&self) -> usize {
        2 * self.block_rows()
    }

    /// Sets the row layout from the number of blocks of each row and sizes the block storage
    /// (contents unspecified until [`BlockSym::fill_rows`]); reuses the buffers.
    pub fn set_layout(&mut self, counts: impl Iterator<Item = usize>) {
        self.row_ptr.clear();
        self.row_ptr.push(0);
        let mut total = 0;
        for c in counts {
            total += c;
            self.row_ptr.push(total);
        }
        self.blocks.resize(total, Block::default());
    }

    /// Fills every block row k with `f(k, row)` in parallel.
    pub fn fill_rows(&mut self, f: &(impl Fn(usize, &mut [Block]) + Sync)) {
        let rows = 0..self.block_rows();
        crate::neighbors::for_each_row_mut(&mut self.blocks, &self.row_ptr, rows, f);
    }

    /// out = S x, row-parallel and deterministic.
    pub fn apply(&self, x: &[f64], out: &mut [f64]) {
        const ROWS: usize = 128;
        let (ptr, blocks) = (&self.row_ptr, &self.blocks);
        out.par_chunks_mut(2 * ROWS).enumerate().for_each(|(c, chunk)| {
            for (r, o) in chunk.chunks_exact_mut(2).enumerate() {
                let k = c * ROWS + r;
                // −0.0 is the identity of addition, as in `Iterator::sum`.
                let (mut ax, mut ay) = (-0.0f64, -0.0f64);
                for b in &blocks[ptr[k]..ptr[k + 1]] {
                    let j = 2 * b.col as usize;
                    let (xj, yj) = (x[j], x[j + 1]);
                    ax += b.v[0] * xj;
                    ax += b.v[1] * yj;
                    ay += b.v[1] * xj;
                    ay += b.v[2] * yj;
                }
                o[0] = ax;
                o[1] = ay;
            }
        });
    }

    /// |S_cc| for every scalar unknown c in order (the diagonal of each diagonal block).
    pub fn abs_diagonal(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.block_rows()).flat_map(move |k| {
            let d = self.blocks[self.row_ptr[k]..self.row_ptr[k + 1]].iter().find(|b| b.col as usize == k);
            let v = d.map_or([0.0; 3], |b| b.v);
            [v[0].abs(), v[2].abs()]
        })
    }

    /// The same matrix as faer's scalar CSC (each column's rows ascending).
    pub fn to_csc(&self) -> SparseColMat<u32, f64> {
        let n = self.dim();
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0u32);
        let mut row_idx = Vec::with_capacity(4 * self.blocks.len());
        let mut val = Vec::with_capacity(4 * self.blocks.len());
        for k in 0..self.block_rows() {
            let row = &self.blocks[self.row_ptr[k]..self.row_ptr[k + 1]];
            // S symmetric: block row k is block column k; scalar column 2k + a holds, for each
            // block, rows 2j, 2j + 1 with entries (s_0a, s_1a).
            for a in 0..2 {
                for b in row {
                    let j = 2 * b.col;
                    row_idx.extend([j, j + 1]);
                    val.extend([b.v[a], b.v[a + 1]]);
                }
                col_ptr.push(row_idx.len() as u32);
            }
        }
        SparseColMat::new(SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx), val)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// A random symmetric block matrix with a random pattern (diagonal block always present).
    fn random(nb: usize, seed: u64) -> BlockSym {
        let mut r = SplitMix64(seed);
        let mut pattern = vec![vec![false; nb]; nb];
        for k in 0..nb {
            pattern[k][k] = true;
            for j in 0..k {
                if r.uniform_pm1() > 0.3 {
                    pattern[k][j] = true;
                    pattern[j][k] = true;
                }
            }
        }
        let mut vals = vec![vec![[0.0; 3]; nb]; nb];
        for k in 0..nb {
            for j in 0..=k {
                let v = [r.uniform_pm1(), r.uniform_pm1(), r.uniform_pm1()];
                vals[k][j] = v;
                vals[j][k] = v;
            }
        }
        let mut m = BlockSym::default();
        m.set_layout(pattern.iter().map(|row| row.iter().filter(|&&p| p).count()));
        m.fill_rows(&|k, row| {
            let cols = (0..nb).filter(|&j| pattern[k][j]);
            for (b, j) in row.iter_mut().zip(cols) {
                *b = Block { v: vals[k][j], col: j as u32 };
            }
        });
        m
    }

    /// The block product equals faer's product of `to_csc` to the bit (same summation order), the
    /// CSC form is symmetric, and `abs_diagonal` reads its diagonal.
    #[test]
    fn product_matches_faer_to_the_bit() {
        use faer::{MatMut, MatRef, Par};
        for (nb, seed) in [(1, 1), (7, 2), (300, 3)] {
            let m = random(nb, seed);
            let n = m.dim();
            let s = m.to_csc();
            let mut r = SplitMix64(seed + 10);
            let x: Vec<f64> = (0..n).map(|_| r.uniform_pm1()).collect();
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            m.apply(&x, &mut a);
            faer::sparse::linalg::matmul::sparse_dense_matmul(
                MatMut::from_column_major_slice_mut(&mut b, n, 1),
                faer::Accum::Replace,
                s.as_ref(),
                MatRef::from_column_major_slice(&x, n, 1),
                1.0,
                Par::Seq,
            );
            // faer's column-oriented product adds S_rc x_c to out_r in column order; S = Sᵀ.
            assert!(a.iter().zip(&b).all(|(p, q)| p == q), "nb {nb}");
            let sr = s.as_ref();
            let mut dense = vec![vec![0.0; n]; n];
            for c in 0..n {
                for (row, v) in sr.row_idx_of_col(c).zip(sr.val_of_col(c)) {
                    dense[row][c] = *v;
                }
            }
            for i in 0..n {
                for j in 0..n {
                    assert_eq!(dense[i][j], dense[j][i]);
                }
            }
            let diag: Vec<f64> = m.abs_diagonal().collect();
            assert!((0..n).all(|c| diag[c] == dense[c][c].abs()));
        }
    }
}
