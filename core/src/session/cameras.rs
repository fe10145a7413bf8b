//! The session's cameras: one per DLT column, named, sized and given its image convention by its
//! `[[camera]]` table, with its lens from the table's `profile` (an easyWand/Argus profile, read in
//! the camera's own image convention, as easyWand makes it with the DLT) or `calibration` (an
//! anipose calibration.toml, in OpenCV's convention, converted), or from the capture's one profile
//! file, each checked against the camera's image size; and their reports (`wingfit cameras`).
//! It owns where each camera's lens comes from; the files' layouts are `formats::profile`'s and
//! `formats::anipose`'s, and the decomposition is `capture`'s. It imports nothing of `wing`.

use crate::capture::{Camera, CameraReport, Distortion, Dlt, apply_profile, camera_report};
use crate::error::{Error, Result};
use crate::formats::{anipose, profile};
use crate::session::{CameraSpec, Input, Session};

/// The lens of camera `index` (0-based column of the DLT file), when the session gives one.
pub fn lens(spec: &CameraSpec, index: usize) -> Result<Option<Distortion>> {
    let size_error = |path: &std::path::Path, size: [u32; 2]| {
        Error::parse(
            path,
            None,
            None,
            format!(
                "its lens is for {}x{} images, but camera `{}` is {}x{} (image_size in the session)",
                size[0], size[1], spec.name, spec.image_size[0], spec.image_size[1]
            ),
        )
    };
    if let Some(p) = &spec.profile {
        let rows = profile::read(p)?;
        let row = match rows.as_slice() {
            [only] => only,
            _ => rows.iter().find(|r| r.camera == index + 1).ok_or_else(|| {
                Error::parse(
                    p,
                    None,
                    Some("cam"),
                    format!(
                        "no line for camera {} (`{}`); its lines are for cameras {:?}",
                        index + 1,
                        spec.name,
                        rows.iter().map(|r| r.camera).collect::<Vec<_>>()
                    ),
                )
            })?,
        };
        if [row.width, row.height] != spec.image_size {
            return Err(size_error(p, [row.width, row.height]));
        }
        return Ok(Some(row.distortion()));
    }
    if let Some(p) = &spec.calibration {
        let lenses = anipose::read(p)?;
        let l = lenses
            .iter()
            .find(|l| l.name == spec.name)
            .or_else(|| lenses.get(index))
            .ok_or_else(|| {
                Error::parse(
                    p,
                    None,
                    None,
                    format!(
                        "no camera named `{}`, and fewer than {} cameras",
                        spec.name,
                        index + 1
                    ),
                )
            })?;
        if l.size != spec.image_size {
            return Err(size_error(p, l.size));
        }
        return Ok(Some(anipose::convert(
            &l.distortion,
            anipose::OPENCV,
            spec.convention,
            spec.image_size[1] as f64,
        )));
    }
    Ok(None)
}

/// The session's cameras: one per DLT column, named and sized by its `[[camera]]` table, with its
/// image convention and lens.
pub fn session_cameras(session: &Session, dlts: &[Dlt]) -> Result<Vec<Camera>> {
    if session.cameras.len() != dlts.len() {
        return Err(Error::invalid(format!(
            "{}: {} [[camera]] tables for the {} cameras of the DLT coefficients (each needs its name and image_size)",
            session.path.display(),
            session.cameras.len(),
            dlts.len()
        )));
    }
    let mut cameras = session
        .cameras
        .iter()
        .zip(dlts)
        .enumerate()
        .map(|(k, (spec, dlt))| {
            Ok(Camera {
                name: spec.name.clone(),
                dlt: *dlt,
                image_size: Some(spec.image_size),
                convention: spec.convention,
                distortion: lens(spec, k)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if let Input::TwoD {
        profile: Some(p), ..
    } = &session.input
    {
        apply_profile(&mut cameras, p)?;
    }
    Ok(cameras)
}

/// Reports for every camera of a session, made from its DLT coefficients as
/// `session_cameras` makes the cameras.
pub fn session_camera_reports(session: &Session, dlts: &[Dlt]) -> Result<Vec<CameraReport>> {
    session_reports(session, &session_cameras(session, dlts)?)
}

/// Reports for a session's cameras, as `session_cameras` made them, with their footage.
pub fn session_reports(session: &Session, cameras: &[Camera]) -> Result<Vec<CameraReport>> {
    cameras
        .iter()
        .zip(&session.cameras)
        .map(|(c, spec)| {
            let mut r = camera_report(c, session.units.metres_per_unit())?;
            r.footage = spec.footage.as_ref().map(|p| {
                std::path::absolute(p)
                    .unwrap_or_else(|_| p.clone())
                    .display()
                    .to_string()
            });
            r.footage_offset = spec.offset;
            Ok(r)
        })
        .collect()
}
