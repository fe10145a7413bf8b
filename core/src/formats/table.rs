//! A numeric CSV table with an optional header: the common shape of every DLTdv-family file.
//! It owns the CSV parsing the formats share (numbers, NaN, the header) and knows no column
//! names, which are each format's; it is private to `formats`.

use std::path::Path;

use crate::error::{Error, Result};

/// A parsed table: its header (empty when the file has none) and its rows of numbers, NaN where a
/// value is missing. Every row has the header's width (without a header, the first row's).
pub(crate) struct Table {
    /// The header's names, as written (trimmed).
    pub header: Vec<String>,
    /// The data rows, in file order, blank lines skipped.
    pub rows: Vec<Vec<f64>>,
    /// File line of each row (1-based), for errors found after parsing.
    pub lines: Vec<usize>,
}

/// The largest magnitude a cell may hold.
pub(crate) const MAX_MAGNITUDE: f64 = 1e12;

/// Reads a comma-separated numeric table. `NaN` (any case) and empty cells are missing values;
/// anything else that is not a number is an error naming the line and the column.
pub(crate) fn read(path: &Path, has_header: bool) -> Result<Table> {
    let text = super::read_text(path)?;
    parse(path, &text, has_header)
}

/// Parses `text` (read from `path`, which errors name) as `read` does.
pub(crate) fn parse(path: &Path, text: &str, has_header: bool) -> Result<Table> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut header: Option<Vec<String>> = None;
    let mut width: Option<usize> = None;
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            Error::parse(path, line, None, format!("not valid CSV: {e}"))
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        if rec.iter().all(str::is_empty) {
            continue;
        }
        if header.is_none() && width.is_none() {
            refuse_other_separators(path, line, &rec)?;
        }
        if has_header && header.is_none() {
            header = Some(read_header(path, line, &rec)?);
            width = Some(rec.len());
            continue;
        }
        let w = *width.get_or_insert(rec.len());
        if rec.len() != w {
            return Err(Error::parse(
                path,
                Some(line),
                None,
                format!(
                    "{} fields where the {} has {w}",
                    rec.len(),
                    if has_header { "header" } else { "first row" }
                ),
            ));
        }
        rows.push(read_row(path, line, &rec, header.as_deref())?);
        lines.push(line);
    }
    if has_header && header.is_none() {
        return Err(Error::parse(path, None, None, "the file is empty"));
    }
    if !has_header && rows.is_empty() {
        return Err(Error::parse(path, None, None, "the file is empty"));
    }
    Ok(Table {
        header: header.unwrap_or_default(),
        rows,
        lines,
    })
}

/// The first record, when it is one field that holds semicolons or tabs: a file saved with another
/// separator, named as such rather than as a one-column table.
fn refuse_other_separators(path: &Path, line: usize, rec: &csv::StringRecord) -> Result<()> {
    if rec.len() != 1 {
        return Ok(());
    }
    for (sep, name) in [(';', "semicolons"), ('\t', "tabs")] {
        if rec[0].contains(sep) {
            return Err(Error::parse(
                path,
                Some(line),
                None,
                format!(
                    "its fields are separated by {name}; wingfit reads comma-separated files as DLTdv writes them (save it as CSV with commas, and points as decimal points)"
                ),
            ));
        }
    }
    Ok(())
}

/// The header row's names; a row of numbers is a missing header.
fn read_header(path: &Path, line: usize, rec: &csv::StringRecord) -> Result<Vec<String>> {
    if rec.iter().all(|c| c.parse::<f64>().is_ok()) {
        return Err(Error::parse(
            path,
            Some(line),
            None,
            "the first row is numbers, not a header: this file needs its header row (DLTdv and Argus files begin with one, such as pt1_cam1_X,pt1_cam1_Y,...), which names the points and cameras",
        ));
    }
    Ok(rec.iter().map(str::to_owned).collect())
}

/// One data row's values, NaN for a missing one; errors name the column by `header` when there is
/// one, else by its number.
fn read_row(
    path: &Path,
    line: usize,
    rec: &csv::StringRecord,
    header: Option<&[String]>,
) -> Result<Vec<f64>> {
    let mut row = Vec::with_capacity(rec.len());
    for (k, cell) in rec.iter().enumerate() {
        let field = || header.map_or_else(|| format!("column {}", k + 1), |h| h[k].clone());
        let v = if cell.is_empty() || cell.eq_ignore_ascii_case("nan") {
            f64::NAN
        } else {
            cell.parse::<f64>().map_err(|_| {
                Error::parse(
                    path,
                    Some(line),
                    Some(&field()),
                    format!("`{cell}` is not a number"),
                )
            })?
        };
        // Infinities, and magnitudes no coordinate, residual, coefficient or offset has,
        // are a corrupt cell: refused, not dropped as a missing value.
        if v.is_infinite() || v.abs() > MAX_MAGNITUDE {
            return Err(Error::parse(
                path,
                Some(line),
                Some(&field()),
                format!(
                    "`{cell}` is not a plausible value (wingfit reads finite numbers within ±{MAX_MAGNITUDE:e}; NaN or an empty cell marks a missing one)"
                ),
            ));
        }
        row.push(v);
    }
    Ok(row)
}
