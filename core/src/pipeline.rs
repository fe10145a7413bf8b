//! The pipeline as a library: 2D tracks and DLT coefficients to 3D markers (`prepare`, what
//! `reconstruct` and `run` share), a session to its fitted wing (`Session::run`), and a fitted
//! run to its bootstrap bands (`Run::bootstrap`, computed by `uncertainty`), writing nothing.
//! What a fit directory holds is rendered here (`Run::fit_dir_files`); writing it atomically,
//! exporting glb/usda and printing are the binary's.
//!
//! Fitting the bundled sample session (`examples/sample/session.toml`, a synthetic two-camera
//! capture of 100 frames):
//!
//! ```
//! use wingfit_core::pipeline::RunOptions;
//! use wingfit_core::progress::Silent;
//! use wingfit_core::session::Session;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sample/session.toml");
//! let session = Session::load(path.as_ref())?;
//! let run = session.run(&RunOptions::default(), &Silent)?;
//! for b in &run.report().bones.bones {
//!     println!("{} {:.1} mm", b.bone.as_str(), b.length_m * 1e3);
//! }
//! # Ok::<(), wingfit_core::Error>(())
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::V3;
use crate::capture::camera::{Camera, ImageConvention};
use crate::capture::gapfill::{FillOptions, SeriesReport, fill_gaps};
use crate::capture::reconstruct::{
    IMAGE_TOLERANCE_PX, OffsetRows, apply_offsets, camera_residuals, outside_images,
};
use crate::capture::spline::Degree;
use crate::capture::tracks::{ProvenanceCounts, Tracks2d, Tracks3d};
use crate::error::{Error, Result};
use crate::formats::{dltdv, fit_dir};
use crate::progress::Progress;
use crate::session::{Input, Session, Solver, TrackFiles};
use crate::uncertainty::{BootstrapOptions, Uncertainty};
use crate::wing::fit::{FitOptions, FitResult, Report, fit};
use crate::wing::markers::Markers;
use crate::wing::rig::{Rig, Side};

/// Where 2D tracks come from and how they are turned into 3D.
pub struct Sources<'a> {
    /// The DLT coefficient file (11 rows, one column per camera).
    pub dlt: &'a Path,
    /// The 2D tracks' files, in the cameras' image convention.
    pub tracks: &'a TrackFiles,
    /// A DLTdv offsets file and how its rows relate to the tracks' rows.
    pub offsets: Option<(&'a Path, OffsetRows)>,
    /// An easyWand/Argus profile giving the cameras their lenses; ignored when `session` has
    /// `[[camera]]` tables (the session's own capture profile then applies).
    pub profile: Option<&'a Path>,
    /// The session, when its `[[camera]]` tables name the cameras, their conventions and lenses.
    pub session: Option<&'a Session>,
    /// The image convention of cameras that no session describes.
    pub convention: ImageConvention,
    /// Gap filling before reconstruction; None fills nothing.
    pub fill: Option<FillOptions>,
    /// The capture's frame rate, stored on the tracks (DLTdv files do not carry it).
    pub fps: Option<f64>,
    /// Digitised points outside a camera's image are an error, not a warning.
    pub strict: bool,
}

/// What gap filling did, for the JSON summaries.
#[derive(Debug, Clone, Serialize)]
pub struct FillSummary {
    /// The options used.
    pub options: FillOptionsJson,
    /// The 2D samples by provenance after filling.
    pub counts: ProvenanceCounts,
    /// Per (point, camera) series, in point then camera order.
    pub series: Vec<SeriesReport>,
}

/// The fill options as the summaries state them.
#[derive(Debug, Clone, Serialize)]
pub struct FillOptionsJson {
    /// `FillOptions::max_gap`, frames.
    pub max_gap: usize,
    /// `FillOptions::degree`.
    pub degree: Degree,
    /// `FillOptions::smooth`: csaps' p, or None for its automatic value per series.
    pub smooth: Option<f64>,
    /// `FillOptions::replace_measured`.
    pub replace_measured: bool,
}

/// Fills the gaps of `tracks` (`gapfill::fill_gaps`) and says what it did.
pub fn fill(
    tracks: &mut Tracks2d,
    opts: &FillOptions,
    progress: &dyn Progress,
) -> Result<FillSummary> {
    let series = fill_gaps(tracks, opts, progress)?;
    Ok(FillSummary {
        options: FillOptionsJson {
            max_gap: opts.max_gap,
            degree: opts.degree,
            smooth: opts.smooth,
            replace_measured: opts.replace_measured,
        },
        counts: tracks.counts(),
        series,
    })
}

/// 2D tracks turned into 3D.
pub struct Prepared {
    /// One per DLT column, with its name, image convention, size and lens when known.
    pub cameras: Vec<Camera>,
    /// The 2D tracks as reconstructed: resampled by the offsets, filled.
    pub tracks: Tracks2d,
    /// The 3D reconstruction, in the calibration frame's units (its `units` field left at
    /// metres for the caller to set).
    pub recon: Tracks3d,
    /// What gap filling did, when it was asked for.
    pub fill: Option<FillSummary>,
    /// What the caller should show the user (points outside an image, say).
    pub warnings: Vec<String>,
}

fn context(e: Error, what: impl std::fmt::Display) -> Error {
    Error::invalid(format!("{what}: {e}"))
}

/// Reads the coefficients and 2D tracks, builds the cameras, checks the points against their
/// images, applies offsets, fills gaps and reconstructs. Err when a file cannot be read, the tracks
/// have fewer than two cameras or another number than the coefficients, a point lies outside its
/// image with `strict` set, or no point is seen by two cameras in any frame.
pub fn prepare(i: &Sources, progress: &dyn Progress) -> Result<Prepared> {
    prepare_keeping(i, |_| (), progress).map(|(p, _)| p)
}

/// `prepare`, also returning what `keep` takes of the 2D tracks as read, offsets applied, before
/// gap filling (the run keeps a copy: what the bootstrap perturbs and the camera residuals are
/// measured against). `prepare` keeps nothing: a copy of a million point-frames costs more than
/// its reading.
fn prepare_keeping<T>(
    i: &Sources,
    keep: impl FnOnce(&Tracks2d) -> T,
    progress: &dyn Progress,
) -> Result<(Prepared, T)> {
    let dlts = dltdv::read_coefficients(i.dlt)?;
    let mut warnings = Vec::new();
    let mut tracks = match i.tracks {
        TrackFiles::Xypts(p) => crate::formats::read_2d(p)?,
        TrackFiles::Dlc { files, likelihood } => {
            let (t, notes) = crate::formats::mocap::read_dlc(files, *likelihood)?;
            warnings.extend(notes);
            t
        }
    };
    let source = i.tracks.describe();
    if let (TrackFiles::Dlc { files, .. }, Some(s)) = (i.tracks, i.session) {
        check_bodyparts(files, &tracks, s)?;
    }
    tracks.fps = i.fps;
    if tracks.n_cameras < 2 {
        return Err(Error::invalid(format!(
            "{}: holds the tracks of {} camera; a 3D point needs two or more cameras that see it",
            source, tracks.n_cameras
        )));
    }
    if dlts.len() != tracks.n_cameras {
        return Err(Error::invalid(format!(
            "{} has {} cameras but {} has coefficients for {}",
            source,
            tracks.n_cameras,
            i.dlt.display(),
            dlts.len()
        )));
    }
    // A session's cameras carry their lenses, the capture's profile included.
    let from_session = i.session.is_some_and(|s| !s.cameras.is_empty());
    let mut cameras: Vec<Camera> = match i.session {
        Some(s) if from_session => crate::session::session_cameras(s, &dlts)?,
        _ => dlts
            .iter()
            .enumerate()
            .map(|(k, d)| {
                let mut c = Camera::new(format!("cam{}", k + 1), *d);
                c.convention = i.convention;
                c
            })
            .collect(),
    };
    if let Some(p) = i.profile.filter(|_| !from_session) {
        crate::capture::apply_profile(&mut cameras, p)?;
    }
    for o in outside_images(&tracks, &cameras) {
        let msg = format!(
            "{}: camera {} has {} of its {} digitised points outside its {}x{} image by more than {} px (the first: {} in frame {} at ({:.1}, {:.1})); are the cameras in the DLT file's order, and its image size right?",
            source,
            o.camera,
            o.outside,
            o.of,
            o.image_size[0],
            o.image_size[1],
            IMAGE_TOLERANCE_PX,
            o.first.0,
            o.first.1,
            o.first.2,
            o.first.3
        );
        if i.strict {
            return Err(Error::invalid(format!("{msg} (--strict)")));
        }
        warnings.push(msg);
    }
    if let Some((o, rows)) = i.offsets {
        let offsets = dltdv::read_offsets(o)?;
        tracks = apply_offsets(&tracks, &offsets, rows)
            .map_err(|e| context(e, format!("applying {}", o.display())))?;
    }
    let read = keep(&tracks);
    let fill = match &i.fill {
        Some(opts) => Some(fill(&mut tracks, opts, progress)?),
        None => None,
    };
    let recon = crate::capture::reconstruct::reconstruct(&cameras, &tracks, progress)?;
    if (0..recon.n_points()).all(|p| recon.series(p).iter().all(|s| !s.is_present())) {
        return Err(Error::invalid(format!(
            "{}: no point is seen by two cameras in any frame, so nothing can be reconstructed in 3D",
            source
        )));
    }
    Ok((
        Prepared {
            cameras,
            tracks,
            recon,
            fill,
            warnings,
        },
        read,
    ))
}

/// Every `[markers]` key is a bodypart of the DeepLabCut files: Err names the files and lists
/// their bodyparts.
fn check_bodyparts(files: &[PathBuf], tracks: &Tracks2d, session: &Session) -> Result<()> {
    let unknown: Vec<&str> = session
        .markers
        .keys()
        .filter(|k| !tracks.point_names.contains(k))
        .map(String::as_str)
        .collect();
    if unknown.is_empty() {
        return Ok(());
    }
    Err(Error::parse(
        &files[0],
        Some(2),
        Some("bodyparts"),
        format!(
            "the session's [markers] (or [wings]) name {} that the DeepLabCut files ({}) do not track; their bodyparts are {}",
            unknown.join(", "),
            files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            tracks.point_names.join(", ")
        ),
    ))
}

/// What `Session::run` may change of what the session says.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// In place of the session's solver.
    pub solver: Option<Solver>,
    /// In place of the session's rig, or where it names none.
    pub rig: Option<PathBuf>,
    /// Digitised points outside a camera's image are an error, not a warning.
    pub strict: bool,
    /// The caller will not bootstrap the run: the 2D tracks as read are not kept for
    /// `Run::bootstrap` (a long take's are tens of MB), which then errs.
    pub no_bootstrap: bool,
}

/// A session fitted: everything a fit directory is made from.
pub struct Run {
    /// The session that was run.
    pub session: Session,
    /// The rig that was fitted (`RunOptions::rig`, else the session's).
    pub rig: Rig,
    /// Where the rig was read from.
    pub rig_path: PathBuf,
    /// The capture's 3D markers by rig landmark, in metres, as the fit read them.
    pub markers: Markers,
    /// The cameras, when the capture was reconstructed here from DLT coefficients.
    pub cameras: Vec<Camera>,
    /// The fit: body frame, bone lengths, per-frame poses, kinematics, feathers and residuals
    /// (metres, calibration frame).
    pub result: FitResult,
    /// What the caller should show the user before the report's own warnings: the capture's
    /// (empty in `other_wing`, which shares the capture).
    pub warnings: Vec<String>,
    /// Per camera (`cameras` order), per frame: the RMS reprojection error in pixels of the
    /// points that camera digitised in that frame (`capture::reconstruct::camera_residuals`, on
    /// the measured samples), None where it digitised no reconstructed point. Empty when the
    /// capture is 3D points.
    pub camera_residuals: Vec<Vec<Option<f64>>>,
    /// The whole-fit bootstrap, when `Run::bootstrap` has been run and its outcome put here:
    /// its bands, or why there are none (a capture of 3D points, say). report.json then has an
    /// `uncertainty` section, the bands or `{"note": ...}`. None after `Session::run`.
    pub uncertainty: Option<std::result::Result<Uncertainty, String>>,
    /// The cameras recalibrated from the session's `[calibration]` files, with the leave-one-out
    /// diagnostic and how the DLT coefficients in use reproject them: report.json's
    /// `calibration`. None without `[calibration]`.
    pub calibration: Option<crate::session::CalibrationReport>,
    /// What a bootstrap draw redoes the capture from; None when the capture is 3D points.
    pub(crate) redraw: Option<Redraw>,
    /// The options the rig was fitted with, for the bootstrap's fits.
    pub(crate) fit_options: FitOptions,
    /// The other wing, fitted on its own, when the session's `[wings]` marks both; its files go
    /// into the fit directory's `OTHER_WING_DIR` folder (`Run::other_wing_dir`).
    pub other_wing: Option<Box<Run>>,
}

/// A file of the fit directory as `each_fit_dir_file` hands it over.
pub enum FitFile<'a> {
    /// A small file, whole.
    Bytes(Vec<u8>),
    /// A table, written by this to the writer it is given.
    Render(&'a (dyn Fn(&mut (dyn std::io::Write + Send)) -> std::io::Result<()> + Sync)),
}

impl FitFile<'_> {
    /// The file's bytes, rendered if it is a table.
    pub fn into_bytes(self) -> Result<Vec<u8>> {
        match self {
            FitFile::Bytes(b) => Ok(b),
            FitFile::Render(f) => {
                let mut b = Vec::new();
                f(&mut b).map_err(|e| Error::invalid(format!("rendering the fit: {e}")))?;
                Ok(b)
            }
        }
    }
}

/// The folder, inside a fit directory, of the other wing's fit directory (`left_wing` or
/// `right_wing`), when the session fitted both wings.
pub fn other_wing_dir(side: crate::wing::Side) -> String {
    format!("{}_wing", side.as_str())
}

/// A session's capture, read and reconstructed once for all its wings (`Session::capture`).
struct Captured {
    /// The 3D points, in the session's units.
    recon: Tracks3d,
    /// The cameras, when the capture was reconstructed from DLT coefficients.
    cameras: Vec<Camera>,
    /// What reading it noticed.
    warnings: Vec<String>,
    /// The 2D tracks as read, when a bootstrap may redo the capture.
    redraw: Option<Redraw>,
    /// `Run::camera_residuals`.
    camera_residuals: Vec<Vec<Option<f64>>>,
}

/// The 2D capture as the run read it, for `Run::bootstrap` to perturb and redo.
pub(crate) struct Redraw {
    /// The 2D tracks as read, offsets applied, before gap filling.
    pub(crate) tracks: Tracks2d,
    /// The gap filling the run did.
    pub(crate) fill: FillOptions,
}

impl Session {
    /// Reconstructs (when the capture is 2D: gaps of up to `max_gap` frames filled first), fits
    /// the rig and returns the fit, writing nothing. Err when the session names no rig (and `opts`
    /// gives none), a file cannot be read, or the capture cannot be reconstructed or fitted; the
    /// message names the session.
    ///
    /// ```
    /// use wingfit_core::pipeline::RunOptions;
    /// use wingfit_core::progress::Silent;
    /// use wingfit_core::session::Session;
    ///
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sample/session.toml");
    /// let run = Session::load(path.as_ref())?.run(&RunOptions::default(), &Silent)?;
    /// let report = run.report();
    /// assert_eq!(report.frames, 100);
    /// assert!(report.fitted_frames > 0);
    /// // The sample's two cameras were used to reconstruct it.
    /// assert_eq!(run.cameras.len(), 2);
    /// # Ok::<(), wingfit_core::Error>(())
    /// ```
    ///
    /// A session with both wings in `[wings]` fits each on its own (`Session::for_wing`): the
    /// rig's side is the returned run, the other its `other_wing`.
    pub fn run(&self, opts: &RunOptions, progress: &dyn Progress) -> Result<Run> {
        let rig_path = opts
            .rig
            .clone()
            .or_else(|| self.rig.clone())
            .ok_or_else(|| {
                Error::invalid(format!(
                    "{}: the session names no `rig`; add one, or give --rig",
                    self.path.display()
                ))
            })?;
        let rig = Rig::load(&rig_path)
            .map_err(|e| context(e, format!("the rig of {}", self.path.display())))?;
        self.check_marker_names(&rig, &rig_path)?;
        // The capture is read, filled and reconstructed once, with every wing's points; each
        // wing is then fitted on its own. The rig's side first (`fitted_wings`, never empty);
        // the other, if any, is its `other_wing`, which is not bootstrapped and keeps no 2D
        // tracks for it.
        let captured = self.with_every_wing().capture(opts, progress)?;
        let calibration = if captured.cameras.is_empty() {
            None
        } else {
            crate::session::calibration_report(self, &captured.cameras, progress)?
        };
        let wings: Vec<(Side, Session)> = self
            .fitted_wings(rig.side)
            .into_iter()
            .map(|w| (w, self.for_wing(w, rig.side)))
            .collect();
        // Errors about the second wing say which it is.
        let of_wing = |k: usize, side: Side, e: Error| match k {
            0 => e,
            _ => context(e, format!("the {} wing", side.as_str())),
        };
        let markers = wings
            .iter()
            .enumerate()
            .map(|(k, (side, s))| {
                let m = Markers::from_tracks(&captured.recon, &s.markers)
                    .map_err(|e| of_wing(k, *side, context(e, self.path.display())))?;
                Ok((m, s.noise_m(&captured.recon, &captured.cameras)))
            })
            .collect::<Result<Vec<_>>>()?;
        let Captured {
            recon,
            cameras,
            warnings,
            mut redraw,
            camera_residuals,
        } = captured;
        // The markers are the reconstruction's points by landmark: the points themselves are
        // not needed again, and a long take's are tens of MB the fits can use.
        drop(recon);
        let mut runs = Vec::new();
        for (k, ((side, wing), (markers, noise_m))) in wings.into_iter().zip(markers).enumerate() {
            let fit_options = FitOptions {
                forward: wing.forward.map(V3::from),
                max_gap: wing.max_gap,
                noise_m,
                ..FitOptions::new(opts.solver.unwrap_or(wing.solver), side)
            };
            let result = fit(
                &rig,
                &markers,
                V3::from(wing.up),
                wing.fps,
                &fit_options,
                progress,
            )
            .map_err(|e| {
                of_wing(
                    k,
                    side,
                    context(e, format!("fitting {}", wing.path.display())),
                )
            })?;
            runs.push(Run {
                session: wing,
                rig: rig.clone(),
                rig_path: rig_path.clone(),
                markers,
                result,
                // The capture's warnings are the capture's, said once: the other wing was fitted
                // from the same capture.
                warnings: if k == 0 { warnings.clone() } else { Vec::new() },
                calibration: calibration.clone(),
                cameras: cameras.clone(),
                camera_residuals: camera_residuals.clone(),
                uncertainty: None,
                redraw: if k == 0 { redraw.take() } else { None },
                fit_options,
                other_wing: None,
            });
        }
        let mut runs = runs.into_iter();
        let mut run = runs.next().expect("fitted_wings is never empty");
        run.other_wing = runs.next().map(Box::new);
        Ok(run)
    }

    /// Itself with every `[wings]` table's points added to `[markers]`: the points the capture
    /// must read and reconstruct (and, from DeepLabCut files, must find).
    fn with_every_wing(&self) -> Session {
        let mut s = self.clone();
        for (points, lines) in self.wings.values() {
            s.markers.extend(points.clone());
            s.marker_lines.extend(lines.clone());
        }
        s
    }

    /// The capture the session's wings are fitted from: its 2D tracks read, gap-filled and
    /// reconstructed with its cameras, or its 3D points read.
    fn capture(&self, opts: &RunOptions, progress: &dyn Progress) -> Result<Captured> {
        let mut captured = match &self.input {
            Input::TwoD {
                dlt,
                tracks,
                offsets,
                profile,
            } => {
                let fill = FillOptions {
                    max_gap: self.max_gap,
                    smooth: self.smooth,
                    replace_measured: self.smooth.is_some(),
                    ..Default::default()
                };
                let (p, read) = prepare_keeping(
                    &Sources {
                        dlt,
                        tracks,
                        offsets: offsets.as_deref().map(|o| (o, OffsetRows::Master)),
                        profile: profile.as_deref(),
                        session: Some(self),
                        convention: Default::default(),
                        fill: Some(fill),
                        fps: Some(self.fps),
                        strict: opts.strict,
                    },
                    Tracks2d::clone,
                    progress,
                )?;
                // Against the clicks, not the splines: the filled and smoothed tracks would
                // measure the spline's fit, not the camera's.
                let camera_residuals = camera_residuals(&p.cameras, &read, &p.recon);
                Captured {
                    recon: p.recon,
                    cameras: p.cameras,
                    warnings: p.warnings,
                    redraw: (!opts.no_bootstrap).then_some(Redraw { tracks: read, fill }),
                    camera_residuals,
                }
            }
            Input::ThreeD { xyzpts, columns } => Captured {
                recon: crate::formats::read_3d(
                    xyzpts,
                    columns.as_deref(),
                    self.units,
                    Some(self.units),
                )?,
                cameras: Vec::new(),
                warnings: Vec::new(),
                redraw: None,
                camera_residuals: Vec::new(),
            },
        };
        captured.recon.units = self.units;
        Ok(captured)
    }

    /// Each landmark's reconstruction noise in metres, for the fit's residual warnings.
    fn noise_m(&self, recon: &Tracks3d, cameras: &[Camera]) -> BTreeMap<&'static str, f64> {
        let mut noise = BTreeMap::new();
        if cameras.is_empty() {
            return noise;
        }
        let scale = recon.units.metres_per_unit();
        for (p, v) in crate::capture::reconstruct::noise(recon, cameras)
            .into_iter()
            .enumerate()
        {
            let landmark = self
                .markers
                .get(&recon.point_names[p])
                .and_then(|l| crate::wing::landmark::landmark_key(l));
            if let (Some(l), true) = (landmark, v.is_finite()) {
                noise.entry(l).or_insert(v * scale);
            }
        }
        noise
    }
}

/// report.json's content: the fit's report, and the bootstrap's bands when the run has them.
/// It dereferences to the fit's `Report`, so that `run.report().fitted_frames` reads as before.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport<'a> {
    /// The fit's report, its fields at the top level of report.json.
    #[serde(flatten)]
    pub fit: Report<'a>,
    /// report.json's `uncertainty` section (`Run::uncertainty`), left out when None.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<UncertaintySection<'a>>,
    /// report.json's `calibration` section (`Run::calibration`), left out when None.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<&'a crate::session::CalibrationReport>,
    /// report.json's `other_wing`: the other wing's fit, when the session fitted both.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other_wing: Option<OtherWing>,
}

/// report.json's `other_wing`: where the other wing's fit directory is and what it fitted.
#[derive(Debug, Clone, Serialize)]
pub struct OtherWing {
    /// `left` or `right`.
    pub side: crate::wing::Side,
    /// Its folder in this fit directory (`left_wing` or `right_wing`), a fit directory of its
    /// own with its report.json.
    pub folder: String,
    /// Its frames fitted.
    pub fitted_frames: usize,
}

/// report.json's `uncertainty`: the bootstrap's bands, or why there are none.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum UncertaintySection<'a> {
    /// The bands.
    Bands(&'a Uncertainty),
    /// Why a bootstrap that was asked for made none.
    Note {
        /// One sentence.
        note: &'a str,
    },
}

impl<'a> std::ops::Deref for RunReport<'a> {
    type Target = Report<'a>;
    fn deref(&self) -> &Report<'a> {
        &self.fit
    }
}

impl Run {
    /// report.json's content.
    pub fn report(&self) -> RunReport<'_> {
        RunReport {
            fit: self.result.report(&self.markers),
            uncertainty: self.uncertainty.as_ref().map(|u| match u {
                Ok(u) => UncertaintySection::Bands(u),
                Err(note) => UncertaintySection::Note { note },
            }),
            calibration: self.calibration.as_ref(),
            other_wing: self.other_wing.as_ref().map(|o| OtherWing {
                side: o.result.side,
                folder: other_wing_dir(o.result.side),
                fitted_frames: o.result.frames.iter().filter(|f| f.pose.is_some()).count(),
            }),
        }
    }

    /// Bootstraps the whole fit (`uncertainty`): `draws` times, every digitised (measured, not
    /// filled) 2D sample of the capture is perturbed by N(0, s) in u and v, s the point's noise
    /// as the reconstruction of the digitised samples measures it (`uncertainty::Noise::Residual`;
    /// DLTdv's s = rmse * sqrt(2) / n, which `bootstrap_with` also offers, is about half the
    /// noise with two cameras), and the take is gap-filled, reconstructed and fitted again with
    /// the run's rig, solver, side, body axis, gap and lengths policy. Draws run in parallel, each
    /// from its own random stream of `seed`, so the result does not depend on the number of
    /// threads. `progress` counts draws (`bootstrap`). Put the result in `uncertainty` for
    /// report.json to carry it.
    ///
    /// A draw whose reconstruction or fit fails is counted in `failed_draws` and left out. Err
    /// when `draws` is 0, when every draw fails, or when the capture is 3D points (there are no
    /// 2D tracks to perturb: a caller may note it and go on).
    ///
    /// ```no_run
    /// use wingfit_core::pipeline::RunOptions;
    /// use wingfit_core::progress::Silent;
    /// use wingfit_core::session::Session;
    ///
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sample/session.toml");
    /// let mut run = Session::load(path.as_ref())?.run(&RunOptions::default(), &Silent)?;
    /// let u = run.bootstrap(200, 1, &Silent)?;
    /// println!("elbow band {:?} deg wide", u.angles.elbow_deg.median_width_deg);
    /// run.uncertainty = Some(Ok(u)); // report.json now has its `uncertainty` section
    /// # Ok::<(), wingfit_core::Error>(())
    /// ```
    pub fn bootstrap(
        &self,
        draws: usize,
        seed: u64,
        progress: &dyn Progress,
    ) -> Result<Uncertainty> {
        let opts = BootstrapOptions {
            draws,
            seed,
            ..Default::default()
        };
        self.bootstrap_with(&opts, progress)
    }

    /// `bootstrap` with its options spelled out, the 2D noise among them
    /// (`uncertainty::Noise`: the residuals' own, or DLTdv's smaller one).
    pub fn bootstrap_with(
        &self,
        opts: &BootstrapOptions,
        progress: &dyn Progress,
    ) -> Result<Uncertainty> {
        let name = self.session.path.display().to_string();
        let Some(redraw) = &self.redraw else {
            return Err(Error::invalid(match self.session.input {
                Input::TwoD { .. } => format!(
                    "{name}: the run was made with `RunOptions::no_bootstrap`, so it kept no 2D tracks to perturb"
                ),
                Input::ThreeD { .. } => format!(
                    "{name}: the capture is 3D points, so there are no 2D tracks to perturb: the bootstrap needs 2D tracks and their DLT coefficients"
                ),
            }));
        };
        let capture = crate::uncertainty::Capture {
            name,
            cameras: &self.cameras,
            tracks: &redraw.tracks,
            fill: &redraw.fill,
            units: self.session.units,
            map: &self.session.markers,
            rig: &self.rig,
            up: V3::from(self.session.up),
            fps: self.session.fps,
            fit: &self.fit_options,
            result: &self.result,
        };
        crate::uncertainty::bootstrap(&capture, opts, progress)
    }

    /// The files the run read: no output of it may replace one.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let s = &self.session;
        let rig_dir = self.rig_path.parent().unwrap_or(Path::new("."));
        let mut v = vec![s.path.clone(), self.rig_path.clone()];
        v.extend(self.rig.meshes.files().map(|f| rig_dir.join(f)));
        match &s.input {
            Input::TwoD {
                dlt,
                tracks,
                offsets,
                profile,
            } => {
                v.push(dlt.clone());
                v.extend(tracks.paths());
                v.extend(
                    [offsets.as_ref(), profile.as_ref()]
                        .into_iter()
                        .flatten()
                        .cloned(),
                );
            }
            Input::ThreeD { xyzpts, .. } => v.push(xyzpts.clone()),
        }
        for c in &s.cameras {
            v.extend(c.profile.iter().chain(&c.calibration).cloned());
        }
        if let Some(c) = &s.calibration {
            v.extend(c.paths());
        }
        if let Some(o) = &self.other_wing {
            v.extend(o.inputs());
        }
        v
    }

    /// This wing's joints, feathers, markers and body as the exporters would read them back from
    /// its fit directory's files (`fit_dir::Tables::of_fit`), the run let go of.
    pub fn into_tables(self) -> fit_dir::Tables {
        let r = self.result;
        fit_dir::Tables::of_fit(&r.frames, &self.rig, r.feathers, self.markers, &r.body)
    }

    /// The fit directory's files (name, bytes), all but wing.glb and wing.usda (the exporters
    /// make them from these) and the manifest (written with them): the CSVs, report.json (with
    /// an `uncertainty` section when `uncertainty` is Some), a copy of the rig and its meshes,
    /// cameras.json when the session's cameras were used, and residuals.csv (each camera's
    /// reprojection error per frame, `fit_dir::write_series`) when the capture was
    /// reconstructed here from 2D tracks.
    pub fn fit_dir_files(&self) -> Result<Vec<(String, Vec<u8>)>> {
        let mut files = Vec::new();
        self.each_fit_dir_file(|name, file| {
            files.push((name, file.into_bytes()?));
            Ok::<(), Error>(())
        })?;
        Ok(files)
    }

    /// `fit_dir_files`, each file passed to `put` in turn, the tables as renderers that write
    /// to the caller's writer: a long take's are hundreds of MB, which a caller writing them to
    /// disk need not hold, and whose writing (and hashing) overlaps their rendering.
    pub fn each_fit_dir_file<E: From<Error>>(
        &self,
        mut put: impl FnMut(String, FitFile) -> std::result::Result<(), E>,
    ) -> std::result::Result<(), E> {
        self.wing_files(&mut put)?;
        if let Some(o) = &self.other_wing {
            let dir = other_wing_dir(o.result.side);
            o.wing_files(&mut |name, file| put(format!("{dir}/{name}"), file))?;
        }
        Ok(())
    }

    /// `each_fit_dir_file` of this wing alone.
    fn wing_files<E: From<Error>>(
        &self,
        put: &mut dyn FnMut(String, FitFile) -> std::result::Result<(), E>,
    ) -> std::result::Result<(), E> {
        let fps = self.session.fps;
        let r = &self.result;
        put(
            "joints.csv".to_owned(),
            FitFile::Render(&|mut w| fit_dir::write_joints(&mut w, fps, &r.frames)),
        )?;
        put(
            "kinematics.csv".into(),
            FitFile::Render(&|mut w| fit_dir::write_kinematics(&mut w, fps, &r.angles)),
        )?;
        put(
            "feathers.csv".into(),
            FitFile::Render(&|mut w| fit_dir::write_feathers(&mut w, fps, &self.rig, &r.feathers)),
        )?;
        put(
            "markers.csv".into(),
            FitFile::Render(&|mut w| fit_dir::write_markers(&mut w, fps, &self.markers)),
        )?;
        put(
            "frozen.csv".into(),
            FitFile::Render(&|mut w| fit_dir::write_frozen(&mut w, fps, &self.markers, &r.body)),
        )?;
        put(
            "body.csv".into(),
            FitFile::Render(&|mut w| fit_dir::write_body(&mut w, fps, r.frames.len(), &r.body)),
        )?;
        put(
            "mesh.csv".into(),
            FitFile::Render(&|mut w| fit_dir::write_mesh(&mut w, fps, &r.mesh)),
        )?;
        if !self.cameras.is_empty() && self.camera_residuals.len() == self.cameras.len() {
            let names: Vec<String> = self
                .cameras
                .iter()
                .map(|c| format!("{}_px", c.name))
                .collect();
            put(
                "residuals.csv".into(),
                FitFile::Render(&|mut w| {
                    fit_dir::write_series(
                        &mut w,
                        fps,
                        r.frames.len(),
                        &names,
                        &self.camera_residuals,
                    )
                }),
            )?;
        }
        let judged: Vec<_> = r
            .marker_residuals
            .iter()
            .filter(|m| !m.series_m.is_empty())
            .collect();
        let names: Vec<String> = judged.iter().map(|m| format!("{}_m", m.landmark)).collect();
        let series: Vec<&[Option<f64>]> = judged.iter().map(|m| m.series_m.as_slice()).collect();
        put(
            "marker_residuals.csv".into(),
            FitFile::Render(&|mut w| {
                fit_dir::write_series(&mut w, fps, r.frames.len(), &names, &series)
            }),
        )?;
        // The rig goes with the fit, so that the fit directory can be exported on its own.
        let read = |p: &Path| {
            std::fs::read(p).map_err(|error| Error::Io {
                path: p.to_owned(),
                error,
            })
        };
        put("rig.toml".into(), FitFile::Bytes(read(&self.rig_path)?))?;
        let rig_dir = self.rig_path.parent().unwrap_or(Path::new("."));
        for f in self.rig.meshes.files() {
            put(f.to_owned(), FitFile::Bytes(read(&rig_dir.join(f))?))?;
        }
        // The session's cameras, for the exporters' camera nodes and prims.
        if !self.session.cameras.is_empty() && !self.cameras.is_empty() {
            let reports =
                crate::session::session_reports(&self.session, &self.cameras).map_err(|e| {
                    context(e, format!("the cameras of {}", self.session.path.display()))
                })?;
            let mut text = serde_json::to_string_pretty(&reports)
                .map_err(|e| Error::invalid(format!("cameras.json: {e}")))?;
            text.push('\n');
            put("cameras.json".into(), FitFile::Bytes(text.into_bytes()))?;
        }
        let mut json = serde_json::to_string_pretty(&self.report())
            .map_err(|e| Error::invalid(format!("report.json: {e}")))?;
        json.push('\n');
        put("report.json".into(), FitFile::Bytes(json.into_bytes()))?;
        Ok(())
    }

    /// Whether the session has `[[camera]]` tables that this run could not use (its capture is
    /// 3D points).
    pub fn cameras_unused(&self) -> bool {
        !self.session.cameras.is_empty() && self.cameras.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

    #[test]
    fn a_run_that_kept_no_tracks_says_so_when_bootstrapped() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/sample/session.toml"
        );
        let opts = RunOptions {
            no_bootstrap: true,
            ..Default::default()
        };
        let run = Session::load(path.as_ref())
            .unwrap()
            .run(&opts, &Silent)
            .unwrap();
        // The camera residuals are measured all the same.
        assert_eq!(run.camera_residuals.len(), 2);
        let e = run.bootstrap(2, 1, &Silent).unwrap_err().to_string();
        assert!(
            e.contains("no_bootstrap") && e.contains("session.toml"),
            "{e}"
        );
    }

    #[test]
    fn residuals_csv_has_each_cameras_reprojection_error_per_frame() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/sample/session.toml"
        );
        let run = Session::load(path.as_ref())
            .unwrap()
            .run(&RunOptions::default(), &Silent)
            .unwrap();
        assert!(run.uncertainty.is_none());
        let files = run.fit_dir_files().unwrap();
        let (_, csv) = files.iter().find(|(n, _)| n == "residuals.csv").unwrap();
        let text = std::str::from_utf8(csv).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("frame,time,side_px,rear_px"));
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 100);
        for c in [2, 3] {
            let mut v: Vec<f64> = rows
                .iter()
                .map(|r| r[c])
                .filter(|x| x.is_finite())
                .collect();
            assert!(v.len() >= 95, "camera column {c}: {} frames", v.len());
            v.sort_by(f64::total_cmp);
            // 0.5 px of noise per coordinate, and a reconstruction smoothed through the clicks:
            // each click is up to sqrt(2) x 0.5 px from where the reconstruction projects.
            let median = v[v.len() / 2];
            assert!(
                (0.3..1.2).contains(&median),
                "camera column {c}: {median} px"
            );
        }
        // The run keeps the same numbers.
        assert_eq!(run.camera_residuals.len(), 2);
        assert_eq!(run.camera_residuals[0][5].unwrap_or(f64::NAN), rows[5][2]);
    }

    #[test]
    fn the_tables_a_run_hands_its_exports_are_those_its_files_read_back_as() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/sample/session.toml"
        );
        let mut session = Session::load(path.as_ref()).unwrap();
        // Gaps longer than the filler takes, so that markers go missing and frames unfitted.
        session.max_gap = 0;
        let mut run = session.run(&RunOptions::default(), &Silent).unwrap();
        // And what the files cannot hold as the fit does: a posed frame whose manus tip is
        // unfitted (NaN in joints.csv, held in the exports), a frame with a NaN feather tip.
        let posed: Vec<usize> = (0..run.result.frames.len())
            .filter(|&f| run.result.frames[f].pose.is_some() && run.result.feathers[f].is_some())
            .collect();
        run.result.frames[posed[3]].status[3] = crate::wing::JointStatus::Unfitted;
        if let Some(t) = run.result.feathers[posed[5]].as_mut() {
            t[2].x = f64::NAN;
        }
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in run.fit_dir_files().unwrap() {
            let p = dir.path().join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, bytes).unwrap();
        }
        let read = |f: &str| dir.path().join(f);
        let (feather_names, feathers) = fit_dir::read_feathers(&read("feathers.csv")).unwrap();
        let from_files = fit_dir::Tables {
            joints: fit_dir::read_joints(&read("joints.csv")).unwrap(),
            feather_names,
            feathers,
            markers: fit_dir::read_markers(&read("markers.csv")).unwrap(),
            body: fit_dir::read_body(&read("body.csv")).unwrap(),
        };
        let unfitted = from_files
            .joints
            .poses
            .iter()
            .filter(|p| p.is_none())
            .count();
        let missing = from_files
            .markers
            .landmarks()
            .map(|l| {
                from_files
                    .markers
                    .series(l)
                    .0
                    .iter()
                    .filter(|p| p.is_none())
                    .count()
            })
            .sum::<usize>();
        assert!(
            unfitted > 0 && missing > 0,
            "{unfitted} frames unfitted, {missing} samples missing"
        );
        let held = from_files.joints.poses[posed[3]].unwrap().manus_tip;
        assert!(held.iter().all(|x| x.is_finite()) && from_files.feathers[posed[5]].is_none());
        assert!(from_files == run.into_tables());
    }
}
