//! The sections on what was captured and how well: the capture's coverage and reprojection, the
//! calibration, the bone lengths the markers measure, and the fit against its markers.

use plotters::style::RGBColor;
use serde_json::{Map, Value};
use wingfit_core::capture::Provenance;
use wingfit_core::wing::landmark::{ELBOW, MANUS, SHOULDER, WRIST};

use super::super::page::{Drawing, Figure, Section, esc, table};
use super::super::plot::{self, Band, Line, Panel};
use super::{ReportData, column, fmt, fps, shown, take, time_range};
use crate::Result;

const MEASURED: RGBColor = RGBColor(0, 158, 115);
const SMOOTHED: RGBColor = RGBColor(86, 180, 233);
const FILLED: RGBColor = RGBColor(230, 159, 0);

fn provenance_colour(p: Provenance) -> Option<usize> {
    match p {
        Provenance::Measured => Some(0),
        Provenance::Smoothed => Some(1),
        Provenance::Filled => Some(2),
        Provenance::Missing => None,
    }
}

/// The capture: cameras, frames, rate, each marker's coverage by provenance, and each camera's
/// reprojection error over time.
pub fn capture(d: &ReportData) -> Result<Section> {
    let r = &d.report;
    let fps = fps(d);
    let mut s = Section::new("capture", "The capture");
    let n = d.fit.joints.len();
    let fitted = d.fit.joints.iter().filter(|p| p.is_some()).count();
    let cameras: Vec<String> = d
        .fit
        .cameras
        .iter()
        .map(|c| format!("{} ({}x{})", c.name, c.image_size[0], c.image_size[1]))
        .collect();
    let unfitted: Vec<String> = r["unfitted"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|u| {
            format!(
                "{} frames: {}",
                u["frames"].as_array().map_or(0, Vec::len),
                u["reason"].as_str().unwrap_or("?")
            )
        })
        .collect();
    s.intro = table(
        &["", ""],
        &[
            vec![
                "cameras".into(),
                if cameras.is_empty() {
                    "none (3D markers)".into()
                } else {
                    cameras.join(", ")
                },
            ],
            vec!["frames".into(), format!("{n} at {fps} fps")],
            vec!["with markers".into(), r["marked_frames"].to_string()],
            vec!["fitted".into(), format!("{fitted}")],
            vec![
                "not fitted".into(),
                if unfitted.is_empty() {
                    "none".into()
                } else {
                    unfitted.join("; ")
                },
            ],
        ],
    );
    let mut values = Map::new();
    shown(&mut values, "/frames", n);
    shown(&mut values, "/fitted_frames", fitted);
    // Coverage per landmark, drawn from markers.csv; its counts must be report.json's.
    let m = &d.fit.markers;
    let mut rows = Vec::new();
    let mut least: Option<(&str, usize)> = None;
    for (k, c) in r["markers"].as_array().into_iter().flatten().enumerate() {
        let Some(l) = c["landmark"].as_str() else {
            continue;
        };
        let (pos, prov) = m.series(l);
        let present = pos.iter().filter(|p| p.is_some()).count();
        shown(&mut values, &format!("/markers/{k}/present"), present);
        if least.is_none_or(|x| present < x.1) {
            least = Some((l, present));
        }
        let mut runs: Vec<(f64, f64, usize)> = Vec::new();
        for (f, (p, pv)) in pos.iter().zip(prov).enumerate() {
            let Some(col) = p.and(provenance_colour(*pv)) else {
                continue;
            };
            let (a, b) = ((f as f64 - 0.5) / fps, (f as f64 + 0.5) / fps);
            match runs.last_mut() {
                Some(run) if run.2 == col && (run.1 - a).abs() < 1e-9 => run.1 = b,
                _ => runs.push((a, b, col)),
            }
        }
        rows.push((l.to_owned(), runs));
    }
    let colours = [MEASURED, SMOOTHED, FILLED];
    let svg = plot::timeline(
        "time (s)",
        time_range(d),
        &rows,
        &[
            ("measured", MEASURED),
            ("smoothed", SMOOTHED),
            ("filled", FILLED),
        ],
        &colours,
    )?;
    let caption = match least {
        Some((l, c)) => format!(
            "Each marker's samples by provenance (blank: missing). {} of {n} frames fitted; the least covered marker is {l}, present in {c} frames.",
            fitted
        ),
        None => "The capture holds no marker.".into(),
    };
    s.figures.push(Figure {
        id: "fig-coverage".into(),
        body: Drawing::Svg(svg),
        caption,
        values,
    });
    if let Some(t) = &d.reprojection {
        s.figures.push(reprojection(d, t)?);
    }
    Ok(s)
}

/// Each camera's reprojection error per frame (residuals.csv).
fn reprojection(d: &ReportData, t: &super::Table) -> Result<Figure> {
    let time: Vec<f64> = column(t, "time").map(|c| c.collect()).unwrap_or_default();
    let mut lines = Vec::new();
    let mut readings = Vec::new();
    for (k, name) in t.0.iter().enumerate().skip(2) {
        let cam = name.strip_suffix("_px").unwrap_or(name);
        let v: Vec<f64> = t.1.iter().map(|r| r[k]).collect();
        let mut finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        finite.sort_by(f64::total_cmp);
        if let Some(med) = finite.get(finite.len() / 2) {
            let p95 = finite[(finite.len() * 95 / 100).min(finite.len() - 1)];
            readings.push(format!(
                "{cam} median {} px, 95th percentile {} px",
                fmt(*med, 2),
                fmt(p95, 2)
            ));
        }
        lines.push(Line {
            name: cam,
            points: time
                .iter()
                .zip(&v)
                .map(|(&x, &y)| (x, y.is_finite().then_some(y)))
                .collect(),
            colour: k - 2,
            dots: false,
        });
    }
    let svg = plot::stacked(
        "time (s)",
        time_range(d),
        &[Panel {
            y_label: "reprojection (px)",
            lines,
            bands: vec![],
            rules: vec![],
        }],
        &[],
        240,
    )?;
    Ok(Figure {
        id: "fig-reprojection".into(),
        body: Drawing::Svg(svg),
        caption: format!(
            "Each camera's reprojection error per frame, RMS over the markers it saw: {}.",
            if readings.is_empty() {
                "no camera saw a reconstructed marker".into()
            } else {
                readings.join("; ")
            }
        ),
        values: Map::new(),
    })
}

/// The calibration: each camera's per-point residuals and leave-one-out diagnostic, when the
/// session named its calibration object.
pub fn calibration(d: &ReportData) -> Result<Section> {
    let mut s = Section::new("calibration", "The calibration");
    let Some(cams) = d.report["calibration"]["cameras"].as_array() else {
        s.absent = Some(
            "The session names no calibration object ([calibration] object and images), so the DLT coefficients are used as given."
                .into(),
        );
        return Ok(s);
    };
    for (k, c) in cams.iter().enumerate() {
        let name = c["camera"].as_str().unwrap_or("?");
        let mut values = Map::new();
        let base = format!("/calibration/cameras/{k}");
        let rmse = take(&mut values, &d.report, &format!("{base}/rmse_px"));
        let in_use = take(
            &mut values,
            &d.report,
            &format!("{base}/session_dlt_rmse_px"),
        )
        .and_then(|v| v.as_f64());
        let mut bars = Vec::new();
        let mut dots = Vec::new();
        let mut worst: Option<(String, f64)> = None;
        for (i, p) in c["points"].as_array().into_iter().flatten().enumerate() {
            let label = p["name"]
                .as_str()
                .map(str::to_owned)
                .unwrap_or_else(|| p["index"].to_string());
            let res = p["residual_px"].as_f64().unwrap_or(0.0);
            if let Some(w) = p["rmse_without_px"].as_f64() {
                dots.push((i, w, 1));
            }
            if let Some(e) = p["predicted_px"].as_f64() {
                dots.push((i, e, 2));
                if worst.as_ref().is_none_or(|x| e > x.1) {
                    worst = Some((label.clone(), e));
                }
            }
            bars.push((label, res));
        }
        let svg = plot::bars(
            "pixels",
            &bars,
            &dots,
            &[("RMSE without the point", 1), ("the point predicted", 2)],
        )?;
        let mut caption = format!(
            "Camera {name}: residual per control point (bars), {} points, DLT RMSE {} px",
            bars.len(),
            rmse.and_then(|v| v.as_f64())
                .map_or("?".into(), |v| fmt(v, 2))
        );
        if let Some((l, e)) = worst {
            caption.push_str(&format!(
                "; left out, point {l} is predicted worst ({} px off)",
                fmt(e, 2)
            ));
        }
        if let Some(v) = in_use {
            caption.push_str(&format!(
                "; the coefficients the capture is reconstructed with reproject these points at {} px RMS",
                fmt(v, 2)
            ));
        }
        caption.push('.');
        s.figures.push(Figure {
            id: format!("fig-calibration-{k}"),
            body: Drawing::Svg(svg),
            caption,
            values,
        });
    }
    Ok(s)
}

/// Bone lengths per frame from the markers at the bones' ends, with the length fitted and its
/// band, and the markers the report calls unreliable.
pub fn bones(d: &ReportData) -> Result<Section> {
    let r = &d.report;
    let fps = fps(d);
    let m = &d.fit.markers;
    let mut s = Section::new("bones", "Bone lengths");
    let mut values = Map::new();
    let mut panels = Vec::new();
    let mut readings = Vec::new();
    for (k, (bone, a, b)) in [
        ("humerus", SHOULDER, ELBOW),
        ("forearm", ELBOW, WRIST),
        ("manus", WRIST, MANUS),
    ]
    .into_iter()
    .enumerate()
    {
        let used = take(&mut values, r, &format!("/lengths_m/{k}")).and_then(|v| v.as_f64());
        let median =
            take(&mut values, r, &format!("/bones/bones/{k}/median_m")).and_then(|v| v.as_f64());
        let sd =
            take(&mut values, r, &format!("/bones/bones/{k}/robust_sd_m")).and_then(|v| v.as_f64());
        let mut measured = Vec::new();
        let mut filled = Vec::new();
        for f in 0..m.n_frames {
            let (Some(p), Some(q)) = (m.get(a, f), m.get(b, f)) else {
                continue;
            };
            let t = f as f64 / fps;
            let l = Some((p - q).norm() * 1e3);
            if [a, b]
                .iter()
                .any(|x| m.provenance(x, f) == Provenance::Filled)
            {
                filled.push((t, l));
            } else {
                measured.push((t, l));
            }
        }
        if measured.is_empty() && filled.is_empty() {
            continue;
        }
        let (t0, t1) = time_range(d);
        let mut bands = Vec::new();
        if let (Some(med), Some(sd)) = (median, sd) {
            let band = Some(((med - 1.96 * sd) * 1e3, (med + 1.96 * sd) * 1e3));
            bands.push(Band {
                points: vec![(t0, band), (t1, band)],
                colour: 5,
            });
        }
        if let (Some(u), Some(med), Some(sd)) = (used, median, sd) {
            readings.push(format!(
                "{bone} {} mm (markers' median {}, robust SD {})",
                fmt(u * 1e3, 1),
                fmt(med * 1e3, 1),
                fmt(sd * 1e3, 1)
            ));
        }
        panels.push((
            format!("{bone} (mm)"),
            measured,
            filled,
            bands,
            used.map(|u| u * 1e3),
        ));
    }
    let panels: Vec<Panel> = panels
        .iter()
        .map(|(label, measured, filled, bands, used)| Panel {
            y_label: label,
            lines: vec![
                Line {
                    name: "markers, measured",
                    points: measured.clone(),
                    colour: 0,
                    dots: true,
                },
                Line {
                    name: "markers, filled",
                    points: filled.clone(),
                    colour: 4,
                    dots: true,
                },
            ],
            bands: bands
                .iter()
                .map(|b| Band {
                    points: b.points.clone(),
                    colour: b.colour,
                })
                .collect(),
            rules: used.iter().map(|&u| (u, 1)).collect(),
        })
        .collect();
    if panels.is_empty() {
        s.absent = Some("No frame has both markers of a bone.".into());
        return Ok(s);
    }
    let svg = plot::stacked("time (s)", time_range(d), &panels, &[], 190)?;
    let unreliable: Vec<String> = r["bones"]["markers"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|m| m["reliable"] == Value::Bool(false))
        .filter_map(|m| m["landmark"].as_str().map(str::to_owned))
        .collect();
    s.figures.push(Figure {
        id: "fig-bones".into(),
        body: Drawing::Svg(svg),
        caption: format!(
            "Marker-to-marker distance per frame (dots), the length fitted (line) and the markers' median ± 1.96 robust SD (band): {}. Markers the report calls unreliable: {}.",
            readings.join("; "),
            if unreliable.is_empty() {
                "none".into()
            } else {
                unreliable.join(", ")
            }
        ),
        values,
    });
    Ok(s)
}

/// The fit against its markers: each marker's fitted place against the measured one per frame,
/// and the fit's warnings.
pub fn residuals(d: &ReportData) -> Result<Section> {
    let r = &d.report;
    let mut s = Section::new("residuals", "The fit against its markers");
    let warnings: Vec<&str> = r["warnings"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect();
    if !warnings.is_empty() {
        s.intro = format!(
            "<ul class=\"wf-warn\">{}</ul>",
            warnings
                .iter()
                .map(|w| format!("<li>{}</li>", esc(w)))
                .collect::<String>()
        );
    }
    let mut values = Map::new();
    let mut readings = Vec::new();
    for (k, m) in r["marker_residuals"]
        .as_array()
        .into_iter()
        .flatten()
        .enumerate()
    {
        let l = m["landmark"].as_str().unwrap_or("?");
        // Samples the 2D smoothing replaced are measured ones too, smoothed: the fit is judged on
        // them when no raw one is left, never on the gap filler's.
        let kind = ["measured", "smoothed"]
            .into_iter()
            .find(|k| m[*k]["rms_m"].is_number());
        if let Some(kind) = kind
            && let Some(v) = take(
                &mut values,
                r,
                &format!("/marker_residuals/{k}/{kind}/rms_m"),
            )
            .and_then(|v| v.as_f64())
        {
            let tag = if kind == "smoothed" {
                " (smoothed)"
            } else {
                ""
            };
            readings.push(format!("{l} {} mm{tag}", fmt(v * 1e3, 1)));
        }
    }
    let Some(t) = &d.marker_residuals else {
        s.absent = Some(
            "The fit directory has no marker_residuals.csv (made by an older wingfit).".into(),
        );
        return Ok(s);
    };
    let time: Vec<f64> = column(t, "time").map(|c| c.collect()).unwrap_or_default();
    let lines: Vec<Line> =
        t.0.iter()
            .enumerate()
            .skip(2)
            .map(|(k, name)| Line {
                name: name.strip_suffix("_m").unwrap_or(name),
                points: time
                    .iter()
                    .zip(t.1.iter().map(|row| row[k]))
                    .map(|(&x, y)| (x, y.is_finite().then_some(y * 1e3)))
                    .collect(),
                colour: k - 2,
                dots: false,
            })
            .collect();
    let svg = plot::stacked(
        "time (s)",
        time_range(d),
        &[Panel {
            y_label: "fitted to measured (mm)",
            lines,
            bands: vec![],
            rules: vec![],
        }],
        &[],
        280,
    )?;
    s.figures.push(Figure {
        id: "fig-residuals".into(),
        body: Drawing::Svg(svg),
        caption: format!(
            "Each marker's fitted place (joint or feather plus its estimated offset) against the measured marker, per frame. RMS over measured samples, gap-filled ones apart: {}; {} warning{}.",
            if readings.is_empty() {
                "none measured".into()
            } else {
                readings.join(", ")
            },
            warnings.len(),
            if warnings.len() == 1 { "" } else { "s" }
        ),
        values,
    });
    Ok(s)
}
