//! wingfit-export: outputs for graphics tools. It reads a fit directory (`wingfit run --out DIR`),
//! turns the fitted joints and feathers into an animated skeleton, and writes it as glTF, USD or
//! BVH; it also draws the fit over a camera's footage. It depends on wingfit-core, never the reverse.
//! Three module trees: `scene` (the animated wing), `interchange` (3D formats) and `raster` (2D
//! drawing); interchange and raster each read the scene and never each other.
//! Exports and drawings come back as bytes, text or pixels, or (a long take's USDA) are written to
//! a writer the binary gives: the crate opens no file, the binary does.

#![warn(missing_docs)]

pub mod interchange;
pub mod raster;
pub mod report;
pub mod scene;

/// Why an export or an overlay failed; its message is what the command prints.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An error of wingfit-core's, reading or checking a fit directory's files.
    #[error(transparent)]
    Core(#[from] wingfit_core::Error),
    /// A file given to the exporters is missing, unreadable or not what it should be.
    #[error("{path}: {message}")]
    Input {
        /// The file (or directory) at fault.
        path: std::path::PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A request the data cannot satisfy (nothing was fitted, a frame has no footage, an output
    /// could not be encoded): the message says which.
    #[error("{0}")]
    Invalid(String),
}

/// wingfit-export's result: `Error` unless another error type is named.
pub type Result<T, E = Error> = std::result::Result<T, E>;
