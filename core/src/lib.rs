//! wingfit-core: the capture model and every computation of wingfit.
//!
//! Conventions, everywhere in this crate:
//! - lengths are in the calibration frame's units (`capture::LengthUnit`, metres by default);
//! - image coordinates are pixels in each camera's `capture::ImageConvention` (origin corner and the
//!   coordinate of the first pixel centre), which the DLT coefficients were made in;
//! - frames are 0-based indices (row k of a DLTdv file is frame k); the frame rate is a field.
//!
//! The surface follows the data: `capture` (cameras, tracks, gap filling, reconstruction),
//! `wing` (rig, markers, solvers, the fit), `formats` (one module per file format), `synth`
//! (synthetic captures), `session` and `pipeline` (a session file, and running it),
//! `uncertainty` (the whole-fit bootstrap of a run), with
//! `progress` and `info` beside them. `capture` and `wing` keep their files private and re-export
//! what callers use. The entry points are also here at the root: `Session::load(path)?.run(..)`
//! (see `Session::run`) fits a session and writes nothing; `fit` fits markers to a `Rig`.
//!
//! This file owns the module list, the root re-exports and `V3`, and no computation; the crate
//! never depends on wingfit-export or the binary, which build on it.

// Numerical loops here follow published algorithms index by index; iterator rewrites obscure them.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

mod band;
pub mod capture;
mod error;
pub mod formats;
pub mod info;
pub mod pipeline;
pub mod progress;
pub mod session;
pub mod synth;
pub mod uncertainty;
pub mod wing;

pub use error::{Error, Result};
pub use pipeline::{Run, RunOptions};
pub use session::Session;
pub use wing::{FitOptions, FitResult, Rig, fit};

/// Positions and directions, metres unless a name says otherwise.
pub type V3 = nalgebra::Vector3<f64>;
