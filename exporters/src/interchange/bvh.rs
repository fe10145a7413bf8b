//! BVH of the bone chain (root, humerus, forearm, manus), the lowest common denominator of
//! animators' tools. Y up, metres. BVH joints have no rest rotation, so the rest pose is the fit's
//! first fitted frame with every joint's axes aligned to the world, and each frame's rotations
//! take that rest pose to the fitted one. BVH needs a row for every frame and has no place for
//! provenance or joint status (the format has no comments and no metadata): frames that were not
//! fitted are interpolated between their fitted neighbours (the glb and usda exports mark them,
//! and which joints were carried or not placed).
//! It owns the BVH text; the skeleton is the `scene`'s. It returns a `String` for the binary to
//! write and imports nothing of `raster`.

use std::fmt::Write;

use glam::DQuat;
use nalgebra::{Quaternion, UnitQuaternion};

use crate::scene::fitdir::FitDir;
use crate::scene::skeleton::{Iso, MANUS, Skeleton};
use crate::{Error, Result};
use wingfit_core::V3;

/// The joints BVH carries: the root and the arm's three bones, the skeleton's first four.
const CHAIN: usize = 4;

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

/// The fit's bone chain as BVH text: the hierarchy at rest (the first fitted frame), then one row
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
    hierarchy(&mut s, sk)?;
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
                g[..CHAIN].to_vec()
            }
            None => {
                let next = fitted.iter().copied().find(|&k| k > f).unwrap_or(last);
                let (Some(a), Some(b)) = (&sk.frames[prev], &sk.frames[next]) else {
                    continue;
                };
                interpolate(
                    &a[..CHAIN],
                    &b[..CHAIN],
                    (f - prev) as f64 / (next - prev) as f64,
                )
            }
        };
        written(writeln!(s, "{}", motion_row(&g, &sk.bind)))?;
    }
    Ok(s)
}

/// A formatting result as this module's.
fn written(r: std::fmt::Result) -> Result<()> {
    r.map_err(|_| Error::Invalid("formatting BVH".into()))
}

/// The HIERARCHY section: the chain's joints with their rest offsets and channels, and the manus
/// tip as the end site.
fn hierarchy(s: &mut String, sk: &Skeleton) -> Result<()> {
    written(writeln!(s, "HIERARCHY"))?;
    let bind = &sk.bind;
    let names = ["root", "humerus", "forearm", "manus"];
    let mut indent = String::new();
    for (j, name) in names.iter().enumerate() {
        // The root's place comes from its position channels alone.
        let off: V3 = if j == 0 {
            V3::zeros()
        } else {
            bind[j].translation.vector - bind[j - 1].translation.vector
        };
        written(writeln!(
            s,
            "{indent}{} {name}\n{indent}{{",
            if j == 0 { "ROOT" } else { "JOINT" }
        ))?;
        written(writeln!(
            s,
            "{indent}\tOFFSET {} {} {}",
            off.x, off.y, off.z
        ))?;
        if j == 0 {
            written(writeln!(
                s,
                "{indent}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
            ))?;
        } else {
            written(writeln!(
                s,
                "{indent}\tCHANNELS 3 Zrotation Yrotation Xrotation"
            ))?;
        }
        indent.push('\t');
    }
    // The end site: the manus tip at rest, in world-aligned axes.
    let end = bind[MANUS].rotation * V3::new(0.0, sk.joints[MANUS].length, 0.0);
    written(writeln!(
        s,
        "{indent}End Site\n{indent}{{\n{indent}\tOFFSET {} {} {}\n{indent}}}",
        end.x, end.y, end.z
    ))?;
    for _ in 0..CHAIN {
        indent.pop();
        written(writeln!(s, "{indent}}}"))?;
    }
    Ok(())
}

/// One MOTION row for the chain's global transforms `g`: the root's position, then each joint's
/// Z, Y and X rotation (degrees) away from its rest orientation in `bind`, relative to its
/// parent's.
fn motion_row(g: &[Iso], bind: &[Iso]) -> String {
    // Rotation of each joint away from its rest orientation, then relative to its parent's.
    let rel: Vec<UnitQuaternion<f64>> = (0..CHAIN)
        .map(|j| g[j].rotation * bind[j].rotation.inverse())
        .collect();
    let mut row = vec![
        g[0].translation.vector.x,
        g[0].translation.vector.y,
        g[0].translation.vector.z,
    ];
    for j in 0..CHAIN {
        let local = if j == 0 {
            rel[0]
        } else {
            rel[j - 1].inverse() * rel[j]
        };
        let (rx, ry, rz) = local.euler_angles();
        row.extend([rz.to_degrees(), ry.to_degrees(), rx.to_degrees()]);
    }
    let cells: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
    cells.join(" ")
}
