//! The capture report: one self-contained HTML page of the study's figures for a fit directory
//! (`wingfit report DIR`, and `wingfit run` beside report.json). It owns reading what the
//! figures need from the directory (`ReportData`) and putting the page together; the figures are
//! `sections`', the charts `plot`'s, the markup `page`'s. The overlay frames come in as PNG
//! bytes from the caller, which has the session and its footage.
//!
//! Every number a figure shows from report.json is carried in its `data-values` under the JSON
//! Pointer it came from, so that the page can be checked against the report; the numbers the
//! figures draw come from the directory's CSVs.

mod page;
mod plot;
mod sections;
mod thin;

use std::path::{Path, PathBuf};

use serde_json::Value;
use wingfit_core::formats::{fit_dir, read_numeric_csv};

use crate::scene::fitdir::FitDir;
use crate::{Error, Result};

/// A numeric CSV of the fit directory: column names and rows.
pub type Table = (Vec<String>, Vec<Vec<f64>>);

/// The fit a report draws: its own, read for it (`ReportData::load`), or lent by a caller that
/// exports the same fit meanwhile (`wingfit run`).
pub enum Fit<'a> {
    /// Read for the report.
    Own(Box<FitDir>),
    /// The caller's.
    Lent(&'a FitDir),
}

impl std::ops::Deref for Fit<'_> {
    type Target = FitDir;
    fn deref(&self) -> &FitDir {
        match self {
            Fit::Own(f) => f,
            Fit::Lent(f) => f,
        }
    }
}

/// What the report reads of a fit directory.
pub struct ReportData<'a> {
    /// The fit directory's joints, markers, feathers and rig.
    pub fit: Fit<'a>,
    /// report.json, whole.
    pub report: Value,
    /// kinematics.csv: the joint angles per frame.
    pub kinematics: Table,
    /// mesh.csv: the marker mesh's area and span per frame, when the directory has it.
    pub mesh: Option<Table>,
    /// residuals.csv: each camera's reprojection error per frame, when the capture was 2D.
    pub reprojection: Option<Table>,
    /// marker_residuals.csv: each marker's fitted-to-measured distance per frame.
    pub marker_residuals: Option<Table>,
}

/// One camera's overlay frame, drawn by the caller over its footage.
pub struct OverlayFrame {
    /// The camera's name in the session.
    pub camera: String,
    /// The capture frame drawn (from 0).
    pub frame: usize,
    /// The drawing, PNG.
    pub png: Vec<u8>,
}

impl<'a> ReportData<'a> {
    /// Reads a fit directory for its report, checking it against its manifest. Err names the
    /// file that is missing or from another wingfit (a report.json of another `report_version`).
    pub fn load(dir: &Path) -> Result<ReportData<'static>> {
        ReportData::of_fit(Fit::Own(Box::new(FitDir::load(dir)?)), dir)
    }

    /// The report's data of `fit`, read from `dir`: report.json whole and the CSVs the figures
    /// draw. `wingfit run` passes the fit directory it has just read back from its staging
    /// folder, so that nothing is read twice.
    pub fn of_fit(fit: Fit<'a>, dir: &Path) -> Result<ReportData<'a>> {
        let report_path = dir.join("report.json");
        let text = std::fs::read_to_string(&report_path).map_err(|e| Error::Input {
            path: report_path.clone(),
            message: e.to_string(),
        })?;
        let report: Value = serde_json::from_str(&text).map_err(|e| Error::Input {
            path: report_path.clone(),
            message: format!("not JSON: {e}"),
        })?;
        // FitDir refuses a newer report; an older one lacks what the figures read.
        let version = report["report_version"].as_u64().unwrap_or(0);
        if version != u64::from(fit_dir::REPORT_VERSION) {
            return Err(Error::Input {
                path: report_path,
                message: format!(
                    "report_version {version} is not the version this wingfit reports on ({}): run `wingfit run` again to remake the fit directory",
                    fit_dir::REPORT_VERSION
                ),
            });
        }
        let optional = |name: &str| -> Result<Option<Table>> {
            let p: PathBuf = dir.join(name);
            if p.is_file() {
                Ok(Some(read_numeric_csv(&p)?))
            } else {
                Ok(None)
            }
        };
        let kinematics = optional("kinematics.csv")?.ok_or_else(|| Error::Input {
            path: dir.join("kinematics.csv"),
            message: "missing: the report's angles come from it (rerun `wingfit run`)".into(),
        })?;
        Ok(ReportData {
            kinematics,
            mesh: optional("mesh.csv")?,
            reprojection: optional("residuals.csv")?,
            marker_residuals: optional("marker_residuals.csv")?,
            fit,
            report,
        })
    }

    /// The fit directory's files the report reads: what it must not write over.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let dir = &self.fit.path;
        let mut v = self.fit.inputs();
        for f in [
            "kinematics.csv",
            "mesh.csv",
            "residuals.csv",
            "marker_residuals.csv",
        ] {
            v.push(dir.join(f));
        }
        v
    }
}

/// The report page for `data`, with one overlay frame per camera that has footage; `note` says
/// why there are none, when there are none.
pub fn render(data: &ReportData, overlays: &[OverlayFrame], note: Option<&str>) -> Result<String> {
    let sections = sections::all(data, overlays, note)?;
    let r = &data.report;
    let frames = r["frames"].as_u64().unwrap_or(0);
    let fps = r["fps"].as_f64().unwrap_or(0.0);
    let subtitle = format!(
        "{} · {frames} frames at {fps} fps · {} solver · {} wing · wingfit {}",
        data.fit.path.display(),
        data.fit.solver,
        r["side"].as_str().unwrap_or("?"),
        env!("CARGO_PKG_VERSION")
    );
    Ok(page::document(
        "wingfit capture report",
        &subtitle,
        &sections,
    ))
}
