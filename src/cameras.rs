//! `wingfit cameras`: prints each session camera's decomposition (wingfit-core's `decompose`).
//! It owns the printing only: the reports are wingfit-core's, and it writes no file.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use wingfit_core::formats::dltdv;
use wingfit_core::session::session_camera_reports;
use wingfit_core::session::{Input, Session};

#[derive(clap::Args)]
pub struct Args {
    /// The session file, with one `[[camera]]` table per DLT column.
    session: PathBuf,
    /// Print the cameras as JSON (what `wingfit run` writes to cameras.json).
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let session = Session::load(&a.session)?;
    let Input::TwoD { dlt, .. } = &session.input else {
        bail!(
            "{}: cameras come from DLT coefficients, and this session reads 3D points",
            a.session.display()
        );
    };
    let out =
        session_camera_reports(&session, &dltdv::read_coefficients(dlt)?).with_context(|| {
            format!(
                "{} (DLT coefficients {})",
                a.session.display(),
                dlt.display()
            )
        })?;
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
        if let Some(l) = &c.lens {
            outln!(
                "  lens: k1 {} k2 {} k3 {} p1 {} p2 {} about ({:.2}, {:.2}) px",
                l.k1,
                l.k2,
                l.k3,
                l.p1,
                l.p2,
                l.cx,
                l.cy
            );
        }
    }
    Ok(())
}
