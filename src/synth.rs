//! `wingfit synth`: arguments, and a synthetic capture written as one folder (cameras,
//! calibration object, 2D tracks, ground truth, session, footage). The birds are wingfit-core's
//! (`synth`); the footage is rendered with wingfit-export's drawing.

use std::path::PathBuf;

use anyhow::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use wingfit_core::formats::dltdv::{self, HeaderStyle};
use wingfit_core::formats::fit_dir;
use wingfit_core::session::{BodyTable, CalibrationTable, CameraTable, CaptureTable, SessionFile};
use wingfit_core::synth::Filming;
use wingfit_core::synth::bird::{Bird, BirdOptions, fly};
use wingfit_core::synth::independent::{self, Drawn, IndependentOptions};
use wingfit_core::wing::{FramePose, JointStatus};
use wingfit_core::wing::{Rig, Side};

use wingfit_core::V3;
use wingfit_core::capture::outside_images;
use wingfit_export::raster::footage::{exposure, synthetic_frame};
use wingfit_export::raster::overlay;
use wingfit_export::raster::view::{View, WingShape};

use crate::output::{Outputs, Staged};

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SideArg {
    /// The rig's own side.
    Rig,
    /// The other side: the rig mirrored.
    Mirrored,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Generator {
    /// The study's bird: its truth is made with the fit's own model.
    Study,
    /// A bird whose truth is made without the fit's code: markers off the joints with skin slide,
    /// deviated and bent feathers.
    Independent,
}

#[derive(clap::Args)]
pub struct Args {
    /// The rig to fly (TOML).
    #[arg(long)]
    rig: PathBuf,
    /// Folder to write the capture into.
    #[arg(long)]
    out: PathBuf,
    /// Which wing to film.
    #[arg(long, value_enum, default_value = "rig")]
    side: SideArg,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Standard deviation of the pixel noise on digitised points.
    #[arg(long, default_value_t = 0.5)]
    noise: f64,
    /// Frames to make [default: 100 for the study bird, 150 for the independent one].
    #[arg(long)]
    frames: Option<usize>,
    /// Chance that a marker is hidden in one camera during an upstroke (higher for proximal ones).
    #[arg(long, default_value_t = 0.35)]
    occlusion: f64,
    /// Longest occlusion gap of the most proximal marker, frames.
    #[arg(long, default_value_t = 10)]
    max_gap: usize,
    /// Wingbeat frequency, Hz [default: 13 for the study bird, 15 for the independent one].
    #[arg(long)]
    frequency: Option<f64>,
    /// Which bird to make.
    #[arg(long, value_enum, default_value = "study")]
    generator: Generator,
    /// The bird holds station in a wind tunnel, facing +x, with no hip or ankle marker (the
    /// independent generator only).
    #[arg(long)]
    wind_tunnel: bool,
    /// Do not render footage (footage/CAMERA/00000.png ...).
    #[arg(long)]
    no_footage: bool,
    /// Also write each camera's tracks as a DeepLabCut CSV (CAMERA_dlc.csv, with likelihoods;
    /// a hidden marker is a low-likelihood guess, as a network gives one), and read those in the
    /// session instead of trial_xypts.csv.
    #[arg(long)]
    dlc: bool,
}

/// The longest synthetic take, frames (33 minutes at 500 fps).
const MAX_FRAMES: usize = 1_000_000;

/// The study's shutter: 2 ms, at 500 fps the whole frame interval.
const SHUTTER_S: f64 = 0.002;
/// Instants per exposure: enough that a wingtip's streak is a line of overlapping dots.
const EXPOSURE_SAMPLES: usize = 9;

/// Footage of every camera: the true wing and markers, a marker drawn where that camera saw it.
/// The wing and the markers' paths over each exposure are the same for every camera: made once.
fn footage(
    out: &Outputs,
    rig: &Rig,
    bird: &Bird,
    fps: f64,
    dirs: &[std::path::PathBuf],
) -> Result<Vec<Staged>> {
    use rayon::prelude::*;
    let t = &bird.truth;
    let shapes: Vec<Option<WingShape>> = (0..t.poses.len())
        .map(|f| {
            (t.feathers[f].iter().all(|p| p.x.is_finite()))
                .then(|| WingShape::new(rig, t.poses[f], &t.feathers[f]))
        })
        .collect();
    let exposures: Vec<Vec<Vec<V3>>> = (0..t.markers.n_points())
        .map(|p| {
            let track: Vec<V3> = t
                .markers
                .series(p)
                .iter()
                .map(|s| V3::from(s.xyz))
                .collect();
            (0..track.len())
                .map(|f| exposure(&track, f, SHUTTER_S * fps, EXPOSURE_SAMPLES))
                .collect()
        })
        .collect();
    let mut staged = Vec::new();
    for (k, (cam, dir)) in bird.cameras.iter().zip(dirs).enumerate() {
        let view = View::new(cam, 1.0)?;
        let frames: Vec<Staged> = (0..t.poses.len())
            .into_par_iter()
            .map(|f| {
                let dots: Vec<Vec<V3>> = (0..exposures.len())
                    .filter(|&p| bird.xypts.get(p, k, f).is_some())
                    .map(|p| exposures[p][f].clone())
                    .collect();
                let grey = synthetic_frame(&view, shapes[f].as_ref(), &dots);
                let png = overlay::png_grey(&grey, view.size[0], view.size[1])?;
                out.write(dir.join(format!("{f:05}.png")), &png)
            })
            .collect::<Result<_>>()?;
        staged.extend(frames);
    }
    Ok(staged)
}

fn relative(to: &std::path::Path, from: &std::path::Path) -> PathBuf {
    let (Ok(to), Ok(from)) = (std::fs::canonicalize(to), std::path::absolute(from)) else {
        return to.to_path_buf();
    };
    let a: Vec<_> = to.components().collect();
    let b: Vec<_> = from.components().collect();
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut p = PathBuf::new();
    for _ in common..b.len() {
        p.push("..");
    }
    for c in &a[common..] {
        p.push(c);
    }
    p
}

pub fn run(a: Args) -> Result<()> {
    check(&a)?;
    let rig = Rig::load(&a.rig)?;
    let side = match a.side {
        SideArg::Rig => rig.side,
        SideArg::Mirrored => rig.side.mirrored(),
    };
    let (bird, fps, drawn) = make_bird(&a, &rig, side);
    // The study bird travels at 4.4 m/s: a long take flies out of the cameras' views, and
    // points no camera could have seen make a capture no one could have filmed.
    for o in outside_images(&bird.xypts, &bird.cameras) {
        eprintln!(
            "warning: {} of camera {}'s {} points fall outside its {}x{} image (the first: {} in frame {}): the bird flies out of view; a shorter take, or --generator independent --wind-tunnel, stays in it",
            o.outside, o.camera, o.of, o.image_size[0], o.image_size[1], o.first.0, o.first.1
        );
    }
    let mut out = Outputs::folder(&a.out, "synth", &a.rig)?;
    out.also_reading([a.rig.as_path()])?;
    add_calibration(&mut out, &a, &bird)?;
    add_truth(&mut out, &a, &rig, &bird, fps)?;
    if a.dlc {
        add_dlc(&mut out, &a, &bird)?;
    }
    let footage_dirs: Vec<PathBuf> = if a.no_footage {
        Vec::new()
    } else {
        bird.cameras
            .iter()
            .map(|c| a.out.join("footage").join(&c.name))
            .collect()
    };
    let session = session_toml(&a, &rig, &bird, side, fps)?;
    for s in footage(&out, &rig, &bird, fps, &footage_dirs)? {
        out.push(s);
    }
    out.add(a.out.join("session.toml"), |w| {
        w.extend_from_slice(session.as_bytes());
        Ok(())
    })?;
    let meta = capture_json(&a, &rig, &bird, side, fps, drawn.as_ref())?;
    out.add(a.out.join("capture.json"), |w| {
        serde_json::to_writer_pretty(&mut *w, &meta)?;
        w.push(b'\n');
        Ok(())
    })?;
    let footage_dir = a.out.join("footage");
    let (frames, files): (Vec<&std::path::Path>, Vec<_>) =
        out.paths().partition(|p| p.starts_with(&footage_dir));
    let written: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
    let n_frames = frames.len();
    out.commit()?;
    for w in written {
        outln!("wrote {w}");
    }
    if n_frames > 0 {
        outln!(
            "wrote {n_frames} footage frames under {}",
            footage_dir.display()
        );
    }
    Ok(())
}

/// Bounds checked before anything is allocated: a take is at most a million frames.
fn check(a: &Args) -> Result<()> {
    if a.wind_tunnel && a.generator == Generator::Study {
        anyhow::bail!("--wind-tunnel needs --generator independent: the study bird always travels");
    }
    if !(a.noise >= 0.0 && a.noise.is_finite()) {
        anyhow::bail!(
            "--noise {}: a pixel noise SD is a finite number, 0 or more",
            a.noise
        );
    }
    if !(0.0..=1.0).contains(&a.occlusion) {
        anyhow::bail!("--occlusion {}: a chance is between 0 and 1", a.occlusion);
    }
    if let Some(f) = a.frequency
        && !(f > 0.0 && f <= 100.0)
    {
        anyhow::bail!("--frequency {f}: a wingbeat is over 0 and at most 100 Hz");
    }
    if let Some(n) = a.frames
        && !(2..=MAX_FRAMES).contains(&n)
    {
        anyhow::bail!("--frames {n}: a synthetic take has 2 to {MAX_FRAMES} frames");
    }
    Ok(())
}

/// The bird, its frame rate, and (for the independent bird) the drawn glue and feathers that go
/// into capture.json.
fn make_bird(a: &Args, rig: &Rig, side: Side) -> (Bird, f64, Option<Drawn>) {
    match a.generator {
        Generator::Study => {
            let d = BirdOptions::default();
            let opts = BirdOptions {
                seed: a.seed,
                n_frames: a.frames.unwrap_or(d.n_frames),
                filming: Filming {
                    noise_px: a.noise,
                    occlusion: a.occlusion,
                    max_gap: a.max_gap,
                    ..d.filming
                },
                frequency_hz: a.frequency.unwrap_or(d.frequency_hz),
                side,
                ..d
            };
            (fly(rig, &opts), opts.fps, None)
        }
        Generator::Independent => {
            let d = IndependentOptions::default();
            let opts = IndependentOptions {
                seed: a.seed,
                n_frames: a.frames.unwrap_or(d.n_frames),
                filming: Filming {
                    noise_px: a.noise,
                    occlusion: a.occlusion,
                    max_gap: a.max_gap,
                    ..d.filming
                },
                frequency_hz: a.frequency.unwrap_or(d.frequency_hz),
                side,
                wind_tunnel: a.wind_tunnel,
                ..d
            };
            let b = independent::fly(rig, &opts);
            (b.bird, opts.fps, Some(b.drawn))
        }
    }
}

/// A calibration cube (a 3 x 3 x 3 lattice, 0.3 m on a side) digitised by every camera with the
/// take's pixel noise, and the DLT coefficients it calibrates to.
fn add_calibration(out: &mut Outputs, a: &Args, bird: &Bird) -> Result<()> {
    let cube: Vec<[f64; 3]> = (0..27)
        .map(|i| [(i % 3) as f64, ((i / 3) % 3) as f64, (i / 9) as f64].map(|v| 0.15 * v - 0.15))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ 0xC0BE);
    let noise = Normal::new(0.0, a.noise.max(0.0))?;
    out.add(a.out.join("calib_object.csv"), |w| {
        use std::io::Write;
        writeln!(w, "name,x,y,z")?;
        for (i, p) in cube.iter().enumerate() {
            writeln!(w, "c{},{},{},{}", i + 1, p[0], p[1], p[2])?;
        }
        Ok(())
    })?;
    for (k, cam) in bird.cameras.iter().enumerate() {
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
    let dlts: Vec<_> = bird.cameras.iter().map(|c| c.dlt).collect();
    out.add(a.out.join("cal_dltCoefs.csv"), |w| {
        dltdv::write_coefficients(w, &dlts)
    })?;
    Ok(())
}

/// The 2D tracks the cameras saw, and the truth they were made from (markers, joints, angles,
/// feathers) in the fit directory's own formats, so a fit can be compared file to file.
fn add_truth(out: &mut Outputs, a: &Args, rig: &Rig, bird: &Bird, fps: f64) -> Result<()> {
    out.add(a.out.join("trial_xypts.csv"), |w| {
        dltdv::write_xypts(w, &bird.xypts, HeaderStyle::Named)
    })?;
    let t = &bird.truth;
    out.add(a.out.join("truth_xyzpts.csv"), |w| {
        dltdv::write_xyzpts(w, &t.markers, HeaderStyle::Named)
    })?;
    let poses: Vec<FramePose> = t
        .poses
        .iter()
        .map(|p| FramePose {
            pose: Some(*p),
            status: [JointStatus::Fitted; 4],
            ..Default::default()
        })
        .collect();
    let angles: Vec<_> = t.angles.iter().copied().map(Some).collect();
    let feathers: Vec<_> = t.feathers.iter().cloned().map(Some).collect();
    out.add(a.out.join("truth_joints.csv"), |w| {
        fit_dir::write_joints(w, fps, &poses)
    })?;
    out.add(a.out.join("truth_kinematics.csv"), |w| {
        fit_dir::write_kinematics(w, fps, &angles)
    })?;
    out.add(a.out.join("truth_feathers.csv"), |w| {
        fit_dir::write_feathers(w, fps, rig, &feathers)
    })?;
    Ok(())
}

/// The session's likelihood threshold for `--dlc`: DeepLabCut's default `pcutoff`.
const DLC_LIKELIHOOD: f64 = 0.6;

/// Each camera's tracks as DeepLabCut writes them: a seen marker with a likelihood of 0.9 to 1,
/// a hidden one as a guess somewhere in the image with a likelihood under 0.3, so that the
/// session's threshold turns exactly the hidden ones into gaps.
fn add_dlc(out: &mut Outputs, a: &Args, bird: &Bird) -> Result<()> {
    use rand::Rng;
    use wingfit_core::formats::mocap::dlc::{self, Dlc, DlcSample};
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ 0xD1C);
    let t = &bird.xypts;
    for (k, cam) in bird.cameras.iter().enumerate() {
        let [w, h] = cam.image_size.unwrap_or([1280, 1024]).map(f64::from);
        let samples = (0..t.n_frames)
            .map(|f| {
                (0..t.n_points())
                    .map(|p| {
                        Some(match t.get(p, k, f) {
                            Some(xy) => DlcSample {
                                xy,
                                likelihood: rng.gen_range(0.9..=1.0),
                            },
                            None => DlcSample {
                                xy: [rng.gen_range(0.0..w), rng.gen_range(0.0..h)],
                                likelihood: rng.gen_range(0.0..0.3),
                            },
                        })
                    })
                    .collect()
            })
            .collect();
        let d = Dlc {
            scorer: "DLC_wingfit_synth".into(),
            parts: t.point_names.clone(),
            frames: (0..t.n_frames).collect(),
            samples,
        };
        out.add(a.out.join(format!("{}_dlc.csv", cam.name)), |w| {
            w.extend_from_slice(dlc::write(&d).as_bytes());
            Ok(())
        })?;
    }
    Ok(())
}

fn generator_name(g: Generator) -> &'static str {
    match g {
        Generator::Study => "wingfit synth",
        Generator::Independent => "wingfit synth --generator independent",
    }
}

/// session.toml, through the session schema that `wingfit run` reads.
fn session_toml(a: &Args, rig: &Rig, bird: &Bird, side: Side, fps: f64) -> Result<String> {
    let rig_path = relative(&a.rig, &a.out)
        .display()
        .to_string()
        .replace('\\', "/");
    let cameras = bird
        .cameras
        .iter()
        .map(|c| CameraTable {
            name: c.name.clone(),
            image_size: c.image_size.unwrap_or([0, 0]),
            origin: Some(wingfit_core::capture::Origin::TopLeft),
            pixel_center: Some(0),
            footage: (!a.no_footage).then(|| format!("footage/{}/%05d.png", c.name)),
            offset: 0,
            profile: None,
            calibration: None,
        })
        .collect();
    let session = SessionFile {
        fps,
        units: "m".into(),
        up: "+z".into(),
        rig: Some(rig_path),
        mirror: side != rig.side,
        solver: Default::default(),
        capture: CaptureTable {
            dlt: Some("cal_dltCoefs.csv".into()),
            xypts: (!a.dlc).then(|| "trial_xypts.csv".into()),
            dlc: a.dlc.then(|| {
                bird.cameras
                    .iter()
                    .map(|c| format!("{}_dlc.csv", c.name))
                    .collect()
            }),
            likelihood: a.dlc.then_some(DLC_LIKELIHOOD),
            xyzpts: None,
            columns: None,
            offsets: None,
            profile: None,
            max_gap: 30,
            smooth: Some(0.5),
        },
        // The files `add_calibration` writes, so that a fit reports how well they calibrate.
        calibration: Some(CalibrationTable {
            object: "calib_object.csv".into(),
            images: (1..=bird.cameras.len())
                .map(|k| format!("calib_cam{k}.csv"))
                .collect(),
        }),
        camera: cameras,
        // Nothing travels in a wind tunnel, so the body's forward axis cannot come from the
        // flight path.
        body: a.wind_tunnel.then(|| BodyTable {
            forward: toml::Value::String("+x".into()),
        }),
        markers: bird
            .xypts
            .point_names
            .iter()
            .map(|n| (n.clone(), n.clone()))
            .collect(),
        wings: None,
    };
    Ok(session.to_toml(&format!(
        "# A synthetic capture made by `{}` (seed {}); ground truth in truth_*.csv.\n",
        generator_name(a.generator),
        a.seed
    ))?)
}

/// capture.json: how the capture was made, and for the independent bird what was drawn.
fn capture_json(
    a: &Args,
    rig: &Rig,
    bird: &Bird,
    side: Side,
    fps: f64,
    drawn: Option<&Drawn>,
) -> Result<serde_json::Value> {
    let mut meta = serde_json::json!({
        "generator": generator_name(a.generator),
        "seed": a.seed,
        "noise_px": a.noise,
        "rig": rig.name,
        "side": side,
        "fps": fps,
        "units": "m",
        "up": "+z",
        "image_convention": bird.cameras[0].convention,
        "cameras": bird.cameras.iter().map(|c| serde_json::json!({"name": c.name, "image_size": c.image_size})).collect::<Vec<_>>(),
    });
    if let Some(d) = drawn {
        meta["wind_tunnel"] = a.wind_tunnel.into();
        meta["drawn"] = serde_json::to_value(d)?;
    }
    Ok(meta)
}
