//! The files of a fit directory (`wingfit run --out DIR`), documented in the README. Positions are
//! metres in the capture's axes; unfitted frames are NaN; time is frame / fps in seconds.

use std::io::Write;

use super::num;
use crate::V3;
use crate::body::BodyFrame;
use crate::fit::Markers;
use crate::kinematics::Angles;
use crate::pose::Pose;
use crate::rig::Rig;

fn time(fps: f64, f: usize) -> String {
    num(f as f64 / fps)
}

fn xyz(v: Option<V3>) -> [String; 3] {
    v.map_or([f64::NAN; 3], |v| [v.x, v.y, v.z]).map(num)
}

pub fn write_joints(w: &mut impl Write, fps: f64, poses: &[Option<Pose>]) -> std::io::Result<()> {
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for j in ["shoulder", "elbow", "wrist", "manus_tip"] {
        for a in ["x", "y", "z"] {
            h.push(format!("{j}_{a}"));
        }
    }
    writeln!(w, "{}", h.join(","))?;
    for (f, pose) in poses.iter().enumerate() {
        let mut row = vec![f.to_string(), time(fps, f)];
        for k in 0..4 {
            row.extend(xyz(
                pose.map(|p| [p.shoulder, p.elbow, p.wrist, p.manus_tip][k])
            ));
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

pub fn write_kinematics(
    w: &mut impl Write,
    fps: f64,
    angles: &[Option<Angles>],
) -> std::io::Result<()> {
    writeln!(
        w,
        "frame,time,humerus_elevation_deg,humerus_protraction_deg,elbow_deg,wrist_deg"
    )?;
    for (f, a) in angles.iter().enumerate() {
        let v = a.map_or([f64::NAN; 4], |a| {
            [a.elevation_deg, a.protraction_deg, a.elbow_deg, a.wrist_deg]
        });
        writeln!(w, "{},{},{}", f, time(fps, f), v.map(num).join(","))?;
    }
    Ok(())
}

pub fn write_feathers(
    w: &mut impl Write,
    fps: f64,
    rig: &Rig,
    feathers: &[Option<Vec<V3>>],
) -> std::io::Result<()> {
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for fe in &rig.feathers {
        for a in ["x", "y", "z"] {
            h.push(format!("{}_tip_{a}", fe.name));
        }
    }
    writeln!(w, "{}", h.join(","))?;
    for (f, tips) in feathers.iter().enumerate() {
        let mut row = vec![f.to_string(), time(fps, f)];
        for k in 0..rig.feathers.len() {
            row.extend(xyz(tips.as_ref().map(|t| t[k])));
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

/// The 3D markers by landmark, with their provenance (measured, smoothed, filled, missing).
pub fn write_markers(w: &mut impl Write, fps: f64, m: &Markers) -> std::io::Result<()> {
    let names: Vec<&str> = m.landmarks().collect();
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for n in &names {
        for a in ["x", "y", "z", "provenance"] {
            h.push(format!("{n}_{a}"));
        }
    }
    writeln!(w, "{}", h.join(","))?;
    for f in 0..m.n_frames {
        let mut row = vec![f.to_string(), time(fps, f)];
        for n in &names {
            row.extend(xyz(m.get(n, f)));
            row.push(m.provenance(n, f).as_str().to_owned());
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

/// The markers relative to the moving body reference, in body axes (forward, left, up): the
/// study's "frozen" view, as if filmed in a wind tunnel.
pub fn write_frozen(
    w: &mut impl Write,
    fps: f64,
    m: &Markers,
    body: &BodyFrame,
) -> std::io::Result<()> {
    let names: Vec<&str> = m.landmarks().collect();
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for n in &names {
        for a in ["forward", "left", "up"] {
            h.push(format!("{n}_{a}"));
        }
    }
    writeln!(w, "{}", h.join(","))?;
    for f in 0..m.n_frames {
        let mut row = vec![f.to_string(), time(fps, f)];
        for n in &names {
            row.extend(xyz(m.get(n, f).map(|p| body.frozen(&p, f))));
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

/// The study's marker mesh per frame: area (m^2) and semi-span (m).
pub fn write_mesh(
    w: &mut impl Write,
    fps: f64,
    mesh: &[Option<(f64, f64)>],
) -> std::io::Result<()> {
    writeln!(w, "frame,time,mesh_area_m2,mesh_span_m")?;
    for (f, v) in mesh.iter().enumerate() {
        let (a, s) = v.unwrap_or((f64::NAN, f64::NAN));
        writeln!(w, "{f},{},{},{}", time(fps, f), num(a), num(s))?;
    }
    Ok(())
}
