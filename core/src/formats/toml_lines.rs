//! Where a TOML file's parts are, in lines, for error messages: toml reports byte spans and
//! serde forgets positions, while editors count lines. Shared by the session, the rig and the
//! anipose calibration readers; it knows nothing of what the files mean.

use std::path::Path;

use crate::error::Error;

/// A TOML error with its line: toml reports a byte span, editors count lines.
pub(crate) fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> Error {
    let line = e.span().map(|s| line_of(text, s.start));
    Error::parse(path, line, None, e.message().trim().to_owned())
}

/// The line of the `i`th `[[name]]` table, for errors in fields serde has already parsed.
pub(crate) fn array_table_line(text: &str, name: &str, i: usize) -> Option<usize> {
    let head = format!("[[{name}]]");
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim() == head)
        .nth(i)
        .map(|(k, _)| k + 1)
}

/// The line of `key` inside the `i`th `[[name]]` table (or the table's own line when the key is
/// not written there), so that an error in the second camera points at the second camera.
pub(crate) fn array_table_key_line(text: &str, name: &str, i: usize, key: &str) -> Option<usize> {
    Some(key_line_in_table(
        text,
        array_table_line(text, name, i)?,
        key,
    ))
}

/// The line of `key` in the table whose header is on line `start` (1-based), or `start` when
/// the key is not written on a line of its own before the next table.
pub(crate) fn key_line_in_table(text: &str, start: usize, key: &str) -> usize {
    text.lines()
        .enumerate()
        .skip(start)
        .take_while(|(_, l)| !l.trim_start().starts_with('['))
        .find(|(_, l)| {
            l.trim_start()
                .strip_prefix(key)
                .is_some_and(|r| r.trim_start().starts_with('='))
        })
        .map_or(start, |(k, _)| k + 1)
}

/// The 1-based line of byte `offset` in `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}
