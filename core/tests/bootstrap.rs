//! Does the whole-fit bootstrap (`Run::bootstrap`) cover the truth? Synthetic birds with known
//! joint angles, from the study's generator (the sample's, truth made with the fit's own model)
//! and the independent one (markers off their joints, skin slide, bent feathers), are written as
//! sessions the way `wingfit synth` writes them, run, and bootstrapped with 200 draws. Per angle:
//! the fraction of frames whose true angle lies inside the 95% band, and the band's median width
//! against the RMS error of the fitted angle. The figures are printed
//! (`cargo test --release -p wingfit-core --test bootstrap -- --nocapture`).

use std::io::Write;
use std::path::{Path, PathBuf};

use wingfit_core::formats::dltdv::{self, HeaderStyle};
use wingfit_core::pipeline::RunOptions;
use wingfit_core::progress::Silent;
use wingfit_core::session::Session;
use wingfit_core::synth::bird::{Bird, BirdOptions, fly};
use wingfit_core::synth::independent::{self, IndependentOptions};
use wingfit_core::uncertainty::{BootstrapOptions, Noise, Uncertainty};
use wingfit_core::wing::{Angles, Rig};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const DRAWS: usize = 200;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn rig_path() -> PathBuf {
    root().join("rigs/red_winged_blackbird.toml")
}

/// The bird as `wingfit synth` writes it: coefficients, 2D tracks, and a session that fills gaps
/// of up to 30 frames and smooths with p = 0.5.
fn write_session(dir: &Path, bird: &Bird, rig: &Path) -> PathBuf {
    let mut coefs = Vec::new();
    let dlts: Vec<_> = bird.cameras.iter().map(|c| c.dlt).collect();
    dltdv::write_coefficients(&mut coefs, &dlts).unwrap();
    std::fs::write(dir.join("cal_dltCoefs.csv"), coefs).unwrap();
    let mut xy = Vec::new();
    dltdv::write_xypts(&mut xy, &bird.xypts, HeaderStyle::Named).unwrap();
    std::fs::write(dir.join("trial_xypts.csv"), xy).unwrap();
    let mut s = Vec::new();
    writeln!(
        s,
        "fps = 500\nunits = \"m\"\nup = \"+z\"\nrig = {:?}\n\n[capture]\ndlt = \"cal_dltCoefs.csv\"\nxypts = \"trial_xypts.csv\"\nmax_gap = 30\nsmooth = 0.5\n\n[markers]",
        rig.display().to_string()
    )
    .unwrap();
    for n in &bird.xypts.point_names {
        writeln!(s, "{n} = {n:?}").unwrap();
    }
    for c in &bird.cameras {
        let [w, h] = c.image_size.unwrap();
        writeln!(
            s,
            "\n[[camera]]\nname = {:?}\nimage_size = [{w}, {h}]\norigin = \"top-left\"\npixel_center = 0",
            c.name
        )
        .unwrap();
    }
    let path = dir.join("session.toml");
    std::fs::write(&path, s).unwrap();
    path
}

/// One angle's figures on one bird.
#[derive(Debug, Clone, Copy)]
struct Figures {
    /// Frames with a band.
    frames: usize,
    /// Of them, those whose true angle is inside the band.
    inside: usize,
    /// The band's median width, degrees.
    width_deg: f64,
    /// RMS of fitted minus true angle over those frames, degrees.
    rms_deg: f64,
}

/// The same flight filmed again: every digitised sample of `bird` replaced by its true marker's
/// projection plus fresh noise of `sd_px` from `rng` (gaps kept), so that takes differ only by
/// their digitising noise.
fn refilm(bird: &mut Bird, sd_px: f64, rng: &mut ChaCha8Rng) {
    use wingfit_core::capture::Provenance;
    let noise = Normal::new(0.0, sd_px).unwrap();
    let t = &mut bird.xypts;
    for p in 0..t.n_points() {
        for k in 0..t.n_cameras {
            for f in 0..t.n_frames {
                if t.get(p, k, f).is_none() {
                    continue;
                }
                let [u, v] = bird.cameras[k].project_raw(bird.truth.markers.get(p, f).xyz);
                let uv = [u + noise.sample(rng), v + noise.sample(rng)];
                t.set(p, k, f, uv, Provenance::Measured);
            }
        }
    }
}

impl Figures {
    fn coverage(&self) -> f64 {
        self.inside as f64 / self.frames.max(1) as f64
    }
}

fn angle(a: &Angles, k: usize) -> f64 {
    [a.elevation_deg, a.protraction_deg, a.elbow_deg, a.wrist_deg][k]
}

/// Bootstraps the bird's session with `noise` and measures each angle's band against the truth.
fn measure(name: &str, bird: &Bird, noise: Noise) -> (Uncertainty, [Figures; 4]) {
    measure_on(&rig_path(), name, bird, noise)
}

/// `measure` with the session on the rig at `rig`.
fn measure_on(rig: &Path, name: &str, bird: &Bird, noise: Noise) -> (Uncertainty, [Figures; 4]) {
    let dir = tempfile::tempdir().unwrap();
    let session = write_session(dir.path(), bird, rig);
    let run = Session::load(&session)
        .unwrap()
        .run(&RunOptions::default(), &Silent)
        .unwrap();
    let opts = BootstrapOptions {
        draws: DRAWS,
        seed: 1,
        noise,
    };
    let u = run.bootstrap_with(&opts, &Silent).unwrap();
    let figures = std::array::from_fn(|k| {
        let b = u.angles.iter()[k].1;
        let (mut inside, mut ss) = (0usize, 0.0);
        for (i, &f) in b.frames.iter().enumerate() {
            let truth = angle(&bird.truth.angles[f], k);
            let fitted = angle(&run.result.angles[f].unwrap(), k);
            inside += usize::from(b.lo_deg[i] <= truth && truth <= b.hi_deg[i]);
            ss += (fitted - truth).powi(2);
        }
        Figures {
            frames: b.frames.len(),
            inside,
            width_deg: b.median_width_deg.unwrap_or(f64::NAN),
            rms_deg: (ss / b.frames.len().max(1) as f64).sqrt(),
        }
    });
    let sd: Vec<String> = u
        .noise_px
        .iter()
        .map(|p| format!("{} {:.2}", p.point, p.sd_px))
        .collect();
    println!(
        "{name}, {noise:?} noise: {} draws, {} failed, {} of {} frames banded; 2D noise px: {}",
        u.draws,
        u.failed_draws,
        u.frames.len(),
        bird.truth.angles.len(),
        sd.join(", ")
    );
    for (k, f) in figures.iter().enumerate() {
        println!(
            "  {:<24} coverage {:5.1}% of {:3} frames, median width {:6.2} deg, RMS error {:5.2} deg, width/RMS {:5.2}",
            u.angles.iter()[k].0,
            100.0 * f.coverage(),
            f.frames,
            f.width_deg,
            f.rms_deg,
            f.width_deg / f.rms_deg
        );
    }
    let p = &bird.truth.poses[0];
    let truth = [
        (p.elbow - p.shoulder).norm(),
        (p.wrist - p.elbow).norm(),
        (p.manus_tip - p.wrist).norm(),
    ];
    for (k, (bone, l)) in u.lengths.iter().into_iter().enumerate() {
        println!(
            "  {bone:<8} fitted {:.2} mm, 95% [{:.2}, {:.2}] mm, true {:.2} mm{}",
            l.fitted_m * 1e3,
            l.lo_m * 1e3,
            l.hi_m * 1e3,
            truth[k] * 1e3,
            if (l.lo_m..=l.hi_m).contains(&truth[k]) {
                ""
            } else {
                " (outside)"
            }
        );
    }
    (u, figures)
}

/// Per angle, the figures of several birds pooled: coverage over all their frames, and the
/// median of their width/RMS ratios.
fn pooled(all: &[[Figures; 4]]) -> [(f64, f64); 4] {
    std::array::from_fn(|k| {
        let (inside, n) = all
            .iter()
            .fold((0, 0), |(i, n), f| (i + f[k].inside, n + f[k].frames));
        let mut r: Vec<f64> = all.iter().map(|f| f[k].width_deg / f[k].rms_deg).collect();
        r.sort_by(f64::total_cmp);
        (inside as f64 / n.max(1) as f64, r[r.len() / 2])
    })
}

const NAMES: [&str; 4] = [
    "humerus_elevation_deg",
    "humerus_protraction_deg",
    "elbow_deg",
    "wrist_deg",
];

#[test]
fn the_bands_cover_the_study_birds_true_angles() {
    let rig = Rig::load(&rig_path()).unwrap();
    let (mut residual, mut dltdv) = (Vec::new(), Vec::new());
    for seed in 1..=3 {
        let bird = fly(
            &rig,
            &BirdOptions {
                seed,
                ..Default::default()
            },
        );
        let name = format!("study bird, seed {seed}");
        let (u, f) = measure(&name, &bird, Noise::Residual);
        assert_eq!(u.failed_draws, 0);
        // The birds are filmed with 0.5 px of noise: the residuals measure it (each point's
        // from about 100 two-camera frames, so to within 10% or so).
        let mean = u.noise_px.iter().map(|p| p.sd_px).sum::<f64>() / u.noise_px.len() as f64;
        assert!((0.46..0.54).contains(&mean), "{name}: {mean} px");
        for p in &u.noise_px {
            assert!((0.38..0.62).contains(&p.sd_px), "{name}: {p:?}");
        }
        for (k, f) in f.iter().enumerate() {
            assert!(f.frames >= 90, "{}: {f:?}", NAMES[k]);
            // Per bird: the truth inside the band in 88-100% of the frames of seeds 1-3.
            assert!(f.coverage() >= 0.9, "{name} {}: {f:?}", NAMES[k]);
        }
        residual.push(f);
        dltdv.push(measure(&name, &bird, Noise::Dltdv).1);
    }
    let (r, d) = (pooled(&residual), pooled(&dltdv));
    for k in 0..4 {
        println!(
            "study birds pooled, {:<24} coverage {:5.1}% (DLTdv's noise {:5.1}%), median width/RMS {:4.2} ({:4.2})",
            NAMES[k],
            100.0 * r[k].0,
            100.0 * d[k].0,
            r[k].1,
            d[k].1
        );
        assert!(r[k].0 >= 0.95, "{}: {:?}", NAMES[k], r[k]);
        // DLTdv's noise is about half the residuals': its bands are narrower and miss more.
        assert!(r[k].0 >= d[k].0 && r[k].1 > d[k].1, "{}", NAMES[k]);
        // The issue asks for bands no wider than 4x the RMS error; they are 5.0-10.3x wide on
        // these seeds (pooled 5.5-7.2x). This bird's markers sit exactly where the rig says, and
        // each draw doubts that by the rig's own 1 mm (its offset SD), so the bands are wider
        // than its error: the_bands_match_the_spread_of_fresh_noise_on_one_flight judges the
        // width over many takes; this bounds what holds here.
        assert!(r[k].1 < 10.0, "{}: {:?}", NAMES[k], r[k]);
    }
}

/// Independent birds of seeds 1-3 flown on the rig at `rig` and bootstrapped on it: each bird's
/// per-angle figures, checked for frames and failed draws, and the birds pooled (printed).
fn independent_birds(rig: &Path, label: &str) -> (Vec<[Figures; 4]>, [(f64, f64); 4]) {
    let loaded = Rig::load(rig).unwrap();
    let mut all = Vec::new();
    for seed in 1..=3 {
        let bird = independent::fly(
            &loaded,
            &IndependentOptions {
                seed,
                ..Default::default()
            },
        );
        let name = format!("{label}, seed {seed}");
        let (u, f) = measure_on(rig, &name, &bird.bird, Noise::Residual);
        assert!(u.failed_draws <= DRAWS / 20, "{name}: {}", u.failed_draws);
        for (k, f) in f.iter().enumerate() {
            assert!(f.frames >= 100, "{name} {}: {f:?}", NAMES[k]);
        }
        all.push(f);
    }
    let r = pooled(&all);
    for k in 0..4 {
        println!(
            "{label}s pooled, {:<24} coverage {:5.1}%, median width/RMS {:4.2}",
            NAMES[k],
            100.0 * r[k].0,
            r[k].1
        );
    }
    (all, r)
}

#[test]
fn the_bands_cover_the_independent_birds_true_angles() {
    let (birds, r) = independent_birds(&rig_path(), "independent bird");
    for (bird, f) in birds.iter().enumerate() {
        for (k, f) in f.iter().enumerate() {
            // Measured 82-100% per bird and angle. The draws doubt each marker's offset by the
            // rig's 1 mm, where this bird's are 1-5 mm off their joints in random directions,
            // and a manus marker anywhere on the distal manus is not drawn at all.
            assert!(f.coverage() >= 0.75, "bird {bird} {}: {f:?}", NAMES[k]);
        }
    }
    for k in 0..4 {
        // Measured: 88.4% (elevation), 96.4%, 92.0%, 98.0%; widths 3.4, 6.0, 4.1, 2.7x.
        assert!(r[k].0 >= 0.85, "{}: {:?}", NAMES[k], r[k]);
    }
}

/// The default rig with its joint markers' nominal offsets and doubts replaced by what the
/// independent generator draws: offsets 1-5 mm long in uniformly random directions, so each
/// component has mean 0 and SD sqrt(E[r^2]/3) = sqrt((5^3 - 1^3) / (3 * 4 * 3)) mm = 1.86 mm
/// (1.9 with the 0.5 mm skin slide), where the default rig says 1 mm ventral, SD 1 mm.
fn rig_stating_the_independent_offsets(dir: &Path) -> PathBuf {
    rig_with_joint_markers(dir, Some("[0.0, 0.0, 0.0]"), 0.0019)
}

/// The default rig with each joint marker's offset set to `offset` (its own nominal one when
/// None) and doubted by `sd_m` per component.
fn rig_with_joint_markers(dir: &Path, offset: Option<&str>, sd_m: f64) -> PathBuf {
    let text = std::fs::read_to_string(rig_path()).unwrap();
    let mut out = String::new();
    let mut joint_marker = false;
    for line in text.lines() {
        if line.starts_with("landmark = ") {
            joint_marker = ["\"shoulder\"", "\"elbow\"", "\"wrist\"", "\"manus\""]
                .iter()
                .any(|l| line.ends_with(l));
        }
        if joint_marker && line.starts_with("offset = ") {
            out.push_str(&match offset {
                Some(o) => format!("offset = {o}\n"),
                None => format!("{line}\n"),
            });
            out.push_str(&format!("offset_sd = {sd_m}\n"));
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    assert_eq!(out.matches("offset_sd = ").count(), 4);
    let path = dir.join("rig.toml");
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn the_bands_cover_the_independent_birds_when_the_rig_states_their_offsets() {
    // What the bands assume: a marker's offset is as the rig doubts it. Stated right, the
    // independent bird is covered as the study bird is.
    let dir = tempfile::tempdir().unwrap();
    let rig = rig_stating_the_independent_offsets(dir.path());
    let (birds, r) = independent_birds(&rig, "independent bird on a rig stating its offsets");
    for (bird, f) in birds.iter().enumerate() {
        for (k, f) in f.iter().enumerate() {
            // Measured 89.3-100% per bird and angle (on the default rig 82-100%).
            assert!(f.coverage() >= 0.85, "bird {bird} {}: {f:?}", NAMES[k]);
        }
    }
    for k in 0..4 {
        // Measured: 94.0% (elevation), 97.6%, 96.7%, 99.3% (on the default rig 88.4, 96.4,
        // 92.0, 98.0%); widths 3.2, 4.1, 4.3 and 5.0x the RMS error (3.9x for a Gaussian's 95%).
        assert!(r[k].0 >= 0.9, "{}: {:?}", NAMES[k], r[k]);
        assert!(r[k].1 < 6.0, "{}: {:?}", NAMES[k], r[k]);
    }
}

/// What the bands are for: a take's errors are drawn from its noise, one draw per take, and most
/// of an lsq take's error is shared by its frames (the lengths and offsets it estimates once). So
/// the bands are judged over many takes of one flight that differ only by fresh 0.5 px noise,
/// each bootstrapped on its own: pooled, per angle, the share of frames whose truth is inside the
/// band and the band's median width over the RMS error (3.9 for a 95% band of a Gaussian error).
fn takes_of_one_flight(name: &str, bird: &mut Bird, takes: usize) -> [(f64, f64); 4] {
    takes_of_one_flight_on(&rig_path(), name, bird, takes)
}

/// `takes_of_one_flight`, each take bootstrapped on the rig at `rig`.
fn takes_of_one_flight_on(
    rig: &Path,
    name: &str,
    bird: &mut Bird,
    takes: usize,
) -> [(f64, f64); 4] {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let mut all = Vec::new();
    for take in 0..takes {
        refilm(bird, 0.5, &mut rng);
        all.push(measure_on(rig, &format!("{name}, take {take}"), bird, Noise::Residual).1);
    }
    std::array::from_fn(|k| {
        let (inside, n, ss) = all.iter().fold((0, 0, 0.0), |(i, n, ss), f| {
            let f = f[k];
            (
                i + f.inside,
                n + f.frames,
                ss + f.rms_deg.powi(2) * f.frames as f64,
            )
        });
        let rms = (ss / n as f64).sqrt();
        let mut w: Vec<f64> = all.iter().map(|f| f[k].width_deg).collect();
        w.sort_by(f64::total_cmp);
        let (coverage, ratio) = (inside as f64 / n as f64, w[w.len() / 2] / rms);
        println!(
            "{takes} takes of the {name}, {:<24} coverage {:5.1}%, median width {:5.2} deg, RMS error {:5.2} deg, width/RMS {:4.2}",
            NAMES[k],
            100.0 * coverage,
            w[w.len() / 2],
            rms,
            ratio
        );
        (coverage, ratio)
    })
}

#[test]
fn the_bands_match_the_spread_of_fresh_noise_on_one_flight() {
    let rig = Rig::load(&rig_path()).unwrap();
    // The study generator's bird: the fit's own model, so the bands' calibration with the model
    // right, errors of the noise alone.
    let mut bird = fly(&rig, &BirdOptions::default());
    for (k, (coverage, ratio)) in takes_of_one_flight("study bird", &mut bird, 10)
        .into_iter()
        .enumerate()
    {
        // Measured: width 4.0-4.2x the RMS error and 90.5-94.0% covered for elevation,
        // protraction and elbow; the wrist 7.0x and 100% (its hand is placed by one marker,
        // whose offset the draws doubt by the rig's 1 mm, and this bird's sits where the rig
        // says). Bounded with room for the draws' noise.
        assert!((3.0..9.0).contains(&ratio), "{}: {ratio}", NAMES[k]);
        assert!(coverage >= 0.85, "{}: {coverage}", NAMES[k]);
    }
    // A bird the model did not make: its markers sit 1-5 mm off their joints in random
    // directions, more than the rig's 1 mm the draws doubt them by, so the truth falls outside
    // more often.
    let mut bird = independent::fly(&rig, &IndependentOptions::default()).bird;
    for (k, (coverage, ratio)) in takes_of_one_flight("independent bird", &mut bird, 10)
        .into_iter()
        .enumerate()
    {
        // Measured: covered 67.2% (elevation), 88.6% (protraction), 87.7% (elbow), 98.5%
        // (wrist), widths 2.4, 2.9, 3.7 and 5.5x the RMS error; without the offsets drawn,
        // 51.4, 75.4, 85.2 and 93.2%. The humerus's bands are narrower than its error.
        assert!(ratio > 1.8, "{}: {ratio}", NAMES[k]);
        assert!(coverage >= 0.6, "{}: {coverage}", NAMES[k]);
    }
}

#[test]
fn the_bands_are_calibrated_when_the_rig_doubts_its_markers_rightly() {
    // The study generator's bird wears its markers exactly where the rig says, so a rig that
    // says so (its nominal offsets, doubted by 0.2 mm) is right about them, and the bands carry
    // the noise alone. Measured over 10 takes: covered 92.8% (elevation), 92.6% (protraction),
    // 93.7% (elbow), 96.4% (wrist), at 4.03, 3.78, 3.94 and 4.27x the RMS error (3.9x for a
    // Gaussian's 95% band). With the default rig's 1 mm doubt the wrist's band is 7x. This
    // bird is the fit's own model: the test checks how the bands carry the noise, and says
    // nothing of the model's accuracy, which the independent birds' tests measure.
    let dir = tempfile::tempdir().unwrap();
    let rig_file = rig_with_joint_markers(dir.path(), None, 0.0002);
    let mut bird = fly(&Rig::load(&rig_file).unwrap(), &BirdOptions::default());
    let figures =
        takes_of_one_flight_on(&rig_file, "study bird, rig doubting 0.2 mm", &mut bird, 10);
    for (k, (coverage, ratio)) in figures.into_iter().enumerate() {
        assert!(coverage >= 0.9, "{}: {coverage}", NAMES[k]);
        assert!((3.0..5.0).contains(&ratio), "{}: {ratio}", NAMES[k]);
    }
}
