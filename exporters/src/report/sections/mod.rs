//! The report's sections in page order, each a figure or two with its reading: what was captured
//! and how well (`capture`: coverage, reprojection, calibration, bone lengths, fit residuals) and
//! how the wing moved (`motion`: angles with their bands, the wingbeat, the frozen trajectories,
//! the marker mesh, the overlays). It owns the helpers both share.

mod capture;
mod motion;

use serde_json::{Map, Value};

use super::page::Section;
use super::{OverlayFrame, ReportData, Table};
use crate::Result;

/// Every section, in page order.
pub fn all(d: &ReportData, overlays: &[OverlayFrame], note: Option<&str>) -> Result<Vec<Section>> {
    Ok(vec![
        capture::capture(d)?,
        capture::calibration(d)?,
        capture::bones(d)?,
        capture::residuals(d)?,
        motion::angles(d)?,
        motion::wingbeat(d)?,
        motion::trajectories(d)?,
        motion::mesh(d)?,
        motion::overlay(overlays, note),
    ])
}

/// The four angles of kinematics.csv and report.json, with their labels.
pub const ANGLES: [(&str, &str); 4] = [
    ("humerus_elevation_deg", "humerus elevation (deg)"),
    ("humerus_protraction_deg", "humerus protraction (deg)"),
    ("elbow_deg", "elbow (deg)"),
    ("wrist_deg", "wrist (deg)"),
];

/// The capture's frame rate, from report.json.
fn fps(d: &ReportData) -> f64 {
    d.report["fps"].as_f64().unwrap_or(d.fit.fps)
}

/// The time range the figures over time show, seconds: the digitised part of the take (from
/// the first to the last frame with a marker), so that a take digitised in part is not drawn
/// squeezed into a corner.
fn time_range(d: &ReportData) -> (f64, f64) {
    let m = &d.fit.markers;
    let marked = |f: &usize| m.landmarks().any(|l| m.get(l, *f).is_some());
    let n = d.fit.joints.len();
    let first = (0..n).find(marked).unwrap_or(0);
    let last = (0..n).rev().find(marked).unwrap_or(n.saturating_sub(1));
    let fps = fps(d);
    (first as f64 / fps, (last.max(first + 1)) as f64 / fps)
}

/// A column of a table by name.
fn column<'a>(t: &'a Table, name: &str) -> Option<impl Iterator<Item = f64> + 'a> {
    let k = t.0.iter().position(|h| h == name)?;
    Some(t.1.iter().map(move |r| r[k]))
}

/// Adds report.json's value at `pointer` to a figure's values, when the report has it.
fn take(values: &mut Map<String, Value>, report: &Value, pointer: &str) -> Option<Value> {
    let v = report.pointer(pointer)?.clone();
    values.insert(pointer.to_owned(), v.clone());
    Some(v)
}

/// A number shown by a figure: computed from the directory's files and recorded under the
/// report.json pointer it must equal.
fn shown(values: &mut Map<String, Value>, pointer: &str, v: impl Into<Value>) {
    values.insert(pointer.to_owned(), v.into());
}

/// The downstrokes (wrist top to bottom) as time spans, seconds.
fn downstrokes(d: &ReportData) -> Vec<(f64, f64)> {
    let fps = fps(d);
    d.report["wingbeats"]["cycles"]
        .as_array()
        .map(|cs| {
            cs.iter()
                .filter_map(|c| {
                    let a = c["start_frame"].as_f64()?;
                    let b = c["bottom_frame"].as_f64()?;
                    Some((a / fps, b / fps))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// `x` with `digits` decimals, for readings.
fn fmt(x: f64, digits: usize) -> String {
    format!("{x:.digits$}")
}
