//! The motion-capture world's formats beside DLTdv's:
//!
//! - [`trc`]: OpenSim / Pose2Sim TRC marker files (3D, tab separated);
//! - [`dlc`]: DeepLabCut 2D detection CSVs, one file per camera;
//! - [`named`]: CSVs of 3D landmarks whose columns are named by a pattern such as
//!   `{name}_rot_xyz_{axis}` (anipose's 3D CSV is one, `{name}_{axis}`).
//!
//! The format modules parse text into their own plain types and know nothing of wingfit's tracks
//! or files. This file owns what they share (the one [`Error`] type, and how a number is read and
//! written) and the step from them to wingfit's capture: [`read_points`] turns a file's text
//! into 3D tracks, naming the file in every error, and [`trc_of`] turns tracks into a TRC.
//! Numbers are written with Rust's shortest round-trip formatting (`{}`) and read with
//! `str::parse::<f64>`, so a value written and read back is the same `f64`, bit for bit.
//! Readers take the whole text (`&str`): callers own the files, and name them in their own errors.

/// Returns an [`Error::Parse`] at a line (1-based), with an optional field, its message made by
/// `format!` from the remaining arguments. Defined before the modules, which use it.
macro_rules! fail {
    ($line:expr, $field:expr, $($message:tt)+) => {
        return Err($crate::formats::mocap::Error::at($line, $field, format!($($message)+)))
    };
}

pub mod dlc;
pub mod named;
pub mod trc;

/// Every failure of this crate. `Display` gives the message for the user (without a file name,
/// which the caller adds).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// A problem at a known line of the input.
    #[error("line {line}{}: {message}", field.as_ref().map_or(String::new(), |f| format!(", field `{f}`")))]
    Parse {
        /// The line, 1-based, as an editor shows it.
        line: usize,
        /// The column or field, when one is at fault (clipped to 80 characters).
        field: Option<String>,
        /// What is wrong (clipped to 600 characters).
        message: String,
    },
    /// A column pattern (see [`named::read`]) that cannot name landmarks. It is not part of the
    /// file, so it has no line.
    #[error("column pattern `{pattern}`: {message}")]
    Pattern {
        /// The pattern as given (clipped to 80 characters).
        pattern: String,
        /// What is wrong with it.
        message: String,
    },
}

impl Error {
    /// A [`Error::Parse`] at `line` (1-based); over-long fields and messages are clipped so that a
    /// 30 MB cell quoted in a message stays readable.
    pub(crate) fn at(line: usize, field: Option<&str>, message: impl Into<String>) -> Self {
        Error::Parse {
            line,
            field: field.map(|f| clip(f, 80)),
            message: clip(&message.into(), 600),
        }
    }

    /// The line the error is at, when it is at one.
    pub fn line(&self) -> Option<usize> {
        match self {
            Error::Parse { line, .. } => Some(*line),
            Error::Pattern { .. } => None,
        }
    }
}

/// `s`, cut to `max` characters with a note of how many were left out.
pub(crate) fn clip(s: &str, max: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        return s.to_owned();
    }
    let kept: String = s.chars().take(max).collect();
    format!("{kept}… ({} more characters)", n - max)
}

/// A cell quoted in a message, clipped short: the message must leave room for what is wrong.
pub(crate) fn quote(cell: &str) -> String {
    format!("`{}`", clip(cell, 40))
}

/// One numeric cell: `None` when empty or NaN (the formats' two spellings of "missing"), else a
/// finite number. Infinities are refused rather than dropped: no coordinate, time or likelihood
/// is infinite, so one is a corrupt cell. The error is the message only; callers add line and field.
pub(crate) fn value(cell: &str) -> Result<Option<f64>, String> {
    if cell.is_empty() {
        return Ok(None);
    }
    match cell.parse::<f64>() {
        Ok(v) if v.is_nan() => Ok(None),
        Ok(v) if v.is_finite() => Ok(Some(v)),
        Ok(_) => Err(format!(
            "{} is not a finite number (an empty cell or NaN marks a missing value)",
            quote(cell)
        )),
        Err(_) => Err(format!("{} is not a number", quote(cell))),
    }
}

/// Three cells read as one point's values (`field(a)` names cell `a` in errors).
pub(crate) fn values3(
    line: usize,
    cells: [&str; 3],
    field: impl Fn(usize) -> String,
) -> Result<[Option<f64>; 3], Error> {
    let mut v = [None; 3];
    for (a, cell) in cells.into_iter().enumerate() {
        v[a] = value(cell).map_err(|m| Error::at(line, Some(&field(a)), m))?;
    }
    Ok(v)
}

/// The three values when all are present: a point with any of them missing is missing as a
/// whole (OpenSim reads TRC so, and a 3D point with one axis is no position).
pub(crate) fn all3(v: [Option<f64>; 3]) -> Option<[f64; 3]> {
    match v {
        [Some(a), Some(b), Some(c)] => Some([a, b, c]),
        _ => None,
    }
}

/// The field name of a column given by its 0-based index: `column 4` for index 3.
pub(crate) fn col(c: usize) -> String {
    format!("column {}", c + 1)
}

/// The three cells of a point as written: empty when it is missing, and when any value is not
/// finite (which the readers would drop or refuse).
pub(crate) fn write3(v: Option<[f64; 3]>) -> [String; 3] {
    match v.filter(|p| p.iter().all(|x| x.is_finite())) {
        Some(p) => p.map(num),
        None => Default::default(),
    }
}

/// `records` as CSV text, cells quoted where they need it (a comma or quote in a name).
pub(crate) fn to_csv<R, S>(records: impl IntoIterator<Item = R>) -> String
where
    R: IntoIterator<Item = S>,
    S: AsRef<[u8]>,
{
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing into a Vec cannot fail, and the cells come from `&str`s, so the text is UTF-8.
    for r in records {
        w.write_record(r)
            .expect("writing CSV to memory cannot fail");
    }
    let bytes = w.into_inner().expect("writing CSV to memory cannot fail");
    String::from_utf8(bytes).expect("CSV written from UTF-8 cells is UTF-8")
}

/// A number as written: Rust's shortest representation that parses back to the same bits.
pub(crate) fn num(v: f64) -> String {
    format!("{v}")
}

/// The records of a comma-separated text with their 1-based lines, cells trimmed, blank lines
/// skipped. Shared by the two CSV formats; a CSV syntax error names its line.
pub(crate) fn csv_rows(
    text: &str,
) -> impl Iterator<Item = Result<(usize, csv::StringRecord), Error>> + '_ {
    // A BOM (Excel on Windows) would otherwise become part of the first header cell.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes())
        .into_records()
        .map(|r| match r {
            Ok(rec) => Ok((rec.position().map_or(1, |p| p.line() as usize), rec)),
            Err(e) => {
                let line = e.position().map_or(1, |p| p.line() as usize);
                Err(Error::at(line, None, format!("not valid CSV: {e}")))
            }
        })
        .filter(|r| !matches!(r, Ok((_, rec)) if rec.iter().all(str::is_empty)))
}

/// The 3D text formats [`read_points`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointsFormat {
    /// An OpenSim / Pose2Sim TRC file.
    Trc,
    /// anipose's 3D CSV (`name_x, name_y, name_z, name_error, name_ncams, name_score`).
    Anipose,
    /// A CSV whose columns the session's `columns` pattern names.
    Named,
}

/// The text's layout when it is one of [`PointsFormat`]'s, from its first line and `columns`
/// (the session's pattern, which makes any CSV a named-column one); None for a DLTdv xyzpts.
pub fn points_format(text: &str, columns: Option<&str>) -> Option<PointsFormat> {
    let first = text.lines().next().unwrap_or("");
    if first.starts_with("PathFileType") {
        Some(PointsFormat::Trc)
    } else if columns.is_some() {
        Some(PointsFormat::Named)
    } else if first.split(',').any(|c| c.trim().ends_with("_ncams"))
        && first.split(',').any(|c| c.trim().ends_with("_error"))
    {
        Some(PointsFormat::Anipose)
    } else {
        None
    }
}

/// anipose names its columns so.
const ANIPOSE_COLUMNS: &str = "{name}_{axis}";

/// 3D points in `format` from `text` (the file at `path`, named in errors), in the TRC file's own
/// unit; the CSV formats state none and are taken to be in `csv_unit`. Every sample is measured:
/// these files do not say which of their samples their makers filled. anipose's `_error`,
/// `_ncams` and `_score` columns are not read (the residual is NaN, as for any 3D file).
pub fn read_points(
    path: &std::path::Path,
    text: &str,
    format: PointsFormat,
    columns: Option<&str>,
    csv_unit: crate::capture::LengthUnit,
) -> crate::Result<crate::capture::Tracks3d> {
    use crate::capture::{LengthUnit, Provenance, Sample3, Tracks3d};

    let named = |e: Error| at(path, e);
    let (names, frames, fps, unit) = match format {
        PointsFormat::Trc => {
            let t = trc::read(text).map_err(named)?;
            // The reader accepts only these three spellings.
            let unit = LengthUnit::parse(&t.units).unwrap_or(LengthUnit::M);
            (t.names, t.frames, Some(t.rate_hz), unit)
        }
        PointsFormat::Anipose | PointsFormat::Named => {
            let pattern = columns.unwrap_or(ANIPOSE_COLUMNS);
            let n = named::read(text, pattern).map_err(named)?;
            (n.names, n.frames, None, csv_unit)
        }
    };
    let mut t = Tracks3d::new(names, frames.len());
    t.units = unit;
    t.fps = fps;
    for (f, row) in frames.iter().enumerate() {
        for (p, xyz) in row.iter().enumerate() {
            if let Some(xyz) = xyz {
                t.set(
                    p,
                    f,
                    Sample3 {
                        xyz: *xyz,
                        provenance: Provenance::Measured,
                        cameras: 0,
                        residual: f64::NAN,
                    },
                );
            }
        }
    }
    Ok(t)
}

/// `t` as a TRC file's content, in `t.units`, frames numbered from 1 at `t.fps` (1 Hz when the
/// tracks carry none). TRC has no place for provenance, so filled samples are left out as gaps,
/// except in the points `estimated` names, which are estimates as a whole (a fit's joints, their
/// names say so); the second value counts what was left out. Smoothed samples (measured, then
/// smoothed) are written.
pub fn trc_of(
    t: &crate::capture::Tracks3d,
    estimated: impl Fn(usize) -> bool,
) -> (trc::Trc, usize) {
    use crate::capture::Provenance;
    let rate = t.fps.unwrap_or(1.0);
    let mut left_out = 0;
    let frames = (0..t.n_frames)
        .map(|f| {
            (0..t.n_points())
                .map(|p| {
                    let s = t.get(p, f);
                    match s.provenance {
                        Provenance::Missing => None,
                        Provenance::Filled if !estimated(p) => {
                            left_out += 1;
                            None
                        }
                        _ => Some(s.xyz),
                    }
                })
                .collect()
        })
        .collect();
    let trc = trc::Trc {
        rate_hz: rate,
        camera_rate_hz: rate,
        units: t.units.as_str().to_owned(),
        names: t.point_names.clone(),
        first_frame: 1,
        frames,
        times: (0..t.n_frames).map(|f| f as f64 / rate).collect(),
    };
    (trc, left_out)
}

/// 2D tracks from one DeepLabCut CSV per camera (`files`, in DLT column order), pixels in
/// DeepLabCut's convention (top-left origin, first pixel centre at 0). A detection below
/// `likelihood` is left out as a gap: gap filling fills it and flags it filled, as any gap. Every
/// file must track the same bodyparts (the first file's order names the points); the frames are
/// the union of the files' frame numbers. Also returns, per file, a note of how many detections
/// fell below the likelihood, for the run's warnings.
pub fn read_dlc(
    files: &[std::path::PathBuf],
    likelihood: f64,
) -> crate::Result<(crate::capture::Tracks2d, Vec<String>)> {
    use crate::capture::{Provenance, Tracks2d};
    let mut read = Vec::with_capacity(files.len());
    for path in files {
        let text = crate::formats::read_text(path)?;
        let d = dlc::read(&text).map_err(|e| at(path, e))?;
        if let Some((first, d0)) = files.first().zip(read.first())
            && !same_parts(d0, &d)
        {
            let d0: &dlc::Dlc = d0;
            return Err(crate::Error::parse(
                path,
                Some(2),
                Some("bodyparts"),
                format!(
                    "its bodyparts ({}) are not those of {} ({}): every camera's file tracks the same points",
                    d.parts.join(", "),
                    first.display(),
                    d0.parts.join(", ")
                ),
            ));
        }
        read.push(d);
    }
    let names = read[0].parts.clone();
    // Frame numbers come from the rows (or image names): a gap of a few empty frames is normal,
    // one that would allocate far more frames than the files have rows is a damaged file.
    for (d, path) in read.iter().zip(files) {
        let last = d.frames.iter().copied().max().unwrap_or(0);
        if last > 10 * d.frames.len() + 1000 {
            return Err(crate::Error::parse(
                path,
                None,
                Some("index"),
                format!(
                    "its frame numbers reach {last} over {} rows: not a take's frames",
                    d.frames.len()
                ),
            ));
        }
    }
    let n_frames = read
        .iter()
        .flat_map(|d| d.frames.iter().map(|f| f + 1))
        .max()
        .unwrap_or(0);
    let mut t = Tracks2d::new(names.clone(), files.len(), n_frames);
    let mut notes = Vec::new();
    for (camera, (d, path)) in read.iter().zip(files).enumerate() {
        let column: Vec<usize> = names
            .iter()
            .map(|n| d.parts.iter().position(|p| p == n).unwrap_or(0))
            .collect();
        let mut dropped = 0;
        for (row, frame) in d.samples.iter().zip(&d.frames) {
            for (point, &c) in column.iter().enumerate() {
                match row[c] {
                    Some(s) if s.likelihood >= likelihood => {
                        t.set(point, camera, *frame, s.xy, Provenance::Measured)
                    }
                    Some(_) => dropped += 1,
                    None => {}
                }
            }
        }
        if dropped > 0 {
            notes.push(format!(
                "{}: {dropped} detections below likelihood {likelihood} were left out as gaps",
                path.display()
            ));
        }
    }
    Ok((t, notes))
}

/// Whether two files track the same bodyparts, in any order.
fn same_parts(a: &dlc::Dlc, b: &dlc::Dlc) -> bool {
    let mut x = a.parts.clone();
    let mut y = b.parts.clone();
    x.sort();
    y.sort();
    x == y
}

/// A format error as wingfit's, the file named.
fn at(path: &std::path::Path, e: Error) -> crate::Error {
    match e {
        Error::Parse {
            line,
            field,
            message,
        } => crate::Error::parse(path, Some(line), field.as_deref(), message),
        other => crate::Error::parse(path, None, None, other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_and_missing_cells() {
        assert_eq!(value(""), Ok(None));
        for nan in ["NaN", "nan", "-nan", "NAN"] {
            assert_eq!(value(nan), Ok(None), "{nan}");
        }
        assert_eq!(value("-0"), Ok(Some(-0.0)));
        assert!(value("inf").unwrap_err().contains("not a finite number"));
        assert!(value("1,5").unwrap_err().contains("not a number"));
    }

    #[test]
    fn numbers_round_trip_bit_for_bit() {
        for v in [
            0.1 + 0.2,
            -0.0,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e21,
            1e-7,
            -13.05452443,
        ] {
            assert_eq!(num(v).parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
    }

    #[test]
    fn errors_name_line_and_field() {
        let e = Error::at(7, Some("RHip X"), "`a` is not a number");
        assert_eq!(e.to_string(), "line 7, field `RHip X`: `a` is not a number");
        assert_eq!(e.line(), Some(7));
        let long = Error::at(1, None, "x".repeat(700));
        assert!(long.to_string().contains("(100 more characters)"));
    }
}
