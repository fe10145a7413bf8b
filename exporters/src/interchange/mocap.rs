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

/// How many of the fit's marker samples were filled (a TRC leaves them out).
pub fn filled_markers(fit: &FitDir) -> usize {
    fit.markers
        .landmarks()
        .map(|l| {
            (0..fit.markers.n_frames)
                .filter(|&f| fit.markers.provenance(l, f) == Provenance::Filled)
                .count()
        })
        .sum()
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
/// gaps (the second value counts them, as `filled_markers` does), while the fitted joints are
/// written, their `fit_` names saying what they are.
pub fn to_points_file(fit: &FitDir, kind: PointsFile) -> Result<(Vec<u8>, usize)> {
    let t = tracks(fit);
    if kind != PointsFile::Trc {
        return Ok(write_3d(&t, kind)?);
    }
    let t = t.in_units(LengthUnit::Mm);
    let (mut trc, left_out) = trc_of(&t);
    let first_joint = t.n_points() - JOINTS.len();
    let mut joints_left_out = 0;
    for (f, row) in trc.frames.iter_mut().enumerate() {
        for (p, cell) in row.iter_mut().enumerate().skip(first_joint) {
            let s = t.get(p, f);
            if s.provenance == Provenance::Filled {
                *cell = Some(s.xyz);
                joints_left_out += 1;
            }
        }
    }
    Ok((trc::write(&trc).into_bytes(), left_out - joints_left_out))
}
