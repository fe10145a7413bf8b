//! Synthetic captures: pinhole cameras made from a position and a target, random camera rigs for
//! round-trip tests, and a small flapping-marker capture seen by two cameras placed as in the
//! study's tunnel (500 fps, 1280 x 1024), with pixel noise and occlusion gaps. Ground truth comes
//! with every capture so that tests can measure errors instead of asserting fixed outputs.

use nalgebra::{Matrix3, Matrix3x4, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::camera::{Camera, Dlt, ImageConvention};
use crate::tracks::{Provenance, Sample3, Tracks2d, Tracks3d};

/// A pinhole camera at `eye` looking at `target`, with `up` pointing up in the image, focal length
/// `f_px` and the principal point at the image centre. Top-left origin, pixel centres at 0.
pub fn look_at(
    name: &str,
    eye: [f64; 3],
    target: [f64; 3],
    up: [f64; 3],
    f_px: f64,
    size: [u32; 2],
) -> Camera {
    let eye = Vector3::from(eye);
    let z = (Vector3::from(target) - eye).normalize(); // optical axis
    let x = z.cross(&Vector3::from(up)).normalize(); // image right
    let y = z.cross(&x); // image down
    let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    let t = -r * eye;
    let (w, h) = (size[0] as f64, size[1] as f64);
    let k = Matrix3::new(
        f_px,
        0.0,
        (w - 1.0) / 2.0,
        0.0,
        f_px,
        (h - 1.0) / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let mut rt = Matrix3x4::zeros();
    rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    rt.set_column(3, &t);
    let p = k * rt;
    Camera {
        name: name.to_owned(),
        // A pinhole camera with the world origin in front of it has P[2][3] = depth > 0.
        dlt: Dlt::from_matrix(&p).unwrap_or(Dlt([0.0; 11])),
        image_size: Some(size),
        convention: ImageConvention::default(),
        distortion: None,
    }
}

/// The study's two cameras: a side (master) camera and a rear camera, 1280 x 1024, both looking at
/// a flight volume around the origin of a Z-up frame in metres; the bird flies along +x.
pub fn study_cameras() -> Vec<Camera> {
    vec![
        look_at(
            "side",
            [0.1, -2.6, 0.1],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            1700.0,
            [1280, 1024],
        ),
        look_at(
            "rear",
            [-2.4, 0.5, 0.4],
            [0.1, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            1900.0,
            [1280, 1024],
        ),
    ]
}

/// `n` random cameras on a sphere of radius 2-4 m around a 1 m volume at the origin.
pub fn random_cameras(n: usize, seed: u64) -> Vec<Camera> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let az: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            let el: f64 = rng.gen_range(-0.6..0.8);
            let d: f64 = rng.gen_range(2.0..4.0);
            let eye = [
                d * el.cos() * az.cos(),
                d * el.cos() * az.sin(),
                d * el.sin(),
            ];
            let target = [
                rng.gen_range(-0.1..0.1),
                rng.gen_range(-0.1..0.1),
                rng.gen_range(-0.1..0.1),
            ];
            look_at(
                &format!("cam{}", i + 1),
                eye,
                target,
                [0.0, 0.0, 1.0],
                rng.gen_range(900.0..2500.0),
                [1280, 1024],
            )
        })
        .collect()
}

/// `n` random points in the cube [-0.5, 0.5]^3 m.
pub fn random_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-0.5..0.5)))
        .collect()
}

/// A synthetic capture with its ground truth.
pub struct Capture {
    pub cameras: Vec<Camera>,
    /// What the cameras saw: noisy, with gaps.
    pub xypts: Tracks2d,
    /// The true 3D markers (metres) in every frame.
    pub truth: Tracks3d,
    /// The noise-free projections of the truth, without gaps.
    pub clean: Tracks2d,
}

#[derive(Debug, Clone, Copy)]
pub struct CaptureOptions {
    pub seed: u64,
    pub fps: f64,
    pub n_frames: usize,
    /// Standard deviation of the pixel noise.
    pub noise_px: f64,
    /// Mean number of occlusion gaps per marker and camera.
    pub gaps_per_track: f64,
    /// Longest occlusion, frames.
    pub max_gap: usize,
}

impl Default for CaptureOptions {
    fn default() -> Self {
        CaptureOptions {
            seed: 1,
            fps: 500.0,
            n_frames: 100,
            noise_px: 0.5,
            gaps_per_track: 2.0,
            max_gap: 12,
        }
    }
}

const MARKERS: [&str; 5] = ["shoulder", "elbow", "wrist", "manus", "p9_tip"];

/// Five markers along a right wing flapping at 13 Hz on a body that flies 4.4 m/s descending at 13
/// degrees, the study's figures. Only a stand-in for the rig-driven synthetic bird.
pub fn flapping_capture(opts: &CaptureOptions) -> Capture {
    let cameras = study_cameras();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let names: Vec<String> = MARKERS.iter().map(|s| s.to_string()).collect();
    let mut truth = Tracks3d::new(names.clone(), opts.n_frames);
    truth.fps = Some(opts.fps);
    let (speed, descent) = (4.4, 13f64.to_radians());
    // Distance from the shoulder along the span, m.
    let span = [0.0, 0.03, 0.06, 0.085, 0.16];
    let phase0: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
    let t0 = -0.5 * opts.n_frames as f64 / opts.fps;
    for f in 0..opts.n_frames {
        let t = t0 + f as f64 / opts.fps;
        let body = [speed * descent.cos() * t, 0.0, -speed * descent.sin() * t];
        let a = phase0 + std::f64::consts::TAU * 13.0 * t;
        let stroke = 0.9 * a.sin(); // elevation angle, rad
        for (p, &s) in span.iter().enumerate() {
            // Outer markers sweep back a little and lag in phase.
            let lag = 0.25 * s / 0.16;
            let e = 0.9 * (a - lag).sin();
            let sweep = -0.25 * s * (a - lag).cos();
            let xyz = [
                body[0] + sweep,
                body[1] - s * e.cos() - 0.02,
                body[2] + s * e.sin() + 0.005 * stroke,
            ];
            truth.set(
                p,
                f,
                Sample3 {
                    xyz,
                    provenance: Provenance::Measured,
                    cameras: 0,
                    residual: f64::NAN,
                },
            );
        }
    }
    let mut clean = Tracks2d::new(names.clone(), cameras.len(), opts.n_frames);
    clean.fps = Some(opts.fps);
    let mut xypts = clean.clone();
    let noise = Normal::new(0.0, opts.noise_px.max(0.0))
        .unwrap_or(Normal::new(0.0, 0.0).expect("zero sd is valid"));
    for p in 0..names.len() {
        for (c, cam) in cameras.iter().enumerate() {
            for f in 0..opts.n_frames {
                let uv = cam.project_raw(truth.get(p, f).xyz);
                clean.set(p, c, f, uv, Provenance::Measured);
                let nu = [
                    uv[0] + noise.sample(&mut rng),
                    uv[1] + noise.sample(&mut rng),
                ];
                xypts.set(p, c, f, nu, Provenance::Measured);
            }
            // Proximal markers are hidden more often, as in the study.
            let k = opts.gaps_per_track * (1.5 - p as f64 / names.len() as f64);
            let n_gaps = k.floor() as usize + usize::from(rng.gen_bool(k.fract()));
            for _ in 0..n_gaps {
                let len = rng.gen_range(1..=opts.max_gap.max(1));
                if opts.n_frames <= len + 2 {
                    break;
                }
                let start = rng.gen_range(1..opts.n_frames - len - 1);
                for f in start..start + len {
                    xypts.set(p, c, f, [f64::NAN; 2], Provenance::Missing);
                }
            }
        }
    }
    Capture {
        cameras,
        xypts,
        truth,
        clean,
    }
}
