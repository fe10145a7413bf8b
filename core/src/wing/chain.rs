//! The arm as the solvers move it: the arm frame (a rotation: x along the humerus, z the arm
//! plane's dorsal normal, y = z x x towards the leading edge), the elbow and wrist included angles
//! and the manus's pronation about the forearm, in right-wing body axes relative to the shoulder.
//! A rotation has no gimbal lock: Euler-like angles (`pose::Chain`) are singular when the humerus
//! points forward or back, where a folded wing holds it, and a solver there turns the swivel at
//! random.
//!
//! It owns this parametrisation and its conversions to and from a `Pose`; it imports neither
//! `markers` nor `fit`, and `lsq` and `carry` are what move it.

use nalgebra::{Rotation3, Unit, UnitQuaternion};

use crate::V3;
use crate::wing::body::BodyFrame;
use crate::wing::pose::Pose;
use crate::wing::rig::Side;

/// How near straight an elbow must be for `Arm::of` to read a bend against its hint as a little
/// past straight, radians.
pub const NEAR_STRAIGHT: f64 = 25.0 * std::f64::consts::PI / 180.0;

/// One frame's arm, in right-wing body axes relative to the shoulder (a left wing mirrored).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// The arm frame: its x is the humerus, its z the arm plane's dorsal normal, its y = z x x
    /// towards the leading edge.
    pub frame: Rotation3<f64>,
    /// The elbow's included angle, radians (pi = straight).
    pub elbow: f64,
    /// The wrist's included angle, radians (pi = straight).
    pub wrist: f64,
    /// The manus turned about the forearm out of the arm plane, radians.
    pub pronation: f64,
}

fn rotate(v: V3, axis: V3, angle: f64) -> V3 {
    Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle) * v
}

/// `v` without its component along unit `axis`, normalised; `fallback` when `v` lies along it.
fn perp_or(v: V3, axis: V3, fallback: V3) -> V3 {
    let q = v - axis * v.dot(&axis);
    if q.norm() > 1e-12 {
        q.normalize()
    } else {
        fallback
    }
}

impl Arm {
    /// The elbow, wrist and manus tip relative to the shoulder, and the arm plane's dorsal normal.
    pub fn forward(&self, lengths: [f64; 3]) -> ([V3; 3], V3) {
        let h = self.frame * V3::x();
        let n = self.frame * V3::z();
        // The forearm bends towards the leading edge (the elbow points back), in the arm plane.
        let lead = n.cross(&h);
        let bend = std::f64::consts::PI - self.elbow;
        let fd = h * bend.cos() + lead * bend.sin();
        // The manus folds back the other way (the wing's Z-fold) in the arm plane, which `n`
        // keeps defined when the elbow is straight, then pronates about the forearm.
        let back = fd.cross(&n);
        let wb = std::f64::consts::PI - self.wrist;
        let md = rotate(fd * wb.cos() + back * wb.sin(), fd, self.pronation);
        let e = h * lengths[0];
        let w = e + fd * lengths[1];
        ([e, w, w + md * lengths[2]], n)
    }

    /// The arm of joint positions relative to the shoulder (right-wing body axes). `normal_hint`
    /// orients a straight arm, whose plane the joints do not fix, and an arm within
    /// `NEAR_STRAIGHT` of straight that bends against it: an elbow does not bend backwards, so
    /// such an arm is read as a little past straight on the hint's side (an elbow angle over
    /// pi, which the solvers' limits then hold at straight) rather than as the arm plane turned
    /// over. Marker offsets make a nearly straight elbow's bend that uncertain, and a solver
    /// started from the plane turned over stays there.
    pub fn of(e: V3, w: V3, m: V3, normal_hint: V3) -> Arm {
        let h = e.normalize();
        let fd = (w - e).normalize();
        let c = h.cross(&fd);
        let straight = std::f64::consts::PI - h.dot(&fd).clamp(-1.0, 1.0).acos();
        let hint = perp_or(normal_hint, h, perp_or(V3::z(), h, V3::y()));
        let past_straight = c.dot(&hint) < 0.0 && straight > std::f64::consts::PI - NEAR_STRAIGHT;
        let (n, elbow) = if c.norm() <= 1e-9 {
            (hint, std::f64::consts::PI)
        } else if past_straight {
            (-c.normalize(), std::f64::consts::TAU - straight)
        } else {
            (c.normalize(), straight)
        };
        let frame = Rotation3::from_basis_unchecked(&[h, n.cross(&h), n]);
        let md = (m - w).normalize();
        let wrist = std::f64::consts::PI - fd.dot(&md).clamp(-1.0, 1.0).acos();
        let back = fd.cross(&n);
        let q = perp_or(md, fd, back);
        let pronation = back.cross(&q).dot(&fd).atan2(back.dot(&q));
        Arm {
            frame,
            elbow,
            wrist,
            pronation,
        }
    }

    /// A pose (world axes) as an arm in right-wing body axes about its shoulder.
    pub fn from_pose(p: &Pose, body: &BodyFrame, side: Side, normal_hint: V3) -> Arm {
        let l = |q: V3| mirror(side, body.to_body(&(q - p.shoulder)));
        Arm::of(l(p.elbow), l(p.wrist), l(p.manus_tip), normal_hint)
    }

    /// The pose of this arm at a shoulder (world axes).
    pub fn to_pose(&self, shoulder: V3, lengths: [f64; 3], body: &BodyFrame, side: Side) -> Pose {
        let ([e, w, m], _) = self.forward(lengths);
        let world = |v: V3| shoulder + body.from_body(&mirror(side, v));
        Pose {
            shoulder,
            elbow: world(e),
            wrist: world(w),
            manus_tip: world(m),
        }
    }

    /// Between two arms, `t` of the way: the frame by slerp, the angles linearly (the pronation
    /// the short way round).
    pub fn lerp(&self, other: &Arm, t: f64) -> Arm {
        let qa = UnitQuaternion::from_rotation_matrix(&self.frame);
        let qb = UnitQuaternion::from_rotation_matrix(&other.frame);
        let frame = qa
            .try_slerp(&qb, t, 1e-12)
            .unwrap_or(if t < 0.5 { qa } else { qb })
            .to_rotation_matrix();
        let tau = 2.0 * std::f64::consts::PI;
        let dp = (other.pronation - self.pronation + std::f64::consts::PI).rem_euclid(tau)
            - std::f64::consts::PI;
        Arm {
            frame,
            elbow: self.elbow + (other.elbow - self.elbow) * t,
            wrist: self.wrist + (other.wrist - self.wrist) * t,
            pronation: self.pronation + dp * t,
        }
    }
}

/// Right-wing body axes from a wing's own: a left wing is mirrored (y negated).
pub fn mirror(side: Side, v: V3) -> V3 {
    if side == Side::Left {
        V3::new(v.x, -v.y, v.z)
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn of_inverts_forward_even_with_the_humerus_pointing_back() {
        for (axis, angle) in [
            (V3::new(0.3, -0.2, 0.9), 0.7),
            // The humerus along -forward: where Euler-like chain angles are singular.
            (V3::new(0.0, 0.0, 1.0), -std::f64::consts::FRAC_PI_2),
        ] {
            let arm = Arm {
                frame: Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle),
                elbow: 1.1,
                wrist: 2.4,
                pronation: -0.4,
            };
            let ([e, w, m], n) = arm.forward([0.025, 0.027, 0.027]);
            let back = Arm::of(e, w, m, n);
            assert!(
                (back.frame.matrix() - arm.frame.matrix()).norm() < 1e-9,
                "{back:?} vs {arm:?}"
            );
            for (a, b) in [
                (back.elbow, arm.elbow),
                (back.wrist, arm.wrist),
                (back.pronation, arm.pronation),
            ] {
                assert!((a - b).abs() < 1e-9, "{back:?} vs {arm:?}");
            }
        }
    }

    #[test]
    fn a_nearly_straight_arm_bent_against_its_hint_is_read_past_straight_on_the_hint_side() {
        let e = V3::new(0.0, -0.025, 0.0);
        // Bent 10 degrees with the plane's normal down; the hint says up.
        let a = 10f64.to_radians();
        let w = e + V3::new(-a.sin(), -a.cos(), 0.0) * 0.027;
        let m = w + V3::new(0.0, -0.027, 0.0);
        let arm = Arm::of(e, w, m, V3::z());
        assert!((arm.frame * V3::z()).z > 0.99, "{arm:?}");
        assert!((arm.elbow - (std::f64::consts::PI + a)).abs() < 1e-9);
        let ([e2, w2, m2], _) = arm.forward([0.025, 0.027, 0.027]);
        assert!((e2 - e).norm() + (w2 - w).norm() + (m2 - m).norm() < 1e-12);
        // Bent 40 degrees the same way, the joints' own plane stands: that is no noise.
        let a = 40f64.to_radians();
        let w = e + V3::new(-a.sin(), -a.cos(), 0.0) * 0.027;
        let arm = Arm::of(e, w, m, V3::z());
        assert!((arm.frame * V3::z()).z < -0.99, "{arm:?}");
    }

    #[test]
    fn a_right_wing_spread_out_to_the_side_has_its_normal_up_and_elbow_behind() {
        // Humerus out along -left (a right wing), plane normal up.
        let frame = Rotation3::from_basis_unchecked(&[-V3::y(), V3::x(), V3::z()]);
        let arm = Arm {
            frame,
            elbow: 2.3,
            wrist: 2.6,
            pronation: 0.0,
        };
        let ([e, w, _], n) = arm.forward([0.025, 0.027, 0.027]);
        assert!(n.z > 0.99);
        // The wrist is ahead of the elbow: the elbow points back.
        assert!(w.x > e.x);
    }
}
