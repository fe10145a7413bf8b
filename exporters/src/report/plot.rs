//! The report's charts, drawn by `plotters` into SVG text: time series with shaded spans and
//! bands, categorical timelines, scatter views and bars. It owns the look (sizes, colours,
//! fonts) so that every figure reads alike; it knows nothing of fits, only of numbers.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::thin;
use crate::{Error, Result};

/// Width of a full-width chart in CSS pixels; panels split it.
pub const WIDTH: u32 = 960;

/// The radius of a scattered dot, pixels: the cells dots are thinned to (`thin::dots`) are a
/// dot wide, so that the dots kept still touch where the take's covered each other.
const DOT: u32 = 2;

/// The colours series take in order (colour-blind-safe, Okabe-Ito).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];

/// One line of a chart: points in chart units, None breaking the line (a gap is drawn as one).
pub struct Line<'a> {
    /// The legend's name.
    pub name: &'a str,
    /// (x, y) with None where the series has no value.
    pub points: Vec<(f64, Option<f64>)>,
    /// Index into `PALETTE`.
    pub colour: usize,
    /// Drawn as dots rather than a line (scattered per-frame measurements).
    pub dots: bool,
}

/// A band between two curves, shaded in a line's colour (a 95% interval, a mean ± SD).
pub struct Band {
    /// (x, low, high), in x order; a missing value breaks the band.
    pub points: BandPoints,
    /// Index into `PALETTE`.
    pub colour: usize,
}

/// A band's points: (x, low and high), None breaking the band.
pub type BandPoints = Vec<(f64, Option<(f64, f64)>)>;

/// A timeline's row: its name and its runs (first x, last x, colour index).
pub type TimelineRow = (String, Vec<(f64, f64, usize)>);

/// A path drawn in a view: its name, colour index and points.
pub type ViewPath<'a> = (&'a str, usize, Vec<(f64, f64)>);

/// One panel of a time-series figure.
pub struct Panel<'a> {
    /// The y axis's label, with its unit.
    pub y_label: &'a str,
    /// Its lines, drawn over its bands.
    pub lines: Vec<Line<'a>>,
    /// Its bands.
    pub bands: Vec<Band>,
    /// Horizontal reference lines: (y, index into `PALETTE`).
    pub rules: Vec<(f64, usize)>,
}

/// A chart of these figures: x and y both f64.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend of the series labelled so far, in one look for every chart.
fn legend<'a>(chart: &mut Chart<'a, 'a>, at: SeriesLabelPosition, font: u32) -> Result<()> {
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", font))
        .draw()
        .map_err(err)
}

fn err(e: impl std::fmt::Display) -> Error {
    Error::Invalid(format!("drawing a report figure: {e}"))
}

/// The extent of the finite values, padded by 5% (or by 1 when they are all one value).
fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    Some((lo - pad, hi + pad))
}

/// The runs of consecutive present values, for drawing lines with gaps.
fn runs<T: Copy>(points: &[(f64, Option<T>)]) -> Vec<Vec<(f64, T)>> {
    let mut out: Vec<Vec<(f64, T)>> = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        match y {
            Some(y) => cur.push((x, y)),
            None if !cur.is_empty() => out.push(std::mem::take(&mut cur)),
            None => {}
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Panels stacked over one shared x axis, with `spans` (x ranges) shaded behind every panel,
/// as an SVG document `WIDTH` wide and `panel_height` per panel.
pub fn stacked(
    x_label: &str,
    x_range: (f64, f64),
    panels: &[Panel],
    spans: &[(f64, f64)],
    panel_height: u32,
) -> Result<String> {
    let mut svg = String::new();
    {
        let height = panel_height * panels.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
            let last = k + 1 == panels.len();
            // Panels share their lines' names: one legend, on the first, is enough.
            draw_panel(area, x_label, x_range, panel, spans, last, k == 0)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

fn draw_panel(
    area: &DrawingArea<SVGBackend, Shift>,
    x_label: &str,
    x_range: (f64, f64),
    panel: &Panel,
    spans: &[(f64, f64)],
    x_axis: bool,
    with_legend: bool,
) -> Result<()> {
    let ys = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter().filter_map(|p| p.1))
        .chain(panel.bands.iter().flat_map(|b| {
            b.points
                .iter()
                .filter_map(|p| p.1)
                .flat_map(|(a, b)| [a, b])
        }))
        .chain(panel.rules.iter().map(|r| r.0));
    let (y0, y1) = extent(ys).unwrap_or((0.0, 1.0));
    let mut chart = ChartBuilder::on(area)
        .margin(6)
        .margin_right(16)
        .x_label_area_size(if x_axis { 34 } else { 8 })
        .y_label_area_size(64)
        .build_cartesian_2d(x_range.0..x_range.1, y0..y1)
        .map_err(err)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_label)
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 12));
    if x_axis {
        mesh.x_desc(x_label);
    } else {
        mesh.x_labels(0);
    }
    mesh.draw().map_err(err)?;
    // Thinned to the panel's pixels (the whole panel's, a little finer than its plotting area's).
    let (w, h) = area.dim_in_pixel();
    let shade = RGBColor(120, 120, 120).mix(0.12).filled();
    chart
        .draw_series(
            thin::spans(spans, (x_range.1 - x_range.0) / w.max(1) as f64)
                .into_iter()
                .map(|(a, b)| Rectangle::new([(a, y0), (b, y1)], shade)),
        )
        .map_err(err)?;
    for band in &panel.bands {
        let colour = PALETTE[band.colour % PALETTE.len()].mix(0.25).filled();
        for run in runs(&band.points) {
            let edge = |pick: fn(&(f64, f64)) -> f64| {
                let e: Vec<(f64, f64)> = run.iter().map(|(x, b)| (*x, pick(b))).collect();
                thin::line(&e, x_range, w)
            };
            let mut poly = edge(|b| b.0);
            poly.extend(edge(|b| b.1).into_iter().rev());
            chart
                .draw_series(std::iter::once(Polygon::new(poly, colour)))
                .map_err(err)?;
        }
    }
    for &(y, c) in &panel.rules {
        let style = PALETTE[c % PALETTE.len()].stroke_width(2);
        chart
            .draw_series(LineSeries::new([(x_range.0, y), (x_range.1, y)], style))
            .map_err(err)?;
    }
    let mut labelled = false;
    for line in &panel.lines {
        let colour = PALETTE[line.colour % PALETTE.len()];
        let runs = runs(&line.points);
        let mut first = true;
        for run in runs {
            let series = if line.dots {
                chart
                    .draw_series(
                        thin::dots(&run, x_range, (y0, y1), (w, h), 2 * DOT)
                            .into_iter()
                            .map(|p| Circle::new(p, DOT, colour.mix(0.7).filled())),
                    )
                    .map_err(err)?
            } else {
                chart
                    .draw_series(LineSeries::new(
                        thin::line(&run, x_range, w),
                        colour.stroke_width(2),
                    ))
                    .map_err(err)?
            };
            if std::mem::take(&mut first) && with_legend && !line.name.is_empty() {
                labelled = true;
                series.label(line.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(3))
                });
            }
        }
    }
    if labelled {
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
    }
    Ok(())
}

/// A timeline of categories: one row per name, each row a list of (first x, last x, colour
/// index) runs, with a legend of `keys` (name, colour index).
pub fn timeline(
    x_label: &str,
    x_range: (f64, f64),
    rows: &[TimelineRow],
    keys: &[(&str, RGBColor)],
    colours: &[RGBColor],
) -> Result<String> {
    let mut svg = String::new();
    {
        let height = 60 + 22 * rows.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let n = rows.len().max(1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .margin(6)
            .margin_right(16)
            .x_label_area_size(34)
            .y_label_area_size(90)
            .build_cartesian_2d(x_range.0..x_range.1, 0.0..n)
            .map_err(err)?;
        let names: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
        chart
            .configure_mesh()
            .x_desc(x_label)
            .disable_y_mesh()
            .light_line_style(WHITE.mix(0.0))
            .y_labels(names.len() * 2 + 1)
            .y_label_formatter(&|y| {
                let k = y.floor() as usize;
                let centre = (y - y.floor() - 0.5).abs() < 0.3;
                match names.get(names.len().wrapping_sub(k + 1)) {
                    Some(n) if centre => n.clone(),
                    _ => String::new(),
                }
            })
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        for (k, (_, runs)) in rows.iter().enumerate() {
            let y = n - 1.0 - k as f64;
            chart
                .draw_series(runs.iter().map(|&(a, b, c)| {
                    Rectangle::new(
                        [(a, y + 0.12), (b, y + 0.88)],
                        colours[c % colours.len()].filled(),
                    )
                }))
                .map_err(err)?;
        }
        for &(name, colour) in keys {
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Side-by-side views of paths with equal scales on both axes: each view is (title, x label,
/// y label, paths as (name, colour index, points)).
pub type View<'a> = (
    &'a str,
    &'a str,
    &'a str,
    Vec<(&'a str, usize, Vec<(f64, f64)>)>,
);

/// Views drawn side by side, each square with equal axis scales, so that shapes are true.
pub fn views(views: &[View]) -> Result<String> {
    let mut svg = String::new();
    {
        let n = views.len().max(1) as u32;
        let side = WIDTH / n;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, side)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let areas = root.split_evenly((1, views.len().max(1)));
        for ((title, xl, yl, paths), area) in views.iter().zip(&areas) {
            let pts = || paths.iter().flat_map(|p| p.2.iter());
            let (x0, x1) = extent(pts().map(|p| p.0)).unwrap_or((0.0, 1.0));
            let (y0, y1) = extent(pts().map(|p| p.1)).unwrap_or((0.0, 1.0));
            // One scale on both axes: the larger extent sets it, the other is centred.
            let half = 0.5 * (x1 - x0).max(y1 - y0);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            let mut chart = ChartBuilder::on(area)
                .caption(*title, ("sans-serif", 14))
                .margin(8)
                .x_label_area_size(34)
                .y_label_area_size(50)
                .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(*xl)
                .y_desc(*yl)
                .light_line_style(WHITE.mix(0.0))
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(err)?;
            for (name, c, p) in paths {
                let colour = PALETTE[c % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(p.iter().copied(), colour.stroke_width(1)))
                    .map_err(err)?
                    .label(*name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(3))
                    });
            }
            legend(&mut chart, SeriesLabelPosition::LowerRight, 11)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Bars per category with dots over them: `bars` (label, value) and `dots` (bar index, value,
/// colour index), for a calibration's per-point residuals and their leave-one-out figures.
pub fn bars(
    y_label: &str,
    bars: &[(String, f64)],
    dots: &[(usize, f64, usize)],
    dot_names: &[(&str, usize)],
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, 260)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let n = bars.len().max(1) as f64;
        let (_, y1) = extent(
            bars.iter()
                .map(|b| b.1)
                .chain(dots.iter().map(|d| d.1))
                .chain([0.0]),
        )
        .unwrap_or((0.0, 1.0));
        let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
        let mut chart = ChartBuilder::on(&root)
            .margin(6)
            .margin_right(16)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..n, 0.0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .y_desc(y_label)
            .disable_x_mesh()
            .light_line_style(WHITE.mix(0.0))
            .x_labels(bars.len().min(40) * 2 + 1)
            .x_label_formatter(&|x| {
                let k = x.floor() as usize;
                let centre = (x - x.floor() - 0.5).abs() < 0.3;
                match labels.get(k) {
                    Some(l) if centre => l.clone(),
                    _ => String::new(),
                }
            })
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(bars.iter().enumerate().map(|(k, b)| {
                Rectangle::new(
                    [(k as f64 + 0.15, 0.0), (k as f64 + 0.85, b.1)],
                    PALETTE[0].mix(0.6).filled(),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(dots.iter().map(|&(k, v, c)| {
                Circle::new((k as f64 + 0.5, v), 4, PALETTE[c % PALETTE.len()].filled())
            }))
            .map_err(err)?;
        for &(name, c) in dot_names {
            let colour = PALETTE[c % PALETTE.len()];
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| Circle::new((x + 6, y), 4, colour.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gap_breaks_a_line_into_runs() {
        let r = runs(&[
            (0.0, Some(1.0)),
            (1.0, None),
            (2.0, Some(2.0)),
            (3.0, Some(3.0)),
        ]);
        assert_eq!(r, vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]);
    }

    #[test]
    fn a_stacked_chart_is_svg_with_its_lines() {
        let panel = Panel {
            y_label: "deg",
            lines: vec![Line {
                name: "elbow",
                points: (0..50)
                    .map(|i| (i as f64, Some((i as f64).sin())))
                    .collect(),
                colour: 0,
                dots: false,
            }],
            bands: vec![],
            rules: vec![(0.0, 1)],
        };
        let svg = stacked("time (s)", (0.0, 49.0), &[panel], &[(10.0, 20.0)], 200).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("<polyline"), "{}", &svg[..200]);
        assert!(svg.contains("elbow"));
    }
}
