//! The lens of each camera of a session: from its `profile` (an easyWand/Argus profile, read in
//! the camera's own image convention, as easyWand makes it with the DLT), its `calibration` (an
//! anipose calibration.toml, in OpenCV's convention, converted), or the capture's one profile file
//! (`[capture] profile`), checked against the camera's image size; and the session's cameras
//! assembled from the DLT, the `[[camera]]` tables and the lenses.
//! It owns where each lens comes from; the lens files' layouts are `formats::profile`'s and
//! `formats::anipose`'s. With `decompose` it is the only capture file that imports `session`, and
//! it imports nothing of `wing`.

use crate::capture::camera::{Camera, Distortion, Dlt};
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

/// A profile file for all the cameras (`[capture] profile`, `reconstruct --profile`): each line
/// gives its camera (`cam`, from 1) a lens and, where the camera's size is not yet known, a size.
pub fn apply_profile(cameras: &mut [Camera], path: &std::path::Path) -> Result<()> {
    for row in profile::read(path)? {
        let bad = |m: String| Error::parse(path, None, Some("cam"), m);
        let n = cameras.len();
        let cam = cameras.get_mut(row.camera.wrapping_sub(1)).ok_or_else(|| {
            bad(format!(
                "camera {} is not among the {n} cameras of the DLT coefficients",
                row.camera
            ))
        })?;
        if cam.distortion.is_some() {
            return Err(bad(format!(
                "camera {} (`{}`) already has a lens from its [[camera]] table",
                row.camera, cam.name
            )));
        }
        let size = [row.width, row.height];
        if cam.image_size.is_some_and(|s| s != size) {
            return Err(bad(format!(
                "camera {} is {}x{} here, but `{}` is {:?} in the session",
                row.camera, row.width, row.height, cam.name, cam.image_size
            )));
        }
        cam.image_size = Some(size);
        cam.distortion = Some(row.distortion());
    }
    Ok(())
}
