//! 3D reconstruction from two or more cameras, exactly as DLTdv does it: for each frame and point, the
//! cameras whose 2D sample is present are stacked into an unweighted linear least-squares problem, and
//! the residual is DLTdv's sqrt(SSE / (2n - 3)) in pixels. Also per-camera frame offsets (DLTdv's
//! sub-frame interpolation), DLTdv's bootstrap 95% intervals, seeded so that runs repeat, and each
//! camera's reprojection residual per frame. It owns triangulation, offsets, intervals (and the
//! 2D noise they perturb with, which the whole-fit bootstrap shares) and the camera residuals. It reads no file (DLTdv's are `formats::dltdv`'s)
//! and outside `capture` imports only `error` and `progress`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::capture::camera::Camera;
use crate::capture::tracks::{Provenance, Sample3, Tracks2d, Tracks3d};
use crate::error::{Error, Result};
use crate::progress::Progress;

/// Triangulates one point from (camera index, ideal image point) pairs. Returns the point and DLTdv's
/// residual, or None with fewer than two cameras or a degenerate geometry.
pub fn triangulate(cameras: &[Camera], obs: &[(usize, [f64; 2])]) -> Option<([f64; 3], f64)> {
    if obs.len() < 2 {
        return None;
    }
    // The 3x3 normal equations of DLTdv's 2n x 3 system: the same least-squares solution as its QR
    // solve, without allocating, which is what makes a million point-frames cheap. Jacobi scaling in
    // solve_sym3 keeps the squared condition number harmless (checked against DLTdv's own output).
    // Symmetric sums: a = [a00 a01 a02 a11 a12 a22].
    let mut a = [0.0f64; 6];
    let mut b = [0.0f64; 3];
    for &(c, [u, v]) in obs {
        let l = &cameras[c].dlt.0;
        for (r, rhs) in [
            (
                [u * l[8] - l[0], u * l[9] - l[1], u * l[10] - l[2]],
                l[3] - u,
            ),
            (
                [v * l[8] - l[4], v * l[9] - l[5], v * l[10] - l[6]],
                l[7] - v,
            ),
        ] {
            a[0] += r[0] * r[0];
            a[1] += r[0] * r[1];
            a[2] += r[0] * r[2];
            a[3] += r[1] * r[1];
            a[4] += r[1] * r[2];
            a[5] += r[2] * r[2];
            b[0] += r[0] * rhs;
            b[1] += r[1] * rhs;
            b[2] += r[2] * rhs;
        }
    }
    let x = solve_sym3(a, b)?;
    let xyz = [x[0], x[1], x[2]];
    let mut sse = 0.0;
    for &(c, [u, v]) in obs {
        let p = cameras[c].dlt.project(xyz);
        sse += (p[0] - u).powi(2) + (p[1] - v).powi(2);
    }
    let dof = (2 * obs.len() - 3) as f64;
    Some((xyz, (sse / dof).sqrt()))
}

/// Solves a symmetric positive definite 3x3 system (upper triangle `a`) by its adjugate: one
/// division instead of a factorisation's several, which is most of the cost of a point. The
/// normal matrices here are well conditioned enough (checked against DLTdv on real data) for this
/// to agree with a QR solve far below a micrometre. None when singular.
fn solve_sym3(a: [f64; 6], b: [f64; 3]) -> Option<[f64; 3]> {
    let [a00, a01, a02, a11, a12, a22] = a;
    let c00 = a11 * a22 - a12 * a12;
    let c01 = a02 * a12 - a01 * a22;
    let c02 = a01 * a12 - a02 * a11;
    let c11 = a00 * a22 - a02 * a02;
    let c12 = a01 * a02 - a00 * a12;
    let c22 = a00 * a11 - a01 * a01;
    let det = a00 * c00 + a01 * c01 + a02 * c02;
    // Relative to the scale of the matrix: a singular geometry (cameras on one ray) gives ~0.
    if det.is_nan() || det <= 1e-14 * a00 * a11 * a22 {
        return None;
    }
    let inv = 1.0 / det;
    let x = [
        (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv,
        (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv,
        (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv,
    ];
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Gathers the present, undistorted samples of one point in one frame.
/// The 2D observations a point is reconstructed from in one frame, and their provenance: the
/// cameras with the most trustworthy samples, as many classes (measured, then smoothed, then
/// filled) as it takes to have two. A point that two cameras measured stays measured when a third
/// camera's sample was filled across its gap: the spline's guess neither moves it nor relabels it.
fn observations(
    cameras: &[Camera],
    tracks: &Tracks2d,
    point: usize,
    frame: usize,
    obs: &mut Vec<(usize, [f64; 2])>,
) -> Provenance {
    obs.clear();
    let mut prov = Provenance::Missing;
    for class in [
        Provenance::Measured,
        Provenance::Smoothed,
        Provenance::Filled,
    ] {
        if obs.len() >= 2 {
            break;
        }
        for (c, cam) in cameras.iter().enumerate() {
            if let (Some(uv), p) = tracks.sample(point, c, frame)
                && p == class
            {
                obs.push((c, cam.undistort(uv)));
                prov = prov.combine(p);
            }
        }
    }
    prov
}

fn check_cameras(cameras: &[Camera], tracks: &Tracks2d) -> Result<()> {
    if cameras.len() != tracks.n_cameras {
        return Err(Error::invalid(format!(
            "the 2D tracks have {} cameras but there are {} sets of DLT coefficients",
            tracks.n_cameras,
            cameras.len()
        )));
    }
    if cameras.len() > 64 {
        return Err(Error::invalid("at most 64 cameras are supported"));
    }
    Ok(())
}

/// Reconstructs every point in every frame seen by at least two cameras (`cameras[c]` is camera c
/// of `tracks`; their 2D points are undistorted by each camera's lens first). The result is in the
/// calibration frame's units, with the tracks' point names and fps; its `units` field is left at
/// metres for the caller to set. Each sample records the cameras used (the most trustworthy
/// samples: measured, then smoothed, then filled, as many classes as it takes to have two), its
/// provenance and DLTdv's residual in pixels; with fewer than two cameras, or a degenerate
/// geometry, the sample is missing. Err when the numbers of cameras differ, or there are more
/// than 64.
///
/// ```
/// use wingfit_core::capture::{Camera, Dlt};
/// use wingfit_core::capture::reconstruct;
/// use wingfit_core::capture::{Provenance, Tracks2d};
/// use wingfit_core::progress::Silent;
///
/// // Two 1280x1024 cameras with a 1000 px focal length, 5 units from the origin: one on the -z
/// // axis looking along +z, one on the -x axis looking along +x.
/// let front = [200.0, 0.0, 128.0, 640.0, 0.0, 200.0, 102.4, 512.0, 0.0, 0.0, 0.2];
/// let side = [128.0, 0.0, -200.0, 640.0, 102.4, 200.0, 0.0, 512.0, 0.2, 0.0, 0.0];
/// let cameras = [Camera::new("front", Dlt(front)), Camera::new("side", Dlt(side))];
/// let x = [0.1, -0.2, 0.3];
///
/// // Frame 0: both cameras see the point; frame 1: only the first does.
/// let mut tracks = Tracks2d::new(vec!["pt1".into()], 2, 2);
/// for (c, cam) in cameras.iter().enumerate() {
///     tracks.set(0, c, 0, cam.dlt.project(x), Provenance::Measured);
/// }
/// tracks.set(0, 0, 1, cameras[0].dlt.project(x), Provenance::Measured);
///
/// let recon = reconstruct(&cameras, &tracks, &Silent)?;
/// let s = recon.get(0, 0);
/// assert!((0..3).all(|k| (s.xyz[k] - x[k]).abs() < 1e-9));
/// assert_eq!((s.provenance, s.cameras), (Provenance::Measured, 0b11));
/// assert!(s.residual < 1e-6, "pixels");
/// assert!(!recon.get(0, 1).is_present());
/// # Ok::<(), wingfit_core::Error>(())
/// ```
pub fn reconstruct(
    cameras: &[Camera],
    tracks: &Tracks2d,
    progress: &dyn Progress,
) -> Result<Tracks3d> {
    check_cameras(cameras, tracks)?;
    let n_frames = tracks.n_frames;
    let total = tracks.n_points() * n_frames;
    progress.start("reconstructing", total as u64);
    // Each sample is computed straight into the output, in parallel: with a million samples,
    // initialising the output first would cost a third of the time in page faults alone.
    const BLOCK: usize = 4096;
    let samples: Vec<Sample3> = (0..total)
        .into_par_iter()
        .with_min_len(BLOCK)
        .map_init(
            || Vec::with_capacity(cameras.len()),
            |obs, i| {
                let (p, f) = (i / n_frames, i % n_frames);
                let prov = observations(cameras, tracks, p, f, obs);
                if f % BLOCK == 0 {
                    progress.advance(BLOCK.min(n_frames - f) as u64);
                }
                match triangulate(cameras, obs) {
                    Some((xyz, residual)) => Sample3 {
                        xyz,
                        provenance: prov,
                        cameras: obs.iter().fold(0u64, |m, &(c, _)| m | 1 << c),
                        residual,
                    },
                    None => Sample3::MISSING,
                }
            },
        )
        .collect();
    progress.finish();
    let mut out = Tracks3d::from_samples(tracks.point_names.clone(), n_frames, samples)?;
    out.fps = tracks.fps;
    Ok(out)
}

/// How the rows of a 2D track file relate to the frame offsets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OffsetRows {
    /// DLTdv: row k already holds every camera's point for master frame k (DLTdv applies the whole
    /// part of an offset when it shows the video), so only the fractional part is applied here.
    #[default]
    Master,
    /// Row k of camera c is that camera's own frame k: master frame f is camera frame f + offset.
    Camera,
}

/// Per-camera frame offsets, one row per frame (DLTdv's offsets file).
#[derive(Debug, Clone, PartialEq)]
pub struct Offsets {
    /// Number of cameras: the length of every row.
    pub n_cameras: usize,
    /// `[frame][camera]`: camera c's offset at master frame f, in frames (applied as `OffsetRows`
    /// says). One row per frame, or a single row for the whole take.
    pub rows: Vec<Vec<f64>>,
}

impl Offsets {
    fn get(&self, frame: usize, camera: usize) -> f64 {
        // One row per frame, or one row for the whole take (`apply_offsets` refuses others).
        self.rows
            .get(frame)
            .or(self.rows.last())
            .map_or(0.0, |r| r[camera])
    }
}

/// Resamples each camera's tracks at master frame f + offset, by linear interpolation between the
/// two camera frames around it (DLTdv's sub-frame interpolation; beyond the last sample it
/// extrapolates from the previous one, as DLTdv does). A sample that was missing at the camera frame
/// under the master frame stays missing: DLTdv would invent one there, wingfit leaves that to the
/// gap filler, which flags what it makes.
pub fn apply_offsets(tracks: &Tracks2d, offsets: &Offsets, rows: OffsetRows) -> Result<Tracks2d> {
    if offsets.n_cameras != tracks.n_cameras {
        return Err(Error::invalid(format!(
            "the offsets have {} cameras but the 2D tracks have {}",
            offsets.n_cameras, tracks.n_cameras
        )));
    }
    if offsets.rows.len() != 1 && offsets.rows.len() < tracks.n_frames {
        return Err(Error::invalid(format!(
            "the offsets cover {} of the capture's {} frames: give one row for the whole take, or one per frame",
            offsets.rows.len(),
            tracks.n_frames
        )));
    }
    let mut out = Tracks2d::new(
        tracks.point_names.clone(),
        tracks.n_cameras,
        tracks.n_frames,
    );
    out.fps = tracks.fps;
    let n = tracks.n_frames as i64;
    for p in 0..tracks.n_points() {
        for c in 0..tracks.n_cameras {
            for f in 0..tracks.n_frames {
                let o = offsets.get(f, c);
                let o = match rows {
                    OffsetRows::Master => o - o.floor(),
                    OffsetRows::Camera => o,
                };
                let t = f as f64 + o;
                let i = t.floor() as i64;
                let a = t - i as f64;
                let at = |k: i64| {
                    (0..n)
                        .contains(&k)
                        .then(|| tracks.get(p, c, k as usize).map(|v| (v, k)))
                        .flatten()
                };
                let Some((v0, _)) = at(i) else { continue };
                let p0 = tracks.provenance(p, c, i as usize);
                if a == 0.0 {
                    out.set(p, c, f, v0, p0);
                    continue;
                }
                // Prefer interpolation; fall back to extrapolation from the frame before.
                let (va, vb, s, pk) = if let Some((v1, k)) = at(i + 1) {
                    (v0, v1, a, tracks.provenance(p, c, k as usize))
                } else if let Some((vm, k)) = at(i - 1) {
                    (vm, v0, 1.0 + a, tracks.provenance(p, c, k as usize))
                } else {
                    // A lone sample cannot be moved in time.
                    continue;
                };
                let v = [va[0] + s * (vb[0] - va[0]), va[1] + s * (vb[1] - va[1])];
                out.set(p, c, f, v, p0.combine(pk));
            }
        }
    }
    Ok(out)
}

/// Options of DLTdv's bootstrap 95% intervals.
#[derive(Debug, Clone, Copy)]
pub struct CiOptions {
    /// Bootstrap draws per sample; DLTdv uses 250.
    pub draws: usize,
    /// Seed of the random streams: the same seed gives the same intervals on any thread count.
    pub seed: u64,
}

impl Default for CiOptions {
    fn default() -> Self {
        CiOptions {
            draws: 250,
            seed: 0,
        }
    }
}

/// DLTdv's bootstrap: every 2D sample is perturbed by N(0, s) with s = rmse * sqrt(2) / n, where
/// rmse is the point's residual in that frame (for two-camera frames, whose residual DLTdv does not
/// trust, the mean over the point's two-camera frames), the point is reconstructed again, and the
/// half-width is 1.96 x the standard deviation over the draws. Each point has its own random stream
/// derived from the seed, so the result does not depend on thread scheduling.
pub fn bootstrap_ci(
    cameras: &[Camera],
    tracks: &Tracks2d,
    recon: &mut Tracks3d,
    opts: CiOptions,
    progress: &dyn Progress,
) -> Result<()> {
    check_cameras(cameras, tracks)?;
    let n_frames = tracks.n_frames;
    progress.start(
        "bootstrap 95% intervals",
        (tracks.n_points() * n_frames) as u64,
    );
    let per_point: Vec<Vec<[f64; 3]>> = (0..tracks.n_points())
        .into_par_iter()
        .map(|p| {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            rng.set_stream(p as u64);
            let series = recon.series(p);
            let sds = perturbation_sd_px(series);
            let mut ci = vec![[f64::NAN; 3]; n_frames];
            let mut raw = Vec::with_capacity(cameras.len());
            let mut obs = Vec::with_capacity(cameras.len());
            let mut draws = Vec::with_capacity(opts.draws);
            for (f, s) in series.iter().enumerate() {
                if !s.is_present() {
                    continue;
                }
                // The cameras the point was reconstructed from (`observations`), no others.
                raw.clear();
                for c in (0..cameras.len()).filter(|c| s.cameras & (1 << c) != 0) {
                    if let Some(uv) = tracks.get(p, c, f) {
                        raw.push((c, uv));
                    }
                }
                let sd = sds[f];
                draws.clear();
                for _ in 0..opts.draws {
                    obs.clear();
                    for &(c, uv) in &raw {
                        let du: f64 = StandardNormal.sample(&mut rng);
                        let dv: f64 = StandardNormal.sample(&mut rng);
                        obs.push((c, cameras[c].undistort([uv[0] + du * sd, uv[1] + dv * sd])));
                    }
                    if let Some((x, _)) = triangulate(cameras, &obs) {
                        draws.push(x);
                    }
                }
                ci[f] = std::array::from_fn(|k| 1.96 * sample_sd(draws.iter().map(|x| x[k])));
            }
            progress.advance(n_frames as u64);
            ci
        })
        .collect();
    progress.finish();
    recon.ci = Some(per_point.into_iter().flatten().collect());
    Ok(())
}

/// DLTdv's perturbation SD of one point's 2D samples in each frame, pixels: rmse * sqrt(2) / n,
/// with n the cameras the point was reconstructed from in that frame and rmse its residual there
/// (for two-camera frames, whose residual DLTdv does not trust, the mean over the point's
/// two-camera frames). NaN where the point is not reconstructed. `bootstrap_ci` perturbs with it,
/// and so does the whole-fit bootstrap (`uncertainty`), so that both carry the same noise.
pub(crate) fn perturbation_sd_px(series: &[Sample3]) -> Vec<f64> {
    let two_cam: Vec<f64> = series
        .iter()
        .filter(|s| s.is_present() && s.n_cameras() == 2)
        .map(|s| s.residual)
        .collect();
    let two_cam_mean = two_cam.iter().sum::<f64>() / two_cam.len().max(1) as f64;
    series
        .iter()
        .map(|s| {
            if !s.is_present() {
                return f64::NAN;
            }
            let n = s.n_cameras();
            let rmse = if n == 2 { two_cam_mean } else { s.residual };
            rmse * std::f64::consts::SQRT_2 / f64::from(n)
        })
        .collect()
}

/// Each camera's reprojection error per frame: the RMS, over the points that camera measured in
/// that frame and that `recon` has, of the distance in pixels between the measured point and the
/// reconstruction projected into the camera. Distances are taken as `reconstruct` takes them, in
/// the ideal image (the measured point undistorted by the camera's lens, the reconstruction
/// projected by its DLT), in the camera's image convention: the Euclidean distance, not
/// easyWand's per-component RMS (which is this divided by sqrt(2)). Only `Measured` samples of
/// `tracks` count: a spline's value says nothing of the camera, so pass the tracks as digitised
/// (before gap filling and smoothing) to measure the cameras against their own clicks. Returns
/// `[camera][frame]`, None where the camera measured no reconstructed point; empty when the
/// numbers of cameras differ.
pub fn camera_residuals(
    cameras: &[Camera],
    tracks: &Tracks2d,
    recon: &Tracks3d,
) -> Vec<Vec<Option<f64>>> {
    if cameras.len() != tracks.n_cameras {
        return Vec::new();
    }
    let n_frames = tracks.n_frames.min(recon.n_frames);
    // Points by name: the reconstruction need not list them in the tracks' order.
    let points: Vec<(usize, usize)> = (0..tracks.n_points())
        .filter_map(|p| {
            let q = recon
                .point_names
                .iter()
                .position(|n| *n == tracks.point_names[p])?;
            Some((p, q))
        })
        .collect();
    cameras
        .par_iter()
        .enumerate()
        .map(|(c, cam)| {
            (0..n_frames)
                .map(|f| {
                    let (mut n, mut ss) = (0usize, 0.0);
                    for &(p, q) in &points {
                        let (Some(uv), Provenance::Measured) = tracks.sample(p, c, f) else {
                            continue;
                        };
                        let s = recon.get(q, f);
                        if !s.is_present() {
                            continue;
                        }
                        let ideal = cam.undistort(uv);
                        let proj = cam.dlt.project(s.xyz);
                        let d2 = (proj[0] - ideal[0]).powi(2) + (proj[1] - ideal[1]).powi(2);
                        if d2.is_finite() {
                            n += 1;
                            ss += d2;
                        }
                    }
                    (n > 0).then(|| (ss / n as f64).sqrt())
                })
                .collect()
        })
        .collect()
}

/// Sample standard deviation (n - 1), as MATLAB's std.
fn sample_sd(it: impl Iterator<Item = f64> + Clone) -> f64 {
    let (n, sum) = it.clone().fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
    if n < 2 {
        return f64::NAN;
    }
    let mean = sum / n as f64;
    let ss: f64 = it.map(|x| (x - mean).powi(2)).sum();
    (ss / (n - 1) as f64).sqrt()
}

/// Each point's reconstruction noise in the calibration frame's units: the median over its
/// measured samples of the DLT residual (pixels) times the length one pixel spans at the point
/// in the cameras that saw it. NaN for a point with no measured, reconstructed sample.
pub fn noise(tracks: &Tracks3d, cameras: &[Camera]) -> Vec<f64> {
    (0..tracks.point_names.len())
        .map(|p| {
            let mut v: Vec<f64> = tracks
                .series(p)
                .iter()
                .filter(|s| s.provenance == Provenance::Measured && s.residual.is_finite())
                .filter_map(|s| {
                    let used: Vec<&Camera> = cameras
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| s.cameras & (1 << k) != 0)
                        .map(|(_, c)| c)
                        .collect();
                    let span = used.iter().map(|c| length_per_pixel(c, s.xyz)).sum::<f64>()
                        / used.len() as f64;
                    let v = s.residual * span;
                    v.is_finite().then_some(v)
                })
                .collect();
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                f64::NAN
            } else {
                v[v.len() / 2]
            }
        })
        .collect()
}

/// How far a point moves for one pixel in a camera's image, by finite differences along the
/// calibration axes (the RMS image motion per unit of motion, inverted).
fn length_per_pixel(c: &Camera, x: [f64; 3]) -> f64 {
    let h = 1e-4 * (x[0].abs() + x[1].abs() + x[2].abs()).max(1.0);
    let uv = c.project_raw(x);
    let mut ss = 0.0;
    for k in 0..3 {
        let mut y = x;
        y[k] += h;
        let q = c.project_raw(y);
        ss += ((q[0] - uv[0]).powi(2) + (q[1] - uv[1]).powi(2)) / (h * h);
    }
    (ss / 3.0).sqrt().recip()
}

/// Digitised points of one camera outside its image.
#[derive(Debug, Clone, PartialEq)]
pub struct OutsideImage {
    /// The camera's name.
    pub camera: String,
    /// The camera's image size, pixels.
    pub image_size: [u32; 2],
    /// How many of its present 2D samples lie outside the image by more than
    /// `IMAGE_TOLERANCE_PX`.
    pub outside: usize,
    /// How many present 2D samples the camera has.
    pub of: usize,
    /// The first: (point name, frame, u, v).
    pub first: (String, usize, f64, f64),
}

/// How far outside the image a digitised point may lie (pixels) before it is counted: a
/// digitiser's cursor can sit a little past the edge, and conventions differ by half a pixel.
pub const IMAGE_TOLERANCE_PX: f64 = 2.0;

/// For each camera with a known image size, the measured points outside it: a sign of cameras in
/// the wrong order, a wrong image size, or a corrupt file.
pub fn outside_images(tracks: &Tracks2d, cameras: &[Camera]) -> Vec<OutsideImage> {
    let mut out = Vec::new();
    for (c, cam) in cameras.iter().enumerate().take(tracks.n_cameras) {
        let Some([w, h]) = cam.image_size else {
            continue;
        };
        let (lo, hi) = (-IMAGE_TOLERANCE_PX, IMAGE_TOLERANCE_PX);
        let (mut n, mut of, mut first) = (0, 0, None);
        for p in 0..tracks.n_points() {
            for f in 0..tracks.n_frames {
                let Some([u, v]) = tracks.get(p, c, f) else {
                    continue;
                };
                of += 1;
                if u < lo || v < lo || u > w as f64 + hi || v > h as f64 + hi {
                    n += 1;
                    first.get_or_insert((tracks.point_names[p].clone(), f, u, v));
                }
            }
        }
        if let Some(first) = first {
            out.push(OutsideImage {
                camera: cam.name.clone(),
                image_size: [w, h],
                outside: n,
                of,
                first,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;
    use crate::synth::{random_cameras, random_points};

    #[test]
    fn camera_residuals_split_dltdvs_residual_among_the_cameras_that_measured() {
        let cams = random_cameras(3, 11);
        let pts = random_points(2, 5);
        let mut t = Tracks2d::new(vec!["a".into(), "b".into()], 3, 3);
        for (p, x) in pts.iter().enumerate() {
            for (c, cam) in cams.iter().enumerate() {
                let uv = cam.project_raw(*x);
                // Frame 0 exact; frame 1 camera 1 clicks 3 px off; frame 2 camera 2 does not
                // see point a, and its sample of b is a filled guess.
                match (p, c) {
                    (_, 1) => t.set(p, c, 1, [uv[0] + 3.0, uv[1]], Provenance::Measured),
                    _ => t.set(p, c, 1, uv, Provenance::Measured),
                }
                t.set(p, c, 0, uv, Provenance::Measured);
                match (p, c) {
                    (0, 2) => {}
                    (1, 2) => t.set(p, c, 2, [uv[0], uv[1] + 9.0], Provenance::Filled),
                    _ => t.set(p, c, 2, uv, Provenance::Measured),
                }
            }
        }
        let r = reconstruct(&cams, &t, &Silent).unwrap();
        let res = camera_residuals(&cams, &t, &r);
        assert_eq!((res.len(), res[0].len()), (3, 3));
        for c in 0..3 {
            assert!(res[c][0].unwrap() < 1e-6, "camera {c}: {:?}", res[c][0]);
        }
        // Per point, the cameras' squared errors add up to DLTdv's SSE = residual^2 (2n - 3),
        // and each camera's mean square is over the two points.
        let ss: f64 = (0..3).map(|c| res[c][1].unwrap().powi(2)).sum();
        let dltdv = (0..2)
            .map(|p| r.get(p, 1).residual.powi(2) * 3.0)
            .sum::<f64>()
            / 2.0;
        assert!((ss - dltdv).abs() < 1e-3 * dltdv, "{ss} vs {dltdv}");
        // The off camera carries most of the error.
        assert!(res[1][1] > res[0][1] && res[1][1] > res[2][1]);
        // Camera 2 measured nothing in frame 2; the filled guess does not count.
        assert_eq!(res[2][2], None);
        assert!(res[0][2].unwrap() < 1e-6);
        // Other numbers of cameras: no residuals rather than a panic.
        assert!(camera_residuals(&cams[..2], &t, &r).is_empty());
    }

    #[test]
    fn a_filled_camera_neither_moves_nor_relabels_a_point_two_cameras_measured() {
        let cams = random_cameras(3, 7);
        let x = random_points(1, 3)[0];
        let mut t = Tracks2d::new(vec!["p".into()], 3, 3);
        for f in 0..3 {
            for (c, cam) in cams.iter().enumerate() {
                let uv = cam.project_raw(x);
                // Camera 2's sample is a spline's guess, 5 px off, in every frame; in frame 1
                // camera 1 is filled too, and in frame 2 only camera 2 is left with camera 0.
                let (uv, p) = match (f, c) {
                    (_, 2) => ([uv[0] + 5.0, uv[1]], Provenance::Filled),
                    (1, 1) => ([uv[0], uv[1] - 5.0], Provenance::Filled),
                    (2, 1) => continue,
                    _ => (uv, Provenance::Measured),
                };
                t.set(0, c, f, uv, p);
            }
        }
        let r = reconstruct(&cams, &t, &Silent).unwrap();
        let s0 = r.get(0, 0);
        assert_eq!(s0.provenance, Provenance::Measured);
        assert_eq!(s0.cameras, 0b011, "the filled camera is left out");
        let err = (0..3)
            .map(|k| (s0.xyz[k] - x[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(err < 1e-9, "{err}");
        // With one measured camera, the filled ones are needed, and the point says so.
        for f in [1, 2] {
            let s = r.get(0, f);
            assert_eq!(s.provenance, Provenance::Filled, "frame {f}");
            assert!(s.is_present());
        }
    }
}
