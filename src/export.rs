//! `wingfit export`: a fit directory to one glb, glTF, USDA or BVH file (wingfit-export writes
//! them; this module picks the format and writes the file).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use wingfit_export::interchange::clip::ClipOptions;
use wingfit_export::interchange::{bvh, gltf, usd};
use wingfit_export::scene::fitdir::FitDir;
use wingfit_export::scene::skeleton;

use crate::output::Outputs;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// glTF 2.0 binary: skinned wing, marker empties, one animation.
    Glb,
    /// glTF 2.0 JSON with the binary data embedded: the same content as glb.
    Gltf,
    /// USD text: SkelRoot, Skeleton, SkelAnimation, bound rods, marker points.
    Usda,
    /// BVH of the bone chain.
    Bvh,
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
    /// Keyframe reduction: drop keys while the played-back pose stays within this many
    /// millimetres (positions) and degrees (rotations) of every full-rate sample.
    #[arg(long, value_name = "MM_AND_DEG")]
    max_error: Option<f64>,
    /// Export one seamless, looping wingbeat (the Nth full cycle of report.json, from 1).
    #[arg(long, value_name = "CYCLE", num_args = 0..=1, default_missing_value = "1")]
    r#loop: Option<usize>,
}

/// One export of a loaded fit directory.
pub fn render(fit: &FitDir, format: Format, opts: &ClipOptions) -> Result<Vec<u8>> {
    let axes = match format {
        Format::Usda => skeleton::Axes::ZUp,
        _ => skeleton::Axes::YUp,
    };
    let sk = skeleton::build(fit, axes)?;
    Ok(match format {
        Format::Glb => gltf::to_glb(fit, &sk, opts)?,
        Format::Gltf => gltf::to_gltf(fit, &sk, opts)?.into_bytes(),
        Format::Usda => usd::to_usda(fit, &sk)?.into_bytes(),
        Format::Bvh => bvh::to_bvh(fit, &sk)?.into_bytes(),
    })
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
    Ok(ClipOptions {
        fps: a.fps,
        max_error: a.max_error,
        looping,
    })
}

pub fn run(a: Args) -> Result<()> {
    let fit = FitDir::load(&a.fit_dir)?;
    let opts = clip_options(&a, &fit)?;
    if !matches!(a.format, Format::Glb | Format::Gltf)
        && (opts.fps.is_some() || opts.max_error.is_some() || opts.looping.is_some())
    {
        bail!("--fps, --max-error and --loop apply to glb and gltf exports");
    }
    let bytes = render(&fit, a.format, &opts)?;
    let mut out = Outputs::reading(fit.inputs().iter().map(|p| p.as_path()));
    out.add(&a.out, |w| {
        w.extend_from_slice(&bytes);
        Ok(())
    })?;
    out.commit()?;
    outln!("wrote {} ({} bytes)", a.out.display(), bytes.len());
    Ok(())
}
