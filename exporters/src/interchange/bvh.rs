//! BVH of the whole skeleton (the body, the humerus, forearm and manus, and every feather; the
//! full bird's too), the lowest common denominator of animators' tools. Y up, metres. BVH joints
//! have no rest rotation, so the rest pose is the skeleton's (the spread wing at the origin) with
//! every joint's axes aligned to the world, and each frame's rotations take that rest pose to the
//! fitted one. The body and every joint whose head moves on its parent (the shoulders, on the
//! body) carry position channels; every other joint sits at a fixed place on its parent's bone.
//! A position channel holds the joint's whole offset from its parent, as Blender's importer
//! reads it. Every bone and
//! feather ends in an End Site at its tail (a joint with several children gets one too, so that
//! importers that put a tail at its children's mean do not shorten the forearm and manus).
//! BVH needs a row for every frame and has no place for provenance or joint status (the format
//! has no comments and no metadata): frames that were not fitted are interpolated between their
//! fitted neighbours (the glb and usda exports mark them, and which joints were carried or not
//! placed).
//! It owns the BVH text; the skeleton is the `scene`'s. It returns a `String` for the binary to
//! write and imports nothing of `raster`.

use std::fmt::Write;

use glam::DQuat;
use nalgebra::{Quaternion, UnitQuaternion};

use crate::scene::fitdir::FitDir;
use crate::scene::skeleton::{Iso, ROOT, Skeleton};
use crate::{Error, Result};
use wingfit_core::V3;

/// Which joints get position channels: the root, and every joint whose head moves on its parent
/// over the take (the shoulders on the body); the others sit at a fixed place on their parent's
/// bone, which OFFSET holds.
fn moving(sk: &Skeleton) -> Vec<bool> {
    (0..sk.joints.len())
        .map(|j| {
            let rest = sk.local(&sk.bind, j).translation.vector;
            j == ROOT
                || sk
                    .frames
                    .iter()
                    .flatten()
                    .any(|g| (sk.local(g, j).translation.vector - rest).norm() > 1e-9)
        })
        .collect()
}

/// Each joint's global transform between two fitted frames: linear in position, glam's slerp
/// (the short way round) in rotation, at `s` from `a` (0) to `b` (1).
fn interpolate(a: &[Iso], b: &[Iso], s: f64) -> Vec<Iso> {
    let dquat = |q: &UnitQuaternion<f64>| {
        let c = q.coords;
        DQuat::from_xyzw(c.x, c.y, c.z, c.w)
    };
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let t = x.translation.vector.lerp(&y.translation.vector, s);
            let q = dquat(&x.rotation).slerp(dquat(&y.rotation), s);
            let q = UnitQuaternion::new_unchecked(Quaternion::new(q.w, q.x, q.y, q.z));
            Iso::from_parts(t.into(), q)
        })
        .collect()
}

/// The fit's skeleton as BVH text: the hierarchy at rest, then one row
/// per frame from the first fitted frame to the last, at the capture rate, frames that were not
/// fitted interpolated. Y up when `sk` is built with `Axes::YUp` (as `wingfit export` does),
/// metres, rotations in degrees. Err when no frame was fitted.
pub fn to_bvh(fit: &FitDir, sk: &Skeleton) -> Result<String> {
    let fitted: Vec<usize> = (0..sk.frames.len())
        .filter(|&f| sk.frames[f].is_some())
        .collect();
    let (Some(&first), Some(&last)) = (fitted.first(), fitted.last()) else {
        return Err(Error::Invalid("no frame was fitted".into()));
    };
    let mut s = String::new();
    let moving = moving(sk);
    hierarchy(&mut s, sk, &moving)?;
    written(writeln!(
        s,
        "MOTION\nFrames: {}\nFrame Time: {}",
        last - first + 1,
        1.0 / fit.fps
    ))?;
    let mut prev = first;
    for f in first..=last {
        let g: Vec<Iso> = match &sk.frames[f] {
            Some(g) => {
                prev = f;
                g.clone()
            }
            None => {
                let next = fitted.iter().copied().find(|&k| k > f).unwrap_or(last);
                let (Some(a), Some(b)) = (&sk.frames[prev], &sk.frames[next]) else {
                    continue;
                };
                interpolate(a, b, (f - prev) as f64 / (next - prev) as f64)
            }
        };
        written(writeln!(s, "{}", motion_row(sk, &moving, &g)))?;
    }
    Ok(s)
}

/// A formatting result as this module's.
fn written(r: std::fmt::Result) -> Result<()> {
    r.map_err(|_| Error::Invalid("formatting BVH".into()))
}

/// The HIERARCHY section: every joint with its rest offset from its parent and its channels, in
/// the skeleton's order (a parent before its children, which BVH's nesting keeps).
fn hierarchy(s: &mut String, sk: &Skeleton, moving: &[bool]) -> Result<()> {
    written(writeln!(s, "HIERARCHY"))?;
    joint(s, sk, moving, ROOT, 0)
}

/// One joint's block, its children's inside it.
fn joint(s: &mut String, sk: &Skeleton, moving: &[bool], j: usize, depth: usize) -> Result<()> {
    let bind = &sk.bind;
    let indent = "\t".repeat(depth);
    let (kind, off) = match sk.joints[j].parent {
        None => ("ROOT", V3::zeros()),
        Some(p) => (
            "JOINT",
            bind[j].translation.vector - bind[p].translation.vector,
        ),
    };
    written(writeln!(
        s,
        "{indent}{kind} {}\n{indent}{{\n{indent}\tOFFSET {}",
        sk.joints[j].name,
        offset(off)
    ))?;
    let channels = if moving[j] {
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
    } else {
        "CHANNELS 3 Zrotation Yrotation Xrotation"
    };
    written(writeln!(s, "{indent}\t{channels}"))?;
    let children: Vec<usize> = (0..sk.joints.len())
        .filter(|&c| sk.joints[c].parent == Some(j))
        .collect();
    let length = sk.joints[j].length;
    if length > 0.0 && children.len() != 1 {
        // The tail at rest, in world-aligned axes.
        let end = bind[j].rotation * V3::new(0.0, length, 0.0);
        written(writeln!(
            s,
            "{indent}\tEnd Site\n{indent}\t{{\n{indent}\t\tOFFSET {}\n{indent}\t}}",
            offset(end)
        ))?;
    }
    for c in children {
        joint(s, sk, moving, c, depth + 1)?;
    }
    written(writeln!(s, "{indent}}}"))
}

/// An OFFSET's three numbers, to the nanometre: rounding noise (1e-18 m where a bone runs along
/// an axis) would otherwise be written out in full.
fn offset(v: V3) -> String {
    format!("{:.9} {:.9} {:.9}", v.x, v.y, v.z)
}

/// One MOTION row for the skeleton's global transforms `g`: per joint in order, its position
/// channels where it has them (its offset from its parent in the parent's rest-aligned axes),
/// then its Z, Y and X rotation (degrees) away from its rest orientation, relative to its
/// parent's.
fn motion_row(sk: &Skeleton, moving: &[bool], g: &[Iso]) -> String {
    // Rotation of each joint away from its rest orientation.
    let rel: Vec<UnitQuaternion<f64>> = (0..g.len())
        .map(|j| g[j].rotation * sk.bind[j].rotation.inverse())
        .collect();
    let mut row = Vec::with_capacity(3 * g.len() + 6);
    for j in 0..g.len() {
        let parent = sk.joints[j].parent;
        if moving[j] {
            let p = match parent {
                None => g[j].translation.vector,
                Some(p) => rel[p].inverse() * (g[j].translation.vector - g[p].translation.vector),
            };
            row.extend([p.x, p.y, p.z]);
        }
        let local = match parent {
            None => rel[j],
            Some(p) => rel[p].inverse() * rel[j],
        };
        let (rx, ry, rz) = local.euler_angles();
        row.extend([rz.to_degrees(), ry.to_degrees(), rx.to_degrees()]);
    }
    let cells: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
    cells.join(" ")
}
