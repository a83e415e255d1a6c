//! From a model's variable table to its `modelDescription.xml`, GUID and HTML documentation.

use super::Model;
use super::dispatch::Dispatch;
use super::logger::LOG_CATEGORIES;
use super::variable::{Access, Variable};
use crate::model_description::write::{causality_str, format_real, variability_str};
use crate::model_description::{
    Causality, CoSimulation, DefaultExperiment, Initial, LogCategory, ModelDescription,
    ModelStructure, ScalarVariable, Unknown, VariableType,
};
use std::collections::{BTreeSet, HashMap};
use std::ffi::CString;

/// Model metadata that is not part of the variable table.
#[derive(Debug, Clone, Default)]
pub struct ModelInfo {
    /// `modelName`.
    pub model_name: &'static str,
    /// `description` (owned: a generic model composes it from its parameters' names).
    pub description: std::borrow::Cow<'static, str>,
    /// `author`.
    pub author: &'static str,
    /// `version` of the model.
    pub version: &'static str,
    /// `DefaultExperiment`.
    pub default_experiment: Option<DefaultExperiment>,
}

/// Everything the runtime derives once from a model's table: the table itself, the description,
/// its XML and GUID, and the HTML documentation.
pub struct ModelMeta<M> {
    /// The variable table (value reference = index).
    pub variables: Vec<Variable<M>>,
    /// Dense get/set tables derived from `variables`, for the hot calls.
    pub dispatch: Dispatch<M>,
    /// The model description built from the table.
    pub description: ModelDescription,
    /// `modelDescription.xml` as a C string (exported for packaging).
    pub xml: CString,
    /// `documentation/index.html` as a C string (exported for packaging).
    pub html: CString,
}

impl<M: Model> ModelMeta<M> {
    /// Build the metadata. Panics (at packaging/test time, caught by the panic guard at run
    /// time) if the table is inconsistent: duplicate names, a dependency on a non-input.
    pub fn build() -> Self {
        let variables = M::variables();
        let description = describe::<M>(&variables);
        let xml = crate::model_description::to_xml(&description);
        let html = documentation_html(&description);
        ModelMeta {
            dispatch: Dispatch::build(&variables),
            variables,
            xml: CString::new(xml).expect("XML has no NUL"),
            html: CString::new(html).expect("HTML has no NUL"),
            description,
        }
    }

    /// The GUID (instantiation token).
    pub fn guid(&self) -> &str {
        &self.description.guid
    }
}

/// Build the model description of `M` from its table; the GUID is a name-based UUID of the
/// description itself, so it is stable across builds and changes whenever the interface does.
pub fn describe<M: Model>(variables: &[Variable<M>]) -> ModelDescription {
    let info = M::info();
    let defaults = M::new(None);
    let mut seen = HashMap::new();
    for (i, v) in variables.iter().enumerate() {
        if let Some(prev) = seen.insert(v.name.as_ref(), i) {
            panic!(
                "variable table of {}: name {:?} used twice (indices {} and {})",
                M::MODEL_IDENTIFIER,
                v.name,
                prev + 1,
                i + 1
            );
        }
    }
    let index_of = |name: &str| seen.get(name).map(|i| i + 1);

    let mut units = BTreeSet::new();
    let model_variables: Vec<ScalarVariable> = variables
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let start = v.has_start();
            let kind = match &v.access {
                Access::Real(get, _) => {
                    if let Some(u) = &v.unit {
                        units.insert(u.to_string());
                    }
                    VariableType::Real {
                        start: start.then(|| get(&defaults)),
                        unit: v.unit.as_ref().map(|u| u.to_string()),
                        declared_type: None,
                        min: None,
                        max: None,
                        nominal: None,
                        derivative: None,
                    }
                }
                Access::Integer(get, _) => VariableType::Integer {
                    start: start.then(|| get(&defaults)),
                    declared_type: None,
                    min: None,
                    max: None,
                },
                Access::Boolean(get, _) => VariableType::Boolean {
                    start: start.then(|| get(&defaults)),
                    declared_type: None,
                },
                Access::String(get, _) => VariableType::String {
                    start: start.then(|| get(&defaults)),
                    declared_type: None,
                },
            };
            ScalarVariable {
                name: v.name.to_string(),
                value_reference: i as u32,
                description: (!v.description.is_empty()).then(|| v.description.to_string()),
                causality: v.causality,
                variability: v.variability,
                initial: v.initial,
                kind,
            }
        })
        .collect();

    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    for (i, v) in variables.iter().enumerate() {
        let dependencies = v.depends_on.as_ref().map(|names| {
            names
                .iter()
                .map(|n| {
                    let j = index_of(n).unwrap_or_else(|| {
                        panic!(
                            "{}: {} depends on unknown variable {n:?}",
                            M::MODEL_IDENTIFIER,
                            v.name
                        )
                    });
                    assert_eq!(
                        variables[j - 1].causality,
                        Causality::Input,
                        "{}: {} depends on {n:?}, which is not an input",
                        M::MODEL_IDENTIFIER,
                        v.name
                    );
                    j
                })
                .collect::<Vec<_>>()
        });
        if v.causality == Causality::Output {
            outputs.push(Unknown {
                index: i + 1,
                dependencies: dependencies.clone(),
                dependencies_kind: None,
            });
        }
        let calculated = matches!(
            v.effective_initial(),
            Some(Initial::Approx | Initial::Calculated)
        );
        if (v.causality == Causality::Output && calculated)
            || v.causality == Causality::CalculatedParameter
        {
            // Initial unknowns may depend on parameters too, which the table does not declare:
            // leave the attribute out ("may depend on all knowns"), which is always correct.
            initial_unknowns.push(Unknown {
                index: i + 1,
                dependencies: None,
                dependencies_kind: None,
            });
        }
    }

    let mut md = ModelDescription {
        fmi_version: "2.0".into(),
        model_name: info.model_name.into(),
        guid: String::new(),
        description: (!info.description.is_empty()).then(|| info.description.to_string()),
        author: (!info.author.is_empty()).then(|| info.author.into()),
        version: (!info.version.is_empty()).then(|| info.version.into()),
        copyright: None,
        license: None,
        generation_tool: Some(format!("fmi2 (Rust) {}", env!("CARGO_PKG_VERSION"))),
        generation_date_and_time: None,
        variable_naming_convention: Some("structured".into()),
        number_of_event_indicators: Some(0),
        co_simulation: Some(CoSimulation {
            model_identifier: M::MODEL_IDENTIFIER.into(),
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: true,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: false,
        }),
        model_exchange_identifier: None,
        units: units.into_iter().collect(),
        log_categories: LOG_CATEGORIES
            .iter()
            .map(|(n, d)| LogCategory {
                name: (*n).into(),
                description: Some((*d).into()),
            })
            .collect(),
        default_experiment: info.default_experiment.clone(),
        model_variables,
        model_structure: ModelStructure {
            outputs,
            derivatives: Vec::new(),
            initial_unknowns,
        },
    };
    let token = crate::model_description::to_xml(&md);
    let uuid = uuid::Uuid::new_v5(&uuid::Uuid::NAMESPACE_OID, token.as_bytes());
    md.guid = format!("{{{uuid}}}");
    md
}

fn escape(s: &str) -> String {
    quick_xml::escape::escape(s).into_owned()
}

/// `documentation/index.html`: the model, its capabilities and a table of every variable.
pub fn documentation_html(md: &ModelDescription) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!("<title>{}</title>\n", escape(&md.model_name)));
    h.push_str(
        "<style>body{font-family:sans-serif;max-width:70em;margin:2em auto}\
         table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.2em .5em;\
         text-align:left}th{background:#eee}</style>\n</head>\n<body>\n",
    );
    h.push_str(&format!("<h1>{}</h1>\n", escape(&md.model_name)));
    if let Some(d) = &md.description {
        h.push_str(&format!("<p>{}</p>\n", escape(d)));
    }
    h.push_str(&format!(
        "<p>FMI {} co-simulation FMU, GUID <code>{}</code>, generated by {}.</p>\n",
        escape(&md.fmi_version),
        escape(&md.guid),
        escape(md.generation_tool.as_deref().unwrap_or("?"))
    ));
    if let Some(cs) = &md.co_simulation {
        h.push_str(&format!(
            "<p>Model identifier <code>{}</code>. Variable communication step size: {}. \
             Get/set FMU state: {}. Serialize FMU state: {}. Several instances per process: {}.</p>\n",
            escape(&cs.model_identifier),
            cs.can_handle_variable_communication_step_size,
            cs.can_get_and_set_fmu_state,
            cs.can_serialize_fmu_state,
            !cs.can_be_instantiated_only_once_per_process
        ));
    }
    h.push_str(
        "<h2>Variables</h2>\n<table>\n<tr><th>name</th><th>value reference</th><th>type</th>\
                <th>causality</th><th>variability</th><th>start</th><th>unit</th>\
                <th>description</th></tr>\n",
    );
    for v in &md.model_variables {
        let (ty, start, unit) = match &v.kind {
            VariableType::Real { start, unit, .. } => (
                "Real",
                start.map(format_real).unwrap_or_default(),
                unit.clone().unwrap_or_default(),
            ),
            VariableType::Integer { start, .. } | VariableType::Enumeration { start, .. } => (
                "Integer",
                start.map(|s| s.to_string()).unwrap_or_default(),
                String::new(),
            ),
            VariableType::Boolean { start, .. } => (
                "Boolean",
                start.map(|s| s.to_string()).unwrap_or_default(),
                String::new(),
            ),
            VariableType::String { start, .. } => (
                "String",
                start
                    .clone()
                    .map(|s| format!("\"{s}\""))
                    .unwrap_or_default(),
                String::new(),
            ),
        };
        h.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td></tr>\n",
            escape(&v.name),
            v.value_reference,
            ty,
            causality_str(v.causality),
            variability_str(v.variability),
            escape(&start),
            escape(&unit),
            escape(v.description.as_deref().unwrap_or(""))
        ));
    }
    h.push_str("</table>\n");
    let direct: Vec<String> = md
        .model_structure
        .outputs
        .iter()
        .map(|u| {
            let name = &md.model_variables[u.index - 1].name;
            match &u.dependencies {
                None => format!(
                    "<li><code>{}</code>: may depend on all inputs</li>",
                    escape(name)
                ),
                Some(d) if d.is_empty() => {
                    format!(
                        "<li><code>{}</code>: no direct feedthrough</li>",
                        escape(name)
                    )
                }
                Some(d) => format!(
                    "<li><code>{}</code>: depends directly on {}</li>",
                    escape(name),
                    d.iter()
                        .map(|i| format!(
                            "<code>{}</code>",
                            escape(&md.model_variables[i - 1].name)
                        ))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
        })
        .collect();
    h.push_str("<h2>Output dependencies</h2>\n<ul>\n");
    h.push_str(&direct.join("\n"));
    h.push_str("\n</ul>\n</body>\n</html>\n");
    h
}
