//! A DLT camera as a real camera: RQ decomposition of the 3x4 projection into intrinsics K, a
//! rotation R and a centre C, with what does not fit a pinhole camera (skew, non-square pixels)
//! reported, and the pinhole camera's leftover reprojection error over given points.
//! It owns the decomposition and the camera report made from it (cameras.json); it never changes
//! a camera the reconstruction uses, and outside `capture` it imports only `error`. A session's
//! reports (with its footage) are `session::cameras`'.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::capture::camera::Dlt;
use crate::error::{Error, Result};

/// A DLT as a camera: P ~ K [R | t]. World coordinates are the calibration frame's (its axes and
/// units); image coordinates are pixels in the convention of the decomposed coefficients, so with
/// a top-left origin the camera's x axis points along u (right), y along v (down) and z forward.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Decomposition {
    /// Intrinsics, pixels, `K[2][2]` = 1 (in the coefficients' image convention).
    pub k: [[f64; 3]; 3],
    /// World -> camera rotation (rows are the camera's x, y, z axes in world coordinates).
    pub r: [[f64; 3]; 3],
    /// World -> camera translation: x_cam = R x + t.
    pub t: [f64; 3],
    /// Camera centre in world coordinates.
    pub centre: [f64; 3],
    /// Horizontal focal length, pixels (`K[0][0]`).
    pub fx: f64,
    /// Vertical focal length, pixels (`K[1][1]`).
    pub fy: f64,
    /// Principal point u, pixels (`K[0][2]`).
    pub cx: f64,
    /// Principal point v, pixels (`K[1][2]`).
    pub cy: f64,
    /// `K[0][1]`, pixels: a pinhole camera has none.
    pub skew: f64,
    /// fy / fx: 1 for square pixels.
    pub pixel_aspect: f64,
}

impl Decomposition {
    /// `k` as a matrix.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.k[i][j])
    }

    /// `r` (world -> camera rotation) as a matrix.
    pub fn r(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.r[i][j])
    }

    /// Projects with this K, R, t but no skew: the best a pinhole camera of these parameters does.
    pub fn project_pinhole(&self, x: [f64; 3]) -> [f64; 2] {
        let c = self.r() * Vector3::from(x) + Vector3::from(self.t);
        [self.fx * c.x / c.z + self.cx, self.fy * c.y / c.z + self.cy]
    }
}

/// RQ decomposition of the DLT's 3x4 matrix, with signs fixed so that K has a positive diagonal
/// and R is a rotation (det +1) with points in front of the camera at positive depth. Err when the
/// coefficients are not a perspective camera (a singular 3x3 part, or focal lengths that are not
/// positive, finite and within a factor 100 of each other).
pub fn decompose(dlt: &Dlt) -> Result<Decomposition> {
    let mut p = dlt.matrix();
    let mut m: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    if m.determinant() < 0.0 {
        // A projection matrix is defined up to scale, sign included: choose the one with det > 0.
        p = -p;
        m = -m;
    }
    if m.determinant().abs() < 1e-300 {
        return Err(Error::invalid(
            "the DLT's 3x3 part is singular: not a perspective camera",
        ));
    }
    // RQ via QR of the row-reversed transpose: with J the exchange matrix, J M = (Q' U')^T...
    let j = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (j * m).transpose().qr();
    let (q, u) = (qr.q(), qr.r());
    let mut k = j * u.transpose() * j;
    let mut r = j * q.transpose();
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            // K D and D R with D = diag(-1 at i): the product stays M.
            for row in 0..3 {
                k[(row, i)] = -k[(row, i)];
            }
            for col in 0..3 {
                r[(i, col)] = -r[(i, col)];
            }
        }
    }
    let scale = k[(2, 2)];
    let k = k / scale;
    // A real camera has two focal lengths of the same order; a rank-deficient 3x3 part of the DLT
    // gives one of zero and a pixel aspect of 1e17.
    let (fx, fy) = (k[(0, 0)], k[(1, 1)]);
    if !(k.iter().all(|v| v.is_finite())
        && fx > 0.0
        && fy > 0.0
        && fx / fy < 100.0
        && fy / fx < 100.0)
    {
        return Err(Error::invalid(format!(
            "its DLT coefficients are not a camera: focal lengths {fx:.3e} and {fy:.3e} px (a rank-deficient or corrupt coefficient column?)"
        )));
    }
    let p4 = p.column(3).into_owned();
    let t = (k * scale).try_inverse().map(|ki| ki * p4).ok_or_else(|| {
        Error::invalid("its DLT coefficients give a singular camera matrix (no focal length)")
    })?;
    let centre = -(r.transpose() * t);
    let to = |a: Matrix3<f64>| std::array::from_fn(|i| std::array::from_fn(|j| a[(i, j)]));
    Ok(Decomposition {
        k: to(k),
        r: to(r),
        t: [t.x, t.y, t.z],
        centre: [centre.x, centre.y, centre.z],
        fx: k[(0, 0)],
        fy: k[(1, 1)],
        cx: k[(0, 2)],
        cy: k[(1, 2)],
        skew: k[(0, 1)],
        pixel_aspect: k[(1, 1)] / k[(0, 0)],
    })
}

/// RMS and worst distance, pixels, between the DLT's and the skew-free pinhole's projections.
pub fn pinhole_error(dlt: &Dlt, d: &Decomposition, points: &[[f64; 3]]) -> (f64, f64) {
    let e: Vec<f64> = points
        .iter()
        .map(|x| {
            let (a, b) = (dlt.project(*x), d.project_pinhole(*x));
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        })
        .collect();
    let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt();
    (rms, e.iter().cloned().fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::random_cameras;

    #[test]
    fn known_k_r_t_come_back_to_1e9() {
        let k = Matrix3::new(1500.0, 2.5, 640.3, 0.0, 1520.0, 511.7, 0.0, 0.0, 1.0);
        let r = nalgebra::Rotation3::from_scaled_axis(Vector3::new(0.3, -1.1, 0.4)).into_inner();
        let t = Vector3::new(0.1, -0.2, 2.5);
        let mut rt = nalgebra::Matrix3x4::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rt.set_column(3, &t);
        for scale in [1.0, -3.0, 0.01] {
            let d = decompose(&Dlt::from_matrix(&(k * rt * scale)).unwrap()).unwrap();
            assert!((d.k() - k).abs().max() < 1e-9 * 1500.0, "{:?}", d.k);
            assert!((d.r() - r).abs().max() < 1e-9);
            assert!((Vector3::from(d.t) - t).abs().max() < 1e-9);
            assert!(
                (d.skew - 2.5).abs() < 1e-6 && (d.pixel_aspect - 1520.0 / 1500.0).abs() < 1e-12
            );
        }
    }

    #[test]
    fn decomposition_round_trips_known_cameras() {
        for (i, cam) in random_cameras(20, 5).iter().enumerate() {
            let d = decompose(&cam.dlt).unwrap();
            // Rebuild P from K, R, t and compare after scaling to P[2][3] = 1.
            let mut rt = nalgebra::Matrix3x4::zeros();
            rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&d.r());
            rt.set_column(3, &Vector3::from(d.t));
            let back = Dlt::from_matrix(&(d.k() * rt)).unwrap();
            for (a, b) in back.0.iter().zip(&cam.dlt.0) {
                assert!(
                    (a - b).abs() < 1e-9 * b.abs().max(1.0),
                    "camera {i}: {a} vs {b}"
                );
            }
            assert!((d.r().determinant() - 1.0).abs() < 1e-12);
            assert!(
                d.skew.abs() < 1e-6 && (d.pixel_aspect - 1.0).abs() < 1e-9,
                "{d:?}"
            );
        }
    }
}

/// The DLT in Blender's image coordinates: origin at the top-left corner of the image (not a
/// pixel centre), v down, so that the first pixel's centre is at (0.5, 0.5).
pub fn to_corner_top_left(
    dlt: &Dlt,
    convention: crate::capture::camera::ImageConvention,
    height: f64,
) -> Option<Dlt> {
    let c = 0.5 - convention.pixel_center.value();
    let a = match convention.origin {
        crate::capture::camera::Origin::TopLeft => {
            Matrix3::new(1.0, 0.0, c, 0.0, 1.0, c, 0.0, 0.0, 1.0)
        }
        crate::capture::camera::Origin::BottomLeft => {
            Matrix3::new(1.0, 0.0, c, 0.0, -1.0, height - c, 0.0, 0.0, 1.0)
        }
    };
    Dlt::from_matrix(&(a * dlt.matrix()))
}

/// Blender camera settings reproducing a decomposed camera (image coordinates as
/// `to_corner_top_left` gives them). Blender cannot represent skew: that is the leftover error.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BlenderCamera {
    /// Render resolution x, y in pixels: the camera's image size.
    pub resolution: [u32; 2],
    /// Always `HORIZONTAL`: the sensor width spans the image width.
    pub sensor_fit: String,
    /// Sensor width, mm; 36, Blender's default. Only its ratio to `lens_mm` matters.
    pub sensor_width_mm: f64,
    /// Focal length, mm: fx * sensor_width_mm / width.
    pub lens_mm: f64,
    /// Lens shift: the image frame's offset from the optical axis, right positive, as a fraction
    /// of the image width.
    pub shift_x: f64,
    /// Lens shift: the image frame's offset from the optical axis, up positive, as a fraction of
    /// the image width (Blender's fit dimension).
    pub shift_y: f64,
    /// Render pixel aspect x:y, both at least 1: [fy / fx, 1] when fy >= fx, else [1, fx / fy].
    pub pixel_aspect: [f64; 2],
    /// Camera object location: the camera centre on the calibration frame's axes, in its units as
    /// `blender_camera` returns it and in metres in a `CameraReport`.
    pub location: [f64; 3],
    /// Camera object world rotation matrix, written as rows, in the calibration frame's axes
    /// (taken as Blender's world, no up-axis change): R^T diag(1, -1, -1), which looks down its
    /// -Z with +Y up in the image.
    pub rotation: [[f64; 3]; 3],
}

/// The Blender camera of a decomposition made in Blender's image coordinates (see
/// `to_corner_top_left`) for an image of `size` = [width, height] pixels. The location is the
/// decomposition's centre, in the calibration's units.
pub fn blender_camera(d: &Decomposition, size: [u32; 2]) -> BlenderCamera {
    let (w, h) = (size[0] as f64, size[1] as f64);
    let sensor = 36.0;
    // Blender cameras look down -Z with +Y up: flip the camera's y and z axes.
    let world = d.r().transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    BlenderCamera {
        resolution: size,
        sensor_fit: "HORIZONTAL".into(),
        sensor_width_mm: sensor,
        lens_mm: d.fx * sensor / w,
        shift_x: (w / 2.0 - d.cx) / w,
        shift_y: (d.cy - h / 2.0) * (d.fx / d.fy) / w,
        pixel_aspect: if d.fy >= d.fx {
            [d.fy / d.fx, 1.0]
        } else {
            [1.0, d.fx / d.fy]
        },
        location: d.centre,
        rotation: std::array::from_fn(|i| std::array::from_fn(|j| world[(i, j)])),
    }
}

/// UsdGeomCamera attributes reproducing a decomposed camera (with the transform of
/// `blender_camera`: USD cameras also look down -Z with +Y up). Focal length and apertures share
/// their unit (tenths of a scene unit in USD), and only their ratios matter; the horizontal
/// aperture is set to 36 like Blender's sensor. Non-square pixels go into the vertical aperture;
/// the principal point into the aperture offsets.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UsdCamera {
    /// `focalLength`: fx * horizontal_aperture / width.
    #[serde(rename = "focalLength")]
    pub focal_length: f64,
    /// `horizontalAperture`: 36, spanning the image width.
    #[serde(rename = "horizontalAperture")]
    pub horizontal_aperture: f64,
    /// `verticalAperture`: focal_length * height / fy, which keeps non-square pixels.
    #[serde(rename = "verticalAperture")]
    pub vertical_aperture: f64,
    /// `horizontalApertureOffset`: the film window's offset from the optical axis, right
    /// positive, in aperture units.
    #[serde(rename = "horizontalApertureOffset")]
    pub horizontal_aperture_offset: f64,
    /// `verticalApertureOffset`: the film window's offset from the optical axis, up positive, in
    /// aperture units.
    #[serde(rename = "verticalApertureOffset")]
    pub vertical_aperture_offset: f64,
}

/// The UsdGeomCamera attributes of a decomposition made in Blender's image coordinates (see
/// `to_corner_top_left`) for an image of `size` = [width, height] pixels.
pub fn usd_camera(d: &Decomposition, size: [u32; 2]) -> UsdCamera {
    let (w, h) = (size[0] as f64, size[1] as f64);
    let ha = 36.0;
    let f = d.fx * ha / w;
    let va = f * h / d.fy;
    UsdCamera {
        focal_length: f,
        horizontal_aperture: ha,
        vertical_aperture: va,
        // The film window is [-A/2 + o, A/2 + o]; image v runs down while film y runs up.
        horizontal_aperture_offset: (w / 2.0 - d.cx) * ha / w,
        vertical_aperture_offset: (d.cy - h / 2.0) * va / h,
    }
}

/// Points spread over the camera's view at the depth of the world origin (+-20%): where a
/// calibrated volume usually is, for the pinhole error when no calibration points are at hand.
pub fn view_points(d: &Decomposition, size: [u32; 2]) -> Vec<[f64; 3]> {
    let depth = (d.r() * Vector3::zeros() + Vector3::from(d.t)).z;
    let Some(kinv) = d.k().try_inverse() else {
        return vec![];
    };
    let rt = d.r().transpose();
    let mut out = Vec::new();
    for iu in 0..=8 {
        for iv in 0..=6 {
            for s in [0.8, 1.0, 1.2] {
                let uv = Vector3::new(
                    size[0] as f64 * iu as f64 / 8.0,
                    size[1] as f64 * iv as f64 / 6.0,
                    1.0,
                );
                let ray = kinv * uv;
                let cam = ray * (depth * s / ray.z);
                let x = rt * (cam - Vector3::from(d.t));
                out.push([x.x, x.y, x.z]);
            }
        }
    }
    out
}

fn one() -> f64 {
    1.0
}

/// Everything `wingfit cameras` says of one camera, also written as cameras.json in a fit
/// directory for the exporters.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CameraReport {
    /// The camera's name (`Camera::name`).
    pub name: String,
    /// Width and height, pixels.
    pub image_size: [u32; 2],
    /// The calibration's length unit, in metres: `decomposition` is in that unit, `blender` (and
    /// so the USD camera's transform) in metres.
    #[serde(default = "one")]
    pub metres_per_unit: f64,
    /// The convention of the session's pixel coordinates (and of `lens`).
    #[serde(default)]
    pub convention: crate::capture::camera::ImageConvention,
    /// The lens distortion, when the session gives a profile or calibration; the decomposition
    /// is of the DLT, which applies to undistorted points.
    #[serde(default)]
    pub lens: Option<crate::capture::camera::Distortion>,
    /// K, R, t in Blender's image coordinates (top-left corner origin, first pixel centre at 0.5).
    pub decomposition: Decomposition,
    /// The skew-free camera against the DLT over the view at the world origin's depth, pixels.
    pub pinhole_rms_px: f64,
    /// The worst of the same distances, pixels.
    pub pinhole_max_px: f64,
    /// The Blender camera, placed in metres.
    pub blender: BlenderCamera,
    /// UsdGeomCamera attributes; its transform is the Blender camera's location and rotation.
    pub usd: UsdCamera,
    /// The session's footage for this camera (a sequence pattern or a folder), made absolute.
    #[serde(default)]
    pub footage: Option<String>,
    /// The footage frame that shows capture frame f is f + footage_offset.
    #[serde(default)]
    pub footage_offset: i64,
}

/// Everything `wingfit cameras` reports of one camera. `metres_per_unit` is the calibration's
/// length unit: the Blender and USD cameras are placed in metres, as the fit is; the decomposition
/// stays in the calibration's units. The footage fields are left empty. Err when the camera's
/// image size is unknown or its coefficients are not a camera.
pub fn camera_report(
    cam: &crate::capture::camera::Camera,
    metres_per_unit: f64,
) -> Result<CameraReport> {
    let size = cam.image_size.ok_or_else(|| {
        Error::invalid(format!("camera {}: its image size is not known", cam.name))
    })?;
    let corner = to_corner_top_left(&cam.dlt, cam.convention, size[1] as f64).ok_or_else(|| {
        Error::invalid(format!(
            "camera {}: the coefficients are degenerate",
            cam.name
        ))
    })?;
    let dec =
        decompose(&corner).map_err(|e| Error::invalid(format!("camera {}: {e}", cam.name)))?;
    let (rms, max) = pinhole_error(&corner, &dec, &view_points(&dec, size));
    let mut blender = blender_camera(&dec, size);
    blender.location = blender.location.map(|x| x * metres_per_unit);
    Ok(CameraReport {
        metres_per_unit,
        name: cam.name.clone(),
        image_size: size,
        convention: cam.convention,
        lens: cam.distortion,
        blender,
        usd: usd_camera(&dec, size),
        decomposition: dec,
        pinhole_rms_px: rms,
        pinhole_max_px: max,
        footage: None,
        footage_offset: 0,
    })
}
