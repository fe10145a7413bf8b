//! The one error type of wingfit-core. Every variant that comes from a file names the file and, where
//! it can, the line (1-based, as an editor shows it) and the column or field.
//! It owns the error type and imports no other module of the crate, so that every module can
//! return it without making an import circle.

use std::path::PathBuf;

/// Every failure of wingfit-core. Its `Display` is the message for the user, and names the file
/// where there is one.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file failed. The OS error is part of the message, and not also its
    /// source, so that it prints once.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        error: std::io::Error,
    },
    /// A problem at a known place in an input file.
    #[error("{path}{}: {message}", location(*line, field.as_deref()))]
    Parse {
        /// The file.
        path: PathBuf,
        /// The line, 1-based, when known.
        line: Option<usize>,
        /// The column or field name, when known (clipped to 80 characters).
        field: Option<String>,
        /// What is wrong (clipped to 600 characters).
        message: String,
    },
    /// Inputs that parse but cannot be used together or for the computation asked for.
    #[error("{0}")]
    Invalid(String),
}

fn location(line: Option<usize>, field: Option<&str>) -> String {
    match (line, field) {
        (Some(l), Some(f)) => format!(", line {l}, field `{f}`"),
        (Some(l), None) => format!(", line {l}"),
        (None, Some(f)) => format!(", field `{f}`"),
        (None, None) => String::new(),
    }
}

impl Error {
    /// A `Parse` error; a field name longer than 80 characters or a message longer than 600 is
    /// clipped, saying how much was left out.
    pub fn parse(
        path: impl Into<PathBuf>,
        line: Option<usize>,
        field: Option<&str>,
        message: impl Into<String>,
    ) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            field: field.map(|f| clip(f, 80)),
            message: clip(&message.into(), 600),
        }
    }

    /// An `Invalid` error with this message.
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid(message.into())
    }
}

/// A message quoting a 30 MB cell or a header of 50,000 names stays readable.
fn clip(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        return s.to_owned();
    }
    let kept: String = s.chars().take(max).collect();
    format!("{kept}… ({} more characters)", s.chars().count() - max)
}

/// A result whose error is wingfit-core's `Error` unless said otherwise.
pub type Result<T, E = Error> = std::result::Result<T, E>;
