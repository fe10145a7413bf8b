//! What the markers could not place in a frame: whole frames inside a short gap between fitted
//! frames, and hands whose markers are missing, are carried across (their chain angles
//! interpolated between the fitted neighbours, so bone lengths hold) when the gap is at most
//! `max_gap` frames; anything longer is left unfitted, and a fitted frame's unplaced manus is held
//! (`pose::hold_manus`) with its status saying so.
//! It owns carrying poses across gaps and works on poses alone: it imports none of `markers`,
//! `lsq` and `fit`.

use crate::V3;
use crate::wing::body::BodyFrame;
use crate::wing::chain::Arm;
use crate::wing::pose::{FramePose, JointStatus, Pose, dorsal, hold_manus};
use crate::wing::rig::Side;

/// A pose as its shoulder, its arm (right-wing body axes) and its bones' lengths.
struct Local {
    shoulder: V3,
    arm: Arm,
    lengths: [f64; 3],
}

fn to_local(p: &Pose, body: &BodyFrame, side: Side) -> Local {
    let hint = dorsal(p, side).map_or(V3::z(), |n| {
        crate::wing::chain::mirror(side, body.to_body(&n))
    });
    Local {
        shoulder: p.shoulder,
        arm: Arm::from_pose(p, body, side, hint),
        lengths: [
            (p.elbow - p.shoulder).norm(),
            (p.wrist - p.elbow).norm(),
            (p.manus_tip - p.wrist).norm(),
        ],
    }
}

fn lerp3(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
}

/// Gaps of at most `max_gap` frames between consecutive frames where `placed` holds.
fn gaps(
    frames: &[FramePose],
    max_gap: usize,
    placed: impl Fn(&FramePose) -> bool,
) -> Vec<(usize, usize)> {
    let ends: Vec<usize> = (0..frames.len())
        .filter(|&f| frames[f].pose.is_some() && placed(&frames[f]))
        .collect();
    ends.windows(2)
        .map(|w| (w[0], w[1]))
        .filter(|&(a, b)| b - a > 1 && b - a - 1 <= max_gap)
        .collect()
}

/// Carries frames and hands across gaps of at most `max_gap` frames, then holds the hands that
/// are still unplaced. Returns how many frames were carried.
pub fn carry(
    frames: &mut [FramePose],
    body: &BodyFrame,
    side: Side,
    max_gap: usize,
    manus_length: f64,
) -> usize {
    let mut carried = 0;
    for (a, b) in gaps(frames, max_gap, |f| f.status[0] == JointStatus::Fitted) {
        let (Some(pa), Some(pb)) = (frames[a].pose, frames[b].pose) else {
            continue;
        };
        let (la, lb) = (to_local(&pa, body, side), to_local(&pb, body, side));
        let hand = frames[a].status[3] != JointStatus::Unfitted
            && frames[b].status[3] != JointStatus::Unfitted;
        for f in a + 1..b {
            let t = (f - a) as f64 / (b - a) as f64;
            let shoulder = la.shoulder + (lb.shoulder - la.shoulder) * t;
            let arm = la.arm.lerp(&lb.arm, t);
            let fr = &mut frames[f];
            fr.pose = Some(arm.to_pose(shoulder, lerp3(la.lengths, lb.lengths, t), body, side));
            fr.status = [JointStatus::Carried; 4];
            if !hand {
                fr.status[3] = JointStatus::Unfitted;
            }
            fr.note = Some(format!("carried across a gap of {} frames", b - a - 1));
            carried += 1;
        }
    }
    // Hands: a fitted arm whose manus no marker placed takes the wrist and pronation angles
    // interpolated between the nearest placed hands, when they are at most max_gap apart.
    for (a, b) in gaps(frames, max_gap, |f| f.status[3] != JointStatus::Unfitted) {
        let (Some(pa), Some(pb)) = (frames[a].pose, frames[b].pose) else {
            continue;
        };
        let (la, lb) = (to_local(&pa, body, side), to_local(&pb, body, side));
        for f in a + 1..b {
            let Some(p) = frames[f].pose else { continue };
            let t = (f - a) as f64 / (b - a) as f64;
            let mut l = to_local(&p, body, side);
            let hand = la.arm.lerp(&lb.arm, t);
            l.arm.wrist = hand.wrist;
            l.arm.pronation = hand.pronation;
            l.lengths[2] = la.lengths[2] + (lb.lengths[2] - la.lengths[2]) * t;
            frames[f].pose = Some(l.arm.to_pose(l.shoulder, l.lengths, body, side));
            frames[f].status[3] = JointStatus::Carried;
        }
    }
    let status: Vec<[JointStatus; 4]> = frames.iter().map(|f| f.status).collect();
    let mut poses: Vec<Option<Pose>> = frames.iter().map(|f| f.pose).collect();
    hold_manus(&mut poses, &status, manus_length);
    for (fr, p) in frames.iter_mut().zip(poses) {
        fr.pose = p;
    }
    carried
}
