//! wingfit against DLTdv and easyWand on the real starling wind-tunnel capture.

mod common;

use common::{data, read_csv, run, stderr};

#[test]
fn reconstruct_reproduces_dltdv_xyzpts_and_xyzres() {
    let Some(d) = data("starling-windtunnel") else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let prefix = format!("{}/r07_", out.path().display());
    let o = run(&[
        "reconstruct",
        "--dlt",
        d.join("calib_02_dltCoefs.csv").to_str().unwrap(),
        "--xypts",
        d.join("r07_xypts.csv").to_str().unwrap(),
        "--offsets",
        d.join("r07_offsets.csv").to_str().unwrap(),
        "--out",
        &prefix,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (h_ref, xyz_ref) = read_csv(&d.join("r07_xyzpts.csv"));
    let (h, xyz) = read_csv(&out.path().join("r07_xyzpts.csv"));
    assert_eq!(h, h_ref);
    assert_eq!(xyz.len(), xyz_ref.len());
    let (mut n, mut worst) = (0, 0.0f64);
    for (a, b) in xyz_ref.iter().zip(&xyz) {
        for (x, y) in a.iter().zip(b) {
            if x.is_nan() {
                assert!(y.is_nan(), "wingfit reconstructed a point DLTdv did not");
            } else {
                n += 1;
                worst = worst.max((x - y).abs());
            }
        }
    }
    assert_eq!(n, 1063 * 3, "every point DLTdv reconstructed");
    // DLTdv wrote 6 decimals, so 5e-7 m is the rounding of its file.
    assert!(worst <= 1e-6, "worst xyz difference {worst:e} m");

    let (_, res_ref) = read_csv(&d.join("r07_xyzres.csv"));
    let (_, res) = read_csv(&out.path().join("r07_xyzres.csv"));
    let mut worst = 0.0f64;
    for (a, b) in res_ref.iter().zip(&res) {
        for (x, y) in a.iter().zip(b) {
            if !x.is_nan() {
                worst = worst.max((x - y).abs());
            }
        }
    }
    assert!(worst <= 1e-3, "worst residual difference {worst:e} px");

    // The provenance file says which cameras saw each point: 367 by 2, 588 by 3, 108 by 4.
    let text = std::fs::read_to_string(out.path().join("r07_provenance.csv")).unwrap();
    let mut by_n = [0usize; 5];
    for line in text.lines().skip(1) {
        for (k, cell) in line.split(',').enumerate() {
            if k % 2 == 1 && !cell.is_empty() {
                by_n[cell.split('+').count()] += 1;
            }
        }
    }
    assert_eq!(&by_n[2..], &[367, 588, 108]);
}

#[test]
fn calibrate_is_no_worse_than_easywand_per_camera() {
    let Some(d) = data("starling-windtunnel") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // Split easyWand's joined file into the object and per-camera image files wingfit reads.
    let mut rdr = csv::Reader::from_path(d.join("calib_02_easyWand_frame5_with_uv.csv")).unwrap();
    let hdr = rdr.headers().unwrap().clone();
    let col = |name: &str| hdr.iter().position(|h| h == name).unwrap();
    let mut object = String::from("name,x,y,z\n");
    let mut images = vec![String::from("u,v\n"); 4];
    for rec in rdr.records() {
        let rec = rec.unwrap();
        let xyz: Vec<&str> = ["X", "Y", "Z"].iter().map(|k| &rec[col(k)]).collect();
        if xyz
            .iter()
            .any(|v| v.parse::<f64>().map_or(true, |x| !x.is_finite()))
        {
            continue;
        }
        object += &format!("{}_{},{}\n", &rec[0], &rec[1], xyz.join(","));
        for (c, img) in images.iter_mut().enumerate() {
            *img += &format!(
                "{},{}\n",
                &rec[col(&format!("cam{}_u", c + 1))],
                &rec[col(&format!("cam{}_v", c + 1))]
            );
        }
    }
    std::fs::write(dir.path().join("object.csv"), object).unwrap();
    let mut args = vec![
        "calibrate".to_owned(),
        "--object".into(),
        dir.path().join("object.csv").display().to_string(),
    ];
    for (c, img) in images.iter().enumerate() {
        let p = dir.path().join(format!("cam{}.csv", c + 1));
        std::fs::write(&p, img).unwrap();
        args.push("--image".into());
        args.push(p.display().to_string());
    }
    args.extend([
        "--out".into(),
        dir.path().join("coefs.csv").display().to_string(),
        "--json".into(),
    ]);
    let o = common::bin().args(&args).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();

    let summary = std::fs::read_to_string(d.join("calib_02_easyWand_summary.csv")).unwrap();
    let easywand: Vec<f64> = summary
        .lines()
        .find(|l| l.starts_with("dltRMSE_px"))
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    for (c, ew) in easywand.iter().enumerate() {
        let cam = &report["cameras"][c];
        // Like with like: easyWand's dltRMSE is the RMS over u and v components.
        let ours = cam["rmse_component_px"].as_f64().unwrap();
        assert!(
            ours <= *ew,
            "camera {}: wingfit {ours} px, easyWand {ew} px",
            c + 1
        );
        assert_eq!(cam["n_points"], 271);
        // The leave-one-out diagnostic ran for every point.
        assert!(
            cam["points"]
                .as_array()
                .unwrap()
                .iter()
                .all(|p| p["rmse_without_px"].is_f64())
        );
    }
}
