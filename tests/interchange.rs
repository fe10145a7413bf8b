//! The motion-capture world's 3D files as captures: the sample's reconstructed points given to
//! `wingfit run` as a C3D, a TRC, an anipose CSV and a named-column CSV fit the same wing as the
//! same points as a DLTdv xyzpts; `wingfit convert` writes C3D and TRC that read back; the real
//! C3D and TRC files in ../shared/data are summarised by `wingfit info`; and damaged files are
//! refused with a message that names the file and what is wrong.

mod common;

use std::path::{Path, PathBuf};

use common::{read_csv, run, stderr};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The sample's points, reconstructed with its gaps filled, and a session reading `xyzpts`.
fn sample_points(d: &Path) -> PathBuf {
    let s = Path::new(ROOT).join("examples/sample");
    let prefix = d.join("s_");
    ok(&[
        "reconstruct",
        "--dlt",
        s.join("cal_dltCoefs.csv").to_str().unwrap(),
        "--xypts",
        s.join("trial_xypts.csv").to_str().unwrap(),
        "--out",
        prefix.to_str().unwrap(),
        "--fill-gaps",
        "30",
    ]);
    d.join("s_xyzpts.csv")
}

/// A session like the sample's, reading `points` (with `columns` when given).
fn session(d: &Path, name: &str, points: &Path, columns: Option<&str>) -> PathBuf {
    let sample =
        std::fs::read_to_string(Path::new(ROOT).join("examples/sample/session.toml")).unwrap();
    let markers = &sample[sample.find("[markers]").unwrap()..sample.find("[[camera]]").unwrap()];
    let rig = Path::new(ROOT).join("rigs/red_winged_blackbird.toml");
    let columns = columns.map_or(String::new(), |c| format!("columns = \"{c}\"\n"));
    let text = format!(
        "fps = 500\nunits = \"m\"\nup = \"+z\"\nrig = \"{}\"\n\n[capture]\nxyzpts = \"{}\"\n{columns}\n{markers}",
        rig.display(),
        points.display()
    );
    let path = d.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// joints.csv of `wingfit run` on `session`.
fn joints(d: &Path, session: &Path) -> Vec<Vec<f64>> {
    let out = d.join(format!(
        "{}_fit",
        session.file_stem().unwrap().to_string_lossy()
    ));
    ok(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    read_csv(&out.join("joints.csv")).1
}

fn worst(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(r, s)| r.iter().zip(s).map(|(x, y)| (x - y).abs()))
        .filter(|d| !d.is_nan())
        .fold(0.0, f64::max)
}

#[test]
fn the_same_points_in_any_format_fit_the_same_wing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let xyz = sample_points(d);
    let reference = joints(d, &session(d, "xyzpts", &xyz, None));
    assert!(reference.len() == 100);

    // C3D and TRC in millimetres, as motion-capture systems write them: read back in the
    // session's metres. C3D stores f32, so its points are 1e-7 of a metre off.
    for (ext, tol) in [("c3d", 1e-6), ("trc", 1e-9)] {
        let file = d.join(format!("s.{ext}"));
        ok(&[
            "convert",
            xyz.to_str().unwrap(),
            "--fps",
            "500",
            "--out",
            file.to_str().unwrap(),
            "--units",
            "mm",
        ]);
        let fit = joints(d, &session(d, ext, &file, None));
        let w = worst(&fit, &reference);
        println!("{ext}: joints within {w:.2e} m of the xyzpts fit");
        assert!(w <= tol, "{ext}: {w}");
    }

    // anipose's 3D CSV and a lab's named columns, made from the xyzpts text.
    let text = std::fs::read_to_string(&xyz).unwrap();
    let (header, rows) = text.split_once('\n').unwrap();
    let names: Vec<String> = header.split(',').map(str::to_owned).collect();
    let anipose_header: Vec<String> = names
        .chunks(3)
        .flat_map(|c| {
            let p = c[0].trim_end_matches("_X");
            [
                format!("{p}_x"),
                format!("{p}_y"),
                format!("{p}_z"),
                format!("{p}_error"),
                format!("{p}_ncams"),
                format!("{p}_score"),
            ]
        })
        .collect();
    let anipose_rows: String = rows
        .lines()
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let row: Vec<String> = cells
                .chunks(3)
                .flat_map(|c| [c[0], c[1], c[2], "0.5", "2", "0.9"].map(str::to_owned))
                .collect();
            row.join(",") + "\n"
        })
        .collect();
    let anipose = d.join("points_3d.csv");
    std::fs::write(&anipose, anipose_header.join(",") + "\n" + &anipose_rows).unwrap();
    let fit = joints(d, &session(d, "anipose", &anipose, None));
    assert!(worst(&fit, &reference) <= 1e-12);

    let named_header: Vec<String> = names
        .iter()
        .map(|n| {
            let (p, axis) = n.rsplit_once('_').unwrap();
            let k = ["X", "Y", "Z"].iter().position(|a| *a == axis).unwrap() + 1;
            format!("{p}_rot_xyz_{k}")
        })
        .collect();
    let named = d.join("lab.csv");
    let body: String = rows.lines().map(|l| l.replace("NaN", "") + "\n").collect();
    std::fs::write(
        &named,
        format!("frame,{}\n", named_header.join(","))
            + &body
                .lines()
                .enumerate()
                .map(|(f, l)| format!("{f},{l}\n"))
                .collect::<String>(),
    )
    .unwrap();
    let fit = joints(
        d,
        &session(d, "named", &named, Some("{name}_rot_xyz_{axis}")),
    );
    assert!(worst(&fit, &reference) <= 1e-12);
}

#[test]
fn convert_keeps_provenance_where_the_format_has_room_for_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A C3D with a filled sample (residual 0) and a missing one (residual -1).
    let c3d = wingfit_core::formats::c3d::C3d {
        labels: vec!["wrist".into()],
        descriptions: vec![String::new()],
        rate_hz: 250.0,
        first_frame: 1,
        units: "mm".into(),
        frames: [Some(2.0), Some(0.0), None]
            .into_iter()
            .enumerate()
            .map(|(f, r)| {
                vec![r.map(|residual| wingfit_core::formats::c3d::Sample {
                    xyz: [f as f64, 1.0, 2.0],
                    residual,
                    camera_mask: 3,
                })]
            })
            .collect(),
        events: vec![],
        processor: wingfit_core::formats::c3d::Processor::Intel,
        float_data: true,
    };
    let input = d.join("in.c3d");
    std::fs::write(&input, wingfit_core::formats::c3d::write(&c3d)).unwrap();
    let out = d.join("out.c3d");
    let said = ok(&[
        "convert",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(said.contains("1 measured and 1 filled"), "{said}");
    let back = wingfit_core::formats::c3d::read(&std::fs::read(&out).unwrap()).unwrap();
    let r: Vec<Option<f64>> = back
        .frames
        .iter()
        .map(|f| f[0].map(|s| s.residual))
        .collect();
    assert!(
        r[0].is_some_and(|r| r > 0.0) && r[1] == Some(0.0) && r[2].is_none(),
        "{r:?}"
    );
    // TRC has no place for it: the filled sample is a gap, and the user is told.
    let trc = d.join("out.trc");
    let o = run(&[
        "convert",
        input.to_str().unwrap(),
        "--out",
        trc.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert!(
        stderr(&o).contains("1 of them were written as gaps"),
        "{}",
        stderr(&o)
    );
    let t =
        wingfit_core::formats::mocap::trc::read(&std::fs::read_to_string(&trc).unwrap()).unwrap();
    assert!(t.frames[0][0].is_some() && t.frames[1][0].is_none() && t.frames[2][0].is_none());
}

#[test]
fn real_c3d_and_trc_files_are_summarised() {
    for (folder, ext, kind) in [("c3d", "c3d", "c3d"), ("trc", "trc", "trc")] {
        let Some(dir) = common::data(folder) else {
            return;
        };
        let mut read = 0;
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            if !p.extension().is_some_and(|x| x.eq_ignore_ascii_case(ext)) {
                continue;
            }
            let o = run(&["info", p.to_str().unwrap(), "--json"]);
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            match name.as_str() {
                // The two damaged samples: refused, saying what is wrong.
                "Empty.c3d" => assert!(stderr(&o).contains("the file is empty"), "{}", stderr(&o)),
                "bad_parameter_section.c3d" => assert!(
                    stderr(&o).contains("the parameter section is corrupt"),
                    "{}",
                    stderr(&o)
                ),
                _ => {
                    assert!(o.status.success(), "{name}: {}", stderr(&o));
                    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
                    assert_eq!(s["kind"], kind, "{name}");
                    assert!(s["frames"].as_u64().unwrap() > 0, "{name}");
                    read += 1;
                }
            }
        }
        assert!(read >= 4, "{read} {ext} files read in {}", dir.display());
    }
}

#[test]
fn damaged_c3d_and_trc_files_name_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let xyz = sample_points(d);
    let c3d = d.join("s.c3d");
    ok(&[
        "convert",
        xyz.to_str().unwrap(),
        "--fps",
        "500",
        "--out",
        c3d.to_str().unwrap(),
    ]);
    // Truncated in its data section.
    let bytes = std::fs::read(&c3d).unwrap();
    let cut = d.join("cut.c3d");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let f1 = d.join("f1");
    common::refused(
        &[
            "run",
            session(d, "cut", &cut, None).to_str().unwrap(),
            "--out",
            f1.to_str().unwrap(),
        ],
        &f1,
        &["cut.c3d", "the data section ends at frame"],
    );
    // A TRC whose header says one more marker than its name line has.
    let trc = d.join("s.trc");
    ok(&[
        "convert",
        xyz.to_str().unwrap(),
        "--fps",
        "500",
        "--out",
        trc.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&trc).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut v: Vec<String> = lines[2].split('\t').map(str::to_owned).collect();
    v[3] = (v[3].parse::<usize>().unwrap() + 1).to_string();
    lines[2] = v.join("\t");
    let bad = d.join("bad.trc");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let f2 = d.join("f2");
    common::refused(
        &[
            "run",
            session(d, "bad", &bad, None).to_str().unwrap(),
            "--out",
            f2.to_str().unwrap(),
        ],
        &f2,
        &["bad.trc", "NumMarkers"],
    );
}

#[test]
fn a_deeplabcut_capture_fits_as_the_same_capture_in_dltdv_layout() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("dlc");
    let rig = Path::new(ROOT).join("rigs/red_winged_blackbird.toml");
    ok(&[
        "synth",
        "--rig",
        rig.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
        "--dlc",
        "--no-footage",
        "--frames",
        "60",
    ]);
    let session = d.join("session.toml");
    let text = std::fs::read_to_string(&session).unwrap();
    assert!(
        text.contains("dlc = [") && !text.contains("xypts ="),
        "{text}"
    );
    // The same capture read from trial_xypts.csv.
    let dltdv = d.join("dltdv.toml");
    let capture = text.find("[capture]").unwrap();
    let rest = &text[capture..];
    let end = rest.find("\n\n").unwrap_or(rest.len());
    let table: String = rest[..end]
        .lines()
        .filter(|l| !l.starts_with("dlc") && !l.starts_with("likelihood"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(
        &dltdv,
        text.replace(&rest[..end], &(table + "xypts = \"trial_xypts.csv\"")),
    )
    .unwrap();
    let o = run(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        d.join("fit_dlc").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let said = stderr(&o);
    assert!(
        said.contains("detections below likelihood 0.6 were left out as gaps"),
        "{said}"
    );
    let from_dlc = read_csv(&d.join("fit_dlc/joints.csv")).1;
    let from_xypts = joints(&d, &dltdv);
    let w = worst(&from_dlc, &from_xypts);
    println!("DeepLabCut layout against DLTdv layout: joints within {w:e} m");
    assert!(w == 0.0, "{w}");

    // Files that call the wrist `carpus`: one camera's only (the files disagree), then both
    // (they do not track what the session's [markers] name).
    let renamed = |cam: &str| {
        let csv = std::fs::read_to_string(d.join(format!("{cam}_dlc.csv"))).unwrap();
        let out: String = csv
            .lines()
            .map(|l| match l.starts_with("bodyparts") {
                true => l.replace("wrist", "carpus") + "\n",
                false => format!("{l}\n"),
            })
            .collect();
        std::fs::write(d.join(format!("{cam}_carpus.csv")), out).unwrap();
    };
    renamed("side");
    renamed("rear");
    for (k, (cams, says)) in [
        (&["side"][..], "are not those of"),
        (&["side", "rear"][..], "[markers] (or [wings]) name wrist"),
    ]
    .into_iter()
    .enumerate()
    {
        let mut t = text.clone();
        for c in cams {
            t = t.replace(&format!("\"{c}_dlc.csv\""), &format!("\"{c}_carpus.csv\""));
        }
        let bad = d.join(format!("carpus{k}.toml"));
        std::fs::write(&bad, t).unwrap();
        let out = d.join(format!("fit_bad{k}"));
        common::refused(
            &["run", bad.to_str().unwrap(), "--out", out.to_str().unwrap()],
            &out,
            &["_carpus.csv", says],
        );
    }
}

#[test]
fn a_fit_exports_its_markers_and_joints_as_trc_and_c3d() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fit = d.join("fit");
    let session = Path::new(ROOT).join("examples/sample/session.toml");
    ok(&[
        "run",
        session.to_str().unwrap(),
        "--out",
        fit.to_str().unwrap(),
    ]);
    let (header, joints) = read_csv(&fit.join("joints.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for ext in ["c3d", "trc"] {
        let out = d.join(format!("wing.{ext}"));
        ok(&[
            "export",
            fit.to_str().unwrap(),
            "--format",
            ext,
            "--out",
            out.to_str().unwrap(),
        ]);
        // Read back through the session reader, in metres.
        let t = wingfit_core::formats::read_3d(
            &out,
            None,
            wingfit_core::capture::LengthUnit::M,
            Some(wingfit_core::capture::LengthUnit::M),
        )
        .unwrap();
        let p = t.point_names.iter().position(|n| n == "fit_elbow").unwrap();
        let mut worst = 0.0f64;
        for (f, row) in joints.iter().enumerate() {
            let s = t.get(p, f);
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                worst = worst.max((s.xyz[k] - row[col(&format!("elbow_{axis}"))]).abs());
            }
            if ext == "c3d" {
                // A fitted joint is no measurement: flagged as C3D flags interpolated points.
                assert_eq!(s.provenance, wingfit_core::capture::Provenance::Filled);
            }
        }
        println!("{ext}: fit_elbow within {worst:.1e} m of joints.csv");
        assert!(worst < 1e-6, "{ext}: {worst}");
        assert!(
            t.point_names.iter().any(|n| n == "wrist"),
            "{:?}",
            t.point_names
        );
    }
}

#[test]
fn convert_refuses_to_invent_a_frame_rate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let xyz = sample_points(d);
    let out = d.join("s.trc");
    common::refused(
        &[
            "convert",
            xyz.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        &["states no frame rate", "--fps"],
    );
    // Given, it is the file's.
    ok(&[
        "convert",
        xyz.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--fps",
        "500",
    ]);
    let t =
        wingfit_core::formats::mocap::trc::read(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(t.rate_hz, 500.0);
}
