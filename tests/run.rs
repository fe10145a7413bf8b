//! `wingfit run`: the whole pipeline from a session file, on the bundled sample and on the real
//! starling capture, and its errors for bad sessions.

mod common;

use wingfit_core::V3;

use std::path::Path;

use common::{data, files_in, read_csv, run, stderr};

fn sample_session() -> &'static str {
    concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sample/session.toml")
}

#[test]
fn run_on_the_sample_writes_a_documented_fit_directory() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("fit");
    let o = run(&[
        "run",
        sample_session(),
        "--out",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        files_in(&dir),
        [
            "body.csv",
            "cameras.json",
            "feathers.csv",
            "frozen.csv",
            "joints.csv",
            "kinematics.csv",
            "manifest.json",
            "marker_residuals.csv",
            "markers.csv",
            "mesh.csv",
            "meshes/red_winged_blackbird_body.obj",
            "report.html",
            "report.json",
            "residuals.csv",
            "rig.toml",
            "wing.glb",
            "wing.usda"
        ]
    );
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["fitted_frames"], 100);
    assert_eq!(report["solver"], "lsq");
    let speed = report["body"]["speed_m_s"].as_f64().unwrap();
    let descent = report["body"]["descent_deg"].as_f64().unwrap();
    assert!(
        (speed - 4.4).abs() < 0.05 && (descent - 13.0).abs() < 0.5,
        "{speed} m/s at {descent} deg"
    );
    let f = report["wingbeats"]["frequency_hz"].as_f64().unwrap();
    assert!(
        (f - 13.0).abs() < 0.6,
        "wingbeat {f} Hz, the sample flaps at 13"
    );
    for b in report["bones"]["bones"].as_array().unwrap() {
        assert!(b["sd_m"].as_f64().unwrap() > 0.0 && b["length_m"].as_f64().unwrap() > 0.02);
    }
    // Filled fractions reach the report.
    assert!(
        report["markers"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m["filled_fraction"].as_f64().unwrap() > 0.0)
    );

    let s = Path::new(sample_session()).parent().unwrap();
    let (h, joints) = read_csv(&dir.join("joints.csv"));
    let (ht, truth) = read_csv(&s.join("truth_joints.csv"));
    assert_eq!(h, ht);
    assert_eq!(
        h[..5],
        ["frame", "time", "shoulder_x", "shoulder_y", "shoulder_z"]
    );
    let mut se = 0.0;
    for (a, b) in joints.iter().zip(&truth) {
        for k in 2..14 {
            se += (a[k] - b[k]).powi(2);
        }
    }
    let rms = (se / (joints.len() * 4) as f64).sqrt();
    assert!(rms < 0.002, "joints {rms} m RMS from the truth");
    let (hk, _) = read_csv(&dir.join("kinematics.csv"));
    assert_eq!(
        hk,
        [
            "frame",
            "time",
            "humerus_elevation_deg",
            "humerus_protraction_deg",
            "elbow_deg",
            "wrist_deg"
        ]
    );
    let (hf, feathers) = read_csv(&dir.join("feathers.csv"));
    assert_eq!(hf.len(), 2 + 18 * 3);
    assert!(feathers.iter().all(|r| r.iter().all(|v| v.is_finite())));
    // The marker mesh has all eight of its markers in the sample: an area every frame they exist.
    let (_, mesh) = read_csv(&dir.join("mesh.csv"));
    let areas: Vec<f64> = mesh
        .iter()
        .map(|r| r[2])
        .filter(|a| a.is_finite())
        .collect();
    assert!(
        areas.len() > 80 && areas.iter().all(|a| *a > 5e-4 && *a < 5e-2),
        "{areas:?}"
    );
    // Frozen: relative to the moving body, the shoulder barely moves.
    let (hz, frozen) = read_csv(&dir.join("frozen.csv"));
    let k = hz.iter().position(|h| h == "shoulder_forward").unwrap();
    let xs: Vec<f64> = frozen
        .iter()
        .map(|r| r[k])
        .filter(|v| v.is_finite())
        .collect();
    let spread =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        spread < 0.01,
        "the frozen shoulder moves {spread} m forward and back"
    );
    let markers = std::fs::read_to_string(dir.join("markers.csv")).unwrap();
    assert!(markers.contains(",filled") || markers.contains(",smoothed"));
}

/// The starling's session: its four arm markers on the right wing, as the data's SOURCES.md
/// says, and `body`, where the wind tunnel's forward axis goes (SOURCES.md: -y, which the arm's
/// own reading agrees with: `facing`).
fn starling_session(d: &Path, dir: &Path, body: &str) -> std::path::PathBuf {
    let session = format!(
        "fps = 250.0\nunits = \"m\"\nup = \"+z\"\nrig = \"{}\"\n[capture]\ndlt = \"{}\"\nxypts = \"{}\"\nmax_gap = 10\n[markers]\npt1 = \"wrist\"\npt2 = \"elbow\"\npt3 = \"shoulder\"\npt4 = \"manus\"\n{body}",
        common::BLACKBIRD,
        d.join("calib_02_dltCoefs.csv").display(),
        d.join("r07_xypts.csv").display()
    );
    let sp = dir.join("session.toml");
    std::fs::write(&sp, session).unwrap();
    sp
}

#[test]
fn run_fits_the_real_starling_wing() {
    let Some(d) = data("starling-windtunnel") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let sp = starling_session(&d, dir.path(), "[body]\nforward = \"-y\"\n");
    let out = dir.path().join("fit");
    let o = run(&[
        "run",
        sp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(!text.contains("null") && !text.contains("NaN"), "{text}");
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    // Every frame with the shoulder, elbow and wrist markers (measured or filled) is fitted; the
    // manus is not needed.
    let (h, markers) = read_csv(&out.join("markers.csv"));
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let arm: Vec<usize> = (0..markers.len())
        .filter(|&f| {
            ["shoulder", "elbow", "wrist"]
                .iter()
                .all(|l| markers[f][col(&format!("{l}_x"))].is_finite())
        })
        .collect();
    let (jh, joints) = read_csv(&out.join("joints.csv"));
    let fitted: Vec<usize> = (0..joints.len())
        .filter(|&f| joints[f][2].is_finite())
        .collect();
    println!(
        "starling: {} frames with the arm's markers, {} fitted",
        arm.len(),
        fitted.len()
    );
    assert!(arm.len() >= 300);
    assert_eq!(fitted, arm);
    assert_eq!(r["fitted_frames"].as_u64().unwrap() as usize, arm.len());
    // The fitted markers (joint plus estimated offset) against the measured ones.
    for m in r["marker_residuals"].as_array().unwrap() {
        let l = m["landmark"].as_str().unwrap();
        let fitted = m["measured"]["rms_m"].as_f64();
        let joint = m["joint_to_marker"]["rms_m"].as_f64().unwrap();
        println!("starling {l}: fitted marker {fitted:?} m RMS, joint {joint} m RMS from it");
        if l != "shoulder" {
            assert!(fitted.unwrap() <= 0.004, "{l}: {fitted:?}");
        }
        // The joints themselves sit several millimetres off these skin markers (measured 3.2 to
        // 6.2 mm RMS): the fit says so rather than pinning them there. The shoulder's estimated
        // offset is a constant 7.5 mm, deeper than the 6 mm (the shoulder marker rides
        // on the skin over the joint); it is bounded here, not claimed.
        let bound = if l == "shoulder" { 0.008 } else { 0.007 };
        assert!(joint <= bound, "{l}: joint {joint} m from its marker");
    }
    // The bone statistics are DLTdv's own marker distances (computed here from r07_xyzpts.csv,
    // which wingfit did not make), over every frame both markers are measured: a 2D gap filled in
    // a third camera must not turn a point two cameras measured into a filled one.
    let dltdv = read_csv(&d.join("r07_xyzpts.csv")).1;
    let marker_median = |a: usize, b: usize| {
        let mut v: Vec<f64> = dltdv
            .iter()
            .map(|row| {
                let p = |k: usize| V3::new(row[3 * k], row[3 * k + 1], row[3 * k + 2]);
                (p(a) - p(b)).norm()
            })
            .filter(|d| d.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v.len())
    };
    // pt3 shoulder, pt2 elbow, pt1 wrist.
    for (k, (a, b)) in [(0, (2, 1)), (1, (1, 0))] {
        let (want, n) = marker_median(a, b);
        let bone = &r["bones"]["bones"][k];
        let got = bone["median_m"].as_f64().unwrap();
        println!(
            "starling bone {k}: marker median {:.2} mm over {} frames, DLTdv's {:.2} mm over {n}",
            got * 1e3,
            bone["frames"],
            want * 1e3
        );
        assert!((got - want).abs() < 2e-4, "{got} against DLTdv's {want}");
        assert!(bone["frames"].as_u64().unwrap() as usize + 5 >= n);
    }
    // The lengths used stay near those marker distances: lsq's own estimate of the humerus (33.3
    // mm against 29.2) is refused, and the take fitted with the marker lengths.
    let median = |k: usize| r["bones"]["bones"][k]["median_m"].as_f64().unwrap();
    let used = |k: usize| r["lengths_m"][k].as_f64().unwrap();
    for (k, bound) in [(0, 0.1), (1, 0.1)] {
        let off = (used(k) - median(k)).abs() / median(k);
        println!(
            "starling bone {k}: {:.1} mm, marker median {:.1} mm",
            used(k) * 1e3,
            median(k) * 1e3
        );
        assert!(
            off <= bound,
            "bone {k}: {:.1}% off the marker median",
            off * 100.0
        );
    }
    // The elbow or wrist at a joint limit (the blackbird rig's elbow 30-180, wrist 40-180): the
    // starling's own markers fold below 31 degrees in 43 of 302 frames, so some are.
    let (kh, kin) = read_csv(&out.join("kinematics.csv"));
    let (e, w) = (
        kh.iter().position(|c| c == "elbow_deg").unwrap(),
        kh.iter().position(|c| c == "wrist_deg").unwrap(),
    );
    let at_limit = kin
        .iter()
        .filter(|row| row[e].is_finite())
        .filter(|row| {
            row[e] < 31.0
                || row[e] > 179.0
                || (row[w].is_finite() && (row[w] < 41.0 || row[w] > 179.0))
        })
        .count();
    println!(
        "starling: {at_limit} of {} fitted frames at a joint limit",
        fitted.len()
    );
    // Measured: 15 of 323.
    assert!((at_limit as f64) < 0.05 * fitted.len() as f64);
    let f = r["wingbeats"]["frequency_hz"].as_f64().unwrap();
    assert!((17.5..=18.5).contains(&f), "wingbeat {f} Hz");
    // A wind tunnel: the forward axis is the session's, and no flight speed is claimed.
    assert_eq!(r["body"]["forward_source"], "session");
    // Frame 93's elbow was clicked on the shoulder in all three cameras (0.5 mm from it, in
    // DLTdv's own r07_xyzpts.csv too): the one sample left out, and said so.
    let outliers: Vec<(String, u64)> = r["outliers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            (
                o["landmark"].as_str().unwrap().to_owned(),
                o["frame"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(outliers, [("elbow".to_owned(), 93)]);
    assert!(
        r["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("elbow in frame 93"))
    );
    assert_eq!(r["body"]["travels"], false);
    assert!(r["body"].get("speed_m_s").is_none());
    // The arm reads the session's axes: it flaps about a fore-aft axis near y, its elbow behind
    // the shoulder-wrist line along -y in every frame, its wrist on the bird's right.
    let facing = &r["body"]["facing"];
    println!("starling: the arm reads {facing}");
    assert_eq!(facing["nearest_axis"], "-y");
    assert_eq!(facing["side"], "right");
    assert!(facing["elbow_behind"].as_f64().unwrap() > 0.95);
    assert!(
        !text.contains("the arm says") && !text.contains("the wrist is on"),
        "{text}"
    );
    // The humerus is held back along the body (measured median protraction -70 degrees): its
    // markers point so, and the arm's Z fold (humerus back, forearm forward, hand back) is a
    // bird's; a humerus-based check of the axes called it a wrong forward axis.
    let prot = kh
        .iter()
        .position(|c| c == "humerus_protraction_deg")
        .unwrap();
    let mut p: Vec<f64> = kin
        .iter()
        .map(|r| r[prot])
        .filter(|v| v.is_finite())
        .collect();
    p.sort_by(f64::total_cmp);
    println!(
        "starling: median humerus protraction {:.1} deg",
        p[p.len() / 2]
    );
    // No frame's arm plane turns over: its normal between consecutive frames.
    let p = |f: usize, k: usize| {
        V3::new(
            joints[f][2 + 3 * k],
            joints[f][3 + 3 * k],
            joints[f][4 + 3 * k],
        )
    };
    let normal = |f: usize| (p(f, 1) - p(f, 0)).cross(&(p(f, 2) - p(f, 1))).normalize();
    let worst = fitted
        .windows(2)
        .filter(|w| w[1] == w[0] + 1)
        .map(|w| {
            normal(w[0])
                .dot(&normal(w[1]))
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        })
        .fold(0.0, f64::max);
    println!("starling: the arm plane turns at most {worst:.1} deg between frames");
    assert!(worst < 90.0, "a roll flip of {worst:.1} deg");
    assert_eq!(jh.len(), 18, "joints.csv carries a status per joint");
    // No feather tip is marked: the blackbird rig's feathers are scaled with the starling's
    // longer arm (a blackbird's 81 mm longest primary on a starling's wing was a bug; a starling's
    // is 104-116 mm), and the report says so.
    let lengths: Vec<f64> = r["lengths_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let ratio = lengths.iter().sum::<f64>() / (0.02567 + 0.02710 + 0.02703);
    let feathers = r["feather_lengths"].as_array().unwrap();
    let longest = feathers
        .iter()
        .map(|f| f["used_m"].as_f64().unwrap())
        .fold(0.0, f64::max);
    println!(
        "starling: feathers x{ratio:.3} with the arm, longest {:.1} mm",
        longest * 1e3
    );
    for f in feathers {
        let (rig, used) = (f["rig_m"].as_f64().unwrap(), f["used_m"].as_f64().unwrap());
        assert!((used - rig * ratio).abs() < 1e-9, "{f}");
    }
    assert!(ratio > 1.1, "{ratio}");
    assert!(text.contains("scaled with the arm"), "{text}");
    full_bird_of_a_right_wing(&out, dir.path(), feathers);
}

/// The starling's fitted wing is its right: the full bird's mirrored wing is the left one,
/// flagged, and the midline (from the rig's shoulder offset: the capture has no hip marker) lies
/// to the shoulder's left.
fn full_bird_of_a_right_wing(fit: &Path, dir: &Path, feathers: &[serde_json::Value]) {
    let glb = dir.join("bird.glb");
    let o = run(&[
        "export",
        fit.to_str().unwrap(),
        "--bilateral",
        "mirror",
        "--out",
        glb.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&glb).unwrap();
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&bytes[20..20 + len]).unwrap();
    let node = |name: &str| {
        doc["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["name"] == name)
            .unwrap_or_else(|| panic!("no node {name}"))
            .clone()
    };
    assert!(node("humerus.R")["extras"].get("estimated").is_none());
    assert_eq!(node("humerus.L")["extras"]["estimated"], "mirrored");
    assert_eq!(node("p9.L")["extras"]["estimated"], "mirrored");
    assert_eq!(node("tail")["extras"]["estimated"], "drawn");
    // The exports draw each feather as long as the fit made it, on both wings.
    for f in feathers {
        let used = f["used_m"].as_f64().unwrap();
        for side in ["L", "R"] {
            let n = node(&format!("{}.{side}", f["feather"].as_str().unwrap()));
            let drawn = n["extras"]["length_m"].as_f64().unwrap();
            assert!((drawn - used).abs() < 1e-12, "{n} against {used}");
        }
    }
    let bird = &doc["scenes"][0]["extras"]["full_bird"];
    assert_eq!(bird["midline_from"], "rig shoulder_from_hip");
    let midline = bird["midline_left_m"].as_f64().unwrap();
    println!(
        "starling full bird: midline {:.1} mm along the body's left axis from the reference",
        midline * 1e3
    );
    assert!((0.005..0.03).contains(&midline), "{midline}");
}

#[test]
fn axes_the_arm_contradicts_are_warned_about() {
    let Some(d) = data("starling-windtunnel") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // The span taken for the direction of flight (this suite's own session once), the bird
    // turned round, and the right wing fitted as a left one.
    for (body, mirror, expect) in [
        ("+x", false, "set [body] forward = \"-y\""),
        ("+y", false, "set [body] forward = \"-y\""),
        (
            "-y",
            true,
            "the wrist is on the bird's right in most frames, but the wing is fitted as its left",
        ),
    ] {
        let sp = starling_session(&d, dir.path(), &format!("[body]\nforward = \"{body}\"\n"));
        if mirror {
            let text = std::fs::read_to_string(&sp).unwrap();
            std::fs::write(&sp, format!("mirror = true\n{text}")).unwrap();
        }
        let out = dir.path().join(format!("fit{body}{mirror}"));
        let o = run(&["run", sp.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains(expect), "{body} {mirror}: {text}");
    }
}

#[test]
fn a_wind_tunnel_without_a_forward_axis_takes_the_arms() {
    let Some(d) = data("starling-windtunnel") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let sp = starling_session(&d, dir.path(), "");
    let out = dir.path().join("fit");
    let o = run(&["run", sp.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("does not travel"), "{text}");
    assert!(
        text.contains("the forward axis is read from the arm"),
        "{text}"
    );
    assert!(text.contains("set [body] forward = \"-y\""), "{text}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["body"]["forward_source"], "arm");
    // Within the arm's own reading of -y (measured 19 degrees off it).
    let f = &r["body"]["forward"];
    assert!(-f[1].as_f64().unwrap() > 30f64.to_radians().cos(), "{f}");
}

fn run_fails(session: &str, expect: &[&str]) {
    let sample = Path::new(sample_session()).parent().unwrap();
    common::run_fails_on(
        &session.replace("SAMPLE", &sample.display().to_string()),
        expect,
    );
}

const GOOD: &str = "fps = 500.0\nunits = \"m\"\nup = \"+z\"\nrig = \"SAMPLE/../../rigs/red_winged_blackbird.toml\"\n[capture]\ndlt = \"SAMPLE/cal_dltCoefs.csv\"\nxypts = \"SAMPLE/trial_xypts.csv\"\n[markers]\n";

#[test]
fn unknown_keys_and_landmarks_give_the_line() {
    let full = format!(
        "{GOOD}wrist = \"wrist\"\nmanus = \"manus\"\nelbow = \"elbow\"\nshoulder = \"shoulder\"\n"
    );
    run_fails(
        &full.replace("up = \"+z\"", "up = \"+z\"\nspeed = 3"),
        &["bad_session.toml", "line 4", "unknown field `speed`"],
    );
    run_fails(
        &full.replace("elbow = \"elbow\"", "elbow = \"elbo\""),
        &[
            "bad_session.toml",
            "line 11",
            "markers.elbow",
            "declares no landmark `elbo`",
        ],
    );
    run_fails(
        &full.replace("up = \"+z\"", "up = \"z\""),
        &["bad_session.toml", "line 3", "+z"],
    );
}

#[test]
fn a_bad_forward_axis_gives_the_line() {
    let full = format!(
        "{GOOD}wrist = \"wrist\"\nmanus = \"manus\"\nelbow = \"elbow\"\nshoulder = \"shoulder\"\n"
    );
    for (body, expect) in [
        ("forward = \"sideways\"", "`sideways`: use +x"),
        ("forward = [0.0, 0.0, 2.0]", "cannot be the up axis"),
        ("forward = [0, 0, 0]", "non-zero length"),
        ("forward = [1.0, \"a\", 0.0]", "is not a number"),
        ("forward = 3", "use +x"),
    ] {
        run_fails(
            &format!("{full}[body]\n{body}\n"),
            &["bad_session.toml", "line 14", "body.forward", expect],
        );
    }
}

#[test]
fn a_rig_marker_on_an_unknown_bone_gives_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let rig = std::fs::read_to_string(common::BLACKBIRD).unwrap();
    let bad = rig.replacen("on = \"humerus\"", "on = \"wing\"", 1);
    assert_ne!(bad, rig);
    let line = bad.lines().position(|l| l == "on = \"wing\"").unwrap();
    // The error names the [[markers]] table the line is in.
    let table = bad
        .lines()
        .take(line)
        .collect::<Vec<_>>()
        .iter()
        .rposition(|l| *l == "[[markers]]")
        .unwrap()
        + 1;
    let rp = dir.path().join("bad_rig.toml");
    std::fs::write(&rp, bad).unwrap();
    let out = dir.path().join("fit");
    let o = run(&[
        "run",
        sample_session(),
        "--rig",
        rp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for e in [
        "bad_rig.toml",
        &format!("line {table}"),
        "`wing` is not a bone",
    ] {
        assert!(err.contains(e), "`{e}` not in: {err}");
    }
    assert!(!out.exists(), "a fit directory was left behind");
}

#[test]
fn missing_landmarks_are_named_with_what_would_do() {
    let only_tips = format!("{GOOD}p9_tip = \"p9_tip\"\np4_tip = \"p4_tip\"\nhip = \"hip\"\n");
    run_fails(
        &only_tips,
        &[
            "lacks landmarks",
            "`wrist`",
            "`elbow` or `s2_tip`",
            "It has: hip, p4_tip, p9_tip",
        ],
    );
    let wrong_point = format!("{GOOD}pt99 = \"wrist\"\n");
    run_fails(&wrong_point, &["pt99", "the capture has only"]);
}

fn joints_rms(fit: &Path, truth: &Path) -> f64 {
    let (_, joints) = read_csv(&fit.join("joints.csv"));
    let (_, truth) = read_csv(&truth.join("truth_joints.csv"));
    // Frames the markers did not allow (a gap at the very start is never extrapolated) are NaN.
    let fitted: Vec<_> = joints
        .iter()
        .zip(&truth)
        .filter(|(a, _)| a[2].is_finite())
        .collect();
    assert!(
        fitted.len() >= 90,
        "{} of {} frames fitted",
        fitted.len(),
        joints.len()
    );
    let se: f64 = fitted
        .iter()
        .map(|(a, b)| (2..14).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>())
        .sum();
    (se / (fitted.len() * 4) as f64).sqrt()
}

#[test]
fn the_lsq_solver_and_a_mirrored_wing_run_from_the_command_line() {
    let out = tempfile::tempdir().unwrap();
    let fit = out.path().join("lsq");
    let o = run(&[
        "run",
        sample_session(),
        "--solver",
        "lsq",
        "--out",
        fit.to_str().unwrap(),
        "--progress",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rms = joints_rms(&fit, Path::new(sample_session()).parent().unwrap());
    assert!(rms < 0.001, "lsq joints {rms} m RMS");
    // The add-on's status bar follows the run through the fit and the writing, not only the
    // capture: each task ends at done == total, in the order the run does them.
    let finished: Vec<String> = stderr(&o)
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["done"] == v["total"])
        .filter_map(|v| v["task"].as_str().map(str::to_owned))
        .collect();
    let at = |task: &str| {
        finished
            .iter()
            .position(|t| t == task)
            .unwrap_or_else(|| panic!("no finished `{task}` in {finished:?}"))
    };
    assert!(at("reconstructing") < at("fitting (least squares)"));
    assert!(at("fitting (least squares)") < at("feathers and angles"));
    assert!(at("feathers and angles") < at("writing outputs"));
    let fit = out.path().join("analytic");
    let o = run(&[
        "run",
        sample_session(),
        "--solver",
        "analytic",
        "--out",
        fit.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["solver"], "analytic");
    let rms = joints_rms(&fit, Path::new(sample_session()).parent().unwrap());
    assert!(rms < 0.002, "analytic joints {rms} m RMS");

    let left = out.path().join("left");
    common::synth(&left, &["--side", "mirrored", "--seed", "7"]);
    let session = std::fs::read_to_string(left.join("session.toml")).unwrap();
    assert!(session.contains("mirror = true"));
    let fit = left.join("fit");
    let o = run(&[
        "run",
        left.join("session.toml").to_str().unwrap(),
        "--solver",
        "lsq",
        "--out",
        fit.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rms = joints_rms(&fit, &left);
    assert!(rms < 0.001, "mirrored lsq joints {rms} m RMS");
}

#[test]
fn export_refuses_an_incomplete_fit_directory() {
    let out = tempfile::tempdir().unwrap();
    let fit = out.path().join("fit");
    let o = run(&["run", sample_session(), "--out", fit.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fit.join("wing.glb").is_file());
    std::fs::remove_file(fit.join("feathers.csv")).unwrap();
    let glb = out.path().join("again.glb");
    // The export's exit code and message.
    let export = || {
        let o = run(&[
            "export",
            fit.to_str().unwrap(),
            "--format",
            "glb",
            "--out",
            glb.to_str().unwrap(),
        ]);
        (o.status.code(), stderr(&o))
    };
    let (code, err) = export();
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("manifest.json") && err.contains("feathers.csv") && err.contains("rerun"),
        "{err}"
    );
    assert!(!glb.exists());
    // Resealed without the file, the reader itself names what is missing.
    common::reseal(&fit);
    let (code, err) = export();
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("not a complete fit directory") && err.contains("feathers.csv"),
        "{err}"
    );
    // Without a manifest, it is not taken for a whole fit.
    std::fs::remove_file(fit.join("manifest.json")).unwrap();
    let (code, err) = export();
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no manifest.json"), "{err}");
    assert!(!glb.exists());
}

/// A copy of the sample session whose rig names OBJ meshes, in a fresh folder.
fn session_with_meshes(dir: &Path, obj: Option<&str>) -> std::path::PathBuf {
    let rig_src = std::fs::read_to_string(common::BLACKBIRD).unwrap();
    let body = "[meshes]\nbody = \"meshes/red_winged_blackbird_body.obj\"";
    assert!(
        rig_src.contains(body),
        "the shipped rig's [meshes] table moved"
    );
    let rigs = dir.join("rigs");
    std::fs::create_dir_all(rigs.join("meshes")).unwrap();
    std::fs::write(
        rigs.join("wing.toml"),
        // The rig's own body mesh is left out (the body is then an ellipsoid).
        rig_src.replace(body, "[meshes]\nfeather = \"meshes/vane.obj\""),
    )
    .unwrap();
    if let Some(text) = obj {
        std::fs::write(rigs.join("meshes/vane.obj"), text).unwrap();
    }
    let wing = rigs.join("wing.toml");
    edited_sample(dir, |text| {
        text.lines()
            .map(|l| {
                if l.starts_with("rig = ") {
                    format!("rig = \"{}\"", wing.display())
                } else {
                    l.to_owned()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    })
}

const VANE: &str = "# a feather vane, in units of the feather's length along +Y\nv -0.01 0 0\nv 0.01 0 0\nv 0.05 1 0\nv -0.05 0.9 0\nf 1 2 3\nf 1 3 4\n";

#[test]
fn rig_obj_meshes_reach_the_exports_and_bad_ones_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let session = session_with_meshes(dir.path(), Some(VANE));
    let fit = dir.path().join("fit");
    let o = run(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        fit.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        fit.join("meshes/vane.obj").is_file(),
        "the fit directory carries the rig's meshes"
    );
    // 3 bone rods of 8 vertices and 18 vanes of 4.
    let glb = std::fs::read(fit.join("wing.glb")).unwrap();
    let jlen = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + jlen]).unwrap();
    let count = |mesh: usize| {
        let pos = doc["meshes"][mesh]["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .unwrap() as usize;
        doc["accessors"][pos]["count"].as_u64().unwrap()
    };
    assert_eq!(doc["meshes"][0]["name"], "wing bones");
    assert_eq!((count(0), count(1)), (3 * 8, 18 * 4));

    // A malformed OBJ in the fit directory: a clear error naming it, and no file written.
    std::fs::write(fit.join("meshes/vane.obj"), "v 0 0 0\nf 1 2 3\nf x y z\n").unwrap();
    common::reseal(&fit);
    let out = dir.path().join("again.glb");
    let o = run(&[
        "export",
        fit.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("vane.obj") && err.contains("OBJ"), "{err}");
    assert!(!out.exists());

    // A rig whose mesh is missing stops the run before anything is written.
    let dir2 = tempfile::tempdir().unwrap();
    let session = session_with_meshes(dir2.path(), None);
    let fit = dir2.path().join("fit");
    let o = run(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        fit.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("vane.obj"), "{err}");
    assert!(!fit.exists());
}

/// The sample's session with its paths made absolute, written into `dir` after `edit`.
fn edited_sample(dir: &Path, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let sample = Path::new(sample_session()).parent().unwrap();
    let text = std::fs::read_to_string(sample_session()).unwrap();
    let mut text = text
        .replace(
            "\"../../rigs",
            &format!("\"{}/../../rigs", sample.display()),
        )
        .replace("\"footage/", &format!("\"{}/footage/", sample.display()));
    for f in [
        "cal_dltCoefs.csv",
        "trial_xypts.csv",
        "calib_object.csv",
        "calib_cam1.csv",
        "calib_cam2.csv",
    ] {
        text = text.replace(
            &format!("\"{f}\""),
            &format!("\"{}/{f}\"", sample.display()),
        );
    }
    let p = dir.join("session.toml");
    std::fs::write(&p, edit(text)).unwrap();
    p
}

#[test]
fn a_duplicate_marker_mapping_or_camera_name_and_an_absurd_rate_give_the_line() {
    let full = format!(
        "{GOOD}wrist = \"wrist\"\nmanus = \"manus\"\nelbow = \"elbow\"\nshoulder = \"shoulder\"\n"
    );
    run_fails(
        &format!("{full}pt9 = \"elbow\"\n"),
        &[
            "bad_session.toml",
            "line 13",
            "markers.pt9",
            "already the landmark of `elbow`",
        ],
    );
    // A dorsal twin is not a duplicate.
    let dir = tempfile::tempdir().unwrap();
    let twin = edited_sample(dir.path(), |t| {
        t.replace(
            "hip = \"hip\"",
            "hip = \"hip\"\np9_tip_again = \"p9_tip_dorsal\"",
        )
    });
    let o = run(&[
        "run",
        twin.to_str().unwrap(),
        "--out",
        dir.path().join("fit").to_str().unwrap(),
    ]);
    assert!(
        !stderr(&o).contains("already the landmark"),
        "{}",
        stderr(&o)
    );
    run_fails(
        &full.replace("fps = 500.0", "fps = 1e300"),
        &["bad_session.toml", "line 1", "at most 1,000,000"],
    );
    let cams = format!(
        "{full}[[camera]]\nname = \"side\"\nimage_size = [1280, 1024]\n[[camera]]\nname = \"side\"\nimage_size = [1280, 1024]\n"
    );
    run_fails(
        &cams,
        &[
            "bad_session.toml",
            "line 16",
            "camera[1].name",
            "another camera",
        ],
    );
}

#[test]
fn a_rerun_leaves_no_file_of_the_earlier_run_it_did_not_write() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fit");
    let o = run(&["run", sample_session(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("cameras.json").is_file());
    // The same capture without its [[camera]] tables: the earlier cameras.json must go.
    let no_cams = edited_sample(dir.path(), |t| {
        t[..t.find("[[camera]]").unwrap()].to_owned()
    });
    let o = run(&[
        "run",
        no_cams.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !out.join("cameras.json").exists(),
        "a stale cameras.json stayed"
    );
}

#[test]
fn lengths_in_the_wrong_units_are_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let cm = edited_sample(dir.path(), |t| t.replace("units = \"m\"", "units = \"cm\""));
    let o = run(&[
        "run",
        cm.to_str().unwrap(),
        "--out",
        dir.path().join("fit").to_str().unwrap(),
    ]);
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    assert!(text.contains("1/100 times the rig's"), "{text}");
}

#[test]
fn a_second_writer_is_refused_and_a_dead_ones_claim_taken_over() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fit");
    let lock = dir.path().join(".fit.wingfit-lock");
    // A live writer: this test's own process.
    std::fs::write(&lock, format!("{}\n", std::process::id())).unwrap();
    let o = run(&["run", sample_session(), "--out", out.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("process {}", std::process::id())),
        "{err}"
    );
    assert!(!out.exists() && lock.exists());
    // A writer that is gone: its claim is stale, and the run goes ahead and releases its own.
    let mut gone = std::process::Command::new("true").spawn().unwrap();
    let pid = gone.id();
    gone.wait().unwrap();
    std::fs::write(&lock, format!("{pid}\n")).unwrap();
    let o = run(&["run", sample_session(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("report.json").is_file() && !lock.exists());
}
