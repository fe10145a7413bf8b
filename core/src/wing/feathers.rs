//! Feathers aimed along the interremigial curve. Each frame the curve is built from its control
//! landmarks (feather-tip markers and a point near the shoulder), aim targets are spread evenly
//! by arc length over the rig's segment, and each feather is a rod of fixed length from its
//! insertion on the forearm or manus toward its target. As the joints extend the curve lengthens
//! and the feathers spread, as in the study.
//! It owns the feathers' insertions, aims and tips; it reads `markers`, the `rig` and a `Pose`,
//! and imports neither `lsq` nor `fit`.

use crate::V3;
use crate::error::Result;
use crate::wing::body::BodyFrame;
use crate::wing::markers::Markers;
use crate::wing::nurbs::{Nurbs, PolylineBasis};
use crate::wing::pose::Pose;
use crate::wing::rig::{BoneName, CurveKind, Rig, SHOULDER_POINT, Side};

/// Where a feather inserts in this pose.
pub fn insertion(pose: &Pose, bone: BoneName, at: f64) -> V3 {
    let (a, b) = match bone {
        BoneName::Humerus => (pose.shoulder, pose.elbow),
        BoneName::Forearm => (pose.elbow, pose.wrist),
        BoneName::Manus => (pose.wrist, pose.manus_tip),
    };
    a + (b - a) * at
}

/// The curve's control points in one frame, or None when one of its landmarks is missing.
pub fn control_points(
    rig: &Rig,
    side: Side,
    markers: &Markers,
    body: &BodyFrame,
    pose: &Pose,
    f: usize,
) -> Option<Vec<V3>> {
    rig.curve
        .control
        .iter()
        .map(|name| {
            if name == SHOULDER_POINT {
                let mut o = V3::from(rig.curve.shoulder_point);
                if side != rig.side {
                    o.y = -o.y;
                }
                Some(pose.shoulder + body.from_body(&o))
            } else {
                markers.get(name, f)
            }
        })
        .collect()
}

/// How a frame's feathers are laid on the interremigial curve.
#[derive(Debug, Clone)]
pub struct FeatherPlan {
    /// How the curve is built from its control points, and the targets spread along it.
    pub kind: CurveKind,
    /// Per feather (rig order), metres: a marked feather's is measured from the data.
    pub lengths: Vec<f64>,
    /// (feather, control landmark) for each feather whose tip marker is a control landmark of
    /// the curve, in feather order: on an interpolating curve it aims at its own marker, and the
    /// feathers between two marked ones are spread evenly along the curve between them.
    pub marked: Vec<(usize, usize)>,
    /// The clamped curve's basis along its length, the same in every frame (None when the rig's
    /// curve cannot be built; each frame then says why).
    pub clamped: Option<PolylineBasis>,
}

impl FeatherPlan {
    /// The rig's curve and lengths, with its marked feathers.
    pub fn of_rig(rig: &Rig) -> FeatherPlan {
        let mut marked: Vec<(usize, usize)> = rig
            .markers
            .iter()
            .filter_map(|m| {
                let fname = m.on.strip_prefix("feather:")?;
                let l = crate::wing::landmark::landmark_key(&m.landmark)?;
                if !l.ends_with("_tip") {
                    return None;
                }
                let fi = rig.feathers.iter().position(|f| f.name == fname)?;
                let ci = rig.curve.control.iter().position(|c| c == l)?;
                Some((fi, ci))
            })
            .collect();
        marked.sort();
        marked.dedup_by_key(|m| m.0);
        let controls = vec![V3::zeros(); rig.curve.control.len()];
        FeatherPlan {
            kind: rig.curve.kind,
            lengths: rig.feathers.iter().map(|f| f.length).collect(),
            marked,
            clamped: Nurbs::clamped(rig.curve.degree, controls, None)
                .ok()
                .map(|c| c.polyline_basis()),
        }
    }
}

/// Feather tips for one frame, in rig order, with the curve's length.
pub fn feather_tips(
    rig: &Rig,
    pose: &Pose,
    controls: Vec<V3>,
    plan: &FeatherPlan,
) -> Result<(Vec<V3>, f64)> {
    let n = rig.feathers.len();
    let [a, b] = rig.curve.targets;
    let even = |i: usize| {
        if n == 1 {
            a
        } else {
            a + (b - a) * i as f64 / (n - 1) as f64
        }
    };
    // Anchors (feather, length fraction along the curve): the marked feathers at their markers,
    // and the target segment's ends where no marked feather is; the feathers between two anchors
    // spread evenly between them.
    let spread = |marked: Vec<(usize, f64)>| -> Vec<f64> {
        let mut anchors = marked;
        if anchors.first().is_none_or(|x| x.0 > 0) {
            anchors.insert(0, (0, a));
        }
        if anchors.last().is_none_or(|x| x.0 < n - 1) {
            anchors.push((n - 1, b.max(anchors.last().map_or(b, |x| x.1))));
        }
        (0..n)
            .map(|i| {
                let k = anchors
                    .partition_point(|x| x.0 <= i)
                    .clamp(1, anchors.len().max(2) - 1);
                let ((i0, s0), (i1, s1)) = (anchors[k - 1], anchors[k.min(anchors.len() - 1)]);
                if i1 == i0 {
                    s0
                } else {
                    s0 + (s1 - s0) * (i as f64 - i0 as f64) / (i1 - i0) as f64
                }
            })
            .collect()
    };
    let clamped = || -> Result<_> {
        let c = Nurbs::clamped(rig.curve.degree, controls.clone(), None)?;
        Ok(match &plan.clamped {
            Some(basis) => c.measure_on(basis),
            None => c.measure(),
        })
    };
    let (m, fr) = match plan.kind {
        CurveKind::Control => (clamped()?, (0..n).map(even).collect::<Vec<f64>>()),
        CurveKind::Anchored => {
            let m = clamped()?;
            let marked = plan
                .marked
                .iter()
                .map(|&(fi, ci)| (fi, m.nearest_fraction(controls[ci])))
                .collect();
            (m, spread(marked))
        }
        CurveKind::Interpolating => {
            let (curve, u) = Nurbs::interpolating(rig.curve.degree, &controls)?;
            let m = curve.measure();
            let marked = plan
                .marked
                .iter()
                .map(|&(fi, ci)| (fi, m.fraction_at(u[ci])))
                .collect();
            (m, spread(marked))
        }
    };
    let (mut targets, length) = (m.at_fractions(&fr), m.length());
    // A marked feather aims at its own marker, wherever the curve passes.
    if plan.kind != CurveKind::Control {
        for &(fi, ci) in &plan.marked {
            targets[fi] = controls[ci];
        }
    }
    let tips = rig
        .feathers
        .iter()
        .zip(&targets)
        .zip(&plan.lengths)
        .map(|((fe, t), len)| {
            let ins = insertion(pose, fe.bone, fe.at);
            let d = t - ins;
            if d.norm() < 1e-12 {
                ins
            } else {
                ins + d.normalize() * *len
            }
        })
        .collect();
    Ok((tips, length))
}
