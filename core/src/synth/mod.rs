//! Synthetic cameras: pinhole cameras made from a position and a target, the study's two cameras
//! (1280 x 1024), and random camera rigs and points for round-trip tests. The synthetic birds that
//! these cameras film are in `bird` (truth made with the fit's own model) and `independent` (truth
//! made without it).
//! It owns the cameras and `film` (3D truth to noisy, occluded 2D tracks) that both birds use; of
//! `wing` it uses only the landmark names, and it writes no file (`wingfit synth` does).

pub mod bird;
pub mod independent;
use nalgebra::{Matrix3, Matrix3x4, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::capture::camera::{Camera, Dlt, ImageConvention};
use crate::wing::landmark::{ELBOW, HIP, MANUS, S2_TIP, SHOULDER, WRIST};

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
/// a flight volume around the origin of a Z-up frame in metres; the bird flies along +x. The side
/// camera, 2.6 m away, sees about 2 m of the flight path: the 100 frames of a sample (0.88 m).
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

/// How the synthetic birds are digitised: Gaussian pixel noise on every point, and occlusion gaps
/// that start in the upstroke and run longer for proximal markers (the flexed wing turns edge-on
/// and folds over its joints).
#[derive(Debug, Clone, Copy)]
pub struct Filming {
    /// Standard deviation of the Gaussian noise on each image coordinate, pixels.
    pub noise_px: f64,
    /// Chance that a marker is hidden in one camera during one upstroke (scaled up proximally).
    pub occlusion: f64,
    /// Longest occlusion of the most proximal marker, frames.
    pub max_gap: usize,
    /// Points outside the picture are not digitised.
    pub clip_to_image: bool,
}

impl Default for Filming {
    /// The study's: 0.5 px of noise, occlusions in a third of the upstrokes, up to 10 frames.
    fn default() -> Self {
        Filming {
            noise_px: 0.5,
            occlusion: 0.35,
            max_gap: 10,
            clip_to_image: false,
        }
    }
}

/// The 2D tracks of `markers` (named as they are) in `cameras`, for a wingbeat whose phase in
/// each frame is `phases` (the downstroke fills [0, pi)), at the markers' frame rate.
pub fn film(
    cameras: &[Camera],
    markers: &crate::capture::tracks::Tracks3d,
    phases: &[f64],
    how: &Filming,
    rng: &mut ChaCha8Rng,
) -> crate::capture::tracks::Tracks2d {
    use crate::capture::tracks::Provenance;
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::PI;
    let n = markers.n_frames;
    let mut xypts =
        crate::capture::tracks::Tracks2d::new(markers.point_names.clone(), cameras.len(), n);
    let noise = Normal::new(0.0, how.noise_px.max(0.0))
        .unwrap_or_else(|_| Normal::new(0.0, 0.0).expect("zero sd"));
    let proximal = |l: &str| match l {
        SHOULDER => 1.0,
        ELBOW => 0.9,
        S2_TIP => 0.6,
        WRIST => 0.5,
        MANUS => 0.35,
        _ => 0.2,
    };
    for (k, l) in markers.point_names.iter().enumerate() {
        for (c, cam) in cameras.iter().enumerate() {
            for f in 0..n {
                let s = markers.get(k, f);
                if !s.is_present() {
                    continue;
                }
                let uv = cam.project_raw(s.xyz);
                let uv = [
                    uv[0] + noise.sample(&mut *rng),
                    uv[1] + noise.sample(&mut *rng),
                ];
                let inside = cam.image_size.is_none_or(|[w, h]| {
                    (0.0..f64::from(w)).contains(&uv[0]) && (0.0..f64::from(h)).contains(&uv[1])
                });
                if inside || !how.clip_to_image {
                    xypts.set(k, c, f, uv, Provenance::Measured);
                }
            }
            if l == HIP {
                continue;
            }
            let wgt = proximal(l);
            let mut f = 0;
            while f < n {
                // At the start of each upstroke, maybe hide the marker for a while.
                let starts_up = phases[f] >= PI && (f == 0 || phases[f - 1] < PI);
                if starts_up && rng.gen_bool((how.occlusion * wgt).clamp(0.0, 1.0)) {
                    let len = ((how.max_gap as f64 * wgt * rng.gen_range(0.4..1.0)).round()
                        as usize)
                        .max(1);
                    let start = f + rng.gen_range(0..4);
                    for g in start..(start + len).min(n) {
                        xypts.set(k, c, g, [f64::NAN; 2], Provenance::Missing);
                    }
                    f = start + len;
                }
                f += 1;
            }
        }
    }
    xypts.fps = markers.fps;
    xypts
}
