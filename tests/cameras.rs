//! `wingfit cameras`: each DLT as a real camera with Blender settings.

mod common;

use common::{data, run, stderr};

#[test]
fn the_sample_cameras_come_back_as_they_were_made() {
    let session = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sample/session.toml");
    let o = run(&["cameras", session, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let side = &v[0];
    assert_eq!(side["name"], "side");
    let d = &side["decomposition"];
    // wingfit synth made this camera with f = 1700 px at (0.1, -2.6, 0.1), principal point at
    // the image centre: (639.5, 511.5) as a 0-based pixel centre, (640, 512) from the corner.
    let close = |x: &serde_json::Value, want: f64| (x.as_f64().unwrap() - want).abs() < 1e-6;
    assert!(close(&d["fx"], 1700.0) && close(&d["fy"], 1700.0), "{d}");
    assert!(close(&d["cx"], 640.0) && close(&d["cy"], 512.0), "{d}");
    assert!(
        close(&d["centre"][0], 0.1) && close(&d["centre"][1], -2.6) && close(&d["centre"][2], 0.1),
        "{d}"
    );
    assert!(side["pinhole_max_px"].as_f64().unwrap() < 1e-6);
    let b = &side["blender"];
    assert!(
        close(&b["lens_mm"], 1700.0 * 36.0 / 1280.0)
            && close(&b["shift_x"], 0.0)
            && close(&b["shift_y"], 0.0),
        "{b}"
    );
    assert_eq!(b["resolution"], serde_json::json!([1280, 1024]));
}

#[test]
fn the_starling_cameras_as_pinholes() {
    let Some(d) = data("starling-windtunnel") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut session = format!(
        "fps = 250.0\nunits = \"m\"\nup = \"+z\"\nrig = \"{}\"\n[capture]\ndlt = \"{}\"\nxypts = \"{}\"\n[markers]\npt1 = \"wrist\"\n",
        common::BLACKBIRD,
        d.join("calib_02_dltCoefs.csv").display(),
        d.join("r07_xypts.csv").display()
    );
    // Image sizes from easyWand's summary; DLTdv 7 digitised with a bottom-left origin.
    for (k, w) in [1272, 1264, 1264, 1024].iter().enumerate() {
        session += &format!(
            "[[camera]]\nname = \"cam{}\"\nimage_size = [{w}, 1024]\norigin = \"bottom-left\"\npixel_center = 1\n",
            k + 1
        );
    }
    let sp = dir.path().join("session.toml");
    std::fs::write(&sp, session).unwrap();
    let o = run(&["cameras", sp.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for c in v.as_array().unwrap() {
        let d = &c["decomposition"];
        let (fx, fy) = (d["fx"].as_f64().unwrap(), d["fy"].as_f64().unwrap());
        println!(
            "{}: f {fx:.1}/{fy:.1}, skew {:.4}, pinhole {:.4} px max",
            c["name"],
            d["skew"].as_f64().unwrap(),
            c["pinhole_max_px"].as_f64().unwrap()
        );
        assert!(fx > 500.0 && fy > 500.0);
        assert!(c["pinhole_max_px"].as_f64().unwrap() < 0.5);
    }
}

#[test]
fn too_few_camera_tables_are_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/sample/session.toml"
    ))
    .unwrap();
    let cut = text.find("[[camera]]\nname = \"rear\"").unwrap();
    let sample = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sample");
    let text = text[..cut]
        .replace(
            "\"cal_dltCoefs.csv\"",
            &format!("\"{sample}/cal_dltCoefs.csv\""),
        )
        .replace(
            "\"trial_xypts.csv\"",
            &format!("\"{sample}/trial_xypts.csv\""),
        )
        .replace(
            "rig = \"../../rigs",
            &format!("rig = \"{sample}/../../rigs"),
        );
    let sp = dir.path().join("s.toml");
    std::fs::write(&sp, text).unwrap();
    let o = run(&["cameras", sp.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("1 [[camera]] tables for the 2 cameras"),
        "{err}"
    );
}
