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

/// Runs of consecutive frames that share a key, as (first, last, key) in frame order: how the
/// exports' extras say which frames were measured, fitted or mirrored without a value a frame.
pub fn frame_runs<K: PartialEq>(
    frames: impl IntoIterator<Item = (usize, K)>,
) -> Vec<(usize, usize, K)> {
    let mut runs: Vec<(usize, usize, K)> = Vec::new();
    for (f, key) in frames {
        match runs.last_mut() {
            Some(r) if r.2 == key && r.1 + 1 == f => r.1 = f,
            _ => runs.push((f, f, key)),
        }
    }
    runs
}
