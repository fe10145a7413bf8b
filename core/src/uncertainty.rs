//! The whole-fit bootstrap: how far the fitted joint angles and bone lengths could move under the
//! capture's own digitising noise. Each draw perturbs every digitised 2D sample of a run by
//! Gaussian noise (as DLTdv's bootstrap does, `capture::reconstruct::bootstrap_ci`, but by
//! default as large as the reconstruction residuals say the noise is: see `Noise`), then
//! gap-fills, reconstructs and fits the take again exactly as the run did, so that the noise is
//! carried through every step (the splines, the body frame, the bone lengths, the solver's
//! smoothness) rather than through the triangulation alone. Each draw also takes each joint
//! marker's nominal offset from the rig's own doubt of it (`offset_sd`, 1 mm per axis unless the
//! rig says), since the part of an offset the markers cannot see stays at the nominal one in every
//! fit. It carries no other model error: markers further off than the rig allows, or a manus
//! marker elsewhere along the manus than the rig puts it, bias the fit beyond its bands.
//!
//! It owns the draws and their result, `Uncertainty` (report.json's `uncertainty` section):
//! per-frame 95% bands of the four joint angles and 95% intervals of the bone lengths. It reads
//! no file and writes none. `Run::bootstrap` (in `pipeline`, which owns the run and so imports
//! this module, not the other way round) hands it the run's capture and fit.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

use crate::V3;
use crate::capture::camera::Camera;
use crate::capture::gapfill::{FillOptions, fill_gaps};
use crate::capture::reconstruct::{perturbation_sd_px, reconstruct};
use crate::capture::tracks::{LengthUnit, Provenance, Tracks2d};
use crate::error::{Error, Result};
use crate::progress::{Progress, Silent};
use crate::wing::fit::{FitOptions, FitResult, fit};
use crate::wing::lsq::OFFSET_PRIOR_SD_M;
use crate::wing::markers::Markers;
use crate::wing::rig::{Offset, Rig};

/// The fraction of the successful draws that must fit a frame (or give an angle in it) for the
/// frame to get a band: a band from a few draws would say more of which draws failed than of
/// the noise.
pub const MIN_DRAW_FRACTION: f64 = 0.95;

/// The lower and upper quantiles of the bands: a 95% interval.
const QUANTILES: [f64; 2] = [0.025, 0.975];

/// The 2D noise each draw adds to every digitised sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Noise {
    /// N(0, s) in u and v with s the point's noise as its own reconstruction residuals measure
    /// it: sqrt(sum of SSE / sum of (2n - 3)) over its frames (n the cameras in each), the
    /// pooled estimate whose square is unbiased for the per-coordinate variance, since DLTdv's
    /// residual is sqrt(SSE / (2n - 3)). The default: on the study's synthetic birds, filmed
    /// with 0.5 px of noise, it measures 0.45-0.59 px per point, and its bands held the true
    /// angles in 90-99% of the frames per angle over nine seeds (47-100% in one take).
    #[default]
    Residual,
    /// DLTdv's (`capture::reconstruct::bootstrap_ci`): s = rmse * sqrt(2) / n, rmse the point's
    /// residual in that frame (the mean over its two-camera frames where two cameras saw it).
    /// With two cameras this is about 0.56 of the noise (a two-camera residual averages
    /// sqrt(2/pi) of it, and sqrt(2)/2 of that is taken): on the study's synthetic birds its
    /// bands held the true angles in 28-100% of a take's frames (median about 80%) over the
    /// same nine seeds.
    Dltdv,
}

/// How `Run::bootstrap_with` draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BootstrapOptions {
    /// Draws to make (the coverage tests and the bench use 200).
    pub draws: usize,
    /// Seed of the draws' random streams (draw d is stream d).
    pub seed: u64,
    /// The 2D noise each draw adds.
    pub noise: Noise,
}

impl Default for BootstrapOptions {
    fn default() -> Self {
        BootstrapOptions {
            draws: 200,
            seed: 0,
            noise: Noise::default(),
        }
    }
}

/// A whole-fit bootstrap's result: report.json's `uncertainty` section. Every number is finite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Uncertainty {
    /// Draws made.
    pub draws: usize,
    /// Draws whose reconstruction or fit failed; the bands are over the others.
    pub failed_draws: usize,
    /// The seed of the draws' random streams: the same seed gives the same result on any number
    /// of threads.
    pub seed: u64,
    /// The 2D noise the draws added.
    pub noise: Noise,
    /// How the draws were made, in one sentence.
    pub method: String,
    /// Per capture point (the 2D tracks' names and order), the median over its digitised
    /// samples of the SD they were perturbed by, pixels.
    pub noise_px: Vec<PointNoise>,
    /// Frames (0-based, ascending) with a pose in the run and in at least 95% of the successful
    /// draws. The arm's angles have bands in these frames; the wrist's in those of them where
    /// the hand was placed (its own `frames`).
    pub frames: Vec<usize>,
    /// Per joint angle, its bands.
    pub angles: AngleBands,
    /// Per bone, the 95% interval of the length the poses were fitted with.
    pub lengths: LengthBands,
}

/// One capture point's 2D noise as the draws added it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointNoise {
    /// The capture point's name, as the 2D tracks name it.
    pub point: String,
    /// The median SD of the perturbation of its digitised samples, pixels (per coordinate).
    pub sd_px: f64,
}

/// The four joint angles' bands, named as kinematics.csv's columns.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AngleBands {
    /// Humerus elevation.
    pub humerus_elevation_deg: AngleBand,
    /// Humerus protraction.
    pub humerus_protraction_deg: AngleBand,
    /// Elbow included angle.
    pub elbow_deg: AngleBand,
    /// Wrist included angle (only frames where the run and 95% of the draws placed the hand).
    pub wrist_deg: AngleBand,
}

impl AngleBands {
    /// The bands with their kinematics.csv names, in that file's column order.
    pub fn iter(&self) -> [(&'static str, &AngleBand); 4] {
        [
            ("humerus_elevation_deg", &self.humerus_elevation_deg),
            ("humerus_protraction_deg", &self.humerus_protraction_deg),
            ("elbow_deg", &self.elbow_deg),
            ("wrist_deg", &self.wrist_deg),
        ]
    }
}

/// One angle's 95% band per frame, degrees; the vectors are aligned with `frames`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AngleBand {
    /// The frames the band covers (0-based, ascending): those of `Uncertainty::frames` where the
    /// run has this angle and 95% of the successful draws give it.
    pub frames: Vec<usize>,
    /// The 2.5th percentile over the draws.
    pub lo_deg: Vec<f64>,
    /// The 97.5th percentile over the draws.
    pub hi_deg: Vec<f64>,
    /// The sample standard deviation over the draws.
    pub sd_deg: Vec<f64>,
    /// The median over `frames` of `hi_deg - lo_deg`; absent when `frames` is empty.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub median_width_deg: Option<f64>,
}

/// The bone lengths' intervals, named as the rig names the bones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LengthBands {
    /// The humerus.
    pub humerus: LengthBand,
    /// The forearm.
    pub forearm: LengthBand,
    /// The manus.
    pub manus: LengthBand,
}

impl LengthBands {
    /// The intervals with their bone names, humerus first.
    pub fn iter(&self) -> [(&'static str, &LengthBand); 3] {
        [
            ("humerus", &self.humerus),
            ("forearm", &self.forearm),
            ("manus", &self.manus),
        ]
    }
}

/// A bone length's 95% interval over the draws, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LengthBand {
    /// The run's own length (report.json's `lengths_m`).
    pub fitted_m: f64,
    /// The 2.5th percentile over the draws.
    pub lo_m: f64,
    /// The 97.5th percentile over the draws.
    pub hi_m: f64,
}

/// What one draw's fit gives: per frame the four angles (NaN where unfitted, the wrist NaN where
/// the hand is), and the lengths the poses were fitted with.
struct Draw {
    angles: Vec<[f64; 4]>,
    lengths: [f64; 3],
}

/// What a draw redoes, as the run did it: its cameras, its 2D tracks as read (offsets applied,
/// before gap filling), its gap filling, its marker map and units, and its fit.
pub(crate) struct Capture<'a> {
    /// What the report's messages name: the session file.
    pub(crate) name: String,
    /// One per camera of `tracks`.
    pub(crate) cameras: &'a [Camera],
    /// The 2D tracks as read, offsets applied, before gap filling.
    pub(crate) tracks: &'a Tracks2d,
    /// The run's gap filling.
    pub(crate) fill: &'a FillOptions,
    /// The calibration frame's length unit.
    pub(crate) units: LengthUnit,
    /// The session's capture point -> landmark map.
    pub(crate) map: &'a BTreeMap<String, String>,
    /// The rig the run fitted.
    pub(crate) rig: &'a Rig,
    /// The calibration frame's up axis.
    pub(crate) up: V3,
    /// The capture's frame rate, frames per second.
    pub(crate) fps: f64,
    /// The options the run fitted with (solver, side, body axis, gaps, noise).
    pub(crate) fit: &'a FitOptions,
    /// The run's fit, which the bands are laid out on.
    pub(crate) result: &'a FitResult,
}

/// Bootstraps the whole fit (`Run::bootstrap` documents it): `opts.draws` draws from the
/// streams of `opts.seed`, in parallel, `progress` counting draws.
pub(crate) fn bootstrap(
    c: &Capture,
    opts: &BootstrapOptions,
    progress: &dyn Progress,
) -> Result<Uncertainty> {
    let (draws, seed) = (opts.draws, opts.seed);
    if draws == 0 {
        return Err(Error::invalid("a bootstrap needs at least one draw"));
    }
    let sd = sample_sds(c.cameras, c.tracks, opts.noise)?;
    progress.start("bootstrap", draws as u64);
    let results: Vec<Result<Draw>> = (0..draws)
        .into_par_iter()
        .map(|d| {
            let r = draw(c, &sd, seed, d as u64);
            progress.advance(1);
            r
        })
        .collect();
    progress.finish();
    let failed_draws = results.iter().filter(|r| r.is_err()).count();
    let mut ok = Vec::with_capacity(draws - failed_draws);
    let mut first_error = None;
    for r in results {
        match r {
            Ok(d) => ok.push(d),
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    if let (true, Some(e)) = (ok.is_empty(), first_error) {
        return Err(Error::invalid(format!(
            "{}: every one of the {draws} bootstrap draws failed; the first: {e}",
            c.name
        )));
    }
    let mut u = summarise(c.result, &ok, draws, failed_draws, seed);
    u.noise = opts.noise;
    u.method = method(opts, c.fill);
    u.noise_px = point_noise(c.tracks, &sd);
    Ok(u)
}

/// `Uncertainty::method`: the draws in one sentence.
fn method(opts: &BootstrapOptions, fill: &FillOptions) -> String {
    let noise = match opts.noise {
        Noise::Residual => {
            "N(0, s) in u and v, s the point's pooled reconstruction residual sqrt(sum SSE / sum (2n - 3)) over its frames of digitised samples"
        }
        Noise::Dltdv => {
            "N(0, s) in u and v, with DLTdv's s = rmse*sqrt(2)/n (rmse the point's reconstruction residual in that frame, the mean over its two-camera frames where two cameras saw it)"
        }
    };
    format!(
        "Each of {} draws perturbed every digitised 2D sample by {noise}, drew each joint marker's nominal offset from N(rig's offset, rig's offset SD, 1 mm per axis unless the rig gives one), then gap-filled (gaps of up to {} frames{}), reconstructed and fitted the take as the run did; bands are the 2.5th and 97.5th percentiles over the successful draws, in the frames at least 95% of them fitted.",
        opts.draws,
        fill.max_gap,
        if fill.replace_measured {
            ", measured samples smoothed"
        } else {
            ""
        }
    )
}

/// Each point's median perturbation SD over its digitised samples.
fn point_noise(tracks: &Tracks2d, sd: &[Vec<f64>]) -> Vec<PointNoise> {
    (0..tracks.n_points())
        .map(|p| {
            let mut v: Vec<f64> = (0..tracks.n_cameras)
                .flat_map(|k| {
                    (0..tracks.n_frames)
                        .filter(move |&f| tracks.provenance(p, k, f) == Provenance::Measured)
                })
                .map(|f| sd[p][f])
                .filter(|s| s.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            PointNoise {
                point: tracks.point_names[p].clone(),
                sd_px: if v.is_empty() { 0.0 } else { quantile(&v, 0.5) },
            }
        })
        .collect()
}

/// One draw: the tracks as read, perturbed from stream `d` of `seed`, filled, reconstructed and
/// fitted.
fn draw(c: &Capture, sd: &[Vec<f64>], seed: u64, d: u64) -> Result<Draw> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(d);
    let mut t = c.tracks.clone();
    // Point, camera, frame order, whatever the threads do: the stream fixes the draw.
    for p in 0..t.n_points() {
        for k in 0..t.n_cameras {
            for f in 0..t.n_frames {
                let (Some(uv), Provenance::Measured) = t.sample(p, k, f) else {
                    continue;
                };
                let du: f64 = StandardNormal.sample(&mut rng);
                let dv: f64 = StandardNormal.sample(&mut rng);
                let s = sd[p][f];
                t.set(
                    p,
                    k,
                    f,
                    [uv[0] + du * s, uv[1] + dv * s],
                    Provenance::Measured,
                );
            }
        }
    }
    let rig = with_drawn_offsets(c.rig, &mut rng);
    fill_gaps(&mut t, c.fill, &Silent)?;
    let mut recon = reconstruct(c.cameras, &t, &Silent)?;
    recon.units = c.units;
    let markers = Markers::from_tracks(&recon, c.map)?;
    let r = fit(&rig, &markers, c.up, c.fps, c.fit, &Silent)?;
    Ok(Draw {
        angles: r.angles.iter().map(|a| four(*a)).collect(),
        lengths: r.lengths,
    })
}

/// The rig with each joint marker's nominal offset drawn from the rig's own uncertainty of it
/// (`offset_sd`, else the fit's default, per axis). The part of an offset that the markers cannot
/// see (along an elbow's or wrist's hinge axis) stays where the rig puts it in every fit, so noise
/// alone gives bands that never hold that doubt; drawn, each draw's fit keeps its own.
fn with_drawn_offsets(rig: &Rig, rng: &mut ChaCha8Rng) -> Rig {
    let mut out = rig.clone();
    for m in out.markers.iter_mut().filter(|m| m.placement().is_some()) {
        let sd = m.offset_sd.unwrap_or(OFFSET_PRIOR_SD_M);
        let d = V3::from_fn(|_, _| {
            let z: f64 = StandardNormal.sample(&mut *rng);
            sd * z
        });
        m.offset = Offset::Vector((m.offset.vector() + d).into());
    }
    out
}

/// The four angles of a frame in kinematics.csv's order, NaN where unfitted.
fn four(a: Option<crate::wing::kinematics::Angles>) -> [f64; 4] {
    a.map_or([f64::NAN; 4], |a| {
        [a.elevation_deg, a.protraction_deg, a.elbow_deg, a.wrist_deg]
    })
}

/// The bands over the successful draws, laid out on the run's fitted frames.
fn summarise(
    result: &FitResult,
    ok: &[Draw],
    draws: usize,
    failed: usize,
    seed: u64,
) -> Uncertainty {
    let need = (MIN_DRAW_FRACTION * ok.len() as f64).ceil() as usize;
    let run: Vec<Option<[f64; 4]>> = result
        .angles
        .iter()
        .map(|a| a.map(|a| four(Some(a))))
        .collect();
    let frames: Vec<usize> = (0..run.len())
        .filter(|&f| run[f].is_some())
        .filter(|&f| {
            ok.iter()
                .filter(|d| d.angles.get(f).is_some_and(|a| a[0].is_finite()))
                .count()
                >= need
        })
        .collect();
    let band = |k: usize| {
        let mut b = AngleBand {
            frames: Vec::new(),
            lo_deg: Vec::new(),
            hi_deg: Vec::new(),
            sd_deg: Vec::new(),
            median_width_deg: None,
        };
        let mut v = Vec::with_capacity(ok.len());
        for &f in &frames {
            let Some(centre) = run[f].map(|a| a[k]).filter(|a| a.is_finite()) else {
                continue;
            };
            v.clear();
            // Protraction is an azimuth: a draw across +-180 degrees is near the run, not a
            // turn away from it.
            v.extend(
                ok.iter()
                    .filter_map(|d| d.angles.get(f).map(|a| a[k]))
                    .filter(|a| a.is_finite())
                    .map(|a| {
                        if k == 1 {
                            centre + wrap_deg(a - centre)
                        } else {
                            a
                        }
                    }),
            );
            if v.len() < need {
                continue;
            }
            v.sort_by(f64::total_cmp);
            b.frames.push(f);
            b.lo_deg.push(quantile(&v, QUANTILES[0]));
            b.hi_deg.push(quantile(&v, QUANTILES[1]));
            b.sd_deg.push(sample_sd(&v));
        }
        let mut w: Vec<f64> = b.hi_deg.iter().zip(&b.lo_deg).map(|(h, l)| h - l).collect();
        w.sort_by(f64::total_cmp);
        b.median_width_deg = (!w.is_empty()).then(|| quantile(&w, 0.5));
        b
    };
    let length = |k: usize| {
        let mut v: Vec<f64> = ok
            .iter()
            .map(|d| d.lengths[k])
            .filter(|l| l.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        let fitted = result.lengths[k];
        // The fit errs rather than return a NaN length, so v has every draw; should it not,
        // the run's own length stands for the interval rather than a NaN.
        let q = |q: f64| {
            if v.is_empty() {
                fitted
            } else {
                quantile(&v, q)
            }
        };
        LengthBand {
            fitted_m: fitted,
            lo_m: q(QUANTILES[0]),
            hi_m: q(QUANTILES[1]),
        }
    };
    Uncertainty {
        draws,
        failed_draws: failed,
        seed,
        // `bootstrap` fills these in: they depend on its options, not on the draws.
        noise: Noise::default(),
        method: String::new(),
        noise_px: Vec::new(),
        angles: AngleBands {
            humerus_elevation_deg: band(0),
            humerus_protraction_deg: band(1),
            elbow_deg: band(2),
            wrist_deg: band(3),
        },
        lengths: LengthBands {
            humerus: length(0),
            forearm: length(1),
            manus: length(2),
        },
        frames,
    }
}

/// Per point and frame, the SD in pixels each digitised sample is perturbed by, from the
/// reconstruction of the digitised samples alone (a smoothed reconstruction's residual would
/// understate the clicks' noise). With `Noise::Dltdv`, a sample in a frame where the point is
/// not reconstructed (one camera saw it) gets the point's median SD. A point never reconstructed
/// gets the pooled noise of all points; with none reconstructed, nothing is perturbed.
fn sample_sds(cameras: &[Camera], tracks: &Tracks2d, noise: Noise) -> Result<Vec<Vec<f64>>> {
    let recon = reconstruct(cameras, tracks, &Silent)?;
    // Sum of squared errors and degrees of freedom of the residuals: DLTdv's residual is
    // sqrt(SSE / (2n - 3)).
    let pooled = |series: &[crate::capture::tracks::Sample3]| {
        let (sse, dof) = series
            .iter()
            .filter(|s| s.is_present() && s.residual.is_finite())
            .fold((0.0, 0.0), |(sse, dof), s| {
                let k = 2.0 * f64::from(s.n_cameras()) - 3.0;
                (sse + s.residual * s.residual * k, dof + k)
            });
        (sse, dof)
    };
    let all = (0..recon.n_points()).fold((0.0, 0.0), |acc, p| {
        let (s, d) = pooled(recon.series(p));
        (acc.0 + s, acc.1 + d)
    });
    let overall = if all.1 > 0.0 {
        (all.0 / all.1).sqrt()
    } else {
        0.0
    };
    Ok((0..recon.n_points())
        .map(|p| {
            let series = recon.series(p);
            match noise {
                Noise::Residual => {
                    let (sse, dof) = pooled(series);
                    let s = if dof > 0.0 {
                        (sse / dof).sqrt()
                    } else {
                        overall
                    };
                    vec![s; series.len()]
                }
                Noise::Dltdv => {
                    let mut sd = perturbation_sd_px(series);
                    let mut finite: Vec<f64> =
                        sd.iter().copied().filter(|s| s.is_finite()).collect();
                    finite.sort_by(f64::total_cmp);
                    let fallback = if finite.is_empty() {
                        overall
                    } else {
                        quantile(&finite, 0.5)
                    };
                    for s in &mut sd {
                        if !s.is_finite() {
                            *s = fallback;
                        }
                    }
                    sd
                }
            }
        })
        .collect())
}

/// An angle difference brought into [-180, 180) degrees.
fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// The q-quantile of sorted, non-empty values, interpolated linearly between order statistics
/// (R's type 7, numpy's default).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let (i, frac) = (h.floor() as usize, h - h.floor());
    match sorted.get(i + 1) {
        Some(next) => sorted[i] + frac * (next - sorted[i]),
        None => sorted[i],
    }
}

/// Sample standard deviation (n - 1); 0 for a single value.
fn sample_sd(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{Run, RunOptions};
    use crate::session::Session;

    fn sample() -> Run {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/sample/session.toml"
        );
        Session::load(path.as_ref())
            .unwrap()
            .run(&RunOptions::default(), &Silent)
            .unwrap()
    }

    #[test]
    fn the_same_seed_gives_the_same_bands_and_another_seed_others() {
        let run = sample();
        let a = run.bootstrap(12, 7, &Silent).unwrap();
        let b = run.bootstrap(12, 7, &Silent).unwrap();
        assert_eq!(a, b);
        let c = run.bootstrap(12, 8, &Silent).unwrap();
        assert_ne!(a.angles, c.angles);
        assert_ne!(a.lengths, c.lengths);
        // The same draws on one thread: the streams, not the scheduling, make a draw.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let d = pool.install(|| run.bootstrap(12, 7, &Silent).unwrap());
        assert_eq!(a, d);
    }

    #[test]
    fn the_bands_hold_the_runs_own_angles_and_lengths() {
        let run = sample();
        let u = run.bootstrap(40, 1, &Silent).unwrap();
        assert_eq!((u.draws, u.failed_draws), (40, 0));
        let fitted = run.result.angles.iter().filter(|a| a.is_some()).count();
        assert!(
            u.frames.len() >= fitted * 9 / 10,
            "{} of {fitted}",
            u.frames.len()
        );
        for (name, b) in u.angles.iter() {
            assert!(!b.frames.is_empty(), "{name}");
            assert!(b.frames.iter().all(|f| u.frames.contains(f)), "{name}");
            let inside = b
                .frames
                .iter()
                .enumerate()
                .filter(|&(i, &f)| {
                    let a = four(run.result.angles[f])[match name {
                        "humerus_elevation_deg" => 0,
                        "humerus_protraction_deg" => 1,
                        "elbow_deg" => 2,
                        _ => 3,
                    }];
                    b.lo_deg[i] <= a && a <= b.hi_deg[i]
                })
                .count();
            let frac = inside as f64 / b.frames.len() as f64;
            assert!(
                frac >= 0.8,
                "{name}: the run inside its band in {frac:.2} of the frames"
            );
            let w = b.median_width_deg.unwrap();
            assert!(w > 0.0 && w < 20.0, "{name}: median width {w} deg");
            assert!(b.sd_deg.iter().all(|s| s.is_finite() && *s >= 0.0));
        }
        for (bone, l) in u.lengths.iter() {
            assert!(l.lo_m < l.hi_m, "{bone}: {l:?}");
            // The run's length need not be inside (the draws' noise moves the median), but
            // not far off: within the interval's own width of it.
            let w = l.hi_m - l.lo_m;
            assert!(
                l.fitted_m > l.lo_m - w && l.fitted_m < l.hi_m + w,
                "{bone}: {l:?}"
            );
        }
    }

    #[test]
    fn report_json_carries_the_bands_without_a_null() {
        let mut run = sample();
        let plain = serde_json::to_value(run.report()).unwrap();
        assert!(plain.get("uncertainty").is_none());
        run.uncertainty = Some(Ok(run.bootstrap(8, 3, &Silent).unwrap()));
        let files = run.fit_dir_files().unwrap();
        let (_, json) = files.iter().find(|(n, _)| n == "report.json").unwrap();
        let v: serde_json::Value = serde_json::from_slice(json).unwrap();
        let u = &v["uncertainty"];
        assert_eq!(u["draws"], 8);
        assert!(u["angles"]["wrist_deg"]["lo_deg"].is_array());
        assert!(u["lengths"]["manus"]["hi_m"].is_f64());
        // The fit's own fields stay at the top level.
        assert_eq!(v["frames"], plain["frames"]);
        fn nulls(v: &serde_json::Value) -> usize {
            match v {
                serde_json::Value::Null => 1,
                serde_json::Value::Array(a) => a.iter().map(nulls).sum(),
                serde_json::Value::Object(o) => o.values().map(nulls).sum(),
                _ => 0,
            }
        }
        assert_eq!(nulls(u), 0);
    }

    #[test]
    fn a_capture_of_3d_points_has_nothing_to_perturb() {
        let dir = tempfile::tempdir().unwrap();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let sample = std::fs::read_to_string(root.join("examples/sample/session.toml")).unwrap();
        let markers =
            &sample[sample.find("[markers]").unwrap()..sample.find("[[camera]]").unwrap()];
        let toml = format!(
            "fps = 500\nunits = \"m\"\nup = \"+z\"\nrig = {:?}\n\n[capture]\nxyzpts = {:?}\n\n{markers}",
            root.join("rigs/red_winged_blackbird.toml")
                .display()
                .to_string(),
            root.join("examples/sample/truth_xyzpts.csv")
                .display()
                .to_string(),
        );
        let path = dir.path().join("session.toml");
        std::fs::write(&path, toml).unwrap();
        let run = Session::load(&path)
            .unwrap()
            .run(&RunOptions::default(), &Silent)
            .unwrap();
        assert!(run.camera_residuals.is_empty());
        let e = run.bootstrap(4, 1, &Silent).unwrap_err().to_string();
        assert!(e.contains("3D points") && e.contains("2D tracks"), "{e}");
        // The caller notes it, and report.json says why there are no bands.
        let mut run = run;
        run.uncertainty = Some(Err(e.clone()));
        let v = serde_json::to_value(run.report()).unwrap();
        assert_eq!(v["uncertainty"]["note"], e.as_str());
        let files = run.fit_dir_files().unwrap();
        assert!(files.iter().all(|(n, _)| n != "residuals.csv"));
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 1.0), 5.0);
        assert!((quantile(&v, 0.025) - 1.1).abs() < 1e-12);
        assert!((quantile(&v, 0.975) - 4.9).abs() < 1e-12);
        assert_eq!(wrap_deg(350.0), -10.0);
        assert_eq!(wrap_deg(-190.0), 170.0);
    }
}
