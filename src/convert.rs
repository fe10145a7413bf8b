//! `wingfit convert`: one 3D marker file into another format (DLTdv xyzpts, TRC, C3D), for the
//! tools a capture goes to next (OpenSim, Blender's C3D importer, Mokka). Reading and writing are
//! wingfit-core's (`formats::read_3d`, `formats::write_3d`); this file only picks the output
//! format from the name, writes atomically and prints what was done. It computes nothing.

use std::path::PathBuf;

use anyhow::{Result, bail};
use wingfit_core::capture::LengthUnit;
use wingfit_core::formats::{PointsFile, read_3d, write_3d};

use crate::output::Outputs;

#[derive(clap::Args)]
pub struct Args {
    /// A 3D marker file: DLTdv xyzpts, C3D, TRC, anipose 3D CSV, or a CSV named by --columns.
    input: PathBuf,
    /// The file to write: .csv (DLTdv xyzpts, named headers), .trc or .c3d.
    #[arg(long)]
    out: PathBuf,
    /// For a CSV whose columns are named by a pattern, e.g. "{name}_rot_xyz_{axis}".
    #[arg(long)]
    columns: Option<String>,
    /// The output's length unit (m, cm or mm) [default: the input's own].
    #[arg(long)]
    units: Option<String>,
    /// The unit of a CSV input (m, cm or mm), which CSVs do not state; C3D and TRC files say
    /// their own.
    #[arg(long, default_value = "m")]
    input_units: String,
    /// The frame rate of an input that states none (DLTdv xyzpts, CSVs), frames per second;
    /// C3D and TRC files say their own.
    #[arg(long)]
    fps: Option<f64>,
}

fn unit(flag: &str, u: &str) -> Result<LengthUnit> {
    LengthUnit::parse(u).ok_or_else(|| anyhow::anyhow!("{flag} {u}: give m, cm or mm"))
}

pub fn run(a: Args) -> Result<()> {
    let ext = a
        .out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let kind = match ext.as_deref() {
        Some("csv") => PointsFile::Xyzpts,
        Some("trc") => PointsFile::Trc,
        Some("c3d") => PointsFile::C3d,
        _ => bail!(
            "--out {}: name the output .csv (DLTdv xyzpts), .trc or .c3d",
            a.out.display()
        ),
    };
    let input_units = unit("--input-units", &a.input_units)?;
    let to = a.units.as_deref().map(|u| unit("--units", u)).transpose()?;
    let mut tracks = read_3d(&a.input, a.columns.as_deref(), input_units, to)?;
    if let Some(f) = a.fps {
        if !(f > 0.0 && f <= 1e6) {
            bail!("--fps {f}: a frame rate is over 0 and at most 1,000,000 frames per second");
        }
        tracks.fps = tracks.fps.or(Some(f));
    }
    // TRC and C3D state a rate; a made-up one would be a silent lie.
    if tracks.fps.is_none() && kind != PointsFile::Xyzpts {
        bail!(
            "{}: the file states no frame rate, which a {} file must: give --fps",
            a.input.display(),
            if kind == PointsFile::Trc {
                "TRC"
            } else {
                "C3D"
            }
        );
    }
    let (bytes, left_out) = write_3d(&tracks, kind)?;
    let mut out = Outputs::reading([a.input.as_path()]);
    out.add(&a.out, |w| {
        w.extend_from_slice(&bytes);
        Ok(())
    })?;
    out.commit()?;
    let counts = tracks.counts();
    outln!(
        "wrote {}: {} points x {} frames in {}, {} measured and {} filled samples",
        a.out.display(),
        tracks.n_points(),
        tracks.n_frames,
        tracks.units.as_str(),
        counts.measured + counts.smoothed,
        counts.filled
    );
    if left_out > 0 {
        eprintln!(
            "warning: TRC cannot flag filled samples: {left_out} of them were written as gaps (C3D keeps them, flagged)"
        );
    }
    Ok(())
}
