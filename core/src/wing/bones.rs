//! Bone lengths from the data: per-frame distances between joint markers, their statistics, and
//! which markers look unreliable. The study found the humerus and ulna lengths fluctuating (the
//! shoulder and elbow markers could not sit on their joints) while the manus stayed within 1 mm SD.
//! It owns the length statistics and the marker reliability verdicts; it reads `markers` and the
//! `rig`, and imports neither a solver nor `fit`.

use serde::Serialize;

use crate::capture::tracks::Provenance;
use crate::wing::landmark::{ELBOW, MANUS, SHOULDER, WRIST};
use crate::wing::markers::Markers;
use crate::wing::rig::{BoneName, Rig};

/// A bone whose robust spread exceeds this fraction of its length is called unstable.
pub const UNSTABLE_SPREAD: f64 = 0.05;

/// One bone's length statistics over the frames that see both its end markers, metres.
#[derive(Debug, Clone, Serialize)]
pub struct BoneStats {
    /// The bone, measured between the markers of its end landmarks (`BoneName::ends`).
    pub bone: BoneName,
    /// Frames where both end markers were present (measured ones preferred, see `measured_only`).
    pub frames: usize,
    /// True when at least `MIN_FRAMES` frames had both ends measured, and only those were used;
    /// false when filled and smoothed samples had to count too.
    pub measured_only: bool,
    /// Mean distance.
    pub mean_m: f64,
    /// Sample standard deviation of the distance.
    pub sd_m: f64,
    /// Median distance.
    pub median_m: f64,
    /// 1.4826 x the median absolute deviation: an SD that outliers do not inflate.
    pub robust_sd_m: f64,
    /// The length the fit uses: the median when the rig says `estimate`, else the rig's length.
    pub length_m: f64,
    /// Whether `length_m` is the median: the rig asked (`estimate`) and there were at least
    /// `MIN_FRAMES` frames.
    pub estimated: bool,
    /// At least `MIN_FRAMES` frames, and `robust_sd_m` within `UNSTABLE_SPREAD` of the median.
    pub stable: bool,
}

/// Whether a joint marker can be trusted to sit on its joint, judged from the bones it ends.
#[derive(Debug, Clone, Serialize)]
pub struct MarkerReliability {
    /// `shoulder`, `elbow`, `wrist` or `manus`.
    pub landmark: &'static str,
    /// False when every bone it ends (with enough frames) fluctuates; true otherwise, also when
    /// no bone it ends has enough frames to judge.
    pub reliable: bool,
    /// Why, in a phrase for report.json.
    pub reason: String,
}

/// Bone lengths measured from the markers, and which joint markers look unreliable.
#[derive(Debug, Clone, Serialize)]
pub struct BoneReport {
    /// One entry per bone whose end markers are seen together at least once, proximal first.
    pub bones: Vec<BoneStats>,
    /// One entry per joint marker the capture has.
    pub markers: Vec<MarkerReliability>,
}

impl BoneReport {
    /// The length the fit uses for the bone, metres; NaN when its end markers are never seen
    /// together.
    pub fn length(&self, b: BoneName) -> f64 {
        self.bones
            .iter()
            .find(|s| s.bone == b)
            .map_or(f64::NAN, |s| s.length_m)
    }

    /// Whether the landmark's marker is trusted; true for a landmark the report does not judge.
    pub fn reliable(&self, landmark: &str) -> bool {
        self.markers
            .iter()
            .find(|m| m.landmark == landmark)
            .is_none_or(|m| m.reliable)
    }
}

/// The median of `v` (reordered); NaN when empty.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Measures each bone as the distance between its end markers, frame by frame (measured samples
/// only when there are `MIN_FRAMES` of them), and judges each joint marker by the bones it ends.
/// A bone's `length_m` is the median when the rig says `estimate`, else the rig's length.
pub fn bone_lengths(rig: &Rig, markers: &Markers) -> BoneReport {
    let mut bones = Vec::new();
    for b in BoneName::ALL {
        let (a, z) = b.ends();
        let dist = |measured: bool| -> Vec<f64> {
            (0..markers.n_frames)
                .filter(|&f| {
                    !measured
                        || (markers.provenance(a, f) == Provenance::Measured
                            && markers.provenance(z, f) == Provenance::Measured)
                })
                .filter_map(|f| Some((markers.get(a, f)? - markers.get(z, f)?).norm()))
                .collect()
        };
        let mut d = dist(true);
        let measured_only = d.len() >= crate::wing::MIN_FRAMES;
        if !measured_only {
            d = dist(false);
        }
        let n = d.len();
        // A bone whose end markers are never seen together has no statistics to report.
        if n == 0 {
            continue;
        }
        let mean = d.iter().sum::<f64>() / n.max(1) as f64;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64).sqrt();
        let med = median(&mut d.clone());
        let mut dev: Vec<f64> = d.iter().map(|x| (x - med).abs()).collect();
        let robust = 1.4826 * median(&mut dev);
        let rb = rig.bones.get(b);
        let estimated = rb.estimate && n >= crate::wing::MIN_FRAMES;
        bones.push(BoneStats {
            bone: b,
            frames: n,
            measured_only,
            mean_m: mean,
            sd_m: sd,
            median_m: med,
            robust_sd_m: robust,
            length_m: if estimated { med } else { rb.length },
            estimated,
            stable: n >= crate::wing::MIN_FRAMES && robust <= UNSTABLE_SPREAD * med,
        });
    }
    let mut out = Vec::new();
    for l in [SHOULDER, ELBOW, WRIST, MANUS] {
        let own: Vec<&BoneStats> = bones
            .iter()
            .filter(|s| {
                s.frames >= crate::wing::MIN_FRAMES
                    && (s.bone.ends().0 == l || s.bone.ends().1 == l)
            })
            .collect();
        if markers.count(l) == 0 {
            continue;
        }
        // A marker is suspect when every bone it belongs to fluctuates: a stable neighbour
        // vouches for it, and so puts the blame on the other end of the unstable bone.
        let unstable: Vec<&str> = own
            .iter()
            .filter(|s| !s.stable)
            .map(|s| s.bone.as_str())
            .collect();
        let reliable = own.is_empty() || unstable.len() < own.len();
        let reason = if reliable {
            "a bone it ends is stable".to_owned()
        } else {
            format!(
                "every bone it ends fluctuates by more than {:.0}%: {}",
                UNSTABLE_SPREAD * 100.0,
                unstable.join(", ")
            )
        };
        out.push(MarkerReliability {
            landmark: crate::wing::landmark::landmark_key(l).unwrap_or("?"),
            reliable,
            reason,
        });
    }
    BoneReport {
        bones,
        markers: out,
    }
}
