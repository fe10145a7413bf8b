//! The capture: cameras and their DLT calibration (`camera`, `calibrate`, `decompose`, `lens`),
//! 2D and 3D tracks with per-sample provenance (`tracks`), smoothing splines and gap filling
//! (`spline`, `gapfill`), and DLT reconstruction with residuals and intervals (`reconstruct`).
//! It knows nothing of wings: `wing` builds on it, never the reverse.

pub mod calibrate;
pub mod camera;
pub mod decompose;
pub mod gapfill;
pub mod lens;
pub mod reconstruct;
pub mod spline;
pub mod tracks;
