//! Marker samples no wing could make: in a frame where two markers that end one bone are nearer
//! or farther apart than that bone can be, the one that jumps away from its own path is a
//! digitising error (on the starling, the elbow clicked on the shoulder in all three cameras of
//! frame 93). It owns finding them; the fit leaves them out and reports them, and the capture's
//! files keep them as they were measured. It reads only `markers` and the rig's bone names.

use serde::Serialize;

use crate::V3;
use crate::capture::tracks::Provenance;
use crate::wing::bones::median;
use crate::wing::markers::Markers;
use crate::wing::rig::BoneName;

/// One marker sample left out of the fit.
#[derive(Debug, Clone, Serialize)]
pub struct Outlier {
    /// The marker's landmark.
    pub landmark: &'static str,
    /// The frame, from 0.
    pub frame: usize,
    /// The bone whose length it breaks.
    pub bone: BoneName,
    /// The distance between the bone's two end markers in that frame, metres.
    pub distance_m: f64,
    /// The bone's median marker distance over the take, metres.
    pub median_m: f64,
}

/// How far from its median a bone's marker distance may be, in robust SDs, before a sample is
/// impossible: skin markers on a beating wing move by a few SDs, a mislabelled click by many.
const ROBUST_SDS: f64 = 5.0;

/// Nor closer than this fraction of the median: a bone's markers that vary little would
/// otherwise make a few millimetres of slide an outlier.
const LEAST_FRACTION: f64 = 0.3;

/// The samples that break a bone's length: per bone, frames whose end-marker distance is more
/// than `ROBUST_SDS` robust SDs and `LEAST_FRACTION` of the median from the median; of the two
/// end markers, the one farther from the midpoint of its own neighbouring samples (none when
/// neither has both neighbours, as a lone sample cannot be told from its partner).
pub fn impossible_samples(markers: &Markers) -> Vec<Outlier> {
    let mut out: Vec<Outlier> = Vec::new();
    for bone in BoneName::ALL {
        let (a, z) = bone.ends();
        let d: Vec<(usize, f64)> = (0..markers.n_frames)
            .filter_map(|f| Some((f, (markers.get(a, f)? - markers.get(z, f)?).norm())))
            .collect();
        if d.len() < crate::wing::MIN_FRAMES {
            continue;
        }
        let med = median(&mut d.iter().map(|x| x.1).collect::<Vec<_>>());
        let robust = 1.4826 * median(&mut d.iter().map(|x| (x.1 - med).abs()).collect::<Vec<_>>());
        let bound = (ROBUST_SDS * robust).max(LEAST_FRACTION * med);
        for &(f, dist) in d.iter().filter(|x| (x.1 - med).abs() > bound) {
            let jump = |l: &str| {
                let here = markers.get(l, f)?;
                let (before, after) = (markers.get(l, f.checked_sub(1)?)?, markers.get(l, f + 1)?);
                Some((here - (before + after) / 2.0).norm())
            };
            let blamed = match (jump(a), jump(z)) {
                (Some(x), Some(y)) => Some(if x >= y { a } else { z }),
                (Some(_), None) => Some(a),
                (None, Some(_)) => Some(z),
                (None, None) => None,
            };
            if let Some(landmark) = blamed
                && !out.iter().any(|o| o.landmark == landmark && o.frame == f)
            {
                out.push(Outlier {
                    landmark,
                    frame: f,
                    bone,
                    distance_m: dist,
                    median_m: med,
                });
            }
        }
    }
    out.sort_by_key(|o| (o.frame, o.landmark));
    out
}

/// `markers` without the `outliers`' samples (missing in their frames), for the fit: the markers
/// themselves when there is none (a long take's are tens of MB), else a copy with the series of
/// the landmarks that have outliers changed.
pub fn without<'a>(markers: &'a Markers, outliers: &[Outlier]) -> std::borrow::Cow<'a, Markers> {
    if outliers.is_empty() {
        return std::borrow::Cow::Borrowed(markers);
    }
    let mut m = markers.clone();
    for l in markers.landmarks() {
        if !outliers.iter().any(|o| o.landmark == l) {
            continue;
        }
        let (pos, prov) = markers.series(l);
        let (mut pos, mut prov): (Vec<Option<V3>>, Vec<Provenance>) = (pos.to_vec(), prov.to_vec());
        for o in outliers.iter().filter(|o| o.landmark == l) {
            pos[o.frame] = None;
            prov[o.frame] = Provenance::Missing;
        }
        m.insert(l, pos, prov);
    }
    std::borrow::Cow::Owned(m)
}

/// One warning for the outliers, by landmark, naming the first frames.
pub fn warning(outliers: &[Outlier]) -> Option<String> {
    let first = outliers.first()?;
    let mut by: Vec<String> = Vec::new();
    for o in outliers {
        if by
            .iter()
            .any(|b| b.starts_with(&format!("{} ", o.landmark)))
        {
            continue;
        }
        let frames: Vec<String> = outliers
            .iter()
            .filter(|x| x.landmark == o.landmark)
            .map(|x| x.frame.to_string())
            .collect();
        by.push(format!(
            "{} in frame{} {}",
            o.landmark,
            if frames.len() == 1 { "" } else { "s" },
            frames.join(", ")
        ));
    }
    Some(format!(
        "{} marker sample{} no wing could make were left out of the fit as digitising errors ({}; in frame {} the {}'s end markers are {:.1} mm apart, where its median is {:.1} mm); report.json lists them under `outliers`",
        outliers.len(),
        if outliers.len() == 1 { "" } else { "s" },
        by.join("; "),
        first.frame,
        first.bone.as_str(),
        first.distance_m * 1e3,
        first.median_m * 1e3
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A humerus of 30 mm whose markers slide by a millimetre; in frame 20 the elbow is clicked
    /// on the shoulder.
    fn take() -> Markers {
        let n = 40;
        let mut m = Markers::new(n);
        let shoulder: Vec<Option<V3>> = (0..n)
            .map(|f| Some(V3::new(0.001 * f as f64, 0.0, 0.0)))
            .collect();
        let mut elbow: Vec<Option<V3>> = (0..n)
            .map(|f| {
                Some(V3::new(
                    0.001 * f as f64,
                    0.030 + 0.001 * (f as f64).sin(),
                    0.0,
                ))
            })
            .collect();
        elbow[20] = shoulder[20];
        m.insert("shoulder", shoulder, vec![Provenance::Measured; n]);
        m.insert("elbow", elbow, vec![Provenance::Measured; n]);
        m
    }

    #[test]
    fn the_marker_that_jumps_is_left_out_and_nothing_else() {
        let m = take();
        let o = impossible_samples(&m);
        assert_eq!(o.len(), 1, "{o:?}");
        assert_eq!(
            (o[0].landmark, o[0].frame, o[0].bone),
            ("elbow", 20, BoneName::Humerus)
        );
        let kept = without(&m, &o);
        assert!(kept.get("elbow", 20).is_none() && kept.get("shoulder", 20).is_some());
        assert_eq!(kept.count("elbow"), m.count("elbow") - 1);
        assert!(warning(&o).unwrap().contains("elbow in frame 20"));
    }

    #[test]
    fn skin_slide_is_no_outlier() {
        let mut m = take();
        // Frame 20 as well placed as the others: nothing is flagged.
        let shoulder = m.get("shoulder", 20).unwrap();
        let (mut elbow, prov) = (m.series("elbow").0.to_vec(), m.series("elbow").1.to_vec());
        elbow[20] = Some(shoulder + V3::new(0.0, 0.031, 0.0));
        m.insert("elbow", elbow, prov);
        assert!(impossible_samples(&m).is_empty());
    }
}
