//! Bad input: a clear message naming the file and the line or field, a non-zero exit, and no
//! output file left behind.

mod common;

use std::path::Path;

use common::{files_in, run, stderr};

const COEFS_2CAM: &str =
    "1000,900\n10,20\n5,6\n320,300\n3,4\n1000,950\n7,8\n240,250\n0.01,0.02\n0.03,0.01\n0.02,0.03\n";
const XYPTS_2CAM: &str = "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y\n1,2,3,4\n5,6,7,8\n";

/// Runs `reconstruct` on the given files in a fresh folder and checks the failure.
fn reconstruct_fails(coefs: &str, xypts: &str, expect: &[&str]) {
    reconstruct_fails_with(coefs, xypts, None, expect);
}

/// As `reconstruct_fails`, with an optional camera profile (`cams_profile.txt`).
fn reconstruct_fails_with(coefs: &str, xypts: &str, profile: Option<&str>, expect: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (c, x, p) = (
        dir.path().join("coefs.csv"),
        dir.path().join("trial_xypts.csv"),
        dir.path().join("cams_profile.txt"),
    );
    std::fs::write(&c, coefs).unwrap();
    std::fs::write(&x, xypts).unwrap();
    let prefix = format!("{}/out_", dir.path().display());
    let mut args = vec![
        "reconstruct",
        "--dlt",
        c.to_str().unwrap(),
        "--xypts",
        x.to_str().unwrap(),
        "--out",
        &prefix,
    ];
    if let Some(text) = profile {
        std::fs::write(&p, text).unwrap();
        args.extend(["--profile", p.to_str().unwrap()]);
    }
    let before = files_in(dir.path());
    let o = run(&args);
    check_failure(&o, dir.path(), &before, expect);
}

fn check_failure(o: &std::process::Output, dir: &Path, before: &[String], expect: &[&str]) {
    let err = stderr(o);
    assert!(
        !o.status.success(),
        "expected failure, got success; stderr: {err}"
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(!err.contains("panicked"), "{err}");
    for e in expect {
        assert!(err.contains(e), "`{e}` not in: {err}");
    }
    assert_eq!(files_in(dir), before, "outputs were left behind");
}

#[test]
fn ragged_rows_name_the_line() {
    reconstruct_fails(
        COEFS_2CAM,
        "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y\n1,2,3,4\n5,6,7\n",
        &["trial_xypts.csv", "line 3", "3 fields"],
    );
}

#[test]
fn text_in_a_numeric_cell_names_line_and_field() {
    reconstruct_fails(
        COEFS_2CAM,
        "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y\n1,2,3,4\n5,six,7,8\n",
        &["trial_xypts.csv", "line 3", "pt1_cam1_Y", "`six`"],
    );
    let bad = COEFS_2CAM.replacen("320,300", "320,abc", 1);
    reconstruct_fails(
        &bad,
        XYPTS_2CAM,
        &["coefs.csv", "line 4", "column 2", "`abc`"],
    );
}

#[test]
fn empty_files_are_refused() {
    reconstruct_fails(COEFS_2CAM, "", &["trial_xypts.csv", "empty"]);
    reconstruct_fails("", XYPTS_2CAM, &["coefs.csv", "empty"]);
}

#[test]
fn a_coefficient_file_with_ten_rows() {
    let ten: String = COEFS_2CAM
        .lines()
        .take(10)
        .map(|l| format!("{l}\n"))
        .collect();
    reconstruct_fails(&ten, XYPTS_2CAM, &["coefs.csv", "11 rows", "has 10"]);
}

#[test]
fn camera_count_mismatch() {
    let three = "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y,pt1_cam3_X,pt1_cam3_Y\n1,2,3,4,5,6\n";
    reconstruct_fails(
        COEFS_2CAM,
        three,
        &["trial_xypts.csv", "3 cameras", "coefs.csv", "2"],
    );
}

#[test]
fn a_point_missing_a_camera_column() {
    let bad = "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X\n1,2,3\n";
    reconstruct_fails(
        COEFS_2CAM,
        bad,
        &["trial_xypts.csv", "line 1", "pt1", "camera 2"],
    );
}

fn calibrate_fails(object: &str, image: &str, expect: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (ob, im) = (dir.path().join("object.csv"), dir.path().join("cam1.csv"));
    std::fs::write(&ob, object).unwrap();
    std::fs::write(&im, image).unwrap();
    let before = files_in(dir.path());
    let out = dir.path().join("coefs.csv");
    let o = run(&[
        "calibrate",
        "--object",
        ob.to_str().unwrap(),
        "--image",
        im.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    check_failure(&o, dir.path(), &before, expect);
}

fn object_and_image(points: &[[f64; 3]]) -> (String, String) {
    let mut ob = String::from("x,y,z\n");
    let mut im = String::from("u,v\n");
    for p in points {
        ob += &format!("{},{},{}\n", p[0], p[1], p[2]);
        // Any camera will do: a simple perspective division.
        let d = 3.0 + p[2];
        im += &format!(
            "{},{}\n",
            640.0 + 1000.0 * p[0] / d,
            512.0 + 1000.0 * p[1] / d
        );
    }
    (ob, im)
}

#[test]
fn five_control_points_are_too_few() {
    let pts = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
    ];
    let (ob, im) = object_and_image(&pts);
    calibrate_fails(
        &ob,
        &im,
        &["cam1.csv", "5 usable control points", "at least 6"],
    );
}

#[test]
fn coplanar_control_points_are_refused() {
    let pts: Vec<[f64; 3]> = (0..12)
        .map(|i| [(i % 4) as f64 * 0.1, (i / 4) as f64 * 0.1, 0.5])
        .collect();
    let (ob, im) = object_and_image(&pts);
    calibrate_fails(&ob, &im, &["cam1.csv", "coplanar"]);
}

#[test]
fn calibration_files_with_bad_cells_and_counts() {
    let pts: Vec<[f64; 3]> = (0..8)
        .map(|i| [(i % 2) as f64, ((i / 2) % 2) as f64, (i / 4) as f64])
        .collect();
    let (ob, im) = object_and_image(&pts);
    calibrate_fails(
        &ob.replacen("x,y,z", "x,y", 1),
        &im,
        &["object.csv", "line 1", "x,y,z"],
    );
    let bad = ob.replacen("\n1,0,0\n", "\n1,zero,0\n", 1);
    calibrate_fails(&bad, &im, &["object.csv", "line 3", "`y`", "`zero`"]);
    let short: String = im.lines().take(5).map(|l| format!("{l}\n")).collect();
    calibrate_fails(
        &ob,
        &short,
        &["cam1.csv", "4 image points", "8 control points"],
    );
}

#[test]
fn a_camera_profile_with_the_wrong_column_count() {
    let profile = "1 1177 1272 1024 636 512 1 0 0 0 0 0\n2 1647 1264 1024 632 512 1 0 0 0 0\n";
    reconstruct_fails_with(
        COEFS_2CAM,
        XYPTS_2CAM,
        Some(profile),
        &["cams_profile.txt", "line 2", "11 columns", "12"],
    );
}

#[test]
fn a_camera_profile_for_a_camera_that_is_not_there() {
    let profile = "3 1177 1272 1024 636 512 1 0 0 0 0 0\n";
    reconstruct_fails_with(
        COEFS_2CAM,
        XYPTS_2CAM,
        Some(profile),
        &["cams_profile.txt", "camera 3 is not among the 2 cameras"],
    );
}

/// The sample fitted into a fresh folder: (the temp dir, the fit directory).
fn sample_fit() -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let fit = dir.path().join("fit");
    let session = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/sample/session.toml");
    let o = run(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        fit.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    (dir, fit)
}

/// `export` into `out` fails with `expect`, and leaves the fit directory as it was.
fn export_refused(fit: &Path, out: &Path, expect: &str) {
    let before: Vec<(String, Vec<u8>)> = files_in(fit)
        .into_iter()
        .map(|f| (f.clone(), std::fs::read(fit.join(&f)).unwrap()))
        .collect();
    let o = run(&[
        "export",
        fit.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(expect), "`{expect}` not in: {err}");
    for (f, bytes) in before {
        assert_eq!(std::fs::read(fit.join(&f)).unwrap(), bytes, "{f} changed");
    }
}

#[test]
fn an_output_never_replaces_an_input_or_what_is_not_a_regular_file() {
    let (dir, fit) = sample_fit();
    // One of the fit directory's own files.
    export_refused(
        &fit,
        &fit.join("joints.csv"),
        "replace one of the command's own inputs",
    );
    // A folder.
    export_refused(&fit, dir.path(), "is a folder");
    // A symbolic link: refused, and left pointing where it did.
    #[cfg(unix)]
    {
        let target = dir.path().join("target.glb");
        std::fs::write(&target, b"keep").unwrap();
        let link = dir.path().join("link.glb");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        export_refused(&fit, &link, "symbolic link");
        assert_eq!(std::fs::read(&target).unwrap(), b"keep");
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        // A FIFO.
        let fifo = dir.path().join("fifo.glb");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        export_refused(&fit, &fifo, "not a regular file");
        // A read-only file.
        use std::os::unix::fs::PermissionsExt;
        let ro = dir.path().join("ro.glb");
        std::fs::write(&ro, b"keep").unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o444)).unwrap();
        export_refused(&fit, &ro, "read-only");
        assert_eq!(std::fs::read(&ro).unwrap(), b"keep");
    }
}

#[test]
fn reconstruct_never_writes_over_its_own_tracks() {
    // `--fill-gaps` writes PREFIXxypts.csv: with the prefix of the input, that is the input.
    let dir = tempfile::tempdir().unwrap();
    let (c, x) = (
        dir.path().join("coefs.csv"),
        dir.path().join("r07_xypts.csv"),
    );
    std::fs::write(&c, COEFS_2CAM).unwrap();
    std::fs::write(&x, XYPTS_2CAM).unwrap();
    let before = files_in(dir.path());
    let prefix = format!("{}/r07_", dir.path().display());
    let o = run(&[
        "reconstruct",
        "--dlt",
        c.to_str().unwrap(),
        "--xypts",
        x.to_str().unwrap(),
        "--fill-gaps",
        "5",
        "--out",
        &prefix,
    ]);
    check_failure(&o, dir.path(), &before, &["r07_xypts.csv", "own inputs"]);
    assert_eq!(std::fs::read_to_string(&x).unwrap(), XYPTS_2CAM);
}

#[test]
fn options_out_of_bounds_are_refused_before_anything_is_made() {
    let dir = tempfile::tempdir().unwrap();
    let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs/red_winged_blackbird.toml");
    let out = dir.path().join("cap");
    for (opt, val, expect) in [
        ("--occlusion", "NaN", "a chance is between 0 and 1"),
        ("--frames", "100000000000", "2 to 1000000 frames"),
        ("--noise=-1", "", "0 or more"),
        ("--frequency", "inf", "at most 100 Hz"),
    ] {
        let mut args = vec![
            "synth",
            "--rig",
            rig.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            opt,
        ];
        if !val.is_empty() {
            args.push(val);
        }
        let o = run(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{opt} {val}: {err}");
        assert!(err.contains(expect), "{opt} {val}: `{expect}` not in {err}");
        assert!(!out.exists());
    }
    // Bootstrap draws are bounded by the argument parser (exit 2, the usage error).
    let (c, x) = (dir.path().join("coefs.csv"), dir.path().join("xy.csv"));
    std::fs::write(&c, COEFS_2CAM).unwrap();
    std::fs::write(&x, XYPTS_2CAM).unwrap();
    for draws in ["1", "18446744073709551615"] {
        let prefix = format!("{}/o_", dir.path().display());
        let o = run(&[
            "reconstruct",
            "--dlt",
            c.to_str().unwrap(),
            "--xypts",
            x.to_str().unwrap(),
            "--ci",
            "--ci-draws",
            draws,
            "--out",
            &prefix,
        ]);
        assert!(
            !o.status.success() && o.status.code() != Some(101),
            "{}",
            stderr(&o)
        );
        assert!(stderr(&o).contains("ci-draws"), "{}", stderr(&o));
    }
    assert_eq!(files_in(dir.path()), vec!["coefs.csv", "xy.csv"]);
}
