//! wingfit-core: the capture model and every computation of wingfit.
//!
//! Conventions, everywhere in this crate:
//! - lengths are in the calibration frame's units (`tracks::LengthUnit`, metres by default);
//! - image coordinates are pixels in each camera's `camera::ImageConvention` (origin corner and the
//!   coordinate of the first pixel centre), which the DLT coefficients were made in;
//! - frames are 0-based indices (row k of a DLTdv file is frame k); the frame rate is a field.

// Numerical loops here follow published algorithms index by index; iterator rewrites obscure them.
#![allow(clippy::needless_range_loop)]

pub mod band;
pub mod capture;
pub mod error;
pub mod formats;
pub mod info;
pub mod pipeline;
pub mod progress;
pub mod session;
pub mod synth;
pub mod wing;

pub use error::{Error, Result};

/// Positions and directions, metres unless a name says otherwise.
pub type V3 = nalgebra::Vector3<f64>;
