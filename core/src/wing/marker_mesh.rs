//! The study's marker mesh: eight markers joined by seven triangles and glued to the markers, with
//! the wing's area and span per frame. The elbow is left out, as in the study (its marker was too
//! erratic).
//! It owns the mesh's topology and measures and imports only the landmark names, so that the
//! exporters draw the same mesh without the fit.

use crate::V3;
use crate::wing::landmark::{MANUS, P4_MID, P4_TIP, P9_MID, P9_TIP, S2_TIP, SHOULDER, WRIST};

/// The mesh's vertices as rig landmarks, in the order `area_and_span` takes them (the shoulder
/// first).
pub const VERTICES: [&str; 8] = [
    SHOULDER, WRIST, MANUS, P9_MID, P9_TIP, P4_TIP, P4_MID, S2_TIP,
];

/// Triangles as indices into VERTICES.
pub const TRIANGLES: [[usize; 3]; 7] = [
    [0, 1, 7], // shoulder, wrist, s2_tip
    [1, 6, 7], // wrist, p4_mid, s2_tip
    [1, 2, 6], // wrist, manus, p4_mid
    [2, 3, 6], // manus, p9_mid, p4_mid
    [3, 5, 6], // p9_mid, p4_tip, p4_mid
    [3, 4, 5], // p9_mid, p9_tip, p4_tip
    [7, 6, 5], // s2_tip, p4_mid, p4_tip
];

/// Area (m^2) and semi-span (m, the farthest vertex from the shoulder along the wing's lateral
/// axis) of one frame's mesh; None when a vertex is missing.
pub fn area_and_span(vertices: &[Option<V3>; 8], lateral: &V3) -> Option<(f64, f64)> {
    let v: Vec<V3> = vertices.iter().copied().collect::<Option<_>>()?;
    let area = TRIANGLES
        .iter()
        .map(|t| 0.5 * (v[t[1]] - v[t[0]]).cross(&(v[t[2]] - v[t[0]])).norm())
        .sum();
    let span = v
        .iter()
        .map(|p| (p - v[0]).dot(lateral))
        .fold(0.0, f64::max);
    Some((area, span))
}
