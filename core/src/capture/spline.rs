//! Smoothing splines with MATLAB csaps' definition of the smoothing parameter: the spline f
//! minimises  p * sum_i w_i (y_i - f(x_i))^2 + (1 - p) * integral (f^(m))^2  over [x_1, x_n],
//! with m = 2 for the cubic spline (MATLAB's "4th order", the study's choice) and m = 3 for the
//! quintic. p = 1 interpolates, p = 0 is the least-squares polynomial of degree m - 1.
//!
//! The cubic is computed with de Boor's algorithm as in csaps (Reinsch's tridiagonal form), so that
//! MATLAB and Python users get the same numbers. The quintic uses B-splines with a knot at every
//! data site and the exact penalty matrix; it is the same variational problem for any m, which the
//! tests use to cross-check the two against each other.
//!
//! It owns the splines and their B-spline basis, which `wing::nurbs` reuses; it knows nothing of
//! tracks or gaps (those are `gapfill`'s) and imports only `band` and `error`.

use crate::band::Band;
use crate::error::{Error, Result};

/// Spline degree of a smoothing spline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Degree {
    /// Order 4 in MATLAB's terms: penalises the second derivative.
    #[default]
    Cubic,
    /// Order 6: penalises the third derivative.
    Quintic,
}

impl Degree {
    fn m(self) -> usize {
        match self {
            Degree::Cubic => 2,
            Degree::Quintic => 3,
        }
    }
}

/// csaps' automatic smoothing parameter for the data sites `x` (and weights): it makes p * trace(A)
/// equal (1 - p) * trace(B) in the cubic system  (6 (1 - p) Q^T W^-1 Q + p R).
pub fn auto_smoothing(x: &[f64], w: Option<&[f64]>) -> f64 {
    let n = x.len();
    if n < 3 {
        return 1.0;
    }
    let mut tr_r = 0.0;
    let mut tr_b = 0.0;
    for i in 0..n - 2 {
        let (h0, h1) = (x[i + 1] - x[i], x[i + 2] - x[i + 1]);
        tr_r += 2.0 * (h0 + h1);
        let q = [1.0 / h0, -(1.0 / h0 + 1.0 / h1), 1.0 / h1];
        for (k, qk) in q.iter().enumerate() {
            tr_b += qk * qk / w.map_or(1.0, |w| w[i + k]);
        }
    }
    1.0 / (1.0 + tr_r / (6.0 * tr_b))
}

/// A fitted smoothing spline over [x_1, x_n], with one or more value columns sharing the sites.
#[derive(Debug, Clone)]
pub struct SmoothingSpline {
    p: f64,
    x: Vec<f64>,
    kind: Kind,
}

#[derive(Debug, Clone)]
enum Kind {
    /// Piecewise cubic, per column as de Boor's algorithm leaves it (see `Cubic`).
    Cubic(Vec<Cubic>),
    /// B-spline coefficients per column on `knots`.
    BSpline {
        degree: usize,
        knots: Vec<f64>,
        coefs: Vec<Vec<f64>>,
    },
}

impl SmoothingSpline {
    /// Fits each column of `ys` at the strictly increasing sites `x`. `smooth` None means csaps'
    /// automatic value.
    pub fn fit(
        x: &[f64],
        ys: &[&[f64]],
        w: Option<&[f64]>,
        degree: Degree,
        smooth: Option<f64>,
    ) -> Result<Self> {
        let n = x.len();
        if n < 2 {
            return Err(Error::invalid(
                "a smoothing spline needs at least 2 data sites",
            ));
        }
        if ys.iter().any(|y| y.len() != n) || w.is_some_and(|w| w.len() != n) {
            return Err(Error::invalid("spline data and sites differ in length"));
        }
        if x.windows(2)
            .any(|s| s[1].partial_cmp(&s[0]) != Some(std::cmp::Ordering::Greater))
        {
            return Err(Error::invalid("spline data sites must increase strictly"));
        }
        if let Some(w) = w
            && w.iter().any(|&v| !(v > 0.0 && v.is_finite()))
        {
            return Err(Error::invalid("spline weights must be positive"));
        }
        let p = smooth.unwrap_or_else(|| auto_smoothing(x, w));
        if !(0.0..=1.0).contains(&p) {
            return Err(Error::invalid(format!(
                "the smoothing parameter must lie in [0, 1], not {p}"
            )));
        }
        let kind = match degree {
            Degree::Cubic => Kind::Cubic(cubic(x, ys, w, p)?),
            Degree::Quintic => {
                if !(p > 0.0 && p < 1.0) {
                    return Err(Error::invalid(
                        "the quintic smoothing spline needs 0 < p < 1; use the cubic to interpolate",
                    ));
                }
                bspline_fit(x, ys, w, degree.m(), p)?
            }
        };
        Ok(SmoothingSpline {
            p,
            x: x.to_vec(),
            kind,
        })
    }

    /// The smoothing parameter used.
    pub fn p(&self) -> f64 {
        self.p
    }

    /// The value of column `col` at `t`, which must lie in [x_1, x_n]: a smoothing spline says
    /// nothing about the world outside its data, so this never extrapolates.
    pub fn eval(&self, col: usize, t: f64) -> Option<f64> {
        self.pick(t, [col]).map(|[v]| v)
    }

    /// The values of columns 0..N at `t` (as `eval` gives each): the knot span and its basis
    /// are found once for all of them, which is most of an evaluation's cost.
    pub fn eval_columns<const N: usize>(&self, t: f64) -> Option<[f64; N]> {
        self.pick(t, std::array::from_fn(|c| c))
    }

    /// The values of the columns `cols` at `t`.
    fn pick<const N: usize>(&self, t: f64, cols: [usize; N]) -> Option<[f64; N]> {
        let (a, b) = (self.x[0], self.x[self.x.len() - 1]);
        if !(t >= a && t <= b) {
            return None;
        }
        match &self.kind {
            Kind::Cubic(columns) => {
                let i = interval(&self.x, t);
                let h = self.x[i + 1] - self.x[i];
                let s = t - self.x[i];
                Some(cols.map(|col| {
                    let [c3, c2, c1, c0] = columns[col].piece(self.p, i, h);
                    ((c3 * s + c2) * s + c1) * s + c0
                }))
            }
            Kind::BSpline {
                degree,
                knots,
                coefs,
            } => {
                let span = find_span(knots, *degree, t);
                let mut ders = [[0.0; 6]; 1];
                basis_ders(knots, *degree, span, t, 0, &mut ders);
                Some(cols.map(|col| {
                    let c = &coefs[col];
                    (0..=*degree)
                        .map(|j| ders[0][j] * c[span - degree + j])
                        .sum()
                }))
            }
        }
    }
}

/// Index i of the interval [x_i, x_{i+1}] that holds t (the last one for t = x_n).
fn interval(x: &[f64], t: f64) -> usize {
    let i = x.partition_point(|&v| v <= t);
    i.saturating_sub(1).min(x.len() - 2)
}

/// One column of a cubic smoothing spline: at each site its smoothed value and the unknown of
/// de Boor's system (0 at the two ends), from which a piece's coefficients follow. A gap fill
/// looks at a few pieces of a long track, so they are not all worked out and stored (four
/// numbers a site, written once and mostly never read).
#[derive(Debug, Clone)]
struct Cubic {
    values: Vec<f64>,
    u: Vec<f64>,
}

impl Cubic {
    /// Piece `i` (of width `h`) at smoothing `p`: (c3, c2, c1, c0) in powers of (x - x_i).
    #[inline]
    fn piece(&self, p: f64, i: usize, h: f64) -> [f64; 4] {
        let slope = (self.values[i + 1] - self.values[i]) / h;
        // Two sites: the line through them, whatever h is (h * 0 is NaN for an infinite h).
        if self.u.len() == 2 {
            return [0.0, 0.0, slope, self.values[i]];
        }
        let (a, b) = (p * self.u[i], p * self.u[i + 1]);
        [
            (b - a) / h,
            3.0 * a,
            slope - h * (2.0 * a + b),
            self.values[i],
        ]
    }
}

/// de Boor's cubic smoothing spline, as csaps computes it.
fn cubic(x: &[f64], ys: &[&[f64]], w: Option<&[f64]>, p: f64) -> Result<Vec<Cubic>> {
    let n = x.len();
    let h: Vec<f64> = x.windows(2).map(|s| s[1] - s[0]).collect();
    let slopes = |y: &[f64]| -> Vec<f64> { (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect() };
    if n == 2 {
        // The line through the two points, its unknowns 0.
        return Ok(ys
            .iter()
            .map(|y| Cubic {
                values: y.to_vec(),
                u: vec![0.0; 2],
            })
            .collect());
    }
    let wi = |j: usize| 1.0 / w.map_or(1.0, |w| w[j]);
    let m = n - 2;
    // A = 6 (1 - p) Q^T W^-1 Q + p R, pentadiagonal, stored as its three upper diagonals. It
    // depends only on the sites, so it is factored once for all columns. Q's rows are worked out
    // once: each enters three of A's entries.
    let pp = 6.0 * (1.0 - p);
    let q: Vec<[f64; 3]> = (0..m)
        .map(|i| [1.0 / h[i], -(1.0 / h[i] + 1.0 / h[i + 1]), 1.0 / h[i + 1]])
        .collect();
    let mut band = Band::new(m, 2);
    for i in 0..m {
        let qi = q[i];
        for d in 0..=2usize.min(m - 1 - i) {
            let j = i + d;
            let qj = q[j];
            // Rows i and j of Q^T overlap on columns j..i+2.
            let mut s = 0.0;
            for col in j..=i + 2 {
                s += qi[col - i] * qj[col - j] * wi(col);
            }
            let r = match d {
                0 => 2.0 * (h[i] + h[i + 1]),
                1 => h[i + 1],
                _ => 0.0,
            };
            band.set(i, j, pp * s + p * r);
        }
    }
    let band = band.factor()?;
    Ok(ys
        .iter()
        .map(|y| {
            let slope = slopes(y);
            let mut u = Vec::with_capacity(n);
            u.push(0.0);
            u.extend((0..m).map(|i| slope[i + 1] - slope[i]));
            band.solve(&mut u[1..]);
            u.push(0.0);
            // The smoothed values at the sites: y - 6 (1 - p) W^-1 Q u, each site's difference
            // of the slopes of u on either side (0 beyond the ends).
            let mut values = Vec::with_capacity(n);
            let mut before = 0.0;
            for j in 0..n {
                let after = if j + 1 < n {
                    (u[j + 1] - u[j]) / h[j]
                } else {
                    0.0
                };
                values.push(y[j] - pp * wi(j) * (after - before));
                before = after;
            }
            Cubic { values, u }
        })
        .collect())
}

/// The smoothing spline of order 2m on B-splines of degree 2m - 1 with simple knots at the interior
/// sites. The minimiser of the functional over all smooth functions is a natural spline with these
/// knots, so minimising over this finite space is exact.
fn bspline_fit(x: &[f64], ys: &[&[f64]], w: Option<&[f64]>, m: usize, p: f64) -> Result<Kind> {
    let n = x.len();
    let k = 2 * m - 1;
    if n < m {
        return Err(Error::invalid(format!(
            "a smoothing spline of degree {k} needs at least {m} data sites"
        )));
    }
    let mut knots = Vec::with_capacity(n + 2 * k);
    knots.extend(std::iter::repeat_n(x[0], k + 1));
    knots.extend_from_slice(&x[1..n - 1]);
    knots.extend(std::iter::repeat_n(x[n - 1], k + 1));
    let nb = knots.len() - k - 1;
    let mut band = Band::new(nb, k);
    let mut rhs = vec![vec![0.0; nb]; ys.len()];
    let mut ders = [[0.0; 6]; 4];
    // Data term.
    for i in 0..n {
        let span = find_span(&knots, k, x[i]);
        basis_ders(&knots, k, span, x[i], 0, &mut ders);
        let wv = p * w.map_or(1.0, |w| w[i]);
        for a in 0..=k {
            for b in a..=k {
                band.add(span - k + a, span - k + b, wv * ders[0][a] * ders[0][b]);
            }
            for (r, y) in rhs.iter_mut().zip(ys) {
                r[span - k + a] += wv * y[i] * ders[0][a];
            }
        }
    }
    // Penalty: on each interval f^(m) is a polynomial of degree m - 1, so m Gauss points are exact.
    let (gx, gw) = gauss_legendre(m);
    for i in 0..n - 1 {
        let (a0, b0) = (x[i], x[i + 1]);
        let half = 0.5 * (b0 - a0);
        let span = k + i;
        for (g, wg) in gx.iter().zip(&gw) {
            let t = a0 + half * (g + 1.0);
            basis_ders(&knots, k, span, t, m, &mut ders);
            let s = (1.0 - p) * wg * half;
            for a in 0..=k {
                for b in a..=k {
                    band.add(span - k + a, span - k + b, s * ders[m][a] * ders[m][b]);
                }
            }
        }
    }
    let chol = band.factor()?;
    for r in rhs.iter_mut() {
        chol.solve(r);
    }
    Ok(Kind::BSpline {
        degree: k,
        knots,
        coefs: rhs,
    })
}

fn gauss_legendre(m: usize) -> (Vec<f64>, Vec<f64>) {
    match m {
        2 => {
            let a = 1.0 / 3f64.sqrt();
            (vec![-a, a], vec![1.0, 1.0])
        }
        _ => {
            let a = (3.0f64 / 5.0).sqrt();
            (vec![-a, 0.0, a], vec![5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])
        }
    }
}

/// The knot span index s with knots[s] <= t < knots[s + 1] (the last non-empty span at the end).
pub(crate) fn find_span(knots: &[f64], k: usize, t: f64) -> usize {
    let nb = knots.len() - k - 1;
    if t >= knots[nb] {
        return nb - 1;
    }
    let s = knots.partition_point(|&v| v <= t) - 1;
    s.clamp(k, nb - 1)
}

/// `basis_ders` without derivatives (Piegl & Tiller, algorithm A2.2): the same sums in the
/// same order, so the same bits, without the triangle of lower-degree values the derivatives
/// need. Every curve evaluation of the fill and the feathers comes here.
fn basis_values(knots: &[f64], k: usize, span: usize, t: f64, n: &mut [f64; 6]) {
    let mut left = [0.0f64; 6];
    let mut right = [0.0f64; 6];
    n[0] = 1.0;
    for j in 1..=k {
        left[j] = t - knots[span + 1 - j];
        right[j] = knots[span + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            let temp = n[r] / (right[r + 1] + left[j - r]);
            n[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        n[j] = saved;
    }
}

/// Values and derivatives up to order `nd` of the k + 1 B-splines that are non-zero on `span` at t
/// (Piegl & Tiller, algorithm A2.3). ders[d][j] is the d-th derivative of B_{span-k+j}.
pub(crate) fn basis_ders(
    knots: &[f64],
    k: usize,
    span: usize,
    t: f64,
    nd: usize,
    ders: &mut [[f64; 6]],
) {
    if nd == 0 {
        return basis_values(knots, k, span, t, &mut ders[0]);
    }
    let mut ndu = [[0.0f64; 6]; 6];
    let mut left = [0.0f64; 6];
    let mut right = [0.0f64; 6];
    ndu[0][0] = 1.0;
    for j in 1..=k {
        left[j] = t - knots[span + 1 - j];
        right[j] = knots[span + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            ndu[j][r] = right[r + 1] + left[j - r];
            let temp = ndu[r][j - 1] / ndu[j][r];
            ndu[r][j] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        ndu[j][j] = saved;
    }
    for j in 0..=k {
        ders[0][j] = ndu[j][k];
    }
    let mut a = [[0.0f64; 6]; 2];
    for r in 0..=k {
        let (mut s1, mut s2) = (0usize, 1usize);
        a[0][0] = 1.0;
        for d in 1..=nd {
            let mut dv = 0.0;
            let rk = r as isize - d as isize;
            let pk = k - d;
            if r >= d {
                a[s2][0] = a[s1][0] / ndu[pk + 1][rk as usize];
                dv = a[s2][0] * ndu[rk as usize][pk];
            }
            let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
            let j2 = if r as isize - 1 <= pk as isize {
                d - 1
            } else {
                k - r
            };
            for j in j1..=j2 {
                let idx = (rk + j as isize) as usize;
                a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx];
                dv += a[s2][j] * ndu[idx][pk];
            }
            if r <= pk {
                a[s2][d] = -a[s1][d - 1] / ndu[pk + 1][r];
                dv += a[s2][d] * ndu[r][pk];
            }
            ders[d][r] = dv;
            std::mem::swap(&mut s1, &mut s2);
        }
    }
    let mut f = k as f64;
    for d in 1..=nd {
        for j in 0..=k {
            ders[d][j] *= f;
        }
        f *= (k - d) as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize) -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..n)
            .map(|i| i as f64 + if i % 3 == 1 { 0.4 } else { 0.0 })
            .collect();
        let y = x
            .iter()
            .map(|&t| (0.3 * t).sin() + 0.05 * (7.1 * t).cos())
            .collect();
        (x, y)
    }

    #[test]
    fn the_values_alone_are_the_values_with_derivatives_bit_for_bit() {
        let knots = [
            0.0, 0.0, 0.0, 0.0, 0.13, 0.4, 0.41, 0.77, 1.0, 1.0, 1.0, 1.0,
        ];
        for k in 1..=3 {
            for i in 0..=1000 {
                let t = i as f64 / 1000.0;
                // Clamped for degree k: k + 1 equal knots at each end.
                let kn = &knots[3 - k..knots.len() - 3 + k];
                let span = find_span(kn, k, t);
                let (mut alone, mut with) = ([[0.0; 6]; 1], [[0.0; 6]; 2]);
                basis_ders(kn, k, span, t, 0, &mut alone);
                basis_ders(kn, k, span, t, 1, &mut with);
                assert_eq!(alone[0], with[0], "degree {k}, t {t}");
            }
        }
    }

    #[test]
    fn cubic_interpolates_at_p_one() {
        let (x, y) = data(20);
        let s = SmoothingSpline::fit(&x, &[&y], None, Degree::Cubic, Some(1.0)).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.eval(0, *xi).unwrap() - yi).abs() < 1e-12);
        }
    }

    #[test]
    fn two_sites_are_the_line_through_them_however_far_apart() {
        for x in [[0.0, 2.0], [-1e308, 1e308]] {
            let s =
                SmoothingSpline::fit(&x, &[&[1.0, 3.0]], None, Degree::Cubic, Some(0.5)).unwrap();
            let mid = s.eval(0, 0.5 * x[0] + 0.5 * x[1]).unwrap();
            assert!(
                mid.is_finite() && (1.0..=3.0).contains(&mid),
                "{x:?}: {mid}"
            );
        }
    }

    #[test]
    fn cubic_is_a_line_at_p_zero() {
        let (x, y) = data(15);
        let s = SmoothingSpline::fit(&x, &[&y], None, Degree::Cubic, Some(0.0)).unwrap();
        let v: Vec<f64> = x.iter().map(|&t| s.eval(0, t).unwrap()).collect();
        let slope = (v[1] - v[0]) / (x[1] - x[0]);
        for i in 2..x.len() {
            assert!((v[i] - v[0] - slope * (x[i] - x[0])).abs() < 1e-9);
        }
    }

    #[test]
    fn bspline_form_agrees_with_de_boor_for_cubic() {
        // Two independent algorithms for the same variational problem.
        let (x, y) = data(40);
        let w: Vec<f64> = (0..40).map(|i| 1.0 + (i % 4) as f64).collect();
        for p in [0.05, 0.5, 0.9, 0.999] {
            let a = SmoothingSpline::fit(&x, &[&y], Some(&w), Degree::Cubic, Some(p)).unwrap();
            let b = bspline_fit(&x, &[&y], Some(&w), 2, p).unwrap();
            let b = SmoothingSpline {
                p,
                x: x.clone(),
                kind: b,
            };
            for i in 0..400 {
                let t = x[0] + (x[39] - x[0]) * i as f64 / 399.0;
                let (va, vb) = (a.eval(0, t).unwrap(), b.eval(0, t).unwrap());
                assert!((va - vb).abs() < 1e-9, "p={p} t={t}: {va} vs {vb}");
            }
        }
    }

    #[test]
    fn quintic_reproduces_quadratics_and_never_extrapolates() {
        // A quadratic has zero third derivative, so it is its own quintic smoothing spline.
        let x: Vec<f64> = (0..12).map(|i| i as f64 * 1.5).collect();
        let y: Vec<f64> = x.iter().map(|t| 2.0 - t + 0.25 * t * t).collect();
        let s = SmoothingSpline::fit(&x, &[&y], None, Degree::Quintic, Some(0.3)).unwrap();
        for i in 0..100 {
            let t = 16.5 * i as f64 / 99.0;
            assert!((s.eval(0, t).unwrap() - (2.0 - t + 0.25 * t * t)).abs() < 1e-9);
        }
        assert!(s.eval(0, -0.1).is_none() && s.eval(0, 16.6).is_none());
    }

    #[test]
    fn auto_smoothing_matches_the_closed_form_for_unit_spacing() {
        // trace R = 4 (n - 2), trace Q^T Q = 6 (n - 2): p = 1 / (1 + 4 / 36).
        let x: Vec<f64> = (0..50).map(|i| i as f64).collect();
        assert!((auto_smoothing(&x, None) - 0.9).abs() < 1e-12);
    }
}
