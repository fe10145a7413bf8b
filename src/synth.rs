use std::path::PathBuf;

use anyhow::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use wingfit_core::formats::dltdv::{self, HeaderStyle};
use wingfit_core::synth::{CaptureOptions, flapping_capture};

use crate::output::Outputs;

#[derive(clap::Args)]
pub struct Args {
    /// Folder to write the capture into.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Standard deviation of the pixel noise on digitised points.
    #[arg(long, default_value_t = 0.5)]
    noise: f64,
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Mean number of occlusion gaps per marker and camera.
    #[arg(long, default_value_t = 2.0)]
    gaps: f64,
    /// Longest occlusion gap, frames.
    #[arg(long, default_value_t = 12)]
    max_gap: usize,
}

pub fn run(a: Args) -> Result<()> {
    let opts = CaptureOptions {
        seed: a.seed,
        n_frames: a.frames,
        noise_px: a.noise,
        gaps_per_track: a.gaps,
        max_gap: a.max_gap,
        ..Default::default()
    };
    let cap = flapping_capture(&opts);
    let dlts: Vec<_> = cap.cameras.iter().map(|c| c.dlt).collect();

    // A calibration cube: a 3 x 3 x 3 lattice, 0.3 m on a side, digitised with the same noise.
    let cube: Vec<[f64; 3]> = (0..27)
        .map(|i| [(i % 3) as f64, ((i / 3) % 3) as f64, (i / 9) as f64].map(|v| 0.15 * v - 0.15))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ 0xC0BE);
    let noise = Normal::new(0.0, a.noise.max(0.0))?;
    let mut out = Outputs::default();
    out.add(a.out.join("calib_object.csv"), |w| {
        use std::io::Write;
        writeln!(w, "name,x,y,z")?;
        for (i, p) in cube.iter().enumerate() {
            writeln!(w, "c{},{},{},{}", i + 1, p[0], p[1], p[2])?;
        }
        Ok(())
    })?;
    for (k, cam) in cap.cameras.iter().enumerate() {
        let rows: Vec<[f64; 2]> = cube
            .iter()
            .map(|p| {
                let uv = cam.project_raw(*p);
                [
                    uv[0] + noise.sample(&mut rng),
                    uv[1] + noise.sample(&mut rng),
                ]
            })
            .collect();
        out.add(a.out.join(format!("calib_cam{}.csv", k + 1)), |w| {
            use std::io::Write;
            writeln!(w, "u,v")?;
            for r in &rows {
                writeln!(w, "{},{}", r[0], r[1])?;
            }
            Ok(())
        })?;
    }
    out.add(a.out.join("cal_dltCoefs.csv"), |w| {
        dltdv::write_coefficients(w, &dlts)
    })?;
    out.add(a.out.join("trial_xypts.csv"), |w| {
        dltdv::write_xypts(w, &cap.xypts, HeaderStyle::Named)
    })?;
    out.add(a.out.join("truth_xyzpts.csv"), |w| {
        dltdv::write_xyzpts(w, &cap.truth, HeaderStyle::Named)
    })?;
    out.add(a.out.join("capture.json"), |w| {
        let meta = serde_json::json!({
            "generator": "wingfit synth",
            "seed": a.seed,
            "noise_px": a.noise,
            "fps": opts.fps,
            "units": "m",
            "up": "+z",
            "image_convention": cap.cameras[0].convention,
            "cameras": cap.cameras.iter().map(|c| serde_json::json!({"name": c.name, "image_size": c.image_size})).collect::<Vec<_>>(),
        });
        serde_json::to_writer_pretty(&mut *w, &meta)?;
        w.push(b'\n');
        Ok(())
    })?;
    let written: Vec<String> = out.paths().map(|p| p.display().to_string()).collect();
    out.commit()?;
    for w in written {
        outln!("wrote {w}");
    }
    Ok(())
}
