//! The table parser for files without quotes, which is every file DLTdv, Argus, pandas and
//! wingfit write. Without a quote character CSV is plain: a record is a line (ending in `\n` or
//! `\r\n`) and its fields are split at commas, so splitting them here gives the `csv` crate's
//! records (empty lines skipped, fields trimmed as `str::trim` does) at a fraction of its
//! state machine's cost, and a large file splits into blocks at line ends that parse on every
//! core. A file with a quote, or a `\r` that does not end a line, goes to the `csv` crate.

use std::path::Path;

use memchr::{memchr, memchr2_iter};
use rayon::prelude::*;

use super::{MAX_MAGNITUDE, RowError, Table, read_cells, read_header, refuse_other_separators};
use crate::error::Result;

/// Files from this size on are parsed in parallel blocks; below it one thread is quicker.
pub(super) const PARALLEL_FROM: usize = 8 << 20;
/// About how much text one block holds.
const BLOCK: usize = 2 << 20;

/// True when `text` has no quote and every `\r` in it ends a line: then its records are its
/// lines split at commas.
pub(super) fn can_parse(text: &[u8]) -> bool {
    let plain = |(k, chunk): (usize, &[u8])| {
        memchr2_iter(b'"', b'\r', chunk)
            .all(|i| chunk[i] == b'\r' && text.get(k * BLOCK + i + 1) == Some(&b'\n'))
    };
    if text.len() < PARALLEL_FROM {
        plain((0, text))
    } else {
        text.par_chunks(BLOCK).enumerate().all(plain)
    }
}

/// Parses `text`, which `can_parse` accepted.
pub(super) fn parse(path: &Path, text: &[u8], has_header: bool) -> Result<Table> {
    let mut t = Table {
        header: Vec::new(),
        rows: Vec::new(),
        lines: Vec::new(),
    };
    // The header (or, without one, the first row) sets the width that every block checks.
    let mut line = 1;
    let mut rest = text;
    let mut width = None;
    while width.is_none() && !rest.is_empty() {
        let (record, after) = next_line(rest);
        rest = after;
        let fields: Vec<&[u8]> = fields(record).collect();
        if fields.iter().all(|f| f.is_empty()) {
            line += 1;
            continue;
        }
        let text: Vec<&str> = fields
            .iter()
            .map(|f| std::str::from_utf8(f).unwrap_or_default())
            .collect();
        refuse_other_separators(path, line, &text)?;
        if has_header {
            t.header = read_header(path, line, &text)?;
        } else {
            let mut row = Vec::with_capacity(fields.len());
            read_cells(fields.iter().copied(), None, &mut row).map_err(|e| e.at(path, line))?;
            t.rows.push(row);
            t.lines.push(line);
        }
        width = Some(fields.len());
        line += 1;
    }
    let Some(width) = width else {
        return Ok(t);
    };
    let header = has_header.then_some(t.header.as_slice());
    let blocks = split_blocks(rest);
    let parsed: Vec<std::result::Result<Block, (usize, RowError)>> = if blocks.len() > 1 {
        blocks
            .par_iter()
            .map(|b| parse_block(b, width, header, has_header))
            .collect()
    } else {
        blocks
            .iter()
            .map(|b| parse_block(b, width, header, has_header))
            .collect()
    };
    // In file order, so that the error reported is the first in the file, and each block's
    // lines are counted from where the blocks before it ended.
    for b in parsed {
        let b = b.map_err(|(at, e)| e.at(path, line + at))?;
        t.lines.extend(b.lines.iter().map(|&l| line + l));
        t.rows.extend(b.rows);
        line += b.n_lines;
    }
    Ok(t)
}

/// The first line of `text` without its `\n` or `\r\n`, and the text after it.
#[inline]
fn next_line(text: &[u8]) -> (&[u8], &[u8]) {
    let (line, rest) = match memchr(b'\n', text) {
        Some(i) => (&text[..i], &text[i + 1..]),
        None => (text, &text[text.len()..]),
    };
    (line.strip_suffix(b"\r").unwrap_or(line), rest)
}

/// A record's fields, each trimmed as the `csv` crate's `Trim::All` trims a `StringRecord`.
#[inline]
fn fields(record: &[u8]) -> impl Iterator<Item = &[u8]> {
    record.split(|&b| b == b',').map(trim)
}

#[inline]
fn trim(cell: &[u8]) -> &[u8] {
    let plain = |b: &u8| b.is_ascii() && !b.is_ascii_whitespace() && *b != 0x0b;
    match (cell.first(), cell.last()) {
        (Some(a), Some(z)) if plain(a) && plain(z) => cell,
        (None, _) => cell,
        // Unicode white space too, as `str::trim` does; a cell split at ASCII bytes out of
        // UTF-8 text is UTF-8.
        _ => std::str::from_utf8(cell).map_or(cell, |s| s.trim().as_bytes()),
    }
}

/// `text` cut into blocks of about `BLOCK` bytes, each ending just after a `\n` (the last
/// where the text ends); one block when the text is small.
fn split_blocks(text: &[u8]) -> Vec<&[u8]> {
    if text.len() < PARALLEL_FROM {
        return vec![text];
    }
    let mut blocks = Vec::with_capacity(text.len() / BLOCK + 1);
    let mut rest = text;
    while rest.len() > BLOCK {
        match memchr(b'\n', &rest[BLOCK..]) {
            Some(i) => {
                let (b, r) = rest.split_at(BLOCK + i + 1);
                blocks.push(b);
                rest = r;
            }
            None => break,
        }
    }
    blocks.push(rest);
    blocks
}

/// One block's rows, with their lines counted from the block's first line (0).
struct Block {
    rows: Vec<Vec<f64>>,
    lines: Vec<usize>,
    /// Lines the block holds: where the next block's lines start.
    n_lines: usize,
}

/// Parses a block of whole lines; Err is the first bad row's line in the block (0-based) and
/// what is wrong with it.
fn parse_block(
    text: &[u8],
    width: usize,
    header: Option<&[String]>,
    has_header: bool,
) -> std::result::Result<Block, (usize, RowError)> {
    let mut b = Block {
        rows: Vec::new(),
        lines: Vec::new(),
        n_lines: 0,
    };
    let mut rest = text;
    while !rest.is_empty() {
        let (record, after) = next_line(rest);
        let at = b.n_lines;
        rest = after;
        b.n_lines += 1;
        let mut row = Vec::with_capacity(width);
        // A row of plain numbers (all but a few rows of any file) in one pass; a row with
        // anything else, or with every value missing (perhaps a blank line), is read again below.
        if plain_row(record, width, &mut row) && !row.iter().all(|v| v.is_nan()) {
            b.rows.push(row);
            b.lines.push(at);
            continue;
        }
        row.clear();
        let parsed = read_cells(fields(record), header, &mut row);
        // A row of empty cells (a blank line among them) is skipped; only a row whose every
        // value is missing can be one.
        let blank = || fields(record).all(|f| f.is_empty());
        match parsed {
            Ok(()) if row.len() == width => {
                if row.iter().all(|v| v.is_nan()) && blank() {
                    continue;
                }
            }
            Ok(()) if blank() => continue,
            Ok(()) => return Err((at, RowError::width(row.len(), width, has_header))),
            // The width is checked before the cells, as in the `csv` crate's path, so that a
            // short row is named as short and not by a cell it misplaces.
            Err(e) => {
                let n = fields(record).count();
                let e = if n == width {
                    e
                } else {
                    RowError::width(n, width, has_header)
                };
                return Err((at, e));
            }
        }
        b.rows.push(row);
        b.lines.push(at);
    }
    // A block ends in `\n`, so the line after it starts the next block; the last block may
    // end without one, and then no block follows.
    Ok(b)
}

/// Reads `record` into `row` when it is `width` cells, each a number fast-float2 reads whole
/// (within `MAX_MAGNITUDE`), `NaN` or empty, with nothing around them; false (and `row` holding
/// part of it) otherwise. Each number is parsed where it starts, up to the comma, so the line
/// is scanned once rather than split first. A value is what `read_cells` gives for the cell:
/// fast-float2's `parse` is `parse_partial` over the whole cell, and the cell here ends where
/// the number does.
#[inline]
fn plain_row(record: &[u8], width: usize, row: &mut Vec<f64>) -> bool {
    let mut rest = record;
    loop {
        let v = match rest.first() {
            None | Some(b',') => f64::NAN,
            Some(b'N') if rest.starts_with(b"NaN") => {
                rest = &rest[3..];
                f64::NAN
            }
            Some(_) => match fast_float2::parse_partial::<f64, _>(rest) {
                // NaN and infinities fail the bound: `read_cells` decides about them.
                Ok((v, n)) if v.abs() <= MAX_MAGNITUDE => {
                    rest = &rest[n..];
                    v
                }
                _ => return false,
            },
        };
        row.push(v);
        match rest.split_first() {
            None => return row.len() == width,
            Some((b',', after)) if row.len() < width => rest = after,
            _ => return false,
        }
    }
}
