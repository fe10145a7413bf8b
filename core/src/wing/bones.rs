//! Bone lengths from the data: per-frame distances between joint markers, their statistics, and
//! which markers look unreliable. The study found the humerus and ulna lengths fluctuating (the
//! shoulder and elbow markers could not sit on their joints) while the manus stayed within 1 mm SD.

use serde::Serialize;

use crate::capture::tracks::Provenance;
use crate::wing::markers::Markers;
use crate::wing::rig::{BoneName, Rig};

/// A bone whose robust spread exceeds this fraction of its length is called unstable.
pub const UNSTABLE_SPREAD: f64 = 0.05;

#[derive(Debug, Clone, Serialize)]
pub struct BoneStats {
    pub bone: BoneName,
    /// Frames where both end markers were present (measured ones preferred, see `measured_only`).
    pub frames: usize,
    pub measured_only: bool,
    pub mean_m: f64,
    pub sd_m: f64,
    pub median_m: f64,
    /// 1.4826 x the median absolute deviation: an SD that outliers do not inflate.
    pub robust_sd_m: f64,
    /// The length the fit uses: the median when the rig says `estimate`, else the rig's length.
    pub length_m: f64,
    pub estimated: bool,
    pub stable: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct MarkerReliability {
    pub landmark: &'static str,
    pub reliable: bool,
    pub reason: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct BoneReport {
    pub bones: Vec<BoneStats>,
    pub markers: Vec<MarkerReliability>,
}

impl BoneReport {
    pub fn length(&self, b: BoneName) -> f64 {
        self.bones
            .iter()
            .find(|s| s.bone == b)
            .map_or(f64::NAN, |s| s.length_m)
    }

    pub fn reliable(&self, landmark: &str) -> bool {
        self.markers
            .iter()
            .find(|m| m.landmark == landmark)
            .is_none_or(|m| m.reliable)
    }
}

fn median(v: &mut [f64]) -> f64 {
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
    for l in ["shoulder", "elbow", "wrist", "manus"] {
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
            landmark: crate::wing::rig::base_landmark(l).unwrap_or("?"),
            reliable,
            reason,
        });
    }
    BoneReport {
        bones,
        markers: out,
    }
}
