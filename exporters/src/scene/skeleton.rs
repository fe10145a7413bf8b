//! The fitted wing as an animated skeleton for graphics tools: a root at the shoulder, the
//! humerus, forearm and manus, and one joint per feather, each with its +Y axis along the bone
//! (Blender's bone convention) and +Z towards the dorsal side of the arm's plane. Transforms are
//! global, in the capture's Z-up axes (USD) or in a Y-up frame (glTF), where the capture's axes
//! map as (x, y, z) -> (x, z, -y).
//!
//! Dorsal is anatomical, not "towards world up": a wing rolled past vertical (in a turn, or at
//! the top of an upstroke) still has its dorsal side where it was, and a normal flipped to face up
//! would turn every frame by 180 degrees about its bone there.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};
use wingfit_core::V3;
use wingfit_core::capture::tracks::Provenance;
use wingfit_core::wing::feathers::insertion;
use wingfit_core::wing::pose::Pose;
use wingfit_core::wing::rig::{BoneName, Side};

use crate::scene::fitdir::FitDir;
use crate::{Error, Result};

pub type Iso = Isometry3<f64>;

/// The skeleton's joints in order: the root (the body), the arm's three bones, then one joint per
/// feather in the rig's order.
pub const ROOT: usize = 0;
pub const HUMERUS: usize = 1;
pub const FOREARM: usize = 2;
pub const MANUS: usize = 3;
/// The joint of feather `i` is `FIRST_FEATHER + i`.
pub const FIRST_FEATHER: usize = 4;

pub fn y_up(p: V3) -> V3 {
    V3::new(p.x, p.z, -p.y)
}

/// The axes a skeleton is built in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axes {
    /// The capture's own, Z up.
    ZUp,
    /// glTF's.
    YUp,
}

impl Axes {
    pub fn convert(self, p: V3) -> V3 {
        match self {
            Axes::ZUp => p,
            Axes::YUp => y_up(p),
        }
    }

    pub fn up(self) -> V3 {
        match self {
            Axes::ZUp => V3::new(0.0, 0.0, 1.0),
            Axes::YUp => V3::new(0.0, 1.0, 0.0),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub parent: Option<usize>,
    pub feather: bool,
    /// Length of the rod drawn along +Y, metres (0 for the root).
    pub length: f64,
    pub radius: f64,
}

pub struct Skeleton {
    pub joints: Vec<Joint>,
    /// Global transforms per frame; None where the frame was not fitted.
    pub frames: Vec<Option<Vec<Iso>>>,
    /// The rest pose: the first fitted frame.
    pub bind: Vec<Iso>,
    pub axes: Axes,
}

/// A marker where the fit puts it: rigid on the joint the rig glues it to, at its mean offset in
/// that joint's frame over the frames where it was measured (filled samples are not evidence).
#[derive(Debug, Clone)]
pub struct FittedMarker {
    pub landmark: String,
    pub joint: usize,
    pub local: V3,
}

/// The dorsal normal of the arm's plane, unit length, or None for a straight (or folded flat)
/// arm. For a right wing (E - S) x (W - E) is dorsal: with the wing out to the side and the elbow
/// bent forward it points up. A left wing is the mirror image, whose cross product points the
/// other way. Both axes the skeleton is built in are right-handed, so this holds in either.
pub fn dorsal_normal(side: Side, p: &Pose) -> Option<V3> {
    let a = p.elbow - p.shoulder;
    let b = p.wrist - p.elbow;
    let n = a.cross(&b);
    // sin of the elbow's bend below 1e-9: the plane is lost in rounding.
    if n.norm() <= 1e-9 * a.norm() * b.norm() {
        return None;
    }
    let n = n.normalize();
    Some(match side {
        Side::Right => n,
        Side::Left => -n,
    })
}

/// A bone frame at `head` with +Y towards `tail` and +Z as close to `normal` as it can be.
fn frame(head: V3, tail: V3, normal: V3) -> Iso {
    let y = (tail - head).normalize();
    let mut z = normal - y * normal.dot(&y);
    if z.norm() < 1e-9 {
        // The normal lies along the bone: any perpendicular will do, and it only happens for a
        // degenerate fit.
        z = y.cross(&V3::new(1.0, 0.0, 0.0));
    }
    let z = z.normalize();
    let x = y.cross(&z);
    let r = Rotation3::from_basis_unchecked(&[x, y, z]);
    Iso::from_parts(
        Translation3::from(head),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

pub fn build(fit: &FitDir, axes: Axes) -> Result<Skeleton> {
    let rig = &fit.rig;
    let mut joints = vec![
        Joint {
            name: "root".into(),
            parent: None,
            feather: false,
            length: 0.0,
            radius: 0.0,
        },
        Joint {
            name: "humerus".into(),
            parent: Some(ROOT),
            feather: false,
            length: 0.0,
            radius: 0.0015,
        },
        Joint {
            name: "forearm".into(),
            parent: Some(HUMERUS),
            feather: false,
            length: 0.0,
            radius: 0.0012,
        },
        Joint {
            name: "manus".into(),
            parent: Some(FOREARM),
            feather: false,
            length: 0.0,
            radius: 0.001,
        },
    ];
    for f in &rig.feathers {
        let parent = if f.bone == BoneName::Manus {
            MANUS
        } else {
            FOREARM
        };
        joints.push(Joint {
            name: f.name.clone(),
            parent: Some(parent),
            feather: true,
            length: f.length,
            radius: 0.0006,
        });
    }
    let y_up = |p: V3| axes.convert(p);
    let converted = |p: &Pose| Pose {
        shoulder: y_up(p.shoulder),
        elbow: y_up(p.elbow),
        wrist: y_up(p.wrist),
        manus_tip: y_up(p.manus_tip),
    };
    // Until the first bent arm, the plane of the first one (a take that starts straight); world up
    // only when no frame has a plane at all.
    let mut normal = fit
        .joints
        .iter()
        .flatten()
        .find_map(|p| dorsal_normal(fit.side, &converted(p)))
        .unwrap_or_else(|| axes.up());
    let mut bind: Option<Vec<Iso>> = None;
    let mut frames = Vec::with_capacity(fit.joints.len());
    for (k, pose) in fit.joints.iter().enumerate() {
        let Some(p) = pose else {
            frames.push(None);
            continue;
        };
        let q = converted(p);
        // A straight arm has no plane: keep the last one, which the wing cannot have left in a frame.
        if let Some(n) = dorsal_normal(fit.side, &q) {
            normal = n;
        }
        let mut g = vec![
            Iso::from_parts(Translation3::from(q.shoulder), UnitQuaternion::identity()),
            frame(q.shoulder, q.elbow, normal),
            frame(q.elbow, q.wrist, normal),
            frame(q.wrist, q.manus_tip, normal),
        ];
        for (i, fe) in rig.feathers.iter().enumerate() {
            let parent = joints[FIRST_FEATHER + i].parent.unwrap_or(0);
            let ins = insertion(&q, fe.bone, fe.at);
            let iso = match &fit.feathers[k] {
                Some(tips) => frame(ins, y_up(tips[i]), normal),
                // Feathers not fitted in this frame (no curve markers): they ride on their bone
                // as in the rest pose.
                None => match &bind {
                    Some(b) => g[parent] * (b[parent].inverse() * b[FIRST_FEATHER + i]),
                    None => frame(
                        ins,
                        ins + (g[parent].rotation * V3::new(0.0, 0.0, -1.0)),
                        normal,
                    ),
                },
            };
            g.push(iso);
        }
        if bind.is_none() {
            bind = Some(g.clone());
        }
        frames.push(Some(g));
    }
    let bind = bind.ok_or_else(|| {
        Error::Invalid(format!(
            "{}: no frame was fitted, so there is nothing to export",
            fit.path.display()
        ))
    })?;
    for (j, joint) in joints.iter_mut().enumerate().take(4).skip(1) {
        let tail = if j < 3 {
            bind[j + 1].translation.vector
        } else {
            y_up(
                fit.joints
                    .iter()
                    .flatten()
                    .next()
                    .map_or(V3::zeros(), |p| p.manus_tip),
            )
        };
        joint.length = (tail - bind[j].translation.vector).norm();
    }
    // A feather is as long as the fit made it (a marked feather's length is measured from its
    // marker), which feathers.csv says: its distance from insertion to tip in a fitted frame.
    if let Some((pose, tips)) = fit
        .joints
        .iter()
        .zip(&fit.feathers)
        .find_map(|(p, t)| Some(((*p)?, t.as_ref()?)))
    {
        for (i, fe) in rig.feathers.iter().enumerate() {
            joints[FIRST_FEATHER + i].length = (tips[i] - insertion(&pose, fe.bone, fe.at)).norm();
        }
    }
    Ok(Skeleton {
        joints,
        frames,
        bind,
        axes,
    })
}

/// Where a point of the wing's surface rides: its joint, and its place in that joint's frame.
pub fn surface_vertex(sk: &Skeleton, v: crate::scene::surface::Vertex) -> (usize, V3) {
    use crate::scene::surface::Vertex::*;
    let along = |j: usize| V3::new(0.0, sk.joints[j].length, 0.0);
    match v {
        Shoulder => (HUMERUS, V3::zeros()),
        Elbow => (FOREARM, V3::zeros()),
        Wrist => (MANUS, V3::zeros()),
        ManusTip => (MANUS, along(MANUS)),
        Insertion(i) => (FIRST_FEATHER + i, V3::zeros()),
        Tip(i) => (FIRST_FEATHER + i, along(FIRST_FEATHER + i)),
    }
}

/// The rig's markers as the fit places them; markers never measured in a fitted frame are left out.
pub fn fitted_markers(fit: &FitDir, sk: &Skeleton) -> Vec<FittedMarker> {
    let joint_of = |on: &str| {
        let name = match on {
            "body" => "root",
            _ => on.strip_prefix("feather:").unwrap_or(on),
        };
        sk.joints.iter().position(|j| j.name == name)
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
            sum += g[joint]
                .inverse_transform_point(&sk.axes.convert(*p).into())
                .coords;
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
    /// A fitted marker's position in frame `f`, in the skeleton's axes.
    pub fn marker_at(&self, m: &FittedMarker, f: usize) -> Option<V3> {
        let g = self.frames.get(f)?.as_ref()?;
        Some(g[m.joint].transform_point(&m.local.into()).coords)
    }

    /// A joint's transform relative to its parent.
    pub fn local(&self, globals: &[Iso], j: usize) -> Iso {
        match self.joints[j].parent {
            Some(p) => globals[p].inverse() * globals[j],
            None => globals[j],
        }
    }
}
