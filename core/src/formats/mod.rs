//! Capture interchange formats: DLTdv CSV (xypts, xyzpts, xyzres, offsets, xyzCI, coefficient files),
//! Argus Clicker xypts, easyWand/Argus camera profiles, anipose calibration.toml lenses, calibration-object CSVs, and wingfit's own
//! provenance files. Readers take a path so that every error names the file, the line and the field;
//! writers take any `Write`, so the binary decides how files are made (atomically).

pub mod anipose;
pub mod argus;
pub mod c3d;
pub mod calib;
pub mod dltdv;
pub mod fit_dir;
pub mod manifest;
pub mod mocap;
pub(crate) mod number;
pub mod profile;
pub mod provenance;
mod table;
pub(crate) mod toml_lines;

use std::cell::RefCell;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// 2D tracks from a DLTdv (either header generation) or an Argus Clicker xypts file, told apart by
/// the header, with the file read once.
pub fn read_2d(path: &Path) -> Result<crate::capture::tracks::Tracks2d> {
    let t = table::read(path, true)?;
    let tracks = if t.header.first().is_some_and(|h| h.contains("_cam_")) {
        argus::xypts_from_table(path, &t)
    } else {
        dltdv::xypts_from_table(path, &t)
    };
    let size = t.rows.len() * t.header.len() * std::mem::size_of::<f64>();
    drop_aside(t, size);
    tracks
}

/// Frees `v` on a thread of its own when it is large, so that giving a large file's buffers
/// back to the system (a few tens of ms per hundred MB, on one core) overlaps the work after
/// the read instead of preceding it.
/// `size` is about how many bytes `v` holds; below 8 MB a thread costs more than it saves.
fn drop_aside<T: Send + 'static>(v: T, size: usize) {
    if size < 8 << 20 {
        return;
    }
    // A thread that cannot be started drops `v` here, with the closure that holds it.
    let _ = std::thread::Builder::new()
        .name("wingfit-drop".into())
        .spawn(move || drop(v));
}

/// A numeric CSV with a header (a fit directory's kinematics.csv, mesh.csv, residuals.csv):
/// its column names and rows, NaN where a cell is `NaN` or empty. Err names the file and line of
/// a cell that is not a number or a row of another width.
pub fn read_numeric_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let t = table::read(path, true)?;
    Ok((t.header, t.rows))
}

/// 3D points from a DLTdv xyzpts file or, told apart by their content, a C3D, TRC, anipose or
/// (with `columns`) named-column CSV file. A C3D or TRC file states its unit; a CSV is taken to
/// be in `csv_unit`. With `to`, the points are converted to it; without, they keep the file's
/// unit. `Tracks3d::units` says which.
pub fn read_3d(
    path: &Path,
    columns: Option<&str>,
    csv_unit: crate::capture::LengthUnit,
    to: Option<crate::capture::LengthUnit>,
) -> Result<crate::capture::Tracks3d> {
    let bytes = read_bytes(path)?;
    let t = if c3d::is_c3d(&bytes) {
        c3d::read_points(path, &bytes)?
    } else {
        // A TRC file is text that `sniff` names, so that the 2D readers refuse it by name.
        if !bytes.starts_with(TRC_MAGIC) {
            refuse_other(path, &bytes)?;
        }
        let text = decode(path, bytes.into_vec())?;
        match mocap::points_format(&text, columns) {
            Some(format) => mocap::read_points(path, &text, format, columns, csv_unit)?,
            None => {
                // The file is in memory already: the xyzpts reader reads it from there.
                let mut t = with_bytes(path, text.into_bytes(), || dltdv::read_xyzpts(path, None))?;
                t.units = csv_unit;
                t
            }
        }
    };
    Ok(match to {
        Some(to) => t.in_units(to),
        None => t,
    })
}

/// The 3D files `write_3d` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointsFile {
    /// A DLTdv xyzpts CSV (names as headers), with no place for provenance: pair it with
    /// `provenance::write_3d`.
    Xyzpts,
    /// An OpenSim TRC file: it has no place for provenance, so filled samples are written as gaps.
    Trc,
    /// A C3D file: provenance in the residuals (see `c3d::PROVENANCE`).
    C3d,
}

/// `t` as a file of `kind`, in `t.units`; and how many filled samples the format could not flag
/// and so left out (TRC only).
pub fn write_3d(t: &crate::capture::Tracks3d, kind: PointsFile) -> Result<(Vec<u8>, usize)> {
    Ok(match kind {
        PointsFile::Xyzpts => {
            let mut w = Vec::new();
            dltdv::write_xyzpts(&mut w, t, dltdv::HeaderStyle::Named)
                .map_err(|e| Error::invalid(format!("writing xyzpts: {e}")))?;
            (w, 0)
        }
        PointsFile::Trc => {
            let (trc, left_out) = mocap::trc_of(t, |_| false);
            (mocap::trc::write(&trc).into_bytes(), left_out)
        }
        PointsFile::C3d => (c3d::write(&c3d::c3d_of(t)), 0),
    })
}

/// The largest input file read, in bytes (1 GiB unless the binary sets it: `--max-input-mb`).
static INPUT_LIMIT: AtomicU64 = AtomicU64::new(1 << 30);

/// Sets the largest input file read, in bytes, for every thread; a larger file is an error.
pub fn set_input_limit(bytes: u64) {
    INPUT_LIMIT.store(bytes, Ordering::Relaxed);
}

/// An input file's bytes, read once. A large regular file is mapped rather than copied: reading
/// it meant a buffer of its size faulted in, zeroed and filled by the kernel's copy (about a
/// third of `wingfit reconstruct`'s system time on a 135 MB xypts), where a mapping shares the
/// page cache's own pages. Cloning shares the bytes.
#[derive(Clone)]
pub struct Input(std::sync::Arc<Held>);

enum Held {
    Read(Vec<u8>),
    /// The file's pages, mapped read-only. wingfit never writes an input; another program that
    /// truncates the file while it is read ends the process with SIGBUS, as it would ripgrep's,
    /// which maps its large inputs for the same reason.
    Mapped(memmap2::Mmap),
}

impl std::ops::Deref for Input {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match &*self.0 {
            Held::Read(v) => v,
            Held::Mapped(m) => m,
        }
    }
}

impl From<Vec<u8>> for Input {
    fn from(v: Vec<u8>) -> Self {
        Input(std::sync::Arc::new(Held::Read(v)))
    }
}

impl Input {
    /// The bytes as a vector: without a copy when they were read and are not shared.
    pub fn into_vec(self) -> Vec<u8> {
        match std::sync::Arc::try_unwrap(self.0) {
            Ok(Held::Read(v)) => v,
            Ok(Held::Mapped(m)) => m.to_vec(),
            Err(shared) => Input(shared).to_vec(),
        }
    }
}

thread_local! {
    /// An input already in memory, read in place of its path (see `with_bytes`).
    static IN_MEMORY: RefCell<Option<(PathBuf, Input)>> = const { RefCell::new(None) };
}

/// Runs `f` with `path` read from `bytes` instead of the file system: for a reader of a stream
/// that cannot be read twice (`wingfit info` on a pipe), and for the fuzz tests.
pub fn with_bytes<T>(path: &Path, bytes: impl Into<Input>, f: impl FnOnce() -> T) -> T {
    let before = IN_MEMORY.with(|m| m.replace(Some((path.to_owned(), bytes.into()))));
    let out = f();
    IN_MEMORY.with(|m| *m.borrow_mut() = before);
    out
}

/// Files from this size on are mapped (see `Input`); a smaller one costs more to map than to read.
const MAP_FROM: u64 = 32 << 20;

/// The bytes of an input file, read once, up to the input limit.
pub fn read_bytes(path: &Path) -> Result<Input> {
    if let Some(b) = IN_MEMORY.with(|m| {
        m.borrow()
            .as_ref()
            .filter(|(p, _)| p == path)
            .map(|(_, b)| b.clone())
    }) {
        return Ok(b);
    }
    let io = |error| Error::Io {
        path: path.to_owned(),
        error,
    };
    let limit = INPUT_LIMIT.load(Ordering::Relaxed);
    let too_large = || {
        Error::parse(
            path,
            None,
            None,
            format!(
                "is larger than the input limit of {} MB (raise it with --max-input-mb)",
                limit >> 20
            ),
        )
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().ok();
    if meta.as_ref().is_some_and(|m| m.is_dir()) {
        return Err(Error::parse(path, None, None, "is a folder, not a file"));
    }
    let size = meta.as_ref().map_or(0, |m| m.len());
    if meta.as_ref().is_some_and(|m| m.is_file()) && size >= MAP_FROM {
        // SAFETY: the map is read-only and wingfit never writes its inputs (see `Held::Mapped`).
        // A file system that cannot map falls back to reading below.
        if let Ok(map) = unsafe { memmap2::Mmap::map(&file) } {
            // As below: a file that is not text is named, however large, before the limit.
            if !named_on_sight(&map) && map.len() as u64 > limit {
                return Err(too_large());
            }
            return Ok(Input(std::sync::Arc::new(Held::Mapped(map))));
        }
    }
    // Sized once from the file's length: growing by doubling would copy a large file twice.
    let capacity = size.min(limit).saturating_add(1);
    let mut bytes = Vec::with_capacity(usize::try_from(capacity).unwrap_or(0));
    // The first block tells a binary file (or /dev/zero) from text before the rest is read: a
    // file wingfit reads none of (an image, an archive) is named from it; C3D and TRC files are
    // read whole.
    (&file).take(64 << 10).read_to_end(&mut bytes).map_err(io)?;
    if named_on_sight(&bytes) {
        return Ok(bytes.into());
    }
    // The rest (all of a small file, or a pipe), up to the limit.
    let read = bytes.len() as u64;
    (&file)
        .take((limit + 1).saturating_sub(read))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes.into())
}

const TRC_MAGIC: &[u8] = b"PathFileType";

/// Whether a file starting with `head` is one wingfit reads none of, which its readers refuse
/// by name (see `sniff`): C3D and TRC files, which `sniff` names too, are read.
fn named_on_sight(head: &[u8]) -> bool {
    sniff(head).is_some() && !c3d::is_c3d(head) && !head.starts_with(TRC_MAGIC)
}

/// What a file that is not one of the text tables wingfit reads appears to be, from its first
/// bytes: so that a C3D or TRC file is named, not reported as a parse error on line 1.
pub fn sniff(bytes: &[u8]) -> Option<&'static str> {
    let head = &bytes[..bytes.len().min(512)];
    // C3D: byte 2 of the header is 0x50 (the parameter block's key), byte 1 its block number.
    if c3d::is_c3d(head) {
        return Some(
            "this is a C3D motion-capture file: 3D points, which a session reads as `xyzpts`",
        );
    }
    if head.starts_with(TRC_MAGIC) {
        return Some(
            "this is a TRC marker file (OpenSim/Motion Analysis): 3D points, which a session reads as `xyzpts`",
        );
    }
    if head.starts_with(b"\xff\xfe") || head.starts_with(b"\xfe\xff") {
        return Some("UTF-16 text (save it as UTF-8)");
    }
    for (magic, what) in [
        (&b"\x89PNG"[..], "a PNG image"),
        (b"\xff\xd8\xff", "a JPEG image"),
        (b"glTF", "a binary glTF (glb) file"),
        (b"PK\x03\x04", "a zip archive (an .xlsx workbook, say)"),
        (b"\xd0\xcf\x11\xe0", "an old Excel/Office file"),
        (b"%PDF", "a PDF"),
        (
            b"MATLAB",
            "a MATLAB .mat file (save the table as CSV from MATLAB)",
        ),
        (b"\x1f\x8b", "a gzip file (decompress it first)"),
        (
            b"\x89HDF\r\n\x1a\n",
            "an HDF5 file, such as DeepLabCut's or SLEAP's .h5 (wingfit reads DeepLabCut's CSV: save it with `save_as_csv=True`, or for SLEAP export the analysis as CSV)",
        ),
    ] {
        if head.starts_with(magic) {
            return Some(what);
        }
    }
    if head.contains(&0) {
        return Some("a binary file, not text");
    }
    None
}

/// An input file as UTF-8 text, a leading byte-order mark dropped. Err names what a binary file
/// appears to be (see `sniff`), or the line where the text stops being UTF-8.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = read_bytes(path)?;
    refuse_other(path, &bytes)?;
    decode(path, bytes.into_vec())
}

/// Err when `bytes` are not one of the text tables wingfit reads (see `sniff`).
fn refuse_other(path: &Path, bytes: &[u8]) -> Result<()> {
    match sniff(bytes) {
        Some(what) => {
            let what = if what.starts_with("this is") {
                what.to_owned()
            } else {
                format!("this is {what}; wingfit reads text files (CSV, TOML)")
            };
            Err(Error::parse(path, None, None, what))
        }
        None => Ok(()),
    }
}

/// `bytes` as UTF-8 text, a leading byte-order mark dropped.
fn decode(path: &Path, bytes: Vec<u8>) -> Result<String> {
    let text = String::from_utf8(bytes).map_err(|e| not_utf8(path, e.as_bytes()))?;
    Ok(text
        .strip_prefix('\u{feff}')
        .map(str::to_owned)
        .unwrap_or(text))
}

/// `bytes` checked to be UTF-8 text (in parallel blocks for a large file), a leading byte-order
/// mark dropped: `decode` without the copy into a `String`, for the table parser.
fn utf8_text<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a [u8]> {
    const BLOCK: usize = 4 << 20;
    let valid = if bytes.len() < 2 * BLOCK {
        std::str::from_utf8(bytes).is_ok()
    } else {
        // Blocks start where a character does (never on a continuation byte 0b10xx_xxxx), so
        // that the text is valid exactly when every block is.
        let mut starts = vec![0];
        let mut at = BLOCK;
        while at < bytes.len() {
            while at < bytes.len() && bytes[at] & 0xc0 == 0x80 {
                at += 1;
            }
            starts.push(at);
            at += BLOCK;
        }
        starts.push(bytes.len());
        use rayon::prelude::*;
        starts
            .par_windows(2)
            .all(|w| std::str::from_utf8(&bytes[w[0]..w[1].max(w[0])]).is_ok())
    };
    if !valid {
        return Err(not_utf8(path, bytes));
    }
    Ok(bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(bytes))
}

/// The error of text that is not UTF-8, naming the line where it stops being so.
#[cold]
fn not_utf8(path: &Path, bytes: &[u8]) -> Error {
    let at = std::str::from_utf8(bytes).map_or_else(|e| e.valid_up_to(), |_| bytes.len());
    let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
    Error::parse(
        path,
        Some(line),
        None,
        "the file is not UTF-8 text (save it as UTF-8; Latin-1 or UTF-16 files are not read)",
    )
}

pub(crate) use number::num;
