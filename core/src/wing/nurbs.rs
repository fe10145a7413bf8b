//! The interremigial curve: a clamped NURBS curve through its control points (the study's Maya
//! curve), evaluated by its B-spline basis, with points spread evenly by arc length.
//! It owns the curve; it borrows the B-spline basis from `capture::spline` and imports no wing
//! module: aiming feathers along it is `feathers`'.

use crate::V3;
use crate::capture::spline::{basis_ders, find_span};
use crate::error::{Error, Result};

/// A NURBS curve over the parameter [0, 1]: its degree, knot vector, control points and weights.
/// Its points are in the control points' frame and units.
pub struct Nurbs {
    degree: usize,
    knots: Vec<f64>,
    points: Vec<V3>,
    weights: Vec<f64>,
}

impl Nurbs {
    /// A clamped curve with uniform interior knots: it starts at the first control point and
    /// ends at the last, as Maya's default curves do.
    pub fn clamped(degree: usize, points: Vec<V3>, weights: Option<Vec<f64>>) -> Result<Nurbs> {
        let n = points.len();
        if degree == 0 || degree > 5 || n <= degree {
            return Err(Error::invalid(format!(
                "a degree-{degree} curve needs more than {degree} control points (at most degree 5)"
            )));
        }
        let weights = weights.unwrap_or_else(|| vec![1.0; n]);
        if weights.len() != n || weights.iter().any(|w| w.is_nan() || *w <= 0.0) {
            return Err(Error::invalid(
                "curve weights must be positive, one per control point",
            ));
        }
        let inner = n - degree - 1;
        let mut knots = vec![0.0; degree + 1];
        knots.extend((1..=inner).map(|i| i as f64 / (inner + 1) as f64));
        knots.extend(std::iter::repeat_n(1.0, degree + 1));
        Ok(Nurbs {
            degree,
            knots,
            points,
            weights,
        })
    }

    /// A curve of `degree` through every point (global interpolation, Piegl & Tiller's A9.1):
    /// centripetal parameters (which keep a curve through unevenly spaced points from looping),
    /// knots averaged from them, and control points solved so that the curve passes through each
    /// point at its parameter. Returns the curve and those parameters.
    pub fn interpolating(degree: usize, points: &[V3]) -> Result<(Nurbs, Vec<f64>)> {
        let n = points.len();
        if degree == 0 || degree > 5 || n <= degree {
            return Err(Error::invalid(format!(
                "a degree-{degree} curve needs more than {degree} points (at most degree 5)"
            )));
        }
        let steps: Vec<f64> = points
            .windows(2)
            .map(|w| (w[1] - w[0]).norm().sqrt())
            .collect();
        let total: f64 = steps.iter().sum();
        if total.is_nan() || total <= 0.0 || steps.iter().any(|d| *d < 1e-9 * total) {
            return Err(Error::invalid(
                "an interpolating curve needs distinct, finite points",
            ));
        }
        let mut u = vec![0.0; n];
        for k in 1..n {
            u[k] = u[k - 1] + steps[k - 1] / total;
        }
        u[n - 1] = 1.0;
        let p = degree;
        let mut knots = vec![0.0; p + 1];
        for j in 1..n - p {
            knots.push(u[j..j + p].iter().sum::<f64>() / p as f64);
        }
        knots.extend(std::iter::repeat_n(1.0, p + 1));
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        for (k, &uk) in u.iter().enumerate() {
            let span = find_span(&knots, p, uk);
            let mut ders = [[0.0; 6]; 1];
            basis_ders(&knots, p, span, uk, 0, &mut ders);
            for j in 0..=p {
                a[(k, span - p + j)] = ders[0][j];
            }
        }
        let lu = a.lu();
        let mut ctrl = vec![V3::zeros(); n];
        for axis in 0..3 {
            let b = nalgebra::DVector::from_iterator(n, points.iter().map(|q| q[axis]));
            let x = lu
                .solve(&b)
                .ok_or_else(|| Error::invalid("the interpolating curve's system is singular"))?;
            for k in 0..n {
                ctrl[k][axis] = x[k];
            }
        }
        Ok((
            Nurbs {
                degree: p,
                knots,
                points: ctrl,
                weights: vec![1.0; n],
            },
            u,
        ))
    }

    /// The point at parameter u in [0, 1].
    pub fn eval(&self, u: f64) -> V3 {
        let u = u.clamp(0.0, 1.0);
        let k = self.degree;
        let span = find_span(&self.knots, k, u);
        let mut ders = [[0.0; 6]; 1];
        basis_ders(&self.knots, k, span, u, 0, &mut ders);
        let (mut num, mut den) = (V3::zeros(), 0.0);
        for j in 0..=k {
            let i = span - k + j;
            let b = ders[0][j] * self.weights[i];
            num += self.points[i] * b;
            den += b;
        }
        num / den
    }

    /// Points at the given fractions of the curve's length (0 = first control point), and the
    /// length.
    pub fn at_length_fractions(&self, fractions: &[f64]) -> (Vec<V3>, f64) {
        let m = self.measure();
        (m.at_fractions(fractions), m.length())
    }

    /// The curve measured along a 96-segment polyline: for a curve that turns a right angle its
    /// length is then off by about 1e-5 of itself and its points by a few micrometres on a bird's
    /// wing. One measure serves every look-up along the curve in a frame.
    pub fn measure(&self) -> Measured {
        Measured::of(
            (0..=POLYLINE)
                .map(|i| self.eval(i as f64 / POLYLINE as f64))
                .collect(),
        )
    }

    /// The basis of this curve's knots and weights at the polyline's parameters (see
    /// `PolylineBasis`).
    pub fn polyline_basis(&self) -> PolylineBasis {
        let k = self.degree;
        let at: Vec<(usize, [f64; 6], f64)> = (0..=POLYLINE)
            .map(|i| {
                let u = (i as f64 / POLYLINE as f64).clamp(0.0, 1.0);
                let span = find_span(&self.knots, k, u);
                let mut ders = [[0.0; 6]; 1];
                basis_ders(&self.knots, k, span, u, 0, &mut ders);
                let mut b = [0.0; 6];
                let mut den = 0.0;
                for j in 0..=k {
                    b[j] = ders[0][j] * self.weights[span - k + j];
                    den += b[j];
                }
                (span, b, den)
            })
            .collect();
        PolylineBasis {
            degree: k,
            knots: self.knots.clone(),
            weights: self.weights.clone(),
            at,
        }
    }

    /// `measure`, with the basis at the polyline's parameters taken from `basis` when it was
    /// made for a curve of these knots and weights (and worked out otherwise). The points are
    /// those `eval` gives, bit for bit.
    pub fn measure_on(&self, basis: &PolylineBasis) -> Measured {
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        if basis.degree != self.degree
            || !same(&basis.knots, &self.knots)
            || !same(&basis.weights, &self.weights)
        {
            return self.measure();
        }
        let k = self.degree;
        Measured::of(
            basis
                .at
                .iter()
                .map(|(span, b, den)| {
                    let mut num = V3::zeros();
                    for j in 0..=k {
                        num += self.points[span - k + j] * b[j];
                    }
                    num / *den
                })
                .collect(),
        )
    }
}

/// A curve's B-spline basis at the polyline's even parameters: each one's knot span, its basis
/// functions times their weights, and their sum. It depends on the knots and weights alone, so
/// the clamped curves of a take (one degree, one number of control points) share one, and
/// measuring a frame's curve is then a weighted sum of its control points at each parameter.
#[derive(Debug, Clone)]
pub struct PolylineBasis {
    degree: usize,
    knots: Vec<f64>,
    weights: Vec<f64>,
    at: Vec<(usize, [f64; 6], f64)>,
}

/// A curve sampled at even parameters, with the cumulative length at each sample.
pub struct Measured {
    pts: Vec<V3>,
    cum: Vec<f64>,
}

impl Measured {
    /// The polyline through `pts`, the curve at even parameters, with its cumulative lengths.
    fn of(pts: Vec<V3>) -> Measured {
        let mut cum = vec![0.0; POLYLINE + 1];
        for i in 1..=POLYLINE {
            cum[i] = cum[i - 1] + (pts[i] - pts[i - 1]).norm();
        }
        Measured { pts, cum }
    }

    /// The curve's length (the polyline's), in the control points' units.
    pub fn length(&self) -> f64 {
        self.cum[POLYLINE]
    }

    /// Points at the given fractions of the length.
    pub fn at_fractions(&self, fractions: &[f64]) -> Vec<V3> {
        let (pts, cum) = (&self.pts, &self.cum);
        fractions
            .iter()
            .map(|&f| {
                let s = f.clamp(0.0, 1.0) * self.length();
                let i = cum.partition_point(|&c| c < s).clamp(1, POLYLINE);
                let seg = cum[i] - cum[i - 1];
                let t = if seg > 0.0 {
                    (s - cum[i - 1]) / seg
                } else {
                    0.0
                };
                pts[i - 1] + (pts[i] - pts[i - 1]) * t
            })
            .collect()
    }

    /// The fraction of the length from the start to parameter `u`.
    pub fn fraction_at(&self, u: f64) -> f64 {
        let x = u.clamp(0.0, 1.0) * POLYLINE as f64;
        let i = (x.floor() as usize).min(POLYLINE - 1);
        let s = self.cum[i] + (self.cum[i + 1] - self.cum[i]) * (x - i as f64);
        if self.length() > 0.0 {
            s / self.length()
        } else {
            0.0
        }
    }

    /// The fraction of the length at the sample nearest to `p`.
    pub fn nearest_fraction(&self, p: V3) -> f64 {
        let i = (0..self.pts.len())
            .min_by(|&a, &b| {
                (self.pts[a] - p)
                    .norm_squared()
                    .total_cmp(&(self.pts[b] - p).norm_squared())
            })
            .unwrap_or(0);
        if self.length() > 0.0 {
            self.cum[i] / self.length()
        } else {
            0.0
        }
    }
}

/// Segments of the polyline that measures a curve's length.
const POLYLINE: usize = 96;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolating_passes_through_every_point() {
        let pts = vec![
            V3::new(0.08, -0.05, 0.0),
            V3::new(0.05, -0.07, 0.01),
            V3::new(0.0, -0.06, 0.005),
            V3::new(-0.01, -0.02, 0.0),
            V3::new(-0.01, 0.0, 0.0),
        ];
        for degree in [2, 3] {
            let (c, u) = Nurbs::interpolating(degree, &pts).unwrap();
            for (p, uk) in pts.iter().zip(&u) {
                assert!((c.eval(*uk) - p).norm() < 1e-12, "degree {degree}: {p:?}");
            }
            // The clamped curve through the same points as control points misses the inner ones.
            let clamped = Nurbs::clamped(degree, pts.clone(), None).unwrap();
            let miss = pts[1..4]
                .iter()
                .map(|p| {
                    (0..=200)
                        .map(|i| (clamped.eval(i as f64 / 200.0) - p).norm())
                        .fold(f64::MAX, f64::min)
                })
                .fold(0.0, f64::max);
            assert!(miss > 1e-3, "degree {degree}: {miss}");
            let m = c.measure();
            let f = u.iter().map(|&x| m.fraction_at(x)).collect::<Vec<_>>();
            assert!(f[0] == 0.0 && (f[4] - 1.0).abs() < 1e-12 && f.windows(2).all(|w| w[1] > w[0]));
        }
        assert!(Nurbs::interpolating(3, &[V3::zeros(), V3::zeros(), V3::x(), V3::y()]).is_err());
    }

    #[test]
    fn a_shared_basis_measures_as_the_curve_itself_does() {
        let pts = |k: f64| -> Vec<V3> {
            (0..6)
                .map(|i| V3::new(0.01 * i as f64, (k + i as f64).sin() * 0.02, 0.003 * k))
                .collect()
        };
        let basis = Nurbs::clamped(3, pts(0.0), None).unwrap().polyline_basis();
        for k in [1.0, 2.5] {
            let c = Nurbs::clamped(3, pts(k), None).unwrap();
            let (shared, own) = (c.measure_on(&basis), c.measure());
            // Bit for bit what `eval` gives, at every sample.
            for (i, p) in shared.pts.iter().enumerate() {
                assert_eq!(*p, c.eval(i as f64 / POLYLINE as f64));
            }
            assert_eq!(shared.cum, own.cum);
        }
        // A basis made for other knots is not used.
        let other = Nurbs::clamped(2, pts(1.0), None).unwrap();
        let m = other.measure_on(&basis);
        assert_eq!(m.pts[17], other.eval(17.0 / POLYLINE as f64));
        // Knots that are not numbers (infinite points' centripetal parameters) measure once, as
        // NaN, rather than never matching their own basis.
        let wild: Vec<V3> = [0.0, 1.0, -1.0, 1.0, -1.0, 1.0]
            .iter()
            .map(|&s| {
                V3::new(s * f64::INFINITY, 0.0, 0.0).map(|c| if c.is_nan() { 0.0 } else { c })
            })
            .collect();
        let (c, _) = Nurbs::interpolating(3, &wild).unwrap();
        assert!(c.measure().length().is_nan());
    }

    #[test]
    fn clamped_ends_and_straight_lines() {
        let pts = vec![
            V3::new(0.0, 0.0, 0.0),
            V3::new(1.0, 0.0, 0.0),
            V3::new(2.0, 0.0, 0.0),
            V3::new(3.0, 0.0, 0.0),
        ];
        let c = Nurbs::clamped(3, pts, None).unwrap();
        assert!((c.eval(0.0) - V3::zeros()).norm() < 1e-12);
        assert!((c.eval(1.0) - V3::new(3.0, 0.0, 0.0)).norm() < 1e-12);
        let (p, len) = c.at_length_fractions(&[0.0, 0.25, 0.5, 1.0]);
        assert!((len - 3.0).abs() < 1e-9);
        for (q, want) in p.iter().zip([0.0, 0.75, 1.5, 3.0]) {
            assert!((q.x - want).abs() < 1e-9, "{q:?}");
        }
    }
}
