//! 3D interchange: the animated skeleton and its meshes as glTF (`gltf`, with `clip` for
//! resampling, keyframe reduction and loops), USD (`usd`) and BVH (`bvh`), each with the camera
//! and axis conventions of its format. It reads the `scene`; it draws no images.
//! It never imports `raster` (exporters/tests/module_trees.rs checks), and each format returns
//! bytes or text for the binary to write.

pub mod bvh;
pub mod channel;
pub mod clip;
pub mod gltf;
pub mod mocap;
pub mod reduce;
pub mod usd;
