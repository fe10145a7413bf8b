//! Thinning a chart's series to what its pixels can show. A 200,000-frame take drew every frame
//! of every series into the report's SVG (105 MB of HTML that a browser takes minutes over),
//! where a chart 960 pixels wide shows at most a few values per pixel column. It owns the rules,
//! each of which leaves the drawing the same to within a pixel: a line keeps, per pixel column,
//! its first, lowest, highest and last points (M4: Jugel et al., "M4: a visualization-oriented
//! time series data aggregation", VLDB 2014), scattered dots keep one dot per pixel cell, and
//! shaded spans closer than a pixel are drawn as one. A line of at most four points a pixel column,
//! and dots no more than the chart's columns, are returned as they are: short takes draw every
//! point.

use std::collections::HashSet;

/// A line's points (x ascending) reduced to the first, lowest, highest and last of each of
/// `columns` equal columns of `x_range`.
pub fn line(points: &[(f64, f64)], x_range: (f64, f64), columns: u32) -> Vec<(f64, f64)> {
    let columns = columns.max(1) as usize;
    if points.len() <= 4 * columns {
        return points.to_vec();
    }
    let column = column_of(x_range, columns);
    let mut out = Vec::with_capacity(4 * columns);
    let mut start = 0;
    while start < points.len() {
        let c = column(points[start].0);
        let mut end = start + 1;
        while end < points.len() && column(points[end].0) == c {
            end += 1;
        }
        let bucket = &points[start..end];
        let by_y = |a: &&(f64, f64), b: &&(f64, f64)| a.1.total_cmp(&b.1);
        let lo = bucket.iter().enumerate().min_by(|a, b| by_y(&a.1, &b.1));
        let hi = bucket.iter().enumerate().max_by(|a, b| by_y(&a.1, &b.1));
        let mut keep = vec![0, bucket.len() - 1];
        keep.extend(lo.map(|(i, _)| i));
        keep.extend(hi.map(|(i, _)| i));
        keep.sort_unstable();
        keep.dedup();
        out.extend(keep.into_iter().map(|i| bucket[i]));
        start = end;
    }
    out
}

/// Dots on a chart `pixels` wide and high reduced to the first of each `cell` by `cell` pixel
/// square over the two ranges, in their order: a dot `cell` pixels wide drawn over others in its
/// own square adds nothing that can be seen.
pub fn dots(
    points: &[(f64, f64)],
    x_range: (f64, f64),
    y_range: (f64, f64),
    pixels: (u32, u32),
    cell: u32,
) -> Vec<(f64, f64)> {
    if points.len() <= pixels.0 as usize {
        return points.to_vec();
    }
    let cell = cell.max(1);
    let columns = (pixels.0 / cell).max(1) as usize;
    let rows = (pixels.1 / cell).max(1) as usize;
    let (column, row) = (column_of(x_range, columns), column_of(y_range, rows));
    let mut seen = HashSet::new();
    points
        .iter()
        .copied()
        .filter(|&(x, y)| seen.insert((column(x), row(y))))
        .collect()
}

/// Spans (x ascending, not overlapping) with those less than `gap` apart merged into one.
pub fn spans(spans: &[(f64, f64)], gap: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(spans.len());
    for &(a, b) in spans {
        match out.last_mut() {
            Some(last) if a - last.1 < gap => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

/// The column (0..n) of a value in `range` cut into `n` equal columns; values outside go to the
/// end columns.
fn column_of((lo, hi): (f64, f64), n: usize) -> impl Fn(f64) -> usize {
    let scale = if hi > lo { n as f64 / (hi - lo) } else { 0.0 };
    move |v| (((v - lo) * scale).floor().max(0.0) as usize).min(n - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_line_keeps_each_columns_extremes_and_ends() {
        // 10,000 points of a sine in 100 columns: each column's 100 points become its first,
        // lowest, highest and last, so the drawn envelope is the same.
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, (i as f64 * 0.37).sin() * (i as f64 * 1e-3)))
            .collect();
        let thin = line(&pts, (0.0, 10_000.0), 100);
        assert!(thin.len() <= 400, "{}", thin.len());
        assert!(thin.windows(2).all(|w| w[0].0 < w[1].0));
        for c in 0..100 {
            let bucket = &pts[c * 100..(c + 1) * 100];
            let kept: Vec<_> = thin.iter().filter(|p| (p.0 as usize) / 100 == c).collect();
            let max = bucket.iter().map(|p| p.1).fold(f64::MIN, f64::max);
            let min = bucket.iter().map(|p| p.1).fold(f64::MAX, f64::min);
            assert!(kept.iter().any(|p| p.1 == max) && kept.iter().any(|p| p.1 == min));
            assert_eq!(kept.first().unwrap().0, bucket[0].0);
            assert_eq!(kept.last().unwrap().0, bucket[99].0);
        }
    }

    #[test]
    fn short_series_are_drawn_whole() {
        let pts: Vec<(f64, f64)> = (0..300).map(|i| (i as f64, (i % 7) as f64)).collect();
        assert_eq!(line(&pts, (0.0, 300.0), 960), pts);
        assert_eq!(dots(&pts, (0.0, 300.0), (0.0, 7.0), (960, 200), 4), pts);
    }

    #[test]
    fn dots_keep_one_per_cell() {
        // Two clusters, each inside one 4-pixel cell of a 40 x 40 pixel chart.
        let pts: Vec<(f64, f64)> = (0..1000)
            .map(|i| {
                let k = (i % 2) as f64;
                (
                    k * 5.0 + 0.01 * (i % 13) as f64,
                    k * 5.0 + 0.01 * (i % 11) as f64,
                )
            })
            .collect();
        let thin = dots(&pts, (0.0, 10.0), (0.0, 10.0), (40, 40), 4);
        assert_eq!(thin, vec![pts[0], pts[1]]);
    }

    #[test]
    fn spans_closer_than_a_pixel_merge() {
        let s = spans(&[(0.0, 1.0), (1.05, 2.0), (3.0, 4.0)], 0.1);
        assert_eq!(s, vec![(0.0, 2.0), (3.0, 4.0)]);
    }
}
