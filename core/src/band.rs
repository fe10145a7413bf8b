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
    /// `solve_in_halves`' copy of the second half, kept for the next solve of the same shape.
    spare: Vec<f64>,
}

impl Band {
    /// An n x n zero matrix with `bw` diagonals above the main one (A[i][j] = 0 for j - i > bw).
    pub fn new(n: usize, bw: usize) -> Self {
        Band {
            n,
            bw,
            a: vec![0.0; n * (bw + 1)],
            spare: Vec::new(),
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
        factor_rows(&mut self.a, self.n, self.bw)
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
        forward_rows(&self.a, self.n, self.bw, b, width);
    }

    /// Overwrites `b` (length n), the result of `forward`, with A^-1 of what `forward` was given:
    /// (L^T)^-1 D^-1 b. Only valid after `factor`.
    pub fn back(&self, b: &mut [f64]) {
        back_rows(&self.a, self.n, self.bw, b);
    }

    /// Solves A x = b in place (b becomes x), factoring the matrix in place on two threads: a
    /// long take's pose system is millions of rows, and factoring a band is a chain through
    /// them that one core runs. The rows split into a first half, `bw` separator rows and the
    /// rest, which share no element (the band is `bw` wide): each half is factored on its own
    /// thread (the second from its end, so that like the first its rows that touch the
    /// separator come last), then the separator's Schur complement, dense and `bw` square,
    /// couples them. The split is at the same row on any number of threads, so is the answer;
    /// it differs from `factor` and `solve`'s by rounding (the elimination order differs). A
    /// small system is solved as those do. Afterwards the matrix is neither A nor a factor of it.
    pub fn solve_in_halves(&mut self, b: &mut [f64]) -> Result<()> {
        let (n, bw, s) = (self.n, self.bw, self.bw + 1);
        assert_eq!(b.len(), n, "solve_in_halves: n values");
        if n < SPLIT_FROM.max(8 * (bw + 1)) || bw == 0 {
            self.factor_in_place()?;
            self.solve(b);
            return Ok(());
        }
        // Rows [0, m): the first half; [m, m + bw): the separator; [m + bw, n): the second,
        // copied in reverse order (its element [p][p + d] is A[n-1-p-d][n-1-p], stored in row
        // n-1-p-d at d).
        let m = n / 2;
        let n2 = n - m - bw;
        let mut second = std::mem::take(&mut self.spare);
        second.clear();
        second.resize(n2 * s, 0.0);
        for (p, row) in second.chunks_exact_mut(s).enumerate() {
            for (d, v) in row.iter_mut().enumerate().take(n2 - p) {
                *v = self.a[(n - 1 - p - d) * s + d];
            }
        }
        // The separator's couplings to the halves' last bw rows, before the factors overwrite
        // their rows: c1[r][c] = A[m-bw+r][m+c], c2[r][c] = A[m+c][n-1-(n2-bw+r)] (the second
        // half's row n2-bw+r is A's row n-1-(n2-bw+r) = m+2bw-1-r).
        let mut c1 = vec![0.0; bw * bw];
        let mut c2 = vec![0.0; bw * bw];
        for r in 0..bw {
            for c in 0..bw {
                let i = m - bw + r;
                if m + c - i <= bw {
                    c1[r * bw + c] = self.a[i * s + (m + c - i)];
                }
                let j = m + 2 * bw - 1 - r;
                if j - (m + c) <= bw {
                    c2[r * bw + c] = self.a[(m + c) * s + (j - (m + c))];
                }
            }
        }
        let mut schur = nalgebra::DMatrix::<f64>::zeros(bw, bw);
        for a in 0..bw {
            for c in a..bw {
                let v = self.a[(m + a) * s + (c - a)];
                schur[(a, c)] = v;
                schur[(c, a)] = v;
            }
        }
        let (first, _) = self.a.split_at_mut(m * s);
        let (f1, f2) = rayon::join(
            || factor_rows(first, m, bw),
            || factor_rows(&mut second, n2, bw),
        );
        let restore = |band: &mut Band, second: Vec<f64>| band.spare = second;
        if let Err(e) = f1.and(f2) {
            restore(self, second);
            return Err(e);
        }
        let first = &self.a[..m * s];
        // W = L^-1 C for each half: C is zero but in the half's last bw rows, so W is too.
        let w1 = last_rows_forward(first, m, bw, &c1);
        let w2 = last_rows_forward(&second, n2, bw, &c2);
        for (w, half, rows) in [(&w1, first, m), (&w2, &second[..], n2)] {
            for r in 0..bw {
                let d = half[(rows - bw + r) * s];
                for a in 0..bw {
                    let t = w[r * bw + a] / d;
                    for c in 0..bw {
                        schur[(a, c)] -= t * w[r * bw + c];
                    }
                }
            }
        }
        let Some(chol) = schur.cholesky() else {
            restore(self, second);
            return Err(Error::invalid(SINGULAR));
        };
        // y = L^-1 b for each half, the separator's right-hand side, then each half's back pass.
        let (b1, rest) = b.split_at_mut(m);
        let (bs, b2) = rest.split_at_mut(bw);
        let mut y2: Vec<f64> = b2.iter().rev().copied().collect();
        rayon::join(
            || forward_rows(first, m, bw, b1, 1),
            || forward_rows(&second, n2, bw, &mut y2, 1),
        );
        let mut rhs = nalgebra::DVector::from_column_slice(bs);
        for (w, half, rows, y) in [(&w1, first, m, &*b1), (&w2, &second[..], n2, &y2[..])] {
            for r in 0..bw {
                let i = rows - bw + r;
                let t = y[i] / half[i * s];
                for a in 0..bw {
                    rhs[a] -= w[r * bw + a] * t;
                }
            }
        }
        let xs = chol.solve(&rhs);
        for (w, rows, y) in [(&w1, m, &mut *b1), (&w2, n2, &mut y2[..])] {
            for r in 0..bw {
                y[rows - bw + r] -= (0..bw).map(|c| w[r * bw + c] * xs[c]).sum::<f64>();
            }
        }
        rayon::join(
            || back_rows(first, m, bw, b1),
            || back_rows(&second, n2, bw, &mut y2),
        );
        bs.copy_from_slice(xs.as_slice());
        for (x, y) in b2.iter_mut().zip(y2.iter().rev()) {
            *x = *y;
        }
        restore(self, second);
        Ok(())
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

/// Systems from this many rows on are solved in halves by `solve_in_halves`.
const SPLIT_FROM: usize = 4096;

const SINGULAR: &str = "the system is singular (a spline with too few distinct data sites, or a pose without enough markers)";

/// LDL^T of the n x n band stored in `a`'s first n rows, in place. A row's elements beyond
/// column n - 1 are left as they are (`solve_in_halves` keeps the separator's there).
fn factor_rows(a: &mut [f64], n: usize, bw: usize) -> Result<()> {
    let s = bw + 1;
    for i in 0..n {
        // Row i of U (unit upper, scaled): A[i][j] -= sum_k U[k][i] D[k] U[k][j].
        for k in i.saturating_sub(bw)..i {
            let dk = a[k * s];
            let uki = a[k * s + (i - k)];
            if uki == 0.0 {
                continue;
            }
            let f = uki * dk;
            for j in i..=(k + bw).min(n - 1) {
                a[i * s + (j - i)] -= f * a[k * s + (j - k)];
            }
        }
        let d = a[i * s];
        if !(d > 0.0 && d.is_finite()) {
            return Err(Error::invalid(SINGULAR));
        }
        for d2 in 1..=bw.min(n - 1 - i) {
            a[i * s + d2] /= d;
        }
    }
    Ok(())
}

/// `Band::forward` on the factor of the n x n band in `a`'s first n rows.
fn forward_rows(a: &[f64], n: usize, bw: usize, b: &mut [f64], width: usize) {
    let s = bw + 1;
    assert_eq!(b.len(), n * width, "forward: n rows of `width` columns");
    for i in 0..n {
        let (done, row) = b.split_at_mut(i * width);
        let row = &mut row[..width];
        for k in i.saturating_sub(bw)..i {
            let u = a[k * s + (i - k)];
            for (x, y) in row.iter_mut().zip(&done[k * width..(k + 1) * width]) {
                *x -= u * y;
            }
        }
    }
}

/// `Band::back` on the factor of the n x n band in `a`'s first n rows.
fn back_rows(a: &[f64], n: usize, bw: usize, b: &mut [f64]) {
    let s = bw + 1;
    for (i, bi) in b.iter_mut().enumerate() {
        *bi /= a[i * s];
    }
    for i in (0..n).rev() {
        for j in i + 1..=(i + bw).min(n - 1) {
            b[i] -= a[i * s + (j - i)] * b[j];
        }
    }
}

/// L^-1 C for a C (bw columns, row-major) that is zero but in the last bw of the n rows, given
/// as those rows (bw x bw): the result is zero above them too, so only they are computed.
fn last_rows_forward(a: &[f64], n: usize, bw: usize, c: &[f64]) -> Vec<f64> {
    let s = bw + 1;
    let mut w = c.to_vec();
    for r in 0..bw {
        let i = n - bw + r;
        // Both rows are among the last bw, so within the band of each other.
        for q in 0..r {
            let k = n - bw + q;
            let u = a[k * s + (i - k)];
            for col in 0..bw {
                w[r * bw + col] -= u * w[q * bw + col];
            }
        }
    }
    w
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

    /// A random diagonally dominant (so positive definite) band.
    fn random_band(rng: &mut rand_chacha::ChaCha8Rng, n: usize, bw: usize) -> Band {
        let mut band = Band::new(n, bw);
        for i in 0..n {
            band.set(i, i, 2.0 * bw as f64 + rng.r#gen::<f64>());
            for d in 1..=bw.min(n - 1 - i) {
                band.set(i, i + d, rng.r#gen::<f64>() * 2.0 - 1.0);
            }
        }
        band
    }

    #[test]
    fn a_system_solved_in_halves_is_the_system_solved_whole() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
        // Below the split (solved whole), at it, odd sizes, and the pose system's width.
        for (n, bw) in [
            (100, 3),
            (4096, 4),
            (4097, 4),
            (9001, 1),
            (20_000, 14),
            (12_345, 7),
        ] {
            let b: Vec<f64> = (0..n).map(|_| rng.r#gen::<f64>() * 20.0 - 10.0).collect();
            let seed = rng.r#gen::<u64>();
            let mut whole = random_band(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed), n, bw);
            let mut halves = random_band(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed), n, bw);
            let mut x = b.clone();
            whole.factor_in_place().unwrap();
            whole.solve(&mut x);
            let mut y = b.clone();
            halves.solve_in_halves(&mut y).unwrap();
            let worst = x
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - b).abs() / a.abs().max(1e-3))
                .fold(0.0, f64::max);
            assert!(worst < 1e-12, "n {n}, bw {bw}: {worst}");
            // A second solve of the same shape reuses the copy of the second half.
            let mut again = random_band(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed), n, bw);
            again.spare = std::mem::take(&mut halves.spare);
            let mut z = b.clone();
            again.solve_in_halves(&mut z).unwrap();
            assert_eq!(y, z, "n {n}, bw {bw}: the same bits from a reused copy");
        }
    }

    #[test]
    fn a_singular_system_is_refused_in_halves_too() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for row in [10, 5000, 5003, 9990] {
            let mut band = random_band(&mut rng, 10_000, 5);
            band.set(row, row, -1.0);
            let mut b = vec![1.0; 10_000];
            assert!(band.solve_in_halves(&mut b).is_err(), "row {row}");
        }
    }
}
