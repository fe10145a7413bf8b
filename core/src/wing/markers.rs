//! The capture's 3D markers by rig landmark, in metres, with each sample's provenance: what every
//! part of the wing fit reads. Dorsal duplicates are merged with their ventral twin.
//! It owns the container and the mapping from capture tracks to landmarks; it imports only
//! `capture::tracks`, `error` and the landmark names, no other wing module, so every part reads it.

use std::collections::BTreeMap;

use rayon::prelude::*;

use crate::V3;
use crate::capture::tracks::{Provenance, Tracks3d};
use crate::error::{Error, Result};
use crate::wing::landmark::landmark_key;

/// 3D markers by rig landmark, in metres. Dorsal duplicates are merged with their ventral twin.
#[derive(Debug, Clone, PartialEq)]
pub struct Markers {
    /// Frames in the take: every track has this many samples, frames indexed from 0.
    pub n_frames: usize,
    /// By landmark name, in name order. A dozen tracks looked up per frame by every part of the
    /// fit: a map's string comparisons were a few percent of a long take's run, so a lookup
    /// first tries the landmark's own `&'static str` (`landmark_key`'s, which callers pass) by
    /// address, and compares names only when it is another copy of the name.
    tracks: Vec<(&'static str, Track)>,
}

type Track = (Vec<Option<V3>>, Vec<Provenance>);

impl Markers {
    /// No landmarks yet, over `n_frames` frames.
    pub fn new(n_frames: usize) -> Self {
        Markers {
            n_frames,
            tracks: Vec::new(),
        }
    }

    fn track(&self, landmark: &str) -> Option<&Track> {
        let same =
            |k: &str| std::ptr::eq(k.as_ptr(), landmark.as_ptr()) && k.len() == landmark.len();
        self.tracks
            .iter()
            .find(|(k, _)| same(k))
            .or_else(|| self.tracks.iter().find(|(k, _)| *k == landmark))
            .map(|(_, t)| t)
    }

    /// From reconstructed tracks and the session's map of capture point -> landmark, scaled to
    /// metres by the tracks' units. Points mapped to one landmark (a ventral marker and its
    /// dorsal twin) are averaged where both are present, with the weaker provenance of the two.
    /// Errs when the map names a point the capture lacks or a landmark wingfit does not know.
    pub fn from_tracks(t: &Tracks3d, map: &BTreeMap<String, String>) -> Result<Markers> {
        let scale = t.units.metres_per_unit();
        // The capture's points of each landmark (a ventral marker and its dorsal twin).
        let mut points: BTreeMap<&'static str, Vec<usize>> = BTreeMap::new();
        for (point, landmark) in map {
            let p = t
                .point_names
                .iter()
                .position(|n| n == point)
                .ok_or_else(|| {
                    Error::invalid(format!(
                        "the session maps capture point `{point}`, but the capture has only: {}",
                        t.point_names.join(", ")
                    ))
                })?;
            let l = landmark_key(landmark)
                .ok_or_else(|| Error::invalid(format!("unknown landmark `{landmark}`")))?;
            points.entry(l).or_default().push(p);
        }
        // Each landmark's track on its own thread: a long take's are 200,000 frames each.
        let tracks: Vec<(&'static str, Track)> = points
            .into_par_iter()
            .map(|(l, ps)| {
                // Sum of positions and count per frame, and the weaker provenance of the two.
                let mut a = vec![(V3::zeros(), 0usize, Provenance::Measured); t.n_frames];
                for p in ps {
                    for (f, s) in t.series(p).iter().enumerate() {
                        if s.is_present() {
                            a[f].0 += V3::from(s.xyz) * scale;
                            a[f].1 += 1;
                            a[f].2 = a[f].2.combine(s.provenance);
                        }
                    }
                }
                let pos = a
                    .iter()
                    .map(|(s, n, _)| (*n > 0).then(|| s / *n as f64))
                    .collect();
                let prov = a
                    .iter()
                    .map(|(_, n, p)| if *n > 0 { *p } else { Provenance::Missing })
                    .collect();
                (l, (pos, prov))
            })
            .collect();
        let mut m = Markers::new(t.n_frames);
        for (l, (pos, prov)) in tracks {
            m.insert(l, pos, prov);
        }
        Ok(m)
    }

    /// Sets (or replaces) a landmark's track: positions in metres and provenance, each
    /// `n_frames` long.
    pub fn insert(&mut self, landmark: &'static str, pos: Vec<Option<V3>>, prov: Vec<Provenance>) {
        match self.tracks.binary_search_by(|(k, _)| (*k).cmp(landmark)) {
            Ok(i) => self.tracks[i].1 = (pos, prov),
            Err(i) => self.tracks.insert(i, (landmark, (pos, prov))),
        }
    }

    /// The landmark's position in frame `f`, metres; None when the landmark has no track, the
    /// frame has no sample, or `f` is past the end.
    pub fn get(&self, landmark: &str, f: usize) -> Option<V3> {
        self.track(landmark)
            .and_then(|t| t.0.get(f).copied().flatten())
    }

    /// How frame `f`'s sample came about; `Missing` for a landmark without a track. `f` must be
    /// under `n_frames`.
    pub fn provenance(&self, landmark: &str, f: usize) -> Provenance {
        self.track(landmark).map_or(Provenance::Missing, |t| t.1[f])
    }

    /// A landmark's whole track: positions and provenance, one per frame (empty when absent), for
    /// loops over frames that would otherwise look the landmark up at every frame.
    pub fn series(&self, landmark: &str) -> (&[Option<V3>], &[Provenance]) {
        self.track(landmark)
            .map_or((&[][..], &[][..]), |t| (&t.0[..], &t.1[..]))
    }

    /// Frames where the landmark has a position (0 without a track).
    pub fn count(&self, landmark: &str) -> usize {
        self.track(landmark)
            .map_or(0, |t| t.0.iter().flatten().count())
    }

    /// The markers with every position that is not finite taken out (its provenance kept), as
    /// markers.csv reads back.
    pub fn finite(mut self) -> Markers {
        for (_, (pos, _)) in &mut self.tracks {
            for p in pos.iter_mut() {
                *p = p.filter(|v| v.iter().all(|x| x.is_finite()));
            }
        }
        self
    }

    /// The landmarks with a track, by name, including any whose track has no samples.
    pub fn landmarks(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.tracks.iter().map(|(k, _)| *k)
    }
}
