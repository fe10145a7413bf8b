//! The CSV files of `wingfit calibrate`: the calibration object (`x,y,z`, optionally a leading
//! `name` column, one control point per row) and each camera's digitised control points (`u,v`, one
//! row per control point in the same order, NaN where the point is not visible).
//! It owns reading these two files (nothing here writes them); the calibration itself is
//! `capture::calibrate`'s.

use std::path::Path;

use super::table;
use crate::error::{Error, Result};

/// A calibration object: its control points, in file order.
pub struct Object {
    /// Each point's name: the `name` column, or its 1-based row number as text.
    pub names: Vec<String>,
    /// Each point's position, in the object's (the calibration frame's) units.
    pub points: Vec<[f64; 3]>,
}

/// Reads a calibration-object CSV: a header `x,y,z` or `name,x,y,z`, then one point per row, every
/// coordinate a finite number.
pub fn read_object(path: &Path) -> Result<Object> {
    let text = super::read_text(path)?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut names = Vec::new();
    let mut points = Vec::new();
    let mut named: Option<bool> = None;
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            Error::parse(
                path,
                e.position().map(|p| p.line() as usize),
                None,
                format!("not valid CSV: {e}"),
            )
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        if rec.iter().all(str::is_empty) {
            continue;
        }
        let Some(has_name) = named else {
            let h: Vec<&str> = rec.iter().collect();
            named = Some(match h.as_slice() {
                ["x", "y", "z"] => false,
                ["name", "x", "y", "z"] => true,
                _ => {
                    return Err(Error::parse(
                        path,
                        Some(line),
                        None,
                        format!(
                            "the header must be `x,y,z` or `name,x,y,z`, not `{}`",
                            h.join(",")
                        ),
                    ));
                }
            });
            continue;
        };
        let want = if has_name { 4 } else { 3 };
        if rec.len() != want {
            return Err(Error::parse(
                path,
                Some(line),
                None,
                format!("{} fields where the header has {want}", rec.len()),
            ));
        }
        let off = usize::from(has_name);
        let mut p = [0.0; 3];
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            let cell = &rec[off + k];
            p[k] = cell
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    Error::parse(
                        path,
                        Some(line),
                        Some(axis),
                        format!("`{cell}` is not a finite number"),
                    )
                })?;
        }
        names.push(if has_name {
            rec[0].to_owned()
        } else {
            format!("{}", points.len() + 1)
        });
        points.push(p);
    }
    if named.is_none() {
        return Err(Error::parse(path, None, None, "the file is empty"));
    }
    Ok(Object { names, points })
}

/// One camera's image points, None where not visible.
pub fn read_image(path: &Path) -> Result<Vec<Option<[f64; 2]>>> {
    let t = table::read(path, true)?;
    if t.header != ["u", "v"] {
        return Err(Error::parse(
            path,
            Some(1),
            None,
            format!("the header must be `u,v`, not `{}`", t.header.join(",")),
        ));
    }
    Ok(t.rows
        .iter()
        .map(|r| (r[0].is_finite() && r[1].is_finite()).then_some([r[0], r[1]]))
        .collect())
}
