//! Capture interchange formats: DLTdv CSV (xypts, xyzpts, xyzres, offsets, xyzCI, coefficient files),
//! Argus Clicker xypts, easyWand/Argus camera profiles, anipose calibration.toml lenses, calibration-object CSVs, and wingfit's own
//! provenance files. Readers take a path so that every error names the file, the line and the field;
//! writers take any `Write`, so the binary decides how files are made (atomically).

pub mod anipose;
pub mod argus;
pub mod calib;
pub mod dltdv;
pub mod fit_dir;
pub mod manifest;
pub mod profile;
pub mod provenance;
mod table;

use std::path::Path;

use crate::error::{Error, Result};

/// 2D tracks from a DLTdv (either header generation) or an Argus Clicker xypts file, told apart by
/// the header, with the file read once.
pub fn read_2d(path: &Path) -> Result<crate::tracks::Tracks2d> {
    let t = table::read(path, true)?;
    if t.header.first().is_some_and(|h| h.contains("_cam_")) {
        argus::xypts_from_table(path, &t)
    } else {
        dltdv::xypts_from_table(path, &t)
    }
}

pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    let text = String::from_utf8(bytes)
        .map_err(|_| Error::parse(path, None, None, "the file is not UTF-8 text"))?;
    Ok(text
        .strip_prefix('\u{feff}')
        .map(str::to_owned)
        .unwrap_or(text))
}

/// Formats a number for CSV: NaN as DLTdv writes it, otherwise the shortest exact representation.
pub(crate) fn num(v: f64) -> String {
    if v.is_nan() {
        "NaN".to_owned()
    } else {
        format!("{v}")
    }
}
