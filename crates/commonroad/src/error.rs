//! The one error type of the crate: every variant that comes from a file names the file, the line
//! and column, and the element it is about. Read next: `xml.rs`, which builds them.

use std::fmt;

/// Where in a file something is: the file's name as the caller gave it, and the 1-based line and
/// column of an element's start tag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file name (or the label given to [`crate::parse_scenario`]).
    pub file: String,
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub column: u32,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.column)
    }
}

/// Everything that can go wrong reading or writing CommonRoad files.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The path as given.
        file: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("{file}:{line}:{column}: malformed XML: {message}")]
    Xml {
        /// The file name.
        file: String,
        /// 1-based line of the fault.
        line: u32,
        /// 1-based column of the fault.
        column: u32,
        /// What the XML parser said.
        message: String,
    },
    /// A required child element or attribute is absent.
    #[error("{file}:{line}:{column}: <{element}>: missing {what}")]
    Missing {
        /// The file name.
        file: String,
        /// 1-based line of the element that lacks it.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The element that lacks it.
        element: String,
        /// What is missing, e.g. "attribute `id`" or "element <leftBound>".
        what: String,
    },
    /// A value is present but wrong: not a number, not finite, out of range, unpaired bounds, an
    /// unknown enumeration value, an empty planning-problem set.
    #[error("{file}:{line}:{column}: <{element}>: {what}")]
    Invalid {
        /// The file name.
        file: String,
        /// 1-based line of the element.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The element holding the value.
        element: String,
        /// What is wrong and what was expected.
        what: String,
    },
    /// A reference (`ref="…"`) to an id that no element of the right kind has.
    #[error("{file}:{line}:{column}: <{element}>: reference to {kind} {id}, which does not exist")]
    UnknownReference {
        /// The file name.
        file: String,
        /// 1-based line of the referring element.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The referring element, e.g. "successor".
        element: String,
        /// What kind of thing is referred to, e.g. "lanelet".
        kind: &'static str,
        /// The id referred to.
        id: u64,
    },
    /// Valid CommonRoad this crate does not represent: set-based predictions (occupancy sets,
    /// interval states), phantom obstacles, other format versions, collaborative solutions.
    #[error("{file}:{line}:{column}: <{element}>: unsupported: {what}")]
    Unsupported {
        /// The file name.
        file: String,
        /// 1-based line of the element.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The element.
        element: String,
        /// What is not supported, and why.
        what: String,
    },
    /// A value that cannot be written (only from the writers).
    #[error("cannot write: {what}")]
    Write {
        /// What is wrong with the value.
        what: String,
    },
}

impl Error {
    /// The file the error is about, if it is about a file.
    #[must_use]
    pub fn file(&self) -> Option<&str> {
        match self {
            Self::Io { file, .. }
            | Self::Xml { file, .. }
            | Self::Missing { file, .. }
            | Self::Invalid { file, .. }
            | Self::UnknownReference { file, .. }
            | Self::Unsupported { file, .. } => Some(file),
            Self::Write { .. } => None,
        }
    }

    /// The 1-based line the error is about, if it is located.
    #[must_use]
    pub fn line(&self) -> Option<u32> {
        match self {
            Self::Xml { line, .. }
            | Self::Missing { line, .. }
            | Self::Invalid { line, .. }
            | Self::UnknownReference { line, .. }
            | Self::Unsupported { line, .. } => Some(*line),
            Self::Io { .. } | Self::Write { .. } => None,
        }
    }

    /// The element the error is about, if any (malformed XML has none).
    #[must_use]
    pub fn element(&self) -> Option<&str> {
        match self {
            Self::Missing { element, .. }
            | Self::Invalid { element, .. }
            | Self::UnknownReference { element, .. }
            | Self::Unsupported { element, .. } => Some(element),
            Self::Io { .. } | Self::Xml { .. } | Self::Write { .. } => None,
        }
    }
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;
