//! The wingfit command line: argument parsing, progress, reading and writing files. Every
//! computation lives in wingfit-core.

/// println! that does not panic when the reader of stdout has gone (`wingfit info X | head`).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

mod calibrate;
mod cameras;
mod check;
mod claim;
mod convention;
mod convert;
mod export;
mod info;
mod output;
mod overlay;
mod progress;
mod reconstruct;
mod report;
mod run;
mod synth;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "wingfit",
    version,
    about = "Multi-camera bird-wing motion capture: DLT calibration, gap filling, 3D reconstruction, a fitted bone-and-feather wing, and its export"
)]
struct Cli {
    /// How to show progress on long work (JSON lines go to stderr).
    #[arg(long, value_enum, default_value_t = progress::Mode::Auto, global = true)]
    progress: progress::Mode,
    /// The largest input file read, in MB: a guard against reading a device or a wrong file.
    #[arg(long, default_value_t = 1024, global = true, value_parser = clap::value_parser!(u64).range(1..=1_048_576))]
    max_input_mb: u64,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// DLT-calibrate cameras from a calibration object and its digitised image points.
    Calibrate(calibrate::Args),
    /// Reconstruct 3D trajectories from 2D tracks and DLT coefficients, as DLTdv does.
    Reconstruct(reconstruct::Args),
    /// Fill gaps in 2D tracks with smoothing splines, flagging what was filled.
    Fill(reconstruct::FillArgs),
    /// Fit the wing rig to a capture described by a session file and write the fit directory.
    Run(run::Args),
    /// Decompose each session camera's DLT into a real camera (K, R, centre) with Blender settings.
    Cameras(cameras::Args),
    /// Export a fit directory for graphics tools.
    Export(export::Args),
    /// Draw the fit over one camera's footage (or on transparent frames) for checking and compositing.
    Overlay(overlay::Args),
    /// Summarise any capture file wingfit reads: points, cameras, frames, coverage and gaps.
    Info(info::Args),
    /// Convert a 3D marker file (DLTdv xyzpts, C3D, TRC, anipose or named-column CSV) to xyzpts,
    /// TRC or C3D, provenance kept where the format has a place for it.
    Convert(convert::Args),
    /// Write a fit directory's capture report: one self-contained HTML page of its figures.
    Report(report::Args),
    /// Check an output (a fit directory, an overlay or synth folder, or a reconstruct prefix)
    /// against its manifest, completing a commit that an interrupted command left half done.
    Check(check::Args),
    /// Write a synthetic capture (cameras, calibration object, 2D tracks, ground truth).
    Synth(synth::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    claim::on_signals();
    wingfit_core::formats::set_input_limit(cli.max_input_mb << 20);
    let reporter = progress::Reporter::new(cli.progress);
    let result = match cli.command {
        Command::Calibrate(a) => calibrate::run(a, &reporter),
        Command::Reconstruct(a) => reconstruct::run(a, &reporter),
        Command::Fill(a) => reconstruct::run_fill(a, &reporter),
        Command::Run(a) => run::run(a, &reporter),
        Command::Cameras(a) => cameras::run(a),
        Command::Export(a) => export::run(a),
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Report(a) => report::run(a),
        Command::Overlay(a) => overlay::run(a, &reporter),
        Command::Synth(a) => synth::run(a),
        Command::Check(a) => check::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
