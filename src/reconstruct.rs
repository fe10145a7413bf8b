//! `wingfit reconstruct` and `wingfit fill`: arguments, wingfit-core's `pipeline::prepare` and
//! bootstrap intervals, the DLTdv-compatible files written under a prefix, and the summaries.
//! It owns the arguments, the summaries and which files go under the prefix; the computation is
//! wingfit-core's, and the files are written through `output`.

use std::path::PathBuf;

use anyhow::Result;
use clap::ValueEnum;
use serde::Serialize;
use wingfit_core::capture::Degree;
use wingfit_core::capture::FillOptions;
use wingfit_core::capture::{CiOptions, OffsetRows, bootstrap_ci};
use wingfit_core::capture::{LengthUnit, ProvenanceCounts, Tracks2d, Tracks3d};
use wingfit_core::formats::{dltdv, provenance};
use wingfit_core::pipeline::{FillSummary, Prepared, Sources, fill, prepare};
use wingfit_core::progress::Progress;
use wingfit_core::session::TrackFiles;

use crate::convention::ConventionArgs;
use crate::output::Outputs;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SplineArg {
    /// MATLAB's 4th order (the study's choice).
    Cubic,
    Quintic,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum OffsetRowsArg {
    /// Rows are master frames, as DLTdv stores them: only sub-frame parts are applied.
    Master,
    /// Rows are each camera's own frames: master frame f is camera frame f + offset.
    Camera,
}

/// The gap-filling flags shared by `reconstruct` and `fill`.
#[derive(Debug, Clone, clap::Args)]
pub struct SplineArgs {
    /// Smoothing parameter p in [0, 1], defined as MATLAB's csaps with the frame number as the
    /// abscissa (1 interpolates). Default: csaps' automatic value for each track.
    #[arg(long)]
    smooth: Option<f64>,
    #[arg(long, value_enum, default_value = "cubic")]
    spline: SplineArg,
    /// Also replace measured samples with the spline's values (flagged `smoothed`).
    #[arg(long)]
    replace_measured: bool,
}

impl SplineArgs {
    fn options(&self, max_gap: usize) -> FillOptions {
        FillOptions {
            max_gap,
            degree: match self.spline {
                SplineArg::Cubic => Degree::Cubic,
                SplineArg::Quintic => Degree::Quintic,
            },
            smooth: self.smooth,
            replace_measured: self.replace_measured,
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    /// DLT coefficient file (11 rows x one column per camera).
    #[arg(long)]
    dlt: PathBuf,
    /// 2D tracks: DLTdv xypts (either header generation) or Argus Clicker xypts.
    #[arg(long)]
    xypts: PathBuf,
    /// DLTdv offsets file (cam1_offset, ...), one row per frame.
    #[arg(long)]
    offsets: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "master")]
    offset_rows: OffsetRowsArg,
    /// Fill 2D gaps of up to this many frames before reconstructing.
    #[arg(long, value_name = "MAX")]
    fill_gaps: Option<usize>,
    #[command(flatten)]
    spline: SplineArgs,
    /// easyWand/Argus camera profile: undistort the 2D points before reconstruction.
    #[arg(long)]
    profile: Option<PathBuf>,
    /// Bootstrap 95% intervals in DLTdv's scheme (writes PREFIXxyzCI.csv).
    #[arg(long)]
    ci: bool,
    /// Bootstrap draws, 20 to 100,000 (fewer cannot give a 95% interval).
    #[arg(long, default_value_t = 250, value_parser = clap::value_parser!(u32).range(20..=100_000))]
    ci_draws: u32,
    /// Seed of the bootstrap; the same seed gives the same intervals.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Frame rate of the capture, recorded in the summary.
    #[arg(long)]
    fps: Option<f64>,
    /// Length unit of the calibration frame.
    #[arg(long, default_value = "m", value_parser = ["m", "cm", "mm"])]
    units: String,
    #[command(flatten)]
    convention: ConventionArgs,
    /// Output prefix: writes PREFIXxyzpts.csv, PREFIXxyzres.csv, PREFIXprovenance.csv (and, with
    /// gap filling, the filled PREFIXxypts.csv and PREFIXxyprovenance.csv).
    #[arg(long)]
    out: String,
    /// Refuse digitised points outside a camera's known image size (a warning otherwise).
    #[arg(long)]
    strict: bool,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct FillArgs {
    /// 2D tracks: DLTdv or Argus xypts.
    #[arg(long)]
    xypts: PathBuf,
    /// The longest gap to fill, in frames.
    #[arg(long)]
    max_gap: usize,
    #[command(flatten)]
    spline: SplineArgs,
    /// Output prefix: writes PREFIXxypts.csv and PREFIXxyprovenance.csv.
    #[arg(long)]
    out: String,
    /// Print a JSON summary (the files written and what was filled).
    #[arg(long)]
    json: bool,
}

fn add_xypts(out: &mut Outputs, prefix: &str, t: &Tracks2d) -> Result<()> {
    let style = dltdv::HeaderStyle::for_names(&t.point_names);
    out.add_streamed(format!("{prefix}xypts.csv"), |w| {
        dltdv::write_xypts(w, t, style)
    })?;
    out.add_streamed(format!("{prefix}xyprovenance.csv"), |w| {
        provenance::write_2d(w, t)
    })?;
    Ok(())
}

pub fn run_fill(a: FillArgs, progress: &dyn Progress) -> Result<()> {
    let mut out = Outputs::prefix(&a.out, "fill", &a.xypts)?;
    let mut tracks = wingfit_core::formats::read_2d(&a.xypts)?;
    let summary = fill(&mut tracks, &a.spline.options(a.max_gap), progress)?;
    out.also_reading([a.xypts.as_path()])?;
    add_xypts(&mut out, &a.out, &tracks)?;
    let written: Vec<String> = out.paths().map(|p| p.display().to_string()).collect();
    out.commit()?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({ "written": written, "fill": summary })
            )?
        );
    } else {
        let c = summary.counts;
        outln!(
            "filled {} samples ({} measured, {} still missing)",
            c.filled,
            c.measured,
            c.missing
        );
        for w in written {
            outln!("wrote {w}");
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct Summary {
    written: Vec<String>,
    points: Vec<String>,
    cameras: usize,
    frames: usize,
    fps: Option<f64>,
    units: &'static str,
    image_convention: wingfit_core::capture::ImageConvention,
    undistorted: bool,
    reconstructed: ProvenanceCounts,
    per_point: Vec<PointSummary>,
    fill: Option<FillSummary>,
}

#[derive(Serialize)]
struct PointSummary {
    point: String,
    reconstructed: usize,
    filled: usize,
    /// Mean DLTdv residual over reconstructed frames, pixels.
    mean_residual_px: f64,
}

pub fn run(a: Args, progress: &dyn Progress) -> Result<()> {
    let mut out = Outputs::prefix(&a.out, "reconstruct", &a.xypts)?;
    let convention = a.convention.convention();
    let rows = match a.offset_rows {
        OffsetRowsArg::Master => OffsetRows::Master,
        OffsetRowsArg::Camera => OffsetRows::Camera,
    };
    let track_files = TrackFiles::Xypts(a.xypts.clone());
    let Prepared {
        cameras,
        tracks,
        mut recon,
        fill: fill_summary,
        warnings,
    } = prepare(
        &Sources {
            dlt: &a.dlt,
            tracks: &track_files,
            offsets: a.offsets.as_deref().map(|o| (o, rows)),
            profile: a.profile.as_deref(),
            session: None,
            convention,
            fill: a.fill_gaps.map(|max| a.spline.options(max)),
            fps: a.fps,
            strict: a.strict,
        },
        progress,
    )?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    recon.units = LengthUnit::parse(&a.units).unwrap_or_default();
    if a.ci {
        let opts = CiOptions {
            draws: a.ci_draws as usize,
            seed: a.seed,
        };
        bootstrap_ci(&cameras, &tracks, &mut recon, opts, progress)?;
    }

    add_outputs(&mut out, &a, &recon, &tracks, fill_summary.is_some())?;
    let written: Vec<String> = out.paths().map(|p| p.display().to_string()).collect();
    out.commit()?;

    let summary = Summary {
        written,
        points: recon.point_names.clone(),
        cameras: cameras.len(),
        frames: recon.n_frames,
        fps: a.fps,
        units: recon.units.as_str(),
        image_convention: convention,
        undistorted: a.profile.is_some(),
        reconstructed: recon.counts(),
        per_point: per_point(&recon),
        fill: fill_summary,
    };
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary);
    }
    Ok(())
}

/// The reconstruction's files under the output prefix, and the filled 2D tracks when gaps were
/// filled.
fn add_outputs(
    out: &mut Outputs,
    a: &Args,
    recon: &Tracks3d,
    tracks: &Tracks2d,
    filled: bool,
) -> Result<()> {
    let style = dltdv::HeaderStyle::for_names(&recon.point_names);
    out.also_reading(
        [
            Some(&a.dlt),
            Some(&a.xypts),
            a.offsets.as_ref(),
            a.profile.as_ref(),
        ]
        .into_iter()
        .flatten()
        .map(|p| p.as_path()),
    )?;
    out.add_streamed(format!("{}xyzpts.csv", a.out), |w| {
        dltdv::write_xyzpts(w, recon, style)
    })?;
    out.add_streamed(format!("{}xyzres.csv", a.out), |w| {
        dltdv::write_xyzres(w, recon, style)
    })?;
    out.add_streamed(format!("{}provenance.csv", a.out), |w| {
        provenance::write_3d(w, recon)
    })?;
    if a.ci {
        out.add_streamed(format!("{}xyzCI.csv", a.out), |w| {
            dltdv::write_xyzci(w, recon, style)
        })?;
    } else {
        // An earlier run's intervals belong to other points (the manifest names them too, but
        // outputs from before manifests do not have one).
        out.stale(format!("{}xyzCI.csv", a.out));
    }
    if filled {
        add_xypts(out, &a.out, tracks)?;
    }
    Ok(())
}

/// Per point: frames reconstructed, how many from filled 2D samples, and the mean residual.
fn per_point(recon: &Tracks3d) -> Vec<PointSummary> {
    recon
        .point_names
        .iter()
        .enumerate()
        .map(|(p, name)| {
            let s = recon.series(p);
            let present: Vec<_> = s.iter().filter(|x| x.is_present()).collect();
            PointSummary {
                point: name.clone(),
                reconstructed: present.len(),
                filled: present
                    .iter()
                    .filter(|x| x.provenance == wingfit_core::capture::Provenance::Filled)
                    .count(),
                mean_residual_px: present.iter().map(|x| x.residual).sum::<f64>()
                    / present.len().max(1) as f64,
            }
        })
        .collect()
}

fn print_summary(summary: &Summary) {
    outln!(
        "{} points x {} frames from {} cameras: {} reconstructed ({} from filled 2D samples)",
        summary.points.len(),
        summary.frames,
        summary.cameras,
        summary.reconstructed.measured
            + summary.reconstructed.filled
            + summary.reconstructed.smoothed,
        summary.reconstructed.filled
    );
    for p in &summary.per_point {
        outln!(
            "  {:<16} {:>6} frames, {:>5} filled, mean residual {:.3} px",
            p.point,
            p.reconstructed,
            p.filled,
            p.mean_residual_px
        );
    }
    for w in &summary.written {
        outln!("wrote {w}");
    }
}
