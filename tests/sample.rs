//! The bundled sample capture, end to end: it is what `wingfit synth` makes, and reconstructing it
//! recovers the ground truth, with filled samples flagged all the way to the outputs.

mod common;

use std::path::Path;

use common::{read_csv, run, stderr};

fn sample() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sample"))
}

#[test]
fn the_bundled_sample_is_what_synth_makes() {
    let dir = tempfile::tempdir().unwrap();
    common::synth(dir.path(), &["--seed", "1"]);
    for f in common::files_in(sample()) {
        // The session names the rig relative to where it was written; the rest must match.
        if f == "session.toml" {
            continue;
        }
        let a = std::fs::read(sample().join(&f)).unwrap();
        let b = std::fs::read(dir.path().join(&f)).unwrap_or_default();
        assert!(
            a == b,
            "examples/sample/{f} differs from `wingfit synth --seed 1`"
        );
    }
}

#[test]
fn reconstructing_the_sample_recovers_the_truth_and_flags_fills() {
    let out = tempfile::tempdir().unwrap();
    let prefix = format!("{}/s_", out.path().display());
    let s = sample();
    let o = run(&[
        "reconstruct",
        "--dlt",
        s.join("cal_dltCoefs.csv").to_str().unwrap(),
        "--xypts",
        s.join("trial_xypts.csv").to_str().unwrap(),
        "--fill-gaps",
        "30",
        "--fps",
        "500",
        "--ci",
        "--json",
        "--progress",
        "json",
        "--out",
        &prefix,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["cameras"], 2);
    assert_eq!(summary["fps"], 500.0);
    // Progress came as JSON lines on stderr, ending at done == total.
    let lines: Vec<serde_json::Value> = stderr(&o)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON progress line"))
        .collect();
    assert!(
        lines
            .iter()
            .any(|l| l["task"] == "bootstrap 95% intervals" && l["done"] == l["total"])
    );

    let (_, truth) = read_csv(&s.join("truth_xyzpts.csv"));
    let (_, xyz) = read_csv(&out.path().join("s_xyzpts.csv"));
    let prov = std::fs::read_to_string(out.path().join("s_provenance.csv")).unwrap();
    let prov: Vec<Vec<String>> = prov
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    let (mut measured, mut filled) = (Vec::new(), Vec::new());
    let n_points = truth[0].len() / 3;
    for f in 0..truth.len() {
        for p in 0..n_points {
            let e: f64 = (0..3)
                .map(|k| (xyz[f][3 * p + k] - truth[f][3 * p + k]).powi(2))
                .sum::<f64>()
                .sqrt();
            match prov[f][2 * p].as_str() {
                "measured" => measured.push(e),
                "filled" => filled.push(e),
                other => assert!(e.is_nan(), "frame {f} point {p}: `{other}` but a value"),
            }
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt();
    assert!(!filled.is_empty() && measured.len() > 600);
    // 0.5 px of noise at about 2.5 m: around a millimetre.
    assert!(
        rms(&measured) < 0.003,
        "measured RMS error {} m",
        rms(&measured)
    );
    assert!(rms(&filled) < 0.006, "filled RMS error {} m", rms(&filled));

    // A 3D sample is flagged filled exactly when one of its 2D inputs was.
    let p2 = std::fs::read_to_string(out.path().join("s_xyprovenance.csv")).unwrap();
    for (f, line) in p2.lines().skip(1).enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        for p in 0..n_points {
            let any_filled = cells[2 * p..2 * p + 2].contains(&"filled");
            assert_eq!(
                prov[f][2 * p] == "filled",
                any_filled,
                "frame {f} point {p}"
            );
        }
    }
    // The 95% intervals exist wherever a point was reconstructed.
    let (h, ci) = read_csv(&out.path().join("s_xyzCI.csv"));
    assert_eq!(h[0], "p9_tip_X+-CI");
    assert!(
        ci.iter()
            .flatten()
            .filter(|v| v.is_finite())
            .all(|v| *v > 0.0 && *v < 0.05)
    );
}

#[test]
fn calibrating_the_sample_cube_reproduces_the_cameras() {
    let out = tempfile::tempdir().unwrap();
    let s = sample();
    let coefs = out.path().join("cal.csv");
    let o = run(&[
        "calibrate",
        "--object",
        s.join("calib_object.csv").to_str().unwrap(),
        "--image",
        s.join("calib_cam1.csv").to_str().unwrap(),
        "--image",
        s.join("calib_cam2.csv").to_str().unwrap(),
        "--out",
        coefs.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("camera 2: 27 points"), "{text}");
    // Reconstruct with the new coefficients: the truth comes back within a few millimetres.
    let prefix = format!("{}/c_", out.path().display());
    let o = run(&[
        "reconstruct",
        "--dlt",
        coefs.to_str().unwrap(),
        "--xypts",
        s.join("trial_xypts.csv").to_str().unwrap(),
        "--out",
        &prefix,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, truth) = read_csv(&s.join("truth_xyzpts.csv"));
    let (_, xyz) = read_csv(&out.path().join("c_xyzpts.csv"));
    let errs: Vec<f64> = truth
        .iter()
        .zip(&xyz)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .filter(|e| e.is_finite())
        .collect();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    assert!(
        rms < 0.004,
        "per-axis RMS error {rms} m with a calibration from 27 noisy points"
    );
}

#[test]
fn info_summarises_every_kind_of_file() {
    let s = sample();
    for (f, kind) in [
        ("trial_xypts.csv", "dltdv_xypts"),
        ("truth_xyzpts.csv", "xyzpts"),
        ("cal_dltCoefs.csv", "dlt_coefficients"),
    ] {
        let o = run(&["info", "--json", s.join(f).to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["kind"], kind);
        assert_eq!(v["cameras"], if kind == "xyzpts" { 0 } else { 2 });
    }
    // The files reconstruct writes are recognised too.
    let out = tempfile::tempdir().unwrap();
    let prefix = format!("{}/i_", out.path().display());
    let dlt = s.join("cal_dltCoefs.csv");
    let xy = s.join("trial_xypts.csv");
    let o = run(&[
        "reconstruct",
        "--dlt",
        dlt.to_str().unwrap(),
        "--xypts",
        xy.to_str().unwrap(),
        "--ci",
        "--out",
        &prefix,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (f, kind) in [("i_xyzres.csv", "xyzres"), ("i_xyzCI.csv", "xyz_ci")] {
        let o = run(&["info", "--json", out.path().join(f).to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["kind"], kind);
        assert_eq!(v["points"].as_array().unwrap().len(), 10);
    }
    let o = run(&[
        "info",
        "--json",
        s.join("trial_xypts.csv").to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["frames"], 100);
    assert_eq!(v["tracks"].as_array().unwrap().len(), 20);
    assert!(
        v["tracks"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["gaps"].as_u64().unwrap() > 0)
    );
}

#[test]
fn every_subcommand_and_option_is_documented() {
    let known = [
        "calibrate",
        "reconstruct",
        "fill",
        "run",
        "cameras",
        "export",
        "overlay",
        "info",
        "convert",
        "report",
        "check",
        "synth",
    ];
    // The binary's own list: a new subcommand must join this test.
    let top = String::from_utf8(run(&["--help"]).stdout).unwrap();
    let listed: Vec<&str> = top
        .split("Commands:")
        .nth(1)
        .unwrap()
        .split("Options:")
        .next()
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    let mut want = known.to_vec();
    want.sort();
    let mut got = listed.clone();
    got.sort();
    assert_eq!(got, want);
    for sub in known {
        let o = run(&[sub, "--help"]);
        assert!(o.status.success());
        let help = String::from_utf8_lossy(&o.stdout);
        assert!(help.contains("Usage: wingfit"));
        // Every option has a description: the line after its name is not another option.
        let lines: Vec<&str> = help.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let is_option = t.starts_with("--")
                || (t.starts_with('-')
                    && t.chars().nth(1).is_some_and(|c| c.is_ascii_alphabetic()));
            if !is_option || l.len() - t.len() < 2 {
                continue;
            }
            let inline = t.split("  ").skip(1).any(|s| !s.trim().is_empty());
            let next = lines.get(i + 1).map_or("", |n| n.trim());
            let below = !next.is_empty() && !next.starts_with("--");
            assert!(inline || below, "wingfit {sub}: `{t}` has no description");
        }
    }
}

#[test]
fn synth_warns_when_the_bird_flies_out_of_view() {
    let dir = tempfile::tempdir().unwrap();
    let rig = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/red_winged_blackbird.toml"
    );
    let mk = |frames: &str, out: &str| {
        let out = dir.path().join(out);
        let o = run(&[
            "synth",
            "--rig",
            rig,
            "--out",
            out.to_str().unwrap(),
            "--frames",
            frames,
            "--no-footage",
        ]);
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // 100 frames at 4.4 m/s stay in view; 1,000 (8.8 m of flight) do not.
    assert!(!mk("100", "short").contains("flies out of view"));
    let long = mk("1000", "long");
    assert!(
        long.contains("flies out of view") && long.contains("camera side"),
        "{long}"
    );
}
