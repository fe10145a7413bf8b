//! How far the fit is from what was measured, per marker: each joint marker's fitted place (its
//! joint or bone point plus its estimated offset) against the measured marker, its joint against
//! it, and each marked feather's tip against its marker; measured and filled (or smoothed)
//! samples apart, so that the fit is judged on data and not on the gap filler's guesses.
//! It owns these comparisons only: it reads `markers`, the poses and `feathers`' insertions, and
//! imports neither `lsq` nor `fit`, which calls it.

use serde::Serialize;

use rayon::prelude::*;

use crate::V3;
use crate::capture::tracks::Provenance;
use crate::wing::body::BodyFrame;
use crate::wing::landmark::landmark_key;
use crate::wing::markers::Markers;
use crate::wing::pose::{FramePose, JointStatus, dorsal, marker_position};
use crate::wing::rig::{Placement, Rig, Side};

/// RMS and largest distance over some frames, metres. Absent (not null) when there are none.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Distances {
    /// How many frames (finite distances) there were.
    pub frames: usize,
    /// Root mean square, metres.
    pub rms_m: f64,
    /// The largest, metres.
    pub max_m: f64,
    /// The median (the mean of the middle two for an even count), metres.
    pub median_m: f64,
}

impl Distances {
    /// Over the finite distances in `d`, metres; None when there are none.
    pub fn of(mut d: Vec<f64>) -> Option<Distances> {
        d.retain(|v| v.is_finite());
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        let n = d.len();
        Some(Distances {
            frames: n,
            rms_m: (d.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt(),
            max_m: d[n - 1],
            median_m: if n % 2 == 1 {
                d[n / 2]
            } else {
                0.5 * (d[n / 2 - 1] + d[n / 2])
            },
        })
    }
}

/// One marker's residuals.
#[derive(Debug, Clone, Serialize)]
pub struct MarkerResidual {
    /// The rig landmark the marker is on.
    pub landmark: &'static str,
    /// `joint` (on a bone or the body) or `feather`.
    pub kind: &'static str,
    /// The fitted marker (joint marker: joint or bone point plus offset; feather marker: the
    /// marked feather's tip, or its mid-shaft for a `_mid` marker) against the measured one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measured: Option<Distances>,
    /// Samples the 2D smoothing replaced (measured, then smoothed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smoothed: Option<Distances>,
    /// Samples the gap filler made: the fit against a guess, not a measurement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filled: Option<Distances>,
    /// Joint markers: the joint itself (or the bone point) against the marker, measured and
    /// smoothed samples.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint_to_marker: Option<Distances>,
    /// Joint markers: the estimated offset in the bone's (or body's) frame, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<[f64; 3]>,
    /// The marker's own reconstruction noise, metres, when the capture says it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_m: Option<f64>,
    /// Per frame, the fitted marker's distance from the measured one, metres (None where either
    /// is missing or the joint was not fitted from markers): marker_residuals.csv, not
    /// report.json, which holds the summaries above.
    #[serde(skip)]
    pub series_m: Vec<Option<f64>>,
}

/// The margin a joint marker's fitted RMS may exceed its own noise by before a warning: 2 mm,
/// about a tenth of a small bird's humerus; skin markers slide by about this much.
pub const WARN_MARGIN_M: f64 = 0.002;

/// Residuals of every marker the rig places, and the warnings for joint markers the fit is worse
/// than by more than `WARN_MARGIN_M` beyond their noise.
///
/// `frames` and `feathers` (each frame's feather tips in rig order, calibration frame) are indexed
/// by frame; `offsets` are the fitted joint markers' offsets (right-wing bone or body frame,
/// metres), and `noise` gives a landmark's own reconstruction noise, metres, when known. Joint
/// markers come first, in `offsets`' order, then the feather markers in rig order.
#[allow(clippy::too_many_arguments)]
pub fn marker_residuals(
    rig: &Rig,
    markers: &Markers,
    body: &BodyFrame,
    side: Side,
    frames: &[FramePose],
    offsets: &[(&'static str, Placement, V3)],
    feathers: &[Option<Vec<V3>>],
    noise: &(dyn Fn(&str) -> Option<f64> + Sync),
) -> (Vec<MarkerResidual>, Vec<String>) {
    let fit = Fit {
        markers,
        body,
        side,
        frames,
    };
    // Each joint marker's series on its own thread: a long take's are 200,000 frames each.
    let joints: Vec<(MarkerResidual, Option<String>)> = offsets
        .par_iter()
        .map(|&(l, place, off)| fit.joint(l, place, off, noise(l)))
        .collect();
    let mut warnings: Vec<String> = Vec::new();
    let mut out: Vec<MarkerResidual> = Vec::new();
    for (r, warning) in joints {
        warnings.extend(warning);
        out.push(r);
    }
    for m in &rig.markers {
        let (Some(l), Some(fname)) = (landmark_key(&m.landmark), m.on.strip_prefix("feather:"))
        else {
            continue;
        };
        let Some(k) = rig.feathers.iter().position(|f| f.name == fname) else {
            continue;
        };
        if markers.count(l) == 0 || out.iter().any(|r: &MarkerResidual| r.landmark == l) {
            continue;
        }
        out.push(fit.feather(rig, l, k, feathers, noise(l)));
    }
    (out, warnings)
}

/// The fit `marker_residuals` judges.
struct Fit<'a> {
    markers: &'a Markers,
    body: &'a BodyFrame,
    side: Side,
    frames: &'a [FramePose],
}

impl Fit<'_> {
    /// A joint marker's residuals, and the warning when its fitted place is further from it than
    /// its noise `nz` and `WARN_MARGIN_M` allow.
    fn joint(
        &self,
        l: &'static str,
        place: Placement,
        off: V3,
        nz: Option<f64>,
    ) -> (MarkerResidual, Option<String>) {
        let (markers, side) = (self.markers, self.side);
        let mut fitted = Vec::new();
        let mut joint = Vec::new();
        let mut series = vec![None; self.frames.len()];
        for (f, fr) in self.frames.iter().enumerate() {
            let (Some(p), Some(m)) = (fr.pose, markers.get(l, f)) else {
                continue;
            };
            // Judge a joint only where markers placed it: carried frames have no measurement.
            let j = match place {
                Placement::Body => 0,
                Placement::Bone(b, at) => b as usize + usize::from(at > 0.5),
            };
            if fr.status[j.min(3)] != JointStatus::Fitted {
                continue;
            }
            let Some(n) = dorsal(&p, side) else { continue };
            let prov = markers.provenance(l, f);
            let d = (marker_position(&p, self.body, side, place, off, n) - m).norm();
            series[f] = Some(d);
            fitted.push((d, prov));
            if prov != Provenance::Filled {
                joint
                    .push((marker_position(&p, self.body, side, place, V3::zeros(), n) - m).norm());
            }
        }
        let (measured, smoothed, filled) = by_provenance(fitted);
        // The shoulder marker places the shoulder (its fitted place is itself); its offset is
        // what there is to say.
        let (measured, smoothed, filled) = if place == Placement::Body {
            (None, None, None)
        } else {
            (measured, smoothed, filled)
        };
        let warning = measured
            .or(smoothed)
            .filter(|d| d.rms_m > nz.unwrap_or(0.0) + WARN_MARGIN_M)
            .map(|d| {
                format!(
                    "the fitted {l} marker is {:.1} mm RMS (max {:.1} mm) from the measured one, beyond its own noise ({:.1} mm) by more than {:.0} mm: the rig's bones or offsets do not fit this marker",
                    d.rms_m * 1e3,
                    d.max_m * 1e3,
                    nz.unwrap_or(0.0) * 1e3,
                    WARN_MARGIN_M * 1e3
                )
            });
        let r = MarkerResidual {
            landmark: l,
            kind: "joint",
            measured,
            smoothed,
            filled,
            joint_to_marker: Distances::of(joint),
            offset_m: Some(off.into()),
            noise_m: nz,
            series_m: if place == Placement::Body {
                Vec::new()
            } else {
                series
            },
        };
        (r, warning)
    }

    /// The residuals of the marker `l` on the rig's feather `k`, whose tips per frame are
    /// `feathers`.
    fn feather(
        &self,
        rig: &Rig,
        l: &'static str,
        k: usize,
        feathers: &[Option<Vec<V3>>],
        noise: Option<f64>,
    ) -> MarkerResidual {
        let markers = self.markers;
        let fe = &rig.feathers[k];
        let mut d = Vec::new();
        let mut series = vec![None; self.frames.len()];
        for (f, fr) in self.frames.iter().enumerate() {
            let (Some(p), Some(tips), Some(mk)) = (fr.pose, &feathers[f], markers.get(l, f)) else {
                continue;
            };
            let at = if l.ends_with("_mid") { 0.5 } else { 1.0 };
            let ins = crate::wing::feathers::insertion(&p, fe.bone, fe.at);
            let dist = (ins + (tips[k] - ins) * at - mk).norm();
            series[f] = Some(dist);
            d.push((dist, markers.provenance(l, f)));
        }
        let (measured, smoothed, filled) = by_provenance(d);
        MarkerResidual {
            landmark: l,
            kind: "feather",
            measured,
            smoothed,
            filled,
            joint_to_marker: None,
            offset_m: None,
            noise_m: noise,
            series_m: series,
        }
    }
}

/// Distances apart by their samples' provenance: measured, smoothed, filled.
fn by_provenance(
    d: Vec<(f64, Provenance)>,
) -> (Option<Distances>, Option<Distances>, Option<Distances>) {
    let of = |p: Provenance| Distances::of(d.iter().filter(|x| x.1 == p).map(|x| x.0).collect());
    (
        of(Provenance::Measured),
        of(Provenance::Smoothed),
        of(Provenance::Filled),
    )
}
