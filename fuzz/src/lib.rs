//! What every fuzz target asserts besides "no panic": a rejected input's error names the file
//! it was given and a line that exists in the text; an accepted one reads back the same after
//! it is written out again (the targets' `write_*` helpers, in Rust's shortest round-trip float
//! form).

use common::error::DataError;
use std::fmt::Write as _;

/// The file name every target hands its parser, so the errors can be checked to name it.
pub const FILE: &str = "fuzz-input";

/// The number of lines of `text` as an editor counts them (a last line without a newline
/// counts; an empty text has one line).
#[must_use]
pub fn line_count(text: &str) -> usize {
    text.split('\n').count()
}

/// Asserts that `error` names [`FILE`] and, when it names a line, one of `text`'s lines, and
/// that its message is not empty.
pub fn assert_located(error: &DataError, text: &str) {
    assert_located_in(error, FILE, text);
}

/// [`assert_located`] for a parser that was handed `file` as the name of `text`.
pub fn assert_located_in(error: &DataError, file: &str, text: &str) {
    assert_eq!(error.file, file, "the error names its file: {error}");
    if let Some(line) = error.line {
        assert!(line >= 1 && line <= line_count(text), "line {line} of a {}-line text: {error}", line_count(text));
    }
    let message = error.to_string();
    assert!(message.starts_with(file) && message.len() > file.len() + 2, "a message naming the file: {message}");
}

/// Splits fuzz input into two texts at the first NUL byte (the second is empty without one),
/// for the formats that come as a pair of files.
#[must_use]
pub fn split_pair(text: &str) -> (&str, &str) {
    text.split_once('\0').unwrap_or((text, ""))
}

/// Rows of numbers, `separator`-separated, one row per line: the inverse of the column readers.
#[must_use]
pub fn write_rows<const N: usize>(rows: impl IntoIterator<Item = [f64; N]>, separator: &str) -> String {
    let mut text = String::new();
    for row in rows {
        for (k, value) in row.iter().enumerate() {
            if k > 0 {
                text.push_str(separator);
            }
            let _ = write!(text, "{value}");
        }
        text.push('\n');
    }
    text
}

/// Asserts that a CommonRoad reader's `error` names [`FILE`] and a line of `text`, and says
/// what was wrong in a message that starts with the file's position.
pub fn assert_commonroad_located(error: &commonroad::Error, text: &str) {
    assert_eq!(error.file(), Some(FILE), "the error names its file: {error}");
    let line = error.line().expect("a reader's error names a line");
    let lines = line_count(text);
    assert!(line >= 1 && line as usize <= lines, "line {line} of a {lines}-line text: {error}");
    let message = error.to_string();
    assert!(message.starts_with(&format!("{FILE}:{line}:")), "a message naming the position: {message}");
}
