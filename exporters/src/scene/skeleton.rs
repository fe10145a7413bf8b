//! The fitted wing as an animated skeleton for graphics tools: a body bone, the humerus, forearm
//! and manus, and one joint per feather, each with its +Y axis along the bone (Blender's bone
//! convention) and +Z towards the dorsal side of the arm's plane. Transforms are global, in the
//! capture's Z-up axes (USD) or in a Y-up frame (glTF), where the capture's axes map as
//! (x, y, z) -> (x, z, -y).
//!
//! The body bone carries the bird's travel and attitude (body.csv: the moving reference and the
//! body axes), apart from the shoulder, which moves on it. Its +Y points forward and +Z up.
//!
//! The rest pose is not a frame of the take: it is a neutral spread wing at the origin in body
//! axes (forward, left, up standing where the capture's x, y, z do), the arm straight out to its
//! side with its dorsal side up, the feathers fanned in the wing's plane from straight back
//! (the innermost) to 75 degrees out (the outermost; see `rest_pose`). An
//! animator's rig starts from such a pose, and meshes bound in it do not inherit one frame's
//! accident of posture or its place in the capture volume.
//!
//! Names carry the side Blender's mirror tools read (`humerus.R`, `p1.L`); the body has none.
//!
//! Dorsal is anatomical, not "towards world up": a wing rolled past vertical (in a turn, or at
//! the top of an upstroke) still has its dorsal side where it was, and a normal flipped to face up
//! would turn every frame by 180 degrees about its bone there.
//!
//! It owns the joints' transforms per frame; the poses are wingfit-core's, read by `fitdir`. It
//! writes no format and imports neither `interchange` nor `raster`.

use glam::{DQuat, DVec3};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use rayon::prelude::*;
use wingfit_core::V3;
use wingfit_core::capture::Provenance;
use wingfit_core::wing::Pose;
use wingfit_core::wing::insertion;
use wingfit_core::wing::{BodyPose, BoneName, Rig, Side};

use crate::scene::fitdir::FitDir;
use crate::{Error, Result};

/// A joint's rigid transform (rotation, then translation, metres) as the skeleton stores it: the
/// joint's frame expressed in the skeleton's axes (global), or in its parent's (`Skeleton::local`).
pub type Iso = Isometry3<f64>;

/// Index of the root joint: the body bone, at the body's moving reference, +Y forward, +Z up.
/// The skeleton's joints are in order: the body, the arm's three bones, then one joint per
/// feather in the rig's order; every parent comes before its children.
pub const ROOT: usize = 0;
/// Index of the humerus joint: from the shoulder to the elbow, child of the body.
pub const HUMERUS: usize = 1;
/// Index of the forearm joint: from the elbow to the wrist, child of the humerus.
pub const FOREARM: usize = 2;
/// Index of the manus joint: from the wrist to the manus tip, child of the forearm.
pub const MANUS: usize = 3;
/// The joint of feather `i` (the rig's order) is `FIRST_FEATHER + i`; its parent is the manus or
/// the forearm, the bone the rig inserts it on.
pub const FIRST_FEATHER: usize = 4;

/// A point of the capture's Z-up axes in glTF's Y-up axes: (x, y, z) -> (x, z, -y), a rotation
/// (right-handed in, right-handed out), metres unchanged.
pub fn y_up(p: V3) -> V3 {
    V3::new(p.x, p.z, -p.y)
}

/// The axes a skeleton is built in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axes {
    /// The capture's own, Z up (the calibration frame; USD and the overlays).
    ZUp,
    /// glTF's, Y up: the capture's axes turned by `y_up`.
    YUp,
}

impl Axes {
    /// A point (or direction) of the capture's axes in these axes.
    pub fn convert(self, p: V3) -> V3 {
        match self {
            Axes::ZUp => p,
            Axes::YUp => y_up(p),
        }
    }

    /// The capture's up direction in these axes, unit length.
    pub fn up(self) -> V3 {
        match self {
            Axes::ZUp => V3::new(0.0, 0.0, 1.0),
            Axes::YUp => V3::new(0.0, 1.0, 0.0),
        }
    }
}

/// One joint of the skeleton: a bone or a feather, drawn as a rod along its +Y.
#[derive(Debug, Clone)]
pub struct Joint {
    /// The name the exports give it: `body`, or the bone's or feather's with the wing's side
    /// (`humerus.R`, `p1.L`; see `exported_name`).
    pub name: String,
    /// What the rig calls it: `body`, `humerus`, `forearm`, `manus`, or the feather's name.
    pub bone: String,
    /// Index of the parent joint; None for the root only.
    pub parent: Option<usize>,
    /// Whether the joint is a feather rather than the root or a bone.
    pub feather: bool,
    /// Length of the rod drawn along +Y, metres (0 for the body, which draws none).
    pub length: f64,
    /// Half-width of the default square rod, metres (0 for the root).
    pub radius: f64,
    /// None for the fit's own joints (and the other wing's when it was fitted); for the full
    /// bird's (`bird`), how they were made: `mirrored` (the other wing, mirrored) or `drawn` (the
    /// tail, not measured at all).
    pub estimated: Option<&'static str>,
}

/// The fitted wing as an animated skeleton: its joints and each joint's global transform per
/// frame of the take, in the axes it was built in.
pub struct Skeleton {
    /// The joints in order (`ROOT`, `HUMERUS`, `FOREARM`, `MANUS`, then the feathers).
    pub joints: Vec<Joint>,
    /// Global transforms per frame of the take (indexed as joints.csv), one per joint; None where
    /// the frame was not fitted (its shoulder, elbow and wrist were not all placed).
    pub frames: Vec<Option<Vec<Iso>>>,
    /// The rest pose's global transforms: the neutral spread wing at the origin (module docs).
    pub bind: Vec<Iso>,
    /// The axes `frames` and `bind` are in.
    pub axes: Axes,
    /// What `bird::full_bird` added (the other wing and the tail), None for the fitted wing alone.
    pub bird: Option<FullBird>,
}

/// What the full bird (`bird::full_bird`) adds to a skeleton, for the meshes and the exports'
/// notes. Its methods are `bird`'s.
#[derive(Debug, Clone, PartialEq)]
pub struct FullBird {
    /// The midline's place on the body's left axis, metres from the body reference.
    pub midline_left: f64,
    /// Where the hip-to-midline figure came from: `hip marker` or `rig shoulder_from_hip`.
    pub midline_from: &'static str,
    /// Index of the first mirrored joint; the mirror of joint j (j >= 1, a joint of the fitted
    /// wing) is `first_mirrored + j - 1`.
    pub first_mirrored: usize,
    /// Index of the tail joint (child of the body).
    pub tail: usize,
    /// The body's ellipsoid in the body bone's axes (+X right, +Y forward, +Z up): its centre and
    /// semi-axes, metres.
    pub body_centre: V3,
    /// Semi-axes of the body's ellipsoid along +X, +Y and +Z, metres.
    pub body_radii: V3,
    /// The origin of the rig's body mesh and `[tail]` (the midline level with the shoulders) in
    /// the body bone's axes, metres.
    pub body_origin: V3,
    /// The fitted arm's length over the rig's: how much the rig's body and tail grow.
    pub body_scale: f64,
    /// How the other wing was made: `mirrored` (`--bilateral mirror`) or `fitted` (its own fit,
    /// `--bilateral fitted`).
    pub other_wing: &'static str,
    /// With a `fitted` other wing, the frames posed by the fitted wing where the other wing's
    /// fit placed nothing, in which it is the mirror image (flagged in the exports' notes).
    pub mirrored_frames: Vec<usize>,
}

impl FullBird {
    /// A point of the rig's body mesh or `[tail]` (metres for the rig's bird; X forward, Y left,
    /// Z up) in the body bone's axes (+X right, +Y forward, +Z up), grown with the arm. The map
    /// is a rotation, so the mesh's faces keep their winding.
    pub fn body_point(&self, p: V3) -> V3 {
        self.body_origin + self.body_scale * V3::new(-p.y, p.x, p.z)
    }
}

/// A marker where the fit puts it: rigid on the joint the rig glues it to, at its mean offset in
/// that joint's frame over the frames where it was measured (filled samples are not evidence).
#[derive(Debug, Clone)]
pub struct FittedMarker {
    /// The marker's landmark name in the rig (and in markers.csv).
    pub landmark: String,
    /// Index of the joint it rides on.
    pub joint: usize,
    /// Its place in that joint's frame, metres.
    pub local: V3,
}

/// glam's vector from core's.
fn dvec(v: V3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// Core's vector from glam's.
fn v3(v: DVec3) -> V3 {
    V3::new(v.x, v.y, v.z)
}

/// Unit length by dividing by the length: glam's `normalize` multiplies by its reciprocal, one
/// rounding more, and the exports' digits were written with the division.
fn unit(v: DVec3) -> DVec3 {
    v / v.length()
}

/// A joint's frame while the skeleton is posed: glam's rotation and translation, composed as
/// rigid transforms (rotation first) and stored as `Iso` once posed.
#[derive(Debug, Clone, Copy)]
struct Rigid {
    rotation: DQuat,
    translation: DVec3,
}

impl Rigid {
    fn from_iso(g: &Iso) -> Rigid {
        let q = g.rotation.coords;
        Rigid {
            rotation: DQuat::from_xyzw(q.x, q.y, q.z, q.w),
            translation: dvec(g.translation.vector),
        }
    }

    fn to_iso(self) -> Iso {
        let q = self.rotation;
        Iso::from_parts(
            Translation3::from(v3(self.translation)),
            UnitQuaternion::new_unchecked(Quaternion::new(q.w, q.x, q.y, q.z)),
        )
    }

    /// `self` after `rhs`: rhs's frame expressed in self's parent's.
    fn then(self, rhs: Rigid) -> Rigid {
        Rigid {
            rotation: self.rotation * rhs.rotation,
            translation: self.translation + self.rotation * rhs.translation,
        }
    }

    fn inverse(self) -> Rigid {
        let rotation = self.rotation.inverse();
        Rigid {
            rotation,
            translation: rotation * -self.translation,
        }
    }

    fn transform_point(self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    fn inverse_transform_point(self, p: DVec3) -> DVec3 {
        self.rotation.inverse() * (p - self.translation)
    }
}

/// The dorsal normal of the arm's plane, unit length, or None for a straight (or folded flat)
/// arm. For a right wing (E - S) x (W - E) is dorsal: with the wing out to the side and the elbow
/// bent forward it points up. A left wing is the mirror image, whose cross product points the
/// other way. Both axes the skeleton is built in are right-handed, so this holds in either: `p`
/// may be in the capture's axes or already converted, and the normal is in the same axes.
pub fn dorsal_normal(side: Side, p: &Pose) -> Option<V3> {
    dorsal(side, p).map(v3)
}

fn dorsal(side: Side, p: &Pose) -> Option<DVec3> {
    let a = dvec(p.elbow) - dvec(p.shoulder);
    let b = dvec(p.wrist) - dvec(p.elbow);
    let n = a.cross(b);
    // sin of the elbow's bend below 1e-9: the plane is lost in rounding.
    if n.length() <= 1e-9 * a.length() * b.length() {
        return None;
    }
    let n = unit(n);
    Some(match side {
        Side::Right => n,
        Side::Left => -n,
    })
}

/// The rotation whose columns are the axes x, y and z, with the sign the exports have always
/// had: q and -q are one rotation, but the files carry the components, and the positive one is
/// the component the diagonal says is largest (w when the trace is positive).
fn rotation_of_axes(x: DVec3, y: DVec3, z: DVec3) -> DQuat {
    let q = DQuat::from_rotation_axes(x, y, z);
    let lead = if x.x + y.y + z.z > 0.0 {
        q.w
    } else if x.x > y.y && x.x > z.z {
        q.x
    } else if y.y > z.z {
        q.y
    } else {
        q.z
    };
    if lead < 0.0 { -q } else { q }
}

/// A bone frame at `head` with +Y towards `tail` and +Z as close to `normal` as it can be.
fn frame(head: DVec3, tail: DVec3, normal: DVec3) -> Rigid {
    let y = unit(tail - head);
    let mut z = normal - y * normal.dot(y);
    if z.length() < 1e-9 {
        // The normal lies along the bone: any perpendicular will do, and it only happens for a
        // degenerate fit.
        z = y.cross(DVec3::X);
    }
    let z = unit(z);
    let x = y.cross(z);
    Rigid {
        rotation: rotation_of_axes(x, y, z),
        translation: head,
    }
}

/// The suffix a wing's bones carry in the exports: `.R` or `.L`, which Blender's mirror and flip
/// tools read as the side (USD spells it `_R`, `_L`: its names cannot hold a dot).
pub fn side_suffix(side: Side) -> &'static str {
    match side {
        Side::Right => ".R",
        Side::Left => ".L",
    }
}

/// The body, the arm's bones and one joint per feather of the rig, lengths not yet known.
fn joint_list(rig: &Rig, side: Side) -> Vec<Joint> {
    let suffix = side_suffix(side);
    let joint = |bone: &str, parent, radius| Joint {
        name: format!("{bone}{suffix}"),
        bone: bone.into(),
        parent,
        feather: false,
        length: 0.0,
        radius,
        estimated: None,
    };
    let mut joints = vec![
        Joint {
            name: "body".into(),
            ..joint("body", None, 0.0)
        },
        joint("humerus", Some(ROOT), 0.0015),
        joint("forearm", Some(HUMERUS), 0.0012),
        joint("manus", Some(FOREARM), 0.001),
    ];
    for f in &rig.feathers {
        let parent = if f.bone == BoneName::Manus {
            MANUS
        } else {
            FOREARM
        };
        joints.push(Joint {
            feather: true,
            length: f.length,
            radius: 0.0006,
            ..joint(&f.name, Some(parent), 0.0)
        });
    }
    joints
}

/// A fitted frame's joints in the skeleton's axes.
fn converted(axes: Axes, p: &Pose) -> Pose {
    Pose {
        shoulder: axes.convert(p.shoulder),
        elbow: axes.convert(p.elbow),
        wrist: axes.convert(p.wrist),
        manus_tip: axes.convert(p.manus_tip),
    }
}

/// The body bone's frame for a body pose: at its reference, +Y forward, +Z up and so +X to the
/// bird's right, in the skeleton's axes.
fn body_frame(axes: Axes, b: &BodyPose) -> Rigid {
    let c = |v: V3| dvec(axes.convert(v));
    Rigid {
        rotation: rotation_of_axes(c(-b.left), c(b.forward), c(b.up)),
        translation: c(b.origin),
    }
}

/// The body at rest: at the origin, its axes the capture's x, y and z.
const REST_BODY: BodyPose = BodyPose {
    origin: V3::new(0.0, 0.0, 0.0),
    forward: V3::new(1.0, 0.0, 0.0),
    left: V3::new(0.0, 1.0, 0.0),
    up: V3::new(0.0, 0.0, 1.0),
};

/// The body and arm frames of one fitted frame, then each feather's where its tip was fitted
/// (None where it was not: `pose` carries it on its bone at rest). `q` and `tips` are in the
/// skeleton's axes, `normal` is the dorsal normal the arm is posed with.
fn pose_frame(
    rig: &Rig,
    body: Rigid,
    q: &Pose,
    tips: Option<&[DVec3]>,
    normal: DVec3,
) -> (Vec<Rigid>, Vec<Option<Rigid>>) {
    let (shoulder, elbow, wrist) = (dvec(q.shoulder), dvec(q.elbow), dvec(q.wrist));
    let arm = vec![
        body,
        frame(shoulder, elbow, normal),
        frame(elbow, wrist, normal),
        frame(wrist, dvec(q.manus_tip), normal),
    ];
    let feathers = rig
        .feathers
        .iter()
        .enumerate()
        .map(|(i, fe)| {
            let tips = tips?;
            Some(frame(dvec(insertion(q, fe.bone, fe.at)), tips[i], normal))
        })
        .collect();
    (arm, feathers)
}

/// Each fitted frame's body and arm frames and its fitted feathers (None per feather not
/// fitted), None for a frame that was not fitted. The dorsal normal is carried through
/// straight-arm frames.
type Posed = Vec<Option<(Vec<Rigid>, Vec<Option<Rigid>>)>>;

fn pose_frames(fit: &FitDir, axes: Axes) -> Posed {
    // Until the first bent arm, the plane of the first one (a take that starts straight); world up
    // only when no frame has a plane at all.
    let mut normal = fit
        .joints
        .iter()
        .flatten()
        .find_map(|p| dorsal(fit.side, &converted(axes, p)))
        .unwrap_or_else(|| dvec(axes.up()));
    // A straight arm has no plane: it keeps the last one, which the wing cannot have left in a
    // frame. A chain through the frames, made first, so that the frames are posed in parallel.
    let normals: Vec<DVec3> = fit
        .joints
        .iter()
        .map(|pose| {
            if let Some(n) = pose
                .as_ref()
                .and_then(|p| dorsal(fit.side, &converted(axes, p)))
            {
                normal = n;
            }
            normal
        })
        .collect();
    fit.joints
        .par_iter()
        .zip(&normals)
        .enumerate()
        .map(|(k, (pose, &normal))| {
            let q = converted(axes, pose.as_ref()?);
            let tips: Option<Vec<DVec3>> = fit.feathers[k]
                .as_ref()
                .map(|t| t.iter().map(|p| dvec(axes.convert(*p))).collect());
            let body = body_frame(axes, &fit.body[k]);
            Some(pose_frame(&fit.rig, body, &q, tips.as_deref(), normal))
        })
        .collect()
}

/// Sets the bones' lengths from the first fitted frame (the fit's lengths, which it holds over
/// the take; the manus to its tip), and the feathers' from the first frame whose feathers were
/// fitted.
fn set_lengths(joints: &mut [Joint], fit: &FitDir) {
    if let Some(p) = fit.joints.iter().flatten().next() {
        joints[HUMERUS].length = (p.elbow - p.shoulder).norm();
        joints[FOREARM].length = (p.wrist - p.elbow).norm();
        joints[MANUS].length = (p.manus_tip - p.wrist).norm();
    }
    // A feather is as long as the fit made it (a marked feather's length is measured from its
    // marker), which feathers.csv says: its distance from insertion to tip in a fitted frame.
    if let Some((pose, tips)) = fit
        .joints
        .iter()
        .zip(&fit.feathers)
        .find_map(|(p, t)| Some(((*p)?, t.as_ref()?)))
    {
        for (i, fe) in fit.rig.feathers.iter().enumerate() {
            joints[FIRST_FEATHER + i].length = (tips[i] - insertion(&pose, fe.bone, fe.at)).norm();
        }
    }
}

/// The mean of rigid transforms: their translations averaged, their rotations averaged as
/// quaternions turned to one hemisphere (exact enough for rotations a few tens of degrees
/// apart, which is how far a feather turns on its bone). None for none.
fn mean_rigid(rs: impl Iterator<Item = Rigid>) -> Option<Rigid> {
    let (mut t, mut q, mut n) = (DVec3::ZERO, DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), 0usize);
    let mut first: Option<DQuat> = None;
    for r in rs {
        let lead = *first.get_or_insert(r.rotation);
        let r_q = if lead.dot(r.rotation) < 0.0 {
            -r.rotation
        } else {
            r.rotation
        };
        t += r.translation;
        q += r_q;
        n += 1;
    }
    (n > 0 && q.length() > 0.0).then(|| Rigid {
        rotation: q.normalize(),
        translation: t / n as f64,
    })
}

/// How far out the outermost feather turns at rest, degrees from straight back: the tip of a
/// spread wing, where the innermost secondary points straight back.
const REST_FAN_DEG: f64 = 75.0;

/// The rest pose (module docs): the body at the origin; the shoulder where it sits on the body
/// on average over the take; the humerus, forearm and manus in a straight line out to the wing's
/// side, dorsal side up; the feathers at their insertions on the straight arm, in the wing's
/// plane, fanned in the order they insert along the arm from straight back (the innermost) to
/// `REST_FAN_DEG` out (the outermost). A fan by design, not the take's mean: on the flexed arm
/// of flight the innermost secondary aims at the curve's point near the shoulder, and kept on a
/// straightened arm (on its bone or on the body) it would point into the body.
///
/// Also each feather's mean place on its bone over the frames whose feathers were fitted, on
/// which it rides in frames whose feathers were not (its rest place when it was never fitted).
fn rest_pose(
    fit: &FitDir,
    axes: Axes,
    joints: &[Joint],
    posed: &Posed,
) -> (Vec<Rigid>, Vec<Rigid>) {
    let c = |v: V3| dvec(axes.convert(v));
    let (mut sum, mut n) = (V3::zeros(), 0usize);
    for (k, p) in fit.joints.iter().enumerate() {
        if let Some(p) = p {
            sum += fit.body[k].to_body(&p.shoulder);
            n += 1;
        }
    }
    let shoulder = c(sum / n.max(1) as f64);
    // Out to the wing's side: the body's left axis times the side's sign.
    let out = c(REST_BODY.left * fit.side.lateral_sign());
    let (back, up) = (-c(REST_BODY.forward), c(REST_BODY.up));
    let mut rest = vec![body_frame(axes, &REST_BODY)];
    let mut head = shoulder;
    for j in [HUMERUS, FOREARM, MANUS] {
        let tail = head + out * joints[j].length;
        rest.push(frame(head, tail, up));
        head = tail;
    }
    let feathers = &fit.rig.feathers;
    let mut inner_to_outer: Vec<usize> = (0..feathers.len()).collect();
    inner_to_outer.sort_by(|&a, &b| {
        let key = |i: usize| (feathers[i].bone == BoneName::Manus, feathers[i].at);
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    let mut ride = Vec::with_capacity(feathers.len());
    for (i, fe) in feathers.iter().enumerate() {
        let j = FIRST_FEATHER + i;
        let parent = joints[j].parent.unwrap_or(ROOT);
        let ins = rest[parent].transform_point(DVec3::new(0.0, fe.at * joints[parent].length, 0.0));
        let rank = inner_to_outer.iter().position(|&k| k == i).unwrap_or(0);
        let turn = REST_FAN_DEG.to_radians() * rank as f64 / (feathers.len().max(2) - 1) as f64;
        let g = frame(
            ins,
            ins + (back * turn.cos() + out * turn.sin()) * joints[j].length,
            up,
        );
        rest.push(g);
        let on_bone = mean_rigid(
            posed
                .iter()
                .flatten()
                .filter_map(|(arm, feathers)| Some(arm[parent].inverse().then(feathers[i]?))),
        );
        ride.push(on_bone.unwrap_or_else(|| rest[parent].inverse().then(g)));
    }
    (rest, ride)
}

/// The skeleton of a fit directory in the given axes: every fitted frame posed, the rest pose, and
/// each joint's length. Err when no frame was fitted (nothing to export).
pub fn build(fit: &FitDir, axes: Axes) -> Result<Skeleton> {
    if fit.joints.iter().all(Option::is_none) {
        return Err(Error::Invalid(format!(
            "{}: no frame was fitted, so there is nothing to export",
            fit.path.display()
        )));
    }
    let mut joints = joint_list(&fit.rig, fit.side);
    set_lengths(&mut joints, fit);
    let posed = pose_frames(fit, axes);
    let (rest, ride) = rest_pose(fit, axes, &joints, &posed);
    let isos = |g: &[Rigid]| g.iter().map(|r| r.to_iso()).collect::<Vec<Iso>>();
    // Each frame's intermediate pose is let go of as it is converted: a long take holds the two
    // side by side otherwise (hundreds of MB).
    let frames = posed
        .into_par_iter()
        .map(|f| {
            let (mut g, feathers) = f?;
            for (i, fe) in feathers.iter().enumerate() {
                let j = FIRST_FEATHER + i;
                let parent = joints[j].parent.unwrap_or(ROOT);
                g.push(fe.unwrap_or_else(|| g[parent].then(ride[i])));
            }
            Some(isos(&g))
        })
        .collect();
    Ok(Skeleton {
        joints,
        frames,
        bind: isos(&rest),
        axes,
        bird: None,
    })
}

/// Where a point of a wing's surface rides: its joint, and its place in that joint's frame. `wing`
/// maps the fitted wing's joint indices to the wing's whose surface it is (the identity for the
/// fitted wing, `FullBird::mirror_of` for the full bird's other one, which has its own lengths).
pub fn surface_vertex(
    sk: &Skeleton,
    v: crate::scene::surface::Vertex,
    wing: impl Fn(usize) -> usize,
) -> (usize, V3) {
    use crate::scene::surface::Vertex::*;
    let at = |j: usize| (wing(j), V3::zeros());
    let along = |j: usize| (wing(j), V3::new(0.0, sk.joints[wing(j)].length, 0.0));
    match v {
        Shoulder => at(HUMERUS),
        Elbow => at(FOREARM),
        Wrist => at(MANUS),
        ManusTip => along(MANUS),
        Insertion(i) => at(FIRST_FEATHER + i),
        Tip(i) => along(FIRST_FEATHER + i),
    }
}

/// The rig's markers as the fit places them; markers never measured in a fitted frame are left out.
pub fn fitted_markers(fit: &FitDir, sk: &Skeleton) -> Vec<FittedMarker> {
    let joint_of = |on: &str| {
        let bone = on.strip_prefix("feather:").unwrap_or(on);
        sk.joints.iter().position(|j| j.bone == bone)
    };
    let mut out = Vec::new();
    for m in &fit.rig.markers {
        let Some(joint) = joint_of(&m.on) else {
            continue;
        };
        let (mut sum, mut n) = (V3::zeros(), 0usize);
        let (pos, prov) = fit.markers.series(&m.landmark);
        for ((g, p), prov) in sk.frames.iter().zip(pos).zip(prov) {
            let (Some(g), Some(p)) = (g, p) else {
                continue;
            };
            if *prov == Provenance::Filled {
                continue;
            }
            sum +=
                v3(Rigid::from_iso(&g[joint]).inverse_transform_point(dvec(sk.axes.convert(*p))));
            n += 1;
        }
        if n > 0 {
            out.push(FittedMarker {
                landmark: m.landmark.clone(),
                joint,
                local: sum / n as f64,
            });
        }
    }
    out
}

impl Skeleton {
    /// The skeleton in `axes`, every global transform turned by the rotation between its axes
    /// and those (`y_up` or its inverse): what `build` in `axes` makes, to rounding (a test holds
    /// them within 1e-12), for the price of a product per joint and frame. `wingfit run` and
    /// `wingfit export` make the glb's skeleton so from the usda's.
    pub fn in_axes(mut self, axes: Axes) -> Skeleton {
        if axes == self.axes {
            return self;
        }
        // y_up, (x, y, z) -> (x, z, -y), is a quarter turn about +X.
        let quarter = UnitQuaternion::from_axis_angle(&V3::x_axis(), -std::f64::consts::FRAC_PI_2);
        let (r, place): (_, fn(V3) -> V3) = match axes {
            Axes::YUp => (quarter, y_up),
            Axes::ZUp => (quarter.inverse(), |p| V3::new(p.x, -p.z, p.y)),
        };
        // The translations by the map itself, which is exact (a signed permutation).
        let turn = |g: &mut Iso| {
            *g = Iso::from_parts(
                Translation3::from(place(g.translation.vector)),
                r * g.rotation,
            );
        };
        self.frames
            .par_iter_mut()
            .flatten()
            .for_each(|f| f.iter_mut().for_each(turn));
        self.bind.iter_mut().for_each(turn);
        self.axes = axes;
        self
    }

    /// A fitted marker's position in frame `f`, in the skeleton's axes.
    pub fn marker_at(&self, m: &FittedMarker, f: usize) -> Option<V3> {
        let g = self.frames.get(f)?.as_ref()?;
        Some(v3(
            Rigid::from_iso(&g[m.joint]).transform_point(dvec(m.local))
        ))
    }

    /// A joint's transform relative to its parent (the root's is its global one); `globals` is
    /// one frame of `frames`, or `bind`.
    pub fn local(&self, globals: &[Iso], j: usize) -> Iso {
        match self.joints[j].parent {
            Some(p) => without_noise(
                Rigid::from_iso(&globals[p])
                    .inverse()
                    .then(Rigid::from_iso(&globals[j]))
                    .to_iso(),
            ),
            None => globals[j],
        }
    }
}

/// Below this, a local transform's component is the rounding of composing one transform with
/// another's inverse (a joint on its parent's axis comes out 1e-18 m off it), not a value: a
/// picometre, a rotation of 2e-12 rad.
const NOISE: f64 = 1e-12;

/// `t` with its translation's and rotation's components within `NOISE` of zero made zero: the
/// text exports write such noise as 14 characters (`-8.6736174e-19`), which was a sixth of a long
/// take's wing.usda, where a zero is one.
fn without_noise(mut t: Iso) -> Iso {
    let snap = |v: &mut f64| {
        if v.abs() < NOISE {
            *v = 0.0;
        }
    };
    t.translation.vector.iter_mut().for_each(snap);
    let mut q = *t.rotation.quaternion();
    q.coords.iter_mut().for_each(snap);
    // Zeroing components of at most 1e-12 changes the norm by 1e-24: still a unit quaternion.
    t.rotation = UnitQuaternion::new_unchecked(q);
    t
}
