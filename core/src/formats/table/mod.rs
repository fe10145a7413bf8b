//! A numeric CSV table with an optional header: the common shape of every DLTdv-family file.
//! It owns the CSV parsing the formats share (numbers, NaN, the header) and knows no column
//! names, which are each format's; it is private to `formats`.
//!
//! Two parsers give the same table: `lines`, for files without quotes (every file DLTdv, Argus,
//! pandas or wingfit writes), splits lines and fields itself, in parallel blocks for a large
//! file; the `csv` crate reads the rest, whose quoted fields may hold commas and newlines.

mod lines;

use std::path::Path;

use crate::error::{Error, Result};
use crate::formats::number::cell_value;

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
    let bytes = super::read_bytes(path)?;
    super::refuse_other(path, &bytes)?;
    let text = super::utf8_text(path, &bytes)?;
    let t = parse(path, text, has_header);
    let size = bytes.len();
    super::drop_aside(bytes, size);
    t
}

/// Parses `text` (read from `path`, which errors name; UTF-8, its byte-order mark dropped) as
/// `read` does.
pub(crate) fn parse(path: &Path, text: &[u8], has_header: bool) -> Result<Table> {
    let t = if lines::can_parse(text) {
        lines::parse(path, text, has_header)?
    } else {
        parse_quoted(path, text, has_header)?
    };
    if has_header && t.header.is_empty() {
        return Err(Error::parse(path, None, None, "the file is empty"));
    }
    if !has_header && t.rows.is_empty() {
        return Err(Error::parse(path, None, None, "the file is empty"));
    }
    Ok(t)
}

/// What is wrong with a row, told before its line is known: a block parsed in parallel learns
/// the line it starts on only once the blocks before it are parsed.
pub(super) struct RowError {
    field: Option<String>,
    message: String,
}

impl RowError {
    fn at(self, path: &Path, line: usize) -> Error {
        Error::parse(path, Some(line), self.field.as_deref(), self.message)
    }

    fn width(got: usize, want: usize, has_header: bool) -> RowError {
        RowError {
            field: None,
            message: format!(
                "{got} fields where the {} has {want}",
                if has_header { "header" } else { "first row" }
            ),
        }
    }
}

/// Parses the `csv` crate's records: any CSV, quoted fields included.
fn parse_quoted(path: &Path, text: &[u8], has_header: bool) -> Result<Table> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text);
    let mut header: Option<Vec<String>> = None;
    let mut width: Option<usize> = None;
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    let mut rec = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut rec) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                let line = e.position().map(|p| p.line() as usize);
                return Err(Error::parse(
                    path,
                    line,
                    None,
                    format!("not valid CSV: {e}"),
                ));
            }
        }
        let line = rec.position().map_or(0, |p| record_line(text, p));
        if rec.iter().all(str::is_empty) {
            continue;
        }
        if header.is_none() && width.is_none() {
            let fields: Vec<&str> = rec.iter().collect();
            refuse_other_separators(path, line, &fields)?;
            if has_header {
                header = Some(read_header(path, line, &fields)?);
                width = Some(rec.len());
                continue;
            }
        }
        let w = *width.get_or_insert(rec.len());
        if rec.len() != w {
            return Err(RowError::width(rec.len(), w, has_header).at(path, line));
        }
        let mut row = Vec::with_capacity(w);
        read_cells(rec.iter().map(str::as_bytes), header.as_deref(), &mut row)
            .map_err(|e| e.at(path, line))?;
        rows.push(row);
        lines.push(line);
    }
    Ok(Table {
        header: header.unwrap_or_default(),
        rows,
        lines,
    })
}

/// The line a record starts on. The `csv` crate gives the position where it began to look for
/// the record, before the empty lines it skips (and, in a `\r\n` file, before the `\n` of the
/// line ending it stopped at), so those are counted here.
fn record_line(text: &[u8], p: &csv::Position) -> usize {
    let skipped = text
        .get(p.byte() as usize..)
        .unwrap_or_default()
        .iter()
        .take_while(|&&b| b == b'\n' || b == b'\r')
        .filter(|&&b| b == b'\n')
        .count();
    p.line() as usize + skipped
}

/// The first record, when it is one field that holds semicolons or tabs: a file saved with another
/// separator, named as such rather than as a one-column table.
fn refuse_other_separators(path: &Path, line: usize, fields: &[&str]) -> Result<()> {
    let [only] = fields else {
        return Ok(());
    };
    for (sep, name) in [(';', "semicolons"), ('\t', "tabs")] {
        if only.contains(sep) {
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
fn read_header(path: &Path, line: usize, fields: &[&str]) -> Result<Vec<String>> {
    if fields.iter().all(|c| c.parse::<f64>().is_ok()) {
        return Err(Error::parse(
            path,
            Some(line),
            None,
            "the first row is numbers, not a header: this file needs its header row (DLTdv and Argus files begin with one, such as pt1_cam1_X,pt1_cam1_Y,...), which names the points and cameras",
        ));
    }
    Ok(fields.iter().map(|&f| f.to_owned()).collect())
}

/// One data row's trimmed cells appended to `row`, NaN for a missing one; errors name the
/// column by `header` when there is one, else by its number. The caller has checked the width.
fn read_cells<'a>(
    cells: impl Iterator<Item = &'a [u8]>,
    header: Option<&[String]>,
    row: &mut Vec<f64>,
) -> std::result::Result<(), RowError> {
    for (k, cell) in cells.enumerate() {
        let v = cell_value(cell);
        // Infinities, and magnitudes no coordinate, residual, coefficient or offset has,
        // are a corrupt cell: refused, not dropped as a missing value.
        match v {
            Some(v) if !(v.is_infinite() || v.abs() > MAX_MAGNITUDE) => row.push(v),
            _ => return Err(cell_error(k, cell, v.is_some(), header)),
        }
    }
    Ok(())
}

#[cold]
fn cell_error(k: usize, cell: &[u8], is_number: bool, header: Option<&[String]>) -> RowError {
    let field = header
        .and_then(|h| h.get(k).cloned())
        .unwrap_or_else(|| format!("column {}", k + 1));
    let cell = String::from_utf8_lossy(cell);
    let message = if is_number {
        format!(
            "`{cell}` is not a plausible value (wingfit reads finite numbers within ±{MAX_MAGNITUDE:e}; NaN or an empty cell marks a missing one)"
        )
    } else {
        format!("`{cell}` is not a number")
    };
    RowError {
        field: Some(field),
        message,
    }
}

#[cfg(test)]
mod tests;
