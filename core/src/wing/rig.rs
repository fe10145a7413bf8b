//! Wing rig definitions (TOML): the bone chain shoulder -> elbow -> wrist -> manus tip, the flight
//! feathers and where they insert, the interremigial curve that aims them, and the marker
//! landmarks. The schema is documented in rigs/README.md; lengths are in metres, angles in degrees.
//! A rig describes one wing (`side`); a session flips it to the other side with one flag.

use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};

/// The marker landmarks wingfit knows, spelled exactly so. A dorsal duplicate ends in `_dorsal`.
pub const LANDMARKS: [&str; 11] = [
    "p9_tip", "p9_mid", "p4_tip", "p4_mid", "s2_tip", "manus", "wrist", "elbow", "shoulder", "hip",
    "ankle",
];

/// The landmark a name refers to, with a dorsal duplicate folded onto its ventral twin.
pub fn base_landmark(name: &str) -> Option<&'static str> {
    let base = name.strip_suffix("_dorsal").unwrap_or(name);
    LANDMARKS.iter().copied().find(|l| *l == base)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Right,
    Left,
}

impl Side {
    /// +1 for a right wing, -1 for a left: the sign that turns the body's left axis into the
    /// direction the wing extends (-left for a right wing).
    pub fn lateral_sign(self) -> f64 {
        match self {
            Side::Right => -1.0,
            Side::Left => 1.0,
        }
    }

    pub fn mirrored(self) -> Side {
        match self {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BoneName {
    Humerus,
    Forearm,
    Manus,
}

impl BoneName {
    pub const ALL: [BoneName; 3] = [BoneName::Humerus, BoneName::Forearm, BoneName::Manus];

    pub fn as_str(self) -> &'static str {
        match self {
            BoneName::Humerus => "humerus",
            BoneName::Forearm => "forearm",
            BoneName::Manus => "manus",
        }
    }

    /// The landmarks at the bone's proximal and distal ends.
    pub fn ends(self) -> (&'static str, &'static str) {
        match self {
            BoneName::Humerus => ("shoulder", "elbow"),
            BoneName::Forearm => ("elbow", "wrist"),
            BoneName::Manus => ("wrist", "manus"),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bone {
    /// Metres. With `estimate = true` the fit measures the length from the data and this is only
    /// the nominal value (used by `wingfit synth` and to flag implausible estimates).
    pub length: f64,
    #[serde(default)]
    pub estimate: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bones {
    pub humerus: Bone,
    pub forearm: Bone,
    pub manus: Bone,
}

impl Bones {
    pub fn get(&self, b: BoneName) -> &Bone {
        match b {
            BoneName::Humerus => &self.humerus,
            BoneName::Forearm => &self.forearm,
            BoneName::Manus => &self.manus,
        }
    }
}

/// Joint limits in degrees, [min, max].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Humerus elevation above the horizontal plane.
    pub elevation: [f64; 2],
    /// Humerus protraction: forward of the lateral axis in the horizontal plane.
    pub protraction: [f64; 2],
    /// Elbow angle between humerus and forearm (180 = straight).
    pub elbow: [f64; 2],
    /// Wrist angle between forearm and manus (180 = straight).
    pub wrist: [f64; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feather {
    pub name: String,
    /// Quill to tip, metres.
    pub length: f64,
    /// `manus` for primaries, `forearm` for secondaries.
    pub bone: BoneName,
    /// Insertion, as a fraction of the bone from its proximal joint (0) to its distal end (1).
    pub at: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curve {
    pub degree: usize,
    /// Control landmarks in order; `shoulder_point` is the point near the shoulder.
    pub control: Vec<String>,
    /// Where the point near the shoulder sits relative to the shoulder joint, in the body frame
    /// (x forward along the flight path, y to the bird's left, z up), metres, for a right wing.
    pub shoulder_point: [f64; 3],
    /// The part of the curve, as fractions of its length from the first control point, over which
    /// the feathers' aim targets are spread evenly (first feather at the start).
    pub targets: [f64; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Marker {
    pub landmark: String,
    /// What the marker is glued to: a bone name, `body`, or `feather:<name>`.
    pub on: String,
    /// How far the marker sits off its landmark, towards the ventral side, metres.
    #[serde(default)]
    pub offset: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    pub name: String,
    pub side: Side,
    pub bones: Bones,
    pub limits: Limits,
    /// Distal to proximal: the first feather aims at the start of the curve's target segment.
    pub feathers: Vec<Feather>,
    pub curve: Curve,
    pub markers: Vec<Marker>,
    /// Optional OBJ meshes for the exports, drawn along each element's +Y axis.
    #[serde(default)]
    pub meshes: Meshes,
    /// Where the shoulder sits relative to the body reference (hip marker) in the body frame, for
    /// `wingfit synth`, metres.
    #[serde(default = "default_shoulder_offset")]
    pub shoulder_from_hip: [f64; 3],
}

fn default_shoulder_offset() -> [f64; 3] {
    [0.03, -0.012, 0.01]
}

/// OBJ files, relative to the rig file and inside its folder, each modelled in units of the
/// element's length: +Y from the joint (0) to the tip (1). Without them the exports draw rods.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meshes {
    pub bone: Option<String>,
    pub feather: Option<String>,
}

impl Meshes {
    pub fn files(&self) -> impl Iterator<Item = &str> {
        self.bone.iter().chain(&self.feather).map(String::as_str)
    }
}

/// The point near the shoulder, as a curve control name.
pub const SHOULDER_POINT: &str = "shoulder_point";

impl Rig {
    pub fn load(path: &Path) -> Result<Rig> {
        let text = crate::formats::read_text(path)?;
        let rig: Rig = toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        rig.validate(path)?;
        Ok(rig)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let bad = |field: &str, msg: String| Error::parse(path, None, Some(field), msg);
        for b in BoneName::ALL {
            let l = self.bones.get(b).length;
            if !(l > 0.0 && l < 1.0) {
                return Err(bad(
                    &format!("bones.{}.length", b.as_str()),
                    format!("{l} m is not a plausible bone length"),
                ));
            }
        }
        for (i, f) in self.feathers.iter().enumerate() {
            if !(0.0..2.0).contains(&f.length) || f.length == 0.0 || !(0.0..=1.0).contains(&f.at) {
                return Err(bad(
                    &format!("feathers[{i}]"),
                    format!(
                        "feather `{}` needs 0 < length < 2 m and 0 <= at <= 1",
                        f.name
                    ),
                ));
            }
            if f.bone == BoneName::Humerus {
                return Err(bad(
                    &format!("feathers[{i}].bone"),
                    "flight feathers insert on the forearm or the manus".into(),
                ));
            }
        }
        if self.feathers.is_empty() {
            return Err(bad("feathers", "a rig needs at least one feather".into()));
        }
        let c = &self.curve;
        if c.degree < 1 || c.control.len() <= c.degree {
            return Err(bad(
                "curve",
                format!(
                    "a degree-{} curve needs more than {} control points",
                    c.degree, c.degree
                ),
            ));
        }
        for name in &c.control {
            if name != SHOULDER_POINT && base_landmark(name).is_none() {
                return Err(bad(
                    "curve.control",
                    format!(
                        "unknown landmark `{name}` (known: {}, {SHOULDER_POINT})",
                        LANDMARKS.join(", ")
                    ),
                ));
            }
        }
        if !(0.0 <= c.targets[0] && c.targets[0] < c.targets[1] && c.targets[1] <= 1.0) {
            return Err(bad("curve.targets", "needs 0 <= start < end <= 1".into()));
        }
        for f in self.meshes.files() {
            let p = Path::new(f);
            if p.is_absolute()
                || p.components()
                    .any(|c| matches!(c, std::path::Component::ParentDir))
            {
                return Err(bad(
                    "meshes",
                    format!("`{f}`: a mesh path must be relative and inside the rig's folder"),
                ));
            }
        }
        for (i, m) in self.markers.iter().enumerate() {
            if base_landmark(&m.landmark).is_none() {
                return Err(bad(
                    &format!("markers[{i}].landmark"),
                    format!(
                        "unknown landmark `{}` (known: {})",
                        m.landmark,
                        LANDMARKS.join(", ")
                    ),
                ));
            }
            let ok = m.on == "body"
                || BoneName::ALL.iter().any(|b| b.as_str() == m.on)
                || m.on
                    .strip_prefix("feather:")
                    .is_some_and(|f| self.feathers.iter().any(|x| x.name == f));
            if !ok {
                return Err(bad(
                    &format!("markers[{i}].on"),
                    format!(
                        "`{}` is not a bone, `body` or `feather:<name>` of this rig",
                        m.on
                    ),
                ));
            }
        }
        Ok(())
    }

    pub fn feather(&self, name: &str) -> Option<&Feather> {
        self.feathers.iter().find(|f| f.name == name)
    }
}

/// A TOML error with its line: toml reports a byte span, editors count lines.
pub(crate) fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> Error {
    let line = e.span().map(|s| line_of(text, s.start));
    Error::parse(path, line, None, e.message().trim().to_owned())
}

pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}
