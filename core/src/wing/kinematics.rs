//! Joint kinematics from fitted poses (the wingbeats they make are `wingbeat`'s).
//! - humerus elevation: the humerus's angle above the horizontal plane (negative = depressed);
//! - humerus protraction: in the horizontal plane, the humerus's angle forward of the lateral axis
//!   (negative = retracted);
//! - elbow and wrist: the included angles shoulder-elbow-wrist and elbow-wrist-manus tip
//!   (180 = straight; smaller = flexed).
//!
//! Wingbeats: a downstroke is the wrist moving down relative to the moving body reference; a
//! cycle runs from one top of the wrist path to the next.
//!
//! It owns these definitions and works on fitted poses alone: it imports none of `markers`, `lsq`
//! and `fit`.

use serde::Serialize;

use crate::V3;
use crate::wing::body::BodyFrame;
use crate::wing::pose::Pose;
use crate::wing::rig::Side;

/// One frame's joint angles, degrees, as defined in the module docs.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Angles {
    /// Humerus above the body's horizontal plane; negative when depressed.
    pub elevation_deg: f64,
    /// Humerus forward of the lateral axis, in the horizontal plane; negative when retracted.
    pub protraction_deg: f64,
    /// Shoulder-elbow-wrist included angle: 180 straight.
    pub elbow_deg: f64,
    /// Elbow-wrist-manus tip included angle: 180 straight (the fit sets NaN where no marker
    /// placed the hand).
    pub wrist_deg: f64,
}

fn included(a: V3, b: V3) -> f64 {
    a.normalize()
        .dot(&b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// The joint angles of a pose, degrees. The humerus angles are taken in the body axes, towards
/// the wing's own side, so a left and a right wing read alike.
pub fn angles(pose: &Pose, body: &BodyFrame, side: Side) -> Angles {
    let h = body.to_body(&(pose.elbow - pose.shoulder));
    let lateral = side.lateral_sign() * h.y;
    Angles {
        elevation_deg: (h.z / h.norm()).clamp(-1.0, 1.0).asin().to_degrees(),
        protraction_deg: h.x.atan2(lateral).to_degrees(),
        elbow_deg: included(pose.shoulder - pose.elbow, pose.wrist - pose.elbow),
        wrist_deg: included(pose.elbow - pose.wrist, pose.manus_tip - pose.wrist),
    }
}

/// Beyond this median protraction the humerus points along the body, not out from it: no bird
/// flies so, so the body's forward axis (or the wing's side) is wrong.
const IMPLAUSIBLE_PROTRACTION_DEG: f64 = 60.0;

/// A warning when the fitted humerus points fore or aft in most frames (median protraction
/// beyond 60 degrees), naming the calibration axis the bird more likely faces: the one, of those
/// across the gravity axis, most nearly square to the humerus's median direction, signed so that
/// the wrist moves forward during the downstrokes (`downstrokes`: first and last frame of each),
/// as a flapping wing's does relative to the body. `poses` and `angles` are per frame.
pub fn implausible_axes(
    poses: &[Option<Pose>],
    angles: &[Option<Angles>],
    body: &BodyFrame,
    downstrokes: &[(usize, usize)],
) -> Option<String> {
    let mut p: Vec<f64> = angles.iter().flatten().map(|a| a.protraction_deg).collect();
    if p.len() < 10 {
        return None;
    }
    p.sort_by(f64::total_cmp);
    let median = p[p.len() / 2];
    if median.abs() <= IMPLAUSIBLE_PROTRACTION_DEG {
        return None;
    }
    // The humerus's median direction and the wrist's mean motion in the downstrokes, both in
    // the calibration frame.
    let mut humerus = V3::zeros();
    for q in poses.iter().flatten() {
        humerus += (q.elbow - q.shoulder).normalize();
    }
    let mut stroke = V3::zeros();
    for &(a, b) in downstrokes {
        for f in a..b {
            if let (Some(q0), Some(q1)) = (poses[f], poses.get(f + 1).copied().flatten()) {
                stroke += (q1.wrist - q1.shoulder) - (q0.wrist - q0.shoulder);
            }
        }
    }
    let up = V3::from(body.up);
    let axes = [V3::x(), V3::y(), V3::z()];
    let names = ["x", "y", "z"];
    let (k, axis) = axes
        .iter()
        .enumerate()
        .filter(|(_, a)| a.dot(&up).abs() < 0.5)
        .min_by(|a, b| a.1.dot(&humerus).abs().total_cmp(&b.1.dot(&humerus).abs()))?;
    let sign = if axis.dot(&stroke) >= 0.0 { "+" } else { "-" };
    Some(format!(
        "the humerus points {} along the body in most fitted frames (median protraction {median:.0} deg), which no flapping wing does: the bird's forward axis ({}) is likely wrong. Of the calibration's axes across gravity, {} is the most nearly square to the humerus, and the wrist moves along {sign}{} in the downstrokes: try `[body] forward = \"{sign}{}\"`, with `mirror` set for the side the markers are on",
        if median < 0.0 { "backward" } else { "forward" },
        body.forward_source,
        names[k],
        names[k],
        names[k],
    ))
}
