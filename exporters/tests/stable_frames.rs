//! Bone and feather frames follow the wing's anatomy: a wing whose arm plane rolls through
//! vertical turns its exported frames smoothly with it (no 180-degree roll flips), and an extended
//! wing in its natural pose has its humerus's dorsal +Z pointing up, for either side.

use nalgebra::{Rotation3, Unit, UnitQuaternion};
use wingfit_core::V3;
use wingfit_core::wing::Side;
use wingfit_core::wing::{BodyPose, Markers};
use wingfit_core::wing::{JointStatus, Pose};
use wingfit_export::scene::fitdir::FitDir;
use wingfit_export::scene::mesh::MeshSet;
use wingfit_export::scene::skeleton::{self, Axes, Skeleton};

mod common;

use common::{natural, rig};

const N: usize = 111;

/// Roll about the span by `theta` (the arm plane is vertical at 90 degrees), mirrored for a left
/// wing, then set in the world with a heading and an offset: the truth's rotation of frame k.
fn truth_rotation(side: Side, theta: f64) -> Rotation3<f64> {
    let roll = Rotation3::from_axis_angle(&Unit::new_normalize(V3::new(0.0, -1.0, 0.0)), theta);
    let heading = Rotation3::from_axis_angle(&V3::z_axis(), 0.7);
    match side {
        Side::Right => heading * roll,
        // The mirror image of a rotation is a rotation by the same angle.
        Side::Left => {
            let m = nalgebra::Matrix3::from_diagonal(&V3::new(1.0, -1.0, 1.0));
            heading * Rotation3::from_matrix_unchecked(m * roll.matrix() * m)
        }
    }
}

fn rolls() -> Vec<f64> {
    // -20 to 200 degrees, slow at the ends, about 3 degrees a frame at vertical.
    (0..N)
        .map(|k| {
            let s = (1.0 - (std::f64::consts::PI * k as f64 / (N - 1) as f64).cos()) / 2.0;
            (-20.0 + 220.0 * s).to_radians()
        })
        .collect()
}

fn fit_dir(side: Side) -> FitDir {
    let rig = rig();
    let (pose, tips) = natural(&rig);
    let offset = V3::new(1.0, 2.0, 0.5);
    let mirror = |v: V3| match side {
        Side::Right => v,
        Side::Left => V3::new(v.x, -v.y, v.z),
    };
    let place = |r: &Rotation3<f64>, v: V3| {
        // The roll happens on the right wing; a left wing is its mirror image.
        let rolled = match side {
            Side::Right => r * v,
            Side::Left => r * mirror(v),
        };
        rolled + offset
    };
    let (mut joints, mut feathers) = (Vec::new(), Vec::new());
    for theta in rolls() {
        let r = truth_rotation(side, theta);
        joints.push(Some(Pose {
            shoulder: place(&r, pose.shoulder),
            elbow: place(&r, pose.elbow),
            wrist: place(&r, pose.wrist),
            manus_tip: place(&r, pose.manus_tip),
        }));
        feathers.push(Some(tips.iter().map(|t| place(&r, *t)).collect()));
    }
    FitDir {
        path: "synthetic".into(),
        fps: 500.0,
        solver: "analytic".into(),
        side,
        feather_names: rig.feathers.iter().map(|f| f.name.clone()).collect(),
        rig,
        joints,
        joint_status: vec![[JointStatus::Fitted; 4]; N],
        feathers,
        markers: Markers::new(N),
        body: vec![
            BodyPose {
                origin: offset,
                forward: V3::x(),
                left: V3::y(),
                up: V3::z(),
            };
            N
        ],
        cycles: Vec::new(),
        meshes: MeshSet::default(),
        cameras: Vec::new(),
        other_wing: None,
    }
}

fn globals(sk: &Skeleton, k: usize, j: usize) -> UnitQuaternion<f64> {
    sk.frames[k].as_ref().expect("fitted")[j].rotation
}

/// The largest frame-to-frame change of any joint's global rotation and of any rotation relative
/// to a parent below the humerus, degrees, and the largest excess of a global change over the
/// truth's.
fn changes(sk: &Skeleton, side: Side) -> (f64, f64, f64) {
    let truth: Vec<UnitQuaternion<f64>> = rolls()
        .into_iter()
        .map(|t| UnitQuaternion::from_rotation_matrix(&truth_rotation(side, t)))
        .collect();
    let (mut global, mut local, mut excess) = (0.0f64, 0.0f64, f64::NEG_INFINITY);
    for k in 1..N {
        let want = truth[k].angle_to(&truth[k - 1]).to_degrees();
        let (a, b) = (
            sk.frames[k - 1].as_ref().expect("fitted"),
            sk.frames[k].as_ref().expect("fitted"),
        );
        for j in 0..sk.joints.len() {
            let got = globals(sk, k, j)
                .angle_to(&globals(sk, k - 1, j))
                .to_degrees();
            global = global.max(got);
            if j > 0 {
                excess = excess.max(got - want);
            }
            // The root keeps the world's axes, so only the humerus turns relative to its parent.
            if j > 1 {
                local = local.max(
                    sk.local(b, j)
                        .rotation
                        .angle_to(&sk.local(a, j).rotation)
                        .to_degrees(),
                );
            }
        }
    }
    (global, local, excess)
}

fn check(side: Side) {
    let fit = fit_dir(side);
    for axes in [Axes::ZUp, Axes::YUp] {
        let sk = skeleton::build(&fit, axes).expect("skeleton");
        let (global, local, excess) = changes(&sk, side);
        let truth_max = rolls()
            .windows(2)
            .map(|w| (w[1] - w[0]).abs().to_degrees())
            .fold(0.0, f64::max);
        println!(
            "{side:?} wing, {axes:?}: largest frame-to-frame rotation change {global:.3} deg \
             (truth {truth_max:.3} deg), largest local change {local:.2e} deg, largest excess \
             over the truth {excess:.2e} deg"
        );
        // The roll is rigid: every joint turns exactly as the truth does, and none below the
        // humerus turns relative to its parent.
        assert!(
            excess < 0.01,
            "{side:?} {axes:?}: a joint turned {excess} degrees more than the wing in one frame"
        );
        assert!(
            local < 0.01,
            "{side:?} {axes:?}: a joint turned {local} degrees relative to its parent in one frame"
        );
        // Frame 0 is 20 degrees past horizontal the other way: the frame where the wing is flat
        // is the one whose roll is closest to 0.
        let flat = rolls()
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map(|(k, _)| k)
            .expect("frames");
        let dorsal = globals(&sk, flat, 1) * V3::z();
        let up = axes.up();
        let roll = rolls()[flat];
        assert!(
            dorsal.dot(&up) > 0.99 && dorsal.dot(&up) > roll.cos() - 1e-6,
            "{side:?} {axes:?}: the humerus's dorsal +Z is {dorsal:?} in the natural pose"
        );
        // Rolled upside down, dorsal points down.
        let last = globals(&sk, N - 1, 1) * V3::z();
        assert!(last.dot(&up) < -0.9, "{side:?} {axes:?}: {last:?}");
    }
}

#[test]
fn right_wing_frames_roll_through_vertical_without_flipping() {
    check(Side::Right);
}

#[test]
fn left_wing_frames_roll_through_vertical_without_flipping() {
    check(Side::Left);
}

/// A straight arm has no plane: its frames keep the previous frame's dorsal normal.
#[test]
fn a_straight_arm_keeps_the_last_plane() {
    let mut fit = fit_dir(Side::Right);
    let p = fit.joints[50].expect("fitted");
    let along = (p.elbow - p.shoulder).normalize();
    fit.joints[51] = Some(Pose {
        wrist: p.elbow + along * (p.wrist - p.elbow).norm(),
        ..p
    });
    let sk = skeleton::build(&fit, Axes::ZUp).expect("skeleton");
    let z = |k: usize| globals(&sk, k, 1) * V3::z();
    assert!(z(51).dot(&z(50)) > 0.999, "{:?} vs {:?}", z(51), z(50));
}

#[test]
fn a_skeleton_turned_into_y_up_is_the_one_built_there() {
    use wingfit_export::scene::bird::full_bird;
    // The wing alone, and the full bird (its mirrored wing and tail), which is made in the
    // skeleton's axes too.
    for (side, full) in [
        (Side::Right, false),
        (Side::Left, false),
        (Side::Right, true),
    ] {
        let fit = fit_dir(side);
        let (built, turned) = if full {
            let bird = |axes| full_bird(&fit, skeleton::build(&fit, axes).expect("skeleton"));
            (bird(Axes::YUp), bird(Axes::ZUp).in_axes(Axes::YUp))
        } else {
            let z_up = skeleton::build(&fit, Axes::ZUp).expect("skeleton");
            (
                skeleton::build(&fit, Axes::YUp).expect("skeleton"),
                z_up.in_axes(Axes::YUp),
            )
        };
        assert_eq!(turned.axes, Axes::YUp);
        let (mut far, mut turn, mut n) = (0.0f64, 0.0f64, 0);
        let pairs = built
            .frames
            .iter()
            .zip(&turned.frames)
            .filter_map(|(a, b)| a.as_ref().zip(b.as_ref()))
            .chain(std::iter::once((&built.bind, &turned.bind)));
        for (a, b) in pairs {
            for (x, y) in a.iter().zip(b) {
                far = far.max((x.translation.vector - y.translation.vector).norm());
                turn = turn.max(x.rotation.angle_to(&y.rotation));
                n += 1;
            }
        }
        assert!(n > 100, "{n} transforms compared");
        println!(
            "{side:?} (full bird {full}): {n} transforms, within {far:.1e} m and {turn:.1e} rad"
        );
        assert!(far < 1e-12 && turn < 1e-9, "{side:?}: {far} m, {turn} rad");
        if full {
            continue;
        }
        // And back.
        let back = turned.in_axes(Axes::ZUp);
        let again = skeleton::build(&fit, Axes::ZUp).expect("skeleton");
        let f = again
            .frames
            .iter()
            .position(Option::is_some)
            .expect("a frame");
        let (a, b) = (
            again.frames[f].as_ref().unwrap(),
            back.frames[f].as_ref().unwrap(),
        );
        assert!(a.iter().zip(b).all(|(x, y)| {
            (x.translation.vector - y.translation.vector).norm() < 1e-12
                && x.rotation.angle_to(&y.rotation) < 1e-9
        }));
    }
}
