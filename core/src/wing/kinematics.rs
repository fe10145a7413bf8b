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
