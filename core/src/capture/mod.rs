//! The capture: cameras and their DLT calibration (`camera`, `calibrate`, `decompose`, `lens`),
//! 2D and 3D tracks with per-sample provenance (`tracks`), smoothing splines and gap filling
//! (`spline`, `gapfill`), and DLT reconstruction with residuals and intervals (`reconstruct`).
//! It knows nothing of wings: `wing` builds on it, never the reverse.
//! Outside it, its files import only `error`, `progress`, `band` and, for `lens`, the profile
//! reader of `formats`: never `session` or `wing`. A session's cameras are `session::cameras`'.
//!
//! Its files are private: their types and functions are re-exported here, so a caller writes
//! `wingfit_core::capture::{Camera, Tracks2d, reconstruct}`.

pub(crate) mod calibrate;
pub(crate) mod camera;
pub(crate) mod decompose;
pub(crate) mod gapfill;
pub(crate) mod lens;
pub(crate) mod reconstruct;
pub(crate) mod spline;
pub(crate) mod tracks;

pub use calibrate::{CameraCalibration, MIN_POINTS, PointDiagnostic, calibrate_camera};
pub use camera::{Camera, Distortion, Dlt, ImageConvention, Origin, PixelCenter};
pub use decompose::{
    BlenderCamera, CameraReport, Decomposition, UsdCamera, blender_camera, camera_report,
    decompose, pinhole_error, to_corner_top_left, usd_camera, view_points,
};
pub use gapfill::{FillOptions, SeriesReport, fill_gaps};
pub use lens::apply_profile;
pub use reconstruct::{
    CiOptions, IMAGE_TOLERANCE_PX, OffsetRows, Offsets, OutsideImage, apply_offsets, bootstrap_ci,
    noise, outside_images, reconstruct, triangulate,
};
pub use spline::{Degree, SmoothingSpline, auto_smoothing};
pub use tracks::{LengthUnit, Provenance, ProvenanceCounts, Sample3, Tracks2d, Tracks3d};
