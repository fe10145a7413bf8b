//! `wingfit check`: whether an output is one whole output of one run, as its manifest lists it.
//! It owns the verdict it prints; the hashing is wingfit-core's `manifest`, and taking the
//! output's claim, which completes a commit a dead writer left, is `claim`'s.

use std::path::PathBuf;

use anyhow::Result;
use wingfit_core::formats::manifest::{FIT_MANIFEST, Manifest};

use crate::claim::{Claim, folder_of};
use crate::output::{prefix_manifest, split_prefix};

#[derive(clap::Args)]
pub struct Args {
    /// A folder written by `run`, `overlay` or `synth`, or the `--out` prefix of `reconstruct`
    /// or `fill`.
    output: String,
    /// Print the manifest as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let given = PathBuf::from(&a.output);
    // A folder's one manifest, or every command's manifest under a prefix.
    let (folder, manifests, _claim) = if given.is_dir() && !a.output.ends_with('/') {
        let name = given
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let claim = Claim::take(&folder_of(&given), &name, &a.output)?;
        (given.clone(), vec![given.join(FIT_MANIFEST)], claim)
    } else {
        let (folder, name) = split_prefix(&a.output);
        // Taking the claim completes a commit its dead writer left unfinished.
        let claim = Claim::take(&folder, &name, &a.output)?;
        let found: Vec<PathBuf> = ["fill", "reconstruct"]
            .iter()
            .map(|c| folder.join(prefix_manifest(&name, c)))
            .filter(|m| m.is_file())
            .collect();
        (folder, found, claim)
    };
    if !manifests.iter().any(|m| m.is_file()) {
        anyhow::bail!(
            "{}: no manifest ({}), so it is not a whole wingfit output (an interrupted command, or one from before wingfit wrote manifests)",
            a.output,
            manifests.first().map_or_else(
                || format!("{}COMMAND-manifest.json", a.output),
                |m| m.display().to_string()
            )
        );
    }
    for path in &manifests {
        let m = Manifest::read(path)?;
        m.verify(path, &folder)?;
        if a.json {
            outln!("{}", m.to_json().trim_end());
        } else {
            let bytes: u64 = m.files.iter().map(|f| f.bytes).sum();
            outln!(
                "{}: whole, {} files ({bytes} bytes) written by wingfit {} `{}` from {}",
                a.output,
                m.files.len(),
                m.wingfit,
                m.command,
                m.source
            );
        }
    }
    Ok(())
}
