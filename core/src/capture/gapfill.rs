//! Gap filling of 2D tracks with smoothing splines. Each (point, camera) series is fitted on its
//! measured samples (u and v separately, frame number as the abscissa, unit weights), and only the
//! gaps of at most `max_gap` frames that lie between measured samples are filled: nothing is
//! extrapolated. Filled samples are flagged `Filled`; measured samples keep their values unless
//! `replace_measured` is set, and then they are flagged `Smoothed`.
//! It owns what is filled and the per-series report; the spline is `spline`'s. Outside `capture`
//! it imports only `error` and `progress`: it knows no cameras, file formats or wings.

use rayon::prelude::*;
use serde::Serialize;

use crate::capture::spline::{Degree, SmoothingSpline};
use crate::capture::tracks::{Provenance, Tracks2d};
use crate::error::Result;
use crate::progress::Progress;

/// How `fill_gaps` fits and fills. The default fills gaps of up to 30 frames with a cubic spline
/// at csaps' automatic p, keeping measured samples.
#[derive(Debug, Clone, Copy)]
pub struct FillOptions {
    /// The longest gap to fill, in frames (a gap's length is its number of missing frames).
    pub max_gap: usize,
    /// The spline: cubic (csaps, the study's choice) or quintic. A series with fewer than 3
    /// measured samples is always fitted with the cubic.
    pub degree: Degree,
    /// csaps' p; None for csaps' automatic value, computed per series from its data sites.
    pub smooth: Option<f64>,
    /// Replace measured samples by the spline's values (flagged `Smoothed`).
    pub replace_measured: bool,
}

impl Default for FillOptions {
    fn default() -> Self {
        FillOptions {
            max_gap: 30,
            degree: Degree::Cubic,
            smooth: None,
            replace_measured: false,
        }
    }
}

/// What happened to one (point, camera) series.
#[derive(Debug, Clone, Serialize)]
pub struct SeriesReport {
    /// The point's name (`Tracks2d::point_names`).
    pub point: String,
    /// The camera, 0-based.
    pub camera: usize,
    /// Samples that were `Measured` before filling (those the spline is fitted to).
    pub measured: usize,
    /// Samples this call filled.
    pub filled: usize,
    /// Gaps inside the measured range left open because they are longer than `max_gap`.
    pub gaps_left: usize,
    /// The longest of those gaps, frames; 0 when none was left.
    pub longest_gap_left: usize,
    /// The smoothing parameter used (None when the series had too few samples to fit).
    pub p: Option<f64>,
}

/// Fills the gaps of every (point, camera) series in place (series in parallel) and reports per
/// series, in point then camera order. Only `Measured` samples are fitted; a series with fewer
/// than two of them is left as it is. Err when a spline cannot be fitted (for example a `smooth`
/// outside [0, 1], or a quintic with p = 1).
///
/// ```
/// use wingfit_core::capture::{FillOptions, fill_gaps};
/// use wingfit_core::capture::{Provenance, Tracks2d};
/// use wingfit_core::progress::Silent;
///
/// // One point seen by one camera over 10 frames, moving 2 px a frame; frames 4-6 are missing.
/// let mut tracks = Tracks2d::new(vec!["pt1".into()], 1, 10);
/// for f in (0..10).filter(|f| !(4..7).contains(f)) {
///     let t = f as f64;
///     tracks.set(0, 0, f, [100.0 + 2.0 * t, 50.0], Provenance::Measured);
/// }
/// let opts = FillOptions { max_gap: 5, smooth: Some(1.0), ..Default::default() };
/// let reports = fill_gaps(&mut tracks, &opts, &Silent)?;
///
/// assert_eq!((reports[0].filled, reports[0].gaps_left), (3, 0));
/// assert_eq!(tracks.provenance(0, 0, 5), Provenance::Filled);
/// let [u, v] = tracks.get(0, 0, 5).unwrap();
/// assert!((u - 110.0).abs() < 1e-9 && (v - 50.0).abs() < 1e-9);
/// // Measured samples keep their values and flags.
/// assert_eq!(tracks.sample(0, 0, 3), (Some([106.0, 50.0]), Provenance::Measured));
/// # Ok::<(), wingfit_core::Error>(())
/// ```
pub fn fill_gaps(
    tracks: &mut Tracks2d,
    opts: &FillOptions,
    progress: &dyn Progress,
) -> Result<Vec<SeriesReport>> {
    let n_cameras = tracks.n_cameras;
    let names = tracks.point_names.clone();
    let n_frames = tracks.n_frames as u64;
    progress.start("filling gaps", (names.len() * n_cameras) as u64 * n_frames);
    let reports: Vec<Result<SeriesReport>> = tracks
        .series_mut()
        .enumerate()
        .par_bridge()
        .map(|(k, (uv, prov))| {
            let r = fill_series(uv, prov, opts).map(|mut r| {
                r.point = names[k / n_cameras].clone();
                r.camera = k % n_cameras;
                r
            });
            progress.advance(n_frames);
            r
        })
        .collect();
    progress.finish();
    let mut reports = reports.into_iter().collect::<Result<Vec<_>>>()?;
    reports.sort_by_key(|r| {
        (
            names.iter().position(|n| *n == r.point).unwrap_or(0),
            r.camera,
        )
    });
    Ok(reports)
}

fn fill_series(
    uv: &mut [[f64; 2]],
    prov: &mut [Provenance],
    opts: &FillOptions,
) -> Result<SeriesReport> {
    let measured: Vec<usize> = (0..uv.len())
        .filter(|&f| prov[f] == Provenance::Measured)
        .collect();
    let mut report = SeriesReport {
        point: String::new(),
        camera: 0,
        measured: measured.len(),
        filled: 0,
        gaps_left: 0,
        longest_gap_left: 0,
        p: None,
    };
    // Open gaps between consecutive measured frames: (first missing frame, length).
    let gaps: Vec<(usize, usize)> = measured
        .windows(2)
        .filter(|w| w[1] - w[0] > 1)
        .map(|w| (w[0] + 1, w[1] - w[0] - 1))
        .collect();
    let to_fill: Vec<(usize, usize)> = gaps
        .iter()
        .copied()
        .filter(|&(_, len)| len <= opts.max_gap)
        .collect();
    for &(_, len) in gaps.iter().filter(|g| g.1 > opts.max_gap) {
        report.gaps_left += 1;
        report.longest_gap_left = report.longest_gap_left.max(len);
    }
    if measured.len() < 2 || (to_fill.is_empty() && !opts.replace_measured) {
        return Ok(report);
    }
    let x: Vec<f64> = measured.iter().map(|&f| f as f64).collect();
    let u: Vec<f64> = measured.iter().map(|&f| uv[f][0]).collect();
    let v: Vec<f64> = measured.iter().map(|&f| uv[f][1]).collect();
    let degree = if measured.len() < 3 {
        Degree::Cubic
    } else {
        opts.degree
    };
    let spline = SmoothingSpline::fit(&x, &[&u, &v], None, degree, opts.smooth)?;
    report.p = Some(spline.p());
    // A spline value that is not finite (a track of absurd values) fills nothing: a sample is
    // never flagged filled or smoothed with NaN in it.
    let value = |f: usize| -> Option<[f64; 2]> {
        let v: [f64; 2] = spline.eval_columns(f as f64)?;
        v.iter().all(|x| x.is_finite()).then_some(v)
    };
    for &(start, len) in &to_fill {
        for f in start..start + len {
            if let Some(val) = value(f) {
                uv[f] = val;
                prov[f] = Provenance::Filled;
                report.filled += 1;
            }
        }
    }
    if opts.replace_measured {
        for &f in &measured {
            if let Some(val) = value(f) {
                uv[f] = val;
                prov[f] = Provenance::Smoothed;
            }
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

    fn track(values: &[Option<f64>]) -> Tracks2d {
        let mut t = Tracks2d::new(vec!["pt1".into()], 1, values.len());
        for (f, v) in values.iter().enumerate() {
            if let Some(v) = v {
                t.set(0, 0, f, [*v, 2.0 * v], Provenance::Measured);
            }
        }
        t
    }

    #[test]
    fn a_spline_that_overflows_flags_nothing() {
        // Values whose squares overflow (the readers refuse such cells; a Tracks2d built in code
        // need not): the spline gives non-finite values, and no sample is flagged filled with one.
        let mut vals: Vec<Option<f64>> = (0..30)
            .map(|i| Some(if i % 2 == 0 { 1e300 } else { -1e300 }))
            .collect();
        for v in &mut vals[10..13] {
            *v = None;
        }
        let mut t = track(&vals);
        let opts = FillOptions {
            max_gap: 5,
            replace_measured: true,
            ..Default::default()
        };
        let _ = fill_gaps(&mut t, &opts, &Silent);
        for f in 0..30 {
            let p = t.provenance(0, 0, f);
            if matches!(p, Provenance::Filled | Provenance::Smoothed) {
                let v = t.get(0, 0, f).unwrap();
                assert!(v.iter().all(|x| x.is_finite()), "frame {f}: {p:?} {v:?}");
            }
        }
    }

    #[test]
    fn fills_short_interior_gaps_only() {
        let mut vals: Vec<Option<f64>> = (0..40).map(|i| Some((i as f64 * 0.2).sin())).collect();
        vals[0] = None; // leading: never extrapolated
        vals[39] = None; // trailing: never extrapolated
        for v in &mut vals[5..8] {
            *v = None; // 3-frame gap: filled
        }
        for v in &mut vals[20..30] {
            *v = None; // 10-frame gap: too long
        }
        let mut t = track(&vals);
        let opts = FillOptions {
            max_gap: 5,
            smooth: Some(1.0),
            ..Default::default()
        };
        let r = fill_gaps(&mut t, &opts, &Silent).unwrap();
        assert_eq!(r[0].filled, 3);
        assert_eq!((r[0].gaps_left, r[0].longest_gap_left), (1, 10));
        assert_eq!(t.provenance(0, 0, 0), Provenance::Missing);
        assert_eq!(t.provenance(0, 0, 39), Provenance::Missing);
        assert_eq!(t.provenance(0, 0, 25), Provenance::Missing);
        for f in 5..8 {
            assert_eq!(t.provenance(0, 0, f), Provenance::Filled);
            let truth = (f as f64 * 0.2).sin();
            // Cubic interpolation across 4 frames of a 0.2 rad/frame sine: error ~ h^4/384.
            assert!((t.get(0, 0, f).unwrap()[0] - truth).abs() < 5e-3);
        }
        // Measured samples are untouched.
        assert_eq!(
            t.get(0, 0, 4).unwrap(),
            [(0.8f64).sin(), 2.0 * (0.8f64).sin()]
        );
        assert_eq!(t.provenance(0, 0, 4), Provenance::Measured);
    }

    #[test]
    fn smoothing_replaces_and_flags_measured_samples() {
        let vals: Vec<Option<f64>> = (0..30).map(|i| Some((i % 2) as f64)).collect();
        let mut t = track(&vals);
        let opts = FillOptions {
            smooth: Some(0.5),
            replace_measured: true,
            ..Default::default()
        };
        fill_gaps(&mut t, &opts, &Silent).unwrap();
        assert_eq!(t.provenance(0, 0, 10), Provenance::Smoothed);
        let v = t.get(0, 0, 11).unwrap()[0];
        assert!(v < 0.9 && v > 0.1, "smoothed value {v}");
    }
}
