//! The animated wing both kinds of output draw from: a fit directory read back (`fitdir`), the
//! skeleton posed per frame (`skeleton`), the full bird's other wing and tail (`bird`), the rig's meshes (`mesh`), their materials (`look`), the meshes bound rigidly to
//! the skeleton (`rigid`) and the wing's surface (`surface`). It writes no file format and draws
//! nothing.
//! It imports neither `interchange` nor `raster`, which build on it
//! (exporters/tests/module_trees.rs checks).

pub mod bird;
pub mod fitdir;
pub mod look;
pub mod mesh;
pub mod rigid;
pub mod skeleton;
pub mod surface;
