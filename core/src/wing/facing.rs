//! Which way the bird faces and which wing is filmed, read from the arm's own markers. Two facts
//! of every flapping bird wing carry it: the wrist flaps about a fore-aft axis (tilted by the
//! stroke plane, but never the span), and the elbow points back from the shoulder-wrist line (the
//! arm folds in a Z, humerus back, forearm forward); the wrist then says which wing it is.
//! Neither depends on where the shoulder marker sits on the joint or on how far the humerus is
//! retracted, which is why the humerus's own direction is not used: a starling in a wind tunnel
//! holds its humerus 70 degrees back, and reading its axes from the humerus put its span along
//! the direction of flight.
//!
//! It owns the reading (`Facing::read`) and the warning when a body frame or a session's side
//! disagrees with it (`disagreement`); `body` reads it for a bird that neither travels nor is given
//! an axis. It imports only `markers`, the landmark names and `rig::Side`.

use nalgebra::{Matrix3, SymmetricEigen};
use serde::Serialize;

use crate::V3;
use crate::wing::landmark::{ELBOW, SHOULDER, WRIST};
use crate::wing::markers::Markers;
use crate::wing::rig::Side;

/// How the arm says the bird faces (report.json's `body.facing`). Calibration axes.
#[derive(Debug, Clone, Serialize)]
pub struct Facing {
    /// Forward as the arm reads it, unit length: the flap axis made horizontal, pointing away
    /// from the side the elbow lies on.
    pub forward: [f64; 3],
    /// The calibration axis across gravity nearest `forward`, as `[body] forward` spells it.
    pub nearest_axis: &'static str,
    /// `forward`'s angle from `nearest_axis`, degrees.
    pub nearest_axis_deg: f64,
    /// The wing the wrist is on, facing `forward`.
    pub side: Side,
    /// The fraction of the frames read in which the elbow lies behind the shoulder-wrist line.
    pub elbow_behind: f64,
    /// The flap axis's angle above or below the horizontal, degrees: the axis the wrist turns
    /// about relative to the shoulder from frame to frame, which is the fore-aft axis tilted by
    /// the stroke plane.
    pub flap_axis_tilt_deg: f64,
    /// The share of the wrist's motion (its squared steps from frame to frame) that turns about
    /// the flap axis explain: 1 for a wing that only flaps.
    pub flap_explained: f64,
    /// Frames with the shoulder, elbow and wrist markers and the arm bent.
    pub frames: usize,
    /// Whether the reading is trusted (`Facing::sure`): only a trusted one is warned by or
    /// taken for forward.
    pub trusted: bool,
}

/// Fewer frames, or steps between consecutive ones, than this are not read: the flap axis
/// needs most of a wingbeat.
const MIN_FRAMES: usize = 20;
/// A reading is trusted when the elbow lies behind in at least this share of the frames (near
/// the top and bottom of the stroke its offset from the shoulder-wrist line is mostly vertical,
/// so its side along the flap axis is noise there: the independent generator's wind-tunnel birds
/// read 0.73-1.0)...
const SURE_ELBOW_BEHIND: f64 = 0.65;
/// ...turns about the flap axis explain at least this share of the wrist's motion...
const SURE_EXPLAINED: f64 = 0.6;
/// ...and the flap axis is within this many degrees of the horizontal.
const SURE_TILT_DEG: f64 = 60.0;
/// A body frame's forward further than this from a trusted reading is warned about, degrees.
const DISAGREE_DEG: f64 = 60.0;

impl Facing {
    /// The arm's reading; None when too few frames hold the arm's three markers bent (or too
    /// few of them follow one another), when the wrist does not move, or when the flap axis is
    /// vertical.
    pub fn read(markers: &Markers, up: V3) -> Option<Facing> {
        let horizontal = |v: V3| v - up * v.dot(&up);
        // Per frame: the elbow's unit offset from the shoulder-wrist line, and the wrist from the
        // shoulder.
        let arm: Vec<Option<(V3, V3)>> = (0..markers.n_frames)
            .map(|f| {
                let s = markers.get(SHOULDER, f)?;
                let (a, b) = (markers.get(ELBOW, f)? - s, markers.get(WRIST, f)? - s);
                let perp = a - b * (a.dot(&b) / b.norm_squared().max(1e-12));
                (perp.norm() > 1e-4 && b.norm() > 1e-4).then(|| (perp.normalize(), b))
            })
            .collect();
        let read: Vec<(V3, V3)> = arm.iter().flatten().copied().collect();
        if read.len() < MIN_FRAMES {
            return None;
        }
        // The flap axis: what the wrist turns about from frame to frame (`flap_axis`).
        let steps: Vec<(V3, V3)> = arm
            .windows(2)
            .filter_map(|w| Some((w[0]?.1, w[1]?.1)))
            .collect();
        if steps.len() < MIN_FRAMES {
            return None;
        }
        let (axis, flap_explained) = flap_axis(&steps)?;
        let along = horizontal(axis);
        if along.norm() < 1e-9 {
            return None;
        }
        // Which way along it is back: where the elbow points from the shoulder-wrist line.
        let back = along.normalize()
            * read
                .iter()
                .map(|(u, _)| u.dot(&along))
                .sum::<f64>()
                .signum();
        let forward = -back;
        let behind = read.iter().filter(|(u, _)| u.dot(&back) > 0.0).count();
        let n = read.len() as f64;
        let mean = read.iter().map(|(_, b)| b).sum::<V3>() / n;
        let side = if mean.dot(&up.cross(&forward)) >= 0.0 {
            Side::Left
        } else {
            Side::Right
        };
        let (nearest_axis, nearest_axis_deg) = nearest_axis(forward, up);
        let mut f = Facing {
            forward: forward.into(),
            nearest_axis,
            nearest_axis_deg,
            side,
            elbow_behind: behind as f64 / n,
            flap_axis_tilt_deg: axis.dot(&up).abs().clamp(0.0, 1.0).asin().to_degrees(),
            flap_explained,
            frames: read.len(),
            trusted: false,
        };
        f.trusted = f.sure();
        Some(f)
    }

    /// Whether the reading holds: the wrist turns mostly about one axis, near enough horizontal
    /// to be a fore-aft one, and the elbow lies behind in most frames.
    fn sure(&self) -> bool {
        self.elbow_behind >= SURE_ELBOW_BEHIND
            && self.flap_explained >= SURE_EXPLAINED
            && self.flap_axis_tilt_deg <= SURE_TILT_DEG
    }

    /// What the reading rests on, for a warning.
    fn evidence(&self) -> String {
        format!(
            "the wrist flaps about a fore-aft axis {:.0} deg off the horizontal, and in {:.0}% of {} frames the elbow lies behind the shoulder-wrist line along it; read {:.0} deg from {}",
            self.flap_axis_tilt_deg,
            self.elbow_behind * 100.0,
            self.frames,
            self.nearest_axis_deg,
            self.nearest_axis
        )
    }

    /// The warning when a bird that does not travel takes its forward axis from the arm.
    pub fn taken(&self) -> String {
        format!(
            "the forward axis is read from the arm: the bird faces {} ({}); set [body] forward = \"{}\" in the session to fix it",
            self.nearest_axis,
            self.evidence(),
            self.nearest_axis
        )
    }
}

/// How well turns about the unit axis `a` explain the steps: for each step from b0 to b1 (the
/// wrist from the shoulder), the share of the step a turn about `a` can make, weighted by its
/// length squared. A turn about `a` moves the wrist along `a x m` at the step's midpoint `m`, so
/// that share is the step's component along `a x m`; it equals the whole step when `a` is the
/// turn's own axis, however far the wrist sits fore or aft of square to it.
fn explained(a: V3, steps: &[(V3, V3)]) -> f64 {
    steps
        .iter()
        .map(|(b0, b1)| {
            let (m, d) = ((b0 + b1) / 2.0, b1 - b0);
            let t = a.cross(&m);
            let tt = t.norm_squared();
            if tt < 1e-12 {
                0.0
            } else {
                d.dot(&t).powi(2) / tt
            }
        })
        .sum()
}

/// The flap axis (unit, either sign) and the share of the steps it explains; None when the
/// wrist does not move. The axis is the top eigenvector of the turns b0 x b1: each is the part of
/// a step's turn square to the wrist, so a wrist held well fore or aft of square to the axis
/// leans it (the study generator's, 45 degrees ahead, reads 34-41 degrees off its flight). The
/// axis that explains most of the steps is sharper on such a wing but, on a wrist that loops
/// (elevation and sweep out of phase, as the independent generator's), turns to the span.
fn flap_axis(steps: &[(V3, V3)]) -> Option<(V3, f64)> {
    let turns = steps
        .iter()
        .map(|(b0, b1)| {
            let t = b0.cross(b1);
            t * t.transpose()
        })
        .sum::<Matrix3<f64>>();
    let eig = SymmetricEigen::new(turns);
    let axis: V3 = eig.eigenvectors.column(eig.eigenvalues.imax()).into_owned();
    let total: f64 = steps.iter().map(|(b0, b1)| (b1 - b0).norm_squared()).sum();
    (total > 0.0).then(|| (axis, explained(axis, steps) / total))
}

/// `±x`, `±y` or `±z`: the calibration axis across gravity nearest `v`, and the angle, degrees.
fn nearest_axis(v: V3, up: V3) -> (&'static str, f64) {
    const AXES: [(&str, [f64; 3]); 6] = [
        ("+x", [1.0, 0.0, 0.0]),
        ("-x", [-1.0, 0.0, 0.0]),
        ("+y", [0.0, 1.0, 0.0]),
        ("-y", [0.0, -1.0, 0.0]),
        ("+z", [0.0, 0.0, 1.0]),
        ("-z", [0.0, 0.0, -1.0]),
    ];
    AXES.iter()
        .map(|(name, a)| (*name, V3::from(*a)))
        .filter(|(_, a)| a.dot(&up).abs() < 0.5)
        .map(|(name, a)| (name, a.dot(&v).clamp(-1.0, 1.0).acos().to_degrees()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or(("+x", 90.0))
}

/// The warning when a trusted reading disagrees with the body frame's forward axis (from
/// `forward_source`) or, if not, with the side the wing is fitted as.
pub fn disagreement(
    facing: Option<&Facing>,
    forward: V3,
    forward_source: &str,
    side: Side,
) -> Option<String> {
    let f = facing.filter(|f| f.trusted)?;
    let angle = V3::from(f.forward)
        .dot(&forward)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    if angle > DISAGREE_DEG {
        return Some(format!(
            "the arm says the bird faces {} ({}), {angle:.0} deg from the body frame's forward axis ({forward_source}): the humerus angles and the frozen view are taken about that axis; if the arm is right, set [body] forward = \"{}\" in the session",
            f.nearest_axis,
            f.evidence(),
            f.nearest_axis
        ));
    }
    (f.side != side).then(|| {
        format!(
            "the wrist is on the bird's {} in most frames, but the wing is fitted as its {}: its dorsal side is taken for its ventral. Check `mirror` in the session (true when the filmed wing is the rig's other one), or the `[wings]` table its markers are in",
            f.side.as_str(),
            side.as_str(),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::tracks::Provenance;

    /// A right wing flapping about +y (the bird faces +y, up +z): the humerus retracted 60
    /// degrees, the elbow bent 70 degrees, the arm swinging 40 degrees up and down.
    fn flapping(retraction_deg: f64) -> Markers {
        let n = 100;
        let mut m = Markers::new(n);
        let (mut s, mut e, mut w) = (Vec::new(), Vec::new(), Vec::new());
        for f in 0..n {
            let beat = (f as f64 * 0.4).sin() * 40f64.to_radians();
            let r = retraction_deg.to_radians();
            // In the wing's own plane before the beat: lateral (right) is +x, forward +y.
            let h = V3::new(r.cos(), -r.sin(), 0.0) * 0.03;
            let fa = V3::new((r - 1.9).cos(), -(r - 1.9).sin(), 0.0) * 0.035;
            let flap = |v: V3| V3::new(v.x * beat.cos(), v.y, -v.x * beat.sin());
            s.push(Some(V3::new(0.0, 0.0, 1.0)));
            e.push(Some(V3::new(0.0, 0.0, 1.0) + flap(h)));
            w.push(Some(V3::new(0.0, 0.0, 1.0) + flap(h + fa)));
        }
        m.insert(SHOULDER, s, vec![Provenance::Measured; n]);
        m.insert(ELBOW, e, vec![Provenance::Measured; n]);
        m.insert(WRIST, w, vec![Provenance::Measured; n]);
        m
    }

    #[test]
    fn the_arm_says_which_way_a_bird_faces_however_far_its_humerus_is_retracted() {
        for retraction in [20.0, 60.0, 85.0] {
            let f = Facing::read(&flapping(retraction), V3::z()).unwrap();
            assert_eq!(f.nearest_axis, "+y", "{retraction}: {f:?}");
            assert_eq!(f.side, Side::Right, "{retraction}: {f:?}");
            assert!(f.trusted, "{retraction}: {f:?}");
            // Exactly about +y; the reading leans by the wrist's offset ahead of square to it
            // (40 degrees at 20 degrees' retraction), never by the humerus's own direction.
            assert!(
                f.nearest_axis_deg < 45.0 && f.flap_axis_tilt_deg < 1.0,
                "{f:?}"
            );
        }
    }

    #[test]
    fn a_body_frame_or_side_against_the_arm_is_warned_about() {
        let f = Facing::read(&flapping(60.0), V3::z()).unwrap();
        assert!(disagreement(Some(&f), V3::y(), "session", Side::Right).is_none());
        // The span taken for forward, or the bird turned round.
        for wrong in [V3::x(), -V3::x(), -V3::y()] {
            let w = disagreement(Some(&f), wrong, "session", Side::Right).unwrap();
            assert!(w.contains("[body] forward = \"+y\""), "{w}");
        }
        let w = disagreement(Some(&f), V3::y(), "session", Side::Left).unwrap();
        assert!(w.contains("Check `mirror`"), "{w}");
    }
}
