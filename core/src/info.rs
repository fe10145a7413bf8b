//! Summaries of capture files for `wingfit info`: what a file is, its points, cameras and frames,
//! and per track its coverage and gaps. The kind is recognised from the content, not the name.

use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::formats::{dltdv, profile, read_text};

/// What a capture file is, recognised from its first non-empty line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// DLTdv 2D tracks (`pt1_cam1_X` or `name_cam1_U` headers).
    DltdvXypts,
    /// Argus Clicker 2D tracks (`track_cam_1_x` headers).
    ArgusXypts,
    /// 3D points (`pt1_X` or `name_X` headers).
    Xyzpts,
    /// A C3D motion-capture file (its 3D points).
    C3d,
    /// An OpenSim / Pose2Sim TRC marker file.
    Trc,
    /// anipose's 3D CSV (`name_x, ..., name_error, name_ncams, name_score`).
    AniposeXyz,
    /// DLTdv residuals, pixels (`pt1_dltres`).
    Xyzres,
    /// DLTdv 95% interval half-widths (`pt1_X+-CI`).
    XyzCi,
    /// Per-camera frame offsets (`cam1_offset`).
    Offsets,
    /// DLT coefficients: 11 rows, one column per camera, no header.
    DltCoefficients,
    /// An easyWand/Argus camera profile: 12 space-separated columns per line.
    CameraProfile,
}

/// Coverage of one track: a point (3D) or a point in one camera (2D).
#[derive(Debug, Clone, Serialize)]
pub struct TrackSummary {
    /// The point's name from the header.
    pub point: String,
    /// 1-based camera, for 2D tracks.
    pub camera: Option<usize>,
    /// Frames with a value.
    pub present: usize,
    /// The first frame with a value (0-based); None when there is none.
    pub first_frame: Option<usize>,
    /// The last frame with a value (0-based); None when there is none.
    pub last_frame: Option<usize>,
    /// Runs of missing frames between the first and the last present one.
    pub gaps: usize,
    /// The longest of those runs, frames; 0 when there is none.
    pub longest_gap: usize,
}

impl TrackSummary {
    fn of(point: &str, camera: Option<usize>, present: impl Iterator<Item = bool>) -> Self {
        let mut s = TrackSummary {
            point: point.to_owned(),
            camera,
            present: 0,
            first_frame: None,
            last_frame: None,
            gaps: 0,
            longest_gap: 0,
        };
        for (f, p) in present.enumerate() {
            if !p {
                continue;
            }
            if let Some(last) = s.last_frame
                && f > last + 1
            {
                s.gaps += 1;
                s.longest_gap = s.longest_gap.max(f - last - 1);
            }
            s.first_frame.get_or_insert(f);
            s.last_frame = Some(f);
            s.present += 1;
        }
        s
    }
}

/// What `wingfit info` says of a file.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// What the file is.
    pub kind: Kind,
    /// Point names, in file order; empty for files without points (offsets, coefficients,
    /// profiles).
    pub points: Vec<String>,
    /// Number of cameras; 0 for 3D files.
    pub cameras: usize,
    /// Number of frames (data rows); 0 for coefficients and profiles.
    pub frames: usize,
    /// One per track: point-major, then camera, for 2D files; one per point for 3D files; empty
    /// for the others.
    pub tracks: Vec<TrackSummary>,
}

fn detect(path: &Path) -> Result<Kind> {
    let bytes = crate::formats::read_bytes(path)?;
    if crate::formats::c3d::is_c3d(&bytes) {
        return Ok(Kind::C3d);
    }
    if bytes.starts_with(b"PathFileType") {
        return Ok(Kind::Trc);
    }
    let text = read_text(path)?;
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .ok_or_else(|| Error::parse(path, None, None, "the file is empty"))?;
    let cells: Vec<&str> = first.split(',').map(str::trim).collect();
    let c0 = cells[0];
    let kind = if crate::formats::mocap::points_format(first, None).is_some() {
        Kind::AniposeXyz
    } else if c0.contains("_cam_") {
        Kind::ArgusXypts
    } else if c0.contains("_cam") {
        Kind::DltdvXypts
    } else if c0.ends_with("+-CI") {
        Kind::XyzCi
    } else if c0.ends_with("_dltres") {
        Kind::Xyzres
    } else if c0.ends_with("_offset") {
        Kind::Offsets
    } else if c0.ends_with("_X") || c0.ends_with("_x") {
        Kind::Xyzpts
    } else if first.split_whitespace().count() == 12 && !first.contains(',') {
        Kind::CameraProfile
    } else if c0.parse::<f64>().is_ok() {
        let rows = text.lines().filter(|l| !l.trim().is_empty()).count();
        if rows != 11 {
            return Err(Error::parse(
                path,
                Some(1),
                None,
                format!(
                    "starts with numbers and has {rows} rows: not a DLT coefficient file (11 rows), and a DLTdv or Argus track file needs its header row (pt1_cam1_X,...), which names the points and cameras"
                ),
            ));
        }
        Kind::DltCoefficients
    } else if first.contains(';') || first.contains('\t') {
        return Err(Error::parse(
            path,
            Some(1),
            None,
            "its fields are separated by semicolons or tabs; wingfit reads comma-separated files as DLTdv writes them",
        ));
    } else {
        return Err(Error::parse(
            path,
            Some(1),
            None,
            "not a capture file wingfit reads (DLTdv or Argus xypts, xyzpts, xyzres, xyzCI, offsets, DLT coefficients, camera profile, C3D, TRC, anipose 3D CSV)",
        ));
    };
    Ok(kind)
}

/// Summarises a file, read once: a pipe or a FIFO is summarised as a file is.
pub fn summarise(path: &Path) -> Result<Summary> {
    let bytes = crate::formats::read_bytes(path)?;
    crate::formats::with_bytes(path, bytes, || summarise_read(path))
}

fn summarise_read(path: &Path) -> Result<Summary> {
    let kind = detect(path)?;
    let summary = match kind {
        Kind::DltdvXypts | Kind::ArgusXypts => {
            let t = crate::formats::read_2d(path)?;
            let mut tracks = Vec::new();
            for (p, name) in t.point_names.iter().enumerate() {
                for c in 0..t.n_cameras {
                    let (_, prov) = t.series(p, c);
                    tracks.push(TrackSummary::of(
                        name,
                        Some(c + 1),
                        prov.iter()
                            .map(|s| *s != crate::capture::tracks::Provenance::Missing),
                    ));
                }
            }
            Summary {
                kind,
                points: t.point_names.clone(),
                cameras: t.n_cameras,
                frames: t.n_frames,
                tracks,
            }
        }
        Kind::Xyzpts => {
            let t = dltdv::read_xyzpts(path, None)?;
            per_point(kind, t.point_names.clone(), t.n_frames, |p, f| {
                t.get(p, f).is_present()
            })
        }
        Kind::C3d | Kind::Trc | Kind::AniposeXyz => {
            let t = crate::formats::read_3d(path, None, crate::capture::LengthUnit::M, None)?;
            per_point(kind, t.point_names.clone(), t.n_frames, |p, f| {
                t.get(p, f).is_present()
            })
        }
        Kind::Xyzres => {
            let t = dltdv::read_residuals(path)?;
            per_point(kind, t.names, t.rows.len(), |p, f| t.rows[f][p].is_finite())
        }
        Kind::XyzCi => {
            let t = dltdv::read_xyzci(path)?;
            per_point(kind, t.names, t.rows.len(), |p, f| {
                t.rows[f][p].iter().all(|v| v.is_finite())
            })
        }
        Kind::Offsets => {
            let o = dltdv::read_offsets(path)?;
            Summary {
                kind,
                points: vec![],
                cameras: o.n_cameras,
                frames: o.rows.len(),
                tracks: vec![],
            }
        }
        Kind::DltCoefficients => {
            let d = dltdv::read_coefficients(path)?;
            Summary {
                kind,
                points: vec![],
                cameras: d.len(),
                frames: 0,
                tracks: vec![],
            }
        }
        Kind::CameraProfile => {
            let p = profile::read(path)?;
            Summary {
                kind,
                points: vec![],
                cameras: p.len(),
                frames: 0,
                tracks: vec![],
            }
        }
    };
    Ok(summary)
}

/// The summary of a file with one track per point (3D files).
fn per_point(
    kind: Kind,
    points: Vec<String>,
    frames: usize,
    present: impl Fn(usize, usize) -> bool,
) -> Summary {
    let tracks = points
        .iter()
        .enumerate()
        .map(|(p, n)| TrackSummary::of(n, None, (0..frames).map(|f| present(p, f))))
        .collect();
    Summary {
        kind,
        points,
        cameras: 0,
        frames,
        tracks,
    }
}
