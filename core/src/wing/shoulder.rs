//! The shoulder joint: where it is from its marker (the elbow marker's centre of rotation about
//! the shoulder marker), or, for a marker the bone lengths distrust, a centre of rotation of the
//! elbow's path about the body; each estimate is checked against the humerus the markers measure
//! and used only when it agrees, and report.json says which and why.
//! It owns the shoulder estimates and their checks; it reads `markers` and `bones`' report, and
//! imports neither `lsq` nor `fit`.

use serde::Serialize;

use crate::V3;
use crate::capture::tracks::Provenance;
use crate::error::{Error, Result};
use crate::wing::MIN_FRAMES;
use crate::wing::body::BodyFrame;
use crate::wing::bones::BoneReport;
use crate::wing::landmark::{ELBOW, SHOULDER};
use crate::wing::markers::Markers;
use crate::wing::pose::{ShoulderModel, fit_sphere};
use crate::wing::rig::Side;

/// The shoulder centre of rotation fitted to the elbow marker's path about the body, and whether
/// it was used: it never overrides the humerus the markers measure.
#[derive(Debug, Clone, Serialize)]
pub struct ShoulderCheck {
    /// Forward, left, up from the body reference, metres.
    pub centre: [f64; 3],
    /// The sphere's radius: the elbow marker's distance from the centre, metres.
    pub radius_m: f64,
    /// RMS distance of the elbow path from the sphere, metres.
    pub rms_m: f64,
    /// The shoulder-elbow marker distance's median, metres.
    pub humerus_markers_m: f64,
    /// Whether the centre places the shoulder: its radius is within 10% of the humerus.
    pub used: bool,
    /// Why it is used or not, as report.json says it.
    pub reason: String,
}

/// Where the shoulder joint is from its marker: the centre of the sphere the elbow marker moves on
/// about the shoulder marker (the humerus turns about the joint; SCoRE's idea for a ball joint
/// whose proximal segment carries one marker). The radius absorbs the elbow marker's own offset,
/// so this needs nothing the rig assumes about it.
#[derive(Debug, Clone, Serialize)]
pub struct ShoulderOffset {
    /// The marker's place from the joint, right-wing body axes (forward, left, up), metres.
    pub offset_m: [f64; 3],
    /// How sure, per axis, metres: 0.5 mm. The sphere fit's own standard error is smaller, but
    /// the elbow marker's slide is correlated in time, and letting the rest of the fit move the
    /// centre along its weak axis made it worse on the independent synthetic birds.
    pub sd_m: [f64; 3],
    /// The sphere's radius: the elbow marker's distance from the joint, metres.
    pub radius_m: f64,
    /// RMS distance of the elbow marker's path from the sphere, metres.
    pub rms_m: f64,
    /// Frames the sphere was fitted to: both markers present and neither gap-filled.
    pub frames: usize,
    /// Whether the fit takes the offset: the radius agrees with the humerus (within 10%), the
    /// centre is within half a humerus of the marker, and the path keeps to its sphere (5% of a
    /// humerus RMS).
    pub used: bool,
    /// Why it is used or not, as report.json says it.
    pub reason: String,
}

/// The shoulder joint's place from its marker, fitted as `ShoulderOffset` says; `humerus` is the
/// humerus the markers measure, metres. None with fewer than `MIN_FRAMES` frames that have both
/// markers measured, or when the elbow's path fits no sphere.
pub fn shoulder_offset(
    markers: &Markers,
    body: &BodyFrame,
    side: Side,
    humerus: f64,
) -> Option<ShoulderOffset> {
    let (e, ep) = markers.series(ELBOW);
    let (s, sp) = markers.series(SHOULDER);
    let local: Vec<V3> = (0..markers.n_frames)
        .filter(|&f| {
            ep.get(f) != Some(&Provenance::Filled) && sp.get(f) != Some(&Provenance::Filled)
        })
        .filter_map(|f| {
            let d = e.get(f).copied().flatten()? - s.get(f).copied().flatten()?;
            Some(crate::wing::chain::mirror(side, body.to_body(&d)))
        })
        .collect();
    if local.len() < MIN_FRAMES {
        return None;
    }
    let (c, r, rms) = fit_sphere(&local)?;
    // The radius runs from the joint to the elbow marker, the humerus the markers measure from
    // marker to marker: they differ by up to the shoulder marker's offset, and by 10% more no more.
    let off = ((r - humerus).abs() - c.norm()).max(0.0) / humerus;
    // A centre further from its marker than half a humerus, a radius that is not the humerus, or
    // an elbow that strays from its sphere, is a sphere through noise (a skin marker that slides
    // with the wing), not a joint.
    let (used, reason) = if off > 0.1 {
        (
            false,
            format!(
                "its radius ({:.1} mm) is {:.0}% off the humerus the markers measure ({:.1} mm)",
                r * 1e3,
                off * 100.0,
                humerus * 1e3
            ),
        )
    } else if c.norm() > 0.5 * humerus {
        (
            false,
            format!(
                "its centre is {:.1} mm from the shoulder marker, over half the humerus",
                c.norm() * 1e3
            ),
        )
    } else if rms > 0.05 * humerus {
        (
            false,
            format!(
                "the elbow marker strays {:.1} mm RMS from the sphere",
                rms * 1e3
            ),
        )
    } else {
        (
            true,
            "the elbow marker's rotation centre about the shoulder marker".to_owned(),
        )
    };
    Some(ShoulderOffset {
        offset_m: (-c).into(),
        sd_m: [0.0005; 3],
        radius_m: r,
        rms_m: rms,
        frames: local.len(),
        used,
        reason,
    })
}

/// The shoulder joint: from its marker when the marker is reliable; otherwise a centre of
/// rotation fitted to the elbow marker's path about the body, used only when its radius agrees
/// with the humerus the markers measure (within 10%). A fit that disagrees is reported, not used.
pub fn shoulder_model(
    markers: &Markers,
    body: &BodyFrame,
    bones: &BoneReport,
    humerus: f64,
    warnings: &mut Vec<String>,
) -> Result<(ShoulderModel, Option<ShoulderCheck>)> {
    let has_marker = markers.count(SHOULDER) > 0;
    if has_marker && bones.reliable(SHOULDER) {
        return Ok((ShoulderModel::Marker, None));
    }
    let path: Vec<V3> = (0..markers.n_frames)
        .filter_map(|f| markers.get(ELBOW, f).map(|e| body.frozen(&e, f)))
        .collect();
    let sphere = fit_sphere(&path);
    let check = sphere.map(|(c, r, rms)| {
        let off = (r - humerus).abs() / humerus;
        let used = off <= 0.1;
        ShoulderCheck {
            centre: c.into(),
            radius_m: r,
            rms_m: rms,
            humerus_markers_m: humerus,
            used,
            reason: if used {
                format!("its radius is within {:.0}% of the humerus the markers measure", off * 100.0)
            } else {
                format!(
                    "its radius ({:.1} mm) is {:.0}% off the humerus the markers measure ({:.1} mm)",
                    r * 1e3,
                    off * 100.0,
                    humerus * 1e3
                )
            },
        }
    });
    match (&check, has_marker) {
        (Some(c), _) if c.used => Ok((
            ShoulderModel::Sphere {
                centre: c.centre,
                radius_m: c.radius_m,
                rms_m: c.rms_m,
            },
            check,
        )),
        (_, true) => {
            warnings.push(format!(
                "the shoulder marker looks unreliable, but a centre of rotation fitted to the elbow's path is not used ({}): the shoulder comes from its marker",
                check.as_ref().map_or("the elbow path is too short".into(), |c| c.reason.clone())
            ));
            Ok((ShoulderModel::Marker, check))
        }
        _ => Err(Error::invalid(format!(
            "the shoulder marker is missing, and a centre of rotation fitted to the elbow path cannot stand in for it: {}",
            check
                .as_ref()
                .map_or("the elbow path is too short".into(), |c| c.reason.clone())
        ))),
    }
}
