//! A lens profile file for all the cameras (`[capture] profile`, `reconstruct --profile`, an
//! easyWand/Argus profile) applied to cameras made from the DLT. It owns that step; the profile's
//! layout is `formats::profile`'s, and the lenses a session's `[[camera]]` tables give are
//! `session::cameras`'. It imports nothing of `session` or `wing`.

use crate::capture::camera::Camera;
use crate::error::{Error, Result};
use crate::formats::profile;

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
