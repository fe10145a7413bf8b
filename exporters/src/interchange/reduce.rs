//! Keyframe reduction: for one channel, the fewest keys whose curve, as a glTF player
//! interpolates it, stays within a bound of every full-rate sample (millimetres for positions,
//! degrees for rotations, the angle between the played and the sampled rotation).
//!
//! The keys' values (and, for CUBICSPLINE, their in- and out-tangents) are fitted by least
//! squares to every sample, not copied from the samples at the key times: a curve allowed to pass
//! within the bound of the keyed samples, rather than through them, spans more samples per key.
//! Keys are added where the fit strays most until every sample is within the bound, then each key
//! is tried away with its neighbours refitted. The bound is checked on what the file will hold
//! (f32 values, unit rotation keys) with the player's own interpolation: slerp between LINEAR
//! rotation keys, the Hermite curve (tangents times the key interval) then normalised for
//! CUBICSPLINE rotations.
//!
//! It owns the choice of keys and their values; the channels are `clip`'s.

use glam::DQuat;
use nalgebra::{Quaternion, UnitQuaternion, Vector4};
use wingfit_core::V3;

use crate::interchange::channel::{Channel, Tangents, Values};

/// How a reduced channel is played between its keys.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Interpolation {
    /// glTF LINEAR: lerp for positions, slerp for rotations. Every importer plays it.
    #[default]
    Linear,
    /// glTF CUBICSPLINE (Hermite, with fitted tangents) where it takes fewer bytes than LINEAR;
    /// a channel it does not shrink stays LINEAR.
    Cubic,
}

/// Components of a key or sample: x, y, z (metres) for a position, or the quaternion's x, y, z, w.
type Row = [f64; 4];

/// One channel's samples as rows, and how its error is measured.
struct Samples<'a> {
    times: &'a [f64],
    rows: Vec<Row>,
    rotation: bool,
    cubic: bool,
}

/// A fitted curve: keys (indices of samples), their values and, for a cubic, tangents per second.
#[derive(Clone)]
struct Curve {
    keys: Vec<usize>,
    values: Vec<Row>,
    ins: Vec<Row>,
    outs: Vec<Row>,
}

fn f32_row(r: Row) -> Row {
    r.map(|x| x as f32 as f64)
}

/// A unit quaternion's component as a glTF normalized 16-bit integer (read back as c / 32767).
pub fn to_i16(x: f64) -> i16 {
    (x * 32767.0).round().clamp(-32767.0, 32767.0) as i16
}

/// A unit quaternion's components as the normalized 16-bit integers store them.
fn i16_row(r: Row) -> Row {
    r.map(|x| f64::from(to_i16(x)) / 32767.0)
}

fn norm(r: &Row) -> f64 {
    r.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dquat(r: &Row) -> DQuat {
    DQuat::from_xyzw(r[0], r[1], r[2], r[3])
}

/// Hermite basis at s in [0, 1]: weights of the start value, the start's out-tangent times the
/// interval, the end value and the end's in-tangent times the interval (glTF's CUBICSPLINE).
fn hermite(s: f64) -> [f64; 4] {
    let (s2, s3) = (s * s, s * s * s);
    [
        2.0 * s3 - 3.0 * s2 + 1.0,
        s3 - 2.0 * s2 + s,
        -2.0 * s3 + 3.0 * s2,
        s3 - s2,
    ]
}

impl Samples<'_> {
    fn dim(&self) -> usize {
        if self.rotation { 4 } else { 3 }
    }

    /// A key's value as the file holds it: LINEAR rotation keys as 16-bit integers (a glTF
    /// rotation may be stored so, 0.004 degrees apart at most, half the bytes of f32), the rest
    /// as f32 (cubic tangents leave the integers' -1..1).
    fn stored(&self, r: Row) -> Row {
        if self.rotation && !self.cubic {
            i16_row(r)
        } else {
            f32_row(r)
        }
    }

    /// The curve's value at sample i, in segment k (keys[k] <= i <= keys[k + 1]), as played.
    fn play(&self, c: &Curve, k: usize, i: usize) -> Row {
        if c.keys.len() == 1 {
            return c.values[0];
        }
        let (a, b) = (c.keys[k], c.keys[k + 1]);
        let dt = self.times[b] - self.times[a];
        let s = (self.times[i] - self.times[a]) / dt;
        let (va, vb) = (c.values[k], c.values[k + 1]);
        if !self.cubic {
            if self.rotation {
                return dquat(&va).slerp(dquat(&vb), s).to_array();
            }
            return std::array::from_fn(|d| va[d] + (vb[d] - va[d]) * s);
        }
        let h = hermite(s);
        let (out, inn) = (c.outs[k], c.ins[k + 1]);
        let p: Row = std::array::from_fn(|d| {
            h[0] * va[d] + h[1] * dt * out[d] + h[2] * vb[d] + h[3] * dt * inn[d]
        });
        if self.rotation {
            let n = norm(&p).max(f64::MIN_POSITIVE);
            return p.map(|x| x / n);
        }
        p
    }

    /// Millimetres or degrees between a played value and sample i.
    fn error(&self, p: &Row, i: usize) -> f64 {
        let d = &self.rows[i];
        let e = if self.rotation {
            // The angle of the rotation played: stored keys are unit only to their precision,
            // and acos near 1 would read 1e-5 off unit length as most of a degree.
            let l = norm(p).max(f64::MIN_POSITIVE);
            let dot: f64 = (0..4).map(|k| p[k] * d[k]).sum::<f64>().abs() / l;
            2.0 * dot.min(1.0).acos().to_degrees()
        } else {
            (0..3).map(|k| (p[k] - d[k]).powi(2)).sum::<f64>().sqrt() * 1e3
        };
        // A curve that is not a number anywhere is as far off as can be.
        if e.is_nan() { f64::INFINITY } else { e }
    }

    /// The worst error over segment k and the sample where it is.
    fn segment_error(&self, c: &Curve, k: usize) -> (f64, usize) {
        (c.keys[k]..=c.keys[k + 1])
            .map(|i| (self.error(&self.play(c, k, i), i), i))
            .fold((-1.0, c.keys[k]), |m, x| if x.0 > m.0 { x } else { m })
    }

    /// Least-squares values (and tangents) of the keys `keys[lo..=hi]` to the samples between
    /// them, the first and last values held at `ends`. Updates `c` in place; what the file stores
    /// (f32, unit rotation keys) is what is left in it.
    fn fit(&self, c: &mut Curve, lo: usize, hi: usize, ends: (Row, Row)) {
        let m = hi - lo + 1;
        let cubic = self.cubic;
        // Unknowns per key: the value, or (in-tangent, value, out-tangent) for a cubic, whose
        // samples each touch 4 consecutive unknowns: a band matrix.
        let per = if cubic { 3 } else { 1 };
        let w = if cubic { 3 } else { 1 };
        let n = m * per;
        let vi = |k: usize| k * per + usize::from(cubic);
        let mut band = Band::new(n, w);
        let dim = self.dim();
        let mut rhs = vec![[0.0; 4]; n];
        for k in 0..m - 1 {
            let (a, b) = (c.keys[lo + k], c.keys[lo + k + 1]);
            let dt = self.times[b] - self.times[a];
            // The last segment takes its end sample; the others leave it to the next.
            let end = if k == m - 2 { b } else { b - 1 };
            for i in a..=end {
                let s = (self.times[i] - self.times[a]) / dt;
                let (idx, wts): (Vec<usize>, Vec<f64>) = if cubic {
                    let h = hermite(s);
                    (
                        vec![vi(k), vi(k) + 1, vi(k + 1) - 1, vi(k + 1)],
                        vec![h[0], h[1] * dt, h[3] * dt, h[2]],
                    )
                } else {
                    (vec![vi(k), vi(k + 1)], vec![1.0 - s, s])
                };
                for (p, &ip) in idx.iter().enumerate() {
                    for (q, &iq) in idx.iter().enumerate() {
                        band.add(ip, iq, wts[p] * wts[q]);
                    }
                    for (r, x) in rhs[ip].iter_mut().zip(&self.rows[i]).take(dim) {
                        *r += wts[p] * x;
                    }
                }
            }
            if cubic {
                // A short pull of each tangent towards the chord: a segment with no sample
                // inside it leaves its tangents free otherwise.
                let lambda = 1e-6;
                let chord: Row = std::array::from_fn(|d| (self.rows[b][d] - self.rows[a][d]) / dt);
                for ip in [vi(k) + 1, vi(k + 1) - 1] {
                    band.add(ip, ip, lambda * dt * dt);
                    for d in 0..dim {
                        rhs[ip][d] += lambda * dt * dt * chord[d];
                    }
                }
            }
        }
        let mut fixed = vec![(vi(0), ends.0), (vi(m - 1), ends.1)];
        if cubic {
            // The first key's in-tangent and the last's out-tangent play no part in the window.
            let keep_in = c.ins[lo];
            let keep_out = c.outs[hi];
            fixed.push((0, keep_in));
            fixed.push((n - 1, keep_out));
        }
        for (j, x) in fixed {
            band.fix(j, &x, &mut rhs, dim);
        }
        let x = band.solve(rhs);
        for k in 0..m {
            let mut v = x[vi(k)];
            if self.rotation {
                let l = norm(&v).max(f64::MIN_POSITIVE);
                v = v.map(|x| x / l);
            }
            c.values[lo + k] = self.stored(v);
            if cubic {
                if k > 0 {
                    c.ins[lo + k] = f32_row(x[vi(k) - 1]);
                }
                if k < m - 1 {
                    c.outs[lo + k] = f32_row(x[vi(k) + 1]);
                }
            }
        }
    }
}

/// A symmetric band matrix (half-bandwidth w) and its Cholesky solve. A window's normal
/// equations couple only neighbouring keys, and a window can span hundreds of keys: nalgebra's
/// dense Cholesky would be cubic in them, and it has no banded solver.
struct Band {
    n: usize,
    w: usize,
    /// a[i * (w + 1) + d] = A[i][i - d].
    a: Vec<f64>,
}

impl Band {
    fn new(n: usize, w: usize) -> Band {
        Band {
            n,
            w,
            a: vec![0.0; n * (w + 1)],
        }
    }

    fn at(&mut self, i: usize, j: usize) -> &mut f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        &mut self.a[i * (self.w + 1) + (i - j)]
    }

    fn add(&mut self, i: usize, j: usize, v: f64) {
        if i >= j {
            *self.at(i, j) += v;
        }
    }

    /// Holds unknown j at x: its coupling moves to the right-hand side.
    fn fix(&mut self, j: usize, x: &Row, rhs: &mut [Row], dim: usize) {
        let lo = j.saturating_sub(self.w);
        let hi = (j + self.w).min(self.n - 1);
        for i in (lo..=hi).filter(|&i| i != j) {
            let a = *self.at(i, j);
            for (r, x) in rhs[i].iter_mut().zip(x).take(dim) {
                *r -= a * x;
            }
            *self.at(i, j) = 0.0;
        }
        *self.at(j, j) = 1.0;
        rhs[j] = *x;
    }

    fn solve(mut self, mut b: Vec<Row>) -> Vec<Row> {
        let (n, w) = (self.n, self.w);
        for i in 0..n {
            for j in i.saturating_sub(w)..=i {
                let mut s = *self.at(i, j);
                for k in i.saturating_sub(w)..j {
                    s -= self.a[i * (w + 1) + (i - k)] * self.a[j * (w + 1) + (j - k)];
                }
                if i == j {
                    *self.at(i, i) = s.max(1e-300).sqrt();
                } else {
                    *self.at(i, j) = s / self.a[j * (w + 1)];
                }
            }
        }
        for i in 0..n {
            for k in i.saturating_sub(w)..i {
                let l = self.a[i * (w + 1) + (i - k)];
                let bk = b[k];
                for (x, y) in b[i].iter_mut().zip(bk) {
                    *x -= l * y;
                }
            }
            let l = self.a[i * (w + 1)];
            b[i] = b[i].map(|x| x / l);
        }
        for i in (0..n).rev() {
            for k in i + 1..(i + w + 1).min(n) {
                let l = self.a[k * (w + 1) + (k - i)];
                let bk = b[k];
                for (x, y) in b[i].iter_mut().zip(bk) {
                    *x -= l * y;
                }
            }
            let l = self.a[i * (w + 1)];
            b[i] = b[i].map(|x| x / l);
        }
        b
    }
}

/// The samples on either side of each gap in `times` (a step over 1.5 times the smallest): a
/// player interpolates across a gap between the keys at its edges, as it does at full rate, so
/// those stay keys, held at their samples.
fn gap_edges(times: &[f64]) -> Vec<usize> {
    let step = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    (1..times.len())
        .filter(|&i| times[i] - times[i - 1] > 1.5 * step)
        .flat_map(|i| [i - 1, i])
        .collect()
}

/// The curve within `tol` of every sample: keys added where it strays most, then thinned. The
/// first and last samples and `pins` are keys held at their samples.
fn fit_curve(s: &Samples, tol: f64, pins: &[usize]) -> Curve {
    let n = s.rows.len();
    let mut keys: Vec<usize> = [0, n - 1].iter().chain(pins).copied().collect();
    keys.sort_unstable();
    keys.dedup();
    let m = keys.len();
    let mut c = Curve {
        values: keys.iter().map(|&i| s.stored(s.rows[i])).collect(),
        keys,
        ins: vec![[0.0; 4]; m],
        outs: vec![[0.0; 4]; m],
    };
    // Keys whose values are held at their samples: where a segment with no sample inside it
    // still strays, the least-squares values are given up for the samples themselves.
    let mut held = vec![false; n];
    for &k in &c.keys {
        held[k] = true;
    }
    let pinned = held.clone();
    loop {
        fit_all(s, &mut c, &held);
        let mut add = Vec::new();
        let mut changed = false;
        for k in 0..c.keys.len() - 1 {
            let (a, b) = (c.keys[k], c.keys[k + 1]);
            let (e, _) = s.segment_error(&c, k);
            if e <= tol {
                continue;
            }
            if b > a + 1 {
                let (_, i) = (a + 1..b)
                    .map(|i| (s.error(&s.play(&c, k, i), i), i))
                    .fold((-1.0, a + 1), |m, x| if x.0 > m.0 { x } else { m });
                add.push(i);
            } else {
                for i in [a, b] {
                    changed |= !held[i];
                    held[i] = true;
                }
            }
        }
        if add.is_empty() && !changed {
            break;
        }
        for i in add {
            let k = c.keys.partition_point(|&x| x < i);
            c.keys.insert(k, i);
            c.values.insert(k, s.stored(s.rows[i]));
            c.ins.insert(k, [0.0; 4]);
            c.outs.insert(k, [0.0; 4]);
        }
    }
    // Each pass frees room for the next; a few are enough.
    for _ in 0..THIN_PASSES {
        let before = c.keys.len();
        thin(s, &mut c, tol, &pinned);
        if c.keys.len() == before {
            break;
        }
    }
    c
}

/// Most passes of `thin` over a curve.
const THIN_PASSES: usize = 3;

/// Fits every window between held keys (whose values are their samples').
fn fit_all(s: &Samples, c: &mut Curve, held: &[bool]) {
    let mut lo = 0;
    for hi in 1..c.keys.len() {
        if held[c.keys[hi]] {
            let ends = (s.stored(s.rows[c.keys[lo]]), s.stored(s.rows[c.keys[hi]]));
            s.fit(c, lo, hi, ends);
            lo = hi;
        }
    }
}

/// Tries each key but the pinned ones away, its two neighbours on each side refitted with the
/// window's ends held, and keeps the removal where the window stays within `tol`.
fn thin(s: &Samples, c: &mut Curve, tol: f64, pinned: &[bool]) {
    let mut k = 1;
    while k + 1 < c.keys.len() {
        if pinned[c.keys[k]] {
            k += 1;
            continue;
        }
        // The window stops at a pinned neighbour, which keeps its sample's value.
        let lo = if pinned[c.keys[k - 1]] {
            k - 1
        } else {
            k.saturating_sub(2)
        };
        let hi = if pinned[c.keys[k + 1]] {
            k + 1
        } else {
            (k + 2).min(c.keys.len() - 1)
        };
        let mut t = c.clone();
        t.keys.remove(k);
        t.values.remove(k);
        t.ins.remove(k);
        t.outs.remove(k);
        let hi = hi - 1;
        let ends = (t.values[lo], t.values[hi]);
        s.fit(&mut t, lo, hi, ends);
        if (lo..hi).all(|j| s.segment_error(&t, j).0 <= tol) {
            *c = t;
        } else {
            k += 1;
        }
    }
}

/// Bytes a curve of m keys takes in the file: a float time and the values (and tangents), f32
/// but for LINEAR rotations' 16-bit integers.
fn bytes(m: usize, rotation: bool, cubic: bool) -> usize {
    let value = match (rotation, cubic) {
        (true, false) => 8,
        (true, true) => 3 * 16,
        (false, false) => 12,
        (false, true) => 3 * 12,
    };
    m * (4 + value)
}

/// Reduces the channel to the keys that keep it within `tol` (mm or degrees) of every sample it
/// has now, played as `interp` says. A channel that stays within `tol` of its first value keeps
/// that one key.
pub fn reduce(c: &mut Channel, tol: f64, interp: Interpolation) {
    let n = c.times.len();
    if n <= 2 {
        return;
    }
    let (rows, rotation): (Vec<Row>, bool) = match &c.values {
        Values::Translation(p) => (p.iter().map(|v| [v.x, v.y, v.z, 0.0]).collect(), false),
        Values::Rotation(q) => (
            q.iter()
                .map(|q| {
                    let v = q.coords;
                    [v.x, v.y, v.z, v.w]
                })
                .collect(),
            true,
        ),
    };
    let mut s = Samples {
        times: &c.times,
        rows,
        rotation,
        cubic: false,
    };
    let first = Curve {
        keys: vec![0],
        values: vec![f32_row(s.rows[0])],
        ins: vec![],
        outs: vec![],
    };
    if (0..n).all(|i| s.error(&first.values[0], i) <= tol) {
        c.times.truncate(1);
        c.values = values(&c.values, &first.values);
        c.tangents = None;
        return;
    }
    let pins = gap_edges(&c.times);
    let linear = fit_curve(&s, tol, &pins);
    let mut best = (linear, false);
    if interp == Interpolation::Cubic {
        s.cubic = true;
        let cubic = fit_curve(&s, tol, &pins);
        if bytes(cubic.keys.len(), rotation, true) < bytes(best.0.keys.len(), rotation, false) {
            best = (cubic, true);
        }
    }
    let (curve, cubic) = best;
    c.times = curve.keys.iter().map(|&i| c.times[i]).collect();
    c.tangents = cubic.then(|| match &c.values {
        Values::Translation(_) => Tangents::Translation {
            ins: curve
                .ins
                .iter()
                .map(|r| V3::new(r[0], r[1], r[2]))
                .collect(),
            outs: curve
                .outs
                .iter()
                .map(|r| V3::new(r[0], r[1], r[2]))
                .collect(),
        },
        Values::Rotation(_) => Tangents::Rotation {
            ins: curve.ins.iter().map(|r| Vector4::from(*r)).collect(),
            outs: curve.outs.iter().map(|r| Vector4::from(*r)).collect(),
        },
    });
    c.values = values(&c.values, &curve.values);
    c.short = rotation && !cubic;
}

/// Rows back into a channel's values of the same kind.
fn values(kind: &Values, rows: &[Row]) -> Values {
    match kind {
        Values::Translation(_) => {
            Values::Translation(rows.iter().map(|r| V3::new(r[0], r[1], r[2])).collect())
        }
        Values::Rotation(_) => Values::Rotation(
            rows.iter()
                .map(|r| UnitQuaternion::new_unchecked(Quaternion::new(r[3], r[0], r[1], r[2])))
                .collect(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interchange::channel::Target;

    /// What a player plays of channel c at t: lerp / slerp, or the Hermite curve (normalised for
    /// a rotation), written apart from `Samples::play`.
    fn played(c: &Channel, t: f64) -> Row {
        let k = c
            .times
            .partition_point(|&x| x <= t)
            .clamp(1, c.times.len() - 1)
            - 1;
        let dt = c.times[k + 1] - c.times[k];
        let s = ((t - c.times[k]) / dt).clamp(0.0, 1.0);
        let h = hermite(s);
        match (&c.values, &c.tangents) {
            (Values::Translation(p), None) => {
                let v = p[k] + (p[k + 1] - p[k]) * s;
                [v.x, v.y, v.z, 0.0]
            }
            (Values::Translation(p), Some(Tangents::Translation { ins, outs })) => {
                let v =
                    p[k] * h[0] + outs[k] * dt * h[1] + p[k + 1] * h[2] + ins[k + 1] * dt * h[3];
                [v.x, v.y, v.z, 0.0]
            }
            (Values::Rotation(q), None) => {
                let v = q[k].slerp(&q[k + 1], s).coords;
                [v.x, v.y, v.z, v.w]
            }
            (Values::Rotation(q), Some(Tangents::Rotation { ins, outs })) => {
                let v = (q[k].coords * h[0]
                    + outs[k] * dt * h[1]
                    + q[k + 1].coords * h[2]
                    + ins[k + 1] * dt * h[3])
                    .normalize();
                [v.x, v.y, v.z, v.w]
            }
            _ => panic!("tangents of the other kind"),
        }
    }

    fn channel(values: Values, times: &[f64]) -> Channel {
        Channel {
            target: Target::Joint(1),
            times: times.to_vec(),
            values,
            tangents: None,
            short: false,
        }
    }

    #[test]
    fn reduction_keeps_the_bound_and_spends_fewer_bytes() {
        let times: Vec<f64> = (0..400).map(|i| i as f64 / 500.0).collect();
        let p: Vec<V3> = times
            .iter()
            .map(|t| V3::new(0.02 * (30.0 * t).sin(), 0.3 * t, 2e-4 * (100.0 * t).cos()))
            .collect();
        let q: Vec<UnitQuaternion<f64>> = times
            .iter()
            .map(|t| UnitQuaternion::from_euler_angles(0.5 * (30.0 * t).sin(), 0.3 * t, 0.1))
            .collect();
        for interp in [Interpolation::Linear, Interpolation::Cubic] {
            for values in [Values::Translation(p.clone()), Values::Rotation(q.clone())] {
                let full = channel(values, &times);
                let mut c = full.clone();
                reduce(&mut c, 0.5, interp);
                let rotation = matches!(c.values, Values::Rotation(_));
                let s = Samples {
                    times: &full.times,
                    rows: match &full.values {
                        Values::Translation(p) => p.iter().map(|v| [v.x, v.y, v.z, 0.0]).collect(),
                        Values::Rotation(q) => q
                            .iter()
                            .map(|q| [q.coords.x, q.coords.y, q.coords.z, q.coords.w])
                            .collect(),
                    },
                    rotation,
                    cubic: false,
                };
                let worst = times
                    .iter()
                    .enumerate()
                    .map(|(i, &t)| s.error(&played(&c, t), i))
                    .fold(0.0, f64::max);
                assert!(worst <= 0.5 + 1e-6, "{interp:?}: {worst}");
                let cubic = c.tangents.is_some();
                assert_eq!(c.short, rotation && !cubic);
                let full_bytes = times.len() * if rotation { 16 } else { 12 };
                let reduced = bytes(c.times.len(), rotation, cubic);
                assert!(
                    reduced * 3 < full_bytes,
                    "{interp:?}: {reduced} of {full_bytes} bytes"
                );
                // The first and last keys are the samples as stored (a rotation on the 16-bit
                // grid, 0.0035 degrees at most): a loop closed on them stays closed.
                let (first, last) = (played(&c, times[0]), played(&c, times[399]));
                assert!(s.error(&first, 0) < 1e-2 && s.error(&last, 399) < 1e-2);
            }
        }
    }

    #[test]
    fn the_keys_on_either_side_of_a_gap_stay_at_their_samples() {
        // Frames 100-129 unfitted: a player crosses the gap from frame 99's key to frame 130's,
        // at full rate as after reduction.
        let frames: Vec<usize> = (0..100).chain(130..300).collect();
        let times: Vec<f64> = frames.iter().map(|&f| f as f64 / 500.0).collect();
        let q: Vec<UnitQuaternion<f64>> = times
            .iter()
            .map(|t| UnitQuaternion::from_euler_angles(0.2 * t, 0.3 * t, 0.1))
            .collect();
        let mut c = channel(Values::Rotation(q.clone()), &times);
        reduce(&mut c, 0.5, Interpolation::Linear);
        assert!(c.times.len() < 10, "{} keys", c.times.len());
        let Values::Rotation(kept) = &c.values else {
            panic!("a rotation channel");
        };
        for i in [99, 100] {
            let k = c.times.iter().position(|&t| t == times[i]);
            let k = k.unwrap_or_else(|| panic!("no key at frame {}", frames[i]));
            assert!(kept[k].angle_to(&q[i]).to_degrees() < 0.01);
        }
    }

    #[test]
    fn a_channel_within_the_bound_of_its_first_value_keeps_one_key() {
        let times: Vec<f64> = (0..50).map(|i| i as f64 / 500.0).collect();
        let p = (0..50)
            .map(|i| V3::new(0.0, 1e-4 * (i % 3) as f64, 0.0))
            .collect();
        let mut c = channel(Values::Translation(p), &times);
        reduce(&mut c, 0.5, Interpolation::Cubic);
        assert_eq!(c.times.len(), 1);
        assert!(c.tangents.is_none());
    }
}
