//! Symmetric positive definite band matrices: assembly and LDL^T solves.
//! It owns the linear algebra only and imports nothing of the crate but `error`: what the rows
//! mean is its callers' (`capture::spline`, `wing::lsq`).

use crate::error::{Error, Result};

/// A symmetric positive definite band matrix (upper diagonals stored row by row), factored in place
/// by LDL^T. The smoothing-spline and pose systems are banded and up to millions of rows, where a
/// dense solver is useless and nalgebra has no banded one.
pub struct Band {
    n: usize,
    bw: usize,
    /// a[i * (bw + 1) + d] = A[i][i + d]
    a: Vec<f64>,
}

impl Band {
    /// An n x n zero matrix with `bw` diagonals above the main one (A[i][j] = 0 for j - i > bw).
    pub fn new(n: usize, bw: usize) -> Self {
        Band {
            n,
            bw,
            a: vec![0.0; n * (bw + 1)],
        }
    }

    /// Sets A[i][j] (and so A[j][i]). Needs i <= j <= i + bw, inside the stored upper band.
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * (self.bw + 1) + (j - i)] = v;
    }

    /// Adds v to A[i][j] (and so A[j][i]), with the same index rule as `set`.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * (self.bw + 1) + (j - i)] += v;
    }

    /// Factors the matrix in place as L D L^T, for `solve`. Err when a pivot is not positive and
    /// finite: the matrix is singular or not positive definite.
    pub fn factor(mut self) -> Result<Self> {
        self.factor_in_place()?;
        Ok(self)
    }

    /// Sets every element to zero, keeping the storage (a solver that assembles one matrix of
    /// the same shape per step touches no new memory).
    pub fn clear(&mut self) {
        self.a.fill(0.0);
    }

    /// `factor` without giving the matrix up. After an Err the matrix is neither A nor its factor.
    pub fn factor_in_place(&mut self) -> Result<()> {
        let (n, bw) = (self.n, self.bw);
        let s = bw + 1;
        for i in 0..n {
            // Row i of U (unit upper, scaled): A[i][j] -= sum_k U[k][i] D[k] U[k][j].
            for k in i.saturating_sub(bw)..i {
                let dk = self.a[k * s];
                let uki = self.a[k * s + (i - k)];
                if uki == 0.0 {
                    continue;
                }
                let f = uki * dk;
                for j in i..=(k + bw).min(n - 1) {
                    self.a[i * s + (j - i)] -= f * self.a[k * s + (j - k)];
                }
            }
            let d = self.a[i * s];
            if !(d > 0.0 && d.is_finite()) {
                return Err(Error::invalid(
                    "the system is singular (a spline with too few distinct data sites, or a pose without enough markers)",
                ));
            }
            for d2 in 1..=bw.min(n - 1 - i) {
                self.a[i * s + d2] /= d;
            }
        }
        Ok(())
    }

    /// Solves A x = b in place, overwriting b (length n) with x. Only valid after `factor`.
    pub fn solve(&self, b: &mut [f64]) {
        if self.bw == 2 {
            self.solve_2(b)
        } else {
            self.solve_any(b)
        }
    }

    /// `solve` for any band width.
    fn solve_any(&self, b: &mut [f64]) {
        self.forward(b, 1);
        self.back(b);
    }

    /// D[i], the i-th pivot of the factored matrix. Only valid after `factor`.
    pub fn pivot(&self, i: usize) -> f64 {
        self.a[i * (self.bw + 1)]
    }

    /// Overwrites `b`, n rows of `width` right-hand sides (row-major), with L^-1 b, where
    /// A = L D L^T. Only valid after `factor`. The columns are done together a row at a time:
    /// a column alone is a chain of dependent multiply-adds, several side by side are not.
    pub fn forward(&self, b: &mut [f64], width: usize) {
        let (n, bw, s) = (self.n, self.bw, self.bw + 1);
        assert_eq!(b.len(), n * width, "forward: n rows of `width` columns");
        for i in 0..n {
            let (done, row) = b.split_at_mut(i * width);
            let row = &mut row[..width];
            for k in i.saturating_sub(bw)..i {
                let u = self.a[k * s + (i - k)];
                for (x, y) in row.iter_mut().zip(&done[k * width..(k + 1) * width]) {
                    *x -= u * y;
                }
            }
        }
    }

    /// Overwrites `b` (length n), the result of `forward`, with A^-1 of what `forward` was given:
    /// (L^T)^-1 D^-1 b. Only valid after `factor`.
    pub fn back(&self, b: &mut [f64]) {
        let (n, bw, s) = (self.n, self.bw, self.bw + 1);
        for (i, bi) in b.iter_mut().enumerate() {
            *bi /= self.a[i * s];
        }
        for i in (0..n).rev() {
            for j in i + 1..=(i + bw).min(n - 1) {
                b[i] -= self.a[i * s + (j - i)] * b[j];
            }
        }
    }

    /// `solve` for two diagonals above the main one (the cubic smoothing spline's system, one
    /// solve per series that `wingfit fill` fills): the same operations in the same order, so
    /// the same bits, with the two previous values carried in registers and the division done
    /// in the forward pass, instead of the general loops' index arithmetic and bounds checks.
    fn solve_2(&self, b: &mut [f64]) {
        let n = self.n;
        let (a, b) = (&self.a[..3 * n], &mut b[..n]);
        // The forward pass: b[i] -= U[i-2][i] b[i-2], then -= U[i-1][i] b[i-1], with the
        // values before their division by D.
        let (mut b2, mut b1) = (0.0, 0.0);
        for (i, (bi, row)) in b.iter_mut().zip(a.chunks_exact(3)).enumerate() {
            let mut x = *bi;
            if i >= 2 {
                x -= a[(i - 2) * 3 + 2] * b2;
            }
            if i >= 1 {
                x -= a[(i - 1) * 3 + 1] * b1;
            }
            (b2, b1) = (b1, x);
            *bi = x / row[0];
        }
        // The backward pass: b[i] -= U[i][i+1] b[i+1], then -= U[i][i+2] b[i+2].
        let (mut x1, mut x2) = (0.0, 0.0);
        for (i, (bi, row)) in b.iter_mut().zip(a.chunks_exact(3)).enumerate().rev() {
            let mut x = *bi;
            if i + 1 < n {
                x -= row[1] * x1;
            }
            if i + 2 < n {
                x -= row[2] * x2;
            }
            (x2, x1) = (x1, x);
            *bi = x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_forward_pass_on_several_columns_gives_each_columns_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let (n, bw, width) = (40, 5, 3);
        let mut band = Band::new(n, bw);
        for i in 0..n {
            band.set(i, i, 10.0 + rng.r#gen::<f64>());
            for d in 1..=bw.min(n - 1 - i) {
                band.set(i, i + d, rng.r#gen::<f64>() - 0.5);
            }
        }
        let band = band.factor().unwrap();
        let b: Vec<f64> = (0..n * width).map(|_| rng.r#gen::<f64>() - 0.5).collect();
        let mut together = b.clone();
        band.forward(&mut together, width);
        for c in 0..width {
            let mut col: Vec<f64> = (0..n).map(|r| b[r * width + c]).collect();
            band.forward(&mut col, 1);
            let got: Vec<f64> = (0..n).map(|r| together[r * width + c]).collect();
            assert_eq!(got, col, "column {c}");
        }
    }

    #[test]
    fn the_two_diagonal_solve_gives_the_general_ones_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
        for n in [1, 2, 3, 4, 7, 500] {
            let mut band = Band::new(n, 2);
            for i in 0..n {
                // Diagonally dominant, so positive definite.
                band.set(i, i, 5.0 + rng.r#gen::<f64>());
                for d in 1..=2.min(n - 1 - i) {
                    band.set(i, i + d, rng.r#gen::<f64>() - 0.5);
                }
            }
            let band = band.factor().unwrap();
            let b: Vec<f64> = (0..n).map(|_| rng.r#gen::<f64>() * 100.0 - 50.0).collect();
            let (mut x2, mut x) = (b.clone(), b);
            band.solve_2(&mut x2);
            band.solve_any(&mut x);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&x2), bits(&x), "n = {n}");
        }
    }
}
