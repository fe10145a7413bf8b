//! Joint status from joints.csv to the exports: a fit directory written with the core writers,
//! some of whose joints were carried across a gap or not placed, read back and exported.

use std::path::Path;

use wingfit_core::V3;
use wingfit_core::capture::Provenance;
use wingfit_core::formats::fit_dir;
use wingfit_core::wing::Markers;
use wingfit_core::wing::{BodyFrame, FramePose, JointStatus};
use wingfit_export::interchange::clip::{self, ClipOptions};
use wingfit_export::interchange::{gltf, usd};
use wingfit_export::scene::fitdir::FitDir;
use wingfit_export::scene::skeleton::{self, Axes};

mod common;

use common::{natural, rig, rig_path};

const N: usize = 30;

/// Frames 5-7: the elbow carried; 10-12: nothing placed; 15-16: the manus tip not placed.
fn status(f: usize) -> [JointStatus; 4] {
    use JointStatus::*;
    match f {
        5..=7 => [Fitted, Carried, Fitted, Fitted],
        10..=12 => [Unfitted; 4],
        15..=16 => [Fitted, Fitted, Fitted, Unfitted],
        _ => [Fitted; 4],
    }
}

fn write_fit(dir: &Path, side: &str) {
    let rig = rig();
    let (pose, _) = natural(&rig);
    let frames: Vec<FramePose> = (0..N)
        .map(|f| {
            let st = status(f);
            let shift = V3::new(0.001 * f as f64, 0.0, 0.0);
            FramePose {
                pose: (st[0] != JointStatus::Unfitted).then(|| wingfit_core::wing::Pose {
                    shoulder: pose.shoulder + shift,
                    elbow: pose.elbow + shift,
                    wrist: pose.wrist + shift,
                    manus_tip: pose.manus_tip + shift,
                }),
                status: st,
                ..Default::default()
            }
        })
        .collect();
    let mut markers = Markers::new(N);
    markers.insert(
        "wrist",
        frames.iter().map(|f| f.pose.map(|p| p.wrist)).collect(),
        vec![Provenance::Measured; N],
    );
    let write = |name: &str, f: &dyn Fn(&mut Vec<u8>) -> std::io::Result<()>| {
        let mut buf = Vec::new();
        f(&mut buf).expect("render");
        std::fs::write(dir.join(name), buf).expect("write");
    };
    write("joints.csv", &|w| fit_dir::write_joints(w, 500.0, &frames));
    // A body flying along +x under the shoulder, as the poses do.
    let body = BodyFrame::from_line(
        "shoulder",
        pose.shoulder,
        V3::new(0.5, 0.0, 0.0),
        V3::new(0.0, 0.0, 1.0),
        500.0,
    );
    write("body.csv", &|w| fit_dir::write_body(w, 500.0, N, &body));
    write("feathers.csv", &|w| {
        fit_dir::write_feathers(w, 500.0, &rig, &vec![None; N])
    });
    write("markers.csv", &|w| {
        fit_dir::write_markers(w, 500.0, &markers)
    });
    std::fs::copy(rig_path(), dir.join("rig.toml")).expect("rig copy");
    // With the meshes it names, as `wingfit run` copies them.
    let rig_dir = rig_path().parent().expect("the rig's folder").to_owned();
    for f in common::rig().meshes.files() {
        std::fs::create_dir_all(dir.join(f).parent().expect("a folder")).expect("mesh folder");
        std::fs::copy(rig_dir.join(f), dir.join(f)).expect("mesh copy");
    }
    std::fs::write(
        dir.join("report.json"),
        format!(
            r#"{{"fps": 500.0, "solver": "analytic", "side": {side}, "wingbeats": {{"cycles": []}}}}"#
        ),
    )
    .expect("report");
}

fn runs(k: usize) -> Vec<serde_json::Value> {
    let mut out: Vec<(usize, usize, &str)> = Vec::new();
    for f in 0..N {
        let s = status(f)[k].as_str();
        match out.last_mut() {
            Some(r) if r.2 == s => r.1 = f,
            _ => out.push((f, f, s)),
        }
    }
    out.iter()
        .map(|r| serde_json::json!([r.0, r.1, r.2]))
        .collect()
}

#[test]
fn joint_status_reaches_the_glb_and_the_usda() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_fit(dir.path(), "\"right\"");
    let fit = FitDir::read(dir.path()).expect("fit dir");
    assert_eq!(fit.joint_status, (0..N).map(status).collect::<Vec<_>>());
    // Frames without a shoulder, elbow and wrist are not posed; a missing manus tip is held.
    for f in 0..N {
        assert_eq!(
            fit.joints[f].is_some(),
            !(10..=12).contains(&f),
            "frame {f}"
        );
    }

    let sk = skeleton::build(&fit, Axes::YUp).expect("skeleton");
    let glb = gltf::to_glb(&fit, &sk, &ClipOptions::default()).expect("glb");
    let len = u32::from_le_bytes(glb[12..16].try_into().expect("chunk length")) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + len]).expect("glb JSON");
    let extras = &doc["scenes"][0]["extras"];
    for (k, name) in wingfit_core::wing::JOINTS.iter().enumerate() {
        assert_eq!(
            extras["joint_status"][name].as_array().expect("runs"),
            &runs(k),
            "{name}"
        );
    }
    assert_eq!(
        extras["joint_status"]["elbow"],
        serde_json::json!([
            [0, 4, "fitted"],
            [5, 7, "carried"],
            [8, 9, "fitted"],
            [10, 12, "unfitted"],
            [13, 29, "fitted"]
        ])
    );

    // No keyframe where the shoulder, elbow and wrist were not placed; carried frames are keyed.
    for c in clip::channels(&sk, &[], fit.fps, &ClipOptions::default()) {
        let keyed: Vec<usize> = c
            .times
            .iter()
            .map(|t| (t * fit.fps).round() as usize)
            .collect();
        if keyed.len() > 1 {
            let want: Vec<usize> = (0..N).filter(|f| !(10..=12).contains(f)).collect();
            assert_eq!(keyed, want, "{:?}", c.target);
        }
    }

    let usda = usd::to_usda(&fit, &sk).expect("usda");
    let elbow = "dictionary elbow = {\n                        int[] first = [0, 5, 8, 10, 13]\n                        int[] last = [4, 7, 9, 12, 29]\n                        string[] status = [\"fitted\", \"carried\", \"fitted\", \"unfitted\", \"fitted\"]";
    assert!(usda.contains(elbow), "{}", &usda[..usda.len().min(3000)]);
    assert!(usda.contains("dictionary manus_tip = {"));
}

#[test]
fn an_unknown_side_is_an_error_naming_report_json() {
    for side in ["\"up\"", "3", "null"] {
        let dir = tempfile::tempdir().expect("temp dir");
        write_fit(dir.path(), side);
        let e = FitDir::read(dir.path())
            .err()
            .unwrap_or_else(|| panic!("side {side} was accepted"))
            .to_string();
        assert!(
            e.contains("report.json") && e.contains("side") && e.contains("\"right\" or \"left\""),
            "{e}"
        );
    }
}
