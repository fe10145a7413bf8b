//! The lens of each camera of a session, from its `profile` (an easyWand/Argus profile, read in the
//! camera's own image convention, as easyWand makes it with the DLT) or its `calibration` (an
//! anipose calibration.toml, in OpenCV's convention, converted), checked against the camera's image
//! size; and the session's cameras assembled from the DLT, the `[[camera]]` tables and the lenses.

use crate::camera::{Camera, Distortion, Dlt};
use crate::error::{Error, Result};
use crate::formats::{anipose, profile};
use crate::session::{CameraSpec, Session};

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
    session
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
        .collect()
}
