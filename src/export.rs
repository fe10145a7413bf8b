use std::path::PathBuf;

use anyhow::Result;
use wingfit_export::fitdir::FitDir;
use wingfit_export::{gltf, skeleton, usd};

use crate::output::Outputs;

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// glTF 2.0 binary: skinned wing, marker empties, one animation.
    Glb,
    /// USD text: SkelRoot, Skeleton, SkelAnimation, bound rods, marker points.
    Usda,
}

#[derive(clap::Args)]
pub struct Args {
    /// A fit directory written by `wingfit run`.
    fit_dir: PathBuf,
    #[arg(long, value_enum, default_value = "glb")]
    format: Format,
    #[arg(long)]
    out: PathBuf,
}

/// The glb of a fit directory.
pub fn glb(dir: &std::path::Path) -> Result<Vec<u8>> {
    let fit = FitDir::load(dir)?;
    let sk = skeleton::build(&fit, skeleton::Axes::YUp)?;
    Ok(gltf::to_glb(&fit, &sk)?)
}

/// The usda of a fit directory.
pub fn usda(dir: &std::path::Path) -> Result<Vec<u8>> {
    let fit = FitDir::load(dir)?;
    let sk = skeleton::build(&fit, skeleton::Axes::ZUp)?;
    Ok(usd::to_usda(&fit, &sk)?.into_bytes())
}

pub fn run(a: Args) -> Result<()> {
    let bytes = match a.format {
        Format::Glb => glb(&a.fit_dir)?,
        Format::Usda => usda(&a.fit_dir)?,
    };
    let mut out = Outputs::default();
    out.add(&a.out, |w| {
        w.extend_from_slice(&bytes);
        Ok(())
    })?;
    out.commit()?;
    outln!("wrote {} ({} bytes)", a.out.display(), bytes.len());
    Ok(())
}
