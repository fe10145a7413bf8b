//! DLT calibration of one camera from a calibration object: a Hartley-normalised linear solve, then
//! Levenberg-Marquardt refinement of the reprojection error, per-point residuals, and the study's
//! leave-one-out diagnostic that makes bad control points stand out.
//!
//! Error figures are in pixels and come in two forms, because the tools of the field differ:
//! `rmse_px` is the Euclidean RMS over points, sqrt(mean(e_u^2 + e_v^2)); `rmse_component_px` is
//! easyWand's dltRMSE, the RMS over the u and v components, which is rmse_px / sqrt(2).
//!
//! It owns the solve and its diagnostics. It reads no file (the CSVs are `formats::calib`'s), and
//! of the crate it imports only `camera`, `error` and `progress`: nothing of `wing`.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, Dyn, Matrix3, Matrix3x4, Matrix4, OMatrix, OVector, U11, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use crate::capture::camera::Dlt;
use crate::error::{Error, Result};
use crate::progress::Progress;

/// A DLT needs at least this many non-coplanar control points (11 unknowns, 2 equations a point).
pub const MIN_POINTS: usize = 6;

/// One control point's part in a calibration.
#[derive(Debug, Clone, Serialize)]
pub struct PointDiagnostic {
    /// Index of the control point in the object file.
    pub index: usize,
    /// Reprojection error of this point under the full calibration, pixels.
    pub residual_px: f64,
    /// Euclidean RMS of the other points when this one is left out and the camera recalibrated.
    pub rmse_without_px: Option<f64>,
    /// This point's error under the calibration made without it: a cross-validated residual.
    pub predicted_px: Option<f64>,
}

/// One camera's calibration and how well it fits its control points.
#[derive(Debug, Clone, Serialize)]
pub struct CameraCalibration {
    /// The refined coefficients, from the object's frame and units to pixels in the convention
    /// the image points were digitised in.
    pub dlt: Dlt,
    /// The control points used: those this camera sees, with finite coordinates.
    pub n_points: usize,
    /// Euclidean RMS reprojection error over the points, pixels.
    pub rmse_px: f64,
    /// easyWand's dltRMSE: the RMS over the u and v components, `rmse_px / sqrt(2)`, pixels.
    pub rmse_component_px: f64,
    /// One entry per control point this camera sees, in object order.
    pub points: Vec<PointDiagnostic>,
}

/// Calibrates one camera. `object[i]` is a control point: its coordinates define the calibration
/// frame, axes (the up axis included) and length unit alike; `image[i]` is the camera's view of it
/// in pixels (None when not visible). With `leave_one_out` and more than `MIN_POINTS` usable
/// points, each point is also left out in turn (in parallel, reported to `progress`). Err when the
/// lists differ in length, or when fewer than `MIN_POINTS` usable points, coplanar control points,
/// or coinciding or collinear image points leave the camera undetermined.
pub fn calibrate_camera(
    object: &[[f64; 3]],
    image: &[Option<[f64; 2]>],
    leave_one_out: bool,
    progress: &dyn Progress,
) -> Result<CameraCalibration> {
    if object.len() != image.len() {
        return Err(Error::invalid(format!(
            "{} control points but {} image points",
            object.len(),
            image.len()
        )));
    }
    let visible: Vec<usize> = (0..object.len())
        .filter(|&i| image[i].is_some() && object[i].iter().all(|v| v.is_finite()))
        .collect();
    let xs: Vec<[f64; 3]> = visible.iter().map(|&i| object[i]).collect();
    let us: Vec<[f64; 2]> = visible.iter().filter_map(|&i| image[i]).collect();
    let dlt = solve(&xs, &us, None)?;
    let residuals: Vec<f64> = xs
        .iter()
        .zip(&us)
        .map(|(x, u)| reproj(&dlt, x, u))
        .collect();
    let rmse = rms(&residuals);

    let loo: Vec<(Option<f64>, Option<f64>)> = if leave_one_out && xs.len() > MIN_POINTS {
        progress.start("leave-one-out", xs.len() as u64);
        let r = (0..xs.len())
            .into_par_iter()
            .map(|k| {
                let xk: Vec<[f64; 3]> = (0..xs.len()).filter(|&i| i != k).map(|i| xs[i]).collect();
                let uk: Vec<[f64; 2]> = (0..us.len()).filter(|&i| i != k).map(|i| us[i]).collect();
                let out = match solve(&xk, &uk, Some(&dlt)) {
                    Ok(d) => {
                        let r: Vec<f64> =
                            xk.iter().zip(&uk).map(|(x, u)| reproj(&d, x, u)).collect();
                        (Some(rms(&r)), Some(reproj(&d, &xs[k], &us[k])))
                    }
                    Err(_) => (None, None),
                };
                progress.advance(1);
                out
            })
            .collect();
        progress.finish();
        r
    } else {
        vec![(None, None); xs.len()]
    };
    let points = visible
        .iter()
        .enumerate()
        .map(|(k, &index)| PointDiagnostic {
            index,
            residual_px: residuals[k],
            rmse_without_px: loo[k].0,
            predicted_px: loo[k].1,
        })
        .collect();
    Ok(CameraCalibration {
        dlt,
        n_points: xs.len(),
        rmse_px: rmse,
        rmse_component_px: rmse / std::f64::consts::SQRT_2,
        points,
    })
}

fn reproj(dlt: &Dlt, x: &[f64; 3], u: &[f64; 2]) -> f64 {
    let p = dlt.project(*x);
    ((p[0] - u[0]).powi(2) + (p[1] - u[1]).powi(2)).sqrt()
}

fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|e| e * e).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// Similarity that moves the centroid to the origin and makes the mean distance sqrt(dim).
fn normaliser<const D: usize>(pts: &[[f64; D]]) -> (f64, [f64; D]) {
    let n = pts.len() as f64;
    let c: [f64; D] = std::array::from_fn(|k| pts.iter().map(|p| p[k]).sum::<f64>() / n);
    let mean_dist = pts
        .iter()
        .map(|p| (0..D).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / n;
    ((D as f64).sqrt() / mean_dist, c)
}

fn solve(xs: &[[f64; 3]], us: &[[f64; 2]], start: Option<&Dlt>) -> Result<Dlt> {
    let n = xs.len();
    if n < MIN_POINTS {
        return Err(Error::invalid(format!(
            "{n} usable control points; a DLT needs at least {MIN_POINTS} non-coplanar points"
        )));
    }
    check_image_spread(us)?;
    let (s3, c3) = normaliser(xs);
    let (s2, c2) = normaliser(us);
    let xn: Vec<[f64; 4]> = xs
        .iter()
        .map(|x| {
            [
                s3 * (x[0] - c3[0]),
                s3 * (x[1] - c3[1]),
                s3 * (x[2] - c3[2]),
                1.0,
            ]
        })
        .collect();
    let un: Vec<[f64; 2]> = us
        .iter()
        .map(|u| [s2 * (u[0] - c2[0]), s2 * (u[1] - c2[1])])
        .collect();
    check_spread(&xn)?;
    let t3 = Matrix4::new(
        s3,
        0.0,
        0.0,
        -s3 * c3[0],
        0.0,
        s3,
        0.0,
        -s3 * c3[1],
        0.0,
        0.0,
        s3,
        -s3 * c3[2],
        0.0,
        0.0,
        0.0,
        1.0,
    );
    let t2 = Matrix3::new(s2, 0.0, -s2 * c2[0], 0.0, s2, -s2 * c2[1], 0.0, 0.0, 1.0);
    let t2_inv = t2
        .try_inverse()
        .ok_or_else(|| Error::invalid("all image points coincide"))?;
    let t3_inv = t3
        .try_inverse()
        .ok_or_else(|| Error::invalid("all control points coincide"))?;

    let pn0: Matrix3x4<f64> = match start {
        Some(d) => t2 * d.matrix() * t3_inv,
        None => linear(&xn, &un)?,
    };
    let s = pn0[(2, 3)];
    if s.abs() < 1e-12 {
        return Err(Error::invalid(
            "the calibration is degenerate: the control points' centroid lies on the camera's principal plane",
        ));
    }
    let pn0 = pn0 / s;
    let problem = Reprojection {
        xn: &xn,
        un: &un,
        to_px: 1.0 / s2,
        p: OVector::<f64, U11>::from_iterator(pn0.transpose().iter().copied().take(11)),
    };
    let (problem, _report) = LevenbergMarquardt::new().minimize(problem);
    let pn = problem.matrix();
    let p = t2_inv * pn * t3;
    Dlt::from_matrix(&p)
        .filter(|d| d.0.iter().all(|v| v.is_finite()))
        .ok_or_else(|| Error::invalid("the calibration is degenerate: the world origin lies on the camera's principal plane"))
}

/// Refuses image points that coincide or lie on one line: a camera sees a 3D object's points
/// spread over its image, and points digitised at one place (a cursor left where it was, a column
/// copied down) would fit with a zero residual and mean nothing.
fn check_image_spread(us: &[[f64; 2]]) -> Result<()> {
    let n = us.len() as f64;
    let c = us
        .iter()
        .fold([0.0, 0.0], |a, u| [a[0] + u[0] / n, a[1] + u[1] / n]);
    let m = DMatrix::from_fn(us.len(), 2, |i, j| us[i][j] - c[j]);
    let sv = m.singular_values();
    let (max, min) = (sv.max(), sv.min());
    // NaN spreads count as coinciding too.
    if max.is_nan() || max <= 1e-9 * (1.0 + c[0].abs() + c[1].abs()) {
        return Err(Error::invalid(format!(
            "all {} image points coincide (at {:.2}, {:.2}); digitise each control point where it is",
            us.len(),
            c[0],
            c[1]
        )));
    }
    if min <= 1e-6 * max {
        return Err(Error::invalid(format!(
            "the {} image points lie on one line; a camera sees a calibration object's points spread over its image",
            us.len()
        )));
    }
    Ok(())
}

/// Refuses control points that lie on a plane (or a line): a DLT cannot be recovered from them.
fn check_spread(xn: &[[f64; 4]]) -> Result<()> {
    let m = DMatrix::from_fn(xn.len(), 3, |i, j| xn[i][j]);
    let sv = m.singular_values();
    let (max, min) = (sv.max(), sv.min());
    if min.is_nan() || min <= 1e-6 * max {
        return Err(Error::invalid(format!(
            "the control points are coplanar (spread ratio {:.1e}); a DLT needs points off a single plane",
            min / max
        )));
    }
    Ok(())
}

/// The homogeneous linear DLT in normalised coordinates: the right singular vector of the smallest
/// singular value.
fn linear(xn: &[[f64; 4]], un: &[[f64; 2]]) -> Result<Matrix3x4<f64>> {
    let n = xn.len();
    let mut a = DMatrix::<f64>::zeros(2 * n, 12);
    for (i, (x, u)) in xn.iter().zip(un).enumerate() {
        for k in 0..4 {
            a[(2 * i, k)] = x[k];
            a[(2 * i, 8 + k)] = -u[0] * x[k];
            a[(2 * i + 1, 4 + k)] = x[k];
            a[(2 * i + 1, 8 + k)] = -u[1] * x[k];
        }
    }
    // Eigen-decomposition of A^T A (12 x 12) is cheaper than an SVD of the tall A and, in
    // normalised coordinates, accurate enough for a starting point that LM then refines.
    let ata = a.transpose() * &a;
    let eig = ata.symmetric_eigen();
    let (k, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or_else(|| Error::invalid("empty calibration"))?;
    // A unique solution has one null direction; two near-null ones leave it undetermined.
    let mut ev: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    if ev[1] <= 1e-12 * ev[11].max(f64::MIN_POSITIVE) {
        return Err(Error::invalid(
            "the calibration's equations are rank-deficient: the control and image points do not determine one camera",
        ));
    }
    let v = eig.eigenvectors.column(k);
    Ok(Matrix3x4::from_fn(|r, c| v[r * 4 + c]))
}

struct Reprojection<'a> {
    xn: &'a [[f64; 4]],
    un: &'a [[f64; 2]],
    to_px: f64,
    p: OVector<f64, U11>,
}

impl Reprojection<'_> {
    fn matrix(&self) -> Matrix3x4<f64> {
        let p = &self.p;
        Matrix3x4::new(
            p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], 1.0,
        )
    }
}

impl LeastSquaresProblem<f64, Dyn, U11> for Reprojection<'_> {
    type ParameterStorage = nalgebra::storage::Owned<f64, U11>;
    type ResidualStorage = nalgebra::storage::Owned<f64, Dyn>;
    type JacobianStorage = nalgebra::storage::Owned<f64, Dyn, U11>;

    fn set_params(&mut self, x: &OVector<f64, U11>) {
        self.p.copy_from(x);
    }

    fn params(&self) -> OVector<f64, U11> {
        self.p
    }

    fn residuals(&self) -> Option<OVector<f64, Dyn>> {
        let m = self.matrix();
        let mut r = OVector::<f64, Dyn>::zeros(2 * self.xn.len());
        for (i, (x, u)) in self.xn.iter().zip(self.un).enumerate() {
            let h = m * nalgebra::Vector4::new(x[0], x[1], x[2], x[3]);
            r[2 * i] = (h[0] / h[2] - u[0]) * self.to_px;
            r[2 * i + 1] = (h[1] / h[2] - u[1]) * self.to_px;
        }
        Some(r)
    }

    fn jacobian(&self) -> Option<OMatrix<f64, Dyn, U11>> {
        let m = self.matrix();
        let mut j = OMatrix::<f64, Dyn, U11>::zeros(2 * self.xn.len());
        for (i, x) in self.xn.iter().enumerate() {
            let h: Vector3<f64> = m * nalgebra::Vector4::new(x[0], x[1], x[2], x[3]);
            let (pu, pv, d) = (h[0] / h[2], h[1] / h[2], h[2]);
            let s = self.to_px / d;
            for k in 0..4 {
                j[(2 * i, k)] = x[k] * s;
                j[(2 * i + 1, 4 + k)] = x[k] * s;
            }
            for k in 0..3 {
                j[(2 * i, 8 + k)] = -pu * x[k] * s;
                j[(2 * i + 1, 8 + k)] = -pv * x[k] * s;
            }
        }
        Some(j)
    }
}
