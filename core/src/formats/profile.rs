//! easyWand / Argus camera profiles (`*_profile.txt`): one line per camera, 12 space-separated
//! columns `cam f W H cx cy AR k1 k2 t1 t2 k3`, focal length and principal point in pixels.
//! AR is taken as fy / fx (it is 1 in every file we have seen).
//! It owns reading these files (nothing here writes them); which camera takes which row is
//! `capture::lens`'s and `session::cameras`'.

use std::path::Path;

use crate::capture::camera::Distortion;
use crate::error::{Error, Result};

/// One line of a profile: a camera's intrinsics and lens, in that camera's image convention.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// The camera number as written (1-based).
    pub camera: usize,
    /// Focal length, pixels.
    pub f: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Principal point, horizontal, pixels.
    pub cx: f64,
    /// Principal point, vertical, pixels (in the profile's own image convention).
    pub cy: f64,
    /// Pixel aspect ratio, taken as fy / fx.
    pub aspect: f64,
    /// Second-order radial distortion coefficient (OpenCV's k1).
    pub k1: f64,
    /// Fourth-order radial distortion coefficient (OpenCV's k2).
    pub k2: f64,
    /// First tangential distortion coefficient (OpenCV's p1).
    pub t1: f64,
    /// Second tangential distortion coefficient (OpenCV's p2).
    pub t2: f64,
    /// Sixth-order radial distortion coefficient (OpenCV's k3).
    pub k3: f64,
}

impl Profile {
    /// The lens as a `Distortion`: fx = f, fy = f x AR, t1 and t2 as p1 and p2.
    pub fn distortion(&self) -> Distortion {
        Distortion {
            fx: self.f,
            fy: self.f * self.aspect,
            cx: self.cx,
            cy: self.cy,
            k1: self.k1,
            k2: self.k2,
            p1: self.t1,
            p2: self.t2,
            k3: self.k3,
        }
    }
}

const COLUMNS: [&str; 12] = [
    "cam", "f", "W", "H", "cx", "cy", "AR", "k1", "k2", "t1", "t2", "k3",
];

/// Every line of a profile file, in file order (blank lines skipped). Err names the line and the
/// column of a bad value; an empty file is an error.
pub fn read(path: &Path) -> Result<Vec<Profile>> {
    let text = super::read_text(path)?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let cells: Vec<&str> = line.split_whitespace().collect();
        if cells.is_empty() {
            continue;
        }
        if cells.len() != 12 {
            return Err(Error::parse(
                path,
                Some(line_no),
                None,
                format!(
                    "{} columns; a camera profile line has 12: {}",
                    cells.len(),
                    COLUMNS.join(" ")
                ),
            ));
        }
        let mut v = [0.0; 12];
        for (k, c) in cells.iter().enumerate() {
            v[k] = c
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    Error::parse(
                        path,
                        Some(line_no),
                        Some(COLUMNS[k]),
                        format!("`{c}` is not a number"),
                    )
                })?;
        }
        let whole = |k: usize| -> Result<u32> {
            (v[k] >= 0.0 && v[k].fract() == 0.0 && v[k] <= u32::MAX as f64)
                .then_some(v[k] as u32)
                .ok_or_else(|| {
                    Error::parse(
                        path,
                        Some(line_no),
                        Some(COLUMNS[k]),
                        "must be a whole number",
                    )
                })
        };
        out.push(Profile {
            camera: whole(0)? as usize,
            f: v[1],
            width: whole(2)?,
            height: whole(3)?,
            cx: v[4],
            cy: v[5],
            aspect: v[6],
            k1: v[7],
            k2: v[8],
            t1: v[9],
            t2: v[10],
            k3: v[11],
        });
    }
    if out.is_empty() {
        return Err(Error::parse(path, None, None, "the file is empty"));
    }
    Ok(out)
}
