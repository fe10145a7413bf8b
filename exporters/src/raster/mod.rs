//! 2D drawing: a camera's view of the wing (`view`: DLT projection, lens, image conventions),
//! footage read and synthetic footage rendered (`footage`), and the overlays and masks drawn over
//! it (`overlay`). It reads the `scene`; it writes no 3D format.
//! It never imports `interchange` (exporters/tests/module_trees.rs checks), and it returns pixels
//! and encoded frames: the binary writes them.

pub mod footage;
pub mod overlay;
pub mod view;
