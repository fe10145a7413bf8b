//! wingfit-export: outputs for graphics tools. It reads a fit directory (`wingfit run --out DIR`),
//! turns the fitted joints and feathers into an animated skeleton, and writes it as glTF, USD or
//! BVH; it also draws the fit over a camera's footage. It depends on wingfit-core, never the reverse.
//! Three module trees: `scene` (the animated wing), `interchange` (3D formats) and `raster` (2D
//! drawing); interchange and raster each read the scene and never each other.

pub mod interchange;
pub mod raster;
pub mod scene;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Core(#[from] wingfit_core::Error),
    #[error("{path}: {message}")]
    Input {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("{0}")]
    Invalid(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
