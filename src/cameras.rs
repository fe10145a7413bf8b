use std::path::PathBuf;

use anyhow::{Result, bail};
use serde::Serialize;
use wingfit_core::decompose::{
    BlenderCamera, Decomposition, UsdCamera, blender_camera, decompose, pinhole_error,
    to_corner_top_left, usd_camera, view_points,
};
use wingfit_core::formats::dltdv;
use wingfit_core::session::{Input, Session};

#[derive(clap::Args)]
pub struct Args {
    /// The session file, with one [[camera]] table per DLT column.
    session: PathBuf,
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct CameraReport {
    name: String,
    image_size: [u32; 2],
    /// K, R, t in Blender's image coordinates (top-left corner origin, first pixel centre at 0.5).
    decomposition: Decomposition,
    /// The skew-free camera against the DLT over the view at the world origin's depth, pixels.
    pinhole_rms_px: f64,
    pinhole_max_px: f64,
    blender: BlenderCamera,
    /// UsdGeomCamera attributes; its transform is the Blender camera's location and rotation.
    usd: UsdCamera,
}

pub fn run(a: Args) -> Result<()> {
    let session = Session::load(&a.session)?;
    let Input::TwoD { dlt, .. } = &session.input else {
        bail!(
            "{}: cameras come from DLT coefficients, and this session reads 3D points",
            a.session.display()
        );
    };
    let dlts = dltdv::read_coefficients(dlt)?;
    if session.cameras.len() != dlts.len() {
        bail!(
            "{}: {} [[camera]] tables for the {} cameras of {} (each needs its name and image_size)",
            a.session.display(),
            session.cameras.len(),
            dlts.len(),
            dlt.display()
        );
    }
    let mut out = Vec::new();
    for (spec, d) in session.cameras.iter().zip(&dlts) {
        let Some(corner) = to_corner_top_left(d, spec.convention, spec.image_size[1] as f64) else {
            bail!("camera {}: the coefficients are degenerate", spec.name);
        };
        let dec = decompose(&corner)?;
        let pts = view_points(&dec, spec.image_size);
        let (rms, max) = pinhole_error(&corner, &dec, &pts);
        out.push(CameraReport {
            name: spec.name.clone(),
            image_size: spec.image_size,
            blender: blender_camera(&dec, spec.image_size),
            usd: usd_camera(&dec, spec.image_size),
            decomposition: dec,
            pinhole_rms_px: rms,
            pinhole_max_px: max,
        });
    }
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    for c in &out {
        let d = &c.decomposition;
        outln!(
            "{}: {}x{}, f {:.2} / {:.2} px, principal point ({:.2}, {:.2}), skew {:.4} px, pixel aspect {:.5}, centre ({:.4}, {:.4}, {:.4}); as a pinhole camera {:.4} px RMS, {:.4} px at worst",
            c.name,
            c.image_size[0],
            c.image_size[1],
            d.fx,
            d.fy,
            d.cx,
            d.cy,
            d.skew,
            d.pixel_aspect,
            d.centre[0],
            d.centre[1],
            d.centre[2],
            c.pinhole_rms_px,
            c.pinhole_max_px
        );
    }
    Ok(())
}
