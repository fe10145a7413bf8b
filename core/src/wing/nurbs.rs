//! The interremigial curve: a clamped NURBS curve through its control points (the study's Maya
//! curve), evaluated by its B-spline basis, with points spread evenly by arc length.

use crate::V3;
use crate::error::{Error, Result};
use crate::spline::{basis_ders, find_span};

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

    /// Points at the given fractions of the curve's length (0 = first control point). The length
    /// is measured on a 96-segment polyline: for a curve that turns a right angle its length is
    /// then off by about 1e-5 of itself and its points by a few micrometres on a bird's wing.
    pub fn at_length_fractions(&self, fractions: &[f64]) -> (Vec<V3>, f64) {
        const N: usize = 96;
        let pts: Vec<V3> = (0..=N).map(|i| self.eval(i as f64 / N as f64)).collect();
        let mut cum = vec![0.0; N + 1];
        for i in 1..=N {
            cum[i] = cum[i - 1] + (pts[i] - pts[i - 1]).norm();
        }
        let total = cum[N];
        let out = fractions
            .iter()
            .map(|&f| {
                let s = f.clamp(0.0, 1.0) * total;
                let i = cum.partition_point(|&c| c < s).clamp(1, N);
                let seg = cum[i] - cum[i - 1];
                let t = if seg > 0.0 {
                    (s - cum[i - 1]) / seg
                } else {
                    0.0
                };
                pts[i - 1] + (pts[i] - pts[i - 1]) * t
            })
            .collect();
        (out, total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
