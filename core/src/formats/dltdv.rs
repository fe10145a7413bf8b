//! DLTdv's CSV files (Hedrick lab). No frame column: row k is frame k (0-based here, frame 1 in
//! MATLAB). Missing values are `NaN`. Headers are parsed by name, so both generations work:
//! DLTdv 5-8.3 write `pt1_cam1_X,pt1_cam1_Y,...`, DLTdv 8.4+ write `<name>_cam1_U,<name>_cam1_V,...`.
//! It owns these layouts, read and written: readers take a path, writers a caller's `Write`, so it
//! creates no file (the binary does) and reconstructs nothing (`capture::reconstruct` does).

use std::io::Write;
use std::path::Path;

use super::number::{push_num, write_rows};
use super::{num, table};
use crate::capture::camera::Dlt;
use crate::capture::reconstruct::Offsets;
use crate::capture::tracks::{Provenance, Sample3, Tracks2d, Tracks3d};
use crate::error::{Error, Result};

/// Which header generation to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeaderStyle {
    /// `pt1_cam1_X` (DLTdv 5 to 8.3). Point names are written as pt1, pt2, ...
    Legacy,
    /// `<name>_cam1_U` (DLTdv 8.4+).
    Named,
}

impl HeaderStyle {
    /// Legacy when the names are exactly pt1, pt2, ... (so nothing is lost), else Named.
    pub fn for_names(names: &[String]) -> HeaderStyle {
        let legacy = names
            .iter()
            .enumerate()
            .all(|(i, n)| *n == format!("pt{}", i + 1));
        if legacy {
            HeaderStyle::Legacy
        } else {
            HeaderStyle::Named
        }
    }
}

/// Point names in the order a header first names them, looked up by hash: a header of 50,000
/// points parses in linear time.
#[derive(Default)]
pub(crate) struct Names {
    /// The names, in first-seen order (an id indexes this).
    pub names: Vec<String>,
    index: std::collections::HashMap<String, usize>,
}

impl Names {
    /// The index of `name`, appending it when new.
    pub fn id(&mut self, name: &str) -> usize {
        if let Some(&i) = self.index.get(name) {
            return i;
        }
        self.names.push(name.to_owned());
        self.index.insert(name.to_owned(), self.names.len() - 1);
        self.names.len() - 1
    }
}

/// More cameras than any capture rig has: a header naming camera 10,000,000 is refused before
/// anything is sized by it.
pub(crate) const MAX_CAMERAS: usize = 1024;

/// Splits `<name><marker><k>_<axis>` (marker `_cam` for DLTdv, `_cam_` for Argus) into (name,
/// camera 0-based, axis 0 for X/U or 1 for Y/V).
pub(crate) fn split_camera_column<'a>(
    col: &'a str,
    marker: &str,
) -> Option<(&'a str, usize, usize)> {
    let at = col.rfind(marker)?;
    let (name, rest) = (&col[..at], &col[at + marker.len()..]);
    let (cam, axis) = rest.split_once('_')?;
    let cam: usize = cam.parse().ok()?;
    let axis = match axis.to_ascii_uppercase().as_str() {
        "X" | "U" => 0,
        "Y" | "V" => 1,
        _ => return None,
    };
    ((1..=MAX_CAMERAS).contains(&cam) && !name.is_empty()).then_some((name, cam - 1, axis))
}

/// Reads a DLTdv xypts file (either header generation): 2D tracks in pixels, in the file's image
/// convention, row k as frame k.
pub fn read_xypts(path: &Path) -> Result<Tracks2d> {
    xypts_from_table(path, &table::read(path, true)?)
}

/// 2D tracks from an already-read DLTdv xypts table.
pub(crate) fn xypts_from_table(path: &Path, t: &table::Table) -> Result<Tracks2d> {
    let mut names = Names::default();
    let mut cols = Vec::with_capacity(t.header.len());
    for h in &t.header {
        let (name, cam, axis) = split_camera_column(h, "_cam").ok_or_else(|| {
            Error::parse(
                path,
                Some(1),
                Some(h),
                format!("expected a DLTdv xypts column such as pt1_cam1_X or wrist_cam1_U (cameras 1 to {MAX_CAMERAS})"),
            )
        })?;
        cols.push((names.id(name), cam, axis));
    }
    tracks_from_columns(path, t, names.names, &cols)
}

/// Builds 2D tracks from parsed columns (point, camera, axis), checking that every point has both
/// axes in every camera.
pub(crate) fn tracks_from_columns(
    path: &Path,
    t: &table::Table,
    names: Vec<String>,
    cols: &[(usize, usize, usize)],
) -> Result<Tracks2d> {
    let n_cams = cols.iter().map(|c| c.1 + 1).max().unwrap_or(0);
    if n_cams == 0 {
        return Err(Error::parse(
            path,
            Some(1),
            None,
            "the header names no columns",
        ));
    }
    // Every (point, camera, axis) once: checked by hash before anything is sized by the header.
    let mut at = std::collections::HashMap::with_capacity(cols.len());
    for (k, &col) in cols.iter().enumerate() {
        if at.insert(col, k).is_some() {
            return Err(Error::parse(
                path,
                Some(1),
                Some(&t.header[k]),
                "this column appears twice",
            ));
        }
    }
    let wanted =
        (0..names.len()).flat_map(|p| (0..n_cams).flat_map(move |c| [(p, c, 0), (p, c, 1)]));
    let mut slot = Vec::with_capacity(cols.len());
    for (p, c, a) in wanted {
        let Some(&k) = at.get(&(p, c, a)) else {
            return Err(Error::parse(
                path,
                Some(1),
                None,
                format!(
                    "point `{}` has no {} column for camera {} (the file has {n_cams} cameras)",
                    names[p],
                    ["X/U", "Y/V"][a],
                    c + 1
                ),
            ));
        };
        slot.push(k);
    }
    // Series k (point k / n_cams, camera k % n_cams) is columns slot[2k] and slot[2k + 1].
    Ok(Tracks2d::measured(names, n_cams, t.rows.len(), |k, f| {
        let row = &t.rows[f];
        [row[slot[2 * k]], row[slot[2 * k + 1]]]
    }))
}

/// Writes 2D tracks as a DLTdv xypts file, NaN where a sample is missing.
pub fn write_xypts(
    w: &mut (impl Write + Send),
    t: &Tracks2d,
    style: HeaderStyle,
) -> std::io::Result<()> {
    let mut header = Vec::new();
    for (p, name) in t.point_names.iter().enumerate() {
        for c in 1..=t.n_cameras {
            match style {
                HeaderStyle::Legacy => {
                    header.push(format!("pt{}_cam{c}_X", p + 1));
                    header.push(format!("pt{}_cam{c}_Y", p + 1));
                }
                HeaderStyle::Named => {
                    header.push(format!("{name}_cam{c}_U"));
                    header.push(format!("{name}_cam{c}_V"));
                }
            }
        }
    }
    writeln!(w, "{}", header.join(","))?;
    write_rows(w, t.n_frames, |f, out| {
        for p in 0..t.n_points() {
            for c in 0..t.n_cameras {
                let uv = t.get(p, c, f).unwrap_or([f64::NAN; 2]);
                push_num(out, uv[0]);
                out.push(b',');
                push_num(out, uv[1]);
                out.push(b',');
            }
        }
        end_row(out);
    })
}

/// Ends a row rendered with a comma after every cell: the last comma becomes the newline.
fn end_row(out: &mut Vec<u8>) {
    if out.last() == Some(&b',') {
        out.pop();
    }
    out.push(b'\n');
}

/// Writes one row per frame of N values per point, as `values(point, frame)` gives them.
fn write_point_rows<const N: usize>(
    w: &mut (impl Write + Send),
    t: &Tracks3d,
    values: impl Fn(usize, usize) -> [f64; N] + Sync,
) -> std::io::Result<()> {
    write_rows(w, t.n_frames, |f, out| {
        for p in 0..t.n_points() {
            for v in values(p, f) {
                push_num(out, v);
                out.push(b',');
            }
        }
        end_row(out);
    })
}

/// Splits `<name>_<suffix>` at the last underscore.
fn split_suffix(col: &str) -> Option<(&str, &str)> {
    col.rsplit_once('_').filter(|(n, _)| !n.is_empty())
}

/// Reads xyzpts, optionally with its xyzres beside it. Samples are flagged measured: the file does
/// not say otherwise (wingfit's provenance file does, see `provenance::read_3d`).
pub fn read_xyzpts(path: &Path, xyzres: Option<&Path>) -> Result<Tracks3d> {
    let t = table::read(path, true)?;
    let mut interned = Names::default();
    let mut slot: Vec<[Option<usize>; 3]> = Vec::new();
    for (k, h) in t.header.iter().enumerate() {
        let bad = || {
            Error::parse(
                path,
                Some(1),
                Some(h),
                "expected an xyzpts column such as pt1_X",
            )
        };
        let (name, axis) = split_suffix(h).ok_or_else(bad)?;
        let a = match axis.to_ascii_uppercase().as_str() {
            "X" => 0,
            "Y" => 1,
            "Z" => 2,
            _ => return Err(bad()),
        };
        let p = interned.id(name);
        if slot.len() < interned.names.len() {
            slot.push([None; 3]);
        }
        if slot[p][a].replace(k).is_some() {
            return Err(Error::parse(
                path,
                Some(1),
                Some(h),
                "this column appears twice",
            ));
        }
    }
    let names = interned.names;
    let mut cols = Vec::with_capacity(names.len());
    for (p, s) in slot.iter().enumerate() {
        match s {
            [Some(x), Some(y), Some(z)] => cols.push([*x, *y, *z]),
            _ => {
                return Err(Error::parse(
                    path,
                    Some(1),
                    None,
                    format!("point `{}` lacks one of its _X, _Y, _Z columns", names[p]),
                ));
            }
        }
    }
    let res = match xyzres {
        Some(rp) => Some(read_xyzres(rp, &names, t.rows.len())?),
        None => None,
    };
    let mut out = Tracks3d::new(names, t.rows.len());
    for (f, row) in t.rows.iter().enumerate() {
        for (p, c) in cols.iter().enumerate() {
            let xyz = [row[c[0]], row[c[1]], row[c[2]]];
            if xyz.iter().all(|v| v.is_finite()) {
                out.set(
                    p,
                    f,
                    Sample3 {
                        xyz,
                        provenance: Provenance::Measured,
                        cameras: 0,
                        residual: res.as_ref().map_or(f64::NAN, |r| r[f][p]),
                    },
                );
            }
        }
    }
    Ok(out)
}

/// One value per point per frame, as in xyzres and xyzCI files.
pub struct PointTable<T> {
    /// The point names, in column order.
    pub names: Vec<String>,
    /// `[frame][point]`
    pub rows: Vec<Vec<T>>,
}

/// An xyzres file: the point names (from `<name>_dltres`) and the residuals.
pub fn read_residuals(path: &Path) -> Result<PointTable<f64>> {
    let t = table::read(path, true)?;
    let names = t
        .header
        .iter()
        .map(|h| {
            h.strip_suffix("_dltres")
                .filter(|n| !n.is_empty())
                .map(str::to_owned)
                .ok_or_else(|| {
                    Error::parse(
                        path,
                        Some(1),
                        Some(h),
                        "expected an xyzres column such as pt1_dltres",
                    )
                })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(PointTable {
        names,
        rows: t.rows,
    })
}

/// Residuals [frame][point] in the order of `names`.
fn read_xyzres(path: &Path, names: &[String], n_frames: usize) -> Result<Vec<Vec<f64>>> {
    let PointTable { names: have, rows } = read_residuals(path)?;
    let mut idx = Vec::with_capacity(names.len());
    for n in names {
        idx.push(
            have.iter().position(|h| h == n).ok_or_else(|| {
                Error::parse(path, Some(1), None, format!("no column `{n}_dltres`"))
            })?,
        );
    }
    if rows.len() != n_frames {
        return Err(Error::parse(
            path,
            None,
            None,
            format!("{} rows where xyzpts has {n_frames}", rows.len()),
        ));
    }
    Ok(rows
        .iter()
        .map(|r| idx.iter().map(|&k| r[k]).collect())
        .collect())
}

fn xyz_header(t: &Tracks3d, style: HeaderStyle, suffixes: &[&str]) -> String {
    let mut h = Vec::new();
    for (p, name) in t.point_names.iter().enumerate() {
        let n = match style {
            HeaderStyle::Legacy => format!("pt{}", p + 1),
            HeaderStyle::Named => name.clone(),
        };
        for s in suffixes {
            h.push(format!("{n}_{s}"));
        }
    }
    h.join(",")
}

/// Writes 3D tracks as a DLTdv xyzpts file (in the tracks' units), NaN where a sample is missing.
pub fn write_xyzpts(
    w: &mut (impl Write + Send),
    t: &Tracks3d,
    style: HeaderStyle,
) -> std::io::Result<()> {
    writeln!(w, "{}", xyz_header(t, style, &["X", "Y", "Z"]))?;
    write_point_rows(w, t, |p, f| t.get(p, f).xyz)
}

/// Writes each sample's reconstruction residual (pixels) as a DLTdv xyzres file.
pub fn write_xyzres(
    w: &mut (impl Write + Send),
    t: &Tracks3d,
    style: HeaderStyle,
) -> std::io::Result<()> {
    writeln!(w, "{}", xyz_header(t, style, &["dltres"]))?;
    write_point_rows(w, t, |p, f| [t.get(p, f).residual])
}

/// DLTdv's xyzCI: the half-width of the 95% interval per axis. Writes NaN where none was computed.
pub fn write_xyzci(
    w: &mut (impl Write + Send),
    t: &Tracks3d,
    style: HeaderStyle,
) -> std::io::Result<()> {
    writeln!(w, "{}", xyz_header(t, style, &["X+-CI", "Y+-CI", "Z+-CI"]))?;
    write_point_rows(w, t, |p, f| t.ci(p, f).unwrap_or([f64::NAN; 3]))
}

/// Reads an xyzCI file: the point names and the half-widths per axis.
pub fn read_xyzci(path: &Path) -> Result<PointTable<[f64; 3]>> {
    let t = table::read(path, true)?;
    if t.header.len() % 3 != 0 {
        return Err(Error::parse(
            path,
            Some(1),
            None,
            "an xyzCI file has three columns per point",
        ));
    }
    let mut names = Vec::new();
    for (k, h) in t.header.iter().enumerate() {
        let axis = ["X", "Y", "Z"][k % 3];
        let name = h
            .strip_suffix(&format!("_{axis}+-CI"))
            .filter(|n| !n.is_empty())
            .ok_or_else(|| {
                Error::parse(
                    path,
                    Some(1),
                    Some(h),
                    format!("expected `<point>_{axis}+-CI`"),
                )
            })?;
        if k % 3 == 0 {
            names.push(name.to_owned());
        } else if names.last().is_none_or(|n| n != name) {
            return Err(Error::parse(
                path,
                Some(1),
                Some(h),
                "the three columns of a point must be adjacent",
            ));
        }
    }
    let rows = t
        .rows
        .iter()
        .map(|r| r.chunks(3).map(|c| [c[0], c[1], c[2]]).collect())
        .collect();
    Ok(PointTable { names, rows })
}

/// Attaches an xyzCI file to tracks read from the matching xyzpts.
pub fn attach_xyzci(path: &Path, tracks: &mut Tracks3d) -> Result<()> {
    let PointTable { names, rows } = read_xyzci(path)?;
    if names != tracks.point_names || rows.len() != tracks.n_frames {
        return Err(Error::parse(
            path,
            None,
            None,
            format!(
                "{} points x {} frames, but the xyzpts has {} x {}",
                names.len(),
                rows.len(),
                tracks.n_points(),
                tracks.n_frames
            ),
        ));
    }
    let mut ci = vec![[f64::NAN; 3]; tracks.n_points() * tracks.n_frames];
    for (f, row) in rows.iter().enumerate() {
        for (p, v) in row.iter().enumerate() {
            ci[p * tracks.n_frames + f] = *v;
        }
    }
    tracks.ci = Some(ci);
    Ok(())
}

/// A camera started more than a million frames apart from the others is not one capture.
pub const MAX_OFFSET_FRAMES: f64 = 1e6;

/// Reads a DLTdv offsets file (`cam1_offset,cam2_offset,...`, in frames): one row for the whole
/// take or one per frame. Every offset must be finite and within `MAX_OFFSET_FRAMES`.
pub fn read_offsets(path: &Path) -> Result<Offsets> {
    let t = table::read(path, true)?;
    for (k, h) in t.header.iter().enumerate() {
        if *h != format!("cam{}_offset", k + 1) {
            return Err(Error::parse(
                path,
                Some(1),
                Some(h),
                format!("expected `cam{}_offset`", k + 1),
            ));
        }
    }
    if t.rows.is_empty() {
        return Err(Error::parse(
            path,
            None,
            None,
            "has a header but no rows: give one row of offsets for the whole take, or one per frame",
        ));
    }
    // DLTdv writes every offset, 0 where a camera is in step; a missing or absurd one is a
    // corrupt file, not a zero.
    for (r, row) in t.rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= MAX_OFFSET_FRAMES) {
                return Err(Error::parse(
                    path,
                    Some(t.lines[r]),
                    Some(&t.header[c]),
                    format!(
                        "`{v}` is not an offset: a camera's offset is a finite number of frames within ±{MAX_OFFSET_FRAMES}"
                    ),
                ));
            }
        }
    }
    let rows = t.rows;
    Ok(Offsets {
        n_cameras: t.header.len(),
        rows,
    })
}

/// Writes a DLTdv offsets file of `n_frames` rows; past the rows `o` has, its last row repeats
/// (0 when it has none).
pub fn write_offsets(w: &mut impl Write, o: &Offsets, n_frames: usize) -> std::io::Result<()> {
    let h: Vec<String> = (1..=o.n_cameras)
        .map(|c| format!("cam{c}_offset"))
        .collect();
    writeln!(w, "{}", h.join(","))?;
    for f in 0..n_frames {
        let r = o.rows.get(f).or(o.rows.last());
        let row: Vec<String> = (0..o.n_cameras)
            .map(|c| num(r.map_or(0.0, |r| r[c])))
            .collect();
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

/// The 11 x ncam coefficient file of DLTdv, easyWand and Argus: no header, one column per camera.
pub fn read_coefficients(path: &Path) -> Result<Vec<Dlt>> {
    let t = table::read(path, false)?;
    if t.rows.len() != 11 {
        return Err(Error::parse(
            path,
            None,
            None,
            format!(
                "a DLT coefficient file has 11 rows (one coefficient each) but this one has {}",
                t.rows.len()
            ),
        ));
    }
    let n = t.rows[0].len();
    let mut out = vec![Dlt([0.0; 11]); n];
    for (i, row) in t.rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::parse(
                    path,
                    Some(t.lines[i]),
                    Some(&format!("column {} (camera {})", c + 1, c + 1)),
                    "a DLT coefficient must be a finite number",
                ));
            }
            out[c].0[i] = *v;
        }
    }
    Ok(out)
}

/// Writes the 11 x ncam coefficient file, one column per camera in order.
pub fn write_coefficients(w: &mut impl Write, dlts: &[Dlt]) -> std::io::Result<()> {
    for i in 0..11 {
        let row: Vec<String> = dlts.iter().map(|d| num(d.0[i])).collect();
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_header_generations_parse_alike() {
        let old = "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y\n1,2,3,4\nNaN,NaN,5,6\n";
        let new = "wrist_cam1_U,wrist_cam1_V,wrist_cam2_U,wrist_cam2_V\n1,2,3,4\nNaN,NaN,5,6\n";
        let dir = std::env::temp_dir().join(format!("wingfit-hdr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
        std::fs::write(&a, old).unwrap();
        std::fs::write(&b, new).unwrap();
        let ta = read_xypts(&a).unwrap();
        let tb = read_xypts(&b).unwrap();
        assert_eq!(ta.point_names, ["pt1"]);
        assert_eq!(tb.point_names, ["wrist"]);
        assert_eq!((ta.n_cameras, ta.n_frames), (2, 2));
        assert_eq!(ta.get(0, 1, 1), Some([5.0, 6.0]));
        assert_eq!(ta.get(0, 0, 1), None);
        assert_eq!(tb.get(0, 1, 1), ta.get(0, 1, 1));
        let mut out = Vec::new();
        write_xypts(&mut out, &tb, HeaderStyle::Named).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), new);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn offsets_round_trip() {
        let o = Offsets {
            n_cameras: 3,
            rows: vec![vec![0.0, 2.0, -0.25], vec![0.0, 2.5, -0.25]],
        };
        let mut buf = Vec::new();
        write_offsets(&mut buf, &o, 3).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert!(text.starts_with("cam1_offset,cam2_offset,cam3_offset\n"));
        let path = std::env::temp_dir().join(format!("wingfit-off-{}.csv", std::process::id()));
        std::fs::write(&path, &buf).unwrap();
        let back = read_offsets(&path).unwrap();
        std::fs::remove_file(&path).ok();
        // A file shorter than the capture repeats its last row.
        assert_eq!(
            back.rows,
            vec![
                vec![0.0, 2.0, -0.25],
                vec![0.0, 2.5, -0.25],
                vec![0.0, 2.5, -0.25]
            ]
        );
    }

    #[test]
    fn xyzci_round_trips() {
        let mut t = Tracks3d::new(vec!["wrist".into(), "elbow".into()], 3);
        let mut ci = vec![[f64::NAN; 3]; 6];
        ci[1] = [0.001, 0.002, 0.003];
        ci[5] = [0.5, 0.25, 0.125];
        t.ci = Some(ci.clone());
        let mut buf = Vec::new();
        write_xyzci(&mut buf, &t, HeaderStyle::Named).unwrap();
        let path = std::env::temp_dir().join(format!("wingfit-ci-{}.csv", std::process::id()));
        std::fs::write(&path, &buf).unwrap();
        let mut u = Tracks3d::new(t.point_names.clone(), 3);
        attach_xyzci(&path, &mut u).unwrap();
        std::fs::remove_file(&path).ok();
        let got = u.ci.unwrap();
        for (a, b) in got.iter().flatten().zip(ci.iter().flatten()) {
            assert!(a == b || (a.is_nan() && b.is_nan()));
        }
    }

    #[test]
    fn ten_camera_columns_parse() {
        let split = |c| split_camera_column(c, "_cam");
        assert_eq!(split("pt3_cam10_Y"), Some(("pt3", 9, 1)));
        assert_eq!(split("my_cam_pt_cam2_U"), Some(("my_cam_pt", 1, 0)));
        assert_eq!(split("pt3_X"), None);
        assert_eq!(
            split_camera_column("wing_cam_10_x", "_cam_"),
            Some(("wing", 9, 0))
        );
    }
}
