//! `wingfit run`: a session fitted by wingfit-core's `Session::run`, its fit directory (with
//! wing.glb and wing.usda from wingfit-export) committed as one folder, and the summary printed.
//! It owns the arguments and the summary; the fit and the files' contents are the libraries', and
//! the folder is committed through `output`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use wingfit_core::pipeline::{FitFile, RunOptions};
use wingfit_core::progress::Progress;
use wingfit_core::session::{Session, Solver};

use wingfit_core::formats::manifest::{Entry, FIT_MANIFEST, Manifest};

use crate::export::{Bilateral, Format};
use crate::output::Outputs;
use wingfit_export::report::Fit;

/// A line of the summary, onto a String.
macro_rules! summary_line {
    ($s:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($s, $($arg)*);
    }};
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SolverArg {
    Analytic,
    Lsq,
}

#[derive(clap::Args)]
pub struct Args {
    /// The session file (TOML): capture files, frame rate, units, up axis, rig and marker names.
    session: PathBuf,
    /// Folder for joints.csv, kinematics.csv, feathers.csv, markers.csv, frozen.csv, mesh.csv and
    /// report.json.
    #[arg(long)]
    out: PathBuf,
    /// Override the session's solver.
    #[arg(long, value_enum)]
    solver: Option<SolverArg>,
    /// The rig (TOML), in place of the session's `rig` or where it names none.
    #[arg(long)]
    rig: Option<PathBuf>,
    /// Print report.json to stdout as well.
    #[arg(long)]
    json: bool,
    /// Refuse digitised points outside a camera's image size (a warning otherwise).
    #[arg(long)]
    strict: bool,
    /// Bootstrap the whole fit N times (2D points perturbed by their own noise, then fill,
    /// reconstruction and fit again) for 95% bands on the joint angles and bone lengths, in
    /// report.json's `uncertainty` and report.html; 0 for none.
    #[arg(long, value_name = "N", default_value_t = 0)]
    bootstrap: usize,
    /// The bootstrap's random seed: the same seed gives the same bands on any number of threads.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

pub fn run(a: Args, progress: &dyn Progress) -> Result<()> {
    let mut out = Outputs::folder(&a.out, "run", &a.session)?;
    let session = Session::load(&a.session)?;
    let opts = RunOptions {
        solver: a.solver.map(|s| match s {
            SolverArg::Analytic => Solver::Analytic,
            SolverArg::Lsq => Solver::Lsq,
        }),
        rig: a.rig.clone(),
        strict: a.strict,
        no_bootstrap: a.bootstrap == 0,
    };
    let mut fitted = session.run(&opts, progress)?;
    if a.bootstrap > 0 {
        // A capture of 3D points has no 2D tracks to perturb: said, not fatal.
        let outcome = fitted
            .bootstrap(a.bootstrap, a.seed, progress)
            .map_err(|e| {
                eprintln!("warning: no bootstrap: {e}");
                e.to_string()
            });
        fitted.uncertainty = Some(outcome);
    }
    for w in &fitted.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(o) = &fitted.other_wing {
        for w in &o.warnings {
            eprintln!("warning: the {} wing: {w}", o.result.side.as_str());
        }
    }
    if fitted.cameras_unused() {
        eprintln!(
            "warning: the session's [[camera]] tables are not used: its capture is 3D points, without DLT coefficients"
        );
    }
    let inputs = fitted.inputs();
    out.also_reading(inputs.iter().map(|p| p.as_path()))?;
    // The tables are written as they are rendered, never held whole (a long take's are hundreds
    // of MB), each round of rows written and hashed while the next renders.
    // The other wing's folder gets a manifest of its own as well, so that it reads, exports and
    // reports on its own (`wingfit export OUT/left_wing`).
    let other_dir = fitted
        .other_wing
        .as_ref()
        .map(|o| wingfit_core::pipeline::other_wing_dir(o.result.side) + "/");
    let mut other_files = Vec::new();
    // Counted in outputs: the fit directory's tables, wing.glb, wing.usda, the report(s).
    progress.start("writing outputs", 4);
    fitted.each_fit_dir_file(|name, file| {
        let path = a.out.join(&name);
        let entry = match file {
            FitFile::Bytes(bytes) => out.add(path, |w| {
                *w = bytes;
                Ok(())
            })?,
            FitFile::Render(render) => out.add_streamed(path, |w| render(w))?,
        };
        if let Some(rest) = other_dir.as_deref().and_then(|d| name.strip_prefix(d)) {
            other_files.push(Entry {
                name: rest.to_owned(),
                ..entry.clone()
            });
        }
        anyhow::Ok(())
    })?;
    // What is printed at the end is made now, so that the fit can be let go of while the
    // exports run: a long take's is hundreds of MB.
    let summary = {
        let report = fitted.report();
        if a.json {
            serde_json::to_string_pretty(&report)? + "\n"
        } else {
            let mut s = String::new();
            if let Some(o) = &fitted.other_wing {
                summary_line!(s, "{} wing:", fitted.result.side.as_str());
                print_summary(report.fit, &mut s);
                summary_line!(
                    s,
                    "{} wing (in {}):",
                    o.result.side.as_str(),
                    wingfit_core::pipeline::other_wing_dir(o.result.side)
                );
                print_summary(o.report().fit, &mut s);
            } else {
                print_summary(report.fit, &mut s);
            }
            s
        }
    };
    // The exports are made from what the files just written read back as (`Tables::of_fit`),
    // as `wingfit export` makes them, without reading a long take's tables back.
    let tables = fitted.into_tables();
    release_freed_memory();
    progress.advance(1);
    let staging = out
        .staging()
        .context("the fit directory is built aside")?
        .to_owned();
    let mut fit_dir = wingfit_export::scene::fitdir::FitDir::read_with(&staging, Some(tables))
        .context("reading back the fit directory")?;
    fit_dir.path = a.out.clone();
    // Written as it is made: a long take's USDA is the largest file of the run.
    let sk = crate::export::skeleton_for(&fit_dir, Format::Usda, Bilateral::None)
        .context("exporting wing.usda")?;
    out.add_streamed(a.out.join("wing.usda"), |w| {
        crate::export::write_usda(&fit_dir, &sk, w)
    })
    .context("exporting wing.usda")?;
    progress.advance(1);
    let other_fit = fit_dir.other_wing.take();
    // The glb's skeleton is the usda's turned into its axes, as `skeleton_for` makes it.
    let glb = {
        let sk = sk.in_axes(crate::export::axes_of(Format::Glb));
        wingfit_export::interchange::gltf::Glb::of(&fit_dir, &sk, &Default::default())
            .context("exporting wing.glb")?
    };
    // wing.glb is written (and hashed) on a thread of its own while report.html renders: each
    // is one core's work, and a long take's glb is 100 MB.
    let (glb_written, html) = std::thread::scope(|s| {
        let writing = s.spawn(|| {
            out.write_with(a.out.join("wing.glb"), |w| {
                glb.write_to(w).map_err(std::io::Error::other)
            })
        });
        let html = crate::report::render_staged(Fit::Lent(&fit_dir), &staging, &session);
        (writing.join(), html)
    });
    drop(glb);
    out.push(
        glb_written
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            .context("exporting wing.glb")?,
    );
    progress.advance(1);
    let html = html.context("writing report.html")?;
    out.add(a.out.join("report.html"), |w| {
        *w = html.into_bytes();
        Ok(())
    })?;
    if let (Some(dir), Some(other)) = (&other_dir, other_fit) {
        // The other wing's report, then its manifest, last in its folder.
        let html = crate::report::render_staged(Fit::Own(other), &staging.join(dir), &session)
            .context("writing the other wing's report.html")?;
        other_files.push(Entry::of("report.html", html.as_bytes()));
        out.add(a.out.join(dir).join("report.html"), |w| {
            *w = html.into_bytes();
            Ok(())
        })?;
        other_files.sort_by(|x, y| x.name.cmp(&y.name));
        let manifest = Manifest {
            wingfit: env!("CARGO_PKG_VERSION").to_owned(),
            command: "run".into(),
            source: a.session.display().to_string(),
            files: other_files,
        };
        let text = serde_json::to_string_pretty(&manifest)? + "\n";
        out.add(a.out.join(dir).join(FIT_MANIFEST), |w| {
            *w = text.into_bytes();
            Ok(())
        })?;
    }
    progress.finish();
    out.commit()?;
    {
        use std::io::Write as _;
        let _ = std::io::stdout().write_all(summary.as_bytes());
    }
    if !a.json {
        outln!("wrote {}", a.out.display());
    }
    Ok(())
}

/// Hands the memory the fit freed back to the system. glibc keeps freed blocks for reuse, and
/// the fit's are spread through heaps its worker threads made, between the tables the exports
/// still need: without this a 200,000-frame run held 60-90 MB more while it wrote wing.usda.
fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim has no preconditions; it only returns free memory to the system.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// What a user reads after a run, onto `s`: frames fitted, warnings, bones, body, markers and
/// wingbeats.
fn print_summary(report: wingfit_core::wing::Report<'_>, s: &mut String) {
    let solver = report.solver;
    summary_line!(
        s,
        "{} frames, {} with markers, {} fitted with the {:?} solver",
        report.frames,
        report.marked_frames,
        report.fitted_frames,
        solver
    );
    for w in report.warnings {
        summary_line!(s, "  warning: {w}");
    }
    for u in &report.unfitted {
        summary_line!(s, "  {} frames {}", u.frames.len(), u.reason);
    }
    for b in &report.bones.bones {
        summary_line!(
            s,
            "  {:<8} {:.2} mm (median {:.2}, SD {:.2}, robust SD {:.2} over {} frames){}",
            b.bone.as_str(),
            b.length_m * 1e3,
            b.median_m * 1e3,
            b.sd_m * 1e3,
            b.robust_sd_m * 1e3,
            b.frames,
            if b.stable { "" } else { "  unstable" }
        );
    }
    for m in report.bones.markers.iter().filter(|m| !m.reliable) {
        summary_line!(s, "  marker {} looks unreliable: {}", m.landmark, m.reason);
    }
    match (report.body.speed_m_s, report.body.descent_deg) {
        (Some(v), Some(d)) => summary_line!(s, "  flight {v:.2} m/s, descending {d:.1} deg"),
        _ => summary_line!(
            s,
            "  the bird does not travel (forward from {})",
            report.body.forward_source
        ),
    }
    for r in report.marker_residuals {
        print_residual(r, s);
    }
    match report.wingbeats.frequency_hz {
        Some(f) => summary_line!(
            s,
            "  wingbeat {:.2} Hz over {} full cycle{}, downstroke {}",
            f,
            report.wingbeats.cycles.len(),
            if report.wingbeats.cycles.len() == 1 {
                ""
            } else {
                "s"
            },
            report
                .wingbeats
                .downstroke_fraction
                .map_or("-".to_owned(), |d| format!("{:.0}%", d * 100.0))
        ),
        None => summary_line!(s, "  no wingbeat found"),
    }
}

/// One marker's fitted-to-measured distances, measured, smoothed and filled samples apart.
fn print_residual(r: &wingfit_core::wing::MarkerResidual, s: &mut String) {
    let which = |d: Option<wingfit_core::wing::Distances>, what: &str| {
        d.map(|d| {
            format!(
                "{:.2} mm RMS, max {:.2} mm over {} {what} frames",
                d.rms_m * 1e3,
                d.max_m * 1e3,
                d.frames
            )
        })
    };
    let parts: Vec<String> = [
        which(r.measured, "measured"),
        which(r.smoothed, "smoothed"),
        which(r.filled, "filled"),
    ]
    .into_iter()
    .flatten()
    .collect();
    // Only the shoulder, elbow and wrist markers ride on joints; the rest on points along a bone.
    let point = if ["shoulder", "elbow", "wrist"].contains(&r.landmark) {
        "its joint"
    } else {
        "its point on the bone"
    };
    let joint = r.joint_to_marker.map_or(String::new(), |d| {
        format!("; {point} {:.2} mm RMS from it", d.rms_m * 1e3)
    });
    if !parts.is_empty() {
        summary_line!(
            s,
            "  {:<11} fitted {} to marker: {}{joint}",
            r.landmark,
            if r.kind == "joint" {
                "marker"
            } else {
                "feather"
            },
            parts.join("; ")
        );
    }
}
