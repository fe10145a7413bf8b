//! A session's calibration diagnostics (`[calibration]`, a fit's calibration.json): each camera
//! calibrated afresh from the calibration object and its digitised points, with per-point residuals
//! and the leave-one-out diagnostic, beside how the session's own DLT coefficients (the ones the
//! capture is reconstructed with) reproject the same points, which says whether the coefficients in
//! use are this calibration's.
//! It owns the report and how its numbers are gathered; the solve is `capture::calibrate`'s and the
//! CSV readers `formats::calib`'s, as `wingfit calibrate` uses them.

use serde::Serialize;

use crate::capture::{Camera, Dlt, ImageConvention, calibrate_camera};
use crate::error::{Error, Result};
use crate::formats::calib;
use crate::formats::toml_lines::line_of;
use crate::progress::Progress;
use crate::session::{CalibrationTable, Input, Session, SessionFile};

/// What `note` says in calibration.json: which error is which.
const NOTE: &str = "errors in pixels, in each camera's image convention, after undistorting the digitised points when the camera has a lens: rmse_px is the Euclidean RMS over points, rmse_component_px the RMS over u and v components (easyWand's dltRMSE); session_dlt_* are the same points under the DLT coefficients the capture is reconstructed with";

/// The calibration diagnostics of a session: calibration.json's content.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationReport {
    /// The calibration object's file, as the session resolved it.
    pub object: String,
    /// The length unit of the object's coordinates and of the coefficients: the session's `units`.
    pub units: &'static str,
    /// How the errors are measured (Euclidean or per component, which coefficients).
    pub note: &'static str,
    /// One per camera, in the DLT file's column order.
    pub cameras: Vec<CameraCalibrationReport>,
}

/// One camera calibrated from the calibration object, and the session's coefficients checked
/// against the same points.
#[derive(Debug, Clone, Serialize)]
pub struct CameraCalibrationReport {
    /// The camera's name: its `[[camera]]` name, else `camN`.
    pub camera: String,
    /// Its digitised control points' file.
    pub image_file: String,
    /// The image convention the points, and both sets of coefficients, are in.
    pub convention: ImageConvention,
    /// The digitised points were undistorted with the camera's lens first, as reconstruction
    /// undistorts the tracks, because the DLT maps to ideal image points.
    pub undistorted: bool,
    /// The control points used: those the camera sees.
    pub points_used: usize,
    /// The coefficients calibrated from these points (L1..L11).
    pub dlt: Dlt,
    /// Euclidean RMS reprojection error of the calibration over its points, pixels.
    pub rmse_px: f64,
    /// easyWand's dltRMSE, `rmse_px / sqrt(2)`, pixels.
    pub rmse_component_px: f64,
    /// Euclidean RMS error of the same points under the session's coefficients, pixels: close to
    /// `rmse_px` when the coefficients in use are this calibration's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub session_dlt_rmse_px: Option<f64>,
    /// The largest of those errors, pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub session_dlt_max_px: Option<f64>,
    /// RMS distance between where the session's coefficients and this calibration put each
    /// control point, pixels: near 0 when they are the same camera, whatever the digitising noise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub session_dlt_shift_rmse_px: Option<f64>,
    /// One per control point used, in object order.
    pub points: Vec<CalibrationPoint>,
}

/// One control point of one camera.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationPoint {
    /// The point's data row in the object file, from 0 (`wingfit calibrate` prints it plus 1).
    pub index: usize,
    /// Its name in the object file, when the file has a `name` column.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Its reprojection error under the calibration from all points, pixels.
    pub residual_px: f64,
    /// The Euclidean RMS of the other points when the camera is calibrated without this one,
    /// pixels: far below the others' when this point is the bad one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rmse_without_px: Option<f64>,
    /// Its error under the calibration made without it (a cross-validated residual), pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_px: Option<f64>,
    /// Its reprojection error under the session's coefficients, pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub session_dlt_px: Option<f64>,
}

impl CalibrationReport {
    /// calibration.json's text: pretty JSON ending in a newline.
    pub fn to_json(&self) -> Result<String> {
        let mut text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid(format!("calibration.json: {e}")))?;
        text.push('\n');
        Ok(text)
    }
}

/// The calibration diagnostics of `session` for its `cameras` (one per DLT column, as
/// `session_cameras` makes them); None when the session has no `[calibration]`. Each camera is
/// calibrated with leave-one-out (reported to `progress`). Err when the image files are not one
/// per camera or a file is missing (both naming the session's line and key), a file cannot be
/// read, an image file has another number of rows than the object has points, or a camera's
/// points cannot determine a DLT.
pub fn calibration_report(
    session: &Session,
    cameras: &[Camera],
    progress: &dyn Progress,
) -> Result<Option<CalibrationReport>> {
    let Some(files) = &session.calibration else {
        return Ok(None);
    };
    if files.images.len() != cameras.len() {
        // The DLT file decides the number of cameras, so this is checked here, not when the
        // session is loaded.
        let line =
            written(session).and_then(|(t, _)| super::table_key_line(&t, "calibration", "images"));
        let of = match &session.input {
            Input::TwoD { dlt, .. } => format!("the DLT coefficients ({})", dlt.display()),
            Input::ThreeD { .. } => "a 3D capture".to_owned(),
        };
        return Err(Error::parse(
            &session.path,
            line,
            Some("calibration.images"),
            format!(
                "{} image files for the {} cameras of {of}; give one per camera, in the DLT file's column order",
                files.images.len(),
                cameras.len()
            ),
        ));
    }
    check_file(session, &files.object, None)?;
    for (k, p) in files.images.iter().enumerate() {
        check_file(session, p, Some(k))?;
    }
    let object = calib::read_object(&files.object)?;
    let names: Vec<Option<String>> = object
        .names
        .iter()
        .enumerate()
        // The reader names an unnamed point by its row number; a name that says only that is
        // left out, as the index already says it.
        .map(|(i, n)| (*n != (i + 1).to_string()).then(|| n.clone()))
        .collect();
    let mut reports = Vec::with_capacity(cameras.len());
    for (camera, path) in cameras.iter().zip(&files.images) {
        let raw = calib::read_image(path)?;
        if raw.len() != object.points.len() {
            return Err(Error::parse(
                path,
                None,
                None,
                format!(
                    "{} image points, but {} has {} control points (one row per control point, NaN where hidden)",
                    raw.len(),
                    files.object.display(),
                    object.points.len()
                ),
            ));
        }
        let image: Vec<Option<[f64; 2]>> = raw
            .iter()
            .map(|p| p.map(|uv| camera.undistort(uv)))
            .collect();
        let cal = calibrate_camera(&object.points, &image, true, progress).map_err(|e| {
            Error::invalid(format!(
                "{}: calibrating camera `{}` from {}: {e}",
                session.path.display(),
                camera.name,
                path.display()
            ))
        })?;
        if !(cal.rmse_px.is_finite() && cal.points.iter().all(|p| p.residual_px.is_finite())) {
            return Err(Error::invalid(format!(
                "{}: calibrating camera `{}` from {}: the calibration is degenerate (a control point lies on the camera's principal plane)",
                session.path.display(),
                camera.name,
                path.display()
            )));
        }
        let mut session_err = Vec::with_capacity(cal.points.len());
        let mut shift = Vec::with_capacity(cal.points.len());
        let points = cal
            .points
            .iter()
            .map(|p| {
                let x = object.points[p.index];
                let at = camera.dlt.project(x);
                let e = image[p.index].and_then(|uv| finite(dist(at, uv)));
                session_err.push(e);
                shift.push(finite(dist(at, cal.dlt.project(x))));
                CalibrationPoint {
                    index: p.index,
                    name: names[p.index].clone(),
                    residual_px: p.residual_px,
                    rmse_without_px: p.rmse_without_px.and_then(finite),
                    predicted_px: p.predicted_px.and_then(finite),
                    session_dlt_px: e,
                }
            })
            .collect();
        reports.push(CameraCalibrationReport {
            camera: camera.name.clone(),
            image_file: path.display().to_string(),
            convention: camera.convention,
            undistorted: camera.distortion.is_some_and(|d| !d.is_identity()),
            points_used: cal.n_points,
            dlt: cal.dlt,
            rmse_px: cal.rmse_px,
            rmse_component_px: cal.rmse_component_px,
            session_dlt_rmse_px: all(&session_err).and_then(|v| rms(&v)),
            session_dlt_max_px: all(&session_err).and_then(|v| v.into_iter().reduce(f64::max)),
            session_dlt_shift_rmse_px: all(&shift).and_then(|v| rms(&v)),
            points,
        });
    }
    Ok(Some(CalibrationReport {
        object: files.object.display().to_string(),
        units: session.units.as_str(),
        note: NOTE,
        cameras: reports,
    }))
}

/// The session's text and its `[calibration]` as written, with each path's place, read again
/// for an error found when it is run to give the line; None when the file no longer reads as a session with one
/// (it changed since it was loaded), and the errors then give no line.
fn written(session: &Session) -> Option<(String, CalibrationTable)> {
    let text = crate::formats::read_text(&session.path).ok()?;
    let file: SessionFile = toml::from_str(&text).ok()?;
    Some((text, file.calibration?))
}

/// Ok when `path`, the object (`image` None) or image file `image`, is a file; else Err naming
/// the session, the line and key of the path, and the path as written and as resolved.
fn check_file(session: &Session, path: &std::path::Path, image: Option<usize>) -> Result<()> {
    let why = match std::fs::metadata(path) {
        Ok(m) if m.is_file() => return Ok(()),
        Ok(_) => "is not a file".to_owned(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => "does not exist".to_owned(),
        Err(e) => format!("cannot be read ({e})"),
    };
    let key = match image {
        None => "calibration.object".to_owned(),
        Some(k) => format!("calibration.images[{k}]"),
    };
    let place = written(session).and_then(|(text, c)| {
        let p = match image {
            None => Some(c.object),
            Some(k) => c.images.into_iter().nth(k),
        }?;
        Some((line_of(&text, p.span().start), p.into_inner()))
    });
    let (line, as_written) = match place {
        Some((line, p)) => (Some(line), format!("`{p}` ")),
        None => (None, String::new()),
    };
    Err(Error::parse(
        &session.path,
        line,
        Some(&key),
        format!("{as_written}({}) {why}", path.display()),
    ))
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Every error, or None when any is missing: a summary over part of the points would not be
/// comparable with the calibration's.
fn all(e: &[Option<f64>]) -> Option<Vec<f64>> {
    e.iter()
        .copied()
        .collect::<Option<Vec<f64>>>()
        .filter(|v| !v.is_empty())
}

fn rms(v: &[f64]) -> Option<f64> {
    finite((v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use super::*;
    use crate::formats::dltdv;
    use crate::progress::Silent;
    use crate::session::{CalibrationTable, SessionFile, session_cameras};

    fn sample() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/sample")
    }

    /// A path inside a TOML literal string.
    fn lit(p: &Path) -> String {
        format!("'{}'", p.display())
    }

    /// The session's cameras, as a run makes them from its DLT file: named by its `[[camera]]`
    /// tables, else `camN` in the default convention.
    fn cameras(s: &Session) -> Vec<Camera> {
        let Input::TwoD { dlt, .. } = &s.input else {
            panic!("a 2D session")
        };
        let dlts = dltdv::read_coefficients(dlt).unwrap();
        if s.cameras.is_empty() {
            return dlts
                .iter()
                .enumerate()
                .map(|(k, d)| Camera::new(format!("cam{}", k + 1), *d))
                .collect();
        }
        session_cameras(s, &dlts).unwrap()
    }

    /// A session in `dir` reconstructing the sample's tracks, with `camera_tables` of the
    /// sample's two `[[camera]]` tables and `extra` (its `[calibration]`) after the capture.
    fn session_text(camera_tables: bool, extra: &str) -> String {
        let s = sample();
        let mut t = format!(
            "fps = 500\nunits = \"m\"\nup = \"+z\"\n[capture]\ndlt = {}\nxypts = {}\n{extra}[markers]\nwrist = \"wrist\"\n",
            lit(&s.join("cal_dltCoefs.csv")),
            lit(&s.join("trial_xypts.csv"))
        );
        if camera_tables {
            t.push_str(
                "[[camera]]\nname = \"side\"\nimage_size = [1280, 1024]\n\
                 [[camera]]\nname = \"rear\"\nimage_size = [1280, 1024]\n",
            );
        }
        t
    }

    fn calibration_table(images: &[PathBuf]) -> String {
        format!(
            "[calibration]\nobject = {}\nimages = [{}]\n",
            lit(&sample().join("calib_object.csv")),
            images.iter().map(|p| lit(p)).collect::<Vec<_>>().join(", ")
        )
    }

    fn sample_images() -> Vec<PathBuf> {
        vec![
            sample().join("calib_cam1.csv"),
            sample().join("calib_cam2.csv"),
        ]
    }

    /// Loads `text` as `dir`/bad_session.toml: the error's message.
    fn load_err(dir: &Path, text: &str) -> String {
        let p = dir.join("bad_session.toml");
        std::fs::write(&p, text).unwrap();
        Session::load(&p).unwrap_err().to_string()
    }

    /// The 1-based line of the first line of `text` that starts with `start`.
    fn line(text: &str, start: &str) -> usize {
        text.lines().position(|l| l.starts_with(start)).unwrap() + 1
    }

    fn assert_names(e: &str, line: usize, key: &str, what: &str) {
        assert!(
            e.contains("bad_session.toml")
                && e.contains(&format!("line {line},"))
                && e.contains(&format!("field `{key}`"))
                && e.contains(what),
            "wanted line {line}, `{key}` and `{what}` in: {e}"
        );
    }

    #[test]
    fn the_sample_names_its_calibration_files() {
        let s = Session::load(&sample().join("session.toml")).unwrap();
        let c = s
            .calibration
            .as_ref()
            .expect("the sample has [calibration]");
        assert_eq!(c.object, sample().join("calib_object.csv"));
        assert_eq!(c.images, sample_images());
        assert_eq!(c.paths().len(), 3);
        // A session without the table has none, and no report.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("plain.toml");
        std::fs::write(&p, session_text(true, "")).unwrap();
        let plain = Session::load(&p).unwrap();
        assert!(plain.calibration.is_none());
        assert!(
            calibration_report(&plain, &cameras(&plain), &Silent)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn the_table_written_reads_back() {
        let file = SessionFile::<String, toml::Value> {
            fps: 500.0,
            units: "m".into(),
            up: "+z".into(),
            rig: None,
            mirror: false,
            solver: Default::default(),
            capture: toml::from_str("dlt = \"cal_dltCoefs.csv\"\nxypts = \"trial_xypts.csv\"")
                .unwrap(),
            calibration: Some(CalibrationTable {
                object: "calib_object.csv".into(),
                images: vec!["calib_cam1.csv".into(), "calib_cam2.csv".into()],
            }),
            camera: Vec::new(),
            body: None,
            markers: [("wrist".to_owned(), "wrist".to_owned())].into(),
            wings: None,
        };
        let text = file.to_toml("").unwrap();
        assert!(
            text.contains(
                "[calibration]\nobject = \"calib_object.csv\"\nimages = [\"calib_cam1.csv\", \"calib_cam2.csv\"]\n"
            ),
            "{text}"
        );
        // Written beside the sample's files, it resolves to them.
        let dir = tempfile::tempdir().unwrap();
        let copy = dir.path().join("session.toml");
        std::fs::write(&copy, &text).unwrap();
        for f in ["calib_object.csv", "calib_cam1.csv", "calib_cam2.csv"] {
            std::fs::copy(sample().join(f), dir.path().join(f)).unwrap();
        }
        let s = Session::load(&copy).unwrap();
        assert_eq!(
            s.calibration.unwrap().images,
            [
                dir.path().join("calib_cam1.csv"),
                dir.path().join("calib_cam2.csv")
            ]
        );
    }

    #[test]
    fn a_3d_capture_cannot_have_a_calibration() {
        let dir = tempfile::tempdir().unwrap();
        let text = format!(
            "fps = 500\nunits = \"m\"\nup = \"+z\"\n[capture]\nxyzpts = {}\n{}[markers]\nwrist = \"wrist\"\n",
            lit(&sample().join("truth_xyzpts.csv")),
            calibration_table(&sample_images())
        );
        let e = load_err(dir.path(), &text);
        assert_names(
            &e,
            line(&text, "[calibration]"),
            "calibration",
            "no cameras or DLT coefficients",
        );
    }

    #[test]
    fn image_files_not_one_per_camera_are_refused_at_load() {
        let dir = tempfile::tempdir().unwrap();
        // One file is never enough for a 2D capture, cameras given or not.
        let text = session_text(false, &calibration_table(&sample_images()[..1]));
        let e = load_err(dir.path(), &text);
        assert_names(
            &e,
            line(&text, "images"),
            "calibration.images",
            "1 image file(s)",
        );
        // Three files for two DeepLabCut files, which are one per camera.
        let three = [sample_images(), vec![sample().join("calib_cam1.csv")]].concat();
        let text = format!(
            "fps = 500\nunits = \"m\"\nup = \"+z\"\n[capture]\ndlt = \"c.csv\"\ndlc = [\"a.csv\", \"b.csv\"]\n{}[markers]\nwrist = \"wrist\"\n",
            calibration_table(&three)
        );
        let e = load_err(dir.path(), &text);
        assert_names(
            &e,
            line(&text, "images"),
            "calibration.images",
            "3 image files, but the capture has 2 DeepLabCut files (`dlc`)",
        );
    }

    /// Loads `text` as `dir`/bad_session.toml, which must load, and runs its calibration: the
    /// error's message.
    fn report_err(dir: &Path, text: &str) -> String {
        let p = dir.join("bad_session.toml");
        std::fs::write(&p, text).unwrap();
        let s = Session::load(&p).unwrap();
        calibration_report(&s, &cameras(&s), &Silent)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_missing_file_is_named_with_its_line_and_key_when_run() {
        let dir = tempfile::tempdir().unwrap();
        let text = session_text(true, &calibration_table(&sample_images()))
            .replace("calib_object.csv", "no_such_object.csv");
        let e = report_err(dir.path(), &text);
        assert_names(
            &e,
            line(&text, "object"),
            "calibration.object",
            "no_such_object.csv",
        );
        assert!(e.contains("does not exist"), "{e}");
        // The second image, on its own line of a multi-line array.
        let text = session_text(
            true,
            &format!(
                "[calibration]\nobject = {}\nimages = [\n  {},\n  'calib_cam9.csv',\n]\n",
                lit(&sample().join("calib_object.csv")),
                lit(&sample().join("calib_cam1.csv"))
            ),
        );
        let e = report_err(dir.path(), &text);
        assert_names(
            &e,
            line(&text, "  'calib_cam9.csv'"),
            "calibration.images[1]",
            "`calib_cam9.csv`",
        );
        // Relative to the session's folder: the resolved path is in the message.
        assert!(
            e.contains(&dir.path().join("calib_cam9.csv").display().to_string()),
            "{e}"
        );
        // A folder is not a file.
        let text = session_text(true, &calibration_table(&sample_images()))
            .replace(&lit(&sample().join("calib_object.csv")), "'.'");
        let e = report_err(dir.path(), &text);
        assert_names(
            &e,
            line(&text, "object"),
            "calibration.object",
            "is not a file",
        );
    }

    #[test]
    fn an_unknown_key_in_the_table_gives_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let table = calibration_table(&sample_images()).replacen(
            "object =",
            "leave_one_out = true\nobject =",
            1,
        );
        let text = session_text(true, &table);
        let e = load_err(dir.path(), &text);
        let l = line(&text, "leave_one_out");
        assert!(
            e.contains("bad_session.toml")
                && e.contains(&format!("line {l}"))
                && e.contains("unknown field `leave_one_out`"),
            "{e}"
        );
    }

    #[test]
    fn image_files_not_one_per_dlt_column_are_refused_when_run() {
        // The DLT file decides the number of cameras: 3 images load, with or without [[camera]]
        // tables, and the report refuses them.
        let dir = tempfile::tempdir().unwrap();
        let three = [sample_images(), vec![sample().join("calib_cam1.csv")]].concat();
        for tables in [false, true] {
            let text = session_text(tables, &calibration_table(&three));
            let e = report_err(dir.path(), &text);
            assert_names(
                &e,
                line(&text, "images"),
                "calibration.images",
                "3 image files for the 2 cameras of the DLT coefficients",
            );
            assert!(e.contains("cal_dltCoefs.csv"), "{e}");
        }
    }

    #[test]
    fn an_image_file_of_another_length_than_the_object_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let short = dir.path().join("short_cam2.csv");
        let text = std::fs::read_to_string(sample().join("calib_cam2.csv")).unwrap();
        let kept: Vec<&str> = text.lines().take(20).collect();
        std::fs::write(&short, kept.join("\n") + "\n").unwrap();
        let p = dir.path().join("session.toml");
        std::fs::write(
            &p,
            session_text(
                true,
                &calibration_table(&[sample_images()[0].clone(), short]),
            ),
        )
        .unwrap();
        let s = Session::load(&p).unwrap();
        let e = calibration_report(&s, &cameras(&s), &Silent)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("short_cam2.csv")
                && e.contains("19 image points")
                && e.contains("27 control points"),
            "{e}"
        );
    }

    fn report_of(session: &Path) -> CalibrationReport {
        let s = Session::load(session).unwrap();
        calibration_report(&s, &cameras(&s), &Silent)
            .unwrap()
            .expect("a [calibration]")
    }

    #[test]
    fn the_sample_calibrates_within_a_pixel_and_matches_its_coefficients() {
        let r = report_of(&sample().join("session.toml"));
        assert_eq!(r.units, "m");
        assert_eq!(
            r.cameras
                .iter()
                .map(|c| c.camera.as_str())
                .collect::<Vec<_>>(),
            ["side", "rear"]
        );
        for c in &r.cameras {
            let session_rmse = c.session_dlt_rmse_px.unwrap();
            let shift = c.session_dlt_shift_rmse_px.unwrap();
            println!(
                "{}: {} points, calibration RMSE {:.4} px, session DLT {:.4} px (max {:.4}), shift {:.4} px",
                c.camera,
                c.points_used,
                c.rmse_px,
                session_rmse,
                c.session_dlt_max_px.unwrap(),
                shift
            );
            assert_eq!(c.points_used, 27);
            assert_eq!(c.points.len(), 27);
            assert!(c.rmse_px > 0.0 && c.rmse_px < 1.0, "{}", c.rmse_px);
            // The sample's coefficients are the cameras the points were made with: they fit the
            // points about as well as the fresh calibration (which fits their noise, so a little
            // better), and put the control points where it does to a fraction of the noise.
            assert!(
                session_rmse >= c.rmse_px * 0.999,
                "{session_rmse} {}",
                c.rmse_px
            );
            assert!(
                session_rmse < c.rmse_px * 1.5,
                "{session_rmse} {}",
                c.rmse_px
            );
            assert!(shift < c.rmse_px, "{shift} {}", c.rmse_px);
            // The object names its points c1..c27.
            assert_eq!(c.points[4].name.as_deref(), Some("c5"));
            assert!(
                c.points
                    .iter()
                    .all(|p| p.rmse_without_px.is_some() && p.predicted_px.is_some())
            );
            assert!(!c.undistorted);
        }
        let json = r.to_json().unwrap();
        assert!(!json.contains("null") && !json.contains("NaN"), "{json}");
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["cameras"][1]["points"].as_array().unwrap().len(), 27);

        // Coefficients that are not this calibration's (the DLT columns swapped) fit as badly as
        // they are wrong, while the fresh calibration is the same.
        let s = Session::load(&sample().join("session.toml")).unwrap();
        let mut swapped = cameras(&s);
        let first = swapped[0].dlt;
        swapped[0].dlt = swapped[1].dlt;
        swapped[1].dlt = first;
        let bad = calibration_report(&s, &swapped, &Silent).unwrap().unwrap();
        for (b, good) in bad.cameras.iter().zip(&r.cameras) {
            let e = b.session_dlt_rmse_px.unwrap();
            println!(
                "{} with the other camera's coefficients: {e:.1} px",
                b.camera
            );
            assert_eq!(b.rmse_px, good.rmse_px);
            assert!(e > 50.0 * good.rmse_px, "{e}");
            assert!(b.session_dlt_shift_rmse_px.unwrap() > 50.0 * good.rmse_px);
        }
    }

    #[test]
    fn a_runs_cameras_give_the_same_report() {
        // What a fit directory's calibration.json is made from: the run's own cameras.
        let s = Session::load(&sample().join("session.toml")).unwrap();
        let run = s
            .run(&crate::pipeline::RunOptions::default(), &Silent)
            .unwrap();
        let from_run = calibration_report(&run.session, &run.cameras, &Silent)
            .unwrap()
            .unwrap();
        let direct = report_of(&sample().join("session.toml"));
        assert_eq!(from_run.to_json().unwrap(), direct.to_json().unwrap());
    }

    #[test]
    fn a_point_clicked_20_px_off_stands_out_in_the_leave_one_out() {
        let dir = tempfile::tempdir().unwrap();
        let moved = 4;
        let text = std::fs::read_to_string(sample().join("calib_cam2.csv")).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        // Row 0 is the header.
        let uv: Vec<f64> = lines[moved + 1]
            .split(',')
            .map(|c| c.parse().unwrap())
            .collect();
        lines[moved + 1] = format!("{},{}", uv[0] + 20.0, uv[1]);
        let cam2 = dir.path().join("calib_cam2.csv");
        std::fs::write(&cam2, lines.join("\n") + "\n").unwrap();
        let p = dir.path().join("session.toml");
        std::fs::write(
            &p,
            session_text(
                true,
                &calibration_table(&[sample_images()[0].clone(), cam2]),
            ),
        )
        .unwrap();
        let r = report_of(&p);
        let c = &r.cameras[1];
        let without: Vec<f64> = c
            .points
            .iter()
            .map(|p| p.rmse_without_px.unwrap())
            .collect();
        let predicted: Vec<f64> = c.points.iter().map(|p| p.predicted_px.unwrap()).collect();
        let others = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .enumerate()
                .filter(|(i, _)| *i != moved)
                .map(|(_, x)| *x)
                .collect()
        };
        let least_other = others(&without).into_iter().reduce(f64::min).unwrap();
        let most_other = others(&predicted).into_iter().reduce(f64::max).unwrap();
        println!(
            "moved point: RMSE without it {:.3} px (others at least {least_other:.3}), its predicted error {:.3} px (others at most {most_other:.3}); calibration RMSE {:.3} px",
            without[moved], predicted[moved], c.rmse_px
        );
        assert_eq!(c.points[moved].index, moved);
        assert!(without[moved] < 0.5 * least_other, "{without:?}");
        assert!(predicted[moved] > 3.0 * most_other, "{predicted:?}");
        // The full calibration spreads the error over the points; left out, the point's error is
        // the 20 px it was moved by, give or take the noise.
        assert!(
            (predicted[moved] - 20.0).abs() < 3.0,
            "{}",
            predicted[moved]
        );
        // The session's coefficients are the true camera: they see the 20 px too.
        let at = c.points[moved].session_dlt_px.unwrap();
        assert!((at - 20.0).abs() < 3.0, "{at}");
        // The other camera is untouched.
        assert!(r.cameras[0].rmse_px < 1.0);
    }
}
