//! 2D and 3D marker tracks with per-sample provenance. A sample says whether it was measured, filled
//! by a spline, replaced by a smoothed value, or is missing; 3D samples also say which cameras saw
//! them and their DLT residual. Nothing downstream may drop these flags.

use serde::{Deserialize, Serialize};

/// Where a sample's value came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Provenance {
    Missing,
    /// As digitised (or reconstructed from digitised 2D points only).
    Measured,
    /// A measured sample replaced by its smoothing-spline value, on request.
    Smoothed,
    /// Not measured: estimated by a spline across a gap.
    Filled,
}

impl Provenance {
    pub fn as_str(self) -> &'static str {
        match self {
            Provenance::Missing => "missing",
            Provenance::Measured => "measured",
            Provenance::Smoothed => "smoothed",
            Provenance::Filled => "filled",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "missing" => Some(Provenance::Missing),
            "measured" => Some(Provenance::Measured),
            "smoothed" => Some(Provenance::Smoothed),
            "filled" => Some(Provenance::Filled),
            _ => None,
        }
    }

    /// The provenance of a value computed from several inputs: the least trustworthy input wins.
    pub fn combine(self, other: Provenance) -> Provenance {
        self.max(other)
    }
}

/// Length unit of a calibration frame and of everything reconstructed in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    #[default]
    M,
    Cm,
    Mm,
}

impl LengthUnit {
    pub fn metres_per_unit(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Cm => 0.01,
            LengthUnit::Mm => 0.001,
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "m" => Some(LengthUnit::M),
            "cm" => Some(LengthUnit::Cm),
            "mm" => Some(LengthUnit::Mm),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            LengthUnit::M => "m",
            LengthUnit::Cm => "cm",
            LengthUnit::Mm => "mm",
        }
    }
}

/// 2D tracks: point x camera x frame, in each camera's image convention (pixels).
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks2d {
    pub point_names: Vec<String>,
    pub n_cameras: usize,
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

    /// One camera's view of one point over all frames.
    pub fn series(&self, point: usize, camera: usize) -> (&[[f64; 2]], &[Provenance]) {
        let a = self.index(point, camera, 0);
        let b = a + self.n_frames;
        (&self.uv[a..b], &self.provenance[a..b])
    }

    /// Every (point, camera) series, mutable, for work that treats series independently.
    pub fn series_mut(&mut self) -> impl Iterator<Item = (&mut [[f64; 2]], &mut [Provenance])> {
        let n = self.n_frames.max(1);
        self.uv.chunks_mut(n).zip(self.provenance.chunks_mut(n))
    }

    /// Counts of samples by provenance.
    pub fn counts(&self) -> ProvenanceCounts {
        ProvenanceCounts::of(self.provenance.iter().copied())
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ProvenanceCounts {
    pub measured: usize,
    pub smoothed: usize,
    pub filled: usize,
    pub missing: usize,
}

impl ProvenanceCounts {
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
    pub provenance: Provenance,
    /// Bit k set when camera k contributed.
    pub cameras: u64,
    /// DLTdv's residual in pixels: sqrt(SSE / (2n - 3)); NaN when not reconstructed from 2D.
    pub residual: f64,
}

impl Sample3 {
    pub const MISSING: Sample3 = Sample3 {
        xyz: [f64::NAN; 3],
        provenance: Provenance::Missing,
        cameras: 0,
        residual: f64::NAN,
    };

    pub fn n_cameras(&self) -> u32 {
        self.cameras.count_ones()
    }

    pub fn is_present(&self) -> bool {
        self.provenance != Provenance::Missing
    }
}

/// 3D tracks: point x frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks3d {
    pub point_names: Vec<String>,
    pub n_frames: usize,
    pub fps: Option<f64>,
    pub units: LengthUnit,
    samples: Vec<Sample3>,
    /// Half-widths of the 95% intervals per axis, when computed.
    pub ci: Option<Vec<[f64; 3]>>,
}

impl Tracks3d {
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

    /// From samples laid out point-major ([point][frame]).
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

    pub fn n_points(&self) -> usize {
        self.point_names.len()
    }

    pub fn get(&self, point: usize, frame: usize) -> &Sample3 {
        &self.samples[point * self.n_frames + frame]
    }

    pub fn set(&mut self, point: usize, frame: usize, s: Sample3) {
        self.samples[point * self.n_frames + frame] = s;
    }

    /// One point's samples over all frames.
    pub fn series(&self, point: usize) -> &[Sample3] {
        &self.samples[point * self.n_frames..(point + 1) * self.n_frames]
    }

    pub fn series_mut(&mut self) -> impl Iterator<Item = &mut [Sample3]> {
        self.samples.chunks_mut(self.n_frames.max(1))
    }

    pub fn ci(&self, point: usize, frame: usize) -> Option<[f64; 3]> {
        self.ci.as_ref().map(|c| c[point * self.n_frames + frame])
    }

    pub fn counts(&self) -> ProvenanceCounts {
        ProvenanceCounts::of(self.samples.iter().map(|s| s.provenance))
    }
}
