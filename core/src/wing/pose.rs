//! The per-frame pose of the arm: shoulder, elbow, wrist and manus tip, by the `analytic` solver
//! (the study's inverse kinematics done right). The shoulder comes from its marker, or, when that
//! marker is unreliable, from a least-squares sphere fit of the elbow path about the body; two-bone
//! IK with fixed lengths places the elbow on its circle, turned towards the elbow marker when it is
//! present and trusted, otherwise towards the side of the s2_tip marker (the elbow points back,
//! behind the shoulder-wrist line, and the secondaries trail behind it); the manus points at the
//! manus marker. A frame without the markers for this is left
//! unfitted and reported, never invented.
//! It owns the `Pose` every other part reads and the analytic solve; it reads `markers` and the
//! `rig`, and may not import `fit` (which picks the solver) or `lsq`.

use std::collections::BTreeMap;

use nalgebra::{Matrix4, Vector4};
use rayon::prelude::*;
use serde::Serialize;

use crate::V3;
use crate::wing::body::BodyFrame;
use crate::wing::landmark::{ELBOW, MANUS, S2_TIP, SHOULDER, WRIST, landmark_key};
use crate::wing::markers::Markers;
use crate::wing::rig::{BoneName, Placement, Rig, Side};

/// The arm's joints in one frame, calibration frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// The shoulder joint (the humerus's head).
    pub shoulder: V3,
    /// The elbow joint.
    pub elbow: V3,
    /// The wrist joint.
    pub wrist: V3,
    /// The manus's distal end, one manus length from the wrist.
    pub manus_tip: V3,
}

/// Which marker turned the elbow about the shoulder-wrist line in the analytic solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SwivelSource {
    /// The elbow marker: the elbow turned towards it.
    ElbowMarker,
    /// The s2_tip marker: the elbow turned towards its side of the shoulder-wrist line.
    S2Plane,
}

/// Where a joint's position in a frame comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum JointStatus {
    /// Placed by this frame's markers.
    Fitted,
    /// Interpolated across a gap of at most `max_gap` frames between fitted frames.
    Carried,
    /// Not placed: a longer gap, or no markers at all. joints.csv writes NaN.
    #[default]
    Unfitted,
}

impl JointStatus {
    /// The name joints.csv and the reports give the status.
    pub fn as_str(self) -> &'static str {
        match self {
            JointStatus::Fitted => "fitted",
            JointStatus::Carried => "carried",
            JointStatus::Unfitted => "unfitted",
        }
    }

    /// The status `as_str` names `s`; None for any other string.
    pub fn parse(s: &str) -> Option<JointStatus> {
        [
            JointStatus::Fitted,
            JointStatus::Carried,
            JointStatus::Unfitted,
        ]
        .into_iter()
        .find(|j| j.as_str() == s)
    }
}

/// The joints of a pose, in `Pose`'s order and as joints.csv names them.
pub const JOINTS: [&str; 4] = [SHOULDER, ELBOW, WRIST, "manus_tip"];

impl Pose {
    /// The joints in `JOINTS` order.
    pub fn joints(&self) -> [V3; 4] {
        [self.shoulder, self.elbow, self.wrist, self.manus_tip]
    }
}

/// Manus tips that no marker placed, held at the manus's direction in the forearm's frame (the
/// forearm and the arm plane's normal) from the nearest frame whose manus was placed, or
/// straight along the forearm when none was. The exports need a manus bone in every fitted frame;
/// the status stays `Unfitted`, so joints.csv writes NaN and the exports flag it.
pub fn hold_manus(poses: &mut [Option<Pose>], status: &[[JointStatus; 4]], lengths_manus: f64) {
    let frame_of = |p: &Pose| {
        let x = (p.wrist - p.elbow).normalize();
        let n = (p.elbow - p.shoulder).cross(&(p.wrist - p.elbow));
        let z = if n.norm() > 1e-12 {
            n.normalize()
        } else {
            perp(V3::new(0.0, 0.0, 1.0), x)
        };
        (x, z.cross(&x), z)
    };
    let placed: Vec<usize> = (0..poses.len())
        .filter(|&f| poses[f].is_some() && status[f][3] != JointStatus::Unfitted)
        .collect();
    for f in 0..poses.len() {
        let Some(p) = poses[f] else { continue };
        if status[f][3] != JointStatus::Unfitted {
            continue;
        }
        // `placed` is in frame order: the nearest is beside where `f` would go.
        let k = placed.partition_point(|&g| g < f);
        let near = [k.checked_sub(1), Some(k)]
            .into_iter()
            .flatten()
            .filter_map(|i| placed.get(i).copied())
            .min_by_key(|&g| g.abs_diff(f))
            .and_then(|g| poses[g]);
        let (x, y, z) = frame_of(&p);
        let local = near.map_or(V3::new(lengths_manus, 0.0, 0.0), |q| {
            let (qx, qy, qz) = frame_of(&q);
            let d = q.manus_tip - q.wrist;
            V3::new(d.dot(&qx), d.dot(&qy), d.dot(&qz))
        });
        poses[f] = Some(Pose {
            manus_tip: p.wrist + x * local.x + y * local.y + z * local.z,
            ..p
        });
    }
}

/// One frame's fit: the pose, where each joint came from, and how far the markers are from it.
#[derive(Debug, Clone, Default)]
pub struct FramePose {
    /// The joints; None when the frame was not fitted (`note` says why).
    pub pose: Option<Pose>,
    /// Per joint (`JOINTS` order): placed by markers, carried through a gap, or not placed.
    pub status: [JointStatus; 4],
    /// What turned the elbow in the analytic solve (kept by the lsq solve, which starts from it);
    /// None where the analytic solve placed no elbow.
    pub swivel: Option<SwivelSource>,
    /// Distance of each marker from its fitted landmark, metres.
    pub residuals: BTreeMap<&'static str, f64>,
    /// Why the frame was not fitted, or what was adjusted.
    pub note: Option<String>,
}

/// Distance of each present marker from its landmark in a pose, metres.
pub fn residuals(markers: &Markers, pose: &Pose, f: usize) -> BTreeMap<&'static str, f64> {
    [
        (SHOULDER, pose.shoulder),
        (ELBOW, pose.elbow),
        (WRIST, pose.wrist),
        (MANUS, pose.manus_tip),
    ]
    .into_iter()
    .filter_map(|(l, p)| markers.get(l, f).map(|m| (l, (m - p).norm())))
    .collect()
}

/// Where the shoulder joint comes from.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ShoulderModel {
    /// The shoulder marker: the analytic solve puts the joint at it, and the lsq solve estimates
    /// the marker's offset from it.
    Marker,
    /// A fitted centre of rotation, in the frozen body frame (forward, left, up) relative to the
    /// body reference, with the RMS misfit of the elbow path to its sphere.
    Sphere {
        /// Forward, left, up from the body reference, metres.
        centre: [f64; 3],
        /// The sphere's radius: the elbow marker's distance from the centre, metres.
        radius_m: f64,
        /// RMS distance of the elbow path from the sphere, metres.
        rms_m: f64,
    },
}

/// Least-squares sphere through points: |x|^2 = 2 c.x + k, with k = r^2 - |c|^2. The centre, the
/// radius and the points' RMS distance from the sphere; None for fewer than four points or no
/// real sphere.
pub fn fit_sphere(points: &[V3]) -> Option<(V3, f64, f64)> {
    if points.len() < 4 {
        return None;
    }
    let mut ata = Matrix4::<f64>::zeros();
    let mut atb = Vector4::<f64>::zeros();
    for p in points {
        let row = Vector4::new(2.0 * p.x, 2.0 * p.y, 2.0 * p.z, 1.0);
        ata += row * row.transpose();
        atb += row * p.norm_squared();
    }
    let s = ata.cholesky()?.solve(&atb);
    let c = V3::new(s[0], s[1], s[2]);
    let r2 = s[3] + c.norm_squared();
    if r2.is_nan() || r2 <= 0.0 {
        return None;
    }
    let r = r2.sqrt();
    let rms = (points
        .iter()
        .map(|p| ((p - c).norm() - r).powi(2))
        .sum::<f64>()
        / points.len() as f64)
        .sqrt();
    Some((c, r, rms))
}

/// The shoulder in one frame, if the model can place it.
pub fn shoulder_at(
    model: &ShoulderModel,
    markers: &Markers,
    body: &BodyFrame,
    f: usize,
) -> Option<V3> {
    match model {
        ShoulderModel::Marker => markers.get(SHOULDER, f),
        ShoulderModel::Sphere { centre, .. } => {
            Some(body.reference_at(f) + body.from_body(&V3::from(*centre)))
        }
    }
}

/// The shoulder-wrist distance over time, smoothed: with fixed bone lengths it alone sets the elbow
/// angle, which near full extension it does badly (a millimetre of noise is several degrees), so
/// its noise is taken out across frames before the IK. Direction still comes from each frame.
fn smoothed_reach(
    markers: &Markers,
    body: &BodyFrame,
    shoulder: &ShoulderModel,
) -> Vec<Option<f64>> {
    let n = markers.n_frames;
    let d: Vec<Option<f64>> = (0..n)
        .map(|f| Some((markers.get(WRIST, f)? - shoulder_at(shoulder, markers, body, f)?).norm()))
        .collect();
    let x: Vec<f64> = (0..n)
        .filter(|&f| d[f].is_some())
        .map(|f| f as f64)
        .collect();
    let y: Vec<f64> = d.iter().flatten().copied().collect();
    // p = 0.05 at unit frame spacing keeps a wingbeat's first harmonics (tens of frames long at
    // 500 fps) and removes the frame-to-frame noise; tuned on the synthetic bird.
    let p = 0.05;
    match crate::capture::spline::SmoothingSpline::fit(
        &x,
        &[&y],
        None,
        crate::capture::spline::Degree::Cubic,
        Some(p),
    ) {
        Ok(sp) if x.len() >= 4 => (0..n)
            .map(|f| d[f].and_then(|_| sp.eval(0, f as f64)))
            .collect(),
        _ => d,
    }
}

/// The note of a frame without any marker (outside the digitised part of a take).
pub const NOT_DIGITISED: &str = "not digitised: no marker in the frame";

/// Solves every frame with fixed bone lengths [humerus, forearm, manus], metres: one `FramePose`
/// per frame of `markers`, in the calibration frame. A frame the markers cannot place is left
/// without a pose, its `note` saying why. `trust_elbow`: the elbow marker, rather than s2_tip,
/// turns the elbow about the shoulder-wrist line.
pub fn solve_analytic(
    markers: &Markers,
    body: &BodyFrame,
    lengths: [f64; 3],
    shoulder: &ShoulderModel,
    trust_elbow: bool,
) -> Vec<FramePose> {
    let ik = Analytic {
        markers,
        body,
        lengths,
        shoulder,
        trust_elbow,
        reach_of: smoothed_reach(markers, body, shoulder),
    };
    (0..markers.n_frames)
        .into_par_iter()
        .map(|f| ik.frame(f))
        .collect()
}

/// `solve_analytic`'s inputs, for its per-frame steps.
struct Analytic<'a> {
    markers: &'a Markers,
    body: &'a BodyFrame,
    lengths: [f64; 3],
    shoulder: &'a ShoulderModel,
    trust_elbow: bool,
    /// Per frame, the smoothed shoulder-wrist distance, metres.
    reach_of: Vec<Option<f64>>,
}

impl Analytic<'_> {
    /// Frame `f`'s pose by two-bone IK.
    fn frame(&self, f: usize) -> FramePose {
        let (markers, [lh, lf, lm]) = (self.markers, self.lengths);
        let mut out = FramePose::default();
        if let Some(why) = self.unfitted(f) {
            out.note = Some(why);
            return out;
        }
        let (Some(s), Some(w_m)) = (
            shoulder_at(self.shoulder, markers, self.body, f),
            markers.get(WRIST, f),
        ) else {
            return out;
        };
        let d = w_m - s;
        let dhat = d / d.norm();
        let (reach, moved) = self.reach(f, d.norm());
        if moved {
            out.note = Some(
                "the wrist was out of the arm's reach: moved to the nearest reachable point".into(),
            );
        }
        let w = s + dhat * reach;
        let a = (lh * lh - lf * lf + reach * reach) / (2.0 * reach);
        let r = (lh * lh - a * a).max(0.0).sqrt();
        let c = s + dhat * a;
        let Some((u, src)) = self.swivel(f, c, dhat) else {
            out.note = Some("not fitted: the swivel markers lie on the shoulder-wrist line".into());
            return out;
        };
        let e = c + u * r;
        // Without its marker the manus is placed later (carried across a short gap, else held
        // and flagged); straight along the forearm until then.
        let manus = markers.get(MANUS, f);
        let mdir = manus.map_or((w - e).normalize(), |m| (m - w).normalize());
        let tip = w + mdir * lm;
        let pose = Pose {
            shoulder: s,
            elbow: e,
            wrist: w,
            manus_tip: tip,
        };
        out.residuals = residuals(markers, &pose, f);
        out.pose = Some(pose);
        out.swivel = Some(src);
        out.status = [JointStatus::Fitted; 4];
        if manus.is_none() {
            out.status[3] = JointStatus::Unfitted;
        }
        out
    }

    /// Why frame `f` cannot be fitted, if it cannot: no marker at all, or no shoulder, wrist or
    /// swivel marker.
    fn unfitted(&self, f: usize) -> Option<String> {
        let markers = self.markers;
        // Outside the digitised part of a take (DLTdv files run the whole video), say so
        // rather than list every joint as missing.
        if markers.landmarks().all(|l| markers.get(l, f).is_none()) {
            return Some(NOT_DIGITISED.into());
        }
        let missing: Vec<&str> = [
            (
                SHOULDER,
                shoulder_at(self.shoulder, markers, self.body, f).is_none(),
            ),
            (WRIST, markers.get(WRIST, f).is_none()),
            (
                "elbow or s2_tip",
                markers.get(ELBOW, f).is_none() && markers.get(S2_TIP, f).is_none(),
            ),
        ]
        .into_iter()
        .filter_map(|(n, m)| m.then_some(n))
        .collect();
        (!missing.is_empty()).then(|| format!("not fitted: no {}", missing.join(", ")))
    }

    /// The shoulder-wrist distance the IK uses in frame `f` (`measured` is this frame's, metres),
    /// and whether it had to be moved into the arm's reach.
    fn reach(&self, f: usize, measured: f64) -> (f64, bool) {
        let [lh, lf, _] = self.lengths;
        let dist = self.reach_of[f].unwrap_or(measured);
        // Out of reach (or folded tighter than the bones allow): the wrist goes to the nearest
        // reachable point on the line, and the wrist's residual says by how much it moved.
        let reach = dist.clamp(
            (lh - lf).abs() * (1.0 + 1e-9) + 1e-9,
            (lh + lf) * (1.0 - 1e-9),
        );
        (reach, (reach - dist).abs() > 1e-12)
    }

    /// The unit direction from the elbow circle's centre `c` to the elbow (perpendicular to the
    /// shoulder-wrist direction `dhat`), and the marker that gave it; None when the swivel
    /// markers lie on the shoulder-wrist line.
    fn swivel(&self, f: usize, c: V3, dhat: V3) -> Option<(V3, SwivelSource)> {
        let perp = |v: V3| {
            let q = v - dhat * v.dot(&dhat);
            (q.norm() > 1e-12).then(|| q.normalize())
        };
        // The elbow marker when trusted, else the s2_tip plane, else the elbow marker anyway
        // (better an untrusted marker than no fit; the report lists it as unreliable).
        let from_elbow = || {
            self.markers
                .get(ELBOW, f)
                .and_then(|e| perp(e - c))
                .map(|u| (u, SwivelSource::ElbowMarker))
        };
        let from_s2 = || {
            self.markers
                .get(S2_TIP, f)
                .and_then(|t| perp(t - c))
                .map(|u| (u, SwivelSource::S2Plane))
        };
        if self.trust_elbow {
            from_elbow().or_else(from_s2)
        } else {
            from_s2().or_else(from_elbow)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_fit_recovers_centre_and_radius() {
        let c = V3::new(0.1, -0.2, 0.05);
        let pts: Vec<V3> = (0..50)
            .map(|i| {
                let (a, b) = (i as f64 * 0.37, i as f64 * 0.11);
                c + V3::new(a.cos() * b.cos(), a.sin() * b.cos(), b.sin()) * 0.025
            })
            .collect();
        let (cc, r, rms) = fit_sphere(&pts).unwrap();
        assert!((cc - c).norm() < 1e-9 && (r - 0.025).abs() < 1e-9 && rms < 1e-9);
    }
}

/// The arm chain's joint angles, radians, in the body axes of a right wing (forward, left, up):
/// humerus elevation and protraction, the swivel of the forearm's plane about the humerus, the
/// elbow and wrist included angles, and the manus's pronation out of the arm's plane. A left wing
/// uses the same angles on mirrored coordinates (y negated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    /// The humerus above the horizontal (body up).
    pub elevation: f64,
    /// The humerus forward of straight out to the side, about body up.
    pub protraction: f64,
    /// The forearm's plane turned about the humerus, from the plane that holds body forward.
    pub swivel: f64,
    /// The elbow's included angle (pi = straight).
    pub elbow: f64,
    /// The wrist's included angle (pi = straight).
    pub wrist: f64,
    /// The manus turned about the forearm out of the arm plane.
    pub pronation: f64,
}

impl Chain {
    /// The angles in field order: elevation, protraction, swivel, elbow, wrist, pronation.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.elevation,
            self.protraction,
            self.swivel,
            self.elbow,
            self.wrist,
            self.pronation,
        ]
    }

    /// The chain of angles in `to_array`'s order.
    pub fn from_array(a: [f64; 6]) -> Chain {
        Chain {
            elevation: a[0],
            protraction: a[1],
            swivel: a[2],
            elbow: a[3],
            wrist: a[4],
            pronation: a[5],
        }
    }
}

fn rotate(v: V3, axis: V3, angle: f64) -> V3 {
    let k = axis.normalize();
    v * angle.cos() + k.cross(&v) * angle.sin() + k * k.dot(&v) * (1.0 - angle.cos())
}

const FWD: V3 = V3::new(1.0, 0.0, 0.0);
const LAT: V3 = V3::new(0.0, -1.0, 0.0);
const UP: V3 = V3::new(0.0, 0.0, 1.0);

/// Unit vector of `v` without its component along unit `axis`; when `v` lies along the axis, any
/// perpendicular (the angles measured from it are then arbitrary but finite).
fn perp(v: V3, axis: V3) -> V3 {
    let q = v - axis * v.dot(&axis);
    if q.norm() > 1e-12 {
        return q.normalize();
    }
    let other = if axis.x.abs() < 0.9 {
        V3::new(1.0, 0.0, 0.0)
    } else {
        V3::new(0.0, 1.0, 0.0)
    };
    axis.cross(&other).normalize()
}

/// Forward kinematics from the shoulder: the elbow, wrist and manus tip relative to the shoulder,
/// and the arm plane's dorsal normal (right-wing body axes; the elbow bends forward, so
/// humerus x forearm points dorsally).
pub fn forward(c: &Chain, lengths: [f64; 3]) -> ([V3; 3], V3) {
    let [lh, lf, lm] = lengths;
    let h = (LAT * c.protraction.cos() + FWD * c.protraction.sin()) * c.elevation.cos()
        + UP * c.elevation.sin();
    // The forearm bends towards the front of the humerus, turned by the swivel.
    let b = rotate(perp(FWD, h), h, c.swivel);
    let bend = std::f64::consts::PI - c.elbow;
    let fd = h * bend.cos() + b * bend.sin();
    // The manus folds back the other way (the wing's Z-fold), then pronates about the forearm.
    let q = perp(h, fd);
    let wb = std::f64::consts::PI - c.wrist;
    let md = rotate(fd * wb.cos() + q * wb.sin(), fd, c.pronation);
    // The arm plane's dorsal normal comes from the chain's order (humerus then forearm), never from
    // world up: a normal flipped to face up turns every frame over when the wing plane passes vertical.
    let n = h.cross(&fd).normalize();
    let e = h * lh;
    let w = e + fd * lf;
    ([e, w, w + md * lm], n)
}

/// The chain angles of joint positions relative to the shoulder (right-wing body axes).
pub fn chain_of(e: V3, w: V3, m: V3) -> Chain {
    let h = e.normalize();
    let fd = (w - e).normalize();
    let md = (m - w).normalize();
    let signed = |from: V3, to: V3, axis: V3| from.cross(&to).dot(&axis).atan2(from.dot(&to));
    let b0 = perp(FWD, h);
    let elbow = std::f64::consts::PI - h.dot(&fd).clamp(-1.0, 1.0).acos();
    let swivel = signed(b0, perp(fd, h), h);
    let wrist = std::f64::consts::PI - fd.dot(&md).clamp(-1.0, 1.0).acos();
    let pronation = signed(perp(h, fd), perp(md, fd), fd);
    Chain {
        elevation: h.z.clamp(-1.0, 1.0).asin(),
        protraction: h.x.atan2(-h.y),
        swivel,
        elbow,
        wrist,
        pronation,
    }
}

#[cfg(test)]
mod chain_tests {
    use super::*;

    #[test]
    fn chain_of_inverts_forward() {
        let c = Chain {
            elevation: 0.4,
            protraction: 0.3,
            swivel: 0.2,
            elbow: 2.2,
            wrist: 2.6,
            pronation: 0.1,
        };
        let ([e, w, m], _) = forward(&c, [0.025, 0.027, 0.027]);
        let back = chain_of(e, w, m);
        for (a, b) in c.to_array().iter().zip(back.to_array()) {
            assert!((a - b).abs() < 1e-12, "{c:?} vs {back:?}");
        }
    }
}

/// The arm plane's dorsal normal in world axes: humerus x forearm for a right wing, its negative for
/// a left one (mirroring turns cross products over). None for a straight arm.
pub fn dorsal(pose: &Pose, side: Side) -> Option<V3> {
    let n = (pose.elbow - pose.shoulder).cross(&(pose.wrist - pose.elbow)) * -side.lateral_sign();
    (n.norm() > 1e-12).then(|| n.normalize())
}

/// A bone's frame in world axes for a pose: x along the bone, y towards the leading edge, z
/// dorsal; the manus's z is the arm plane's normal made perpendicular to it.
pub fn bone_frame(pose: &Pose, side: Side, bone: BoneName, normal: V3) -> (V3, [V3; 3]) {
    let (a, b) = match bone {
        BoneName::Humerus => (pose.shoulder, pose.elbow),
        BoneName::Forearm => (pose.elbow, pose.wrist),
        BoneName::Manus => (pose.wrist, pose.manus_tip),
    };
    let x = (b - a).normalize();
    let z = perp(normal, x);
    // y = z x x is the leading edge of a right wing; a left wing's frame is its mirror image.
    let y = z.cross(&x) * -side.lateral_sign();
    (a, [x, y, z])
}

/// Where a marker with `offset` (right-wing bone or body frame, metres) sits in a pose.
pub fn marker_position(
    pose: &Pose,
    body: &BodyFrame,
    side: Side,
    place: Placement,
    offset: V3,
    normal: V3,
) -> V3 {
    match place {
        Placement::Body => {
            let o = V3::new(offset.x, -side.lateral_sign() * offset.y, offset.z);
            pose.shoulder + body.from_body(&o)
        }
        Placement::Bone(bone, at) => {
            let (_, [x, y, z]) = bone_frame(pose, side, bone, normal);
            let (a, b) = match bone {
                BoneName::Humerus => (pose.shoulder, pose.elbow),
                BoneName::Forearm => (pose.elbow, pose.wrist),
                BoneName::Manus => (pose.wrist, pose.manus_tip),
            };
            a + (b - a) * at + x * offset.x + y * offset.y + z * offset.z
        }
    }
}

/// Markers moved back onto their joints by the rig's nominal offsets, in the given poses: the
/// analytic solver's second pass.
pub fn correct_offsets(
    rig: &Rig,
    markers: &Markers,
    poses: &[FramePose],
    body: &BodyFrame,
    side: Side,
    overrides: &[(&'static str, V3, V3)],
) -> Markers {
    let mut out = markers.clone();
    for m in &rig.markers {
        let (Some(l), Some(place)) = (landmark_key(&m.landmark), m.placement()) else {
            continue;
        };
        let off = overrides
            .iter()
            .find(|o| o.0 == l)
            .map_or(m.offset.vector(), |o| o.1);
        if off == V3::zeros() || markers.count(l) == 0 {
            continue;
        }
        // Every frame of a long take, in parallel.
        let (pos, prov): (Vec<Option<V3>>, Vec<_>) = (0..markers.n_frames)
            .into_par_iter()
            .map(|f| {
                let p = markers.get(l, f).map(|p| match poses[f].pose {
                    Some(q) => match dorsal(&q, side) {
                        Some(n) => {
                            let on = marker_position(&q, body, side, place, V3::zeros(), n);
                            p - (marker_position(&q, body, side, place, off, n) - on)
                        }
                        None => p,
                    },
                    None => p,
                });
                (p, markers.provenance(l, f))
            })
            .unzip();
        out.insert(l, pos, prov);
    }
    out
}
