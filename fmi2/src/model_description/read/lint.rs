//! XML-level checks that the typed [`ModelDescription`](crate::model_description::ModelDescription)
//! cannot see: unknown elements and attributes, element order, empty containers the schema
//! forbids, booleans not spelled `true`/`false`, and legal content that some importers reject.

use super::{LineIndex, Node, ReadError, TYPE_ELEMENTS, XmlLimits, build_tree, excerpt};

/// Attributes any element may carry (namespace declarations and `xsi:` schema hints).
fn is_xml_meta(attr: &str) -> bool {
    attr == "xmlns" || attr.starts_with("xmlns:") || attr.starts_with("xsi:")
}

const ROOT_ATTRS: &[&str] = &[
    "fmiVersion",
    "modelName",
    "guid",
    "description",
    "author",
    "version",
    "copyright",
    "license",
    "generationTool",
    "generationDateAndTime",
    "variableNamingConvention",
    "numberOfEventIndicators",
];
const ROOT_CHILDREN: &[&str] = &[
    "ModelExchange",
    "CoSimulation",
    "UnitDefinitions",
    "TypeDefinitions",
    "LogCategories",
    "DefaultExperiment",
    "VendorAnnotations",
    "ModelVariables",
    "ModelStructure",
];
const CS_ATTRS: &[&str] = &[
    "modelIdentifier",
    "needsExecutionTool",
    "canHandleVariableCommunicationStepSize",
    "canInterpolateInputs",
    "maxOutputDerivativeOrder",
    "canRunAsynchronuously",
    "canBeInstantiatedOnlyOncePerProcess",
    "canNotUseMemoryManagementFunctions",
    "canGetAndSetFMUstate",
    "canSerializeFMUstate",
    "providesDirectionalDerivative",
];
const ME_ATTRS: &[&str] = &[
    "modelIdentifier",
    "needsExecutionTool",
    "completedIntegratorStepNotNeeded",
    "canBeInstantiatedOnlyOncePerProcess",
    "canNotUseMemoryManagementFunctions",
    "canGetAndSetFMUstate",
    "canSerializeFMUstate",
    "providesDirectionalDerivative",
];
const SV_ATTRS: &[&str] = &[
    "name",
    "valueReference",
    "description",
    "causality",
    "variability",
    "initial",
    "canHandleMultipleSetPerTimeInstant",
];
const REAL_TYPE_ATTRS: &[&str] = &[
    "quantity",
    "unit",
    "displayUnit",
    "relativeQuantity",
    "min",
    "max",
    "nominal",
    "unbounded",
];
const REAL_VAR_EXTRA: &[&str] = &["declaredType", "start", "derivative", "reinit"];

struct Lint {
    lines: LineIndex,
    out: Vec<String>,
}

impl Lint {
    fn push(&mut self, node: &Node, variable: Option<&str>, what: String) {
        let line = self.lines.line(node.pos);
        let var = variable
            .map(|v| format!(" of variable {}", excerpt(v)))
            .unwrap_or_default();
        self.out
            .push(format!("line {line}: <{}>{var}: {what}", node.name));
    }

    fn attrs(&mut self, node: &Node, allowed: &[&[&str]], variable: Option<&str>) {
        for (k, _) in &node.attrs {
            if !is_xml_meta(k) && !allowed.iter().any(|set| set.contains(&k.as_str())) {
                self.push(node, variable, format!("unknown attribute `{k}`"));
            }
        }
    }

    fn booleans(&mut self, node: &Node, variable: Option<&str>) {
        const BOOL_ATTRS: &[&str] = &[
            "needsExecutionTool",
            "completedIntegratorStepNotNeeded",
            "canHandleVariableCommunicationStepSize",
            "canInterpolateInputs",
            "canRunAsynchronuously",
            "canBeInstantiatedOnlyOncePerProcess",
            "canNotUseMemoryManagementFunctions",
            "canGetAndSetFMUstate",
            "canSerializeFMUstate",
            "providesDirectionalDerivative",
            "canHandleMultipleSetPerTimeInstant",
            "relativeQuantity",
            "unbounded",
            "reinit",
        ];
        for (k, v) in &node.attrs {
            let is_bool =
                BOOL_ATTRS.contains(&k.as_str()) || (node.name == "Boolean" && k == "start");
            if is_bool && v != "true" && v != "false" {
                self.push(
                    node,
                    variable,
                    format!(
                        "attribute `{k}` is {}; write \"true\" or \"false\"",
                        excerpt(v)
                    ),
                );
            }
        }
    }

    /// Unknown children and schema order (children must appear in the order of `allowed`).
    fn children(&mut self, node: &Node, allowed: &[&str], variable: Option<&str>) {
        let mut last = 0;
        for c in &node.children {
            match allowed.iter().position(|a| *a == c.name) {
                None => self.push(
                    c,
                    variable,
                    format!("unknown element inside <{}>", node.name),
                ),
                Some(i) if i < last => self.push(
                    c,
                    variable,
                    format!(
                        "out of order: must come before <{}> (schema order: {})",
                        allowed[last],
                        allowed.join(", ")
                    ),
                ),
                Some(i) => last = i,
            }
        }
    }

    fn nonempty(&mut self, node: &Node, child: &str) {
        if node.children(child).next().is_none() {
            self.push(
                node,
                None,
                format!("empty; the schema needs at least one <{child}> (leave the element out)"),
            );
        }
    }

    fn tools(&mut self, node: &Node, variable: Option<&str>) {
        self.children(node, &["Tool"], variable);
        self.nonempty(node, "Tool");
        for t in node.children("Tool") {
            self.attrs(t, &[&["name"]], variable);
        }
    }

    fn root(&mut self, root: &Node) {
        self.attrs(root, &[ROOT_ATTRS], None);
        self.children(root, ROOT_CHILDREN, None);
        for c in &root.children {
            match c.name.as_str() {
                "CoSimulation" | "ModelExchange" => {
                    let attrs = if c.name == "CoSimulation" {
                        CS_ATTRS
                    } else {
                        ME_ATTRS
                    };
                    self.attrs(c, &[attrs], None);
                    self.booleans(c, None);
                    self.children(c, &["SourceFiles"], None);
                }
                "UnitDefinitions" => {
                    self.children(c, &["Unit"], None);
                    self.nonempty(c, "Unit");
                    for u in c.children("Unit") {
                        self.attrs(u, &[&["name"]], None);
                        self.children(u, &["BaseUnit", "DisplayUnit"], None);
                    }
                }
                "TypeDefinitions" => {
                    self.children(c, &["SimpleType"], None);
                    self.nonempty(c, "SimpleType");
                    for t in c.children("SimpleType") {
                        self.attrs(t, &[&["name", "description"]], None);
                        for k in &t.children {
                            let allowed: &[&[&str]] = match k.name.as_str() {
                                "Real" => &[REAL_TYPE_ATTRS],
                                "Integer" => &[&["quantity", "min", "max"]],
                                "Enumeration" => &[&["quantity", "min", "max"]],
                                "Boolean" | "String" => &[],
                                _ => {
                                    self.push(
                                        k,
                                        None,
                                        "unknown element inside <SimpleType>".into(),
                                    );
                                    continue;
                                }
                            };
                            self.attrs(k, allowed, None);
                        }
                    }
                }
                "LogCategories" => {
                    self.children(c, &["Category"], None);
                    self.nonempty(c, "Category");
                    for k in c.children("Category") {
                        self.attrs(k, &[&["name", "description"]], None);
                    }
                }
                "DefaultExperiment" => {
                    self.attrs(
                        c,
                        &[&["startTime", "stopTime", "tolerance", "stepSize"]],
                        None,
                    );
                }
                "VendorAnnotations" => self.tools(c, None),
                "ModelVariables" => {
                    self.children(c, &["ScalarVariable"], None);
                    for sv in c.children("ScalarVariable") {
                        self.variable(sv);
                    }
                }
                "ModelStructure" => {
                    self.children(c, &["Outputs", "Derivatives", "InitialUnknowns"], None);
                    for list in &c.children {
                        self.children(list, &["Unknown"], None);
                        self.nonempty(list, "Unknown");
                        for u in list.children("Unknown") {
                            self.attrs(u, &[&["index", "dependencies", "dependenciesKind"]], None);
                        }
                    }
                }
                _ => {}
            }
        }
    }

    fn variable(&mut self, sv: &Node) {
        let name = sv
            .attrs
            .iter()
            .find(|(k, _)| k == "name")
            .map(|(_, v)| v.as_str());
        self.attrs(sv, &[SV_ATTRS], name);
        self.booleans(sv, name);
        if sv
            .attrs
            .iter()
            .any(|(k, _)| k == "canHandleMultipleSetPerTimeInstant")
        {
            self.push(
                sv,
                name,
                "`canHandleMultipleSetPerTimeInstant` is legal but rejected by the rust-fmi importer"
                    .into(),
            );
        }
        let mut allowed = TYPE_ELEMENTS.to_vec();
        allowed.push("Annotations");
        // A type element first, then Annotations.
        let mut seen_annotations = false;
        for c in &sv.children {
            if c.name == "Annotations" {
                seen_annotations = true;
                self.push(
                    c,
                    name,
                    "<Annotations> inside a ScalarVariable is legal but rejected by the rust-fmi importer"
                        .into(),
                );
                self.tools(c, name);
                continue;
            }
            if !TYPE_ELEMENTS.contains(&c.name.as_str()) {
                self.push(c, name, "unknown element inside <ScalarVariable>".into());
                continue;
            }
            if seen_annotations {
                self.push(
                    c,
                    name,
                    "out of order: the type element must come before <Annotations>".into(),
                );
            }
            let attrs: &[&[&str]] = match c.name.as_str() {
                "Real" => &[REAL_TYPE_ATTRS, REAL_VAR_EXTRA],
                "Integer" | "Enumeration" => {
                    &[&["declaredType", "quantity", "min", "max", "start"]]
                }
                _ => &[&["declaredType", "start"]],
            };
            self.attrs(c, attrs, name);
            self.booleans(c, name);
            if !c.children.is_empty() {
                self.push(c, name, "must be empty".into());
            }
        }
    }
}

/// XML-level problems of a `modelDescription.xml` that [`check`](super::check) cannot see
/// because the typed description does not keep them: unknown elements and attributes (outside
/// `Annotations`/`VendorAnnotations`), schema element order, empty containers the schema forbids
/// (an empty `<InitialUnknowns/>`, `<Outputs/>`, `<LogCategories/>`, …), booleans written other
/// than `true`/`false`, and legal content that the rust-fmi importer rejects
/// (`canHandleMultipleSetPerTimeInstant`, `<Annotations>` inside a ScalarVariable).
///
/// One line per problem, each starting with `line N:`; an error only if the XML is malformed.
pub fn lint(xml: &str) -> Result<Vec<String>, ReadError> {
    let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
    let root = build_tree(xml, &XmlLimits::default())?;
    let mut l = Lint {
        lines: LineIndex::new(xml),
        out: Vec::new(),
    };
    if root.name == "fmiModelDescription" {
        l.root(&root);
    }
    Ok(l.out)
}

/// Everything at once, for a validation command: [`parse`](super::parse) (an error if the
/// description is unusable), then the problems of [`check`](super::check) and of [`lint`].
pub fn validate(xml: &str) -> Result<Vec<String>, ReadError> {
    let md = super::parse(xml)?;
    let mut problems = super::check(&md);
    problems.extend(lint(xml)?);
    Ok(problems)
}
