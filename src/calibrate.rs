//! `wingfit calibrate`: DLT calibration of each camera from a calibration object and its image
//! points (wingfit-core's `calibrate`), written as one coefficient file.
//! It owns the arguments and the output file; the solve and the file formats are wingfit-core's,
//! and the file is written through `output`, never directly.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use wingfit_core::capture::ImageConvention;
use wingfit_core::capture::{CameraCalibration, calibrate_camera};
use wingfit_core::formats::{calib, dltdv};
use wingfit_core::progress::Progress;

use crate::convention::ConventionArgs;
use crate::output::Outputs;

#[derive(clap::Args)]
pub struct Args {
    /// Calibration object: header `x,y,z` (optionally a leading `name`), one control point per row.
    #[arg(long)]
    object: PathBuf,
    /// One camera's digitised control points: header `u,v`, rows in object order, NaN if hidden.
    /// Repeat once per camera, in camera order.
    #[arg(long = "image", required = true)]
    images: Vec<PathBuf>,
    /// The 11 x ncam DLT coefficient file to write.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    convention: ConventionArgs,
    /// Skip the leave-one-out diagnostic (one recalibration per control point).
    #[arg(long)]
    no_leave_one_out: bool,
    /// How many of the worst control points to list per camera.
    #[arg(long, default_value_t = 5)]
    worst: usize,
    /// Print the full result (coefficients, per-point residuals, leave-one-out) as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Report<'a> {
    convention: ImageConvention,
    units_note: &'static str,
    cameras: Vec<CameraReport<'a>>,
}

#[derive(Serialize)]
struct CameraReport<'a> {
    camera: usize,
    image_file: String,
    #[serde(flatten)]
    calibration: &'a CameraCalibration,
}

pub fn run(a: Args, progress: &dyn Progress) -> Result<()> {
    let object = calib::read_object(&a.object)?;
    let mut results = Vec::with_capacity(a.images.len());
    for (k, path) in a.images.iter().enumerate() {
        let image = calib::read_image(path)?;
        if image.len() != object.points.len() {
            bail!(
                "{}: {} image points, but {} has {} control points (one row per control point, NaN where hidden)",
                path.display(),
                image.len(),
                a.object.display(),
                object.points.len()
            );
        }
        let cal = calibrate_camera(&object.points, &image, !a.no_leave_one_out, progress)
            .with_context(|| format!("camera {} ({})", k + 1, path.display()))?;
        results.push(cal);
    }
    let dlts: Vec<_> = results.iter().map(|r| r.dlt).collect();
    let mut out = Outputs::reading(
        std::iter::once(&a.object)
            .chain(&a.images)
            .map(|p| p.as_path()),
    );
    out.add(&a.out, |w| dltdv::write_coefficients(w, &dlts))?;
    out.commit()?;

    if a.json {
        let report = Report {
            convention: a.convention.convention(),
            units_note: "residuals in pixels; rmse_px is the Euclidean RMS over points, rmse_component_px the RMS over u and v components (easyWand's dltRMSE)",
            cameras: results
                .iter()
                .enumerate()
                .map(|(k, c)| CameraReport {
                    camera: k + 1,
                    image_file: a.images[k].display().to_string(),
                    calibration: c,
                })
                .collect(),
        };
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    outln!("wrote {} ({} cameras)", a.out.display(), dlts.len());
    outln!("RMSE in pixels: Euclidean RMS over points, and per u/v component (easyWand's dltRMSE)");
    for (k, c) in results.iter().enumerate() {
        outln!(
            "camera {}: {} points, RMSE {:.4} px (component {:.4} px)",
            k + 1,
            c.n_points,
            c.rmse_px,
            c.rmse_component_px
        );
        let mut worst: Vec<_> = c.points.iter().collect();
        worst.sort_by(|x, y| y.residual_px.total_cmp(&x.residual_px));
        for p in worst.iter().take(a.worst) {
            let loo = match (p.rmse_without_px, p.predicted_px) {
                (Some(r), Some(e)) => {
                    format!(", RMSE without it {r:.4} px, its error when left out {e:.4} px")
                }
                _ => String::new(),
            };
            outln!(
                "  point {} ({}): residual {:.4} px{loo}",
                p.index + 1,
                object.names[p.index],
                p.residual_px
            );
        }
    }
    Ok(())
}
