//! The files of a fit directory (`wingfit run --out DIR`), documented in the README. Positions are
//! metres in the capture's axes; unfitted frames are NaN; time is frame / fps in seconds.
//! It owns this layout, read and written: writers take a caller's `Write` (the binary makes the
//! files) and the readers serve the exporters. It fits nothing; the values are `wing`'s.

use std::io::Write;

use super::number::{cell_value, push_num, write_rows};
use crate::V3;
use crate::wing::body::{BodyFrame, BodyPose};
use crate::wing::kinematics::Angles;
use crate::wing::markers::Markers;
use crate::wing::pose::{FramePose, JOINTS, JointStatus, Pose};
use crate::wing::rig::Rig;

// The rows are rendered by `number::write_rows` (in parallel for a long take) into a buffer,
// cell by cell with no allocation: a 200,000-frame take's tables are 600 MB of text.

/// A row's first cells, `frame,time`.
fn start_row(out: &mut Vec<u8>, fps: f64, f: usize) {
    out.extend_from_slice(itoa::Buffer::new().format(f).as_bytes());
    out.push(b',');
    push_num(out, f as f64 / fps);
}

/// `,v` for each value.
fn cells(out: &mut Vec<u8>, values: impl IntoIterator<Item = f64>) {
    for v in values {
        out.push(b',');
        push_num(out, v);
    }
}

/// `,x,y,z`, NaN for None.
fn xyz(out: &mut Vec<u8>, v: Option<V3>) {
    cells(out, v.map_or([f64::NAN; 3], |v| [v.x, v.y, v.z]));
}

/// `,text`.
fn word(out: &mut Vec<u8>, text: &str) {
    out.push(b',');
    out.extend_from_slice(text.as_bytes());
}

/// joints.csv: per joint `x,y,z` (NaN where the joint is unfitted), then per joint its status
/// (`fitted`, `carried` or `unfitted`, see `JointStatus`).
pub fn write_joints(
    w: &mut (impl Write + Send),
    fps: f64,
    frames: &[FramePose],
) -> std::io::Result<()> {
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for j in JOINTS {
        for a in ["x", "y", "z"] {
            h.push(format!("{j}_{a}"));
        }
    }
    h.extend(JOINTS.map(|j| format!("{j}_status")));
    writeln!(w, "{}", h.join(","))?;
    write_rows(w, frames.len(), |f, out| {
        let fr = &frames[f];
        start_row(out, fps, f);
        for k in 0..4 {
            let placed = fr.status[k] != JointStatus::Unfitted;
            xyz(out, fr.pose.filter(|_| placed).map(|p| p.joints()[k]));
        }
        for s in fr.status {
            word(out, s.as_str());
        }
        out.push(b'\n');
    })
}

/// kinematics.csv: per frame the humerus elevation and protraction and the elbow and wrist
/// angles, degrees; NaN where the frame has no angles.
pub fn write_kinematics(
    w: &mut (impl Write + Send),
    fps: f64,
    angles: &[Option<Angles>],
) -> std::io::Result<()> {
    writeln!(
        w,
        "frame,time,humerus_elevation_deg,humerus_protraction_deg,elbow_deg,wrist_deg"
    )?;
    write_rows(w, angles.len(), |f, out| {
        start_row(out, fps, f);
        cells(
            out,
            angles[f].map_or([f64::NAN; 4], |a| {
                [a.elevation_deg, a.protraction_deg, a.elbow_deg, a.wrist_deg]
            }),
        );
        out.push(b'\n');
    })
}

/// feathers.csv: per rig feather (rig order) its tip `x,y,z`, NaN where the frame has no
/// feathers.
pub fn write_feathers(
    w: &mut (impl Write + Send),
    fps: f64,
    rig: &Rig,
    feathers: &[Option<Vec<V3>>],
) -> std::io::Result<()> {
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for fe in &rig.feathers {
        for a in ["x", "y", "z"] {
            h.push(format!("{}_tip_{a}", fe.name));
        }
    }
    writeln!(w, "{}", h.join(","))?;
    let n = rig.feathers.len();
    write_rows(w, feathers.len(), |f, out| {
        start_row(out, fps, f);
        for k in 0..n {
            xyz(out, feathers[f].as_ref().map(|t| t[k]));
        }
        out.push(b'\n');
    })
}

/// The 3D markers by landmark, with their provenance (measured, smoothed, filled, missing).
pub fn write_markers(w: &mut (impl Write + Send), fps: f64, m: &Markers) -> std::io::Result<()> {
    let names: Vec<&str> = m.landmarks().collect();
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for n in &names {
        for a in ["x", "y", "z", "provenance"] {
            h.push(format!("{n}_{a}"));
        }
    }
    writeln!(w, "{}", h.join(","))?;
    write_rows(w, m.n_frames, |f, out| {
        start_row(out, fps, f);
        for n in &names {
            xyz(out, m.get(n, f));
            word(out, m.provenance(n, f).as_str());
        }
        out.push(b'\n');
    })
}

/// The markers relative to the moving body reference, in body axes (forward, left, up): the
/// study's "frozen" view, as if filmed in a wind tunnel.
pub fn write_frozen(
    w: &mut (impl Write + Send),
    fps: f64,
    m: &Markers,
    body: &BodyFrame,
) -> std::io::Result<()> {
    let names: Vec<&str> = m.landmarks().collect();
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for n in &names {
        for a in ["forward", "left", "up"] {
            h.push(format!("{n}_{a}"));
        }
    }
    writeln!(w, "{}", h.join(","))?;
    write_rows(w, m.n_frames, |f, out| {
        start_row(out, fps, f);
        for n in &names {
            xyz(out, m.get(n, f).map(|p| body.frozen(&p, f)));
        }
        out.push(b'\n');
    })
}

/// body.csv's columns after `frame,time`: the reference's position, then the forward, left and
/// up axes, each `_x,_y,_z` in calibration axes.
const BODY_COLUMNS: [&str; 4] = ["reference", "forward", "left", "up"];

/// body.csv: the body per frame (`BodyPose`), for the exports' body bone: the moving reference
/// (metres) and the body axes (unit vectors), calibration axes. Every frame has one: the
/// reference is on its line, or on its smoothed path held past the marker's ends.
pub fn write_body(
    w: &mut (impl Write + Send),
    fps: f64,
    n_frames: usize,
    body: &BodyFrame,
) -> std::io::Result<()> {
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    for c in BODY_COLUMNS {
        h.extend(["x", "y", "z"].map(|a| format!("{c}_{a}")));
    }
    writeln!(w, "{}", h.join(","))?;
    write_rows(w, n_frames, |f, out| {
        let b = body.pose_at(f);
        start_row(out, fps, f);
        for v in [b.origin, b.forward, b.left, b.up] {
            xyz(out, Some(v));
        }
        out.push(b'\n');
    })
}

/// Reads body.csv back: one body pose per frame. Err names the line whose values are not finite
/// or whose axes are not unit length and at right angles.
pub fn read_body(path: &std::path::Path) -> crate::Result<Vec<BodyPose>> {
    let t = super::table::read(path, true)?;
    let mut want = vec!["frame".to_owned(), "time".to_owned()];
    for c in BODY_COLUMNS {
        want.extend(["x", "y", "z"].map(|a| format!("{c}_{a}")));
    }
    if t.header != want {
        return Err(crate::Error::parse(
            path,
            Some(1),
            None,
            format!("expected the body.csv header `{}`", want.join(",")),
        ));
    }
    t.rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let v = |k: usize| V3::new(r[2 + 3 * k], r[3 + 3 * k], r[4 + 3 * k]);
            let b = BodyPose {
                origin: v(0),
                forward: v(1),
                left: v(2),
                up: v(3),
            };
            let axes = [b.forward, b.left, b.up];
            let orthonormal = axes.iter().all(|a| (a.norm() - 1.0).abs() < 1e-6)
                && b.forward.dot(&b.left).abs() < 1e-6
                && b.forward.dot(&b.up).abs() < 1e-6
                && b.left.dot(&b.up).abs() < 1e-6;
            if !b.origin.iter().all(|x| x.is_finite()) || !orthonormal {
                return Err(crate::Error::parse(
                    path,
                    t.lines.get(i).copied(),
                    None,
                    "the body's reference must be finite and its forward, left and up axes unit length and at right angles",
                ));
            }
            Ok(b)
        })
        .collect()
}

/// The study's marker mesh per frame: area (m^2) and semi-span (m).
pub fn write_mesh(
    w: &mut (impl Write + Send),
    fps: f64,
    mesh: &[Option<(f64, f64)>],
) -> std::io::Result<()> {
    writeln!(w, "frame,time,mesh_area_m2,mesh_span_m")?;
    write_rows(w, mesh.len(), |f, out| {
        let (a, s) = mesh[f].unwrap_or((f64::NAN, f64::NAN));
        start_row(out, fps, f);
        cells(out, [a, s]);
        out.push(b'\n');
    })
}

/// Per-frame series as `frame,time,COLUMN,...`, `values[c][f]` (NaN where None or beyond a
/// series):
/// - residuals.csv: per camera, in the cameras' order, `<camera>_px`: pixels in that camera's
///   image convention, the RMS over the points that camera digitised in that frame (measured
///   samples only: a gap filler's or smoother's value says nothing of the camera) of the
///   Euclidean distance between the click and the reconstruction projected into the camera (in
///   the ideal image, as reconstruction measures it); NaN where it digitised no point that was
///   reconstructed.
/// - marker_residuals.csv: per marker report.json's `marker_residuals` judge, `<landmark>_m`:
///   metres from its fitted place to the measured marker (`MarkerResidual::series_m`).
pub fn write_series(
    w: &mut (impl Write + Send),
    fps: f64,
    n_frames: usize,
    columns: &[String],
    values: &[impl AsRef<[Option<f64>]> + Sync],
) -> std::io::Result<()> {
    let mut h = vec!["frame".to_owned(), "time".to_owned()];
    h.extend(columns.iter().cloned());
    writeln!(w, "{}", h.join(","))?;
    write_rows(w, n_frames, |f, out| {
        start_row(out, fps, f);
        cells(
            out,
            (0..columns.len()).map(|c| {
                values
                    .get(c)
                    .and_then(|r| r.as_ref().get(f).copied().flatten())
                    .unwrap_or(f64::NAN)
            }),
        );
        out.push(b'\n');
    })
}

/// joints.csv read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Joints {
    /// One pose per frame, None where the frame was not fitted. A manus tip that joints.csv leaves
    /// unfitted is held as `pose::hold_manus` holds it (its status says so).
    pub poses: Vec<Option<Pose>>,
    /// Per frame, the status of the shoulder, elbow, wrist and manus tip.
    pub status: Vec<[JointStatus; 4]>,
}

impl Joints {
    /// What `read_joints` reads from the joints.csv that `write_joints` writes of `frames`,
    /// without the file: a run exports from its fit in memory what `wingfit export` exports
    /// from the directory.
    pub fn of_frames(frames: &[FramePose]) -> Joints {
        // The file has NaN for an unfitted joint; `of_rows` reads a joint by its status, and
        // holds an unfitted manus tip over whatever the row has, so the pose goes in as it is.
        Joints::of_rows(frames.iter().map(|fr| {
            let joints = fr.pose.map_or([V3::repeat(f64::NAN); 4], |p| p.joints());
            (joints, fr.status)
        }))
    }

    /// The rows of joints.csv (NaN where a joint is unfitted) as the exports take them: a frame
    /// is fitted when its shoulder, elbow and wrist are, and an unplaced manus tip is held.
    fn of_rows(rows: impl Iterator<Item = ([V3; 4], [JointStatus; 4])>) -> Joints {
        let (mut poses, mut status): (Vec<Option<Pose>>, Vec<[JointStatus; 4]>) = rows
            .map(|(p, st)| {
                let fitted = (0..3)
                    .all(|k| st[k] != JointStatus::Unfitted && p[k].iter().all(|x| x.is_finite()));
                let pose = fitted.then_some(Pose {
                    shoulder: p[0],
                    elbow: p[1],
                    wrist: p[2],
                    manus_tip: p[3],
                });
                (pose, st)
            })
            .unzip();
        // A manus tip that was not placed is NaN in the file; the exports need one in every
        // fitted frame.
        for (pose, st) in poses.iter_mut().zip(&mut status) {
            if pose.is_some_and(|p| !p.manus_tip.iter().all(|x| x.is_finite())) {
                st[3] = JointStatus::Unfitted;
            }
        }
        let manus = poses
            .iter()
            .zip(&status)
            .filter(|(_, s)| s[3] != JointStatus::Unfitted)
            .filter_map(|(p, _)| p.map(|p| (p.manus_tip - p.wrist).norm()))
            .next()
            .unwrap_or(0.02);
        crate::wing::pose::hold_manus(&mut poses, &status, manus);
        Joints { poses, status }
    }
}

/// The large tables of a fit directory as the exporters read them (`read_joints`,
/// `read_feathers`, `read_markers`, `read_body`): what a run hands its exports in memory
/// instead of reading back a long take's hundreds of MB it has just written.
#[derive(Debug, Clone, PartialEq)]
pub struct Tables {
    /// joints.csv's poses and statuses.
    pub joints: Joints,
    /// feathers.csv's feathers, in the rig's order.
    pub feather_names: Vec<String>,
    /// feathers.csv's tips per frame.
    pub feathers: FeatherTips,
    /// markers.csv's markers.
    pub markers: Markers,
    /// body.csv's body per frame.
    pub body: Vec<BodyPose>,
}

impl Tables {
    /// What the readers read from the files that `write_joints`, `write_feathers`,
    /// `write_markers` and `write_body` write of these values.
    pub fn of_fit(
        frames: &[FramePose],
        rig: &Rig,
        feathers: FeatherTips,
        markers: Markers,
        body: &BodyFrame,
    ) -> Tables {
        let feathers = feathers
            .into_iter()
            .map(|t| t.and_then(finite_tips))
            .collect();
        Tables {
            joints: Joints::of_frames(frames),
            feather_names: rig.feathers.iter().map(|f| f.name.clone()).collect(),
            feathers,
            markers: markers.finite(),
            body: (0..frames.len()).map(|f| body.pose_at(f)).collect(),
        }
    }
}

/// A frame's tips when every one is finite, as feathers.csv reads back: one NaN tip unfits the
/// frame.
fn finite_tips(tips: Vec<V3>) -> Option<Vec<V3>> {
    tips.iter()
        .all(|p| p.iter().all(|v| v.is_finite()))
        .then_some(tips)
}

/// Reads joints.csv back. A frame is fitted when its shoulder, elbow and wrist are.
pub fn read_joints(path: &std::path::Path) -> crate::Result<Joints> {
    let text = super::read_text(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut want = vec!["frame".to_owned(), "time".to_owned()];
    for j in JOINTS {
        for a in ["x", "y", "z"] {
            want.push(format!("{j}_{a}"));
        }
    }
    want.extend(JOINTS.map(|j| format!("{j}_status")));
    if header != want {
        return Err(crate::Error::parse(
            path,
            Some(1),
            None,
            format!("expected the joints.csv header `{}`", want.join(",")),
        ));
    }
    let bad = |line: usize, msg: String| crate::Error::parse(path, Some(line), None, msg);
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != want.len() {
            return Err(bad(
                i + 2,
                format!("{} fields where the header has {}", cells.len(), want.len()),
            ));
        }
        let mut v = [0.0; 12];
        for (k, c) in cells[2..14].iter().enumerate() {
            v[k] = cell_value(c.as_bytes())
                .ok_or_else(|| bad(i + 2, format!("`{c}` is not a number")))?;
        }
        let mut st = [JointStatus::Unfitted; 4];
        for (k, c) in cells[14..].iter().enumerate() {
            st[k] = JointStatus::parse(c)
                .ok_or_else(|| bad(i + 2, format!("`{c}` is not a joint status")))?;
        }
        let p: [V3; 4] = std::array::from_fn(|k| V3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2]));
        rows.push((p, st));
    }
    Ok(Joints::of_rows(rows.into_iter()))
}

/// Feather tips per frame (None where not fitted).
pub type FeatherTips = Vec<Option<Vec<V3>>>;

/// Reads feathers.csv back: the feather names and their tips per frame. A frame with any tip not
/// finite is None.
pub fn read_feathers(path: &std::path::Path) -> crate::Result<(Vec<String>, FeatherTips)> {
    let t = super::table::read(path, true)?;
    let bad = || {
        crate::Error::parse(
            path,
            Some(1),
            None,
            "expected `frame,time` then `<feather>_tip_x,_y,_z` columns",
        )
    };
    if t.header.len() < 2
        || t.header[0] != "frame"
        || t.header[1] != "time"
        || !(t.header.len() - 2).is_multiple_of(3)
    {
        return Err(bad());
    }
    let names = t.header[2..]
        .chunks(3)
        .map(|c| {
            c[0].strip_suffix("_tip_x")
                .map(str::to_owned)
                .ok_or_else(bad)
        })
        .collect::<crate::Result<Vec<_>>>()?;
    let rows = t
        .rows
        .iter()
        .map(|r| {
            finite_tips(
                r[2..]
                    .chunks(3)
                    .map(|c| V3::new(c[0], c[1], c[2]))
                    .collect(),
            )
        })
        .collect();
    Ok((names, rows))
}

/// Reads markers.csv back.
pub fn read_markers(path: &std::path::Path) -> crate::Result<Markers> {
    let text = super::read_text(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let bad = |line: usize, msg: &str| crate::Error::parse(path, Some(line), None, msg.to_owned());
    if header.len() < 2
        || header[0] != "frame"
        || header[1] != "time"
        || !(header.len() - 2).is_multiple_of(4)
    {
        return Err(bad(
            1,
            "expected `frame,time` then `<landmark>_x,_y,_z,_provenance` columns",
        ));
    }
    let names: Vec<&'static str> = header[2..]
        .chunks(4)
        .map(|c| {
            c[0].strip_suffix("_x")
                .and_then(crate::wing::landmark::landmark_key)
                .ok_or_else(|| bad(1, &format!("`{}` is not a landmark column", c[0])))
        })
        .collect::<crate::Result<_>>()?;
    let rows: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
    let mut pos = vec![Vec::with_capacity(rows.len()); names.len()];
    let mut prov = vec![Vec::with_capacity(rows.len()); names.len()];
    for (i, line) in rows.iter().enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return Err(bad(
                i + 2,
                &format!(
                    "{} fields where the header has {}",
                    cells.len(),
                    header.len()
                ),
            ));
        }
        for (k, c) in cells[2..].chunks(4).enumerate() {
            let num = |s: &str| {
                cell_value(s.as_bytes())
                    .ok_or_else(|| bad(i + 2, &format!("`{s}` is not a number")))
            };
            let p = V3::new(num(c[0])?, num(c[1])?, num(c[2])?);
            let pv = crate::capture::tracks::Provenance::parse(c[3])
                .ok_or_else(|| bad(i + 2, &format!("`{}` is not a provenance", c[3])))?;
            pos[k].push(p.iter().all(|v| v.is_finite()).then_some(p));
            prov[k].push(pv);
        }
    }
    let mut m = Markers::new(rows.len());
    for (k, n) in names.into_iter().enumerate() {
        m.insert(n, std::mem::take(&mut pos[k]), std::mem::take(&mut prov[k]));
    }
    Ok(m)
}

/// The version of report.json's layout that `wing::fit::Report` writes (`report_version`).
pub const REPORT_VERSION: u32 = 1;

/// What readers of a fit directory take from report.json, typed: the fields `wing::fit::Report`
/// writes under these names. A report without `report_version` is from before it was written.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct ReportHead {
    /// The layout's version; 0 for a report from before versions were written.
    #[serde(default)]
    pub report_version: u32,
    /// Frames per second of the fit.
    pub fps: f64,
    /// The solver the fit used.
    pub solver: crate::session::Solver,
    /// The fitted wing, as written (`read_report_head` checks it is "right" or "left").
    pub side: serde_json::Value,
    /// The wingbeats found; none when the report has no `wingbeats`.
    #[serde(default)]
    pub wingbeats: WingbeatHead,
    /// Each feather's length as the fit used it (measured, or the rig's scaled); none in a
    /// report from before they were written.
    #[serde(default)]
    pub feather_lengths: Vec<FeatherHead>,
    /// The other wing's fit, when the session fitted both wings.
    #[serde(default)]
    pub other_wing: Option<OtherWingHead>,
}

/// report.json's `other_wing`: the folder of the other wing's own fit directory.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct OtherWingHead {
    /// `left_wing` or `right_wing` (`pipeline::other_wing_dir`); anything else is refused.
    pub folder: String,
}

/// One feather of report.json's `feather_lengths`.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct FeatherHead {
    /// The rig's name for it.
    pub feather: String,
    /// The length the fit used, metres.
    pub used_m: f64,
}

/// report.json's `wingbeats`, as far as readers need it.
#[derive(Debug, Clone, Default, serde::Deserialize)]
pub struct WingbeatHead {
    /// The full cycles, in time order.
    #[serde(default)]
    pub cycles: Vec<CycleHead>,
}

/// One full wingbeat cycle: its first and last frames.
#[derive(Debug, Clone, Copy, serde::Deserialize)]
pub struct CycleHead {
    /// Its first frame (0-based).
    pub start_frame: usize,
    /// Its last frame (0-based).
    pub end_frame: usize,
}

/// Reads report.json's head: its version, rate, solver, side and wingbeat cycles.
pub fn read_report_head(
    path: &std::path::Path,
) -> crate::Result<(ReportHead, crate::wing::rig::Side)> {
    use crate::error::Error;
    let text = super::read_text(path)?;
    let head: ReportHead = serde_json::from_str(&text).map_err(|e| {
        Error::parse(
            path,
            Some(e.line()),
            None,
            format!("not a wingfit report: {e}"),
        )
    })?;
    if head.report_version > REPORT_VERSION {
        return Err(Error::parse(
            path,
            None,
            Some("report_version"),
            format!(
                "version {} is newer than this wingfit reads ({REPORT_VERSION}); update wingfit",
                head.report_version
            ),
        ));
    }
    if !(head.fps > 0.0 && head.fps.is_finite()) {
        return Err(Error::parse(
            path,
            None,
            Some("fps"),
            "`fps` is not a positive number",
        ));
    }
    let side = match head.side.as_str() {
        Some("right") => crate::wing::rig::Side::Right,
        Some("left") => crate::wing::rig::Side::Left,
        _ => {
            return Err(Error::parse(
                path,
                None,
                Some("side"),
                format!(
                    "`side` is {}, where it must be \"right\" or \"left\"",
                    head.side
                ),
            ));
        }
    };
    Ok((head, side))
}
