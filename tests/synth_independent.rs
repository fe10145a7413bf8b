//! `wingfit synth --generator independent`: the capture files of the bird made without the fit's
//! model, in a wind tunnel and travelling, and `--wind-tunnel` refused for the study bird.

mod common;

use common::{BLACKBIRD, files_in, read_csv, run, stderr};

#[test]
fn independent_wind_tunnel_synth_writes_the_capture() {
    let dir = tempfile::tempdir().unwrap();
    common::synth(
        dir.path(),
        &[
            "--generator",
            "independent",
            "--wind-tunnel",
            "--no-footage",
            "--seed",
            "2",
        ],
    );
    let d = dir.path();
    assert_eq!(
        files_in(d),
        [
            "cal_dltCoefs.csv",
            "calib_cam1.csv",
            "calib_cam2.csv",
            "calib_object.csv",
            "capture.json",
            "manifest.json",
            "session.toml",
            "trial_xypts.csv",
            "truth_feathers.csv",
            "truth_joints.csv",
            "truth_kinematics.csv",
            "truth_xyzpts.csv"
        ]
    );
    let session = std::fs::read_to_string(d.join("session.toml")).unwrap();
    assert!(
        session.contains("\n[body]\nforward = \"+x\"\n"),
        "{session}"
    );
    assert!(session.contains("--generator independent"), "{session}");
    assert!(
        !session.contains("hip") && !session.contains("footage"),
        "{session}"
    );

    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("capture.json")).unwrap()).unwrap();
    assert_eq!(meta["generator"], "wingfit synth --generator independent");
    assert_eq!(meta["wind_tunnel"], true);
    let markers = meta["drawn"]["markers"].as_array().unwrap();
    for l in ["shoulder", "elbow", "wrist", "manus"] {
        let m = markers.iter().find(|m| m["landmark"] == l).unwrap();
        let dist = m["distance_m"].as_f64().unwrap();
        assert!((0.001..=0.005).contains(&dist), "{l}: {dist}");
        assert_eq!(m["offset_m"].as_array().unwrap().len(), 3);
    }
    assert_eq!(meta["drawn"]["feathers"].as_array().unwrap().len(), 18);
    assert!(meta["drawn"]["drift_m"].is_array());

    // The default independent take: 150 frames, no hip among the digitised points.
    let (h, xy) = read_csv(&d.join("trial_xypts.csv"));
    assert_eq!(xy.len(), 150);
    assert!(h.iter().any(|c| c.starts_with("shoulder")));
    assert!(
        !h.iter()
            .any(|c| c.starts_with("hip") || c.starts_with("ankle"))
    );
    let (_, joints) = read_csv(&d.join("truth_joints.csv"));
    assert_eq!(joints.len(), 150);
    // Station keeping: the shoulder moves millimetres over the take.
    let span = (2..5)
        .map(|k| {
            let v: Vec<f64> = joints.iter().map(|r| r[k]).collect();
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
        })
        .fold(0.0, f64::max);
    assert!(span < 0.010, "the shoulder spans {span} m");
    let (hk, kin) = read_csv(&d.join("truth_kinematics.csv"));
    let e = hk.iter().position(|c| c == "elbow_deg").unwrap();
    assert!(kin.iter().all(|r| r[e] > 100.0 && r[e] <= 165.0 + 1e-6));
}

#[test]
fn independent_travelling_synth_takes_frames_and_frequency_and_renders_footage() {
    let dir = tempfile::tempdir().unwrap();
    common::synth(
        dir.path(),
        &[
            "--generator",
            "independent",
            "--frames",
            "4",
            "--frequency",
            "17",
        ],
    );
    let d = dir.path();
    let session = std::fs::read_to_string(d.join("session.toml")).unwrap();
    assert!(!session.contains("[body]"), "{session}");
    assert!(session.contains("hip = \"hip\""), "{session}");
    assert!(session.contains("footage = \"footage/side/%05d.png\""));
    let files = files_in(d);
    for cam in ["side", "rear"] {
        for f in 0..4 {
            let name = format!("footage/{cam}/{f:05}.png");
            assert!(files.contains(&name), "{name} missing: {files:?}");
        }
    }
    let (_, joints) = read_csv(&d.join("truth_joints.csv"));
    assert_eq!(joints.len(), 4);
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("capture.json")).unwrap()).unwrap();
    assert_eq!(meta["wind_tunnel"], false);
    assert!(meta["drawn"].get("drift_m").is_none());
}

#[test]
fn wind_tunnel_with_the_study_generator_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cap");
    let o = run(&[
        "synth",
        "--rig",
        BLACKBIRD,
        "--out",
        out.to_str().unwrap(),
        "--wind-tunnel",
        "--no-footage",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--wind-tunnel") && e.contains("--generator independent"),
        "{e}"
    );
    assert!(!out.exists(), "a refused synth wrote {:?}", files_in(&out));
}
