//! What the exporters' tests share: the rig, and a right wing in its natural pose.

// Each test file compiles its own copy and uses only part of it.
#![allow(dead_code)]

use std::path::Path;

use wingfit_core::V3;
use wingfit_core::wing::Pose;
use wingfit_core::wing::Rig;
use wingfit_core::wing::insertion;

pub fn rig_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../rigs/red_winged_blackbird.toml")
}

pub fn rig() -> Rig {
    Rig::load(&rig_path()).expect("rig")
}

/// A right wing in body axes (forward, left, up) relative to the shoulder, in its natural pose:
/// out to the side, the elbow bent so that the forearm reaches forward, the manus swept back, the
/// feathers trailing in the arm's plane.
pub fn natural(rig: &Rig) -> (Pose, Vec<V3>) {
    let pose = Pose {
        shoulder: V3::zeros(),
        elbow: V3::new(0.005, -0.024, 0.0),
        wrist: V3::new(0.025, -0.042, 0.0),
        manus_tip: V3::new(0.012, -0.067, 0.002),
    };
    let tips = rig
        .feathers
        .iter()
        .map(|fe| {
            let ins = insertion(&pose, fe.bone, fe.at);
            ins + V3::new(-0.9, -0.3, 0.0).normalize() * fe.length
        })
        .collect();
    (pose, tips)
}
