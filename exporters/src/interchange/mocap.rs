//! A fit directory as motion-capture markers (TRC, C3D), for OpenSim, Blender's C3D importer or
//! Mokka: the measured markers with their provenance, and the fitted joints as virtual markers
//! (`fit_shoulder`, `fit_elbow`, `fit_wrist`, `fit_manus_tip`). It owns which points go in and
//! how a joint's status becomes a sample's provenance; the files themselves are wingfit-core's
//! (`formats::write_3d`). It reads the scene's fit directory and never `raster`.

use wingfit_core::capture::{LengthUnit, Provenance, Sample3, Tracks3d};
use wingfit_core::formats::mocap::{trc, trc_of};
use wingfit_core::formats::{PointsFile, write_3d};
use wingfit_core::wing::{JOINTS, JointStatus};

use crate::Result;
use crate::scene::fitdir::FitDir;

/// The fit's markers and joints as one set of 3D tracks, metres on the capture's axes. A joint
/// fitted from markers or carried across a gap is an estimate, not a measurement: it is flagged
/// filled (C3D residual 0); an unfitted one is missing.
pub fn tracks(fit: &FitDir) -> Tracks3d {
    let n = fit.joints.len();
    let landmarks: Vec<&str> = fit.markers.landmarks().collect();
    let mut names: Vec<String> = landmarks.iter().map(|l| l.to_string()).collect();
    names.extend(JOINTS.iter().map(|j| format!("fit_{j}")));
    let mut t = Tracks3d::new(names, n);
    t.fps = Some(fit.fps);
    t.units = LengthUnit::M;
    for (p, l) in landmarks.iter().enumerate() {
        for f in 0..n.min(fit.markers.n_frames) {
            if let Some(v) = fit.markers.get(l, f) {
                t.set(p, f, sample(v.into(), fit.markers.provenance(l, f)));
            }
        }
    }
    for f in 0..n {
        let Some(pose) = fit.joints[f] else { continue };
        for (k, j) in pose.joints().iter().enumerate() {
            if fit.joint_status[f][k] != JointStatus::Unfitted {
                t.set(
                    landmarks.len() + k,
                    f,
                    sample((*j).into(), Provenance::Filled),
                );
            }
        }
    }
    t
}

fn sample(xyz: [f64; 3], provenance: Provenance) -> Sample3 {
    Sample3 {
        xyz,
        provenance,
        cameras: 0,
        residual: f64::NAN,
    }
}

/// The fit as a C3D (metres; provenance in the residuals) or a TRC (millimetres, as OpenSim
/// expects) file. TRC has no place for provenance: its filled marker samples are left out as
/// gaps (the second value counts them), while the fitted joints are written, their `fit_` names
/// saying what they are.
pub fn to_points_file(fit: &FitDir, kind: PointsFile) -> Result<(Vec<u8>, usize)> {
    let t = tracks(fit);
    if kind != PointsFile::Trc {
        return Ok(write_3d(&t, kind)?);
    }
    let first_joint = t.n_points() - JOINTS.len();
    let (trc, left_out) = trc_of(&t.in_units(LengthUnit::Mm), |p| p >= first_joint);
    Ok((trc::write(&trc).into_bytes(), left_out))
}
