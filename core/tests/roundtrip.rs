//! Synthetic round trips: random cameras and points, projected and reconstructed or recalibrated.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use wingfit_core::capture::calibrate_camera;
use wingfit_core::capture::{
    CiOptions, OffsetRows, Offsets, apply_offsets, bootstrap_ci, reconstruct,
};
use wingfit_core::capture::{Provenance, Tracks2d};
use wingfit_core::progress::Silent;
use wingfit_core::synth::{random_cameras, random_points};

fn project_all(
    seed: u64,
    n_cams: usize,
    n_pts: usize,
    noise: f64,
) -> (Vec<wingfit_core::capture::Camera>, Vec<[f64; 3]>, Tracks2d) {
    let cams = random_cameras(n_cams, seed);
    let pts = random_points(n_pts, seed + 100);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 200);
    let nd = Normal::new(0.0, noise).unwrap();
    // One point per frame, so each frame is an independent reconstruction.
    let mut t = Tracks2d::new(vec!["p".into()], n_cams, n_pts);
    for (f, x) in pts.iter().enumerate() {
        for (c, cam) in cams.iter().enumerate() {
            let uv = cam.dlt.project(*x);
            t.set(
                0,
                c,
                f,
                [uv[0] + nd.sample(&mut rng), uv[1] + nd.sample(&mut rng)],
                Provenance::Measured,
            );
        }
    }
    (cams, pts, t)
}

#[test]
fn noiseless_reconstruction_recovers_points_to_1e9() {
    for seed in 0..5 {
        for n_cams in [2, 3, 4, 6] {
            let (cams, pts, t) = project_all(seed, n_cams, 200, 0.0);
            let r = reconstruct(&cams, &t, &Silent).unwrap();
            for (f, x) in pts.iter().enumerate() {
                let s = r.get(0, f);
                let err = (0..3).map(|k| (s.xyz[k] - x[k]).abs()).fold(0.0, f64::max);
                assert!(
                    err < 1e-9,
                    "seed {seed}, {n_cams} cameras, frame {f}: error {err:e} m"
                );
                assert!(s.residual < 1e-6, "residual {}", s.residual);
                assert_eq!(s.n_cameras() as usize, n_cams);
            }
        }
    }
}

#[test]
fn noisy_residuals_follow_the_dltdv_formula() {
    let (cams, _, t) = project_all(7, 3, 300, 0.8);
    let r = reconstruct(&cams, &t, &Silent).unwrap();
    let mut mean_sq = 0.0;
    for f in 0..300 {
        let s = r.get(0, f);
        // Independently: reprojection errors of the reconstructed point, sqrt(SSE / (2n - 3)).
        let sse: f64 = (0..3)
            .map(|c| {
                let uv = t.get(0, c, f).unwrap();
                let p = cams[c].dlt.project(s.xyz);
                (p[0] - uv[0]).powi(2) + (p[1] - uv[1]).powi(2)
            })
            .sum();
        let want = (sse / 3.0).sqrt();
        assert!((s.residual - want).abs() < 1e-9 * want.max(1.0));
        mean_sq += s.residual * s.residual / 300.0;
    }
    // The least-squares point removes 3 of 2n = 6 degrees of freedom, so E[res^2] ~ sigma^2 (a
    // linear-algebraic fit, not the reprojection optimum, so allow a generous band).
    let sigma2 = 0.8f64 * 0.8;
    assert!(
        mean_sq > 0.6 * sigma2 && mean_sq < 1.5 * sigma2,
        "mean squared residual {mean_sq}, sigma^2 {sigma2}"
    );
}

#[test]
fn calibration_recovers_a_camera_exactly_and_refuses_bad_objects() {
    let cams = random_cameras(3, 11);
    let pts = random_points(30, 12);
    for cam in &cams {
        let img: Vec<Option<[f64; 2]>> = pts.iter().map(|x| Some(cam.dlt.project(*x))).collect();
        let cal = calibrate_camera(&pts, &img, false, &Silent).unwrap();
        assert!(cal.rmse_px < 1e-7, "rmse {}", cal.rmse_px);
        for x in random_points(50, 99) {
            let (a, b) = (cal.dlt.project(x), cam.dlt.project(x));
            assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6);
        }
    }
    let cam = &cams[0];
    let img = |p: &[[f64; 3]]| -> Vec<Option<[f64; 2]>> {
        p.iter().map(|x| Some(cam.dlt.project(*x))).collect()
    };
    let five = &pts[..5];
    let e = calibrate_camera(five, &img(five), false, &Silent)
        .unwrap_err()
        .to_string();
    assert!(e.contains("at least 6"), "{e}");
    let flat: Vec<[f64; 3]> = pts.iter().map(|p| [p[0], p[1], 0.2]).collect();
    let e = calibrate_camera(&flat, &img(&flat), false, &Silent)
        .unwrap_err()
        .to_string();
    assert!(e.contains("coplanar"), "{e}");
}

#[test]
fn leave_one_out_singles_out_a_bad_point() {
    let cams = random_cameras(1, 21);
    let pts = random_points(25, 22);
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let nd = Normal::new(0.0, 0.3).unwrap();
    let mut img: Vec<Option<[f64; 2]>> = pts
        .iter()
        .map(|x| {
            let uv = cams[0].dlt.project(*x);
            Some([uv[0] + nd.sample(&mut rng), uv[1] + nd.sample(&mut rng)])
        })
        .collect();
    // Point 13 was clicked 8 px off.
    if let Some(uv) = img[13].as_mut() {
        uv[0] += 8.0;
    }
    let cal = calibrate_camera(&pts, &img, true, &Silent).unwrap();
    let best = cal
        .points
        .iter()
        .min_by(|a, b| {
            a.rmse_without_px
                .unwrap()
                .total_cmp(&b.rmse_without_px.unwrap())
        })
        .unwrap();
    assert_eq!(
        best.index, 13,
        "leaving the bad point out should improve the RMSE most"
    );
    assert!(best.predicted_px.unwrap() > 5.0);
}

#[test]
fn bootstrap_intervals_are_seeded_and_plausible() {
    let (cams, _, t) = project_all(31, 3, 60, 0.5);
    let mut a = reconstruct(&cams, &t, &Silent).unwrap();
    let mut b = a.clone();
    let mut c = a.clone();
    let opts = CiOptions {
        draws: 250,
        seed: 5,
    };
    bootstrap_ci(&cams, &t, &mut a, opts, &Silent).unwrap();
    bootstrap_ci(&cams, &t, &mut b, opts, &Silent).unwrap();
    bootstrap_ci(&cams, &t, &mut c, CiOptions { seed: 6, ..opts }, &Silent).unwrap();
    assert_eq!(a.ci, b.ci);
    assert_ne!(a.ci, c.ci);
    for f in 0..60 {
        let ci = a.ci(0, f).unwrap();
        assert!(
            ci.iter().all(|v| v.is_finite() && *v > 0.0 && *v < 0.05),
            "{ci:?}"
        );
    }
}

#[test]
fn fractional_offsets_interpolate_linearly_and_camera_rows_shift() {
    let mut t = Tracks2d::new(vec!["p".into()], 2, 10);
    for f in 0..10 {
        t.set(0, 0, f, [f as f64, 2.0 * f as f64], Provenance::Measured);
        t.set(0, 1, f, [10.0 * f as f64, 0.0], Provenance::Measured);
    }
    let off = Offsets {
        n_cameras: 2,
        rows: vec![vec![0.0, 2.25]],
    };
    let m = apply_offsets(&t, &off, OffsetRows::Master).unwrap();
    assert_eq!(m.get(0, 0, 4), Some([4.0, 8.0]));
    assert_eq!(m.get(0, 1, 4), Some([42.5, 0.0])); // only the .25 applies
    assert_eq!(m.get(0, 1, 9), Some([92.5, 0.0])); // extrapolated past the end, as DLTdv
    let c = apply_offsets(&t, &off, OffsetRows::Camera).unwrap();
    assert_eq!(c.get(0, 1, 4), Some([62.5, 0.0])); // frame 4 + 2.25
    assert_eq!(c.get(0, 1, 8), None); // camera frame 10.25 does not exist
}

#[test]
fn distorted_points_are_undistorted_before_reconstruction() {
    use wingfit_core::capture::Distortion;
    let mut cams = random_cameras(3, 41);
    for (k, c) in cams.iter_mut().enumerate() {
        c.distortion = Some(Distortion {
            fx: 1500.0,
            fy: 1500.0,
            cx: 640.0,
            cy: 512.0,
            k1: -0.2 + 0.05 * k as f64,
            k2: 0.05,
            p1: 0.0005,
            p2: -0.0003,
            k3: 0.0,
        });
    }
    let pts = random_points(100, 42);
    let mut t = Tracks2d::new(vec!["p".into()], 3, pts.len());
    for (f, x) in pts.iter().enumerate() {
        for (c, cam) in cams.iter().enumerate() {
            t.set(0, c, f, cam.project_raw(*x), Provenance::Measured);
        }
    }
    let r = reconstruct(&cams, &t, &Silent).unwrap();
    for (f, x) in pts.iter().enumerate() {
        let e = (0..3)
            .map(|k| (r.get(0, f).xyz[k] - x[k]).abs())
            .fold(0.0, f64::max);
        assert!(e < 1e-9, "frame {f}: {e:e} m");
    }
    // Without undistortion the same points are off: the test would notice a skipped step.
    let plain: Vec<_> = cams
        .iter()
        .cloned()
        .map(|mut c| {
            c.distortion = None;
            c
        })
        .collect();
    let r = reconstruct(&plain, &t, &Silent).unwrap();
    let worst = (0..pts.len())
        .map(|f| {
            (0..3)
                .map(|k| (r.get(0, f).xyz[k] - pts[f][k]).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(worst > 1e-3, "distortion made no difference ({worst:e} m)");
}
