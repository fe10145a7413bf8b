//! The starling's DLT cameras decomposed: what is left over when each is made a pinhole camera.

mod common;

use wingfit_core::capture::{decompose, pinhole_error};
use wingfit_core::formats::dltdv;

#[test]
fn starling_cameras_as_pinholes() {
    let Some(d) = common::data("starling-windtunnel") else {
        return;
    };
    let dlts = dltdv::read_coefficients(&d.join("calib_02_dltCoefs.csv")).unwrap();
    let mut rdr = csv::Reader::from_path(d.join("calib_02_easyWand_frame5_with_uv.csv")).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let pts: Vec<[f64; 3]> = rdr
        .records()
        .map(|r| r.unwrap())
        .map(|r| ["X", "Y", "Z"].map(|k| r[col(k)].parse::<f64>().unwrap_or(f64::NAN)))
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .collect();
    assert_eq!(pts.len(), 271);
    for (c, dlt) in dlts.iter().enumerate() {
        let dc = decompose(dlt).unwrap();
        let (rms, worst) = pinhole_error(dlt, &dc, &pts);
        println!(
            "camera {}: f {:.1}/{:.1} px, skew {:.3} px, aspect {:.5}, pinhole leftover RMS {:.4} px, worst {:.4} px",
            c + 1,
            dc.fx,
            dc.fy,
            dc.skew,
            dc.pixel_aspect,
            rms,
            worst
        );
        assert!(dc.fx > 0.0 && dc.fy > 0.0 && rms.is_finite());
        assert!(
            worst < 0.5,
            "camera {}: the pinhole camera is {worst} px from the DLT",
            c + 1
        );
    }
}
