//! anipose / Pose2Sim `calibration.toml`: one table per camera with `name`, `size` [W, H], `matrix`
//! (K), `distortions` (OpenCV k1 k2 p1 p2 k3), `rotation` (Rodrigues) and `translation`, in OpenCV's
//! image convention (top-left origin, first pixel centre at 0). Only the lens is read: wingfit's
//! cameras come from the DLT.
//! It owns this file's parsing and the conversion to a `Distortion`; which camera gets which lens
//! is `session::cameras`'. It imports nothing of `wing`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::capture::camera::{Distortion, ImageConvention, Origin, PixelCenter};
use crate::error::{Error, Result};

/// One camera table's lens.
#[derive(Debug, Clone, PartialEq)]
pub struct Lens {
    /// The table's key (`cam_0`, ...).
    pub key: String,
    /// The table's `name`, or its key when it has none.
    pub name: String,
    /// Width and height of the images the lens was calibrated on, pixels.
    pub size: [u32; 2],
    /// In OpenCV's convention.
    pub distortion: Distortion,
}

#[derive(Deserialize)]
struct RawCamera {
    name: Option<String>,
    size: [f64; 2],
    matrix: [[f64; 3]; 3],
    distortions: Vec<f64>,
}

/// The lens of every camera table (a table with a `matrix`), in key order. Err when a camera
/// table is malformed (its line given) or there is none.
pub fn read(path: &Path) -> Result<Vec<Lens>> {
    let text = super::read_text(path)?;
    let tables: BTreeMap<String, toml::Value> = toml::from_str(&text)
        .map_err(|e| crate::formats::toml_lines::toml_error(path, &text, &e))?;
    let mut out = Vec::new();
    for (key, v) in tables {
        // `metadata` and any other table without a camera matrix are not cameras.
        if v.get("matrix").is_none() {
            continue;
        }
        let line = text
            .lines()
            .position(|l| l.trim() == format!("[{key}]"))
            .map(|i| i + 1);
        let bad = |m: String| Error::parse(path, line, Some(&key), m);
        let c: RawCamera = v.try_into().map_err(|e| bad(format!("{e}")))?;
        if c.distortions.len() != 5 && c.distortions.len() != 4 {
            return Err(bad(format!(
                "{} distortion coefficients; OpenCV's model has 5 (k1 k2 p1 p2 k3) or 4",
                c.distortions.len()
            )));
        }
        let size = c.size.map(|s| s as u32);
        if c.size.iter().any(|&s| s < 1.0 || s.fract() != 0.0) {
            return Err(bad(format!(
                "size {:?} is not a whole number of pixels",
                c.size
            )));
        }
        let k = c.matrix;
        if !(k[0][0] > 0.0 && k[1][1] > 0.0) {
            return Err(bad("the camera matrix has no positive focal length".into()));
        }
        let d = &c.distortions;
        out.push(Lens {
            name: c.name.unwrap_or_else(|| key.clone()),
            key,
            size,
            distortion: Distortion {
                fx: k[0][0],
                fy: k[1][1],
                cx: k[0][2],
                cy: k[1][2],
                k1: d[0],
                k2: d[1],
                p1: d[2],
                p2: d[3],
                k3: d.get(4).copied().unwrap_or(0.0),
            },
        });
    }
    if out.is_empty() {
        return Err(Error::parse(
            path,
            None,
            None,
            "no camera tables (with `matrix`, `distortions` and `size`)",
        ));
    }
    Ok(out)
}

/// OpenCV's convention: top-left origin, first pixel centre at 0.
pub const OPENCV: ImageConvention = ImageConvention {
    origin: Origin::TopLeft,
    pixel_center: PixelCenter::Zero,
};

/// A lens model re-expressed for another image convention. Flipping the v axis flips the sign of
/// the normalised y, which the tangential term p1 carries.
pub fn convert(
    d: &Distortion,
    from: ImageConvention,
    to: ImageConvention,
    height: f64,
) -> Distortion {
    let [cx, cy] = from
        .convert([d.cx, d.cy], to, Some(height))
        .unwrap_or([d.cx, d.cy]);
    let flip = from.origin != to.origin;
    Distortion {
        cx,
        cy,
        p1: if flip { -d.p1 } else { d.p1 },
        ..*d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flipped_lens_distorts_the_flipped_point() {
        let d = Distortion {
            fx: 1500.0,
            fy: 1510.0,
            cx: 630.0,
            cy: 500.0,
            k1: -0.2,
            k2: 0.05,
            p1: 0.001,
            p2: -0.002,
            k3: 0.01,
        };
        let bl = ImageConvention {
            origin: Origin::BottomLeft,
            pixel_center: PixelCenter::One,
        };
        let h = 1024.0;
        let e = convert(&d, OPENCV, bl, h);
        let p = [100.0, 200.0];
        let a = OPENCV
            .convert(d.distort(p), bl, Some(h))
            .unwrap_or_default();
        let b = e.distort(OPENCV.convert(p, bl, Some(h)).unwrap_or_default());
        assert!(
            (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
            "{a:?} {b:?}"
        );
    }
}
