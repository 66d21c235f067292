//! Helpers over a `roxmltree` document that turn every lookup into a located [`Error`]: required
//! children and attributes, numbers (finite only), points, and CommonRoad's exact-or-interval
//! values. Read next: `read/mod.rs`.
//!
//! Why roxmltree rather than quick-xml: a scenario is a few hundred kilobytes read once, so a
//! whole-document tree costs nothing that matters, and it turns reading into plain lookups
//! (`child("leftBound")`) in any element order (the XSD uses `xs:all` in states). It keeps each
//! node's byte range and maps it to a line and column (`text_pos_at`), which the located errors
//! need; it is read-only, pure Rust, without `unsafe` and without dependencies. quick-xml's event
//! stream would need a hand-written state machine per element for no gain here.

use roxmltree::{Document, Node};

use crate::error::{Error, Result};
use crate::model::Interval;

/// A parsed document, the file name its errors carry, and where its lines start.
pub(crate) struct Doc<'a, 'input> {
    pub(crate) file: &'a str,
    doc: &'a Document<'input>,
    /// Byte offsets of the line starts: `text_pos_at` counts lines from the start of the text on
    /// every call; with the index each of the ~100 lookups per file is a binary search.
    line_starts: Vec<usize>,
}

/// A CommonRoad value: `<exact>` or `<intervalStart>`/`<intervalEnd>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Value {
    Exact(f64),
    Interval(f64, f64),
}

/// Parses XML text, mapping the parser's error to [`Error::Xml`].
pub(crate) fn parse_document<'input>(file: &str, text: &'input str) -> Result<Document<'input>> {
    let options = roxmltree::ParsingOptions { allow_dtd: false, ..roxmltree::ParsingOptions::default() };
    Document::parse_with_options(text, options).map_err(|error| {
        let position = error.pos();
        Error::Xml { file: file.to_owned(), line: position.row, column: position.col, message: error.to_string() }
    })
}

impl<'a, 'input> Doc<'a, 'input> {
    pub(crate) fn new(file: &'a str, doc: &'a Document<'input>) -> Self {
        let text = doc.input_text();
        let line_starts = std::iter::once(0)
            .chain(text.bytes().enumerate().filter(|(_, b)| *b == b'\n').map(|(i, _)| i + 1))
            .collect();
        Self { file, doc, line_starts }
    }

    /// The 1-based line and column (in characters) of a node's start.
    pub(crate) fn position(&self, node: Node<'_, '_>) -> (u32, u32) {
        let offset = node.range().start;
        let line_index = self.line_starts.partition_point(|start| *start <= offset).saturating_sub(1);
        let line_start = self.line_starts.get(line_index).copied().unwrap_or(0);
        let column = self.doc.input_text().get(line_start..offset).map_or(0, |prefix| prefix.chars().count());
        let to_u32 = |value: usize| u32::try_from(value).unwrap_or(u32::MAX);
        (to_u32(line_index + 1), to_u32(column + 1))
    }

    /// The line of a node's start.
    pub(crate) fn line(&self, node: Node<'_, '_>) -> u32 {
        self.position(node).0
    }

    pub(crate) fn missing(&self, node: Node<'_, '_>, what: impl Into<String>) -> Error {
        let (line, column) = self.position(node);
        Error::Missing {
            file: self.file.to_owned(),
            line,
            column,
            element: node.tag_name().name().to_owned(),
            what: what.into(),
        }
    }

    pub(crate) fn invalid(&self, node: Node<'_, '_>, what: impl Into<String>) -> Error {
        let (line, column) = self.position(node);
        Error::Invalid {
            file: self.file.to_owned(),
            line,
            column,
            element: node.tag_name().name().to_owned(),
            what: what.into(),
        }
    }

    pub(crate) fn unsupported(&self, node: Node<'_, '_>, what: impl Into<String>) -> Error {
        let (line, column) = self.position(node);
        Error::Unsupported {
            file: self.file.to_owned(),
            line,
            column,
            element: node.tag_name().name().to_owned(),
            what: what.into(),
        }
    }

    /// A required child element.
    pub(crate) fn require<'n>(&self, node: Node<'n, 'input>, name: &str) -> Result<Node<'n, 'input>> {
        child(node, name).ok_or_else(|| self.missing(node, format!("element <{name}>")))
    }

    /// A required attribute.
    pub(crate) fn attribute<'n>(&self, node: Node<'n, 'input>, name: &str) -> Result<&'n str> {
        node.attribute(name).ok_or_else(|| self.missing(node, format!("attribute `{name}`")))
    }

    /// A required non-negative integer attribute (ids and references).
    pub(crate) fn id_attribute(&self, node: Node<'_, '_>, name: &str) -> Result<u64> {
        let text = node.attribute(name).ok_or_else(|| self.missing(node, format!("attribute `{name}`")))?;
        text.trim().parse::<u64>().map_err(|_| {
            self.invalid(node, format!("attribute `{name}` is {text:?}, expected a non-negative integer id"))
        })
    }

    /// The `ref` attribute of a reference element.
    pub(crate) fn reference(&self, node: Node<'_, '_>) -> Result<u64> {
        self.id_attribute(node, "ref")
    }

    /// The element's text as a finite number.
    pub(crate) fn number(&self, node: Node<'_, '_>) -> Result<f64> {
        let text = node.text().unwrap_or("").trim();
        let value: f64 = text.parse().map_err(|_| self.invalid(node, format!("{text:?} is not a number")))?;
        if value.is_finite() { Ok(value) } else { Err(self.invalid(node, format!("{text:?} is not a finite number"))) }
    }

    /// The element's text as a non-negative integer (time steps, durations).
    pub(crate) fn integer(&self, node: Node<'_, '_>) -> Result<u32> {
        let text = node.text().unwrap_or("").trim();
        text.parse::<u32>().map_err(|_| self.invalid(node, format!("{text:?} is not a non-negative integer")))
    }

    /// A required child's text as a finite number.
    pub(crate) fn child_number(&self, node: Node<'_, 'input>, name: &str) -> Result<f64> {
        self.number(self.require(node, name)?)
    }

    /// A required child's text as a strictly positive finite number (lengths, radii).
    pub(crate) fn child_positive(&self, node: Node<'_, 'input>, name: &str) -> Result<f64> {
        let element = self.require(node, name)?;
        let value = self.number(element)?;
        if value > 0.0 { Ok(value) } else { Err(self.invalid(element, format!("{value} must be > 0"))) }
    }

    /// A `point`-typed element: `<x>` and `<y>` (`<z>` is ignored).
    pub(crate) fn point(&self, node: Node<'_, 'input>) -> Result<[f64; 2]> {
        Ok([self.child_number(node, "x")?, self.child_number(node, "y")?])
    }

    /// All `<point>` children of an element, in order.
    pub(crate) fn points(&self, node: Node<'_, 'input>) -> Result<Vec<[f64; 2]>> {
        children(node, "point").map(|point| self.point(point)).collect()
    }

    /// An exact-or-interval value element.
    pub(crate) fn value(&self, node: Node<'_, 'input>) -> Result<Value> {
        if let Some(exact) = child(node, "exact") {
            return Ok(Value::Exact(self.number(exact)?));
        }
        match (child(node, "intervalStart"), child(node, "intervalEnd")) {
            (Some(start), Some(end)) => {
                let (start_value, end_value) = (self.number(start)?, self.number(end)?);
                if start_value <= end_value {
                    Ok(Value::Interval(start_value, end_value))
                } else {
                    Err(self.invalid(node, format!("interval start {start_value} is above its end {end_value}")))
                }
            }
            _ => Err(self.missing(node, "element <exact> or <intervalStart> and <intervalEnd>")),
        }
    }

    /// An exact value; an interval (set-based content) is [`Error::Unsupported`].
    pub(crate) fn exact(&self, node: Node<'_, 'input>) -> Result<f64> {
        match self.value(node)? {
            Value::Exact(value) => Ok(value),
            Value::Interval(..) => {
                Err(self.unsupported(node, "an interval where an exact value is needed (set-based content)"))
            }
        }
    }

    /// An exact value of a required child.
    pub(crate) fn child_exact(&self, node: Node<'_, 'input>, name: &str) -> Result<f64> {
        self.exact(self.require(node, name)?)
    }

    /// An exact value of an optional child.
    pub(crate) fn optional_exact(&self, node: Node<'_, 'input>, name: &str) -> Result<Option<f64>> {
        child(node, name).map(|element| self.exact(element)).transpose()
    }

    /// An interval; an exact value is read as the interval `[v, v]`.
    pub(crate) fn interval(&self, node: Node<'_, 'input>) -> Result<Interval<f64>> {
        Ok(match self.value(node)? {
            Value::Exact(value) => Interval { start: value, end: value },
            Value::Interval(start, end) => Interval { start, end },
        })
    }

    /// A time-step value that must be exact.
    pub(crate) fn exact_time(&self, node: Node<'_, 'input>) -> Result<u32> {
        match child(node, "exact") {
            Some(exact) => self.integer(exact),
            None if child(node, "intervalStart").is_some() => {
                Err(self.unsupported(node, "an interval time where an exact time step is needed (set-based content)"))
            }
            None => Err(self.missing(node, "element <exact>")),
        }
    }

    /// A time-step interval (an exact time is read as `[t, t]`).
    pub(crate) fn time_interval(&self, node: Node<'_, 'input>) -> Result<Interval<u32>> {
        if let Some(exact) = child(node, "exact") {
            let value = self.integer(exact)?;
            return Ok(Interval { start: value, end: value });
        }
        let start = self.integer(self.require(node, "intervalStart")?)?;
        let end = self.integer(self.require(node, "intervalEnd")?)?;
        if start <= end {
            Ok(Interval { start, end })
        } else {
            Err(self.invalid(node, format!("time interval start {start} is after its end {end}")))
        }
    }
}

/// The first child element with this name.
pub(crate) fn child<'n, 'input>(node: Node<'n, 'input>, name: &str) -> Option<Node<'n, 'input>> {
    node.children().find(|candidate| candidate.is_element() && candidate.has_tag_name(name))
}

/// All child elements with this name.
pub(crate) fn children<'n, 'input>(node: Node<'n, 'input>, name: &str) -> impl Iterator<Item = Node<'n, 'input>> {
    node.children().filter(move |candidate| candidate.is_element() && candidate.has_tag_name(name))
}

/// All child elements.
pub(crate) fn elements<'n, 'input>(node: Node<'n, 'input>) -> impl Iterator<Item = Node<'n, 'input>> {
    node.children().filter(Node::is_element)
}
