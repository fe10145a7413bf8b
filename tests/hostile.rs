//! The hostile inputs of issue 11, one test each: every case gives a clear message naming the
//! file, line or field (or a warning with counts), a non-zero exit when refused, and no output.

mod common;

use std::path::{Path, PathBuf};

use common::{files_in, run, stderr};

const SAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sample");

/// Fails with exit 1, no panic, each of `expect` in the message, and nothing new in `dir`.
fn refused(args: &[&str], dir: &Path, expect: &[&str]) -> String {
    let before = files_in(dir);
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for e in expect {
        assert!(err.contains(e), "`{e}` not in: {err}");
    }
    assert_eq!(files_in(dir), before, "outputs were left behind");
    err
}

/// A copy of the sample capture's files in `dir`, with a session whose rig path is absolute;
/// `cameras` keeps its [[camera]] tables (without footage), `xypts` edits the 2D tracks.
fn sample_copy(dir: &Path, cameras: bool, xypts: impl FnOnce(String) -> String) -> PathBuf {
    for f in [
        "cal_dltCoefs.csv",
        "calib_object.csv",
        "calib_cam1.csv",
        "calib_cam2.csv",
    ] {
        std::fs::copy(Path::new(SAMPLE).join(f), dir.join(f)).unwrap();
    }
    let xy = std::fs::read_to_string(Path::new(SAMPLE).join("trial_xypts.csv")).unwrap();
    std::fs::write(dir.join("trial_xypts.csv"), xypts(xy)).unwrap();
    let text = std::fs::read_to_string(Path::new(SAMPLE).join("session.toml")).unwrap();
    let rig = Path::new(common::BLACKBIRD).display().to_string();
    let mut text = text.replace("../../rigs/red_winged_blackbird.toml", &rig);
    let cams = text.find("[[camera]]").unwrap();
    if cameras {
        text = text
            .lines()
            .filter(|l| !l.starts_with("footage"))
            .collect::<Vec<_>>()
            .join("\n");
    } else {
        text.truncate(cams);
    }
    let s = dir.join("session.toml");
    std::fs::write(&s, text).unwrap();
    s
}

#[test]
fn a_rerun_without_cameras_leaves_no_cameras_json_of_the_earlier_run() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let with = sample_copy(&a, true, |x| x);
    let without = sample_copy(&b, false, |x| x);
    let out = dir.path().join("fit");
    for (session, has) in [(&with, true), (&without, false)] {
        let o = run(&[
            "run",
            session.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(out.join("cameras.json").exists(), has);
    }
    let glb = std::fs::read(out.join("wing.glb")).unwrap();
    assert!(
        !String::from_utf8_lossy(&glb).contains("\"cameras\""),
        "the glb still has the earlier run's cameras"
    );
}

#[test]
fn a_folder_of_the_users_own_files_is_not_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("notes");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("thesis.txt"), "mine").unwrap();
    let session = format!("{SAMPLE}/session.toml");
    refused(
        &["run", &session, "--out", out.to_str().unwrap()],
        dir.path(),
        &[
            "notes",
            "thesis.txt",
            "no wingfit manifest",
            "new or empty folder",
        ],
    );
    // A run into a folder that holds its own session would delete it.
    let cap = dir.path().join("cap");
    std::fs::create_dir(&cap).unwrap();
    let s = sample_copy(&cap, false, |x| x);
    let o = run(&["run", s.to_str().unwrap(), "--out", cap.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("no wingfit manifest") || err.contains("inputs"),
        "{err}"
    );
    assert!(s.is_file());
}

fn calibrate(dir: &Path, image: &str) -> Vec<String> {
    let ob: String = std::iter::once("x,y,z".to_owned())
        .chain((0..27).map(|i| {
            format!(
                "{},{},{}",
                0.15 * (i % 3) as f64,
                0.15 * ((i / 3) % 3) as f64,
                0.15 * (i / 9) as f64
            )
        }))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("object.csv"), ob).unwrap();
    std::fs::write(dir.join("cam1.csv"), image).unwrap();
    let p = |f: &str| dir.join(f).display().to_string();
    vec![
        "calibrate".into(),
        "--object".into(),
        p("object.csv"),
        "--image".into(),
        p("cam1.csv"),
        "--out".into(),
        p("coefs.csv"),
    ]
}

#[test]
fn identical_or_collinear_image_points_are_not_a_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let same = std::iter::once("u,v".to_owned())
        .chain((0..27).map(|_| "640,512".to_owned()))
        .collect::<Vec<_>>()
        .join("\n");
    let args = calibrate(dir.path(), &same);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(
        &args,
        dir.path(),
        &["cam1.csv", "all 27 image points coincide"],
    );
    let line = std::iter::once("u,v".to_owned())
        .chain((0..27).map(|i| format!("{},{}", 100 + 10 * i, 200 + 5 * i)))
        .collect::<Vec<_>>()
        .join("\n");
    let args = calibrate(dir.path(), &line);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&args, dir.path(), &["cam1.csv", "lie on one line"]);
}

/// `reconstruct` of the sample's coefficients and the given 2D tracks (and offsets), refused.
fn reconstruct_refused(xypts: &str, offsets: Option<&str>, expect: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(
        Path::new(SAMPLE).join("cal_dltCoefs.csv"),
        d.join("coefs.csv"),
    )
    .unwrap();
    std::fs::write(d.join("xy.csv"), xypts).unwrap();
    let mut args = vec![
        "reconstruct".to_owned(),
        "--dlt".into(),
        d.join("coefs.csv").display().to_string(),
        "--xypts".into(),
        d.join("xy.csv").display().to_string(),
        "--out".into(),
        format!("{}/r_", d.display()),
    ];
    if let Some(o) = offsets {
        std::fs::write(d.join("offsets.csv"), o).unwrap();
        args.extend([
            "--offsets".into(),
            d.join("offsets.csv").display().to_string(),
        ]);
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&args, d, expect)
}

const XY: &str = "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y\n600,500,610,520\n601,501,611,521\n602,502,612,522\n";

#[test]
fn absurd_and_infinite_cells_are_refused_by_name() {
    let bad = XY.replace("601,501", "601,1e308");
    reconstruct_refused(
        &bad,
        None,
        &[
            "xy.csv, line 3, field `pt1_cam1_Y`",
            "`1e308` is not a plausible value",
        ],
    );
    let bad = XY.replace("611,521", "-inf,521");
    reconstruct_refused(&bad, None, &["line 3, field `pt1_cam2_X`", "`-inf`"]);
}

#[test]
fn offsets_that_do_not_cover_the_capture_or_hold_non_numbers_are_refused() {
    let cases: [(&str, &[&str]); 5] = [
        (
            "cam1_offset,cam2_offset\n0,0\n0,0\n",
            &["the offsets cover 2 of the capture's 3 frames"],
        ),
        ("cam1_offset,cam2_offset\n", &["offsets.csv", "no rows"]),
        (
            "cam1_offset,cam2_offset\n0,NaN\n0,0\n0,0\n",
            &["offsets.csv, line 2, field `cam2_offset`", "not an offset"],
        ),
        (
            "cam1_offset,cam2_offset\n0,-Inf\n",
            &["offsets.csv, line 2, field `cam2_offset`"],
        ),
        (
            "cam1_offset,cam2_offset\n0,9223372036854775807\n",
            &["offsets.csv, line 2, field `cam2_offset`"],
        ),
    ];
    for (offsets, expect) in cases {
        reconstruct_refused(XY, Some(offsets), expect);
    }
}

#[test]
fn a_capture_of_one_camera_says_so() {
    let one = "pt1_cam1_X,pt1_cam1_Y\n600,500\n601,501\n";
    reconstruct_refused(one, None, &["xy.csv", "tracks of 1 camera", "two or more"]);
    // Two cameras, but the second never sees the point.
    let blind = "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y\n600,500,NaN,NaN\n601,501,NaN,NaN\n";
    reconstruct_refused(blind, None, &["xy.csv", "no point is seen by two cameras"]);
}

#[test]
fn points_outside_a_cameras_image_are_counted_and_refused_with_strict() {
    let dir = tempfile::tempdir().unwrap();
    // Three samples of the first column (side camera's u) moved far off its 1280-px image.
    let session = sample_copy(dir.path(), true, |x| {
        let mut lines: Vec<String> = x.lines().map(str::to_owned).collect();
        for l in lines.iter_mut().skip(10).take(3) {
            if let Some((first, rest)) = l.split_once(',')
                && first != "NaN"
            {
                *l = format!("5000,{rest}");
            }
        }
        lines.join("\n") + "\n"
    });
    let out = dir.path().join("fit");
    let o = run(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: ")
            && err.contains("trial_xypts.csv: camera side has 3 of its")
            && err.contains("outside its 1280x1024 image"),
        "{err}"
    );
    let out2 = dir.path().join("fit2");
    refused(
        &[
            "run",
            session.to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
            "--strict",
        ],
        dir.path(),
        &["camera side has 3 of its", "(--strict)"],
    );
}

#[test]
fn files_of_other_kinds_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A C3D header: parameter block 2, key 0x50, then anything.
    let mut c3d = vec![0u8; 1024];
    c3d[0] = 2;
    c3d[1] = 0x50;
    let mut h5 = b"\x89HDF\r\n\x1a\n".to_vec();
    h5.resize(2048, 0);
    let cases: [(&str, Vec<u8>, &str); 7] = [
        (
            "side_dlc.h5",
            h5,
            "an HDF5 file, such as DeepLabCut's or SLEAP's .h5",
        ),
        ("walk.c3d", c3d, "this is a C3D motion-capture file"),
        (
            "walk.trc",
            b"PathFileType\t4\t(X/Y/Z)\twalk.trc\n".to_vec(),
            "this is a TRC marker file",
        ),
        (
            "semi.csv",
            b"pt1_cam1_X;pt1_cam1_Y\n1;2\n".to_vec(),
            "separated by semicolons",
        ),
        (
            "tab.csv",
            b"pt1_cam1_X\tpt1_cam1_Y\n1\t2\n".to_vec(),
            "separated by",
        ),
        (
            "utf16.csv",
            b"\xff\xfep\x00t\x001\x00".to_vec(),
            "UTF-16 text (save it as UTF-8)",
        ),
        (
            "nohead.csv",
            b"600,500,610,520\n601,501,611,521\n".to_vec(),
            "needs its header row",
        ),
    ];
    for (name, bytes, expect) in cases {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        let p = p.to_str().unwrap();
        // `info` reads C3D and TRC files: these two are damaged ones to it, named but not as what
        // they are; as 2D tracks they are named as what they are.
        let read_by_info = name.ends_with(".c3d") || name.ends_with(".trc");
        let info_says: &[&str] = if read_by_info {
            &[name]
        } else {
            &[name, expect]
        };
        refused(&["info", p], d, info_says);
        let prefix = format!("{}/r_", d.display());
        let coefs = format!("{SAMPLE}/cal_dltCoefs.csv");
        refused(
            &[
                "reconstruct",
                "--dlt",
                &coefs,
                "--xypts",
                p,
                "--out",
                &prefix,
            ],
            d,
            &[name, if read_by_info { expect } else { name }],
        );
    }
}

#[test]
fn info_reads_a_pipe_once_and_refuses_a_device_at_once() {
    use std::io::Write;
    use std::process::Stdio;
    let xy = std::fs::read(format!("{SAMPLE}/trial_xypts.csv")).unwrap();
    let mut child = common::bin()
        .args(["info", "/dev/stdin"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(&xy).unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("dltdv_xypts") && out.contains("cameras: 2"),
        "{out}"
    );
    let dir = tempfile::tempdir().unwrap();
    refused(&["info", "/dev/zero"], dir.path(), &["/dev/zero", "binary"]);
    // The size limit holds for text too.
    let big = dir.path().join("big.csv");
    std::fs::write(&big, xy.repeat((2 << 20) / xy.len() + 1)).unwrap();
    refused(
        &["info", "--max-input-mb", "1", big.to_str().unwrap()],
        dir.path(),
        &[
            "big.csv",
            "larger than the input limit of 1 MB",
            "--max-input-mb",
        ],
    );
    // From 32 MB on a file is mapped rather than read: over the limit it is refused the same
    // way, and a file that is not text is still named for what it is before its size is.
    let mapped = dir.path().join("mapped.csv");
    std::fs::write(&mapped, xy.repeat((33 << 20) / xy.len() + 1)).unwrap();
    refused(
        &["info", "--max-input-mb", "16", mapped.to_str().unwrap()],
        dir.path(),
        &["mapped.csv", "larger than the input limit of 16 MB"],
    );
    let h5 = dir.path().join("tracks.h5");
    let mut bytes = b"\x89HDF\r\n\x1a\n".to_vec();
    bytes.resize(33 << 20, 0);
    std::fs::write(&h5, bytes).unwrap();
    refused(
        &["info", "--max-input-mb", "16", h5.to_str().unwrap()],
        dir.path(),
        &["tracks.h5", "HDF5"],
    );
}

#[test]
fn an_os_error_is_printed_once() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nowhere.csv");
    let err = refused(
        &["info", missing.to_str().unwrap()],
        dir.path(),
        &["nowhere.csv"],
    );
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
}

#[test]
fn a_header_of_fifty_thousand_points_parses_and_a_bad_cell_in_it_is_a_short_message() {
    let dir = tempfile::tempdir().unwrap();
    let n = 50_000;
    let header: Vec<String> = (1..=n)
        .flat_map(|p| {
            (1..=2).flat_map(move |c| [format!("pt{p}_cam{c}_X"), format!("pt{p}_cam{c}_Y")])
        })
        .collect();
    let row = vec!["1"; header.len()].join(",");
    let p = dir.path().join("wide.csv");
    std::fs::write(&p, format!("{}\n{row}\n", header.join(","))).unwrap();
    let o = run(&["info", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("points: 50000"));
    // A cell of 200,000 characters is quoted, clipped.
    let huge = "x".repeat(200_000);
    std::fs::write(
        &p,
        format!(
            "{}\n{huge},{}\n",
            header.join(","),
            vec!["1"; header.len() - 1].join(",")
        ),
    )
    .unwrap();
    let err = refused(
        &["info", p.to_str().unwrap()],
        dir.path(),
        &["wide.csv, line 2", "more characters"],
    );
    assert!(err.len() < 2_000, "{} bytes of message", err.len());
}

#[test]
fn a_camera_whose_coefficients_are_degenerate_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let session = sample_copy(dir.path(), true, |x| x);
    // The side camera's 3x3 part made singular (its first two rows equal); the rear one kept.
    let coefs = std::fs::read_to_string(dir.path().join("cal_dltCoefs.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = coefs
        .lines()
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    for (to, from) in [(4, 0), (5, 1), (6, 2), (7, 3)] {
        rows[to][0] = rows[from][0].clone();
    }
    let text: Vec<String> = rows.iter().map(|r| r.join(",")).collect();
    std::fs::write(dir.path().join("cal_dltCoefs.csv"), text.join("\n") + "\n").unwrap();
    refused(
        &["cameras", session.to_str().unwrap()],
        dir.path(),
        &["session.toml", "camera side", "not a camera"],
    );
}

#[test]
fn real_c3d_and_trc_files_given_as_2d_tracks_are_named_as_what_they_are() {
    for (folder, ext, says) in [
        ("c3d", "c3d", "this is a C3D motion-capture file: 3D points"),
        (
            "trc",
            "trc",
            "this is a TRC marker file (OpenSim/Motion Analysis): 3D points",
        ),
    ] {
        let Some(dir) = common::data(folder) else {
            return;
        };
        let out = tempfile::tempdir().unwrap();
        let prefix = format!("{}/r_", out.path().display());
        let coefs = format!("{SAMPLE}/cal_dltCoefs.csv");
        let mut seen = 0;
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            let is = p.extension().is_some_and(|x| x.eq_ignore_ascii_case(ext));
            if !is || std::fs::metadata(&p).unwrap().len() == 0 {
                continue;
            }
            let args = [
                "reconstruct",
                "--dlt",
                &coefs,
                "--xypts",
                p.to_str().unwrap(),
                "--out",
                &prefix,
            ];
            refused(&args, out.path(), &[says]);
            seen += 1;
        }
        assert!(seen >= 4, "{seen} {ext} files in {}", dir.display());
    }
}

#[test]
fn fill_and_reconstruct_sharing_a_prefix_keep_each_others_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let prefix = format!("{}/r07_", d.display());
    let xy = format!("{SAMPLE}/trial_xypts.csv");
    let coefs = format!("{SAMPLE}/cal_dltCoefs.csv");
    let o = run(&["fill", "--xypts", &xy, "--max-gap", "20", "--out", &prefix]);
    assert!(o.status.success(), "{}", stderr(&o));
    let filled = format!("{prefix}xypts.csv");
    for ci in [true, false] {
        let mut args = vec![
            "reconstruct",
            "--dlt",
            &coefs,
            "--xypts",
            &filled,
            "--out",
            &prefix,
        ];
        if ci {
            args.extend(["--ci", "--ci-draws", "20"]);
        }
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let files = files_in(d);
    for f in [
        "r07_xypts.csv",
        "r07_xyprovenance.csv",
        "r07_fill-manifest.json",
        "r07_xyzpts.csv",
        "r07_reconstruct-manifest.json",
    ] {
        assert!(files.contains(&f.to_owned()), "{f} not in {files:?}");
    }
    // The second reconstruct, without intervals, removed the first one's.
    assert!(!files.contains(&"r07_xyzCI.csv".to_owned()), "{files:?}");
    let o = run(&["check", &prefix]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(out.matches(": whole,").count(), 2, "{out}");
}
