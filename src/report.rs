//! `wingfit report`: a fit directory's capture report, one self-contained HTML file, with an
//! overlay frame per camera drawn over the session's footage when the session is at hand. It owns
//! the arguments and finding the session; the page is wingfit-export's (`report`), the drawing
//! `raster`'s, and the file is written through `output`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use wingfit_core::formats::dltdv;
use wingfit_core::formats::manifest::{FIT_MANIFEST, Manifest};
use wingfit_core::session::{Input, Session};
use wingfit_export::raster::footage::Footage;
use wingfit_export::raster::overlay;
use wingfit_export::raster::view::View;
use wingfit_export::report::{self, Fit, OverlayFrame, ReportData};
use wingfit_export::scene::fitdir::FitDir;
use wingfit_export::scene::skeleton::{self, Axes};

use crate::output::Outputs;

#[derive(clap::Args)]
pub struct Args {
    /// The fit directory (`wingfit run SESSION --out DIR`).
    fit: PathBuf,
    /// The report file, HTML.
    #[arg(long)]
    out: PathBuf,
    /// The session, for an overlay frame over each camera's footage (default: the session the
    /// fit directory's manifest names, when it is still there).
    #[arg(long)]
    session: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let data = ReportData::load(&a.fit)?;
    let session = match &a.session {
        Some(p) => Some(Session::load(p)?),
        None => Manifest::read(&a.fit.join(FIT_MANIFEST))
            .ok()
            .map(|m| PathBuf::from(m.source))
            .filter(|p| p.is_file())
            .and_then(|p| Session::load(&p).ok()),
    };
    let (frames, note) = overlay_frames(session.as_ref(), &data.fit);
    if let (Some(n), true) = (&note, session.is_some()) {
        eprintln!("warning: {n}");
    }
    let html = report::render(&data, &frames, note.as_deref())?;
    let mut inputs = data.inputs();
    inputs.extend(session.iter().map(|s| s.path.clone()));
    let mut out = Outputs::reading(inputs.iter().map(|p| p.as_path()));
    out.add(&a.out, |w| {
        w.extend_from_slice(html.as_bytes());
        Ok(())
    })?;
    out.commit()?;
    outln!("wrote {} ({} bytes)", a.out.display(), html.len());
    Ok(())
}

/// One overlay frame per session camera with footage, at the middle of the first downstroke (or
/// of the fitted frames); with none, why not.
pub fn overlay_frames(
    session: Option<&Session>,
    fit: &FitDir,
) -> (Vec<OverlayFrame>, Option<String>) {
    let Some(session) = session else {
        return (
            Vec::new(),
            Some("the report was made without the session, so there is no footage to draw over (give --session)".into()),
        );
    };
    match draw_overlays(session, fit) {
        Ok(frames) if frames.is_empty() => (
            frames,
            Some("no camera of the session has footage (a [[camera]] `footage` pattern)".into()),
        ),
        Ok(frames) => (frames, None),
        Err(e) => (
            Vec::new(),
            Some(format!("the overlay frames could not be drawn: {e:#}")),
        ),
    }
}

fn draw_overlays(session: &Session, fit: &FitDir) -> Result<Vec<OverlayFrame>> {
    let Input::TwoD { dlt, .. } = &session.input else {
        return Ok(Vec::new());
    };
    if session.cameras.iter().all(|c| c.footage.is_none()) {
        return Ok(Vec::new());
    }
    let cameras = wingfit_core::session::session_cameras(session, &dltdv::read_coefficients(dlt)?)?;
    let fitted_frames: Vec<usize> = (0..fit.joints.len())
        .filter(|&f| fit.joints[f].is_some())
        .collect();
    let Some(&middle) = fitted_frames.get(fitted_frames.len() / 2) else {
        return Ok(Vec::new());
    };
    let f = fit
        .cycles
        .first()
        .map(|&(a, b)| (a + b) / 2)
        .filter(|&f| fit.joints.get(f).is_some_and(Option::is_some))
        .unwrap_or(middle);
    let sk = skeleton::build(fit, Axes::ZUp)?;
    let fitted = skeleton::fitted_markers(fit, &sk);
    let mut out = Vec::new();
    for (spec, camera) in session.cameras.iter().zip(&cameras) {
        let Some(footage) = Footage::open(spec)? else {
            continue;
        };
        footage.check(&[f])?;
        let view = View::new(camera, session.units.metres_per_unit())?;
        let mut canvas = footage.read(f)?;
        let shape = overlay::wing_shape(fit, &sk, f);
        overlay::draw(&mut canvas, &view, fit, &sk, &fitted, f, shape.as_ref());
        out.push(OverlayFrame {
            camera: camera.name.clone(),
            frame: f,
            png: overlay::png(&canvas, true)?,
        });
    }
    Ok(out)
}

/// The report of `fit`, the fit directory being built at `staging` (no manifest yet), for
/// `wingfit run`.
pub fn render_staged(fit: Fit<'_>, staging: &Path, session: &Session) -> Result<String> {
    let data = ReportData::of_fit(fit, staging).context("reading back the fit directory")?;
    let (frames, note) = overlay_frames(Some(session), &data.fit);
    if let Some(n) = &note
        && !n.starts_with("no camera")
    {
        eprintln!("warning: {n}");
    }
    Ok(report::render(&data, &frames, note.as_deref())?)
}
