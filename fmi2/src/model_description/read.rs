//! Reading `modelDescription.xml` into a [`ModelDescription`], and [`check`]ing a description for
//! the problems other FMI tools reject.
//!
//! [`parse`] is tolerant of everything the FMI 2.0 schema allows, including content that some
//! strict importers reject: `<Annotations>` / `<VendorAnnotations>` wherever they are legal (also
//! inside `ScalarVariable`), attributes it does not model (`canHandleMultipleSetPerTimeInstant`,
//! `quantity`, `displayUnit`, …), unknown vendor elements, `TypeDefinitions`, comments, CDATA,
//! processing instructions and the predefined entities. It rejects what would make the
//! description unusable (malformed XML, a missing or unparsable required attribute, a
//! `ScalarVariable` without its type element, an index out of range, a duplicate variable name)
//! with a [`ReadError`] that says what and where. Everything else that is merely non-conforming is
//! left to [`check`], which lists problems instead of failing.
//!
//! Defaults follow the FMI 2.0 standard: `causality` is `local`; `variability` is `continuous`
//! for `Real` variables and `discrete` for the other types (the only legal default for them: the
//! standard forbids continuous non-Real variables, and this is how other importers such as fmpy
//! read it); boolean capability flags are `false`; `maxOutputDerivativeOrder` is 0. ModelStructure
//! dependencies are kept faithfully: an absent `dependencies` attribute is `None` ("may depend on
//! all knowns"), `dependencies=""` is `Some(vec![])` ("depends on no known").

mod lint;

pub use lint::{lint, validate};

use std::collections::{HashMap, HashSet};
use std::fmt;

use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

use super::limits::{
    ElementError, LimitExceeded, XmlGuard, XmlLimits, bounded_message, excerpt, excerpt_unquoted,
};
use super::{
    BaseType, Causality, CoSimulation, DefaultExperiment, Initial, LogCategory, ModelDescription,
    ModelStructure, ScalarVariable, Unknown, Variability, VariableType,
};

/// A position in the XML text: 1-based line and column (in characters), 0-based byte offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Position {
    /// 1-based line number.
    pub line: usize,
    /// 1-based column, counted in characters.
    pub column: usize,
    /// 0-based byte offset into the text.
    pub byte: usize,
}

impl Position {
    /// The position of byte offset `byte` in `text` (clamped to the text's length).
    pub fn of_byte(text: &str, byte: usize) -> Position {
        let mut byte = byte.min(text.len());
        while !text.is_char_boundary(byte) {
            byte -= 1;
        }
        let before = &text[..byte];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        Position {
            line: before.matches('\n').count() + 1,
            column: before[line_start..].chars().count() + 1,
            byte,
        }
    }
}

/// Line numbers of byte offsets by binary search over the line starts: each look-up is
/// logarithmic, so reporting many problems of a large file stays linear overall.
#[derive(Debug, Clone)]
pub struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    /// Index the lines of `text`.
    pub fn new(text: &str) -> LineIndex {
        let mut starts = vec![0];
        starts.extend(newline_offsets(text.as_bytes()).map(|i| i + 1));
        LineIndex { starts }
    }

    /// The 1-based line of byte offset `byte`.
    pub fn line(&self, byte: usize) -> usize {
        self.starts.partition_point(|&s| s <= byte)
    }
}

fn newline_offsets(bytes: &[u8]) -> impl Iterator<Item = usize> + '_ {
    bytes
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'\n')
        .map(|(i, _)| i)
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {} (byte {})",
            self.line, self.column, self.byte
        )
    }
}

/// What is wrong, as part of a [`ReadError`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadErrorKind {
    /// The text is not well-formed XML; the message is the XML parser's.
    Xml(String),
    /// A required attribute is absent (its name is [`ReadError::attribute`]).
    MissingAttribute,
    /// An attribute's value cannot be read as what the standard says it is.
    InvalidValue {
        /// The value as written (unescaped where possible).
        value: String,
        /// What was expected, e.g. "a real number".
        expected: &'static str,
    },
    /// A required element is absent.
    MissingElement(&'static str),
    /// An element where it must not be (a wrong root, a second type element, a second
    /// `CoSimulation`).
    UnexpectedElement(String),
    /// A 1-based index (ModelStructure `index`, `dependencies`, `derivative`) outside
    /// `1..=count`.
    IndexOutOfRange {
        /// The index as written.
        index: usize,
        /// The number of ScalarVariables.
        count: usize,
    },
    /// The file exceeds one of the [`XmlLimits`] (nesting depth, element count, attribute or
    /// name length, file size); nothing past the point where it did was read.
    Limit(LimitExceeded),
    /// Two ScalarVariables have the same name (ambiguous lookups by name).
    DuplicateName {
        /// 1-based index of the first variable with this name.
        first_index: usize,
        /// 1-based index of the second one.
        second_index: usize,
    },
}

/// Why [`parse`] rejected a model description, and where.
///
/// `Display` gives the whole story on one line, e.g. `modelDescription.xml line 6, column 5
/// (byte 212): missing required attribute `valueReference` in <ScalarVariable> of variable "x"`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.describe())]
pub struct ReadError {
    // Boxed: keeps `Result<_, ReadError>` small.
    inner: Box<ReadErrorInner>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct ReadErrorInner {
    kind: ReadErrorKind,
    element: Option<String>,
    variable: Option<String>,
    attribute: Option<String>,
    position: Option<Position>,
}

impl ReadError {
    fn new(
        kind: ReadErrorKind,
        element: Option<String>,
        variable: Option<String>,
        attribute: Option<String>,
        position: Option<Position>,
    ) -> ReadError {
        ReadError {
            inner: Box::new(ReadErrorInner {
                kind,
                element,
                variable,
                attribute,
                position,
            }),
        }
    }

    /// The error for a file that exceeds a limit before it is parsed (e.g. its size).
    pub fn limit(limit: LimitExceeded) -> ReadError {
        ReadError::new(ReadErrorKind::Limit(limit), None, None, None, None)
    }

    /// What is wrong.
    pub fn kind(&self) -> &ReadErrorKind {
        &self.inner.kind
    }

    /// The element concerned, e.g. `Real` or `ScalarVariable`.
    pub fn element(&self) -> Option<&str> {
        self.inner.element.as_deref()
    }

    /// The name of the variable concerned, if the error is inside a `ScalarVariable` with a name.
    pub fn variable(&self) -> Option<&str> {
        self.inner.variable.as_deref()
    }

    /// The attribute concerned, e.g. `valueReference`.
    pub fn attribute(&self) -> Option<&str> {
        self.inner.attribute.as_deref()
    }

    /// Where in the text: the start of the element concerned, or of the malformed markup.
    pub fn position(&self) -> Option<Position> {
        self.inner.position
    }

    fn describe(&self) -> String {
        let this = &*self.inner;
        let mut s = String::from("modelDescription.xml");
        if let Some(p) = &this.position {
            s.push_str(&format!(" {p}"));
        }
        s.push_str(": ");
        let attr = this.attribute.as_deref().unwrap_or("?");
        match &this.kind {
            ReadErrorKind::Xml(m) => s.push_str(&format!("malformed XML: {m}")),
            ReadErrorKind::MissingAttribute => {
                s.push_str(&format!("missing required attribute `{attr}`"))
            }
            ReadErrorKind::InvalidValue { value, expected } => s.push_str(&format!(
                "invalid value {} of attribute `{attr}` (expected {expected})",
                excerpt(value)
            )),
            ReadErrorKind::Limit(l) => s.push_str(&format!("refused: {l}")),
            ReadErrorKind::MissingElement(e) => s.push_str(&format!("missing element <{e}>")),
            ReadErrorKind::UnexpectedElement(e) => {
                s.push_str(&format!("unexpected element <{}>", excerpt_unquoted(e)))
            }
            ReadErrorKind::IndexOutOfRange { index, count } => {
                s.push_str(&format!(
                    "index {index} in attribute `{attr}` is out of range (ModelVariables has {count} ScalarVariable{})",
                    if *count == 1 { "" } else { "s" }
                ));
            }
            ReadErrorKind::DuplicateName {
                first_index,
                second_index,
            } => s.push_str(&format!(
                "duplicate variable name (ScalarVariables {first_index} and {second_index})"
            )),
        }
        if let Some(e) = &this.element {
            s.push_str(&format!(" in <{}>", excerpt_unquoted(e)));
        }
        if let Some(v) = &this.variable {
            s.push_str(&format!(" of variable {}", excerpt(v)));
        }
        s
    }
}

// ---------------------------------------------------------------------------------------------
// A minimal element tree. Attribute values are kept raw (escaped) and unescaped on access, so an
// odd entity inside a vendor annotation nobody reads cannot fail the parse.

struct Node {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Node>,
    pos: usize,
}

impl Node {
    fn children<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Node> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }

    fn child(&self, name: &str) -> Option<&Node> {
        self.children.iter().find(|c| c.name == name)
    }
}

fn xml_error(xml: &str, byte: usize, message: String) -> ReadError {
    ReadError::new(
        ReadErrorKind::Xml(bounded_message(message)),
        None,
        None,
        None,
        Some(Position::of_byte(xml, byte)),
    )
}

fn new_node(
    xml: &str,
    guard: &mut XmlGuard,
    e: &BytesStart<'_>,
    empty: bool,
    pos: usize,
) -> Result<Node, ReadError> {
    let attrs = guard.element(e, empty).map_err(|err| {
        let kind = match err {
            ElementError::Limit(l) => ReadErrorKind::Limit(l),
            ElementError::Xml(m) => ReadErrorKind::Xml(format!("bad attribute: {m}")),
        };
        ReadError::new(kind, None, None, None, Some(Position::of_byte(xml, pos)))
    })?;
    Ok(Node {
        // Bounded by the guard's name limit.
        name: String::from_utf8_lossy(e.name().as_ref()).into_owned(),
        attrs,
        children: Vec::new(),
        pos,
    })
}

/// The element tree of `xml`, read iteratively (no recursion: a file cannot deepen the stack)
/// within `limits`.
fn build_tree(xml: &str, limits: &XmlLimits) -> Result<Node, ReadError> {
    let mut guard = XmlGuard::new(*limits, xml.len() as u64).map_err(ReadError::limit)?;
    let mut reader = Reader::from_str(xml);
    let mut stack: Vec<Node> = Vec::new();
    let mut root: Option<Node> = None;
    loop {
        // Text is not trimmed, so the position before an event is where its markup starts.
        let pos = reader.buffer_position() as usize;
        let event = reader
            .read_event()
            .map_err(|e| xml_error(xml, reader.error_position() as usize, e.to_string()))?;
        let finished = match event {
            Event::Start(e) => {
                stack.push(new_node(xml, &mut guard, &e, false, pos)?);
                None
            }
            Event::Empty(e) => Some(new_node(xml, &mut guard, &e, true, pos)?),
            Event::End(_) => {
                guard.end();
                stack.pop()
            }
            Event::Eof => break,
            // Text, CDATA, comments, the XML declaration, processing instructions, DOCTYPE:
            // nothing in FMI 2.0 is carried by them.
            _ => None,
        };
        if let Some(node) = finished {
            match stack.last_mut() {
                Some(parent) => parent.children.push(node),
                None if root.is_none() => root = Some(node),
                None => {
                    return Err(xml_error(
                        xml,
                        node.pos,
                        format!("second root element <{}>", excerpt_unquoted(&node.name)),
                    ));
                }
            }
        }
    }
    if let Some(open) = stack.pop() {
        return Err(xml_error(
            xml,
            open.pos,
            format!("element <{}> is never closed", excerpt_unquoted(&open.name)),
        ));
    }
    root.ok_or_else(|| xml_error(xml, xml.len(), "no root element".into()))
}

// ---------------------------------------------------------------------------------------------
// Typed attribute access with error context.

struct El<'a> {
    xml: &'a str,
    node: &'a Node,
    variable: Option<&'a str>,
}

impl<'a> El<'a> {
    fn new(xml: &'a str, node: &'a Node, variable: Option<&'a str>) -> Self {
        El {
            xml,
            node,
            variable,
        }
    }

    fn child(&self, node: &'a Node) -> El<'a> {
        El::new(self.xml, node, self.variable)
    }

    fn error(&self, attribute: Option<&str>, kind: ReadErrorKind) -> ReadError {
        ReadError::new(
            kind,
            Some(self.node.name.clone()),
            self.variable.map(str::to_owned),
            attribute.map(str::to_owned),
            Some(Position::of_byte(self.xml, self.node.pos)),
        )
    }

    fn raw(&self, key: &str) -> Option<&'a str> {
        self.node
            .attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn string(&self, key: &str) -> Result<Option<String>, ReadError> {
        match self.raw(key) {
            None => Ok(None),
            Some(raw) => quick_xml::escape::unescape(raw)
                .map(|s| Some(s.into_owned()))
                .map_err(|_| {
                    self.error(
                        Some(key),
                        ReadErrorKind::InvalidValue {
                            value: raw.to_owned(),
                            expected: "text with valid character and entity references",
                        },
                    )
                }),
        }
    }

    fn required(&self, key: &str) -> Result<String, ReadError> {
        self.string(key)?
            .ok_or_else(|| self.error(Some(key), ReadErrorKind::MissingAttribute))
    }

    fn parsed<T>(
        &self,
        key: &str,
        expected: &'static str,
        f: impl Fn(&str) -> Option<T>,
    ) -> Result<Option<T>, ReadError> {
        match self.string(key)? {
            None => Ok(None),
            Some(s) => f(s.trim()).map(Some).ok_or_else(|| {
                self.error(
                    Some(key),
                    ReadErrorKind::InvalidValue { value: s, expected },
                )
            }),
        }
    }

    fn real(&self, key: &str) -> Result<Option<f64>, ReadError> {
        self.parsed(key, "a real number", parse_real)
    }

    fn integer(&self, key: &str) -> Result<Option<i32>, ReadError> {
        self.parsed(key, "a 32-bit integer", |s| s.parse().ok())
    }

    fn unsigned(&self, key: &str) -> Result<Option<u32>, ReadError> {
        self.parsed(key, "an unsigned 32-bit integer", |s| s.parse().ok())
    }

    fn boolean(&self, key: &str) -> Result<Option<bool>, ReadError> {
        self.parsed(key, "true or false", parse_bool)
    }

    fn flag(&self, key: &str) -> Result<bool, ReadError> {
        Ok(self.boolean(key)?.unwrap_or(false))
    }

    /// A 1-based index into ModelVariables.
    fn index(&self, key: &str, count: usize) -> Result<Option<usize>, ReadError> {
        match self.parsed(key, "a positive integer index", |s| s.parse::<usize>().ok())? {
            None => Ok(None),
            Some(i) => self.check_index(key, i, count).map(Some),
        }
    }

    fn check_index(&self, key: &str, index: usize, count: usize) -> Result<usize, ReadError> {
        if (1..=count).contains(&index) {
            Ok(index)
        } else {
            Err(self.error(Some(key), ReadErrorKind::IndexOutOfRange { index, count }))
        }
    }
}

/// xs:double: decimal and exponent forms, `INF`, `-INF`, `NaN` (Rust's parser also takes
/// `inf`/`nan` in any case, which is harmless).
fn parse_real(s: &str) -> Option<f64> {
    if s.is_empty() {
        return None;
    }
    s.parse::<f64>().ok()
}

/// xs:boolean: `true`, `false`, `1`, `0`.
fn parse_bool(s: &str) -> Option<bool> {
    match s {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

fn parse_causality(s: &str) -> Option<Causality> {
    Some(match s {
        "parameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        _ => return None,
    })
}

fn parse_variability(s: &str) -> Option<Variability> {
    Some(match s {
        "constant" => Variability::Constant,
        "fixed" => Variability::Fixed,
        "tunable" => Variability::Tunable,
        "discrete" => Variability::Discrete,
        "continuous" => Variability::Continuous,
        _ => return None,
    })
}

fn parse_initial(s: &str) -> Option<Initial> {
    Some(match s {
        "exact" => Initial::Exact,
        "approx" => Initial::Approx,
        "calculated" => Initial::Calculated,
        _ => return None,
    })
}

// ---------------------------------------------------------------------------------------------

/// Parse the text of a `modelDescription.xml`.
///
/// A leading byte-order mark is skipped. See the [module documentation](self) for what is
/// accepted, the defaults applied, and what is an error.
pub fn parse(xml: &str) -> Result<ModelDescription, ReadError> {
    parse_with_limits(xml, &XmlLimits::default())
}

/// [`parse`] within explicit [`XmlLimits`] (the default ones are documented in docs/limits.md).
pub fn parse_with_limits(xml: &str, limits: &XmlLimits) -> Result<ModelDescription, ReadError> {
    let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
    let root = build_tree(xml, limits)?;
    let r = El::new(xml, &root, None);
    if root.name != "fmiModelDescription" {
        return Err(r.error(
            None,
            ReadErrorKind::UnexpectedElement(format!(
                "{} (the root element must be fmiModelDescription)",
                root.name
            )),
        ));
    }

    let fmi_version = r.required("fmiVersion")?;
    let model_name = r.required("modelName")?;
    let guid = r.required("guid")?;

    let mut co_simulation = None;
    let mut model_exchange_identifier = None;
    let mut units = Vec::new();
    let mut log_categories = Vec::new();
    let mut default_experiment = None;
    let mut model_variables = Vec::new();
    let mut model_structure = None;
    let mut seen_model_variables = false;

    // ScalarVariables must be counted before ModelStructure and `derivative` can be checked.
    let count = root
        .children("ModelVariables")
        .next()
        .map_or(0, |mv| mv.children("ScalarVariable").count());

    for node in &root.children {
        let el = r.child(node);
        match node.name.as_str() {
            "CoSimulation" => {
                if co_simulation.is_some() {
                    return Err(el.error(None, ReadErrorKind::UnexpectedElement(node.name.clone())));
                }
                co_simulation = Some(read_co_simulation(&el)?);
            }
            "ModelExchange" => {
                if model_exchange_identifier.is_some() {
                    return Err(el.error(None, ReadErrorKind::UnexpectedElement(node.name.clone())));
                }
                model_exchange_identifier = Some(el.required("modelIdentifier")?);
            }
            "UnitDefinitions" => {
                for unit in node.children("Unit") {
                    units.push(r.child(unit).required("name")?);
                }
            }
            "LogCategories" => {
                for cat in node.children("Category") {
                    let c = r.child(cat);
                    log_categories.push(LogCategory {
                        name: c.required("name")?,
                        description: c.string("description")?,
                    });
                }
            }
            "DefaultExperiment" => {
                default_experiment = Some(DefaultExperiment {
                    start_time: el.real("startTime")?,
                    stop_time: el.real("stopTime")?,
                    tolerance: el.real("tolerance")?,
                    step_size: el.real("stepSize")?,
                });
            }
            "ModelVariables" => {
                if seen_model_variables {
                    return Err(el.error(None, ReadErrorKind::UnexpectedElement(node.name.clone())));
                }
                seen_model_variables = true;
                model_variables = read_model_variables(xml, node, count)?;
            }
            "ModelStructure" => {
                if model_structure.is_some() {
                    return Err(el.error(None, ReadErrorKind::UnexpectedElement(node.name.clone())));
                }
                model_structure = Some(read_model_structure(xml, node, count)?);
            }
            // TypeDefinitions, VendorAnnotations and anything a vendor adds: legal, not modelled.
            _ => {}
        }
    }

    Ok(ModelDescription {
        fmi_version,
        model_name,
        guid,
        description: r.string("description")?,
        author: r.string("author")?,
        version: r.string("version")?,
        copyright: r.string("copyright")?,
        license: r.string("license")?,
        generation_tool: r.string("generationTool")?,
        generation_date_and_time: r.string("generationDateAndTime")?,
        variable_naming_convention: r.string("variableNamingConvention")?,
        number_of_event_indicators: r.unsigned("numberOfEventIndicators")?,
        co_simulation,
        model_exchange_identifier,
        units,
        log_categories,
        default_experiment,
        model_variables,
        model_structure: model_structure.unwrap_or_default(),
    })
}

fn read_co_simulation(el: &El<'_>) -> Result<CoSimulation, ReadError> {
    Ok(CoSimulation {
        model_identifier: el.required("modelIdentifier")?,
        needs_execution_tool: el.flag("needsExecutionTool")?,
        can_handle_variable_communication_step_size: el
            .flag("canHandleVariableCommunicationStepSize")?,
        can_interpolate_inputs: el.flag("canInterpolateInputs")?,
        max_output_derivative_order: el.unsigned("maxOutputDerivativeOrder")?.unwrap_or(0),
        can_run_asynchronuously: el.flag("canRunAsynchronuously")?,
        can_be_instantiated_only_once_per_process: el
            .flag("canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: el.flag("canNotUseMemoryManagementFunctions")?,
        can_get_and_set_fmu_state: el.flag("canGetAndSetFMUstate")?,
        can_serialize_fmu_state: el.flag("canSerializeFMUstate")?,
        provides_directional_derivative: el.flag("providesDirectionalDerivative")?,
    })
}

const TYPE_ELEMENTS: [&str; 5] = ["Real", "Integer", "Boolean", "String", "Enumeration"];

fn read_model_variables(
    xml: &str,
    node: &Node,
    count: usize,
) -> Result<Vec<ScalarVariable>, ReadError> {
    let mut vars = Vec::with_capacity(count);
    let mut names: HashMap<String, usize> = HashMap::with_capacity(count);
    for (i, sv) in node.children("ScalarVariable").enumerate() {
        let index = i + 1;
        let name = El::new(xml, sv, None).required("name")?;
        let el = El::new(xml, sv, Some(&name));
        if let Some(&first_index) = names.get(&name) {
            return Err(el.error(
                Some("name"),
                ReadErrorKind::DuplicateName {
                    first_index,
                    second_index: index,
                },
            ));
        }
        let var = read_variable(&el, &name, count)?;
        names.insert(name, index);
        vars.push(var);
    }
    Ok(vars)
}

fn read_variable(el: &El<'_>, name: &str, count: usize) -> Result<ScalarVariable, ReadError> {
    let value_reference = el
        .unsigned("valueReference")?
        .ok_or_else(|| el.error(Some("valueReference"), ReadErrorKind::MissingAttribute))?;
    let causality = el
        .parsed(
            "causality",
            "parameter, calculatedParameter, input, output, local or independent",
            parse_causality,
        )?
        .unwrap_or(Causality::Local);
    let variability = el.parsed(
        "variability",
        "constant, fixed, tunable, discrete or continuous",
        parse_variability,
    )?;
    let initial = el.parsed("initial", "exact, approx or calculated", parse_initial)?;

    let mut type_nodes = el
        .node
        .children
        .iter()
        .filter(|c| TYPE_ELEMENTS.contains(&c.name.as_str()));
    let type_node = type_nodes.next().ok_or_else(|| {
        el.error(
            None,
            ReadErrorKind::MissingElement("Real|Integer|Boolean|String|Enumeration"),
        )
    })?;
    if let Some(second) = type_nodes.next() {
        return Err(el
            .child(second)
            .error(None, ReadErrorKind::UnexpectedElement(second.name.clone())));
    }
    let t = el.child(type_node);
    let declared_type = t.string("declaredType")?;
    let kind = match type_node.name.as_str() {
        "Real" => {
            let derivative = t.unsigned("derivative")?;
            if let Some(d) = derivative {
                t.check_index("derivative", d as usize, count)?;
            }
            VariableType::Real {
                start: t.real("start")?,
                unit: t.string("unit")?,
                declared_type,
                min: t.real("min")?,
                max: t.real("max")?,
                nominal: t.real("nominal")?,
                derivative,
            }
        }
        "Integer" => VariableType::Integer {
            start: t.integer("start")?,
            declared_type,
            min: t.integer("min")?,
            max: t.integer("max")?,
        },
        "Boolean" => VariableType::Boolean {
            start: t.boolean("start")?,
            declared_type,
        },
        "String" => VariableType::String {
            start: t.string("start")?,
            declared_type,
        },
        _ => VariableType::Enumeration {
            start: t.integer("start")?,
            declared_type,
        },
    };
    let variability = variability.unwrap_or(match kind {
        VariableType::Real { .. } => Variability::Continuous,
        _ => Variability::Discrete,
    });
    Ok(ScalarVariable {
        name: name.to_owned(),
        value_reference,
        description: el.string("description")?,
        causality,
        variability,
        initial,
        kind,
    })
}

fn read_model_structure(xml: &str, node: &Node, count: usize) -> Result<ModelStructure, ReadError> {
    let list = |name: &str| -> Result<Vec<Unknown>, ReadError> {
        match node.child(name) {
            None => Ok(Vec::new()),
            Some(n) => n
                .children("Unknown")
                .map(|u| read_unknown(&El::new(xml, u, None), count))
                .collect(),
        }
    };
    Ok(ModelStructure {
        outputs: list("Outputs")?,
        derivatives: list("Derivatives")?,
        initial_unknowns: list("InitialUnknowns")?,
    })
}

fn read_unknown(el: &El<'_>, count: usize) -> Result<Unknown, ReadError> {
    let index = el
        .index("index", count)?
        .ok_or_else(|| el.error(Some("index"), ReadErrorKind::MissingAttribute))?;
    let dependencies = match el.string("dependencies")? {
        None => None,
        Some(list) => {
            let mut deps = Vec::new();
            for word in list.split_whitespace() {
                let d = word.parse::<usize>().map_err(|_| {
                    el.error(
                        Some("dependencies"),
                        ReadErrorKind::InvalidValue {
                            value: list.clone(),
                            expected: "a space-separated list of positive integer indices",
                        },
                    )
                })?;
                deps.push(el.check_index("dependencies", d, count)?);
            }
            Some(deps)
        }
    };
    let dependencies_kind = el
        .string("dependenciesKind")?
        .map(|s| s.split_whitespace().map(str::to_owned).collect());
    Ok(Unknown {
        index,
        dependencies,
        dependencies_kind,
    })
}

// ---------------------------------------------------------------------------------------------
// Checks.

/// The effective `initial` of a variable: the explicit attribute if given, otherwise the
/// FMI 2.0 default for its causality and variability (`None` where `initial` is not defined:
/// inputs, the independent variable, and illegal causality/variability combinations).
pub fn effective_initial(var: &ScalarVariable) -> Option<Initial> {
    use Causality as C;
    use Variability as V;
    if let Some(i) = var.initial {
        return Some(i);
    }
    match (var.variability, var.causality) {
        (V::Constant, C::Output | C::Local) => Some(Initial::Exact),
        (V::Fixed | V::Tunable, C::Parameter) => Some(Initial::Exact),
        (V::Fixed | V::Tunable, C::CalculatedParameter | C::Local) => Some(Initial::Calculated),
        (V::Discrete | V::Continuous, C::Output | C::Local) => Some(Initial::Calculated),
        _ => None,
    }
}

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

fn variability_name(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

fn initial_name(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Approx => "approx",
        Initial::Calculated => "calculated",
    }
}

fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c == '_' || c.is_ascii_alphabetic())
        && chars.all(|c| c == '_' || c.is_ascii_alphanumeric())
}

/// Check a model description against the FMI 2.0 rules that importers enforce (see
/// docs/design.md §7), returning one human-readable line per problem (empty: no problem found).
///
/// Checked: `fmiVersion` is `"2.0"`; `guid`, `modelName` present; a `CoSimulation` element with a
/// C-identifier `modelIdentifier`; variable names non-empty and unique; value references unique
/// per base type (a shared one silently aliases); legal causality/variability combinations and
/// `initial` values; `start` present where required (inputs, parameters, `initial` exact or
/// approx) and absent where forbidden (`initial` calculated, independent); min ≤ start ≤ max;
/// units declared in `UnitDefinitions`; `Outputs` listing exactly the outputs, once each;
/// `Derivatives` pointing at Real derivatives; `InitialUnknowns` listing exactly the outputs with
/// initial approx/calculated, the calculated parameters and the approx/calculated states and
/// derivatives; dependencies referring to knowns; `dependenciesKind` matching `dependencies`;
/// the `DefaultExperiment` times and sizes.
pub fn check(md: &ModelDescription) -> Vec<String> {
    let mut p = Vec::new();
    let vars = &md.model_variables;
    let n = vars.len();
    let var_label = |i: usize| -> String {
        match vars.get(i.wrapping_sub(1)) {
            Some(v) => format!("variable {} (index {i})", excerpt(&v.name)),
            None => format!("index {i} (out of range 1..={n})"),
        }
    };

    // Header.
    if md.fmi_version != "2.0" {
        p.push(format!(
            "fmiVersion is {:?}, expected \"2.0\"",
            md.fmi_version
        ));
    }
    if md.guid.trim().is_empty() {
        p.push("guid is empty".into());
    }
    if md.model_name.trim().is_empty() {
        p.push("modelName is empty".into());
    }
    if let Some(c) = &md.variable_naming_convention
        && c != "flat"
        && c != "structured"
    {
        p.push(format!(
            "variableNamingConvention is {}, expected \"flat\" or \"structured\"",
            excerpt(c)
        ));
    }
    match &md.co_simulation {
        None => p.push("no CoSimulation element (only co-simulation FMUs can be imported)".into()),
        Some(cs) => {
            if !is_c_identifier(&cs.model_identifier) {
                p.push(format!(
                    "CoSimulation modelIdentifier {} is not a C identifier",
                    excerpt(&cs.model_identifier)
                ));
            }
        }
    }
    if let Some(me) = &md.model_exchange_identifier
        && !is_c_identifier(me)
    {
        p.push(format!(
            "ModelExchange modelIdentifier {} is not a C identifier",
            excerpt(me)
        ));
    }
    if let Some(de) = &md.default_experiment {
        if let (Some(a), Some(b)) = (de.start_time, de.stop_time)
            && a.partial_cmp(&b).is_none_or(|o| o.is_gt())
        {
            p.push(format!(
                "DefaultExperiment startTime {a} is not before stopTime {b}"
            ));
        }
        if let Some(h) = de.step_size
            && !(h > 0.0 && h.is_finite())
        {
            p.push(format!("DefaultExperiment stepSize {h} is not positive"));
        }
        if let Some(t) = de.tolerance
            && !(t > 0.0 && t.is_finite())
        {
            p.push(format!("DefaultExperiment tolerance {t} is not positive"));
        }
    }

    // Variables.
    let mut names: HashMap<&str, usize> = HashMap::new();
    let mut vrs: HashMap<(BaseType, u32), usize> = HashMap::new();
    let units: HashSet<&str> = md.units.iter().map(String::as_str).collect();
    let mut independents = 0;
    for (i, v) in vars.iter().enumerate() {
        let index = i + 1;
        let what = format!("variable {}", excerpt(&v.name));
        if v.name.trim().is_empty() {
            p.push(format!("variable at index {index} has an empty name"));
        }
        if let Some(first) = names.insert(&v.name, index) {
            p.push(format!(
                "{what}: duplicate name (indices {first} and {index})"
            ));
            names.insert(&v.name, first);
        }
        let base = v.kind.base_type();
        if let Some(&first) = vrs.get(&(base, v.value_reference)) {
            p.push(format!(
                "{what}: value reference {} of type {base:?} is also used by variable {} (an alias)",
                v.value_reference, excerpt(&vars[first - 1].name)
            ));
        } else {
            vrs.insert((base, v.value_reference), index);
        }

        use Causality as C;
        use Variability as V;
        let legal = matches!(
            (v.variability, v.causality),
            (V::Constant, C::Output | C::Local)
                | (
                    V::Fixed | V::Tunable,
                    C::Parameter | C::CalculatedParameter | C::Local
                )
                | (V::Discrete, C::Input | C::Output | C::Local)
                | (
                    V::Continuous,
                    C::Input | C::Output | C::Local | C::Independent
                )
        );
        if !legal {
            p.push(format!(
                "{what}: causality {} with variability {} is not allowed",
                causality_name(v.causality),
                variability_name(v.variability)
            ));
        }
        if v.variability == V::Continuous && base != BaseType::Real {
            p.push(format!(
                "{what}: only Real variables can be continuous (set variability=\"discrete\" or another)"
            ));
        }
        if v.causality == C::Independent {
            independents += 1;
            if base != BaseType::Real {
                p.push(format!("{what}: the independent variable must be Real"));
            }
        }
        if let Some(init) = v.initial {
            let allowed: &[Initial] = match (v.variability, v.causality) {
                (V::Constant, C::Output | C::Local) => &[Initial::Exact],
                (V::Fixed | V::Tunable, C::Parameter) => &[Initial::Exact],
                (V::Fixed | V::Tunable, C::CalculatedParameter | C::Local) => {
                    &[Initial::Calculated, Initial::Approx]
                }
                (V::Discrete | V::Continuous, C::Output | C::Local) => {
                    &[Initial::Exact, Initial::Approx, Initial::Calculated]
                }
                _ => &[],
            };
            if !allowed.contains(&init) {
                p.push(format!(
                    "{what}: initial=\"{}\" is not allowed for causality {} with variability {}",
                    initial_name(init),
                    causality_name(v.causality),
                    variability_name(v.variability)
                ));
            }
        }
        let has_start = v.kind.has_start();
        match (v.causality, effective_initial(v)) {
            (C::Input, _) if !has_start => p.push(format!("{what}: an input needs a start value")),
            (C::Independent, _) if has_start => {
                p.push(format!("{what}: the independent variable must not have a start value"))
            }
            (C::Parameter, _) if !has_start => {
                p.push(format!("{what}: a parameter needs a start value"))
            }
            (_, Some(Initial::Calculated)) if has_start => p.push(format!(
                "{what}: has a start value but initial is calculated{} (give initial=\"exact\" or \"approx\", or drop the start)",
                if v.initial.is_none() { " by default" } else { "" }
            )),
            (_, Some(i @ (Initial::Exact | Initial::Approx))) if !has_start => p.push(format!(
                "{what}: initial=\"{}\" needs a start value",
                initial_name(i)
            )),
            _ => {}
        }
        match &v.kind {
            VariableType::Real {
                start,
                unit,
                min,
                max,
                derivative,
                ..
            } => {
                check_range(&mut p, &what, *start, *min, *max);
                if let Some(u) = unit
                    && !units.contains(u.as_str())
                {
                    p.push(format!(
                        "{what}: unit {u:?} is not declared in UnitDefinitions"
                    ));
                }
                if let Some(d) = derivative {
                    match vars.get((*d as usize).wrapping_sub(1)) {
                        None => p.push(format!("{what}: derivative index {d} is out of range")),
                        Some(s) if s.kind.base_type() != BaseType::Real => p.push(format!(
                            "{what}: derivative of {} which is not Real",
                            var_label(*d as usize)
                        )),
                        _ => {}
                    }
                }
            }
            VariableType::Integer {
                start, min, max, ..
            } => check_range(
                &mut p,
                &what,
                start.map(f64::from),
                min.map(f64::from),
                max.map(f64::from),
            ),
            VariableType::Enumeration { declared_type, .. } if declared_type.is_none() => {
                p.push(format!("{what}: an Enumeration needs a declaredType"));
            }
            _ => {}
        }
    }
    if independents > 1 {
        p.push(format!(
            "{independents} variables have causality independent (at most one is allowed)"
        ));
    }

    // ModelStructure.
    let ms = &md.model_structure;
    let in_range = |i: usize| (1..=n).contains(&i);
    let var = |i: usize| &vars[i - 1];
    let is_state = {
        let mut states = HashSet::new();
        for d in &ms.derivatives {
            if in_range(d.index)
                && let VariableType::Real {
                    derivative: Some(s),
                    ..
                } = var(d.index).kind
            {
                states.insert(s as usize);
            }
        }
        states
    };
    let check_unknowns =
        |p: &mut Vec<String>,
         list_name: &str,
         list: &[Unknown],
         known_ok: &dyn Fn(&ScalarVariable, usize) -> bool| {
            let mut seen = HashSet::new();
            for u in list {
                if !in_range(u.index) {
                    p.push(format!(
                        "ModelStructure/{list_name}: index {} is out of range 1..={n}",
                        u.index
                    ));
                    continue;
                }
                if !seen.insert(u.index) {
                    p.push(format!(
                        "ModelStructure/{list_name}: {} is listed more than once",
                        var_label(u.index)
                    ));
                }
                if let Some(deps) = &u.dependencies {
                    for &d in deps {
                        if !in_range(d) {
                            p.push(format!(
                            "ModelStructure/{list_name}: dependency index {d} of {} is out of range 1..={n}",
                            var_label(u.index)
                        ));
                        } else if !known_ok(var(d), d) {
                            p.push(format!(
                            "ModelStructure/{list_name}: {} depends on {}, which is not a known here ({}{})",
                            var_label(u.index),
                            var_label(d),
                            causality_name(var(d).causality),
                            effective_initial(var(d))
                                .map(|i| format!(", initial {}", initial_name(i)))
                                .unwrap_or_default()
                        ));
                        }
                    }
                }
                match (&u.dependencies, &u.dependencies_kind) {
                (None, Some(_)) => p.push(format!(
                    "ModelStructure/{list_name}: {} has dependenciesKind without dependencies",
                    var_label(u.index)
                )),
                (Some(d), Some(k)) if d.len() != k.len() => p.push(format!(
                    "ModelStructure/{list_name}: {} has {} dependencies but {} dependenciesKind",
                    var_label(u.index),
                    d.len(),
                    k.len()
                )),
                _ => {}
            }
                for kind in u.dependencies_kind.iter().flatten() {
                    if !["dependent", "constant", "fixed", "tunable", "discrete"]
                        .contains(&kind.as_str())
                    {
                        p.push(format!(
                            "ModelStructure/{list_name}: {} has unknown dependenciesKind {kind:?}",
                            var_label(u.index)
                        ));
                    }
                }
            }
            seen
        };

    // Knowns of Outputs and Derivatives: inputs, the independent variable, continuous states.
    let run_known = |v: &ScalarVariable, i: usize| {
        matches!(v.causality, Causality::Input | Causality::Independent) || is_state.contains(&i)
    };
    let outputs = check_unknowns(&mut p, "Outputs", &ms.outputs, &run_known);
    for u in &ms.outputs {
        if in_range(u.index) && var(u.index).causality != Causality::Output {
            p.push(format!(
                "ModelStructure/Outputs lists {}, whose causality is {}, not output",
                var_label(u.index),
                causality_name(var(u.index).causality)
            ));
        }
    }
    for (i, v) in vars.iter().enumerate() {
        if v.causality == Causality::Output && !outputs.contains(&(i + 1)) {
            p.push(format!(
                "output {} is missing from ModelStructure/Outputs",
                var_label(i + 1)
            ));
        }
    }

    check_unknowns(&mut p, "Derivatives", &ms.derivatives, &run_known);
    for u in &ms.derivatives {
        if in_range(u.index)
            && !matches!(
                var(u.index).kind,
                VariableType::Real {
                    derivative: Some(_),
                    ..
                }
            )
        {
            p.push(format!(
                    "ModelStructure/Derivatives lists {}, which is not a Real with a derivative attribute",
                    var_label(u.index)
                ));
        }
    }

    // Knowns of InitialUnknowns: inputs, the independent variable, variables with initial exact.
    let init_known = |v: &ScalarVariable, _: usize| {
        matches!(v.causality, Causality::Input | Causality::Independent)
            || effective_initial(v) == Some(Initial::Exact)
    };
    let initial = check_unknowns(&mut p, "InitialUnknowns", &ms.initial_unknowns, &init_known);
    let approx_or_calculated = |v: &ScalarVariable| {
        matches!(
            effective_initial(v),
            Some(Initial::Approx | Initial::Calculated)
        )
    };
    let mut required = HashSet::new();
    for (i, v) in vars.iter().enumerate() {
        if (v.causality == Causality::Output && approx_or_calculated(v))
            || v.causality == Causality::CalculatedParameter
        {
            required.insert(i + 1);
        }
    }
    for d in &ms.derivatives {
        if in_range(d.index) && approx_or_calculated(var(d.index)) {
            required.insert(d.index);
        }
    }
    for &s in &is_state {
        if in_range(s) && approx_or_calculated(var(s)) {
            required.insert(s);
        }
    }
    let mut missing: Vec<_> = required.difference(&initial).copied().collect();
    missing.sort_unstable();
    for i in missing {
        p.push(format!(
            "{} must be listed in ModelStructure/InitialUnknowns ({}, initial {})",
            var_label(i),
            causality_name(var(i).causality),
            effective_initial(var(i)).map_or("?", initial_name)
        ));
    }
    let mut extra: Vec<_> = initial.difference(&required).copied().collect();
    extra.sort_unstable();
    for i in extra {
        p.push(format!(
            "ModelStructure/InitialUnknowns lists {}, which is not an output or state with initial approx/calculated nor a calculated parameter",
            var_label(i)
        ));
    }
    p
}

fn check_range(
    p: &mut Vec<String>,
    what: &str,
    start: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
) {
    if let (Some(lo), Some(hi)) = (min, max)
        && lo > hi
    {
        p.push(format!("{what}: min {lo} is greater than max {hi}"));
    }
    if let Some(s) = start {
        if let Some(lo) = min
            && s < lo
        {
            p.push(format!("{what}: start {s} is less than min {lo}"));
        }
        if let Some(hi) = max
            && s > hi
        {
            p.push(format!("{what}: start {s} is greater than max {hi}"));
        }
    }
}
