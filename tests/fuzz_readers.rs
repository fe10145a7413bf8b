//! Every reader, fuzzed (see fuzz/mod.rs): xypts (DLTdv, Argus), xyzpts, xyzres, xyzCI, DLT
//! coefficients, offsets, camera profiles, anipose TOML, calibration objects and image points,
//! session TOML, rig TOML, manifests, the fit directory's CSVs and report.json, OBJ meshes and
//! footage frames. Zero panics, zero hangs, every refusal naming the file.
//! `WINGFIT_FUZZ_CASES=1000000 bash scripts/fuzz.sh` runs the long version.

mod common;
mod fuzz;

use std::path::{Path, PathBuf};

use wingfit_core::formats::{self, anipose, calib, dltdv, fit_dir, manifest, profile};

const SAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sample");

/// The first `n` lines of a sample file.
fn head(file: &str, n: usize) -> Vec<u8> {
    lines(&Path::new(SAMPLE).join(file), n)
}

/// The first `n` lines of a file.
fn lines(path: &Path, n: usize) -> Vec<u8> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut s: String = text.lines().take(n).collect::<Vec<_>>().join("\n");
    s.push('\n');
    s.into_bytes()
}

/// Fuzzes an in-memory reader of one file at `fuzz/NAME`.
fn in_memory(
    reader: &str,
    name: &str,
    seeds: &[Vec<u8>],
    read: impl Fn(&Path) -> Result<(), String>,
) {
    let path = PathBuf::from("fuzz").join(name);
    fuzz::run(
        reader,
        fuzz::cases(),
        seeds,
        |b| formats::with_bytes(&path, b.to_vec(), || read(&path)),
        |m| m.contains(name) || m.contains("fuzz"),
    );
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

#[test]
fn xypts() {
    let seeds = [
        head("trial_xypts.csv", 12),
        b"pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y\n1,2,3,4\nNaN,NaN,5,6\n".to_vec(),
        b"track1_cam_1_x,track1_cam_1_y,track1_cam_2_x,track1_cam_2_y\n1,2,3,4\n,,5,6\n".to_vec(),
    ];
    in_memory("xypts", "xypts.csv", &seeds, |p| {
        formats::read_2d(p).map(drop).map_err(err)
    });
}

#[test]
fn xyzpts() {
    let seeds = [
        head("truth_xyzpts.csv", 12),
        b"pt1_X,pt1_Y,pt1_Z\n1,2,3\nNaN,NaN,NaN\n".to_vec(),
    ];
    in_memory("xyzpts", "xyzpts.csv", &seeds, |p| {
        dltdv::read_xyzpts(p, None).map(drop).map_err(err)
    });
}

#[test]
fn xyzres_and_xyzci() {
    let seeds = [
        b"pt1_dltres,pt2_dltres\n0.5,NaN\n0.25,1\n".to_vec(),
        b"pt1_X+-CI,pt1_Y+-CI,pt1_Z+-CI\n0.1,0.2,0.3\nNaN,NaN,NaN\n".to_vec(),
    ];
    in_memory("xyzres+xyzCI", "res.csv", &seeds, |p| {
        let a = dltdv::read_residuals(p).map(drop);
        let b = dltdv::read_xyzci(p).map(drop);
        a.or(b).map_err(err)
    });
}

#[test]
fn dlt_coefficients() {
    let seeds = [head("cal_dltCoefs.csv", 11)];
    in_memory("dlt", "coefs.csv", &seeds, |p| {
        dltdv::read_coefficients(p).map(drop).map_err(err)
    });
}

#[test]
fn offsets() {
    let seeds = [
        b"cam1_offset,cam2_offset,cam3_offset\n0,0.5,-2\n0,0.5,-2\n0,0.5,-2\n".to_vec(),
        b"cam1_offset,cam2_offset\n0,3\n".to_vec(),
    ];
    in_memory("offsets", "offsets.csv", &seeds, |p| {
        dltdv::read_offsets(p).map(drop).map_err(err)
    });
}

#[test]
fn camera_profiles() {
    let seeds = [
        b"1 1177 1272 1024 636 512 1 0 0 0 0 0\n2 1647 1264 1024 632 512 1 -0.1 0.02 0 0 0\n"
            .to_vec(),
    ];
    in_memory("profile", "profile.txt", &seeds, |p| {
        profile::read(p).map(drop).map_err(err)
    });
}

#[test]
fn anipose_calibration() {
    let seeds = [br#"[cam_0]
name = "A"
size = [ 1280, 1024,]
matrix = [ [ 1500.0, 0.0, 640.0,], [ 0.0, 1500.0, 512.0,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.1, 0.01, 0.0, 0.0, 0.0,]
rotation = [ 0.1, 0.2, 0.3,]
translation = [ 1.0, 2.0, 3.0,]

[metadata]
adjusted = false
error = 0.3
"#
    .to_vec()];
    in_memory("anipose", "calibration.toml", &seeds, |p| {
        anipose::read(p).map(drop).map_err(err)
    });
}

#[test]
fn calibration_object_and_image_points() {
    let seeds = [head("calib_object.csv", 10), head("calib_cam1.csv", 10)];
    in_memory("calib", "calib.csv", &seeds, |p| {
        let a = calib::read_object(p).map(drop);
        let b = calib::read_image(p).map(drop);
        a.or(b).map_err(err)
    });
}

#[test]
fn session_toml() {
    let seeds = [std::fs::read(Path::new(SAMPLE).join("session.toml")).unwrap()];
    in_memory("session", "session.toml", &seeds, |p| {
        wingfit_core::session::Session::load(p)
            .map(drop)
            .map_err(err)
    });
}

#[test]
fn rig_toml() {
    let rigs = concat!(env!("CARGO_MANIFEST_DIR"), "/rigs");
    let seeds = [
        std::fs::read(Path::new(rigs).join("red_winged_blackbird.toml")).unwrap(),
        std::fs::read(Path::new(rigs).join("pigeon.toml")).unwrap(),
    ];
    in_memory("rig", "rig.toml", &seeds, |p| {
        wingfit_core::wing::Rig::load(p).map(drop).map_err(err)
    });
}

/// A fit of the sample, made once per test that needs it.
fn sample_fit(dir: &Path) -> PathBuf {
    let out = dir.join("fit");
    let o = common::run(&[
        "run",
        &format!("{SAMPLE}/session.toml"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    out
}

#[test]
fn fit_directory_csvs_and_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let fit = sample_fit(dir.path());
    in_memory(
        "joints.csv",
        "joints.csv",
        &[lines(&fit.join("joints.csv"), 8)],
        |p| fit_dir::read_joints(p).map(drop).map_err(err),
    );
    in_memory(
        "body.csv",
        "body.csv",
        &[lines(&fit.join("body.csv"), 8)],
        |p| fit_dir::read_body(p).map(drop).map_err(err),
    );
    in_memory(
        "feathers.csv",
        "feathers.csv",
        &[lines(&fit.join("feathers.csv"), 8)],
        |p| fit_dir::read_feathers(p).map(drop).map_err(err),
    );
    in_memory(
        "markers.csv",
        "markers.csv",
        &[lines(&fit.join("markers.csv"), 8)],
        |p| fit_dir::read_markers(p).map(drop).map_err(err),
    );
    in_memory(
        "manifest",
        "manifest.json",
        &[std::fs::read(fit.join("manifest.json")).unwrap()],
        |p| manifest::Manifest::read(p).map(drop).map_err(err),
    );
}

/// Fuzzes a reader of a real file: each mutant is written to `path` first.
fn on_disk(
    reader: &str,
    path: &Path,
    seeds: &[Vec<u8>],
    read: impl Fn(&Path) -> Result<(), String>,
) {
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    fuzz::run(
        reader,
        fuzz::cases_on_disk(),
        seeds,
        |b| {
            std::fs::write(path, b).map_err(err)?;
            read(path)
        },
        |m| m.contains(&name) || m.contains("fuzz"),
    );
}

#[test]
fn report_json_of_a_fit_directory() {
    let dir = tempfile::tempdir().unwrap();
    let fit = sample_fit(dir.path());
    let seed = std::fs::read(fit.join("report.json")).unwrap();
    // report.json is large; a short one keeps the keys the reader needs.
    let short = br#"{"fps": 500.0, "solver": "analytic", "side": "right", "wingbeats": {"cycles": [{"start_frame": 1, "end_frame": 40}]}}"#.to_vec();
    on_disk(
        "report.json",
        &fit.join("report.json"),
        &[short, seed],
        |_| {
            wingfit_export::scene::fitdir::FitDir::read(&fit)
                .map(drop)
                .map_err(err)
        },
    );
}

#[test]
fn obj_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fuzz.obj");
    let seeds = [
        b"o rod\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\nf 1 3 4\n"
            .to_vec(),
        b"v 0 0 0\nv 0 0 1\nv 0 1 0\nf -3 -2 -1\n".to_vec(),
    ];
    on_disk("obj", &p, &seeds, |p| {
        wingfit_export::scene::mesh::ElementMesh::load_obj(p)
            .map(drop)
            .map_err(err)
    });
}

#[test]
fn footage_frames() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("footage")).unwrap();
    for f in ["cal_dltCoefs.csv", "trial_xypts.csv"] {
        std::fs::copy(Path::new(SAMPLE).join(f), d.join(f)).unwrap();
    }
    let session = "fps = 500\nunits = \"m\"\nup = \"+z\"\n\
        [capture]\ndlt = \"cal_dltCoefs.csv\"\nxypts = \"trial_xypts.csv\"\n[markers]\nwrist = \"wrist\"\n\
        [[camera]]\nname = \"side\"\nimage_size = [16, 12]\norigin = \"top-left\"\npixel_center = 0\nfootage = \"footage/%05d.png\"\n\
        [[camera]]\nname = \"rear\"\nimage_size = [16, 12]\norigin = \"top-left\"\npixel_center = 0\n";
    std::fs::write(d.join("session.toml"), session).unwrap();
    let s = wingfit_core::session::Session::load(&d.join("session.toml")).unwrap();
    let footage = wingfit_export::raster::footage::Footage::open(&s.cameras[0])
        .unwrap()
        .unwrap();
    let mut png = Vec::new();
    let grey = image::GrayImage::from_fn(16, 12, |x, y| image::Luma([(x * 16 + y) as u8]));
    grey.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let p = d.join("footage/00000.png");
    on_disk("footage frame", &p, &[png], |_| {
        footage.check(&[0]).map_err(err)?;
        footage.read(0).map(drop).map_err(err)
    });
}
