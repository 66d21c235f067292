//! Errors from reading data files: each names the file, the line (1-based) and what was wrong.
//!
//! Loaders in [`crate::maps`] and [`crate::frenet`] return [`DataError`]; the stage crates reuse it
//! for their own data formats through [`parse_columns`] so every message looks the same.

use std::fmt;
use std::path::Path;

/// A problem in a data file, located by file and line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {kind}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct DataError {
    /// The file (or a description of the source, such as `<inline>`).
    pub file: String,
    /// The 1-based line, when the problem is on one line.
    pub line: Option<usize>,
    /// What was wrong.
    pub kind: DataErrorKind,
}

/// What was wrong in a data file.
#[derive(Debug, Clone, PartialEq)]
pub enum DataErrorKind {
    /// The file could not be read.
    Io(String),
    /// A row has fewer columns than the format needs.
    MissingColumn {
        /// 1-based column number.
        column: usize,
        /// The column's name in the format.
        name: &'static str,
    },
    /// A column does not parse as a number.
    NotANumber {
        /// 1-based column number.
        column: usize,
        /// The column's name in the format.
        name: &'static str,
        /// The text found there.
        found: String,
    },
    /// A column parses but is NaN or infinite.
    NotFinite {
        /// 1-based column number.
        column: usize,
        /// The column's name in the format.
        name: &'static str,
    },
    /// A row has more columns than the format allows.
    ExtraColumn {
        /// How many columns the format has.
        expected: usize,
        /// How many the row has.
        found: usize,
    },
    /// Any other problem, described in words.
    Invalid(String),
}

impl fmt::Display for DataErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(message) => write!(f, "cannot read: {message}"),
            Self::MissingColumn { column, name } => write!(f, "missing column {column} ({name})"),
            Self::NotANumber { column, name, found } => {
                write!(f, "column {column} ({name}): expected a number, found '{found}'")
            }
            Self::NotFinite { column, name } => write!(f, "column {column} ({name}): value is not finite"),
            Self::ExtraColumn { expected, found } => write!(f, "expected {expected} columns, found {found}"),
            Self::Invalid(message) => f.write_str(message),
        }
    }
}

impl DataError {
    /// An error on a given line.
    #[must_use]
    pub fn at_line(file: impl Into<String>, line: usize, kind: DataErrorKind) -> Self {
        Self { file: file.into(), line: Some(line), kind }
    }

    /// An error about the file as a whole.
    #[must_use]
    pub fn in_file(file: impl Into<String>, kind: DataErrorKind) -> Self {
        Self { file: file.into(), line: None, kind }
    }

    /// An error describing a failed read of `path`.
    #[must_use]
    pub fn io(path: &Path, error: &std::io::Error) -> Self {
        Self::in_file(path.display().to_string(), DataErrorKind::Io(error.to_string()))
    }
}

/// Reads a whole text file, mapping failure to a [`DataError`] naming the file.
pub fn read_text(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|e| DataError::io(path, &e))
}

/// How columns are separated in a text format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Separator {
    /// Any run of spaces or tabs.
    Whitespace,
    /// Commas (surrounding spaces are trimmed).
    Comma,
}

/// Parses every non-blank line of `text` into exactly `names.len()` finite numbers.
///
/// Returns the rows with their 1-based line numbers. Lines that are empty or start with `#` are
/// skipped. `file` is only used in error messages.
pub fn parse_columns<const N: usize>(
    text: &str,
    file: &str,
    separator: Separator,
    names: [&'static str; N],
) -> Result<Vec<(usize, [f64; N])>, DataError> {
    let mut rows = Vec::new();
    for (index, raw_line) in text.lines().enumerate() {
        let line_number = index + 1;
        let line = raw_line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = match separator {
            Separator::Whitespace => line.split_whitespace().collect(),
            Separator::Comma => line.split(',').map(str::trim).collect(),
        };
        if fields.len() > N {
            return Err(DataError::at_line(
                file,
                line_number,
                DataErrorKind::ExtraColumn { expected: N, found: fields.len() },
            ));
        }
        let mut row = [0.0; N];
        for (column, name) in names.iter().enumerate() {
            let Some(field) = fields.get(column) else {
                return Err(DataError::at_line(
                    file,
                    line_number,
                    DataErrorKind::MissingColumn { column: column + 1, name },
                ));
            };
            let value: f64 = field.parse().map_err(|_| {
                DataError::at_line(
                    file,
                    line_number,
                    DataErrorKind::NotANumber { column: column + 1, name, found: (*field).to_owned() },
                )
            })?;
            if !value.is_finite() {
                return Err(DataError::at_line(
                    file,
                    line_number,
                    DataErrorKind::NotFinite { column: column + 1, name },
                ));
            }
            row[column] = value;
        }
        rows.push((line_number, row));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_file_line_and_column() {
        let check = |text: &str, expected: &str| {
            let error = parse_columns(text, "map.txt", Separator::Whitespace, ["x", "y"]).unwrap_err();
            assert_eq!(error.to_string(), expected);
        };
        check("1 2\n3", "map.txt:2: missing column 2 (y)");
        check("1 2\n\n3 abc", "map.txt:3: column 2 (y): expected a number, found 'abc'");
        check("nan 2", "map.txt:1: column 1 (x): value is not finite");
        check("1 2 3", "map.txt:1: expected 2 columns, found 3");
        let rows = parse_columns("# header\n1,2\n 3 , 4 \n", "f.csv", Separator::Comma, ["a", "b"]).unwrap();
        assert_eq!(rows, vec![(2, [1.0, 2.0]), (3, [3.0, 4.0])]);
    }
}
