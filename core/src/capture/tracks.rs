//! 2D and 3D marker tracks with per-sample provenance. A sample says whether it was measured, filled
//! by a spline, replaced by a smoothed value, or is missing; 3D samples also say which cameras saw
//! them and their DLT residual. Nothing downstream may drop these flags.
//! It owns the track containers and the provenance words; it imports only the crate's error type,
//! so that every layer can carry tracks, and it fills or reconstructs nothing.

use serde::{Deserialize, Serialize};

/// Where a sample's value came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Provenance {
    /// No value: not digitised, not reconstructed, or a gap left open. Its value reads as NaN.
    Missing,
    /// As digitised (or reconstructed from digitised 2D points only).
    Measured,
    /// A measured sample replaced by its smoothing-spline value, on request.
    Smoothed,
    /// Not measured: estimated by a spline across a gap.
    Filled,
}

impl Provenance {
    /// The lowercase name written in provenance CSVs and JSON (`missing`, `measured`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Provenance::Missing => "missing",
            Provenance::Measured => "measured",
            Provenance::Smoothed => "smoothed",
            Provenance::Filled => "filled",
        }
    }

    /// The inverse of `as_str`, ignoring surrounding whitespace; None for any other text.
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "missing" => Some(Provenance::Missing),
            "measured" => Some(Provenance::Measured),
            "smoothed" => Some(Provenance::Smoothed),
            "filled" => Some(Provenance::Filled),
            _ => None,
        }
    }

    /// The provenance of a value computed from several inputs: the least trustworthy input wins
    /// (in the order measured, smoothed, filled, missing).
    pub fn combine(self, other: Provenance) -> Provenance {
        self.max(other)
    }
}

/// Length unit of a calibration frame and of everything reconstructed in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    /// Metres.
    #[default]
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
}

impl LengthUnit {
    /// How many metres one unit is: multiply a length in this unit by it to get metres.
    pub fn metres_per_unit(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Cm => 0.01,
            LengthUnit::Mm => 0.001,
        }
    }

    /// Reads `m`, `cm` or `mm` (surrounding whitespace ignored); None for anything else.
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "m" => Some(LengthUnit::M),
            "cm" => Some(LengthUnit::Cm),
            "mm" => Some(LengthUnit::Mm),
            _ => None,
        }
    }

    /// The unit's symbol, as `parse` reads it.
    pub fn as_str(self) -> &'static str {
        match self {
            LengthUnit::M => "m",
            LengthUnit::Cm => "cm",
            LengthUnit::Mm => "mm",
        }
    }
}

/// 2D tracks: point x camera x frame, in each camera's image convention (pixels). Indices are
/// 0-based: camera c is column c of the DLT coefficients, frame f is row f of a DLTdv file.
/// Indexing out of range panics.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks2d {
    /// The capture's point names (from the file header), in file order; point index p names
    /// `point_names[p]`.
    pub point_names: Vec<String>,
    /// Number of cameras.
    pub n_cameras: usize,
    /// Number of frames.
    pub n_frames: usize,
    /// Frames per second, when known. DLTdv files do not carry it.
    pub fps: Option<f64>,
    uv: Vec<[f64; 2]>,
    provenance: Vec<Provenance>,
}

impl Tracks2d {
    /// Every sample missing.
    pub fn new(point_names: Vec<String>, n_cameras: usize, n_frames: usize) -> Self {
        let n = point_names.len() * n_cameras * n_frames;
        Tracks2d {
            point_names,
            n_cameras,
            n_frames,
            fps: None,
            uv: vec![[f64::NAN; 2]; n],
            provenance: vec![Provenance::Missing; n],
        }
    }

    /// Tracks whose sample of series k (point k / n_cameras, camera k % n_cameras) in frame f
    /// is `sample(k, f)`, measured where both coordinates are finite and missing elsewhere, as
    /// `set` would make them. Built on every core, each task taking a run of series frame by
    /// frame (a reader of rows then reads a stretch of each row), into memory the system zeroes
    /// as it is first written: `new`'s fill with NaN is one thread writing every byte before
    /// the samples are written again.
    pub fn measured(
        point_names: Vec<String>,
        n_cameras: usize,
        n_frames: usize,
        sample: impl Fn(usize, usize) -> [f64; 2] + Sync,
    ) -> Self {
        use rayon::prelude::*;
        let n_series = point_names.len() * n_cameras;
        let n = n_series * n_frames;
        let mut t = Tracks2d {
            point_names,
            n_cameras,
            n_frames,
            fps: None,
            uv: vec![[0.0; 2]; n],
            provenance: vec![Provenance::Missing; n],
        };
        let mut series: Vec<_> = t.series_mut().collect();
        let per_task = n_series
            .div_ceil(4 * rayon::current_num_threads().max(1))
            .max(32);
        series
            .par_chunks_mut(per_task)
            .enumerate()
            .for_each(|(task, chunk)| {
                let first = task * per_task;
                for f in 0..n_frames {
                    for (j, (uv, prov)) in chunk.iter_mut().enumerate() {
                        let v = sample(first + j, f);
                        if v[0].is_finite() && v[1].is_finite() {
                            uv[f] = v;
                            prov[f] = Provenance::Measured;
                        } else {
                            uv[f] = [f64::NAN; 2];
                        }
                    }
                }
            });
        t
    }

    /// Number of points (`point_names.len()`).
    pub fn n_points(&self) -> usize {
        self.point_names.len()
    }

    fn index(&self, point: usize, camera: usize, frame: usize) -> usize {
        (point * self.n_cameras + camera) * self.n_frames + frame
    }

    /// The sample's value, or None when it is missing.
    pub fn get(&self, point: usize, camera: usize, frame: usize) -> Option<[f64; 2]> {
        let i = self.index(point, camera, frame);
        (self.provenance[i] != Provenance::Missing).then_some(self.uv[i])
    }

    /// The value (None when missing) and provenance in one look-up.
    pub fn sample(
        &self,
        point: usize,
        camera: usize,
        frame: usize,
    ) -> (Option<[f64; 2]>, Provenance) {
        let i = self.index(point, camera, frame);
        let p = self.provenance[i];
        ((p != Provenance::Missing).then_some(self.uv[i]), p)
    }

    /// Where the sample's value came from.
    pub fn provenance(&self, point: usize, camera: usize, frame: usize) -> Provenance {
        self.provenance[self.index(point, camera, frame)]
    }

    /// Sets a sample; a non-finite value makes it missing whatever `provenance` says.
    pub fn set(&mut self, point: usize, camera: usize, frame: usize, uv: [f64; 2], p: Provenance) {
        let i = self.index(point, camera, frame);
        if uv[0].is_finite() && uv[1].is_finite() && p != Provenance::Missing {
            self.uv[i] = uv;
            self.provenance[i] = p;
        } else {
            self.uv[i] = [f64::NAN; 2];
            self.provenance[i] = Provenance::Missing;
        }
    }

    /// One camera's view of one point over all frames: values (NaN where missing) and
    /// provenance, both indexed by frame.
    pub fn series(&self, point: usize, camera: usize) -> (&[[f64; 2]], &[Provenance]) {
        let a = self.index(point, camera, 0);
        let b = a + self.n_frames;
        (&self.uv[a..b], &self.provenance[a..b])
    }

    /// Every (point, camera) series, mutable, for work that treats series independently. Series
    /// come point-major: the k-th is point k / n_cameras seen by camera k % n_cameras. A caller
    /// must keep value and provenance consistent (NaN exactly where `Missing`), as `set` does.
    pub fn series_mut(&mut self) -> impl Iterator<Item = (&mut [[f64; 2]], &mut [Provenance])> {
        let n = self.n_frames.max(1);
        self.uv.chunks_mut(n).zip(self.provenance.chunks_mut(n))
    }

    /// Counts of samples by provenance.
    pub fn counts(&self) -> ProvenanceCounts {
        ProvenanceCounts::of(self.provenance.iter().copied())
    }
}

/// Numbers of samples by provenance, over a whole set of tracks (for the JSON summaries).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ProvenanceCounts {
    /// Samples as digitised or reconstructed from digitised points only.
    pub measured: usize,
    /// Measured samples replaced by a smoothing spline's value.
    pub smoothed: usize,
    /// Samples a spline estimated across a gap.
    pub filled: usize,
    /// Samples with no value.
    pub missing: usize,
}

impl ProvenanceCounts {
    /// Counts the provenances an iterator yields.
    pub fn of(it: impl Iterator<Item = Provenance>) -> Self {
        let mut c = ProvenanceCounts::default();
        for p in it {
            match p {
                Provenance::Measured => c.measured += 1,
                Provenance::Smoothed => c.smoothed += 1,
                Provenance::Filled => c.filled += 1,
                Provenance::Missing => c.missing += 1,
            }
        }
        c
    }
}

/// One reconstructed 3D sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample3 {
    /// In the calibration frame's units; NaN when missing.
    pub xyz: [f64; 3],
    /// The least trustworthy provenance of the 2D samples it was reconstructed from (or of the
    /// 3D file's value); `Missing` when there is no value.
    pub provenance: Provenance,
    /// Bit k set when camera k contributed.
    pub cameras: u64,
    /// DLTdv's residual in pixels: sqrt(SSE / (2n - 3)); NaN when not reconstructed from 2D.
    pub residual: f64,
}

impl Sample3 {
    /// No value: NaN position and residual, no cameras.
    pub const MISSING: Sample3 = Sample3 {
        xyz: [f64::NAN; 3],
        provenance: Provenance::Missing,
        cameras: 0,
        residual: f64::NAN,
    };

    /// How many cameras contributed (0 when not reconstructed from 2D here).
    pub fn n_cameras(&self) -> u32 {
        self.cameras.count_ones()
    }

    /// True unless the sample is `Missing`.
    pub fn is_present(&self) -> bool {
        self.provenance != Provenance::Missing
    }
}

/// 3D tracks: point x frame, in the calibration frame. Indices are 0-based; indexing out of range
/// panics.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks3d {
    /// The capture's point names, in file order; point index p names `point_names[p]`.
    pub point_names: Vec<String>,
    /// Number of frames.
    pub n_frames: usize,
    /// Frames per second, when known (DLTdv files do not carry it).
    pub fps: Option<f64>,
    /// The unit of every position (and interval); metres unless the caller sets it.
    pub units: LengthUnit,
    samples: Vec<Sample3>,
    /// Half-widths of the 95% intervals per axis, in `units`, when computed; laid out point-major
    /// like the samples (read them with `ci`).
    pub ci: Option<Vec<[f64; 3]>>,
}

impl Tracks3d {
    /// Every sample missing, units metres, no fps and no intervals.
    pub fn new(point_names: Vec<String>, n_frames: usize) -> Self {
        let n = point_names.len() * n_frames;
        Tracks3d {
            point_names,
            n_frames,
            fps: None,
            units: LengthUnit::M,
            samples: vec![Sample3::MISSING; n],
            ci: None,
        }
    }

    /// From samples laid out point-major (`[point][frame]`), units metres, no fps and no intervals.
    /// Err when there are not `point_names.len() * n_frames` samples.
    pub fn from_samples(
        point_names: Vec<String>,
        n_frames: usize,
        samples: Vec<Sample3>,
    ) -> crate::Result<Self> {
        if samples.len() != point_names.len() * n_frames {
            return Err(crate::Error::invalid(format!(
                "{} samples for {} points x {n_frames} frames",
                samples.len(),
                point_names.len()
            )));
        }
        Ok(Tracks3d {
            point_names,
            n_frames,
            fps: None,
            units: LengthUnit::M,
            samples,
            ci: None,
        })
    }

    /// Number of points (`point_names.len()`).
    pub fn n_points(&self) -> usize {
        self.point_names.len()
    }

    /// The sample of a point in a frame (present or not: see `Sample3::is_present`).
    pub fn get(&self, point: usize, frame: usize) -> &Sample3 {
        &self.samples[point * self.n_frames + frame]
    }

    /// Replaces the sample of a point in a frame, as given: nothing is checked.
    pub fn set(&mut self, point: usize, frame: usize, s: Sample3) {
        self.samples[point * self.n_frames + frame] = s;
    }

    /// One point's samples over all frames.
    pub fn series(&self, point: usize) -> &[Sample3] {
        &self.samples[point * self.n_frames..(point + 1) * self.n_frames]
    }

    /// Every point's samples over all frames, mutable, in point order.
    pub fn series_mut(&mut self) -> impl Iterator<Item = &mut [Sample3]> {
        self.samples.chunks_mut(self.n_frames.max(1))
    }

    /// The 95% interval half-widths (x, y, z, in `units`) of a point in a frame; None when no
    /// intervals were computed, NaN components where the sample has none.
    pub fn ci(&self, point: usize, frame: usize) -> Option<[f64; 3]> {
        self.ci.as_ref().map(|c| c[point * self.n_frames + frame])
    }

    /// Counts of samples by provenance.
    pub fn counts(&self) -> ProvenanceCounts {
        ProvenanceCounts::of(self.samples.iter().map(|s| s.provenance))
    }

    /// The same tracks in `to` units: positions and intervals scaled, residuals (pixels) kept.
    pub fn in_units(mut self, to: LengthUnit) -> Self {
        let k = self.units.metres_per_unit() / to.metres_per_unit();
        for s in &mut self.samples {
            s.xyz = s.xyz.map(|v| v * k);
        }
        for c in self.ci.iter_mut().flatten() {
            *c = c.map(|v| v * k);
        }
        self.units = to;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measured_tracks_are_the_tracks_set_sample_by_sample() {
        // More series than one task takes, NaN and infinite halves among them.
        let (names, n_cams, n_frames) =
            ((0..70).map(|p| format!("p{p}")).collect::<Vec<_>>(), 3, 9);
        let value = |k: usize, f: usize| match (k + f) % 7 {
            0 => [f64::NAN, 1.0],
            1 => [2.0, f64::INFINITY],
            _ => [k as f64, f as f64 + 0.5],
        };
        let fast = Tracks2d::measured(names.clone(), n_cams, n_frames, value);
        let mut slow = Tracks2d::new(names, n_cams, n_frames);
        for p in 0..slow.n_points() {
            for c in 0..n_cams {
                for f in 0..n_frames {
                    slow.set(p, c, f, value(p * n_cams + c, f), Provenance::Measured);
                }
            }
        }
        // NaN != NaN, so compare the bits.
        let bits = |t: &Tracks2d| -> Vec<[u64; 2]> {
            t.uv.iter()
                .map(|v| [v[0].to_bits(), v[1].to_bits()])
                .collect()
        };
        assert_eq!(bits(&fast), bits(&slow));
        assert_eq!(fast.provenance, slow.provenance);
    }
}
