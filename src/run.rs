use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use wingfit_core::V3;
use wingfit_core::formats::{dltdv, fit_dir};
use wingfit_core::gapfill::FillOptions;
use wingfit_core::progress::Progress;
use wingfit_core::reconstruct::OffsetRows;
use wingfit_core::session::{Input, Session, Solver};
use wingfit_core::wing::fit::{FitOptions, fit};
use wingfit_core::wing::markers::Markers;
use wingfit_core::wing::rig::Rig;

use crate::export::{Format, render};
use crate::output::Outputs;
use crate::reconstruct::{Inputs, Prepared, prepare};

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
}

pub fn run(a: Args, progress: &dyn Progress) -> Result<()> {
    let mut out = Outputs::folder(&a.out, "run", &a.session)?;
    let session = Session::load(&a.session)?;
    let rig_path = match (&a.rig, &session.rig) {
        (Some(r), _) => r.clone(),
        (None, Some(r)) => r.clone(),
        (None, None) => bail!(
            "{}: the session names no `rig`; add one, or give --rig",
            a.session.display()
        ),
    };
    let rig =
        Rig::load(&rig_path).with_context(|| format!("the rig of {}", a.session.display()))?;
    let side = if session.mirror {
        rig.side.mirrored()
    } else {
        rig.side
    };
    // The cameras, when the capture was reconstructed here from DLT coefficients.
    let (mut recon, cameras) = match &session.input {
        Input::TwoD {
            dlt,
            xypts,
            offsets,
            profile,
        } => {
            let fill = FillOptions {
                max_gap: session.max_gap,
                smooth: session.smooth,
                replace_measured: session.smooth.is_some(),
                ..Default::default()
            };
            let Prepared { recon, cameras, .. } = prepare(
                &Inputs {
                    dlt,
                    xypts,
                    offsets: offsets.as_deref().map(|o| (o, OffsetRows::Master)),
                    profile: profile.as_deref(),
                    session: Some(&session),
                    convention: Default::default(),
                    fill: Some(fill),
                    fps: Some(session.fps),
                    strict: a.strict,
                },
                progress,
            )?;
            (recon, cameras)
        }
        Input::ThreeD { xyzpts } => (dltdv::read_xyzpts(xyzpts, None)?, Vec::new()),
    };
    recon.units = session.units;
    let markers = Markers::from_tracks(&recon, &session.markers)
        .with_context(|| format!("{}", a.session.display()))?;
    // Each landmark's reconstruction noise in metres, for the fit's residual warnings.
    let mut noise_m = std::collections::BTreeMap::new();
    if !cameras.is_empty() {
        let scale = recon.units.metres_per_unit();
        for (p, v) in wingfit_core::reconstruct::noise(&recon, &cameras)
            .into_iter()
            .enumerate()
        {
            let landmark = session
                .markers
                .get(&recon.point_names[p])
                .and_then(|l| wingfit_core::wing::rig::base_landmark(l));
            if let (Some(l), true) = (landmark, v.is_finite()) {
                noise_m.entry(l).or_insert(v * scale);
            }
        }
    }
    let solver = match a.solver {
        Some(SolverArg::Analytic) => Solver::Analytic,
        Some(SolverArg::Lsq) => Solver::Lsq,
        None => session.solver,
    };
    let opts = FitOptions {
        forward: session.forward.map(V3::from),
        max_gap: session.max_gap,
        noise_m,
        ..FitOptions::new(solver, side)
    };
    let result = fit(&rig, &markers, V3::from(session.up), session.fps, &opts)
        .with_context(|| format!("fitting {}", a.session.display()))?;
    let report = result.report(&markers);
    // What the run read: no output of it may land on one of these.
    let rig_dir = rig_path.parent().unwrap_or(std::path::Path::new("."));
    let mut inputs: Vec<PathBuf> = vec![a.session.clone(), rig_path.clone()];
    inputs.extend(rig.meshes.files().map(|f| rig_dir.join(f)));
    match &session.input {
        Input::TwoD {
            dlt,
            xypts,
            offsets,
            profile,
        } => inputs.extend(
            [Some(dlt), Some(xypts), offsets.as_ref(), profile.as_ref()]
                .into_iter()
                .flatten()
                .cloned(),
        ),
        Input::ThreeD { xyzpts } => inputs.push(xyzpts.clone()),
    }
    for c in &session.cameras {
        inputs.extend(c.profile.iter().chain(&c.calibration).cloned());
    }
    out.also_reading(inputs.iter().map(|p| p.as_path()))?;
    let fps = session.fps;
    out.add(a.out.join("joints.csv"), |w| {
        fit_dir::write_joints(w, fps, &result.frames)
    })?;
    out.add(a.out.join("kinematics.csv"), |w| {
        fit_dir::write_kinematics(w, fps, &result.angles)
    })?;
    out.add(a.out.join("feathers.csv"), |w| {
        fit_dir::write_feathers(w, fps, &rig, &result.feathers)
    })?;
    out.add(a.out.join("markers.csv"), |w| {
        fit_dir::write_markers(w, fps, &markers)
    })?;
    out.add(a.out.join("frozen.csv"), |w| {
        fit_dir::write_frozen(w, fps, &markers, &result.body)
    })?;
    out.add(a.out.join("mesh.csv"), |w| {
        fit_dir::write_mesh(w, fps, &result.mesh)
    })?;
    // The rig goes with the fit, so that the fit directory can be exported on its own.
    let rig_text =
        std::fs::read(&rig_path).with_context(|| format!("reading {}", rig_path.display()))?;
    out.add(a.out.join("rig.toml"), |w| {
        w.extend_from_slice(&rig_text);
        Ok(())
    })?;
    for f in rig.meshes.files() {
        let src = rig_dir.join(f);
        let bytes = std::fs::read(&src).with_context(|| {
            format!(
                "{}: the mesh named by the rig {}",
                src.display(),
                rig_path.display()
            )
        })?;
        out.add(a.out.join(f), |w| {
            w.extend_from_slice(&bytes);
            Ok(())
        })?;
    }
    // The session's cameras, for the exporters' camera nodes and prims.
    if !session.cameras.is_empty() {
        if cameras.is_empty() {
            eprintln!(
                "warning: the session's [[camera]] tables are not used: its capture is 3D points, without DLT coefficients"
            );
        } else {
            let reports = wingfit_core::decompose::session_reports(&session, &cameras)
                .with_context(|| format!("the cameras of {}", a.session.display()))?;
            let text = serde_json::to_string_pretty(&reports)?;
            out.add(a.out.join("cameras.json"), |w| {
                w.extend_from_slice(text.as_bytes());
                w.push(b'\n');
                Ok(())
            })?;
        }
    }
    let json = serde_json::to_string_pretty(&report)?;
    out.add(a.out.join("report.json"), |w| {
        w.extend_from_slice(json.as_bytes());
        w.push(b'\n');
        Ok(())
    })?;
    // wing.glb and wing.usda are made from the files just written, as `wingfit export` makes them.
    let staging = out.staging().context("the fit directory is built aside")?;
    let mut fit_dir =
        wingfit_export::fitdir::FitDir::read(staging).context("reading back the fit directory")?;
    fit_dir.path = a.out.clone();
    let glb = render(&fit_dir, Format::Glb, &Default::default()).context("exporting wing.glb")?;
    let usda =
        render(&fit_dir, Format::Usda, &Default::default()).context("exporting wing.usda")?;
    out.add(a.out.join("wing.glb"), |w| {
        w.extend_from_slice(&glb);
        Ok(())
    })?;
    out.add(a.out.join("wing.usda"), |w| {
        w.extend_from_slice(&usda);
        Ok(())
    })?;
    out.commit()?;
    if a.json {
        outln!("{json}");
        return Ok(());
    }
    outln!(
        "{} frames, {} fitted with the {:?} solver",
        report.frames,
        report.fitted_frames,
        solver
    );
    for w in report.warnings {
        outln!("  warning: {w}");
    }
    for u in &report.unfitted {
        outln!("  {} frames {}", u.frames.len(), u.reason);
    }
    for b in &report.bones.bones {
        outln!(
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
        outln!("  marker {} looks unreliable: {}", m.landmark, m.reason);
    }
    match (report.body.speed_m_s, report.body.descent_deg) {
        (Some(v), Some(d)) => outln!("  flight {v:.2} m/s, descending {d:.1} deg"),
        _ => outln!(
            "  the bird does not travel (forward from {})",
            report.body.forward_source
        ),
    }
    for r in report.marker_residuals {
        let which = |d: Option<wingfit_core::wing::residuals::Distances>, what: &str| {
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
        let joint = r.joint_to_marker.map_or(String::new(), |d| {
            format!("; its joint {:.2} mm RMS from it", d.rms_m * 1e3)
        });
        if !parts.is_empty() {
            outln!(
                "  {:<9} fitted {} to marker: {}{joint}",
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
    match report.wingbeats.frequency_hz {
        Some(f) => outln!(
            "  wingbeat {:.2} Hz over {} full cycles, downstroke {}",
            f,
            report.wingbeats.cycles.len(),
            report
                .wingbeats
                .downstroke_fraction
                .map_or("-".to_owned(), |d| format!("{:.0}%", d * 100.0))
        ),
        None => outln!("  no wingbeat found"),
    }
    outln!("wrote {}", a.out.display());
    Ok(())
}
