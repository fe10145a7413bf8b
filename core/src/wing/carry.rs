//! What the markers could not place in a frame: whole frames inside a short gap between fitted
//! frames, and hands whose markers are missing, are carried across (their chain angles
//! interpolated between the fitted neighbours, so bone lengths hold) when the gap is at most
//! `max_gap` frames; anything longer is left unfitted, and a fitted frame's unplaced manus is held
//! (`pose::hold_manus`) with its status saying so.

use crate::V3;
use crate::wing::body::BodyFrame;
use crate::wing::pose::{Chain, FramePose, JointStatus, Pose, chain_of, forward, hold_manus};
use crate::wing::rig::Side;

/// A pose as (shoulder, chain angles, lengths) in right-wing body axes.
struct Local {
    shoulder: V3,
    chain: [f64; 6],
    lengths: [f64; 3],
}

fn mirror(side: Side, v: V3) -> V3 {
    if side == Side::Left {
        V3::new(v.x, -v.y, v.z)
    } else {
        v
    }
}

fn to_local(p: &Pose, body: &BodyFrame, side: Side) -> Local {
    let l = |q: V3| mirror(side, body.to_body(&(q - p.shoulder)));
    Local {
        shoulder: p.shoulder,
        chain: chain_of(l(p.elbow), l(p.wrist), l(p.manus_tip)).to_array(),
        lengths: [
            (p.elbow - p.shoulder).norm(),
            (p.wrist - p.elbow).norm(),
            (p.manus_tip - p.wrist).norm(),
        ],
    }
}

fn to_pose(l: &Local, body: &BodyFrame, side: Side) -> Pose {
    let ([e, w, m], _) = forward(&Chain::from_array(l.chain), l.lengths);
    let world = |v: V3| l.shoulder + body.from_body(&mirror(side, v));
    Pose {
        shoulder: l.shoulder,
        elbow: world(e),
        wrist: world(w),
        manus_tip: world(m),
    }
}

/// The angle from `a` to `b` the short way round, so that interpolation never spins a joint.
fn lerp_angle(a: f64, b: f64, t: f64) -> f64 {
    let d = (b - a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
        - std::f64::consts::PI;
    a + d * t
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
    let n = frames.len();
    let fitted: Vec<usize> = (0..n)
        .filter(|&f| frames[f].pose.is_some() && frames[f].status[0] == JointStatus::Fitted)
        .collect();
    let mut carried = 0;
    for w in fitted.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b - a <= 1 || b - a - 1 > max_gap {
            continue;
        }
        let (Some(pa), Some(pb)) = (frames[a].pose, frames[b].pose) else {
            continue;
        };
        let (la, lb) = (to_local(&pa, body, side), to_local(&pb, body, side));
        let hand = frames[a].status[3] != JointStatus::Unfitted
            && frames[b].status[3] != JointStatus::Unfitted;
        for f in a + 1..b {
            let t = (f - a) as f64 / (b - a) as f64;
            let l = Local {
                shoulder: la.shoulder + (lb.shoulder - la.shoulder) * t,
                chain: std::array::from_fn(|k| lerp_angle(la.chain[k], lb.chain[k], t)),
                lengths: std::array::from_fn(|k| {
                    la.lengths[k] + (lb.lengths[k] - la.lengths[k]) * t
                }),
            };
            let fr = &mut frames[f];
            fr.pose = Some(to_pose(&l, body, side));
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
    let placed: Vec<usize> = (0..n)
        .filter(|&f| frames[f].pose.is_some() && frames[f].status[3] != JointStatus::Unfitted)
        .collect();
    for w in placed.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b - a <= 1 || b - a - 1 > max_gap {
            continue;
        }
        let (Some(pa), Some(pb)) = (frames[a].pose, frames[b].pose) else {
            continue;
        };
        let (la, lb) = (to_local(&pa, body, side), to_local(&pb, body, side));
        for f in a + 1..b {
            let Some(p) = frames[f].pose else { continue };
            let t = (f - a) as f64 / (b - a) as f64;
            let mut l = to_local(&p, body, side);
            for k in [4, 5] {
                l.chain[k] = lerp_angle(la.chain[k], lb.chain[k], t);
            }
            l.lengths[2] = la.lengths[2] + (lb.lengths[2] - la.lengths[2]) * t;
            frames[f].pose = Some(to_pose(&l, body, side));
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
