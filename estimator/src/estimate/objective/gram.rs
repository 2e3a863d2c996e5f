//! The information `H += Σ_r w_r j_r j_rᵀ` of many short rows as blocked matrix products.
//!
//! Each sample adds a few dozen rank-one terms of `nθ` entries (the whitened `∂ν_k` rows and,
//! for `pem`, the whitened `∂S_k` entries), which one by one cost as many loop setups as
//! multiplications. Rows are scaled by `√w_r`, buffered, and added as `Bᵀ B` by a blocked
//! matrix product (nalgebra's, which packs into buffers of its own size per call; faer's keeps a
//! 1 GB thread-local buffer alive once it has run).

use nalgebra::{DMatrixView, DMatrixViewMut};

/// Rows buffered before they are added (a few hundred samples' worth).
const CAPACITY_ROWS: usize = 1024;

#[derive(Debug, Clone, Default)]
pub(super) struct Gram {
    nt: usize,
    rows: Vec<f64>,
    count: usize,
}

impl Gram {
    /// An empty accumulator of rows of `nt` entries.
    pub fn new(nt: usize) -> Self {
        Self {
            nt,
            rows: vec![0.0; CAPACITY_ROWS * nt],
            count: 0,
        }
    }

    /// Makes room for `rows` more rows, adding the buffered ones to `info` (`nt × nt`) if needed.
    pub fn reserve(&mut self, rows: usize, info: &mut [f64]) {
        if self.count + rows > CAPACITY_ROWS {
            self.flush(info);
        }
        if rows > CAPACITY_ROWS {
            self.rows.resize(rows * self.nt, 0.0);
        }
    }

    /// Buffers `scale · row`; [`Self::reserve`] must have made room for it.
    pub fn push(&mut self, row: &[f64], scale: f64) {
        let nt = self.nt;
        let dst = &mut self.rows[self.count * nt..(self.count + 1) * nt];
        for (d, v) in dst.iter_mut().zip(row) {
            *d = scale * v;
        }
        self.count += 1;
    }

    /// Adds the buffered rows' `Bᵀ B` to the row-major `nt × nt` matrix `info` (both triangles).
    pub fn flush(&mut self, info: &mut [f64]) {
        if self.count == 0 {
            return;
        }
        let nt = self.nt;
        // The row-major `count × nt` rows are `Bᵀ` in nalgebra's column-major order; `Bᵀ B` is
        // symmetric, so either order of `info` receives it.
        let bt = DMatrixView::from_slice(&self.rows[..self.count * nt], nt, self.count);
        let mut dst = DMatrixViewMut::from_slice(info, nt, nt);
        dst.gemm(1.0, &bt, &bt.transpose(), 1.0);
        self.count = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the rank-one sums it replaces, over more rows than one buffer holds.
    #[test]
    fn matches_the_sum_of_rank_one_terms() {
        let nt = 7;
        let mut gram = Gram::new(nt);
        let mut info = vec![0.0; nt * nt];
        let mut reference = vec![0.0; nt * nt];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for r in 0..2500 {
            let row: Vec<f64> = (0..nt).map(|_| next()).collect();
            let w: f64 = if r % 3 == 0 { 0.5 } else { 1.0 };
            gram.reserve(1, &mut info);
            gram.push(&row, w.sqrt());
            for i in 0..nt {
                for j in 0..nt {
                    reference[i * nt + j] += w * row[i] * row[j];
                }
            }
        }
        gram.flush(&mut info);
        for (a, b) in info.iter().zip(&reference) {
            assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
        }
        let asymmetry = (0..nt)
            .flat_map(|i| (0..nt).map(move |j| (i, j)))
            .map(|(i, j)| (info[i * nt + j] - info[j * nt + i]).abs())
            .fold(0.0, f64::max);
        assert!(asymmetry <= 1e-12);
    }
}
