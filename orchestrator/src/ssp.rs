//! System Structure and Parameterization (SSP 1.0): read a system, pack a self-contained `.ssp`.
//!
//! Supported (what docs/design.md §5 and the cross-tool tests need, as fmpy and libcosim read it):
//! - a `.ssp` zip with `SystemStructure.ssd` at its root (extracted into a private temporary
//!   directory, kept while the [`SystemDescription`] lives), or a bare `.ssd` whose component
//!   `source` URIs are relative to the `.ssd` file;
//! - one flat `ssd:System` of `ssd:Component`s (FMUs) with their `ssd:Connectors`;
//! - `ssd:Connection`s from a component's connector to another's (both `startElement` and
//!   `endElement` named);
//! - `ssd:ParameterBindings` on components (parameter names are the component's variable names)
//!   and on the system (names `component.variable`), inline in `ssd:ParameterValues` as an
//!   `ssv:ParameterSet`, or in a separate `.ssv` file named by `source`; values
//!   `ssv:Real`/`ssv:Integer`/`ssv:Boolean`/`ssv:String`/`ssv:Enumeration`;
//! - `ssd:DefaultExperiment` `startTime`/`stopTime`, and a communication step size in an
//!   annotation of type [`EXPERIMENT_ANNOTATION`]: `<orc:Experiment stepSize="0.001"/>`.
//!
//! Namespace prefixes are not checked (elements are matched by local name), unknown elements and
//! annotations are skipped. Errors name the file, the line and the element.
//!
//! [`pack_ssp`] writes a `.ssp` with every FMU inside under `resources/` and the SSD's `source`
//! attributes rewritten to point there.

use std::collections::{HashMap, HashSet};
use std::fs::{self, File};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use fmi2::import::ExtractOptions;
use fmi2::model_description::limits::{
    ElementError, LimitExceeded, XmlGuard, XmlLimits, bounded_message, excerpt, excerpt_unquoted,
};
use fmi2::model_description::read::LineIndex;
use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, Writer};
use tempfile::TempDir;

use crate::slave::Value;

/// Name of the system structure file inside a `.ssp`.
pub const SSD_NAME: &str = "SystemStructure.ssd";

/// `type` of the `ssc:Annotation` (in `ssd:DefaultExperiment`) that carries the communication
/// step size as `<orc:Experiment stepSize="…"/>`.
pub const EXPERIMENT_ANNOTATION: &str = "org.neural-fmu.orchestrator.experiment";

/// Upper bound on the bytes extracted from one `.ssp` (declared sizes checked before anything
/// is written, inflated bytes counted while writing).
pub const MAX_SSP_SIZE: u64 = 2 << 30;

/// Upper bound on the entries of one `.ssp` (files and directories).
pub const MAX_SSP_ENTRIES: usize = 10_000;

/// How many component names an error message lists at most.
const LISTED_NAMES: usize = 10;

/// A system description could not be read or packed.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// File system error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// The `.ssp` is not a zip archive, or an entry cannot be read.
    #[error("{}: not a valid SSP archive: {message}", path.display())]
    Zip {
        /// The archive.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The `.ssp` was refused by the extraction checks (an entry outside the archive, a link,
    /// too many entries, too many bytes); the message names the archive and the entry.
    #[error("not a usable SSP archive: {message}")]
    Archive {
        /// The archive.
        path: PathBuf,
        /// What is wrong (from the importer's extraction, which names the archive).
        message: String,
    },
    /// The `.ssp` has no `SystemStructure.ssd` at its root.
    #[error("{}: no {SSD_NAME} at the root of the SSP archive", path.display())]
    MissingSsd {
        /// The archive.
        path: PathBuf,
    },
    /// Malformed XML.
    #[error("{}:{line}: malformed XML: {message}", path.display())]
    Xml {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The parser's message.
        message: String,
    },
    /// Well-formed XML that is not a usable SSP 1.0 system.
    #[error("{}:{line}: {element}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line of the element.
        line: usize,
        /// The element, e.g. `ssd:Connection` or `ssd:Component "plant"`.
        element: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// The file exceeds one of the reader's limits (docs/limits.md); nothing past that point
    /// was read.
    #[error("{}:{line}: refused: {limit}", path.display())]
    Limit {
        /// The file.
        path: PathBuf,
        /// 1-based line where the limit was reached (1 for the file size).
        line: usize,
        /// Which limit.
        limit: LimitExceeded,
    },
    /// A component's `source` exists but is not a regular file (a directory, a FIFO, a device,
    /// a socket).
    #[error(
        "{}:{line}: component {}: source {} {what} (at {}); it must be an .fmu file",
        path.display(),
        excerpt(component),
        excerpt(source_uri),
        resolved.display()
    )]
    NotAFile {
        /// The SSD file.
        path: PathBuf,
        /// 1-based line of the component.
        line: usize,
        /// Component name.
        component: String,
        /// The `source` attribute as written.
        source_uri: String,
        /// Where it points.
        resolved: PathBuf,
        /// What it is instead, e.g. "is a directory".
        what: &'static str,
    },
    /// A component's `source` does not exist.
    #[error(
        "{}:{line}: component {}: source {} not found (looked for {})",
        path.display(),
        excerpt(component),
        excerpt(source_uri),
        resolved.display()
    )]
    MissingSource {
        /// The SSD file.
        path: PathBuf,
        /// 1-based line of the component.
        line: usize,
        /// Component name.
        component: String,
        /// The `source` attribute as written.
        source_uri: String,
        /// Where it was looked for.
        resolved: PathBuf,
    },
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> SspError + '_ {
    move |source| SspError::Io {
        path: path.to_owned(),
        source,
    }
}

/// A connector declared on a component.
#[derive(Debug, Clone, PartialEq)]
pub struct ConnectorDesc {
    /// Name (the FMU variable name).
    pub name: String,
    /// `kind`: input, output, parameter, calculatedParameter or inout.
    pub kind: String,
    /// Type element (`Real`, `Integer`, `Boolean`, `String`, `Enumeration`, `Binary`), if given.
    pub type_name: Option<String>,
}

/// One parameter value of a binding.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterValue {
    /// Variable name within the component.
    pub name: String,
    /// The value, typed as written in the `ssv` file.
    pub value: Value,
    /// Where it was written (file and line), for error messages.
    pub origin: String,
}

/// A component (an FMU instance) of the system.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentDesc {
    /// Instance name.
    pub name: String,
    /// `source` as written.
    pub source: String,
    /// `source` resolved to a file.
    pub path: PathBuf,
    /// MIME `type`.
    pub mime_type: String,
    /// Declared connectors.
    pub connectors: Vec<ConnectorDesc>,
    /// Parameter values bound to this component, in order (later ones win).
    pub parameters: Vec<ParameterValue>,
    /// Line of the `ssd:Component` element.
    pub line: usize,
}

/// A connection from one component's connector to another's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectionDesc {
    /// `startElement`.
    pub start_element: String,
    /// `startConnector`.
    pub start_connector: String,
    /// `endElement`.
    pub end_element: String,
    /// `endConnector`.
    pub end_connector: String,
    /// Line of the `ssd:Connection` element.
    pub line: usize,
}

impl ConnectionDesc {
    /// `start.connector → end.connector`.
    pub fn label(&self) -> String {
        format!(
            "{}.{} → {}.{}",
            self.start_element, self.start_connector, self.end_element, self.end_connector
        )
    }
}

/// A system read from a `.ssp` or `.ssd`.
#[derive(Debug)]
pub struct SystemDescription {
    /// `name` of the `ssd:SystemStructureDescription`.
    pub name: String,
    /// The file given (`.ssp` or `.ssd`).
    pub file: PathBuf,
    /// The SSD file read (inside the extraction directory for a `.ssp`).
    pub ssd_path: PathBuf,
    /// Components, in document order.
    pub components: Vec<ComponentDesc>,
    /// Connections, in document order.
    pub connections: Vec<ConnectionDesc>,
    /// `DefaultExperiment/@startTime`.
    pub start_time: Option<f64>,
    /// `DefaultExperiment/@stopTime`.
    pub stop_time: Option<f64>,
    /// Step size from the [`EXPERIMENT_ANNOTATION`].
    pub step_size: Option<f64>,
    /// Component name → index into `components` (as read; [`component`](Self::component) checks
    /// it still fits).
    index: HashMap<String, usize>,
    _extracted: Option<TempDir>,
}

impl SystemDescription {
    /// Read a `.ssp` (zip) or a bare `.ssd`, by content: a file starting with the zip signature is
    /// an archive, anything else is parsed as XML.
    pub fn read(path: &Path) -> Result<SystemDescription, SspError> {
        let mut head = [0u8; 4];
        let n = File::open(path)
            .and_then(|mut f| f.read(&mut head))
            .map_err(io_err(path))?;
        if n == 4 && head == *b"PK\x03\x04" {
            let dir = extract_ssp(path)?;
            let ssd = dir.path().join(SSD_NAME);
            if !ssd.is_file() {
                return Err(SspError::MissingSsd {
                    path: path.to_owned(),
                });
            }
            let mut sys = parse_ssd_file(&ssd, dir.path(), path)?;
            sys._extracted = Some(dir);
            Ok(sys)
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
        {
            Err(SspError::Zip {
                path: path.to_owned(),
                message: "the file is not a zip archive".into(),
            })
        } else {
            let base = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            parse_ssd_file(path, base, path)
        }
    }

    /// The component named `name` (a hash look-up).
    pub fn component(&self, name: &str) -> Option<&ComponentDesc> {
        match self.index.get(name).and_then(|&i| self.components.get(i)) {
            Some(c) if c.name == name => Some(c),
            // `components` was changed after reading.
            _ => self.components.iter().find(|c| c.name == name),
        }
    }
}

// -------------------------------------------------------------------------------------------
// A minimal DOM over quick-xml (elements by local name, attributes, line numbers).

#[derive(Debug, Clone)]
struct Element {
    /// Qualified name as written (for messages).
    qname: String,
    /// Local name (namespace prefix stripped).
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Element>,
    line: usize,
}

impl Element {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    fn children<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

fn local(name: &str) -> &str {
    name.rsplit_once(':').map_or(name, |(_, l)| l)
}

fn xml_err(file: &Path, line: usize, message: String) -> SspError {
    SspError::Xml {
        path: file.to_owned(),
        line,
        message: bounded_message(message),
    }
}

fn element_of(
    guard: &mut XmlGuard,
    e: &BytesStart,
    empty: bool,
    line: usize,
    file: &Path,
) -> Result<Element, SspError> {
    let raw = guard.element(e, empty).map_err(|err| match err {
        ElementError::Limit(limit) => SspError::Limit {
            path: file.to_owned(),
            line,
            limit,
        },
        ElementError::Xml(m) => xml_err(file, line, m),
    })?;
    let mut attrs = Vec::with_capacity(raw.len());
    for (key, value) in raw {
        let value = quick_xml::escape::unescape(&value)
            .map_err(|err| xml_err(file, line, err.to_string()))?
            .into_owned();
        attrs.push((local(&key).to_owned(), value));
    }
    // Bounded by the guard's name limit.
    let qname = String::from_utf8_lossy(e.name().as_ref()).into_owned();
    Ok(Element {
        name: local(&qname).to_owned(),
        qname,
        attrs,
        children: Vec::new(),
        line,
    })
}

/// The element tree of `text`, read iteratively within the default [`XmlLimits`]: linear in the
/// size of the file, and no recursion a file can deepen (the depth limit also bounds the drop).
fn parse_dom(text: &str, file: &Path) -> Result<Element, SspError> {
    let lines = LineIndex::new(text);
    let mut guard = XmlGuard::new(XmlLimits::default(), text.len() as u64).map_err(|limit| {
        SspError::Limit {
            path: file.to_owned(),
            line: 1,
            limit,
        }
    })?;
    // Text is not trimmed, so the position before an event is where its markup starts (the
    // line of an element); whitespace between elements is an ignored text event.
    let mut reader = Reader::from_str(text);
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let at = reader.buffer_position() as usize;
        let line = lines.line(at);
        let event = reader.read_event().map_err(|e| {
            xml_err(
                file,
                lines.line(reader.buffer_position() as usize),
                e.to_string(),
            )
        })?;
        let finished = match event {
            Event::Start(e) => {
                stack.push(element_of(&mut guard, &e, false, line, file)?);
                None
            }
            Event::Empty(e) => Some(element_of(&mut guard, &e, true, line, file)?),
            Event::End(_) => {
                guard.end();
                Some(stack.pop().expect("quick-xml checks end tags"))
            }
            Event::Text(t) if stack.is_empty() && !t.iter().all(u8::is_ascii_whitespace) => {
                return Err(xml_err(file, line, "text outside the root element".into()));
            }
            Event::Eof => break,
            _ => None,
        };
        if let Some(el) = finished {
            match stack.last_mut() {
                Some(parent) => parent.children.push(el),
                None if root.is_none() => root = Some(el),
                None => return Err(xml_err(file, line, "more than one root element".into())),
            }
        }
    }
    if !stack.is_empty() {
        return Err(xml_err(
            file,
            lines.line(text.len()),
            format!("unexpected end of file inside <{}>", stack[0].qname),
        ));
    }
    root.ok_or_else(|| xml_err(file, 1, "no root element".into()))
}

// -------------------------------------------------------------------------------------------
// SSD semantics.

struct Ctx<'a> {
    file: &'a Path,
}

impl Ctx<'_> {
    fn invalid(
        &self,
        el: &Element,
        what: impl Into<String>,
        message: impl Into<String>,
    ) -> SspError {
        SspError::Invalid {
            path: self.file.to_owned(),
            line: el.line,
            element: what.into(),
            message: message.into(),
        }
    }

    fn required<'e>(&self, el: &'e Element, key: &str) -> Result<&'e str, SspError> {
        el.attr(key).ok_or_else(|| {
            self.invalid(
                el,
                el.qname.clone(),
                format!("the required attribute {key:?} is missing"),
            )
        })
    }

    fn float(&self, el: &Element, key: &str) -> Result<Option<f64>, SspError> {
        match el.attr(key) {
            None => Ok(None),
            Some(v) => v.trim().parse::<f64>().map(Some).map_err(|_| {
                self.invalid(
                    el,
                    el.qname.clone(),
                    format!("{key} = {} is not a number", excerpt(v)),
                )
            }),
        }
    }
}

/// The text of an SSD or SSV file, refused (without reading it whole) past the file size limit.
fn read_text(path: &Path) -> Result<String, SspError> {
    let limit = XmlLimits::default().max_file_size;
    let too_large = |size| SspError::Limit {
        path: path.to_owned(),
        line: 1,
        limit: LimitExceeded::FileSize { size, limit },
    };
    let file = File::open(path).map_err(io_err(path))?;
    let size = file.metadata().map_err(io_err(path))?.len();
    if size > limit {
        return Err(too_large(size));
    }
    // At most one byte past the limit: also bounds a pipe or a device.
    let mut bytes = Vec::new();
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(io_err(path))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|_| SspError::Xml {
        path: path.to_owned(),
        line: 1,
        message: "the file is not UTF-8".into(),
    })
}

fn parse_ssd_file(ssd: &Path, base: &Path, given: &Path) -> Result<SystemDescription, SspError> {
    let text = read_text(ssd)?;
    // Messages name the file the user gave, plus the SSD inside it for a .ssp.
    let shown = if ssd == given {
        given.to_owned()
    } else {
        PathBuf::from(format!("{}!{SSD_NAME}", given.display()))
    };
    let root = parse_dom(&text, &shown)?;
    let cx = Ctx { file: &shown };
    if root.name != "SystemStructureDescription" {
        return Err(cx.invalid(
            &root,
            root.qname.clone(),
            "the root element must be ssd:SystemStructureDescription",
        ));
    }
    let name = root.attr("name").unwrap_or_default().to_owned();
    let system = root
        .child("System")
        .ok_or_else(|| cx.invalid(&root, root.qname.clone(), "no ssd:System element"))?;
    let mut components = Vec::new();
    if let Some(elements) = system.child("Elements") {
        for el in &elements.children {
            match el.name.as_str() {
                "Component" => components.push(parse_component(&cx, el, base, ssd)?),
                "System" => {
                    return Err(cx.invalid(
                        el,
                        format!("ssd:System {}", excerpt(el.attr("name").unwrap_or(""))),
                        "nested systems are not supported: flatten the system into one \
                         ssd:System of components",
                    ));
                }
                "SignalDictionaryReference" => {
                    return Err(cx.invalid(
                        el,
                        el.qname.clone(),
                        "signal dictionaries are not supported",
                    ));
                }
                _ => {}
            }
        }
    }
    // Hash maps and sets throughout: the reader is linear in the number of elements.
    let mut index: HashMap<String, usize> = HashMap::with_capacity(components.len());
    for (i, c) in components.iter().enumerate() {
        if let Some(&first) = index.get(&c.name) {
            return Err(SspError::Invalid {
                path: shown.clone(),
                line: c.line,
                element: format!("ssd:Component {}", excerpt(&c.name)),
                message: format!(
                    "duplicate component name (first on line {})",
                    components[first].line
                ),
            });
        }
        index.insert(c.name.clone(), i);
    }
    // System-level parameter bindings: names are `component.variable`.
    if let Some(bindings) = system.child("ParameterBindings") {
        for b in bindings.children("ParameterBinding") {
            for p in parse_binding(&cx, b, ssd)? {
                match owning_component(&index, &p.name) {
                    Some((i, variable)) => {
                        let name = variable.to_owned();
                        components[i].parameters.push(ParameterValue { name, ..p });
                    }
                    None => {
                        return Err(cx.invalid(
                            b,
                            "ssd:ParameterBinding of the system",
                            format!(
                                "parameter {} ({}) does not start with a component name \
                                 followed by a dot",
                                excerpt(&p.name),
                                p.origin
                            ),
                        ));
                    }
                }
            }
        }
    }
    let mut connections = Vec::new();
    // Each input has one source: (endElement, endConnector) → line of its connection.
    let mut connected: HashMap<(String, String), usize> = HashMap::new();
    if let Some(conns) = system.child("Connections") {
        for c in conns.children("Connection") {
            let start_connector = cx.required(c, "startConnector")?.to_owned();
            let end_connector = cx.required(c, "endConnector")?.to_owned();
            let (Some(start_element), Some(end_element)) =
                (c.attr("startElement"), c.attr("endElement"))
            else {
                return Err(cx.invalid(
                    c,
                    format!(
                        "ssd:Connection {} → {}",
                        excerpt(&start_connector),
                        excerpt(&end_connector)
                    ),
                    "connections to the system's own connectors are not supported: name both \
                     startElement and endElement (component to component)",
                ));
            };
            let what = || {
                format!(
                    "ssd:Connection {}.{} → {}.{}",
                    excerpt_unquoted(start_element),
                    excerpt_unquoted(&start_connector),
                    excerpt_unquoted(end_element),
                    excerpt_unquoted(&end_connector)
                )
            };
            for (el, role) in [(start_element, "startElement"), (end_element, "endElement")] {
                if !index.contains_key(el) {
                    return Err(cx.invalid(
                        c,
                        what(),
                        format!(
                            "{role} {} is not a component of the system (components: {})",
                            excerpt(el),
                            name_list(components.iter().map(|k| k.name.as_str()))
                        ),
                    ));
                }
            }
            let input = (end_element.to_owned(), end_connector.clone());
            if let Some(first) = connected.insert(input, c.line) {
                return Err(cx.invalid(
                    c,
                    what(),
                    format!(
                        "the input is already connected (by the connection on line {first}); an \
                         input has one source"
                    ),
                ));
            }
            connections.push(ConnectionDesc {
                start_element: start_element.to_owned(),
                start_connector,
                end_element: end_element.to_owned(),
                end_connector,
                line: c.line,
            });
        }
    }
    let (mut start_time, mut stop_time, mut step_size) = (None, None, None);
    if let Some(de) = root.child("DefaultExperiment") {
        start_time = cx.float(de, "startTime")?;
        stop_time = cx.float(de, "stopTime")?;
        if let Some(anns) = de.child("Annotations") {
            for a in anns.children("Annotation") {
                if a.attr("type") == Some(EXPERIMENT_ANNOTATION)
                    && let Some(exp) = a.child("Experiment")
                {
                    step_size = cx.float(exp, "stepSize")?;
                }
            }
        }
    }
    Ok(SystemDescription {
        name,
        file: given.to_owned(),
        ssd_path: ssd.to_owned(),
        components,
        connections,
        start_time,
        stop_time,
        step_size,
        index,
        _extracted: None,
    })
}

/// The component a system-level parameter `component.variable` belongs to, and the variable
/// part: the longest component name followed by a dot (names may contain dots). One look-up per
/// dot in the name.
fn owning_component<'n>(index: &HashMap<String, usize>, name: &'n str) -> Option<(usize, &'n str)> {
    name.rmatch_indices('.')
        .filter_map(|(dot, _)| index.get(&name[..dot]).map(|&i| (i, &name[dot + 1..])))
        .next()
}

/// `a, b, c` for an error message: at most [`LISTED_NAMES`] names, each bounded, then how many
/// more.
fn name_list<'a>(names: impl ExactSizeIterator<Item = &'a str>) -> String {
    let total = names.len();
    let mut out: Vec<String> = names
        .take(LISTED_NAMES)
        .map(|n| excerpt_unquoted(n).into_owned())
        .collect();
    if total > LISTED_NAMES {
        out.push(format!("… {} in all", total));
    }
    out.join(", ")
}

/// Resolve a `source` URI against `base`: a relative path, or a `file:` URI.
fn resolve_source(base: &Path, source: &str) -> PathBuf {
    let path = if let Some(rest) = source.strip_prefix("file://") {
        // file:///abs/path or file://localhost/abs/path
        let rest = rest.strip_prefix("localhost").unwrap_or(rest);
        PathBuf::from(percent_decode(rest))
    } else if let Some(rest) = source.strip_prefix("file:") {
        PathBuf::from(percent_decode(rest))
    } else {
        PathBuf::from(percent_decode(source))
    };
    if path.is_absolute() {
        path
    } else {
        base.join(path)
    }
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let Some(v) = std::str::from_utf8(&b[i + 1..i + 3])
                .ok()
                .and_then(|h| u8::from_str_radix(h, 16).ok())
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// What a path that should be a regular file is instead: `Err(None)` if there is nothing there
/// (or it cannot be looked at), `Err(Some(what))` for a directory, FIFO, device or socket.
fn file_kind(path: &Path) -> Result<(), Option<&'static str>> {
    let meta = fs::metadata(path).map_err(|_| None)?;
    let t = meta.file_type();
    if t.is_file() {
        return Ok(());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Err(Some("is a FIFO (named pipe), not a regular file"));
        }
        if t.is_char_device() || t.is_block_device() {
            return Err(Some("is a device, not a regular file"));
        }
        if t.is_socket() {
            return Err(Some("is a socket, not a regular file"));
        }
    }
    Err(Some(if t.is_dir() {
        "is a directory"
    } else {
        "is not a regular file"
    }))
}

/// The error for a component source that [`file_kind`] refused.
fn source_error(
    file: &Path,
    line: usize,
    component: String,
    source_uri: String,
    resolved: PathBuf,
    kind: Option<&'static str>,
) -> SspError {
    match kind {
        None => SspError::MissingSource {
            path: file.to_owned(),
            line,
            component,
            source_uri,
            resolved,
        },
        Some(what) => SspError::NotAFile {
            path: file.to_owned(),
            line,
            component,
            source_uri,
            resolved,
            what,
        },
    }
}

fn parse_component(
    cx: &Ctx<'_>,
    el: &Element,
    base: &Path,
    ssd: &Path,
) -> Result<ComponentDesc, SspError> {
    let name = cx.required(el, "name")?.to_owned();
    let what = format!("ssd:Component {}", excerpt(&name));
    let source = el
        .attr("source")
        .ok_or_else(|| {
            cx.invalid(
                el,
                what.clone(),
                "the required attribute \"source\" is missing",
            )
        })?
        .to_owned();
    let mime_type = el
        .attr("type")
        .unwrap_or("application/x-fmu-sharedlibrary")
        .to_owned();
    if mime_type != "application/x-fmu-sharedlibrary" {
        return Err(cx.invalid(
            el,
            what,
            format!(
                "type {} is not supported (only application/x-fmu-sharedlibrary)",
                excerpt(&mime_type)
            ),
        ));
    }
    let path = resolve_source(base, &source);
    if let Err(kind) = file_kind(&path) {
        return Err(source_error(cx.file, el.line, name, source, path, kind));
    }
    let mut connectors = Vec::new();
    if let Some(cs) = el.child("Connectors") {
        for c in cs.children("Connector") {
            connectors.push(ConnectorDesc {
                name: cx.required(c, "name")?.to_owned(),
                kind: cx.required(c, "kind")?.to_owned(),
                type_name: c
                    .children
                    .iter()
                    .find(|t| {
                        matches!(
                            t.name.as_str(),
                            "Real" | "Integer" | "Boolean" | "String" | "Enumeration" | "Binary"
                        )
                    })
                    .map(|t| t.name.clone()),
            });
        }
    }
    let mut parameters = Vec::new();
    if let Some(bs) = el.child("ParameterBindings") {
        for b in bs.children("ParameterBinding") {
            parameters.extend(parse_binding(cx, b, ssd)?);
        }
    }
    Ok(ComponentDesc {
        name,
        source,
        path,
        mime_type,
        connectors,
        parameters,
        line: el.line,
    })
}

/// The parameters of one `ssd:ParameterBinding` (inline or from its `source` `.ssv`), with the
/// binding's `prefix` removed.
fn parse_binding(cx: &Ctx<'_>, b: &Element, ssd: &Path) -> Result<Vec<ParameterValue>, SspError> {
    if let Some(t) = b.attr("type")
        && t != "application/x-ssp-parameter-set"
    {
        return Err(cx.invalid(
            b,
            "ssd:ParameterBinding",
            format!(
                "type {} is not supported (only application/x-ssp-parameter-set)",
                excerpt(t)
            ),
        ));
    }
    if b.child("ParameterMapping").is_some() {
        return Err(cx.invalid(
            b,
            "ssd:ParameterBinding",
            "parameter mappings are not supported: name the parameters after the variables",
        ));
    }
    let prefix = b.attr("prefix").unwrap_or("");
    let mut params = match (b.attr("source"), b.child("ParameterValues")) {
        (Some(src), _) if !src.is_empty() => {
            let base = ssd.parent().unwrap_or(Path::new("."));
            let file = resolve_source(base, src);
            if let Err(kind) = file_kind(&file) {
                return Err(cx.invalid(
                    b,
                    "ssd:ParameterBinding",
                    format!(
                        "source {} {} ({})",
                        excerpt(src),
                        kind.unwrap_or("not found"),
                        file.display()
                    ),
                ));
            }
            let text = read_text(&file)?;
            let root = parse_dom(&text, &file)?;
            let cx2 = Ctx { file: &file };
            parse_parameter_set(&cx2, &root)?
        }
        (_, Some(values)) => match values.child("ParameterSet") {
            Some(set) => parse_parameter_set(cx, set)?,
            None => Vec::new(),
        },
        _ => Vec::new(),
    };
    if !prefix.is_empty() {
        for p in &mut params {
            match p.name.strip_prefix(prefix) {
                Some(rest) => p.name = rest.to_owned(),
                None => {
                    return Err(cx.invalid(
                        b,
                        "ssd:ParameterBinding",
                        format!(
                            "parameter {} does not start with prefix {}",
                            excerpt(&p.name),
                            excerpt(prefix)
                        ),
                    ));
                }
            }
        }
    }
    Ok(params)
}

fn parse_parameter_set(cx: &Ctx<'_>, set: &Element) -> Result<Vec<ParameterValue>, SspError> {
    if set.name != "ParameterSet" {
        return Err(cx.invalid(set, set.qname.clone(), "expected an ssv:ParameterSet"));
    }
    let mut out = Vec::new();
    let Some(params) = set.child("Parameters") else {
        return Ok(out);
    };
    for p in params.children("Parameter") {
        let name = cx.required(p, "name")?.to_owned();
        let what = format!("ssv:Parameter {}", excerpt(&name));
        let Some(v) = p.children.iter().find(|c| c.name != "Annotations") else {
            return Err(cx.invalid(p, what, "no value element (ssv:Real, ssv:Integer, …)"));
        };
        let raw = v.attr("value").ok_or_else(|| {
            cx.invalid(
                v,
                what.clone(),
                format!("{} has no value attribute", v.qname),
            )
        })?;
        let value = match v.name.as_str() {
            "Real" => raw.trim().parse().map(Value::Real).ok(),
            "Integer" => raw.trim().parse().map(Value::Integer).ok(),
            "Boolean" => match raw.trim() {
                "true" | "1" => Some(Value::Boolean(true)),
                "false" | "0" => Some(Value::Boolean(false)),
                _ => None,
            },
            "String" => Some(Value::String(raw.to_owned())),
            other => {
                return Err(cx.invalid(
                    v,
                    what,
                    format!("parameter type {other} is not supported"),
                ));
            }
        }
        .ok_or_else(|| {
            cx.invalid(
                v,
                what.clone(),
                format!("value {} is not a valid {}", excerpt(raw), v.name),
            )
        })?;
        out.push(ParameterValue {
            name,
            value,
            origin: format!("{}:{}", cx.file.display(), p.line),
        });
    }
    Ok(out)
}

// -------------------------------------------------------------------------------------------
// Archives.

/// Extract a `.ssp` with the importer's defensive extraction (fmi2's `extract_zip`): no entry
/// outside the directory, at most [`MAX_SSP_ENTRIES`] entries and [`MAX_SSP_SIZE`] bytes,
/// declared sizes checked before anything is written.
fn extract_ssp(path: &Path) -> Result<TempDir, SspError> {
    let options = ExtractOptions {
        max_total_size: MAX_SSP_SIZE,
        max_entries: MAX_SSP_ENTRIES,
        temp_parent: None,
    };
    match fmi2::import::extract_zip(path, &options, "orchestrator-ssp-", SSD_NAME) {
        Ok((dir, _)) => Ok(dir),
        Err(fmi2::import::ImportError::MissingEntry { .. }) => Err(SspError::MissingSsd {
            path: path.to_owned(),
        }),
        Err(fmi2::import::ImportError::Io { path, source }) => Err(SspError::Io { path, source }),
        Err(e) => Err(SspError::Archive {
            path: path.to_owned(),
            message: e.to_string(),
        }),
    }
}

/// What [`pack_ssp`] put into the archive.
#[derive(Debug, Clone, PartialEq)]
pub struct PackReport {
    /// The `.ssp` written.
    pub output: PathBuf,
    /// `(component, FMU file used, entry in the archive)`.
    pub fmus: Vec<(String, PathBuf, String)>,
}

/// Pack `ssd` into a self-contained `.ssp` at `out`: `SystemStructure.ssd` with every component
/// `source` rewritten to `resources/<file name>`, and those FMUs inside.
///
/// Each component's FMU is its resolved `source`, unless `fmus` holds a file with the same file
/// name, which is used instead (e.g. freshly built FMUs from elsewhere). Components sharing a
/// source share one entry. `out`'s parent directories are created.
pub fn pack_ssp(ssd: &Path, fmus: &[PathBuf], out: &Path) -> Result<PackReport, SspError> {
    let sys = SystemDescription::read(ssd)?;
    let text = read_text(&sys.ssd_path)?;
    let mut entries: Vec<(String, PathBuf, String)> = Vec::new();
    // Archive entry → the FMU file put there (sets and maps: linear in the components).
    let mut by_entry: HashMap<String, PathBuf> = HashMap::new();
    for c in &sys.components {
        let file_name = c
            .path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("{}.fmu", c.name));
        let chosen = fmus
            .iter()
            .find(|f| {
                f.file_name()
                    .is_some_and(|n| n.to_string_lossy() == file_name)
            })
            .cloned()
            .unwrap_or_else(|| c.path.clone());
        if let Err(kind) = file_kind(&chosen) {
            return Err(source_error(
                &sys.file,
                c.line,
                c.name.clone(),
                c.source.clone(),
                chosen,
                kind,
            ));
        }
        let entry = format!("resources/{file_name}");
        if let Some(other) = by_entry.get(&entry)
            && fs::canonicalize(other).ok() != fs::canonicalize(&chosen).ok()
        {
            return Err(SspError::Invalid {
                path: sys.file.clone(),
                line: c.line,
                element: format!("ssd:Component {}", excerpt(&c.name)),
                message: format!(
                    "two different FMUs named {}: rename one of them",
                    excerpt(&file_name)
                ),
            });
        }
        by_entry.insert(entry.clone(), chosen.clone());
        entries.push((c.name.clone(), chosen, entry));
    }
    let rewritten = rewrite_sources(&text, &sys, &entries)?;
    // Packed in memory (the FMUs are a few MB), then written as an output file (see
    // crate::output): a write error is one message, not the Debug dump of a ZipWriter dropped
    // with a failing file, and no symbolic link at `out` is written through.
    let mut zip = zip::ZipWriter::new(io::Cursor::new(Vec::new()));
    let zerr = |e: zip::result::ZipError| SspError::Zip {
        path: out.to_owned(),
        message: e.to_string(),
    };
    let deflated = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let stored =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file(SSD_NAME, deflated).map_err(zerr)?;
    zip.write_all(rewritten.as_bytes()).map_err(io_err(out))?;
    let mut written: HashSet<&str> = HashSet::new();
    for (_, fmu, entry) in &entries {
        if !written.insert(entry) {
            continue;
        }
        zip.start_file(entry.as_str(), stored).map_err(zerr)?;
        let mut f = File::open(fmu).map_err(io_err(fmu))?;
        io::copy(&mut f, &mut zip).map_err(io_err(fmu))?;
    }
    let bytes = zip.finish().map_err(zerr)?.into_inner();
    crate::output::write_file(out, &bytes).map_err(io_err(out))?;
    Ok(PackReport {
        output: out.to_owned(),
        fmus: entries,
    })
}

/// The SSD text with the `source` of every `ssd:Component` replaced by its archive entry
/// (everything else, comments included, kept).
fn rewrite_sources(
    text: &str,
    sys: &SystemDescription,
    entries: &[(String, PathBuf, String)],
) -> Result<String, SspError> {
    let mut reader = Reader::from_str(text);
    let mut writer = Writer::new(Vec::new());
    let xml_err = |e: String| SspError::Xml {
        path: sys.file.clone(),
        line: 0,
        message: e,
    };
    let entries: HashMap<&str, &str> = entries
        .iter()
        .map(|(c, _, e)| (c.as_str(), e.as_str()))
        .collect();
    loop {
        let ev = reader.read_event().map_err(|e| xml_err(e.to_string()))?;
        let ev = match ev {
            Event::Eof => break,
            Event::Start(e) if is_component(&e) => {
                Event::Start(with_source(&e, &entries).map_err(xml_err)?)
            }
            Event::Empty(e) if is_component(&e) => {
                Event::Empty(with_source(&e, &entries).map_err(xml_err)?)
            }
            other => other,
        };
        writer.write_event(ev).map_err(|e| xml_err(e.to_string()))?;
    }
    String::from_utf8(writer.into_inner()).map_err(|e| xml_err(e.to_string()))
}

fn is_component(e: &BytesStart<'_>) -> bool {
    local(&String::from_utf8_lossy(e.name().as_ref())) == "Component"
}

fn with_source(
    e: &BytesStart<'_>,
    entries: &HashMap<&str, &str>,
) -> Result<BytesStart<'static>, String> {
    let mut name = None;
    for a in e.attributes() {
        let a = a.map_err(|x| x.to_string())?;
        if a.key.as_ref() == b"name" {
            name = Some(a.unescape_value().map_err(|x| x.to_string())?.into_owned());
        }
    }
    let entry = name.as_deref().and_then(|n| entries.get(n)).copied();
    let qname = String::from_utf8_lossy(e.name().as_ref()).into_owned();
    let mut out = BytesStart::new(qname);
    for a in e.attributes() {
        let a = a.map_err(|x| x.to_string())?;
        if a.key.as_ref() == b"source"
            && let Some(entry) = &entry
        {
            out.push_attribute(("source", *entry));
            continue;
        }
        out.push_attribute(a);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_resolve_relative_paths_and_file_uris() {
        let base = Path::new("/base/systems");
        assert_eq!(
            resolve_source(base, "../target/fmu/A.fmu"),
            PathBuf::from("/base/systems/../target/fmu/A.fmu")
        );
        assert_eq!(
            resolve_source(base, "file:///x/My%20A.fmu"),
            PathBuf::from("/x/My A.fmu")
        );
        assert_eq!(
            resolve_source(base, "resources/A.fmu"),
            base.join("resources/A.fmu")
        );
    }
}
