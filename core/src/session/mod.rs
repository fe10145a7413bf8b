//! Session files (TOML): everything about one capture, so that `wingfit run SESSION.toml` runs the
//! whole pipeline. Paths are relative to the session file. Unknown keys and unknown landmark names
//! are errors that give the line.

mod calibration;
mod cameras;

pub use calibration::{
    CalibrationPoint, CalibrationReport, CameraCalibrationReport, calibration_report,
};
pub use cameras::{lens, session_camera_reports, session_cameras, session_reports};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::capture::tracks::LengthUnit;
use crate::error::{Error, Result};
use crate::formats::toml_lines::{line_of, toml_error};
use crate::wing::Side;
use crate::wing::landmark::{LANDMARKS, landmark_key};

/// How the pose is fitted to the markers (`solver = ...` in the session, `--solver` on the command
/// line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Two-bone IK from the joint markers (the study's method, done automatically).
    Analytic,
    /// Weighted least squares over all markers and all frames at once, with smoothness in time:
    /// the more accurate, so the default.
    #[default]
    Lsq,
}

impl Solver {
    /// The name the session and report.json use.
    pub fn as_str(self) -> &'static str {
        match self {
            Solver::Analytic => "analytic",
            Solver::Lsq => "lsq",
        }
    }
}

/// The session file's schema, read by `Session::load` and written by `wingfit synth`: one
/// definition for both. Read, its marker landmarks and `[body] forward` keep their place in the
/// file (`Spanned`) for errors that give the line; written, they are plain values
/// (`SessionFile<String, toml::Value>`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SessionFile<S = Spanned<String>, V = Spanned<toml::Value>> {
    /// Frames per second of the capture.
    pub fps: f64,
    /// The calibration frame's length unit: m, cm or mm.
    pub units: String,
    /// The calibration frame's up axis: +x, -x, +y, -y, +z or -z.
    pub up: String,
    /// The rig file, relative to the session.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig: Option<String>,
    /// Fit the other wing than the rig describes.
    #[serde(default)]
    pub mirror: bool,
    /// The solver; `lsq` when the file does not say.
    #[serde(default)]
    pub solver: Solver,
    /// `[capture]`: where the markers come from.
    pub capture: CaptureTable,
    /// `[calibration]`, if given: the calibration object and each camera's view of it, for the
    /// calibration's diagnostics.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationTable<S>>,
    /// One table per DLT column, in camera order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub camera: Vec<CameraTable>,
    /// `[body]`, if given: the bird's forward axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyTable<V>>,
    /// Capture point name -> rig landmark. Last, so that the written file's tables stay valid
    /// TOML after the plain keys (toml writes tables after values anyway).
    pub markers: BTreeMap<String, S>,
    /// `[wings.left]`, `[wings.right]`: each wing's own capture point -> landmark map, for a
    /// capture with both wings' markers (`[markers]` then holds what both share, the body's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wings: Option<WingsTable<S>>,
}

/// `[wings]`: the markers of each wing of a capture that has both, or of the one it has.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WingsTable<S = Spanned<String>> {
    /// The left wing's capture points -> landmarks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left: Option<BTreeMap<String, S>>,
    /// The right wing's capture points -> landmarks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub right: Option<BTreeMap<String, S>>,
}

/// `[body]`: the bird's forward axis for a wind tunnel or hovering.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodyTable<V = Spanned<toml::Value>> {
    /// An axis (`"+x"`) or a vector `[x, y, z]` of the calibration frame.
    pub forward: V,
}

/// `[calibration]`: the files a `wingfit calibrate` would read, so that a fit can report how well
/// the calibration fits its control points and whether the coefficients in use are its own.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationTable<S = Spanned<String>> {
    /// The calibration object's CSV (`x,y,z` or `name,x,y,z`, in the session's `units`),
    /// relative to the session.
    pub object: S,
    /// One digitised-points CSV (`u,v`, NaN where hidden) per camera, in the DLT file's column
    /// order, relative to the session.
    pub images: Vec<S>,
}

/// One `[[camera]]` table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraTable {
    /// The camera's name, unique in the session.
    pub name: String,
    /// Width and height of its images, pixels; neither may be 0.
    pub image_size: [u32; 2],
    /// Where its image coordinates start (`top-left` or `bottom-left`); top-left when not given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<crate::capture::camera::Origin>,
    /// The coordinate of the first pixel's centre, 0 or 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pixel_center: Option<u8>,
    /// An image sequence pattern or a folder, relative to the session.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub footage: Option<String>,
    /// Footage frame `f + offset` shows capture frame `f`; 0 when not given.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub offset: i64,
    /// An easyWand/Argus lens profile, relative to the session: this camera's line, or the file's
    /// only line. Not together with `calibration`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
    /// An anipose calibration.toml, relative to the session: its table with this camera's name,
    /// else the table in this camera's place. Not together with `profile`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<String>,
}

fn is_zero(v: &i64) -> bool {
    *v == 0
}

/// One camera of the session: what the DLT coefficients do not say.
#[derive(Debug, Clone)]
pub struct CameraSpec {
    /// The camera's name, unique in the session.
    pub name: String,
    /// Width and height of its images, pixels (both at least 1).
    pub image_size: [u32; 2],
    /// The image convention its 2D points and DLT coefficients are in.
    pub convention: crate::capture::camera::ImageConvention,
    /// An image sequence pattern (`footage/side/%05d.png`) or a folder, relative to the session.
    pub footage: Option<PathBuf>,
    /// The footage frame that shows capture frame `f` is `f + offset`: its number in a sequence
    /// pattern, its place (from 0) among a folder's images in name order.
    pub offset: i64,
    /// Its easyWand/Argus lens profile, resolved against the session's folder.
    pub profile: Option<PathBuf>,
    /// Its anipose calibration.toml, resolved against the session's folder. Never set together
    /// with `profile`.
    pub calibration: Option<PathBuf>,
}

/// `[capture]`: the capture's files (relative to the session) and gap filling.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureTable {
    /// DLT coefficient file (11 rows, one column per camera); needed with `xypts`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dlt: Option<String>,
    /// 2D tracks (DLTdv or Argus xypts), pixels: reconstructed with `dlt`. Exactly one of `xypts`
    /// and `xyzpts` is given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xypts: Option<String>,
    /// 3D points in the calibration frame: DLTdv xyzpts (in `units`), a C3D or TRC file (in its
    /// own units, converted to `units`), anipose's 3D CSV, or any CSV with `columns`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xyzpts: Option<String>,
    /// With `xyzpts`: the pattern naming a CSV's coordinate columns, e.g.
    /// `"{name}_rot_xyz_{axis}"` (axis `1..3` or `x..z`); the names are the `[markers]` keys.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub columns: Option<String>,
    /// 2D tracks as DeepLabCut CSVs, one per camera in DLT column order (instead of `xypts`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dlc: Option<Vec<String>>,
    /// With `dlc`: detections below this likelihood become gaps (DeepLabCut's own `pcutoff`
    /// default, 0.6, when not given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub likelihood: Option<f64>,
    /// DLTdv offsets file (rows are master frames); used with `xypts` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offsets: Option<String>,
    /// One easyWand/Argus profile file for all the cameras: each line gives the camera its `cam`
    /// column numbers (from 1) a lens.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
    /// The longest 2D gap filled, frames.
    #[serde(default = "default_max_gap")]
    pub max_gap: usize,
    /// csaps p for the 2D tracks; with it, measured samples are replaced (flagged smoothed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smooth: Option<f64>,
}

fn default_max_gap() -> usize {
    30
}

/// The files a capture's 2D tracks are read from.
#[derive(Debug, Clone)]
pub enum TrackFiles {
    /// One DLTdv or Argus xypts file holding every camera.
    Xypts(PathBuf),
    /// One DeepLabCut CSV per camera, in DLT column order; a detection whose likelihood is below
    /// `likelihood` is a gap (filled and flagged like any other).
    Dlc {
        /// The files, one per camera.
        files: Vec<PathBuf>,
        /// The least likelihood kept, 0..=1.
        likelihood: f64,
    },
}

impl TrackFiles {
    /// The files, for a run's list of inputs.
    pub fn paths(&self) -> Vec<PathBuf> {
        match self {
            TrackFiles::Xypts(p) => vec![p.clone()],
            TrackFiles::Dlc { files, .. } => files.clone(),
        }
    }

    /// How messages name the tracks: the xypts file, or the DeepLabCut files.
    pub fn describe(&self) -> String {
        self.paths()
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// `[calibration]` with its paths resolved against the session's folder (checked to exist when
/// the calibration is run, as the session's other files are).
#[derive(Debug, Clone)]
pub struct CalibrationFiles {
    /// The calibration object's CSV.
    pub object: PathBuf,
    /// One digitised-points CSV per camera, in the DLT file's column order.
    pub images: Vec<PathBuf>,
}

impl CalibrationFiles {
    /// The files, for a run's list of inputs: the object, then the images in camera order.
    pub fn paths(&self) -> Vec<PathBuf> {
        std::iter::once(&self.object)
            .chain(&self.images)
            .cloned()
            .collect()
    }
}

/// Where the capture's 3D markers come from.
#[derive(Debug, Clone)]
pub enum Input {
    /// Reconstruct from 2D tracks first.
    TwoD {
        /// DLT coefficient file, one column per camera.
        dlt: PathBuf,
        /// 2D tracks, pixels, one camera per DLT column.
        tracks: TrackFiles,
        /// DLTdv offsets file, if any.
        offsets: Option<PathBuf>,
        /// `[capture] profile`: one lens profile for all cameras, if any.
        profile: Option<PathBuf>,
    },
    /// Read reconstructed 3D points.
    ThreeD {
        /// The 3D points file (DLTdv xyzpts, C3D, TRC, anipose or named-column CSV).
        xyzpts: PathBuf,
        /// A named-column CSV's pattern (`[capture] columns`).
        columns: Option<String>,
    },
}

/// A session file read and checked (`Session::load`), every path resolved against its folder.
#[derive(Debug, Clone)]
pub struct Session {
    /// The session file itself.
    pub path: PathBuf,
    /// Frames per second, over 0 and at most 1,000,000.
    pub fps: f64,
    /// The calibration frame's length unit.
    pub units: LengthUnit,
    /// The calibration frame's up axis as a unit vector.
    pub up: [f64; 3],
    /// The rig the session names, if it names one (`wingfit run --rig` can give or replace it).
    pub rig: Option<PathBuf>,
    /// Fit the other wing than the rig describes.
    pub mirror: bool,
    /// The session's solver (`wingfit run --solver` can replace it).
    pub solver: Solver,
    /// Where the 3D markers come from.
    pub input: Input,
    /// The longest gap filled, frames: 2D gaps before reconstruction and short gaps in the fit.
    pub max_gap: usize,
    /// csaps p for the 2D tracks; Some replaces measured samples (flagged smoothed).
    pub smooth: Option<f64>,
    /// Capture point name -> rig landmark: the fitted wing's and the body's.
    pub markers: BTreeMap<String, String>,
    /// Capture point name -> the line of its `[markers]` entry, for errors found once the rig is
    /// read.
    pub marker_lines: BTreeMap<String, usize>,
    /// `[wings.left]` and `[wings.right]` as given (each wing's points and their lines): which
    /// wings the capture marks on their own. Empty without `[wings]`; `Session::for_wing` makes
    /// the session of one of them.
    pub wings: BTreeMap<Side, MarkerMap>,
    /// One per DLT column, in order; empty when the session has no `[[camera]]` tables.
    pub cameras: Vec<CameraSpec>,
    /// The bird's forward axis in the calibration frame (`[body] forward`), a unit vector: for a
    /// wind tunnel or hovering, where the direction of travel is noise.
    pub forward: Option<[f64; 3]>,
    /// `[calibration]`: the calibration object and each camera's digitised view of it; only with
    /// a 2D capture, which has cameras to calibrate.
    pub calibration: Option<CalibrationFiles>,
}

/// An axis of the calibration frame (`+x`, `-x`, `+y`, `-y`, `+z`, `-z`; spaces around it
/// allowed) as a unit vector; None for anything else.
pub fn parse_up(s: &str) -> Option<[f64; 3]> {
    let (sign, axis) = match s.trim().as_bytes() {
        [b'+', a] => (1.0, *a),
        [b'-', a] => (-1.0, *a),
        _ => return None,
    };
    let k = match axis {
        b'x' => 0,
        b'y' => 1,
        b'z' => 2,
        _ => return None,
    };
    let mut v = [0.0; 3];
    v[k] = sign;
    Some(v)
}

impl Session {
    /// Reads and checks the session file at `path`. Every relative path in it is resolved against
    /// the file's folder. Err when the file cannot be read, or a parse error naming the file, the
    /// line and the key: bad TOML, an unknown key, an out-of-range value, an unknown or repeated
    /// landmark, a bad `[body] forward`, a bad `[[camera]]` table, or a `[calibration]` that a 3D
    /// capture cannot use or whose image files are fewer than two or not one per DeepLabCut file.
    /// The files themselves are read, and their number checked against the DLT file's columns,
    /// only by `calibration_report`, as every other file of a session is read when it is used.
    pub fn load(path: &Path) -> Result<Session> {
        let text = crate::formats::read_text(path)?;
        let raw: SessionFile = toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        let src = Source {
            path,
            text: &text,
            dir: path.parent().unwrap_or(Path::new(".")),
        };
        let (units, up) = src.frame(&raw)?;
        let c = &raw.capture;
        let input = src.input(c)?;
        let (markers, marker_lines) = src.markers("markers", raw.markers)?;
        let wings = src.wings(raw.wings, &markers, raw.mirror)?;
        let forward = match &raw.body {
            None => None,
            Some(b) => Some(src.forward(b, up, &raw.up)?),
        };
        let cameras = src.cameras(raw.camera)?;
        let calibration = match &raw.calibration {
            None => None,
            Some(t) => Some(src.calibration(t, &input)?),
        };
        Ok(Session {
            cameras,
            calibration,
            path: path.to_owned(),
            fps: raw.fps,
            units,
            up,
            rig: raw.rig.as_deref().map(|p| src.rel(p)),
            mirror: raw.mirror,
            solver: raw.solver,
            input,
            max_gap: c.max_gap,
            smooth: c.smooth,
            markers,
            marker_lines,
            wings,
            forward,
        })
    }

    /// The wings this session fits, the rig's side first when it has it: from `[wings]`, else
    /// the one `mirror` says. `rig_side` is the side the rig describes.
    pub fn fitted_wings(&self, rig_side: Side) -> Vec<Side> {
        if self.wings.is_empty() {
            return vec![if self.mirror {
                rig_side.mirrored()
            } else {
                rig_side
            }];
        }
        let mut v: Vec<Side> = self.wings.keys().copied().collect();
        v.sort_by_key(|&s| s != rig_side);
        v
    }

    /// The session of one wing of a `[wings]` session: `[markers]` with that wing's points, and
    /// `mirror` set when it is not the side the rig describes. Itself without `[wings]`.
    pub fn for_wing(&self, side: Side, rig_side: Side) -> Session {
        let mut s = self.clone();
        if let Some((points, lines)) = self.wings.get(&side) {
            s.markers.extend(points.clone());
            s.marker_lines.extend(lines.clone());
            s.mirror = side != rig_side;
            s.wings.clear();
        }
        s
    }

    /// Errs, naming the session's file, line and entry, when `[markers]` maps a point to a
    /// landmark the rig (read from `rig_path`) does not declare.
    pub fn check_marker_names(&self, rig: &crate::wing::Rig, rig_path: &Path) -> Result<()> {
        let shared = std::iter::once(("markers".to_owned(), &self.markers, &self.marker_lines));
        let wings = self
            .wings
            .iter()
            .map(|(side, (points, lines))| (format!("wings.{}", side.as_str()), points, lines));
        for (table, points, lines) in shared.chain(wings) {
            self.check_names(rig, rig_path, &table, points, lines)?;
        }
        Ok(())
    }

    /// `check_marker_names` of one table (`markers` or `wings.left`, for the key).
    fn check_names(
        &self,
        rig: &crate::wing::Rig,
        rig_path: &Path,
        table: &str,
        points: &BTreeMap<String, String>,
        lines: &BTreeMap<String, usize>,
    ) -> Result<()> {
        for (point, name) in points {
            if !rig.knows(name) {
                return Err(Error::parse(
                    &self.path,
                    lines.get(point).copied(),
                    Some(&format!("{table}.{point}")),
                    format!(
                        "the rig {} declares no landmark `{name}`; it knows: {}",
                        rig_path.display(),
                        rig.landmarks().join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// `[markers]` as read: capture point -> landmark, and capture point -> its line in the file.
pub type MarkerMap = (BTreeMap<String, String>, BTreeMap<String, usize>);

/// A session file being read: its path (for errors and relative paths) and its text (for lines).
struct Source<'a> {
    path: &'a Path,
    text: &'a str,
    /// The session's folder, that its paths are relative to.
    dir: &'a Path,
}

impl Source<'_> {
    /// The first line (1-based) that starts with `key`.
    fn key_line(&self, key: &str) -> Option<usize> {
        self.text
            .lines()
            .position(|l| l.trim_start().starts_with(key))
            .map(|i| i + 1)
    }

    /// A path of the session, resolved against its folder.
    fn rel(&self, p: &str) -> PathBuf {
        self.dir.join(p)
    }

    /// Checks `fps` and reads `units` and `up`.
    fn frame(&self, raw: &SessionFile) -> Result<(LengthUnit, [f64; 3])> {
        let path = self.path;
        if !(raw.fps > 0.0 && raw.fps <= 1e6) {
            return Err(Error::parse(
                path,
                self.key_line("fps"),
                Some("fps"),
                format!(
                    "{}: the capture's rate is over 0 and at most 1,000,000 frames per second",
                    raw.fps
                ),
            ));
        }
        let units = LengthUnit::parse(&raw.units).ok_or_else(|| {
            Error::parse(
                path,
                self.key_line("units"),
                Some("units"),
                format!("`{}`: use m, cm or mm", raw.units),
            )
        })?;
        let up = parse_up(&raw.up).ok_or_else(|| {
            Error::parse(
                path,
                self.key_line("up"),
                Some("up"),
                format!("`{}`: use +x, -x, +y, -y, +z or -z", raw.up),
            )
        })?;
        Ok((units, up))
    }

    /// `[capture]`: 2D tracks with their coefficients, or 3D points, never both.
    fn input(&self, c: &CaptureTable) -> Result<Input> {
        let path = self.path;
        let tracks = match (&c.xypts, &c.dlc) {
            (Some(xy), None) => Some(TrackFiles::Xypts(self.rel(xy))),
            (None, Some(files)) => Some(self.dlc(files, c.likelihood)?),
            (None, None) => None,
            (Some(_), Some(_)) => {
                return Err(Error::parse(
                    path,
                    self.key_line("dlc"),
                    Some("capture.dlc"),
                    "give `xypts` or `dlc`, not both",
                ));
            }
        };
        match (tracks, &c.xyzpts) {
            (Some(tracks), None) => {
                let dlt = c.dlt.as_ref().ok_or_else(|| {
                    Error::parse(
                        path,
                        self.key_line(if c.dlc.is_some() { "dlc" } else { "xypts" }),
                        Some("capture.dlt"),
                        "2D tracks need DLT coefficients (`dlt = ...`) to reconstruct",
                    )
                })?;
                Ok(Input::TwoD {
                    dlt: self.rel(dlt),
                    tracks,
                    offsets: c.offsets.as_deref().map(|p| self.rel(p)),
                    profile: c.profile.as_deref().map(|p| self.rel(p)),
                })
            }
            (None, Some(xyz)) => Ok(Input::ThreeD {
                xyzpts: self.rel(xyz),
                columns: c.columns.clone(),
            }),
            _ => Err(Error::parse(
                path,
                self.key_line("[capture]"),
                Some("capture"),
                "give exactly one of `xypts` or `dlc` (with `dlt`), or `xyzpts`",
            )),
        }
    }

    /// `[capture] dlc` and `likelihood`: two or more files, a likelihood in 0..=1.
    fn dlc(&self, files: &[String], likelihood: Option<f64>) -> Result<TrackFiles> {
        if files.len() < 2 {
            return Err(Error::parse(
                self.path,
                self.key_line("dlc"),
                Some("capture.dlc"),
                "a 3D point needs two or more cameras: give one DeepLabCut CSV per camera",
            ));
        }
        let likelihood = likelihood.unwrap_or(0.6);
        if !(0.0..=1.0).contains(&likelihood) {
            return Err(Error::parse(
                self.path,
                self.key_line("likelihood"),
                Some("capture.likelihood"),
                format!("{likelihood} is not a likelihood (0 to 1)"),
            ));
        }
        Ok(TrackFiles::Dlc {
            files: files.iter().map(|f| self.rel(f)).collect(),
            likelihood,
        })
    }

    /// `[markers]`: every landmark a name, none given to two capture points, with each entry's
    /// line. Which landmarks exist is the rig's, checked when the run loads it
    /// (`Session::check_marker_names`).
    fn markers(&self, table: &str, raw: BTreeMap<String, Spanned<String>>) -> Result<MarkerMap> {
        let path = self.path;
        let mut markers = BTreeMap::new();
        let mut lines = BTreeMap::new();
        for (point, landmark) in raw {
            let line = line_of(self.text, landmark.span().start);
            let name = landmark.into_inner();
            if landmark_key(&name).is_none() {
                return Err(Error::parse(
                    path,
                    Some(line),
                    Some(&format!("{table}.{point}")),
                    format!(
                        "`{name}` is not a landmark's name (lower-case letters, digits and _, from a letter); the study's are {} (a dorsal duplicate ends in _dorsal)",
                        LANDMARKS.join(", ")
                    ),
                ));
            }
            // A dorsal twin (`wrist_dorsal`) is averaged with its ventral marker; the same landmark
            // twice is a mistake in the mapping.
            if let Some((other, _)) = markers.iter().find(|(_, l)| **l == name) {
                return Err(Error::parse(
                    path,
                    Some(line),
                    Some(&format!("{table}.{point}")),
                    format!(
                        "`{name}` is already the landmark of `{other}`; a landmark has one marker (and a `_dorsal` twin)"
                    ),
                ));
            }
            lines.insert(point.clone(), line);
            markers.insert(point, name);
        }
        Ok((markers, lines))
    }

    /// `[wings.left]` and `[wings.right]`, each read as `[markers]` is; a landmark of a wing's
    /// may not also be in `[markers]` (which both wings share), and a capture point is one
    /// wing's. `mirror = true` with `[wings]` is refused: each wing is fitted as the side it is
    /// named for.
    fn wings(
        &self,
        raw: Option<WingsTable>,
        shared: &BTreeMap<String, String>,
        mirror: bool,
    ) -> Result<BTreeMap<Side, MarkerMap>> {
        let mut wings = BTreeMap::new();
        let Some(raw) = raw else {
            return Ok(wings);
        };
        let table_line = |side: Side| table_line(self.text, &format!("wings.{}", side.as_str()));
        if mirror {
            return Err(Error::parse(
                self.path,
                self.key_line("mirror"),
                Some("mirror"),
                "`mirror = true` with [wings]: each wing of [wings] is fitted as the side it is named for; drop `mirror`".to_owned(),
            ));
        }
        for (side, map) in [(Side::Left, raw.left), (Side::Right, raw.right)] {
            let Some(map) = map else { continue };
            let (points, lines) = self.markers(&format!("wings.{}", side.as_str()), map)?;
            for (point, landmark) in &points {
                let at = lines.get(point).copied();
                let key = Some(format!("wings.{}.{point}", side.as_str()));
                if let Some((other, _)) = shared.iter().find(|(_, l)| *l == landmark) {
                    return Err(Error::parse(
                        self.path,
                        at,
                        key.as_deref(),
                        format!(
                            "`{landmark}` is also the landmark of `{other}` in [markers], which both wings share; a wing's own landmark goes in its [wings] table only"
                        ),
                    ));
                }
                if shared.contains_key(point)
                    || wings
                        .values()
                        .any(|(p, _): &MarkerMap| p.contains_key(point))
                {
                    return Err(Error::parse(
                        self.path,
                        at,
                        key.as_deref(),
                        format!(
                            "the capture point `{point}` is already mapped; a point is one wing's marker, or the body's in [markers]"
                        ),
                    ));
                }
            }
            if points.is_empty() {
                return Err(Error::parse(
                    self.path,
                    table_line(side),
                    Some(&format!("wings.{}", side.as_str())),
                    "the table maps no capture point".to_owned(),
                ));
            }
            wings.insert(side, (points, lines));
        }
        Ok(wings)
    }

    /// `[body] forward` as a unit vector: an axis or a vector, horizontal for the `up` axis
    /// (`up_name` as the file wrote it, for the error).
    fn forward(&self, b: &BodyTable, up: [f64; 3], up_name: &str) -> Result<[f64; 3]> {
        let line = line_of(self.text, b.forward.span().start);
        let bad = |msg: String| Error::parse(self.path, Some(line), Some("body.forward"), msg);
        let v = match b.forward.get_ref() {
            toml::Value::String(s) => parse_up(s).ok_or_else(|| {
                bad(format!(
                    "`{s}`: use +x, -x, +y, -y, +z, -z or a vector [x, y, z]"
                ))
            })?,
            toml::Value::Array(a) if a.len() == 3 => {
                let mut v = [0.0; 3];
                for (k, x) in a.iter().enumerate() {
                    v[k] = match x {
                        toml::Value::Float(f) => *f,
                        toml::Value::Integer(i) => *i as f64,
                        _ => return Err(bad(format!("`{x}` is not a number"))),
                    };
                }
                v
            }
            other => {
                return Err(bad(format!(
                    "`{other}`: use +x, -x, +y, -y, +z, -z or a vector [x, y, z]"
                )));
            }
        };
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let horizontal = {
            let d = v[0] * up[0] + v[1] * up[1] + v[2] * up[2];
            let h = [v[0] - d * up[0], v[1] - d * up[1], v[2] - d * up[2]];
            (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt()
        };
        if !(n.is_finite() && n > 0.0) {
            return Err(bad(
                "a forward vector needs a finite, non-zero length".into()
            ));
        }
        if horizontal < 1e-3 * n {
            return Err(bad(format!(
                "forward cannot be the up axis ({up_name}): the bird's forward is horizontal"
            )));
        }
        Ok(v.map(|x| x / n))
    }

    /// `[calibration]`: only with a 2D capture, and one image file per camera as far as the
    /// session's own tracks tell the number (its DeepLabCut files). The `[[camera]]` tables are
    /// not counted here: when they and the images disagree, the DLT file says which is wrong, so
    /// both are checked against its columns when the session is run, and so are the files.
    fn calibration(&self, t: &CalibrationTable, input: &Input) -> Result<CalibrationFiles> {
        let path = self.path;
        let images_line = || table_key_line(self.text, "calibration", "images");
        let tracks = match input {
            Input::TwoD { tracks, .. } => tracks,
            Input::ThreeD { .. } => {
                return Err(Error::parse(
                    path,
                    table_line(self.text, "calibration"),
                    Some("calibration"),
                    "the capture is 3D points (`xyzpts`), so it has no cameras or DLT coefficients to check a calibration against; [calibration] needs a 2D capture (`xypts` or `dlc`, with `dlt`)",
                ));
            }
        };
        let n = t.images.len();
        if n < 2 {
            return Err(Error::parse(
                path,
                images_line(),
                Some("calibration.images"),
                format!(
                    "{n} image file(s): a 2D capture has two or more cameras; give one digitised-points CSV per camera, in the DLT file's column order"
                ),
            ));
        }
        if let TrackFiles::Dlc { files, .. } = tracks
            && files.len() != n
        {
            return Err(Error::parse(
                path,
                images_line(),
                Some("calibration.images"),
                format!(
                    "{n} image files, but the capture has {} DeepLabCut files (`dlc`), one per camera; give one image file per camera, in the DLT file's column order",
                    files.len()
                ),
            ));
        }
        Ok(CalibrationFiles {
            object: self.rel(t.object.get_ref()),
            images: t.images.iter().map(|p| self.rel(p.get_ref())).collect(),
        })
    }

    /// The `[[camera]]` tables, in order.
    fn cameras(&self, raw: Vec<CameraTable>) -> Result<Vec<CameraSpec>> {
        let mut cameras = Vec::with_capacity(raw.len());
        for (i, c) in raw.into_iter().enumerate() {
            let spec = self.camera(i, c, &cameras)?;
            cameras.push(spec);
        }
        Ok(cameras)
    }

    /// The `i`th `[[camera]]` table, checked on its own and against the cameras `before` it.
    fn camera(&self, i: usize, c: CameraTable, before: &[CameraSpec]) -> Result<CameraSpec> {
        let (path, text) = (self.path, self.text);
        let field = |f: &str| format!("camera[{i}].{f}");
        let pixel_center = match c.pixel_center.unwrap_or(0) {
            0 => crate::capture::camera::PixelCenter::Zero,
            1 => crate::capture::camera::PixelCenter::One,
            v => {
                return Err(Error::parse(
                    path,
                    crate::formats::toml_lines::array_table_key_line(
                        text,
                        "camera",
                        i,
                        "pixel_center",
                    ),
                    Some(&field("pixel_center")),
                    format!("{v}: the first pixel's centre is at 0 or at 1"),
                ));
            }
        };
        if c.image_size.contains(&0) {
            return Err(Error::parse(
                path,
                crate::formats::toml_lines::array_table_key_line(text, "camera", i, "image_size"),
                Some(&field("image_size")),
                "an image is at least 1 x 1 pixels",
            ));
        }
        if c.profile.is_some() && c.calibration.is_some() {
            return Err(Error::parse(
                path,
                crate::formats::toml_lines::array_table_key_line(text, "camera", i, "calibration"),
                Some(&field("calibration")),
                "give a lens `profile` or a `calibration`, not both",
            ));
        }
        if before.iter().any(|x: &CameraSpec| x.name == c.name) {
            return Err(Error::parse(
                path,
                crate::formats::toml_lines::array_table_line(text, "camera", i),
                Some(&field("name")),
                format!("`{}`: another camera has this name", c.name),
            ));
        }
        Ok(CameraSpec {
            name: c.name,
            image_size: c.image_size,
            convention: crate::capture::camera::ImageConvention {
                origin: c.origin.unwrap_or_default(),
                pixel_center,
            },
            footage: c.footage.as_deref().map(|p| self.rel(p)),
            offset: c.offset,
            profile: c.profile.as_deref().map(|p| self.rel(p)),
            calibration: c.calibration.as_deref().map(|p| self.rel(p)),
        })
    }
}

/// The line of the `[name]` table's header, or of `name = ...` when the table is written inline.
fn table_line(text: &str, name: &str) -> Option<usize> {
    let head = format!("[{name}]");
    text.lines()
        .position(|l| l.trim() == head)
        .or_else(|| {
            text.lines().position(|l| {
                l.trim_start()
                    .strip_prefix(name)
                    .is_some_and(|r| r.trim_start().starts_with(['=', '.']))
            })
        })
        .map(|i| i + 1)
}

/// The line of `key` in the `[name]` table (or the table's own line when the key is not written
/// on a line of its own there), for errors in fields serde has already parsed.
fn table_key_line(text: &str, name: &str, key: &str) -> Option<usize> {
    Some(crate::formats::toml_lines::key_line_in_table(
        text,
        table_line(text, name)?,
        key,
    ))
}

impl SessionFile<String, toml::Value> {
    /// The session as TOML, after `header` (comment lines, each starting with `#`).
    pub fn to_toml(&self, header: &str) -> Result<String> {
        let body = toml::to_string(self)
            .map_err(|e| Error::invalid(format!("writing a session file: {e}")))?;
        Ok(format!("{header}{body}"))
    }
}
