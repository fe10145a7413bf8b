//! Feathers aimed along the interremigial curve. Each frame the curve is built from its control
//! landmarks (feather-tip markers and a point near the shoulder), aim targets are spread evenly
//! by arc length over the rig's segment, and each feather is a rod of fixed length from its
//! insertion on the forearm or manus toward its target. As the joints extend the curve lengthens
//! and the feathers spread, as in the study.

use crate::V3;
use crate::error::Result;
use crate::wing::body::BodyFrame;
use crate::wing::markers::Markers;
use crate::wing::nurbs::Nurbs;
use crate::wing::pose::Pose;
use crate::wing::rig::{BoneName, Rig, SHOULDER_POINT, Side};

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

/// Feather tips for one frame, in rig order, with the curve's length.
pub fn feather_tips(rig: &Rig, pose: &Pose, controls: Vec<V3>) -> Result<(Vec<V3>, f64)> {
    let curve = Nurbs::clamped(rig.curve.degree, controls, None)?;
    let n = rig.feathers.len();
    let [a, b] = rig.curve.targets;
    let fr: Vec<f64> = (0..n)
        .map(|i| {
            if n == 1 {
                a
            } else {
                a + (b - a) * i as f64 / (n - 1) as f64
            }
        })
        .collect();
    let (targets, length) = curve.at_length_fractions(&fr);
    let tips = rig
        .feathers
        .iter()
        .zip(&targets)
        .map(|(fe, t)| {
            let ins = insertion(pose, fe.bone, fe.at);
            let d = t - ins;
            if d.norm() < 1e-12 {
                ins
            } else {
                ins + d.normalize() * fe.length
            }
        })
        .collect();
    Ok((tips, length))
}
