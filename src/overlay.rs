//! `wingfit overlay`: arguments, the checks of the footage before anything is drawn, and the
//! frames written as one folder. The drawing is wingfit-export's (`overlay`, `footage`, `view`).
//! It owns the arguments and the checks; it projects and draws nothing itself, and writes through
//! `output`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use wingfit_core::capture::Camera;
use wingfit_core::formats::dltdv;
use wingfit_core::progress::Progress;
use wingfit_core::session::{Input, Session};
use wingfit_export::raster::footage::Footage;
use wingfit_export::raster::overlay;
use wingfit_export::raster::view::View;
use wingfit_export::scene::fitdir::FitDir;
use wingfit_export::scene::skeleton::{self, Axes, FittedMarker, Skeleton};

use crate::output::{Outputs, Staged};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImageFormat {
    /// 8-bit sRGB; RGB over footage, RGBA (straight alpha) without.
    Png,
    /// Half-float RGBA, linear, premultiplied alpha: for compositing.
    Exr,
}

#[derive(clap::Args)]
pub struct Args {
    /// The session file: its DLT coefficients and `[[camera]]` tables give the camera.
    session: PathBuf,
    /// The fit directory (`wingfit run SESSION --out DIR`).
    #[arg(long)]
    fit: PathBuf,
    /// The camera's `name` in the session.
    #[arg(long)]
    camera: String,
    /// Folder for NAME_00000.png (or .exr), one per capture frame.
    #[arg(long)]
    out: PathBuf,
    /// Capture frames A..B, both included (default: every frame of the fit).
    #[arg(long, value_name = "A..B")]
    frames: Option<String>,
    #[arg(long, value_enum, default_value = "png")]
    format: ImageFormat,
    /// Draw on transparent frames even when the camera has footage.
    #[arg(long)]
    no_footage: bool,
    /// Also write NAME_mask_00000.png: the fitted wing's silhouette, 8-bit grey coverage.
    #[arg(long)]
    mask: bool,
    /// Also write NAME_points.csv: the fitted joints and measured markers projected into the
    /// camera (pixels in the session's image convention), one row per frame.
    #[arg(long)]
    points: bool,
}

fn frame_range(s: &str, n: usize) -> Result<Vec<usize>> {
    let parse = |x: &str| {
        x.trim()
            .parse::<usize>()
            .with_context(|| format!("--frames {s}: `{x}` is not a frame number"))
    };
    let (a, b) = s
        .split_once("..")
        .with_context(|| format!("--frames {s}: give a range A..B"))?;
    let (a, b) = (parse(a)?, parse(b.trim_start_matches('='))?);
    if a > b || b >= n {
        bail!(
            "--frames {s}: the fit has frames 0..{}",
            n.saturating_sub(1)
        );
    }
    Ok((a..=b).collect())
}

pub fn run(a: Args, progress: &dyn Progress) -> Result<()> {
    let mut out = Outputs::folder(&a.out, "overlay", &a.fit)?;
    let (session, cameras, k) = session_camera(&a)?;
    let camera = &cameras[k];
    let view = View::new(camera, session.units.metres_per_unit())?;
    let fit = FitDir::load(&a.fit)?;
    let sk = skeleton::build(&fit, Axes::ZUp)?;
    let fitted = skeleton::fitted_markers(&fit, &sk);
    // A fit of both wings draws the other one too, from its own fit.
    let other = match fit.other_wing.as_deref() {
        Some(o) => {
            let osk = skeleton::build(o, Axes::ZUp)?;
            let ofitted = skeleton::fitted_markers(o, &osk);
            Some((o, osk, ofitted))
        }
        None => None,
    };
    let n = fit.joints.len();
    let frames = match &a.frames {
        Some(s) => frame_range(s, n)?,
        None => (0..n).collect(),
    };
    let footage = if a.no_footage {
        None
    } else {
        Footage::open(&session.cameras[k])?
    };
    // Every footage frame is checked before anything is drawn, so that a missing or mis-sized
    // frame stops the overlay with nothing written.
    if let Some(f) = &footage {
        f.check(&frames)?;
    }
    let ext = match a.format {
        ImageFormat::Png => "png",
        ImageFormat::Exr => "exr",
    };
    // Its inputs: the session, the fit directory's files, and the footage frames it draws over.
    let mut inputs = fit.inputs();
    inputs.push(a.session.clone());
    if let Some(f) = &footage {
        for &k in &frames {
            inputs.extend(f.path(k).ok());
        }
    }
    out.also_reading(inputs.iter().map(|p| p.as_path()))?;
    progress.start("overlay", frames.len() as u64);
    let staged: Vec<_> = frames
        .par_iter()
        .map(|&f| -> Result<_> {
            let staged = draw_frame(
                &a,
                &out,
                &Drawing {
                    view: &view,
                    fit: &fit,
                    sk: &sk,
                    fitted: &fitted,
                    other: other.as_ref().map(|(o, osk, of)| (*o, osk, of.as_slice())),
                    footage: footage.as_ref(),
                    camera: &camera.name,
                    ext,
                },
                f,
            )?;
            progress.advance(1);
            Ok(staged)
        })
        .collect::<Result<_>>()?;
    progress.finish();
    if a.points {
        let csv = overlay::points_csv(&view, &fit, &frames);
        out.add(a.out.join(format!("{}_points.csv", camera.name)), |w| {
            w.extend_from_slice(csv.as_bytes());
            Ok(())
        })?;
    }
    for s in staged.into_iter().flatten() {
        out.push(s);
    }
    out.commit()?;
    outln!(
        "wrote {} frames of camera {} to {}{}",
        frames.len(),
        camera.name,
        a.out.display(),
        if footage.is_some() {
            " (over its footage)"
        } else {
            " (transparent)"
        }
    );
    Ok(())
}

/// The session and its cameras, and the index of the camera the overlay is drawn for.
fn session_camera(a: &Args) -> Result<(Session, Vec<Camera>, usize)> {
    let session = Session::load(&a.session)?;
    let Input::TwoD { dlt, .. } = &session.input else {
        bail!(
            "{}: overlays need the cameras' DLT coefficients, and this session reads 3D points",
            a.session.display()
        );
    };
    let cameras =
        wingfit_core::session::session_cameras(&session, &dltdv::read_coefficients(dlt)?)?;
    let Some(k) = cameras.iter().position(|c| c.name == a.camera) else {
        bail!(
            "{}: no camera named `{}` (its cameras: {})",
            a.session.display(),
            a.camera,
            cameras
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    };
    Ok((session, cameras, k))
}

/// What every frame of the overlay is drawn with.
struct Drawing<'a> {
    view: &'a View<'a>,
    fit: &'a FitDir,
    sk: &'a Skeleton,
    fitted: &'a [FittedMarker],
    /// The other wing of a two-wing fit: its fit, skeleton and fitted markers.
    other: Option<(&'a FitDir, &'a Skeleton, &'a [FittedMarker])>,
    footage: Option<&'a Footage>,
    camera: &'a str,
    ext: &'static str,
}

/// Frame `f` drawn over its footage (or on a transparent canvas), and its mask when asked for.
fn draw_frame(a: &Args, out: &Outputs, d: &Drawing, f: usize) -> Result<Vec<Staged>> {
    let mut canvas = match d.footage {
        Some(ft) => ft.read(f)?,
        None => tiny_skia::Pixmap::new(d.view.size[0], d.view.size[1])
            .context("the camera's image size is too large to draw")?,
    };
    let shape = overlay::wing_shape(d.fit, d.sk, f);
    overlay::draw(
        &mut canvas,
        d.view,
        d.fit,
        d.sk,
        d.fitted,
        f,
        shape.as_ref(),
    );
    let other_shape = d.other.and_then(|(o, osk, of)| {
        let shape = overlay::wing_shape(o, osk, f);
        overlay::draw(&mut canvas, d.view, o, osk, of, f, shape.as_ref());
        shape
    });
    let bytes = match a.format {
        ImageFormat::Png => overlay::png(&canvas, d.footage.is_some())?,
        ImageFormat::Exr => overlay::exr(&canvas)?,
    };
    let mut staged = vec![out.write(a.out.join(format!("{}_{f:05}.{}", d.camera, d.ext)), &bytes)?];
    if a.mask {
        let m = overlay::wing_mask(d.view, shape.iter().chain(other_shape.iter()))
            .context("the camera's image size is too large to draw")?;
        let png = overlay::png_grey(m.data(), d.view.size[0], d.view.size[1])?;
        staged.push(out.write(a.out.join(format!("{}_mask_{f:05}.png", d.camera)), &png)?);
    }
    Ok(staged)
}
