//! A fit directory read back: what the exporters need of `wingfit run`'s outputs.
//! It owns checking that the files agree; the CSVs, the report and the rig are parsed by
//! wingfit-core (`formats::fit_dir`, `Rig::load`). It writes nothing and imports neither
//! `interchange` nor `raster`.

use std::path::{Path, PathBuf};

use wingfit_core::V3;
use wingfit_core::formats::fit_dir;
use wingfit_core::wing::Markers;
use wingfit_core::wing::{JOINTS, JointStatus, Pose};
use wingfit_core::wing::{Rig, Side};

use crate::{Error, Result};

/// Runs of frames with one status: (first frame, last frame, status).
pub type StatusRuns = Vec<(usize, usize, &'static str)>;

/// A fit directory's contents, as the exporters use them. Frames are indexed as in joints.csv
/// (from 0); positions are in metres on the capture's axes (the calibration frame).
pub struct FitDir {
    /// The directory it was read from.
    pub path: PathBuf,
    /// The capture rate, frames per second.
    pub fps: f64,
    /// The solver that made the fit (`analytic` or `lsq`), as report.json says.
    pub solver: String,
    /// Which wing was fitted: it sets which side of the arm's plane is dorsal.
    pub side: Side,
    /// The rig the fit used (the directory's copy, rig.toml), its feathers as long as the fit
    /// made them (report.json's `feather_lengths`).
    pub rig: Rig,
    /// The arm's joints per frame; None where the shoulder, elbow and wrist were not all placed.
    /// An unfitted manus tip in a posed frame is held (see `joint_status`).
    pub joints: Vec<Option<Pose>>,
    /// Per frame and joint (`pose::JOINTS` order): fitted from markers, carried, or unfitted.
    pub joint_status: Vec<[JointStatus; 4]>,
    /// The feathers of feathers.csv in its column order, which is the rig's.
    pub feather_names: Vec<String>,
    /// Each feather's fitted tip per frame, in `feather_names` order; None where the feathers
    /// were not fitted.
    pub feathers: Vec<Option<Vec<V3>>>,
    /// The 3D markers (measured, smoothed or filled, with their provenance), from markers.csv.
    pub markers: Markers,
    /// The body per frame (body.csv): its moving reference and axes, every frame of the take.
    pub body: Vec<wingfit_core::wing::BodyPose>,
    /// Wingbeat cycles from report.json: (start frame, end frame).
    pub cycles: Vec<(usize, usize)>,
    /// The rig's bone and feather meshes, if it names any.
    pub meshes: crate::scene::mesh::MeshSet,
    /// The session's calibrated cameras (cameras.json), when it had `[[camera]]` tables.
    pub cameras: Vec<wingfit_core::capture::CameraReport>,
    /// The other wing, fitted on its own (its folder, report.json's `other_wing`), when the
    /// session marked both wings.
    pub other_wing: Option<Box<FitDir>>,
}

const FILES: [&str; 6] = [
    "report.json",
    "rig.toml",
    "joints.csv",
    "feathers.csv",
    "markers.csv",
    "body.csv",
];

impl FitDir {
    /// The files of a fit directory that reading it reads: what a command that reads the
    /// directory must not write over.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = FILES.iter().map(|f| self.path.join(f)).collect();
        v.push(self.path.join("cameras.json"));
        v.extend(self.rig.meshes.files().map(|f| self.path.join(f)));
        if let Some(o) = &self.other_wing {
            v.extend(o.inputs());
        }
        v
    }

    /// Reads a fit directory after checking it against its manifest: a directory that an
    /// interrupted or concurrent run left mixed is refused, naming the file that differs.
    pub fn load(dir: &Path) -> Result<FitDir> {
        // What this reads is hashed; the exports beside it (wing.glb, wing.usda, report.html)
        // are checked for their size only.
        wingfit_core::formats::manifest::verify_fit_dir(dir, |name| {
            !matches!(name, "wing.glb" | "wing.usda" | "report.html")
        })?;
        FitDir::read(dir)
    }

    /// Reads a fit directory without its manifest (`wingfit run` reads back what it has just
    /// written, before the manifest exists). Err names the file that is missing, unreadable or
    /// inconsistent with the others.
    pub fn read(dir: &Path) -> Result<FitDir> {
        FitDir::read_with(dir, None)
    }

    /// `read`, with this wing's joints, feathers, markers and body given (`Tables::of_fit`, what
    /// `read` would read from the files of those values) rather than read: a run hands its exports
    /// the fit in memory, not the hundreds of MB of a long take's tables read back. The other
    /// wing, the rig, report.json and the cameras are read from the directory as by `read`.
    pub fn read_with(dir: &Path, tables: Option<fit_dir::Tables>) -> Result<FitDir> {
        check_complete(dir)?;
        let (head, side) = fit_dir::read_report_head(&dir.join("report.json"))?;
        let fps = head.fps;
        let solver = head.solver.as_str().to_owned();
        let cycles = head
            .wingbeats
            .cycles
            .iter()
            .map(|c| (c.start_frame, c.end_frame))
            .collect();
        let mut rig = Rig::load(&dir.join("rig.toml"))?;
        // The feathers as long as the fit made them (report.json), not as the rig gives them:
        // the exports draw a feather that was never fitted at this length.
        for f in &mut rig.feathers {
            if let Some(h) = head.feather_lengths.iter().find(|h| h.feather == f.name)
                && h.used_m > 0.0
                && h.used_m.is_finite()
            {
                f.length = h.used_m;
            }
        }
        let meshes = crate::scene::mesh::MeshSet::load(dir, &rig.meshes)?;
        let cameras = read_cameras(dir)?;
        let fit_dir::Tables {
            joints:
                fit_dir::Joints {
                    poses: joints,
                    status: joint_status,
                },
            feather_names,
            feathers,
            markers,
            body,
        } = match tables {
            Some(t) => t,
            None => {
                let (feather_names, feathers) = fit_dir::read_feathers(&dir.join("feathers.csv"))?;
                fit_dir::Tables {
                    joints: fit_dir::read_joints(&dir.join("joints.csv"))?,
                    feather_names,
                    feathers,
                    markers: fit_dir::read_markers(&dir.join("markers.csv"))?,
                    body: fit_dir::read_body(&dir.join("body.csv"))?,
                }
            }
        };
        let other_wing = match &head.other_wing {
            None => None,
            Some(o) => {
                let want = wingfit_core::pipeline::other_wing_dir(side.mirrored());
                let bad = |message: String| Error::Input {
                    path: dir.join("report.json"),
                    message,
                };
                if o.folder != want {
                    return Err(bad(format!(
                        "`other_wing.folder` is `{}`: the other wing of a {} wing is in `{want}`",
                        o.folder,
                        side.as_str()
                    )));
                }
                let other = FitDir::read(&dir.join(&want))?;
                if other.side == side || other.joints.len() != joints.len() || other.fps != fps {
                    return Err(bad(format!(
                        "`{want}` is not this take's other wing: its side, frames or rate differ"
                    )));
                }
                Some(Box::new(other))
            }
        };
        let fit = FitDir {
            path: dir.to_owned(),
            fps,
            solver,
            side,
            rig,
            joints,
            joint_status,
            feather_names,
            feathers,
            markers,
            body,
            cycles,
            meshes,
            cameras,
            other_wing,
        };
        fit.check_consistent()?;
        Ok(fit)
    }

    /// Err unless joints.csv, feathers.csv and markers.csv have as many frames, and feathers.csv
    /// has the feathers of rig.toml in its order.
    fn check_consistent(&self) -> Result<()> {
        let dir = &self.path;
        let n = self.joints.len();
        if self.feathers.len() != n || self.markers.n_frames != n || self.body.len() != n {
            return Err(Error::Input {
                path: dir.to_owned(),
                message: format!(
                    "joints.csv has {n} frames, feathers.csv {}, markers.csv {}, body.csv {}",
                    self.feathers.len(),
                    self.markers.n_frames,
                    self.body.len()
                ),
            });
        }
        if self.feather_names.len() != self.rig.feathers.len()
            || self
                .feather_names
                .iter()
                .zip(&self.rig.feathers)
                .any(|(a, b)| *a != b.name)
        {
            return Err(Error::Input {
                path: dir.join("feathers.csv"),
                message: "its feathers are not those of rig.toml".into(),
            });
        }
        Ok(())
    }

    /// Each joint's status over the take, as runs of frames that cover every frame: per joint
    /// (`pose::JOINTS` order, with its joints.csv name), [first, last, status] with the status
    /// `fitted`, `carried` or `unfitted`, the markers' provenance runs' encoding.
    pub fn joint_status_runs(&self) -> Vec<(&'static str, StatusRuns)> {
        JOINTS
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let status = self.joint_status.iter().map(|st| st[k].as_str());
                (*name, super::frame_runs(status.enumerate()))
            })
            .collect()
    }
}

/// Err naming the files a fit directory must have and `dir` has not.
fn check_complete(dir: &Path) -> Result<()> {
    let missing: Vec<&str> = FILES
        .iter()
        .copied()
        .filter(|f| !dir.join(f).is_file())
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    Err(Error::Input {
        path: dir.to_owned(),
        message: format!(
            "not a complete fit directory: no {} (make one with `wingfit run SESSION --out DIR`)",
            missing.join(", ")
        ),
    })
}

/// The session's cameras from cameras.json, or none when the directory has no such file.
fn read_cameras(dir: &Path) -> Result<Vec<wingfit_core::capture::CameraReport>> {
    let cp = dir.join("cameras.json");
    if !cp.is_file() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&cp).map_err(|e| Error::Input {
        path: cp.clone(),
        message: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| Error::Input {
        path: cp.clone(),
        message: format!("not a cameras file: {e}"),
    })
}
