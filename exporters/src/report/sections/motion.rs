//! The sections on how the wing moved: joint angles with their bootstrap bands, the wingbeat
//! cycle, trajectories frozen on the shoulder, the marker mesh and the feathered surface, and
//! the overlay frames.

use serde_json::{Map, Value};
use wingfit_core::V3;

use super::super::OverlayFrame;
use super::super::page::{Drawing, Figure, Section, table};
use super::super::plot::{self, Band, BandPoints, Line, Panel, ViewPath};
use super::{ANGLES, ReportData, column, downstrokes, fmt, fps, take, time_range};
use crate::Result;

/// The 95% band of one angle per frame from report.json's `uncertainty`, as (time, band).
fn angle_band(d: &ReportData, angle: &str) -> Option<BandPoints> {
    let u = &d.report["uncertainty"];
    let a = &u["angles"][angle];
    let frames = a["frames"].as_array().or(u["frames"].as_array())?;
    let (lo, hi) = (a["lo_deg"].as_array()?, a["hi_deg"].as_array()?);
    let fps = fps(d);
    let mut out = Vec::with_capacity(frames.len());
    let mut last: Option<u64> = None;
    for ((f, l), h) in frames.iter().zip(lo).zip(hi) {
        let (Some(f), Some(l), Some(h)) = (f.as_u64(), l.as_f64(), h.as_f64()) else {
            continue;
        };
        // A frame missing from the list breaks the band.
        if last.is_some_and(|p| f != p + 1) {
            out.push((f as f64 / fps, None));
        }
        out.push((f as f64 / fps, Some((l, h))));
        last = Some(f);
    }
    Some(out)
}

/// Joint angles over time, downstrokes shaded, with the bootstrap's 95% bands.
pub fn angles(d: &ReportData) -> Result<Section> {
    let mut s = Section::new("angles", "Joint angles");
    let time: Vec<f64> = column(&d.kinematics, "time")
        .map(|c| c.collect())
        .unwrap_or_default();
    let mut values = Map::new();
    let mut panels = Vec::new();
    let mut widths = Vec::new();
    for (name, label) in ANGLES {
        let Some(col) = column(&d.kinematics, name) else {
            continue;
        };
        let points: Vec<(f64, Option<f64>)> = time
            .iter()
            .zip(col)
            .map(|(&t, v)| (t, v.is_finite().then_some(v)))
            .collect();
        let band = angle_band(d, name);
        if band.is_some() {
            let p = format!("/uncertainty/angles/{name}/median_width_deg");
            if let Some(w) = take(&mut values, &d.report, &p).and_then(|v| v.as_f64()) {
                widths.push(format!(
                    "{} {} deg",
                    label.trim_end_matches(" (deg)"),
                    fmt(w, 1)
                ));
            }
        }
        panels.push(Panel {
            y_label: label,
            lines: vec![Line {
                name: "",
                points,
                colour: 0,
                dots: false,
            }],
            bands: band
                .map(|points| Band { points, colour: 0 })
                .into_iter()
                .collect(),
            rules: vec![],
        });
    }
    if panels.is_empty() {
        s.absent = Some("kinematics.csv holds no angle.".into());
        return Ok(s);
    }
    let spans = downstrokes(d);
    let svg = plot::stacked("time (s)", time_range(d), &panels, &spans, 170)?;
    let u = &d.report["uncertainty"];
    let bands = if widths.is_empty() {
        match u["note"].as_str() {
            Some(why) => format!("No bootstrap band: {why}."),
            None => "No bootstrap band (run with --bootstrap N to draw one).".into(),
        }
    } else {
        let draws = take(&mut values, &d.report, "/uncertainty/draws");
        format!(
            "Bands: 95% from a bootstrap of {} draws through reconstruction, fill and fit; median widths {}.",
            draws.map_or("?".into(), |v| v.to_string()),
            widths.join(", ")
        )
    };
    s.figures.push(Figure {
        id: "fig-angles".into(),
        body: Drawing::Svg(svg),
        caption: format!(
            "Humerus elevation and protraction, elbow and wrist per frame; grey spans are downstrokes ({} of them). {bands}",
            spans.len()
        ),
        values,
    });
    Ok(s)
}

/// The wingbeat: cycle-normalised angles (mean ± SD over cycles), and the cycle's numbers.
pub fn wingbeat(d: &ReportData) -> Result<Section> {
    let r = &d.report;
    let mut s = Section::new("wingbeat", "The wingbeat");
    let mut values = Map::new();
    let freq = take(&mut values, r, "/wingbeats/frequency_hz").and_then(|v| v.as_f64());
    let down = take(&mut values, r, "/wingbeats/downstroke_fraction").and_then(|v| v.as_f64());
    let n_cycles = r["wingbeats"]["cycles"].as_array().map_or(0, Vec::len);
    let stats = &r["wingbeats"]["angles"];
    let Some(phase) = stats["phase"].as_array() else {
        s.absent = Some(match freq {
            Some(f) => format!(
                "Less than one full wingbeat with its angles: {} Hz from half beats.",
                fmt(f, 2)
            ),
            None => "No wingbeat: the wrist does not rise and fall enough.".into(),
        });
        return Ok(s);
    };
    let phase: Vec<f64> = phase.iter().filter_map(Value::as_f64).collect();
    take(&mut values, r, "/wingbeats/angles/downstroke_phase");
    let mut panels = Vec::new();
    let mut rows = Vec::new();
    for (name, label) in ANGLES {
        let a = &stats[name];
        let Some(mean) = a["mean_deg"].as_array() else {
            continue;
        };
        let mean: Vec<f64> = mean.iter().filter_map(Value::as_f64).collect();
        // One cycle has no spread: no band then.
        let sd: Option<Vec<f64>> = a["sd_deg"]
            .as_array()
            .map(|v| v.iter().filter_map(Value::as_f64).collect());
        let base = format!("/wingbeats/angles/{name}");
        let num = |values: &mut Map<String, Value>, key: &str, digits: usize| {
            take(values, r, &format!("{base}/{key}"))
                .and_then(|v| v.as_f64())
                .map_or("–".into(), |v| fmt(v, digits))
        };
        rows.push(vec![
            label.trim_end_matches(" (deg)").to_owned(),
            num(&mut values, "cycles_used", 0),
            num(&mut values, "range_of_motion_deg", 1),
            num(&mut values, "peak_rate_deg_per_ms", 2),
            num(&mut values, "max_phase", 2),
            num(&mut values, "min_phase", 2),
            num(&mut values, "max_lag_ms", 1),
            num(&mut values, "min_lag_ms", 1),
        ]);
        panels.push(Panel {
            y_label: label,
            lines: vec![Line {
                name: "",
                points: phase
                    .iter()
                    .zip(&mean)
                    .map(|(&p, &m)| (p, Some(m)))
                    .collect(),
                colour: 0,
                dots: false,
            }],
            bands: sd
                .iter()
                .map(|sd| Band {
                    points: phase
                        .iter()
                        .zip(mean.iter().zip(sd))
                        .map(|(&p, (&m, &s))| (p, Some((m - s, m + s))))
                        .collect(),
                    colour: 0,
                })
                .collect(),
            rules: vec![],
        });
    }
    s.intro = table(
        &[
            "angle",
            "cycles",
            "range of motion (deg)",
            "peak rate (deg/ms)",
            "max at phase",
            "min at phase",
            "max after wrist top (ms)",
            "min after wrist top (ms)",
        ],
        &rows,
    );
    let dphase = stats["downstroke_phase"].as_f64().or(down);
    let spans: Vec<(f64, f64)> = dphase.map(|p| (0.0, p)).into_iter().collect();
    let svg = plot::stacked(
        "phase of the wingbeat (0 = wrist top)",
        (0.0, 1.0),
        &panels,
        &spans,
        150,
    )?;
    s.figures.push(Figure {
        id: "fig-wingbeat".into(),
        body: Drawing::Svg(svg),
        caption: format!(
            "Angles through the wingbeat, mean ± SD over those of the {n_cycles} cycles that have the angle in every frame (the table says how many); grey is the downstroke. {} Hz, downstroke {}% of the cycle.",
            freq.map_or("?".into(), |f| fmt(f, 2)),
            down.map_or("?".into(), |f| fmt(f * 100.0, 0))
        ),
        values,
    });
    Ok(s)
}

/// The body axes of report.json (forward, left, up), unit vectors.
fn body_axes(r: &Value) -> Option<[V3; 3]> {
    let v = |k: &str| -> Option<V3> {
        let a = r["body"][k].as_array()?;
        Some(V3::new(
            a.first()?.as_f64()?,
            a.get(1)?.as_f64()?,
            a.get(2)?.as_f64()?,
        ))
    };
    Some([v("forward")?, v("left")?, v("up")?])
}

/// The frames the trajectory views draw at most: at 500 fps, 60 wingbeats of 15 Hz, whose loops
/// already lie over one another; a 200,000-frame take's every path made 16 MB of the report's SVG.
const VIEW_FRAMES: usize = 2000;

/// Joints and feather tips frozen on the shoulder, in body axes, seen from the side and above.
pub fn trajectories(d: &ReportData) -> Result<Section> {
    let mut s = Section::new("trajectories", "Trajectories frozen on the shoulder");
    let Some([fwd, left, up]) = body_axes(&d.report) else {
        s.absent = Some("report.json has no body axes.".into());
        return Ok(s);
    };
    let fit = &d.fit;
    let mut paths: Vec<(String, Vec<V3>)> = Vec::new();
    let joint = |name: &str, get: &dyn Fn(&wingfit_core::wing::Pose) -> V3| {
        let v: Vec<V3> = fit
            .joints
            .iter()
            .flatten()
            .map(|p| get(p) - p.shoulder)
            .collect();
        (name.to_owned(), v)
    };
    paths.push(joint("elbow", &|p| p.elbow));
    paths.push(joint("wrist", &|p| p.wrist));
    paths.push(joint("manus tip", &|p| p.manus_tip));
    // The wingtip and the innermost feather the fit drew, when it drew feathers.
    let names = &fit.feather_names;
    for k in [Some(0), names.len().checked_sub(1)].into_iter().flatten() {
        let v: Vec<V3> = fit
            .joints
            .iter()
            .zip(&fit.feathers)
            .filter_map(|(p, tips)| Some(tips.as_ref()?[k] - p.as_ref()?.shoulder))
            .collect();
        if !v.is_empty() {
            paths.push((format!("{} tip", names[k]), v));
        }
    }
    paths.retain(|p| !p.1.is_empty());
    if paths.is_empty() {
        s.absent = Some("No frame was fitted.".into());
        return Ok(s);
    }
    let mm = |v: &V3, a: V3| v.dot(&a) * 1e3;
    let view = |ax: V3, ay: V3| -> Vec<ViewPath> {
        paths
            .iter()
            .enumerate()
            .map(|(k, (n, v))| {
                (
                    n.as_str(),
                    k,
                    v.iter()
                        .take(VIEW_FRAMES)
                        .map(|p| (mm(p, ax), mm(p, ay)))
                        .collect(),
                )
            })
            .collect()
    };
    let svg = plot::views(&[
        ("from the side", "forward (mm)", "up (mm)", view(fwd, up)),
        ("from above", "forward (mm)", "left (mm)", view(fwd, left)),
    ])?;
    let wrist = &paths[1].1;
    let excursion = |a: V3| {
        let v: Vec<f64> = wrist.iter().map(|p| mm(p, a)).collect();
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    let mut values = Map::new();
    take(&mut values, &d.report, "/body/forward");
    take(&mut values, &d.report, "/body/up");
    let source = take(&mut values, &d.report, "/body/forward_source");
    let mut caption = format!(
        "Paths relative to the shoulder joint in the body's axes, equal scales. The wrist travels {} mm up and down and {} mm fore and aft.",
        fmt(excursion(up), 0),
        fmt(excursion(fwd), 0)
    );
    let frames = paths.iter().map(|p| p.1.len()).max().unwrap_or(0);
    if frames > VIEW_FRAMES {
        caption += &format!(
            " The paths are drawn over the first {VIEW_FRAMES} of {frames} frames, where more would lie over them; the figures are over all."
        );
    }
    if let Some(source) = source.as_ref().and_then(Value::as_str) {
        let from = match source {
            "session" => "the session's [body] forward",
            "travel" => "the direction of travel",
            "arm" => "the arm (no [body] forward, and the bird does not travel)",
            other => other,
        };
        caption += &format!(" Forward comes from {from}");
        // What the arm says, beside it: an axis it contradicts is also among the warnings.
        let facing = ["nearest_axis", "side", "elbow_behind", "flap_explained"]
            .map(|k| take(&mut values, &d.report, &format!("/body/facing/{k}")));
        // A flag, not a figure: said in words, not recorded among the figure's values.
        let trusted = d
            .report
            .pointer("/body/facing/trusted")
            .and_then(Value::as_bool);
        if let [Some(axis), Some(side), Some(behind), Some(explained)] = facing {
            caption += &format!(
                "; the arm reads a {} wing facing {} (its elbow behind the shoulder-wrist line in {}% of frames, its flap axis explaining {}% of the wrist's motion){}",
                side.as_str().unwrap_or("?"),
                axis.as_str().unwrap_or("?"),
                fmt(behind.as_f64().unwrap_or(f64::NAN) * 100.0, 0),
                fmt(explained.as_f64().unwrap_or(f64::NAN) * 100.0, 0),
                if trusted == Some(true) {
                    ""
                } else {
                    ", too weakly to be trusted"
                }
            );
        }
        caption.push('.');
    }
    s.figures.push(Figure {
        id: "fig-trajectories".into(),
        body: Drawing::Svg(svg),
        caption,
        values,
    });
    Ok(s)
}

/// The area of a closed outline in space: half the norm of its vector area.
fn outline_area(points: &[V3]) -> f64 {
    let n = points.len();
    let mut a = V3::zeros();
    for k in 0..n {
        a += points[k].cross(&points[(k + 1) % n]);
    }
    0.5 * a.norm()
}

/// The marker mesh's area and span over time, and the feathered wing's outline area.
pub fn mesh(d: &ReportData) -> Result<Section> {
    let r = &d.report;
    let mut s = Section::new("mesh", "Wing area and span");
    let mut values = Map::new();
    let area_mean = take(&mut values, r, "/mesh_area_m2_mean").and_then(|v| v.as_f64());
    let span_max = take(&mut values, r, "/mesh_span_m_max").and_then(|v| v.as_f64());
    let fps = fps(d);
    // The feathered outline: shoulder, elbow, wrist, manus tip along the leading edge, then the
    // feather tips in rig order (wingtip to body) along the trailing edge.
    let surface: Vec<(f64, Option<f64>)> = d
        .fit
        .joints
        .iter()
        .zip(&d.fit.feathers)
        .enumerate()
        .map(|(f, (p, tips))| {
            let a = p.as_ref().zip(tips.as_ref()).map(|(p, tips)| {
                let mut outline = vec![p.shoulder, p.elbow, p.wrist, p.manus_tip];
                outline.extend(tips.iter().copied());
                outline_area(&outline) * 1e4
            });
            (f as f64 / fps, a)
        })
        .collect();
    let surface_vals: Vec<f64> = surface.iter().filter_map(|p| p.1).collect();
    let mut panels = Vec::new();
    if let Some(mesh) = &d.mesh {
        let time: Vec<f64> = column(mesh, "time")
            .map(|c| c.collect())
            .unwrap_or_default();
        let series = |name: &str, scale: f64| -> Vec<(f64, Option<f64>)> {
            column(mesh, name)
                .map(|c| {
                    time.iter()
                        .zip(c)
                        .map(|(&t, v)| (t, v.is_finite().then_some(v * scale)))
                        .collect()
                })
                .unwrap_or_default()
        };
        let mut area_lines = vec![Line {
            name: "marker mesh",
            points: series("mesh_area_m2", 1e4),
            colour: 0,
            dots: false,
        }];
        if !surface_vals.is_empty() {
            area_lines.push(Line {
                name: "feathered outline",
                points: surface.clone(),
                colour: 1,
                dots: false,
            });
        }
        panels.push(Panel {
            y_label: "area (cm²)",
            lines: area_lines,
            bands: vec![],
            rules: vec![],
        });
        panels.push(Panel {
            y_label: "semi-span (mm)",
            lines: vec![Line {
                name: "marker mesh",
                points: series("mesh_span_m", 1e3),
                colour: 0,
                dots: false,
            }],
            bands: vec![],
            rules: vec![],
        });
    }
    if panels.is_empty() {
        s.absent = Some("The fit directory has no mesh.csv.".into());
        return Ok(s);
    }
    let svg = plot::stacked("time (s)", time_range(d), &panels, &downstrokes(d), 200)?;
    let surface_mean = (!surface_vals.is_empty())
        .then(|| surface_vals.iter().sum::<f64>() / surface_vals.len() as f64);
    s.figures.push(Figure {
        id: "fig-mesh".into(),
        body: Drawing::Svg(svg),
        caption: format!(
            "The study's marker mesh: mean area {} cm², largest semi-span {} mm; the feathered outline's mean area {}.",
            area_mean.map_or("–".into(), |a| fmt(a * 1e4, 1)),
            span_max.map_or("–".into(), |v| fmt(v * 1e3, 0)),
            surface_mean.map_or("– (no feathers fitted)".into(), |a| format!("{} cm²", fmt(a, 1)))
        ),
        values,
    });
    Ok(s)
}

/// One overlay frame per camera with footage.
pub fn overlay(frames: &[OverlayFrame], note: Option<&str>) -> Section {
    let mut s = Section::new("overlay", "The fit over the footage");
    if frames.is_empty() {
        let why = note.unwrap_or("no camera of the session has footage");
        let mut why = why[..1].to_uppercase() + &why[1..];
        why.push('.');
        s.absent = Some(why);
    }
    for (k, o) in frames.iter().enumerate() {
        s.figures.push(Figure {
            id: format!("fig-overlay-{k}"),
            body: Drawing::Png(o.png.clone()),
            caption: format!(
                "Camera {}, frame {}: the fitted bones and feathers over the footage, with the measured markers.",
                o.camera, o.frame
            ),
            values: Map::new(),
        });
    }
    s
}
