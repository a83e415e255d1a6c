//! Limits on XML files that come from elsewhere (`modelDescription.xml` here; the orchestrator's
//! SSD and SSV files use the same guard), enforced while the pull parser reads, so that a hostile
//! file is refused before it costs more than its limits allow. docs/limits.md lists every limit
//! of the project in one place.
//!
//! The defaults are far above what real files need (a model with 300,000 variables is about
//! 900,000 elements and a few dozen MB) and low enough that memory and time stay bounded:
//! nesting is capped so that no recursion (not even dropping a tree) can be deepened by a file,
//! and the number of attributes per element is capped because duplicate-attribute detection is
//! per element.

use std::collections::HashSet;
use std::fmt;

use quick_xml::events::BytesStart;

/// Default [`XmlLimits::max_file_size`]: 128 MiB.
pub const MAX_FILE_SIZE: u64 = 128 << 20;
/// Default [`XmlLimits::max_depth`]: 64 nested elements.
pub const MAX_DEPTH: usize = 64;
/// Default [`XmlLimits::max_elements`]: 1,000,000 elements.
pub const MAX_ELEMENTS: usize = 1_000_000;
/// Default [`XmlLimits::max_attributes`]: 256 attributes on one element.
pub const MAX_ATTRIBUTES: usize = 256;
/// Default [`XmlLimits::max_attribute_len`]: 4 MiB for one attribute value as written.
pub const MAX_ATTRIBUTE_LEN: usize = 4 << 20;
/// Default [`XmlLimits::max_name_len`]: 4096 bytes for an element or attribute name, and for a
/// value that names something ([`NAME_ATTRIBUTES`]).
pub const MAX_NAME_LEN: usize = 4096;
/// At most this many characters of a hostile value are quoted in an error message
/// ([`excerpt`]).
pub const ECHO_LEN: usize = 80;

/// Attributes whose values are names (of variables, components, connectors, units, types, …)
/// and so are held to [`XmlLimits::max_name_len`].
pub const NAME_ATTRIBUTES: &[&str] = &[
    "name",
    "modelName",
    "modelIdentifier",
    "declaredType",
    "unit",
    "displayUnit",
    "startElement",
    "startConnector",
    "endElement",
    "endConnector",
    "prefix",
];

/// The limits one XML reader enforces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct XmlLimits {
    /// Largest file, in bytes.
    pub max_file_size: u64,
    /// Deepest element nesting (the root is depth 1).
    pub max_depth: usize,
    /// Most elements in the file.
    pub max_elements: usize,
    /// Most attributes on one element.
    pub max_attributes: usize,
    /// Longest attribute value, in bytes as written (before entities are expanded).
    pub max_attribute_len: usize,
    /// Longest element name, attribute name or name-valued attribute ([`NAME_ATTRIBUTES`]), in
    /// bytes.
    pub max_name_len: usize,
}

impl Default for XmlLimits {
    fn default() -> Self {
        XmlLimits {
            max_file_size: MAX_FILE_SIZE,
            max_depth: MAX_DEPTH,
            max_elements: MAX_ELEMENTS,
            max_attributes: MAX_ATTRIBUTES,
            max_attribute_len: MAX_ATTRIBUTE_LEN,
            max_name_len: MAX_NAME_LEN,
        }
    }
}

/// Which limit a file exceeded, with the limit and what the file had.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LimitExceeded {
    /// The file is larger than [`XmlLimits::max_file_size`].
    FileSize {
        /// The file's size in bytes.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// Elements nest deeper than [`XmlLimits::max_depth`].
    Depth {
        /// The limit.
        limit: usize,
    },
    /// More elements than [`XmlLimits::max_elements`].
    Elements {
        /// The limit.
        limit: usize,
    },
    /// One element has more attributes than [`XmlLimits::max_attributes`].
    Attributes {
        /// The limit.
        limit: usize,
    },
    /// An attribute value longer than [`XmlLimits::max_attribute_len`].
    AttributeLength {
        /// The attribute's name (bounded by the name limit, quoted through [`excerpt`]).
        attribute: String,
        /// The value's length in bytes.
        len: usize,
        /// The limit.
        limit: usize,
    },
    /// A name longer than [`XmlLimits::max_name_len`].
    NameLength {
        /// What the name is: `element name`, `attribute name`, or `attribute `name``.
        what: String,
        /// The start of the name, quoted (at most [`ECHO_LEN`] characters).
        start: String,
        /// The name's length in bytes.
        len: usize,
        /// The limit.
        limit: usize,
    },
}

impl fmt::Display for LimitExceeded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LimitExceeded::FileSize { size, limit } => write!(
                f,
                "the file is {size} bytes, more than the file size limit of {limit} bytes"
            ),
            LimitExceeded::Depth { limit } => write!(
                f,
                "elements nest deeper than the nesting depth limit of {limit} levels"
            ),
            LimitExceeded::Elements { limit } => {
                write!(f, "more elements than the element count limit of {limit}")
            }
            LimitExceeded::Attributes { limit } => write!(
                f,
                "an element has more attributes than the limit of {limit} per element"
            ),
            LimitExceeded::AttributeLength {
                attribute,
                len,
                limit,
            } => write!(
                f,
                "the value of attribute `{attribute}` is {len} bytes, more than the attribute \
                 length limit of {limit} bytes"
            ),
            LimitExceeded::NameLength {
                what,
                start,
                len,
                limit,
            } => write!(
                f,
                "{what} {start} is {len} bytes, more than the name length limit of {limit} bytes"
            ),
        }
    }
}

/// `s` quoted for an error message: whole if it has at most [`ECHO_LEN`] characters, else its
/// first [`ECHO_LEN`] characters, an ellipsis and its length, so that a hostile multi-megabyte
/// value is never echoed whole.
pub fn excerpt(s: &str) -> String {
    match s.char_indices().nth(ECHO_LEN) {
        None => format!("{s:?}"),
        Some((cut, _)) => format!("{:?}… ({} bytes)", &s[..cut], s.len()),
    }
}

/// `s` unquoted for an error message (an element name in `<…>`): whole if it has at most
/// [`ECHO_LEN`] characters, else its first [`ECHO_LEN`] characters and an ellipsis.
pub fn excerpt_unquoted(s: &str) -> std::borrow::Cow<'_, str> {
    match s.char_indices().nth(ECHO_LEN) {
        None => s.into(),
        Some((cut, _)) => format!("{}…", &s[..cut]).into(),
    }
}

/// At most this many characters of a message from the XML parser are kept (it may quote names
/// from the file).
pub const MESSAGE_LEN: usize = 300;

/// `message` cut to [`MESSAGE_LEN`] characters (with an ellipsis if cut).
pub fn bounded_message(message: String) -> String {
    match message.char_indices().nth(MESSAGE_LEN) {
        None => message,
        Some((cut, _)) => format!("{}…", &message[..cut]),
    }
}

/// One attribute of an element, as written: key and raw (still escaped) value.
pub type RawAttribute = (String, String);

/// Counts elements and tracks nesting while a pull parser reads, and checks each element's
/// names and attributes against the [`XmlLimits`].
#[derive(Debug, Clone)]
pub struct XmlGuard {
    limits: XmlLimits,
    depth: usize,
    elements: usize,
}

impl XmlGuard {
    /// A guard for one file. `file_size` is checked against the file size limit at once.
    pub fn new(limits: XmlLimits, file_size: u64) -> Result<XmlGuard, LimitExceeded> {
        if file_size > limits.max_file_size {
            return Err(LimitExceeded::FileSize {
                size: file_size,
                limit: limits.max_file_size,
            });
        }
        Ok(XmlGuard {
            limits,
            depth: 0,
            elements: 0,
        })
    }

    /// The limits enforced.
    pub fn limits(&self) -> &XmlLimits {
        &self.limits
    }

    /// The current nesting depth (open elements).
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// A start tag (`empty`: a self-closing one, which opens and closes at once): counts it,
    /// checks depth and names, and returns its attributes as written (key, raw value), refusing
    /// duplicates like any XML parser.
    pub fn element(
        &mut self,
        e: &BytesStart<'_>,
        empty: bool,
    ) -> Result<Vec<RawAttribute>, ElementError> {
        self.elements += 1;
        if self.elements > self.limits.max_elements {
            return Err(ElementError::Limit(LimitExceeded::Elements {
                limit: self.limits.max_elements,
            }));
        }
        if self.depth + 1 > self.limits.max_depth {
            return Err(ElementError::Limit(LimitExceeded::Depth {
                limit: self.limits.max_depth,
            }));
        }
        if !empty {
            self.depth += 1;
        }
        self.name("element name", e.name().as_ref())?;
        let mut attrs: Vec<RawAttribute> = Vec::new();
        // quick-xml's own duplicate check compares each key with all before it; ours is a set.
        for a in e.attributes().with_checks(false) {
            let a = a.map_err(|err| ElementError::Xml(bounded_message(err.to_string())))?;
            if attrs.len() == self.limits.max_attributes {
                return Err(ElementError::Limit(LimitExceeded::Attributes {
                    limit: self.limits.max_attributes,
                }));
            }
            let key = self.name("attribute name", a.key.as_ref())?;
            if a.value.len() > self.limits.max_attribute_len {
                return Err(ElementError::Limit(LimitExceeded::AttributeLength {
                    attribute: key,
                    len: a.value.len(),
                    limit: self.limits.max_attribute_len,
                }));
            }
            let local = key.rsplit_once(':').map_or(key.as_str(), |(_, l)| l);
            if NAME_ATTRIBUTES.contains(&local) && a.value.len() > self.limits.max_name_len {
                return Err(ElementError::Limit(LimitExceeded::NameLength {
                    what: format!("attribute `{key}`"),
                    start: quoted_start(&a.value),
                    len: a.value.len(),
                    limit: self.limits.max_name_len,
                }));
            }
            attrs.push((key, String::from_utf8_lossy(&a.value).into_owned()));
        }
        if attrs.len() > 1 {
            let mut seen = HashSet::with_capacity(attrs.len());
            if let Some((k, _)) = attrs.iter().find(|(k, _)| !seen.insert(k.as_str())) {
                return Err(ElementError::Xml(format!("duplicate attribute `{k}`")));
            }
        }
        Ok(attrs)
    }

    /// An end tag.
    pub fn end(&mut self) {
        self.depth = self.depth.saturating_sub(1);
    }

    fn name(&self, what: &str, raw: &[u8]) -> Result<String, ElementError> {
        if raw.len() > self.limits.max_name_len {
            return Err(ElementError::Limit(LimitExceeded::NameLength {
                what: what.to_owned(),
                start: quoted_start(raw),
                len: raw.len(),
                limit: self.limits.max_name_len,
            }));
        }
        Ok(String::from_utf8_lossy(raw).into_owned())
    }
}

/// The first [`ECHO_LEN`] characters of a value too long to quote, e.g. `"aaaa…"…` (without
/// converting the whole multi-megabyte value).
fn quoted_start(raw: &[u8]) -> String {
    let text = String::from_utf8_lossy(&raw[..raw.len().min(4 * ECHO_LEN)]);
    let cut = text
        .char_indices()
        .nth(ECHO_LEN)
        .map_or(text.len(), |(i, _)| i);
    format!("{:?}…", &text[..cut])
}

/// Why [`XmlGuard::element`] refused an element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ElementError {
    /// A limit was exceeded.
    Limit(LimitExceeded),
    /// Malformed attributes (the XML parser's message, or a duplicate attribute).
    Xml(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excerpts_are_bounded() {
        assert_eq!(excerpt("abc"), "\"abc\"");
        let long = "é".repeat(1 << 20);
        let e = excerpt(&long);
        assert!(e.chars().count() < ECHO_LEN + 30, "{e}");
        assert!(e.ends_with(&format!("… ({} bytes)", long.len())), "{e}");
    }
}
