//! `wingfit export`: a fit directory to one glb, glTF, USDA or BVH file (wingfit-export writes
//! them; this module picks the format and writes the file).
//! It owns the flags and their checks; every byte of the export is wingfit-export's, and the file
//! is written through `output`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use wingfit_core::formats::PointsFile;
use wingfit_export::interchange::clip::{ClipOptions, Interpolation};
use wingfit_export::interchange::{bvh, gltf, mocap, usd};
use wingfit_export::scene::fitdir::FitDir;
use wingfit_export::scene::{bird, skeleton};

use crate::output::Outputs;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// glTF 2.0 binary: skinned wing, marker empties, one animation.
    Glb,
    /// glTF 2.0 JSON with the binary data embedded: the same content as glb.
    Gltf,
    /// USD text: SkelRoot, Skeleton, SkelAnimation, bound rods, marker points.
    Usda,
    /// BVH of the whole skeleton: the body, the arm and the feathers.
    Bvh,
    /// TRC (OpenSim), millimetres: the measured markers and the fitted joints as virtual
    /// markers (`fit_shoulder`, ...); filled marker samples are gaps, as TRC cannot flag them.
    Trc,
    /// C3D, metres: the same points, provenance in the residuals (-1 missing, 0 filled or fitted).
    C3d,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum InterpolationArg {
    /// glTF LINEAR: lerp and slerp between keys.
    Linear,
    /// glTF CUBICSPLINE (Hermite) where it is smaller than LINEAR.
    Cubic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Bilateral {
    /// The fitted wing alone.
    #[default]
    None,
    /// The full bird: the other wing as the fitted one's mirror image in the body's sagittal
    /// plane (in phase), a body and a tail, all flagged as not measured.
    Mirror,
    /// The full bird from a fit of both wings (a session with `[wings.left]` and
    /// `[wings.right]`): the other wing from its own fit, mirrored only in the frames it lacks
    /// (listed in the notes), a body and a tail.
    Fitted,
}

#[derive(clap::Args)]
pub struct Args {
    /// A fit directory written by `wingfit run`.
    fit_dir: PathBuf,
    #[arg(long, value_enum, default_value = "glb")]
    format: Format,
    /// The file to write (written aside and renamed into place).
    #[arg(long)]
    out: PathBuf,
    /// Resample the animation at this rate (frames per second); default: the capture's.
    #[arg(long)]
    fps: Option<f64>,
    /// Keyframe reduction: the fewest keys per channel (fitted, not just picked) whose played-back
    /// curve stays within this many millimetres (positions) and degrees (rotations) of every
    /// full-rate sample, for each joint (relative to its parent); reduced LINEAR rotation keys
    /// are stored as normalized 16-bit integers. The measured markers keep every sample.
    #[arg(long, value_name = "MM_AND_DEG")]
    max_error: Option<f64>,
    /// How reduced keys are played: `linear` (glTF LINEAR, which every importer plays as
    /// written), or `cubic` (CUBICSPLINE keys with fitted tangents, on the channels where they take
    /// fewer bytes). Blender 5.0's glTF importer drops CUBICSPLINE tangents (its bones then stray
    /// up to 15 mm from the fit on a 500 fps wingbeat), so `cubic` is for players that follow the
    /// spec. Needs --max-error.
    #[arg(long, value_enum, default_value = "linear")]
    interpolation: InterpolationArg,
    /// Export one seamless, looping wingbeat (the Nth full cycle of report.json, from 1).
    #[arg(long, value_name = "CYCLE", num_args = 0..=1, default_missing_value = "1")]
    r#loop: Option<usize>,
    /// Slow motion: the clip lasts N times the capture (with --fps, keys at that rate of the
    /// slowed clip: `--time-scale 20 --fps 25` plays a 500 fps wingbeat 20 times slower at 25 fps).
    #[arg(long, value_name = "N")]
    time_scale: Option<f64>,
    /// Allow a key rate under twice the (slowed) wingbeat rate, which aliases the wingbeat.
    #[arg(long)]
    allow_alias: bool,
    /// Only the wing, for game engines: the skeleton and its meshes, without the markers, the
    /// marker mesh and the cameras.
    #[arg(long)]
    clip_only: bool,
    /// Root motion removed: the bird's travel (the straight line fitted to the root's path) is
    /// taken out of the root and the markers; it beats its wings in place, its bob kept.
    #[arg(long)]
    in_place: bool,
    /// `mirror`: the full bird (the other wing mirrored, a body and a tail); `fitted`: the same
    /// with the other wing's own fit, when the session fitted both wings; glb, glTF, USDA and BVH.
    #[arg(long, value_enum, default_value = "none")]
    bilateral: Bilateral,
}

/// The wingbeat frequency from report.json's cycles: the capture's rate over the mean cycle.
fn wingbeat_hz(fit: &FitDir) -> Option<f64> {
    let n = fit.cycles.len();
    let frames: usize = fit.cycles.iter().map(|(a, b)| b - a).sum();
    (n > 0 && frames > 0).then(|| fit.fps * n as f64 / frames as f64)
}

/// One export of a loaded fit directory.
/// The points file a format is, for TRC and C3D.
fn points_file(format: Format) -> Option<PointsFile> {
    match format {
        Format::Trc => Some(PointsFile::Trc),
        Format::C3d => Some(PointsFile::C3d),
        _ => None,
    }
}

pub fn render(
    fit: &FitDir,
    format: Format,
    opts: &ClipOptions,
    bilateral: Bilateral,
) -> Result<Vec<u8>> {
    // Markers and joints as points: no skeleton.
    if let Some(kind) = points_file(format) {
        return Ok(mocap::to_points_file(fit, kind)?.0);
    }
    let sk = skeleton_for(fit, format, bilateral)?;
    Ok(match format {
        Format::Glb => gltf::to_glb(fit, &sk, opts)?,
        Format::Gltf => gltf::to_gltf(fit, &sk, opts)?.into_bytes(),
        Format::Usda => usd::to_usda(fit, &sk)?.into_bytes(),
        Format::Bvh => bvh::to_bvh(fit, &sk)?.into_bytes(),
        // Written above, without a skeleton.
        Format::Trc | Format::C3d => Vec::new(),
    })
}

/// The axes a format's skeleton is in: USD's Z up (the capture's), glTF's and BVH's Y up.
pub fn axes_of(format: Format) -> skeleton::Axes {
    match format {
        Format::Usda => skeleton::Axes::ZUp,
        _ => skeleton::Axes::YUp,
    }
}

/// The skeleton a format is made from: the bird `bilateral` asks for, built in the capture's
/// axes and turned into the format's (`Skeleton::in_axes`), so that `wingfit run` makes the
/// glb's from the usda's and gets what this makes.
pub fn skeleton_for(
    fit: &FitDir,
    format: Format,
    bilateral: Bilateral,
) -> Result<skeleton::Skeleton> {
    let axes = skeleton::Axes::ZUp;
    let sk = skeleton::build(fit, axes)?;
    let sk = match bilateral {
        Bilateral::None => sk,
        Bilateral::Mirror => bird::full_bird(fit, sk),
        Bilateral::Fitted => {
            let Some(other) = fit.other_wing.as_deref() else {
                bail!(
                    "{}: --bilateral fitted needs a fit of both wings (a session whose [wings.left] and [wings.right] map each wing's markers); this fit has the {} wing alone: use --bilateral mirror",
                    fit.path.display(),
                    fit.side.as_str()
                );
            };
            let other = skeleton::build(other, axes)?;
            bird::with_fitted_wing(fit, sk, &other)?
        }
    };
    Ok(sk.in_axes(axes_of(format)))
}

/// The fit's USDA (`render`'s `Format::Usda`) written to `w` as it is made, not held in memory:
/// a long take's is hundreds of MB.
pub fn write_usda(
    fit: &FitDir,
    sk: &skeleton::Skeleton,
    w: &mut (dyn std::io::Write + Send),
) -> std::io::Result<()> {
    usd::write_usda(w, fit, sk).map_err(std::io::Error::other)
}

/// The fastest clip rate: above any camera's, so a bound on the keys a clip can have.
const MAX_FPS: f64 = 100_000.0;

fn clip_options(a: &Args, fit: &FitDir) -> Result<ClipOptions> {
    if let Some(f) = a.fps
        && !(f > 0.0 && f <= MAX_FPS)
    {
        bail!("--fps {f}: a clip's rate is over 0 and at most {MAX_FPS} frames per second");
    }
    if let Some(e) = a.max_error
        && !(e > 0.0 && e.is_finite())
    {
        bail!("--max-error must be a positive number of millimetres and degrees");
    }
    if a.interpolation == InterpolationArg::Cubic && a.max_error.is_none() {
        bail!("--interpolation cubic applies to reduced keys: give --max-error too");
    }
    let looping = match a.r#loop {
        None => None,
        Some(n) => {
            let c = n.checked_sub(1).and_then(|i| fit.cycles.get(i)).copied();
            Some(c.with_context(|| {
                format!(
                    "{}: the fit has {} full wingbeat cycles, so there is no cycle {n} to loop",
                    a.fit_dir.display(),
                    fit.cycles.len()
                )
            })?)
        }
    };
    if let Some(k) = a.time_scale
        && !(k > 0.0 && k <= 1000.0)
    {
        bail!("--time-scale {k}: slow motion is over 0 and at most 1000 times");
    }
    // Keys under twice the wingbeat's rate cannot show it: 24 keys a second of a 12.8 Hz
    // wingbeat give two poses a beat, not a wingbeat.
    if let (Some(rate), Some(beat)) = (a.fps, wingbeat_hz(fit)) {
        let seen = beat / a.time_scale.unwrap_or(1.0);
        if rate < 2.0 * seen {
            let msg = format!(
                "--fps {rate} is under twice the clip's wingbeat rate ({seen:.2} Hz): the keys would alias the wingbeat; give --fps {:.0} or more, or slow it with --time-scale",
                (2.0 * seen).ceil()
            );
            if !a.allow_alias {
                bail!("{msg} (--allow-alias exports it anyway)");
            }
            eprintln!("warning: {msg}");
        }
    }
    Ok(ClipOptions {
        fps: a.fps,
        time_scale: a.time_scale,
        max_error: a.max_error,
        interpolation: match a.interpolation {
            InterpolationArg::Linear => Interpolation::Linear,
            InterpolationArg::Cubic => Interpolation::Cubic,
        },
        looping,
        clip_only: a.clip_only,
        in_place: a.in_place,
    })
}

pub fn run(a: Args) -> Result<()> {
    let fit = FitDir::load(&a.fit_dir)?;
    let opts = clip_options(&a, &fit)?;
    if !matches!(a.format, Format::Glb | Format::Gltf)
        && (opts.fps.is_some()
            || opts.max_error.is_some()
            || a.interpolation != InterpolationArg::Linear
            || opts.looping.is_some()
            || opts.time_scale.is_some()
            || opts.clip_only
            || opts.in_place)
    {
        bail!(
            "--fps, --max-error, --interpolation, --loop, --time-scale, --clip-only and --in-place apply to glb and gltf exports"
        );
    }
    if a.bilateral != Bilateral::None && points_file(a.format).is_some() {
        bail!(
            "--bilateral applies to glb, gltf, usda and bvh exports: a TRC or C3D holds measured and fitted points, and the full bird's drawn body and tail are neither"
        );
    }
    let mut out = Outputs::reading(fit.inputs().iter().map(|p| p.as_path()));
    let (entry, left_out) = match (a.format, points_file(a.format)) {
        (Format::Usda, _) => {
            let sk = skeleton_for(&fit, Format::Usda, a.bilateral)?;
            (out.add_streamed(&a.out, |w| write_usda(&fit, &sk, w))?, 0)
        }
        (_, Some(kind)) => {
            let (bytes, left_out) = mocap::to_points_file(&fit, kind)?;
            let entry = out.add(&a.out, |w| {
                *w = bytes;
                Ok(())
            })?;
            (entry, left_out)
        }
        (_, None) => {
            let bytes = render(&fit, a.format, &opts, a.bilateral)?;
            let entry = out.add(&a.out, |w| {
                *w = bytes;
                Ok(())
            })?;
            (entry, 0)
        }
    };
    let size = entry.bytes;
    out.commit()?;
    outln!("wrote {} ({size} bytes)", a.out.display());
    if left_out > 0 {
        eprintln!(
            "warning: TRC cannot flag filled samples: {left_out} filled marker samples were written as gaps (the C3D export keeps them, flagged)"
        );
    }
    Ok(())
}
