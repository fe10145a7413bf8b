//! Session files (TOML): everything about one capture, so that `wingfit run SESSION.toml` runs the
//! whole pipeline. Paths are relative to the session file. Unknown keys and unknown landmark names
//! are errors that give the line.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::capture::tracks::LengthUnit;
use crate::error::{Error, Result};
use crate::wing::rig::{LANDMARKS, base_landmark, line_of, toml_error};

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
    #[serde(default)]
    pub solver: Solver,
    pub capture: CaptureTable,
    /// One table per DLT column, in camera order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub camera: Vec<CameraTable>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyTable<V>>,
    /// Capture point name -> rig landmark. Last, so that the written file's tables stay valid
    /// TOML after the plain keys (toml writes tables after values anyway).
    pub markers: BTreeMap<String, S>,
}

/// `[body]`: the bird's forward axis for a wind tunnel or hovering.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodyTable<V = Spanned<toml::Value>> {
    /// An axis (`"+x"`) or a vector `[x, y, z]` of the calibration frame.
    pub forward: V,
}

/// One `[[camera]]` table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraTable {
    pub name: String,
    pub image_size: [u32; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<crate::capture::camera::Origin>,
    /// The coordinate of the first pixel's centre, 0 or 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pixel_center: Option<u8>,
    /// An image sequence pattern or a folder, relative to the session.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub footage: Option<String>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub offset: i64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<String>,
}

fn is_zero(v: &i64) -> bool {
    *v == 0
}

/// One camera of the session: what the DLT coefficients do not say.
#[derive(Debug, Clone)]
pub struct CameraSpec {
    pub name: String,
    pub image_size: [u32; 2],
    pub convention: crate::capture::camera::ImageConvention,
    /// An image sequence pattern (`footage/side/%05d.png`) or a folder, relative to the session.
    pub footage: Option<PathBuf>,
    /// The footage frame that shows capture frame `f` is `f + offset`: its number in a sequence
    /// pattern, its place (from 0) among a folder's images in name order.
    pub offset: i64,
    pub profile: Option<PathBuf>,
    pub calibration: Option<PathBuf>,
}

/// `[capture]`: the capture's files (relative to the session) and gap filling.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureTable {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dlt: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xypts: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xyzpts: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offsets: Option<String>,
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

/// Where the capture's 3D markers come from.
#[derive(Debug, Clone)]
pub enum Input {
    /// Reconstruct from 2D tracks first.
    TwoD {
        dlt: PathBuf,
        xypts: PathBuf,
        offsets: Option<PathBuf>,
        profile: Option<PathBuf>,
    },
    ThreeD {
        xyzpts: PathBuf,
    },
}

#[derive(Debug, Clone)]
pub struct Session {
    pub path: PathBuf,
    pub fps: f64,
    pub units: LengthUnit,
    /// The calibration frame's up axis as a unit vector.
    pub up: [f64; 3],
    /// The rig the session names, if it names one (`wingfit run --rig` can give or replace it).
    pub rig: Option<PathBuf>,
    pub mirror: bool,
    pub solver: Solver,
    pub input: Input,
    pub max_gap: usize,
    pub smooth: Option<f64>,
    /// Capture point name -> rig landmark.
    pub markers: BTreeMap<String, String>,
    pub cameras: Vec<CameraSpec>,
    /// The bird's forward axis in the calibration frame (`[body] forward`), a unit vector: for a
    /// wind tunnel or hovering, where the direction of travel is noise.
    pub forward: Option<[f64; 3]>,
}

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
    pub fn load(path: &Path) -> Result<Session> {
        let text = crate::formats::read_text(path)?;
        let raw: SessionFile = toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        let key_line = |key: &str| {
            text.lines()
                .position(|l| l.trim_start().starts_with(key))
                .map(|i| i + 1)
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        let rel = |p: &str| dir.join(p);
        if !(raw.fps > 0.0 && raw.fps <= 1e6) {
            return Err(Error::parse(
                path,
                key_line("fps"),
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
                key_line("units"),
                Some("units"),
                format!("`{}`: use m, cm or mm", raw.units),
            )
        })?;
        let up = parse_up(&raw.up).ok_or_else(|| {
            Error::parse(
                path,
                key_line("up"),
                Some("up"),
                format!("`{}`: use +x, -x, +y, -y, +z or -z", raw.up),
            )
        })?;
        let c = &raw.capture;
        let input = match (&c.xypts, &c.xyzpts) {
            (Some(xy), None) => {
                let dlt = c.dlt.as_ref().ok_or_else(|| {
                    Error::parse(
                        path,
                        key_line("xypts"),
                        Some("capture.dlt"),
                        "2D tracks need DLT coefficients (`dlt = ...`) to reconstruct",
                    )
                })?;
                Input::TwoD {
                    dlt: rel(dlt),
                    xypts: rel(xy),
                    offsets: c.offsets.as_deref().map(rel),
                    profile: c.profile.as_deref().map(rel),
                }
            }
            (None, Some(xyz)) => Input::ThreeD { xyzpts: rel(xyz) },
            _ => {
                return Err(Error::parse(
                    path,
                    key_line("[capture]"),
                    Some("capture"),
                    "give exactly one of `xypts` (with `dlt`) or `xyzpts`",
                ));
            }
        };
        let mut markers = BTreeMap::new();
        for (point, landmark) in raw.markers {
            let line = line_of(&text, landmark.span().start);
            let name = landmark.into_inner();
            if base_landmark(&name).is_none() {
                return Err(Error::parse(
                    path,
                    Some(line),
                    Some(&format!("markers.{point}")),
                    format!(
                        "unknown landmark `{name}`; known: {} (a dorsal duplicate ends in _dorsal)",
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
                    Some(&format!("markers.{point}")),
                    format!(
                        "`{name}` is already the landmark of `{other}`; a landmark has one marker (and a `_dorsal` twin)"
                    ),
                ));
            }
            markers.insert(point, name);
        }
        let forward = match &raw.body {
            None => None,
            Some(b) => {
                let line = line_of(&text, b.forward.span().start);
                let bad = |msg: String| Error::parse(path, Some(line), Some("body.forward"), msg);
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
                        "forward cannot be the up axis ({}): the bird's forward is horizontal",
                        raw.up
                    )));
                }
                Some(v.map(|x| x / n))
            }
        };
        let mut cameras = Vec::with_capacity(raw.camera.len());
        for (i, c) in raw.camera.into_iter().enumerate() {
            let field = |f: &str| format!("camera[{i}].{f}");
            let pixel_center = match c.pixel_center.unwrap_or(0) {
                0 => crate::capture::camera::PixelCenter::Zero,
                1 => crate::capture::camera::PixelCenter::One,
                v => {
                    return Err(Error::parse(
                        path,
                        crate::wing::rig::array_table_key_line(&text, "camera", i, "pixel_center"),
                        Some(&field("pixel_center")),
                        format!("{v}: the first pixel's centre is at 0 or at 1"),
                    ));
                }
            };
            if c.image_size.contains(&0) {
                return Err(Error::parse(
                    path,
                    crate::wing::rig::array_table_key_line(&text, "camera", i, "image_size"),
                    Some(&field("image_size")),
                    "an image is at least 1 x 1 pixels",
                ));
            }
            if c.profile.is_some() && c.calibration.is_some() {
                return Err(Error::parse(
                    path,
                    crate::wing::rig::array_table_key_line(&text, "camera", i, "calibration"),
                    Some(&field("calibration")),
                    "give a lens `profile` or a `calibration`, not both",
                ));
            }
            if cameras.iter().any(|x: &CameraSpec| x.name == c.name) {
                return Err(Error::parse(
                    path,
                    crate::wing::rig::array_table_line(&text, "camera", i),
                    Some(&field("name")),
                    format!("`{}`: another camera has this name", c.name),
                ));
            }
            cameras.push(CameraSpec {
                name: c.name,
                image_size: c.image_size,
                convention: crate::capture::camera::ImageConvention {
                    origin: c.origin.unwrap_or_default(),
                    pixel_center,
                },
                footage: c.footage.as_deref().map(rel),
                offset: c.offset,
                profile: c.profile.as_deref().map(rel),
                calibration: c.calibration.as_deref().map(rel),
            });
        }
        Ok(Session {
            cameras,
            path: path.to_owned(),
            fps: raw.fps,
            units,
            up,
            rig: raw.rig.as_deref().map(rel),
            mirror: raw.mirror,
            solver: raw.solver,
            input,
            max_gap: c.max_gap,
            smooth: c.smooth,
            markers,
            forward,
        })
    }
}

impl SessionFile<String, toml::Value> {
    /// The session as TOML, after `header` (comment lines, each starting with `#`).
    pub fn to_toml(&self, header: &str) -> Result<String> {
        let body = toml::to_string(self)
            .map_err(|e| Error::invalid(format!("writing a session file: {e}")))?;
        Ok(format!("{header}{body}"))
    }
}
