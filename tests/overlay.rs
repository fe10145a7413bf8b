//! `wingfit overlay` and the cameras' lenses, end to end: over footage, on transparent EXR frames,
//! reconstruction through a per-camera lens profile, and the bad input the overlay refuses.

mod common;

use std::path::{Path, PathBuf};

use common::{files_in, run, stderr};
use wingfit_core::capture::Distortion;
use wingfit_core::formats::dltdv::{self, HeaderStyle};

fn ok(o: std::process::Output) {
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A short synthetic capture with footage, and its fit.
fn capture(dir: &Path, frames: usize) -> (PathBuf, PathBuf) {
    let cap = dir.join("cap");
    let fit = dir.join("fit");
    common::synth(&cap, &["--frames", &frames.to_string()]);
    let session = cap.join("session.toml");
    ok(run(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        fit.to_str().unwrap(),
    ]));
    (session, fit)
}

fn overlay(session: &Path, fit: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "overlay",
        session.to_str().unwrap(),
        "--fit",
        fit.to_str().unwrap(),
        "--camera",
        "side",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    run(&args)
}

#[test]
fn the_overlay_draws_over_the_footage() {
    let dir = tempfile::tempdir().unwrap();
    let (session, fit) = capture(dir.path(), 20);
    let out = dir.path().join("ov");
    ok(overlay(&session, &fit, &out, &["--frames", "5..9"]));
    let frames: Vec<String> = (5..=9).map(|f| format!("side_{f:05}.png")).collect();
    let mut listed = frames.clone();
    listed.insert(0, "manifest.json".to_owned());
    assert_eq!(files_in(&out), listed);
    // The manifest lists every frame, and a rerun over fewer frames leaves none of the earlier.
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(frames.iter().all(|f| manifest.contains(f)), "{manifest}");
    ok(overlay(&session, &fit, &out, &["--frames", "6..7"]));
    assert_eq!(
        files_in(&out),
        ["manifest.json", "side_00006.png", "side_00007.png"]
    );
    ok(overlay(&session, &fit, &out, &["--frames", "5..9"]));
    let drawn = image::open(out.join("side_00007.png")).unwrap().to_rgb8();
    let footage = image::open(dir.path().join("cap/footage/side/00007.png"))
        .unwrap()
        .to_luma8();
    // Away from the wing the footage shows through untouched; on it something was drawn.
    assert_eq!(drawn.get_pixel(5, 5).0, [footage.get_pixel(5, 5).0[0]; 3]);
    let changed = drawn
        .enumerate_pixels()
        .filter(|(x, y, p)| p.0 != [footage.get_pixel(*x, *y).0[0]; 3])
        .count();
    assert!(changed > 200, "only {changed} pixels were drawn on");
}

#[test]
fn transparent_exr_frames_carry_premultiplied_alpha() {
    use exr::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    let (session, fit) = capture(dir.path(), 12);
    let out = dir.path().join("ov");
    ok(overlay(
        &session,
        &fit,
        &out,
        &["--frames", "6..6", "--format", "exr", "--no-footage"],
    ));
    let img = read_first_rgba_layer_from_file(
        out.join("side_00006.exr"),
        |res, _| (res.width(), vec![[0f32; 4]; res.width() * res.height()]),
        |(w, px): &mut (usize, Vec<[f32; 4]>),
         pos: Vec2<usize>,
         (r, g, b, a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = [r, g, b, a];
        },
    )
    .unwrap();
    let px = &img.layer_data.channel_data.pixels.1;
    let alpha: Vec<f32> = px.iter().map(|p| p[3]).collect();
    let premultiplied = px.iter().all(|p| p[..3].iter().all(|&c| c <= p[3] + 1e-3));
    assert_eq!(alpha.len(), 1280 * 1024);
    assert_eq!(alpha[0], 0.0, "the corner is transparent");
    assert!(alpha.iter().filter(|&&a| a > 0.0).count() > 200);
    assert!(premultiplied, "colour exceeds alpha somewhere");
}

#[test]
fn a_lens_profile_per_camera_undistorts_before_reconstruction() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    common::synth(&cap, &["--frames", "40", "--noise", "0", "--no-footage"]);
    // The side camera's lens bends its image: k1 = -0.4 about a centre well away from the bird,
    // so that the bird's image moves by pixels.
    let lens = Distortion {
        fx: 1700.0,
        fy: 1700.0,
        cx: 300.0,
        cy: 300.0,
        k1: -0.4,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };
    let xy = cap.join("trial_xypts.csv");
    let orig = std::fs::read(&xy).unwrap();
    let mut t = wingfit_core::formats::read_2d(&xy).unwrap();
    let mut moved = 0.0f64;
    for p in 0..t.n_points() {
        for f in 0..t.n_frames {
            if let Some(uv) = t.get(p, 0, f) {
                let d = lens.distort(uv);
                moved = moved.max((d[0] - uv[0]).hypot(d[1] - uv[1]));
                let prov = t.provenance(p, 0, f);
                t.set(p, 0, f, d, prov);
            }
        }
    }
    eprintln!("the lens moves points by up to {moved:.1} px");
    assert!(moved > 3.0, "the lens moves points by {moved} px at most");
    let mut buf = Vec::new();
    dltdv::write_xypts(&mut buf, &t, HeaderStyle::Named).unwrap();
    std::fs::write(&xy, buf).unwrap();
    std::fs::write(
        cap.join("side_profile.txt"),
        "1 1700 1280 1024 300 300 1 -0.4 0 0 0 0\n",
    )
    .unwrap();
    let plain = std::fs::read_to_string(cap.join("session.toml")).unwrap();
    let with_lens = side_lens(&plain, "profile", "side_profile.txt");
    let truth = dltdv::read_xyzpts(&cap.join("truth_xyzpts.csv"), None).unwrap();
    let worst = |session: &str, name: &str| {
        let s = cap.join(name);
        std::fs::write(&s, session).unwrap();
        let out = dir.path().join(name.replace(".toml", ""));
        ok(run(&[
            "run",
            s.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]));
        let m = wingfit_core::formats::fit_dir::read_markers(&out.join("markers.csv")).unwrap();
        let mut worst = 0.0f64;
        for (k, name) in truth.point_names.iter().enumerate() {
            for f in 0..truth.n_frames {
                let s = truth.get(k, f);
                if let (Some(p), Provenance::Measured | Provenance::Smoothed) =
                    (m.get(name, f), m.provenance(name, f))
                {
                    worst = worst.max((p - nalgebra_v3(s.xyz)).norm());
                }
            }
        }
        worst
    };
    let with = worst(&with_lens, "with_lens.toml");
    // The same lens as anipose writes it (OpenCV's convention, which the session's is).
    std::fs::write(
        cap.join("calibration.toml"),
        "[cam_0]\nname = \"side\"\nsize = [1280, 1024]\nmatrix = [[1700.0, 0.0, 300.0], [0.0, 1700.0, 300.0], [0.0, 0.0, 1.0]]\ndistortions = [-0.4, 0.0, 0.0, 0.0, 0.0]\nrotation = [0.0, 0.0, 0.0]\ntranslation = [0.0, 0.0, 0.0]\n\n[metadata]\nadjusted = false\n",
    )
    .unwrap();
    let anipose = worst(
        &side_lens(&plain, "calibration", "calibration.toml"),
        "anipose.toml",
    );
    assert!(
        (anipose - with).abs() < 1e-9,
        "anipose {anipose}, profile {with}"
    );
    let without = worst(&plain, "without.toml");
    // The same capture never distorted: what the session's smoothing alone leaves.
    std::fs::write(&xy, &orig).unwrap();
    let reference = worst(&plain, "reference.toml");
    assert!(
        with < reference + 1e-4,
        "through the profile {with} m off, undistorted {reference} m"
    );
    assert!(
        without > 10.0 * with,
        "without it {without} m, with it {with} m"
    );
}

use wingfit_core::capture::Provenance;

/// A session whose `side` camera table gains a lens (`profile` or `calibration`).
fn side_lens(session: &str, key: &str, file: &str) -> String {
    let s = session.replacen(
        "name = \"side\"\n",
        &format!("name = \"side\"\n{key} = \"{file}\"\n"),
        1,
    );
    assert_ne!(s, session, "no side camera table");
    s
}

fn nalgebra_v3(x: [f64; 3]) -> wingfit_core::V3 {
    wingfit_core::V3::from(x)
}

/// A copy of the synthetic capture whose footage has been tampered with, and the overlay's failure.
fn overlay_fails(tamper: impl FnOnce(&Path), expect: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (session, fit) = capture(dir.path(), 10);
    tamper(&dir.path().join("cap"));
    let out = dir.path().join("ov");
    let o = overlay(&session, &fit, &out, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for e in expect {
        assert!(err.contains(e), "`{e}` not in: {err}");
    }
    assert!(files_in(&out).is_empty(), "outputs were left behind");
}

#[test]
fn a_missing_footage_frame_is_named() {
    overlay_fails(
        |cap| std::fs::remove_file(cap.join("footage/side/00007.png")).unwrap(),
        &[
            "capture frame 7",
            "footage/side/00007.png",
            "does not exist",
        ],
    );
}

#[test]
fn a_footage_frame_of_the_wrong_size_is_named() {
    overlay_fails(
        |cap| {
            image::GrayImage::new(640, 512)
                .save(cap.join("footage/side/00003.png"))
                .unwrap()
        },
        &["footage/side/00003.png", "640x512", "1280x1024"],
    );
}

#[test]
fn a_profile_with_the_wrong_column_count_is_named() {
    overlay_fails(
        |cap| {
            std::fs::write(
                cap.join("side_profile.txt"),
                "1 1700 1280 1024 640 512 1 -0.4 0 0 0\n",
            )
            .unwrap();
            let s = std::fs::read_to_string(cap.join("session.toml")).unwrap();
            std::fs::write(
                cap.join("session.toml"),
                side_lens(&s, "profile", "side_profile.txt"),
            )
            .unwrap();
        },
        &["side_profile.txt", "line 1", "11 columns"],
    );
}

#[test]
fn the_captures_profile_reaches_the_cameras_and_may_not_double_a_lens() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    common::synth(&cap, &["--frames", "10", "--no-footage"]);
    std::fs::write(
        cap.join("cams_profile.txt"),
        "2 1900 1280 1024 640 512 1 -0.1 0 0 0 0\n",
    )
    .unwrap();
    let plain = std::fs::read_to_string(cap.join("session.toml")).unwrap();
    let s = plain.replacen(
        "smooth = 0.5\n",
        "smooth = 0.5\nprofile = \"cams_profile.txt\"\n",
        1,
    );
    std::fs::write(cap.join("session.toml"), &s).unwrap();
    let session = cap.join("session.toml");
    let o = run(&["cameras", session.to_str().unwrap(), "--json"]);
    ok(o.clone());
    let cams: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        cams[0]["lens"].is_null(),
        "camera 1 has no line in the profile"
    );
    assert_eq!(cams[1]["lens"]["k1"], -0.1);
    // A camera given a lens twice is refused, naming the profile.
    std::fs::write(
        cap.join("session.toml"),
        s.replacen(
            "name = \"rear\"\n",
            "name = \"rear\"\nprofile = \"cams_profile.txt\"\n",
            1,
        ),
    )
    .unwrap();
    let o = run(&["cameras", session.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("cams_profile.txt") && err.contains("already has a lens"),
        "{err}"
    );
}
