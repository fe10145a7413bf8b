//! Wing rig definitions (TOML): the bone chain shoulder -> elbow -> wrist -> manus tip, the flight
//! feathers and where they insert, the interremigial curve that aims them, and the marker
//! landmarks. The schema is documented in rigs/README.md; lengths are in metres, angles in degrees.
//! A rig describes one wing (`side`); a session flips it to the other side with one flag.
//! It owns the schema and its checks, and reads its file through `formats`; of `wing` it imports
//! only the landmark names, so that every part can read a rig.

use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::formats::toml_lines::{array_table_line, toml_error};
use crate::wing::landmark::{ELBOW, LANDMARKS, MANUS, SHOULDER, WRIST, landmark_key};

/// Which wing: the bird's right or left (`right` / `left` in TOML and report.json).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The bird's right wing: it extends along the body's -left axis.
    Right,
    /// The bird's left wing: it extends along the body's left axis.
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

    /// `right` or `left`, as TOML and report.json spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }

    /// The other side.
    pub fn mirrored(self) -> Side {
        match self {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        }
    }
}

/// A bone of the wing's chain, proximal to distal (lowercase in TOML and report.json).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BoneName {
    /// Shoulder to elbow.
    Humerus,
    /// Elbow to wrist (radius and ulna).
    Forearm,
    /// Wrist to manus tip.
    Manus,
}

impl BoneName {
    /// Every bone, proximal to distal: the order of `[f64; 3]` bone lengths throughout the fit.
    pub const ALL: [BoneName; 3] = [BoneName::Humerus, BoneName::Forearm, BoneName::Manus];

    /// The bone's name as the rig file and report.json spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            BoneName::Humerus => "humerus",
            BoneName::Forearm => "forearm",
            BoneName::Manus => MANUS,
        }
    }

    /// The landmarks at the bone's proximal and distal ends.
    pub fn ends(self) -> (&'static str, &'static str) {
        match self {
            BoneName::Humerus => (SHOULDER, ELBOW),
            BoneName::Forearm => (ELBOW, WRIST),
            BoneName::Manus => (WRIST, MANUS),
        }
    }
}

/// One bone of the rig (`[bones.<name>]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bone {
    /// Metres. With `estimate = true` the fit measures the length from the data and this is only
    /// the nominal value (used by `wingfit synth` and to flag implausible estimates).
    pub length: f64,
    /// Measure the length from the data (the median joint-marker distance) instead of using
    /// `length`; false when absent.
    #[serde(default)]
    pub estimate: bool,
}

/// The rig's three bones (`[bones]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bones {
    /// `[bones.humerus]`: shoulder to elbow.
    pub humerus: Bone,
    /// `[bones.forearm]`: elbow to wrist.
    pub forearm: Bone,
    /// `[bones.manus]`: wrist to manus tip.
    pub manus: Bone,
}

impl Bones {
    /// The bone by name.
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

/// A flight feather (`[[feathers]]`): a rod of fixed length from its insertion on a bone.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feather {
    /// Its name, unique in the rig: markers refer to it as `feather:<name>`.
    pub name: String,
    /// Quill to tip, metres.
    pub length: f64,
    /// `manus` for primaries, `forearm` for secondaries.
    pub bone: BoneName,
    /// Insertion, as a fraction of the bone from its proximal joint (0) to its distal end (1).
    pub at: f64,
}

/// How the interremigial curve is built and the feathers aimed along it (`curve.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CurveKind {
    /// Through every control landmark.
    Interpolating,
    /// The study's control-point curve, with each marked feather aimed at its own marker and the
    /// feathers between spread along the curve between the points nearest those markers: the
    /// default, as smooth as the study's and with marked feathers where their markers are (an
    /// interpolating curve bends more as its markers move, and put the sample's fitted wing
    /// further from its footage).
    #[default]
    Anchored,
    /// The study's: targets spread evenly along the control-point curve.
    Control,
}

/// The interremigial curve that aims the feathers (`[curve]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curve {
    /// `anchored` (the default): the study's Maya curve, with the landmarks as control points (it
    /// passes through the first and last only), and each marked feather aimed at its own marker;
    /// `interpolating`: a curve through every control landmark, marked feathers likewise;
    /// `control`: the study's curve with the targets spread evenly, marked or not.
    #[serde(default)]
    pub kind: CurveKind,
    /// The NURBS degree, at least 1 and less than the number of control landmarks.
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

/// A marker on the bird (`[[markers]]`): which landmark it is and what it is glued to.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Marker {
    /// One of `LANDMARKS`, or a name of the rig's own (lower-case letters, digits and `_`) that
    /// this declares; ending in `_dorsal` for a dorsal duplicate. A feather's tip marker ends in
    /// `_tip`, a mid-vane one in `_mid`.
    pub landmark: String,
    /// What the marker is glued to: a bone name, `body`, or `feather:<name>`.
    pub on: String,
    /// The marker's nominal place off the point it rides on, metres: a number is a distance towards
    /// the ventral side; `[x, y, z]` is in the bone's frame (x along the bone from its proximal
    /// joint, y towards the leading edge, z dorsal) or, on `body`, in the body axes (forward, left,
    /// up), for a right wing (mirrored for a left one). The fit estimates each joint marker's
    /// constant offset from the data, regularised towards this.
    #[serde(default)]
    pub offset: Offset,
    /// How sure the rig is of `offset`: the SD of each of its components, metres (the fit's
    /// default, 1 mm, when absent).
    #[serde(default)]
    pub offset_sd: Option<f64>,
    /// Where along its bone the point it rides on is, as a fraction from the proximal joint (0) to
    /// the distal one (1). Defaults to the landmark's joint: `elbow` on the humerus 1, on the
    /// forearm 0; `wrist` on the forearm 1, on the manus 0; `manus` on the manus 1; `shoulder` on
    /// the humerus 0.
    #[serde(default)]
    pub at: Option<f64>,
}

/// A marker's nominal offset: see `Marker::offset`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(untagged)]
pub enum Offset {
    /// A distance towards the ventral side, metres (negative: dorsal).
    Ventral(f64),
    /// `[x, y, z]` in the bone's frame or the body axes, right wing, metres.
    Vector([f64; 3]),
}

impl Default for Offset {
    fn default() -> Self {
        Offset::Ventral(0.0)
    }
}

impl Offset {
    /// In the bone's (or body's) frame of a right wing, metres.
    pub fn vector(self) -> crate::V3 {
        match self {
            Offset::Ventral(d) => crate::V3::new(0.0, 0.0, -d),
            Offset::Vector(v) => crate::V3::from(v),
        }
    }
}

/// What a joint marker rides on, resolved from the rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placement {
    /// On the body, off the shoulder joint (a shoulder marker).
    Body,
    /// On a bone, at a fraction from its proximal joint.
    Bone(BoneName, f64),
}

impl Marker {
    /// Where a marker on a bone or the body rides; None for feather markers and body markers that
    /// are not the shoulder (the hip and ankle place the body, not the wing).
    pub fn placement(&self) -> Option<Placement> {
        let l = landmark_key(&self.landmark)?;
        if self.on == "body" {
            return (l == SHOULDER).then_some(Placement::Body);
        }
        let bone = BoneName::ALL.into_iter().find(|b| b.as_str() == self.on)?;
        let at = self.at.or(match (l, bone) {
            (ELBOW, BoneName::Humerus) | (WRIST, BoneName::Forearm) => Some(1.0),
            (MANUS, BoneName::Manus) => Some(1.0),
            (ELBOW, BoneName::Forearm)
            | (WRIST, BoneName::Manus)
            | (SHOULDER, BoneName::Humerus) => Some(0.0),
            _ => None,
        })?;
        Some(Placement::Bone(bone, at))
    }
}

/// A wing rig as read from its TOML file: see rigs/README.md for the schema. Geometry is metres,
/// angles degrees. Build it with `Rig::load`, which also validates it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// Free text.
    pub name: String,
    /// The wing the geometry describes; a session's `mirror = true` fits the other one.
    pub side: Side,
    /// Nominal bone lengths, and which to measure from the data.
    pub bones: Bones,
    /// Joint limits, degrees.
    pub limits: Limits,
    /// Distal to proximal: the first feather aims at the start of the curve's target segment.
    pub feathers: Vec<Feather>,
    /// The interremigial curve that aims the feathers.
    pub curve: Curve,
    /// The markers, in file order (errors and lsq's offsets refer to them by that index).
    pub markers: Vec<Marker>,
    /// Optional OBJ meshes for the exports: the bones and feathers along each element's +Y
    /// axis, the full bird's body in the body's axes.
    #[serde(default)]
    pub meshes: Meshes,
    /// The full bird's tail (`wingfit export --bilateral`), when the rig gives one; else it is
    /// drawn from the arm's length.
    #[serde(default)]
    pub tail: Option<Tail>,
    /// Where the shoulder sits relative to the body reference (hip marker) in the body frame, for
    /// `wingfit synth`, metres.
    #[serde(default = "default_shoulder_offset")]
    pub shoulder_from_hip: [f64; 3],
}

fn default_shoulder_offset() -> [f64; 3] {
    [0.03, -0.012, 0.01]
}

/// OBJ files, relative to the rig file and inside its folder. A bone's or feather's is modelled
/// in units of the element's length: +Y from the joint (0) to the tip (1); without one the
/// exports draw a rod or a vane. The body's is in metres for the rig's bird in the body's axes
/// (X forward, Y left, Z up), its origin on the midline level with the shoulder joints; without
/// one the full bird's body is an ellipsoid.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meshes {
    /// The mesh drawn for every bone.
    pub bone: Option<String>,
    /// The mesh drawn for every feather.
    pub feather: Option<String>,
    /// The full bird's body (`wingfit export --bilateral`).
    pub body: Option<String>,
}

impl Meshes {
    /// The mesh files given, bone, feather, body, as written (relative to the rig file).
    pub fn files(&self) -> impl Iterator<Item = &str> {
        self.bone
            .iter()
            .chain(&self.feather)
            .chain(&self.body)
            .map(String::as_str)
    }
}

/// The full bird's tail, in the body mesh's axes and units (metres for the rig's bird; X
/// forward, Y left, Z up from the midline level with the shoulders).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tail {
    /// Where the tail's bone starts (the tail's root), metres.
    pub root: [f64; 3],
    /// From the root to the tip of the furled tail, metres.
    pub length: f64,
}

/// The point near the shoulder, as a curve control name.
pub const SHOULDER_POINT: &str = "shoulder_point";

impl Rig {
    /// Reads and validates a rig file. Errs, naming the file, when it cannot be read, is not
    /// valid TOML for a rig (with the line; unknown keys included), or fails a check: an
    /// implausible length, an unknown landmark or bone, a curve with too few control points, a
    /// mesh path outside the rig's folder (each naming the field, and for a marker its line).
    pub fn load(path: &Path) -> Result<Rig> {
        let text = crate::formats::read_text(path)?;
        let rig: Rig = toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        rig.validate(path, &text)?;
        Ok(rig)
    }

    /// Checks what serde cannot: plausible numbers, known landmarks and bones, safe mesh paths.
    /// The first problem found is the error, naming the file, the field and (for a marker) the
    /// `[[markers]]` table's line in `text`.
    fn validate(&self, path: &Path, text: &str) -> Result<()> {
        self.validate_bones(path)?;
        self.validate_feathers(path)?;
        self.validate_curve(path)?;
        self.validate_meshes(path)?;
        if let Some(t) = &self.tail {
            if !(t.length > 0.0 && t.length < 2.0) {
                return Err(bad_field(
                    path,
                    "tail.length",
                    format!("{} m is not a plausible tail length", t.length),
                ));
            }
            if !t.root.iter().all(|v| v.abs() < 2.0) {
                return Err(bad_field(
                    path,
                    "tail.root",
                    "each coordinate needs to be a number of metres within 2 m of the shoulders"
                        .into(),
                ));
            }
        }
        for (i, m) in self.markers.iter().enumerate() {
            self.validate_marker(path, text, i, m)?;
        }
        Ok(())
    }

    fn validate_bones(&self, path: &Path) -> Result<()> {
        for b in BoneName::ALL {
            let l = self.bones.get(b).length;
            if !(l > 0.0 && l < 1.0) {
                return Err(bad_field(
                    path,
                    &format!("bones.{}.length", b.as_str()),
                    format!("{l} m is not a plausible bone length"),
                ));
            }
        }
        Ok(())
    }

    fn validate_feathers(&self, path: &Path) -> Result<()> {
        for (i, f) in self.feathers.iter().enumerate() {
            if !(0.0..2.0).contains(&f.length) || f.length == 0.0 || !(0.0..=1.0).contains(&f.at) {
                return Err(bad_field(
                    path,
                    &format!("feathers[{i}]"),
                    format!(
                        "feather `{}` needs 0 < length < 2 m and 0 <= at <= 1",
                        f.name
                    ),
                ));
            }
            if f.bone == BoneName::Humerus {
                return Err(bad_field(
                    path,
                    &format!("feathers[{i}].bone"),
                    "flight feathers insert on the forearm or the manus".into(),
                ));
            }
        }
        if self.feathers.is_empty() {
            return Err(bad_field(
                path,
                "feathers",
                "a rig needs at least one feather".into(),
            ));
        }
        Ok(())
    }

    fn validate_curve(&self, path: &Path) -> Result<()> {
        let c = &self.curve;
        if c.degree < 1 || c.control.len() <= c.degree {
            return Err(bad_field(
                path,
                "curve",
                format!(
                    "a degree-{} curve needs more than {} control points",
                    c.degree, c.degree
                ),
            ));
        }
        for name in &c.control {
            if name != SHOULDER_POINT && !self.knows(name) {
                return Err(bad_field(
                    path,
                    "curve.control",
                    format!(
                        "unknown landmark `{name}` (known: {}, {SHOULDER_POINT})",
                        self.landmarks().join(", ")
                    ),
                ));
            }
        }
        if !(0.0 <= c.targets[0] && c.targets[0] < c.targets[1] && c.targets[1] <= 1.0) {
            return Err(bad_field(
                path,
                "curve.targets",
                "needs 0 <= start < end <= 1".into(),
            ));
        }
        Ok(())
    }

    fn validate_meshes(&self, path: &Path) -> Result<()> {
        for f in self.meshes.files() {
            let p = Path::new(f);
            if p.is_absolute()
                || p.components()
                    .any(|c| matches!(c, std::path::Component::ParentDir))
            {
                return Err(bad_field(
                    path,
                    "meshes",
                    format!("`{f}`: a mesh path must be relative and inside the rig's folder"),
                ));
            }
        }
        Ok(())
    }

    /// The `i`th `[[markers]]` table: its landmark, what it rides on, and its numbers.
    fn validate_marker(&self, path: &Path, text: &str, i: usize, m: &Marker) -> Result<()> {
        let line = array_table_line(text, "markers", i);
        let bad = |field: &str, msg: String| {
            Error::parse(path, line, Some(&format!("markers[{i}].{field}")), msg)
        };
        if landmark_key(&m.landmark).is_none() {
            return Err(bad(
                "landmark",
                format!(
                    "`{}` is not a landmark's name: lower-case letters, digits and _, from a letter (the study's: {})",
                    m.landmark,
                    LANDMARKS.join(", ")
                ),
            ));
        }
        let bone = BoneName::ALL.iter().any(|b| b.as_str() == m.on);
        let ok = m.on == "body"
            || bone
            || m.on
                .strip_prefix("feather:")
                .is_some_and(|f| self.feathers.iter().any(|x| x.name == f));
        if !ok {
            return Err(bad(
                "on",
                format!(
                    "`{}` is not a bone (humerus, forearm, manus), `body` or `feather:<name>` of this rig",
                    m.on
                ),
            ));
        }
        if let Some(at) = m.at
            && !(bone && (0.0..=1.0).contains(&at))
        {
            return Err(bad(
                "at",
                format!("{at}: `at` is a fraction 0..1 along a bone, for markers on a bone"),
            ));
        }
        if bone && m.placement().is_none() {
            return Err(bad(
                "at",
                format!(
                    "`{}` on the {} has no default place: give `at`, the fraction along the bone",
                    m.landmark, m.on
                ),
            ));
        }
        if let Some(sd) = m.offset_sd
            && !(sd > 0.0 && sd < 0.05)
        {
            return Err(bad(
                "offset_sd",
                format!("{sd}: an SD is over 0 and under 0.05 m"),
            ));
        }
        let v = m.offset.vector();
        if !(v.iter().all(|x| x.is_finite()) && v.norm() < 0.05) {
            return Err(bad(
                "offset",
                "a marker's offset is a finite distance under 0.05 m".into(),
            ));
        }
        Ok(())
    }

    /// Whether a session may map a capture point to `name`: one of the study's landmarks (every
    /// rig knows them, so the study's sessions run on any rig) or one of this rig's markers, with
    /// a `_dorsal` twin folded onto its ventral one.
    pub fn knows(&self, name: &str) -> bool {
        self.landmarks().contains(&landmark_key(name).unwrap_or(""))
    }

    /// The landmarks `knows` accepts: the study's, then the rig's own in file order.
    pub fn landmarks(&self) -> Vec<&'static str> {
        let mut out = LANDMARKS.to_vec();
        for l in self
            .markers
            .iter()
            .filter_map(|m| landmark_key(&m.landmark))
        {
            if !out.contains(&l) {
                out.push(l);
            }
        }
        out
    }

    /// The feather of that name, or None when the rig has none.
    pub fn feather(&self, name: &str) -> Option<&Feather> {
        self.feathers.iter().find(|f| f.name == name)
    }
}

/// A rig error in `field` of the file, without a line.
fn bad_field(path: &Path, field: &str, msg: String) -> Error {
    Error::parse(path, None, Some(field), msg)
}
