//! wingfit-export: outputs for graphics tools (glTF, USD, BVH, overlay images). It depends on
//! wingfit-core and never the other way round. The exporters arrive with the export issue; until
//! then this crate only fixes the seam.

pub use wingfit_core as core;
