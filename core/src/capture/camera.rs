//! Cameras: the 11 DLT coefficients, the image convention they were made in, the image size, and the
//! optional lens distortion that is kept outside the DLT (as DLTdv, easyWand and Argus do).
//!
//! Conventions of every type here:
//! - World points are in the calibration frame, in its length unit (`tracks::LengthUnit`, the
//!   session's `units`, metres by default). The DLT implies no up axis: which axis of the
//!   calibration frame is up is the session's `up` (`+z` in the bundled sample).
//! - Image points are pixels in the camera's `ImageConvention`: an origin corner (`Origin`) and the
//!   coordinate of the first pixel's centre (`PixelCenter`). OpenCV, anipose and DeepLabCut use a
//!   top-left origin with the first centre at 0; DLTdv 8 a top-left origin, 1-based; DLTdv 5-7 and
//!   Argus a bottom-left origin. Coefficients are valid only in the convention they were made in.
//! - The DLT maps world points to ideal (undistorted) image points; a `Distortion` turns those into
//!   the raw points a digitiser clicks, and back.
//!
//! It owns these types and their projections and imports nothing of the crate, so that every
//! module can use a camera; coefficient files are `formats::dltdv`'s, a session's cameras
//! `session::cameras`'.

use nalgebra::Matrix3x4;
use serde::{Deserialize, Serialize};

/// Where image coordinates start. DLT coefficients are valid only in the convention they were made in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Origin {
    /// v grows downwards (OpenCV, anipose, DLTdv 8).
    #[default]
    TopLeft,
    /// v grows upwards (DLTdv 5-7, Argus Clicker).
    BottomLeft,
}

/// The coordinate of the centre of the first pixel: 0 (C, Python) or 1 (MATLAB).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum PixelCenter {
    /// The first pixel's centre is at 0 (OpenCV, anipose, DeepLabCut).
    #[default]
    Zero,
    /// The first pixel's centre is at 1 (MATLAB tools such as DLTdv 8).
    One,
}

impl PixelCenter {
    /// The coordinate of the first pixel's centre, in pixels: 0.0 or 1.0.
    pub fn value(self) -> f64 {
        match self {
            PixelCenter::Zero => 0.0,
            PixelCenter::One => 1.0,
        }
    }
}

/// How a camera's pixel coordinates are laid out. The default (top-left origin, first pixel centre
/// at 0) is OpenCV's and wingfit's canonical frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct ImageConvention {
    /// The image corner that coordinates start from, and so which way v grows.
    pub origin: Origin,
    /// The coordinate (in both u and v) of the first pixel's centre.
    pub pixel_center: PixelCenter,
}

impl ImageConvention {
    /// Converts a point (pixels) from this convention to `to`. `height` is the image height in
    /// pixels, needed only when the origins differ: v is then mirrored about the image's middle
    /// row. None when the origins differ and `height` is None.
    pub fn convert(
        self,
        uv: [f64; 2],
        to: ImageConvention,
        height: Option<f64>,
    ) -> Option<[f64; 2]> {
        // Through the canonical frame: top-left origin, first pixel centre at 0.
        let c = self.pixel_center.value();
        let mut u = uv[0] - c;
        let mut v = uv[1] - c;
        if self.origin != to.origin {
            let h = height?;
            v = (h - 1.0) - v;
        }
        let c2 = to.pixel_center.value();
        u += c2;
        v += c2;
        Some([u, v])
    }
}

/// The 11 DLT coefficients L1..L11 (index 0 is L1):
/// u = (L1 x + L2 y + L3 z + L4) / (L9 x + L10 y + L11 z + 1), v likewise with L5..L8.
/// (x, y, z) is a point of the calibration frame in its units; (u, v) is the ideal (undistorted)
/// image point in pixels, in the image convention the coefficients were made in. The order is that
/// of one column of a DLTdv/easyWand/Argus `*_dltCoefs.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dlt(pub [f64; 11]);

impl Dlt {
    /// The same numbers as a 3x4 projection matrix with `P[2][3]` = 1.
    pub fn matrix(&self) -> Matrix3x4<f64> {
        let l = &self.0;
        Matrix3x4::new(
            l[0], l[1], l[2], l[3], l[4], l[5], l[6], l[7], l[8], l[9], l[10], 1.0,
        )
    }

    /// From any projection matrix (scaled so that `P[2][3]` = 1). None when `P[2][3]` is zero, which
    /// happens only when the world origin lies on the camera's principal plane.
    pub fn from_matrix(p: &Matrix3x4<f64>) -> Option<Dlt> {
        let s = p[(2, 3)];
        if s.abs() < 1e-300 {
            return None;
        }
        let q = p / s;
        Some(Dlt([
            q[(0, 0)],
            q[(0, 1)],
            q[(0, 2)],
            q[(0, 3)],
            q[(1, 0)],
            q[(1, 1)],
            q[(1, 2)],
            q[(1, 3)],
            q[(2, 0)],
            q[(2, 1)],
            q[(2, 2)],
        ]))
    }

    /// Projects a calibration-frame point to ideal image coordinates in pixels (in the
    /// coefficients' convention, no lens distortion). A point on the camera's principal plane
    /// gives non-finite values.
    pub fn project(&self, x: [f64; 3]) -> [f64; 2] {
        let l = &self.0;
        let inv = 1.0 / (l[8] * x[0] + l[9] * x[1] + l[10] * x[2] + 1.0);
        [
            (l[0] * x[0] + l[1] * x[1] + l[2] * x[2] + l[3]) * inv,
            (l[4] * x[0] + l[5] * x[1] + l[6] * x[2] + l[7]) * inv,
        ]
    }
}

/// Bouguet/OpenCV radial-tangential lens distortion in focal-normalised coordinates, with the
/// intrinsics that define those coordinates. Pixel values are in the camera's image convention.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    /// Horizontal focal length, pixels.
    pub fx: f64,
    /// Vertical focal length, pixels.
    pub fy: f64,
    /// Principal point u, pixels, in the camera's image convention.
    pub cx: f64,
    /// Principal point v, pixels, in the camera's image convention.
    pub cy: f64,
    /// Radial coefficient of r^2 (r in focal-normalised units).
    pub k1: f64,
    /// Radial coefficient of r^4.
    pub k2: f64,
    /// First tangential coefficient (OpenCV's p1, easyWand's t1). Its sign depends on which way v
    /// grows, so it flips with the image origin.
    pub p1: f64,
    /// Second tangential coefficient (OpenCV's p2, easyWand's t2).
    pub p2: f64,
    /// Radial coefficient of r^6.
    pub k3: f64,
}

impl Distortion {
    /// True when every distortion coefficient is zero: the lens maps each pixel to itself.
    pub fn is_identity(&self) -> bool {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
            .iter()
            .all(|&k| k == 0.0)
    }

    fn apply_normalised(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (x * radial + dx, y * radial + dy)
    }

    /// Ideal (pinhole) pixel -> distorted pixel, as the lens would image it.
    pub fn distort(&self, uv: [f64; 2]) -> [f64; 2] {
        let x = (uv[0] - self.cx) / self.fx;
        let y = (uv[1] - self.cy) / self.fy;
        let (xd, yd) = self.apply_normalised(x, y);
        [xd * self.fx + self.cx, yd * self.fy + self.cy]
    }

    /// Distorted pixel -> ideal pixel. The model has no closed-form inverse; a fixed-point iteration
    /// (as OpenCV's undistortPoints) converges for any lens a DLT camera can sensibly have, and we
    /// stop early once the step is far below a pixel.
    pub fn undistort(&self, uv: [f64; 2]) -> [f64; 2] {
        if self.is_identity() {
            return uv;
        }
        let xd = (uv[0] - self.cx) / self.fx;
        let yd = (uv[1] - self.cy) / self.fy;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..50 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            let nx = (xd - dx) / radial;
            let ny = (yd - dy) / radial;
            let step = (nx - x).abs().max((ny - y).abs());
            x = nx;
            y = ny;
            if step < 1e-15 {
                break;
            }
        }
        [x * self.fx + self.cx, y * self.fy + self.cy]
    }
}

/// One calibrated camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// The session's `[[camera]]` name, or `camN` (N from 1) when no session names it.
    pub name: String,
    /// The DLT from the calibration frame to ideal image points in `convention`.
    pub dlt: Dlt,
    /// Width and height in pixels, when known.
    pub image_size: Option<[u32; 2]>,
    /// The image convention of the DLT, the digitised points and the lens.
    pub convention: ImageConvention,
    /// The lens, kept outside the DLT; None means the digitised points are taken as ideal.
    pub distortion: Option<Distortion>,
}

impl Camera {
    /// A camera with the default convention (top-left origin, first pixel centre at 0), no known
    /// image size and no lens distortion.
    pub fn new(name: impl Into<String>, dlt: Dlt) -> Self {
        Camera {
            name: name.into(),
            dlt,
            image_size: None,
            convention: ImageConvention::default(),
            distortion: None,
        }
    }

    /// A raw (as digitised) point -> the ideal point the DLT applies to, both in pixels in the
    /// camera's convention. Unchanged when the camera has no lens.
    pub fn undistort(&self, uv: [f64; 2]) -> [f64; 2] {
        match &self.distortion {
            Some(d) => d.undistort(uv),
            None => uv,
        }
    }

    /// A world point -> where it appears in the raw image, lens distortion included.
    pub fn project_raw(&self, x: [f64; 3]) -> [f64; 2] {
        let uv = self.dlt.project(x);
        match &self.distortion {
            Some(d) => d.distort(uv),
            None => uv,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convention_round_trip() {
        let a = ImageConvention {
            origin: Origin::BottomLeft,
            pixel_center: PixelCenter::One,
        };
        let b = ImageConvention::default();
        let p = [10.25, 20.5];
        let q = a.convert(p, b, Some(1024.0)).unwrap();
        // bottom-left 1-based v=20.5 is 19.5 rows above the bottom pixel centre.
        assert_eq!(q, [9.25, 1023.0 - 19.5]);
        assert_eq!(b.convert(q, a, Some(1024.0)).unwrap(), p);
        assert!(a.convert(p, b, None).is_none());
    }

    #[test]
    fn undistort_inverts_distort() {
        let d = Distortion {
            fx: 1200.0,
            fy: 1210.0,
            cx: 640.0,
            cy: 512.0,
            k1: -0.21,
            k2: 0.08,
            p1: 0.001,
            p2: -0.0005,
            k3: -0.01,
        };
        for &(u, v) in &[
            (0.0, 0.0),
            (1279.0, 1023.0),
            (640.0, 512.0),
            (100.5, 900.25),
        ] {
            let raw = d.distort([u, v]);
            let back = d.undistort(raw);
            assert!(
                (back[0] - u).abs() < 1e-9 && (back[1] - v).abs() < 1e-9,
                "{back:?}"
            );
        }
    }

    #[test]
    fn dlt_matrix_round_trip() {
        let l = Dlt([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 0.001, 0.002, 0.003]);
        let back = Dlt::from_matrix(&(l.matrix() * 3.0)).unwrap();
        for (a, b) in back.0.iter().zip(&l.0) {
            assert!((a - b).abs() < 1e-15 * b.abs().max(1.0));
        }
    }
}
