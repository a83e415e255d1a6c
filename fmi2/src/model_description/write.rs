//! Writing `modelDescription.xml` with quick-xml.
//!
//! The element and attribute order follows the FMI 2.0 schema (checked by fmpy and
//! fmu-manipulation-toolbox): CoSimulation, UnitDefinitions, LogCategories, DefaultExperiment,
//! ModelVariables, ModelStructure (Outputs, Derivatives, InitialUnknowns). Empty containers that
//! the schema forbids (an empty `<InitialUnknowns/>`) are left out.

use super::{
    Causality, CoSimulation, Initial, ModelDescription, Unknown, Variability, VariableType,
};
use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};

/// Format a real number so that parsing it gives back the same `f64` (shortest round trip).
pub fn format_real(v: f64) -> String {
    let a = v.abs();
    if v != 0.0 && !(1e-4..1e15).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn bool_str(b: bool) -> &'static str {
    if b { "true" } else { "false" }
}

/// The schema spelling of a causality.
pub fn causality_str(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

/// The schema spelling of a variability.
pub fn variability_str(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// The schema spelling of an initial attribute.
pub fn initial_str(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Approx => "approx",
        Initial::Calculated => "calculated",
    }
}

struct Out {
    w: Writer<Vec<u8>>,
}

impl Out {
    fn start(&mut self, name: &str, attrs: &[(&str, String)], empty: bool) {
        let mut e = BytesStart::new(name);
        for (k, v) in attrs {
            e.push_attribute((*k, v.as_str()));
        }
        let ev = if empty {
            Event::Empty(e)
        } else {
            Event::Start(e)
        };
        self.w
            .write_event(ev)
            .expect("writing to a Vec cannot fail");
    }
    fn end(&mut self, name: &str) {
        self.w
            .write_event(Event::End(BytesEnd::new(name)))
            .expect("writing to a Vec cannot fail");
    }
}

fn push_opt(attrs: &mut Vec<(&'static str, String)>, key: &'static str, v: &Option<String>) {
    if let Some(v) = v {
        attrs.push((key, v.clone()));
    }
}

/// Serialize a model description to `modelDescription.xml` text (UTF-8, indented).
pub fn to_xml(md: &ModelDescription) -> String {
    let mut o = Out {
        w: Writer::new_with_indent(Vec::new(), b' ', 2),
    };
    o.w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .expect("writing to a Vec cannot fail");

    let mut root: Vec<(&str, String)> = vec![
        ("fmiVersion", md.fmi_version.clone()),
        ("modelName", md.model_name.clone()),
        ("guid", md.guid.clone()),
    ];
    push_opt(&mut root, "description", &md.description);
    push_opt(&mut root, "author", &md.author);
    push_opt(&mut root, "version", &md.version);
    push_opt(&mut root, "copyright", &md.copyright);
    push_opt(&mut root, "license", &md.license);
    push_opt(&mut root, "generationTool", &md.generation_tool);
    push_opt(
        &mut root,
        "generationDateAndTime",
        &md.generation_date_and_time,
    );
    push_opt(
        &mut root,
        "variableNamingConvention",
        &md.variable_naming_convention,
    );
    if let Some(n) = md.number_of_event_indicators {
        root.push(("numberOfEventIndicators", n.to_string()));
    }
    o.start("fmiModelDescription", &root, false);

    if let Some(cs) = &md.co_simulation {
        write_co_simulation(&mut o, cs);
    }
    if !md.units.is_empty() {
        o.start("UnitDefinitions", &[], false);
        for u in &md.units {
            o.start("Unit", &[("name", u.clone())], true);
        }
        o.end("UnitDefinitions");
    }
    if !md.log_categories.is_empty() {
        o.start("LogCategories", &[], false);
        for c in &md.log_categories {
            let mut a = vec![("name", c.name.clone())];
            push_opt(&mut a, "description", &c.description);
            o.start("Category", &a, true);
        }
        o.end("LogCategories");
    }
    if let Some(de) = &md.default_experiment {
        let mut a = Vec::new();
        for (k, v) in [
            ("startTime", de.start_time),
            ("stopTime", de.stop_time),
            ("tolerance", de.tolerance),
            ("stepSize", de.step_size),
        ] {
            if let Some(v) = v {
                a.push((k, format_real(v)));
            }
        }
        o.start("DefaultExperiment", &a, true);
    }

    o.start("ModelVariables", &[], false);
    for (i, v) in md.model_variables.iter().enumerate() {
        o.w.write_event(Event::Comment(quick_xml::events::BytesText::new(&format!(
            " index {} ",
            i + 1
        ))))
        .expect("writing to a Vec cannot fail");
        let mut a = vec![
            ("name", v.name.clone()),
            ("valueReference", v.value_reference.to_string()),
        ];
        push_opt(&mut a, "description", &v.description);
        a.push(("causality", causality_str(v.causality).to_string()));
        a.push(("variability", variability_str(v.variability).to_string()));
        if let Some(init) = v.initial {
            a.push(("initial", initial_str(init).to_string()));
        }
        o.start("ScalarVariable", &a, false);
        write_type(&mut o, &v.kind);
        o.end("ScalarVariable");
    }
    o.end("ModelVariables");

    o.start("ModelStructure", &[], false);
    write_unknowns(&mut o, "Outputs", &md.model_structure.outputs);
    write_unknowns(&mut o, "Derivatives", &md.model_structure.derivatives);
    write_unknowns(
        &mut o,
        "InitialUnknowns",
        &md.model_structure.initial_unknowns,
    );
    o.end("ModelStructure");

    o.end("fmiModelDescription");
    let mut s = String::from_utf8(o.w.into_inner()).expect("quick-xml writes UTF-8");
    s.push('\n');
    s
}

fn write_co_simulation(o: &mut Out, cs: &CoSimulation) {
    let a = vec![
        ("modelIdentifier", cs.model_identifier.clone()),
        (
            "needsExecutionTool",
            bool_str(cs.needs_execution_tool).into(),
        ),
        (
            "canHandleVariableCommunicationStepSize",
            bool_str(cs.can_handle_variable_communication_step_size).into(),
        ),
        (
            "canInterpolateInputs",
            bool_str(cs.can_interpolate_inputs).into(),
        ),
        (
            "maxOutputDerivativeOrder",
            cs.max_output_derivative_order.to_string(),
        ),
        (
            "canRunAsynchronuously",
            bool_str(cs.can_run_asynchronuously).into(),
        ),
        (
            "canBeInstantiatedOnlyOncePerProcess",
            bool_str(cs.can_be_instantiated_only_once_per_process).into(),
        ),
        (
            "canNotUseMemoryManagementFunctions",
            bool_str(cs.can_not_use_memory_management_functions).into(),
        ),
        (
            "canGetAndSetFMUstate",
            bool_str(cs.can_get_and_set_fmu_state).into(),
        ),
        (
            "canSerializeFMUstate",
            bool_str(cs.can_serialize_fmu_state).into(),
        ),
        (
            "providesDirectionalDerivative",
            bool_str(cs.provides_directional_derivative).into(),
        ),
    ];
    o.start("CoSimulation", &a, true);
}

fn write_type(o: &mut Out, kind: &VariableType) {
    match kind {
        VariableType::Real {
            start,
            unit,
            declared_type,
            min,
            max,
            nominal,
            derivative,
        } => {
            let mut a = Vec::new();
            push_opt(&mut a, "declaredType", declared_type);
            push_opt(&mut a, "unit", unit);
            for (k, v) in [("min", min), ("max", max), ("nominal", nominal)] {
                if let Some(v) = v {
                    a.push((k, format_real(*v)));
                }
            }
            if let Some(d) = derivative {
                a.push(("derivative", d.to_string()));
            }
            if let Some(s) = start {
                a.push(("start", format_real(*s)));
            }
            o.start("Real", &a, true);
        }
        VariableType::Integer {
            start,
            declared_type,
            min,
            max,
        } => {
            let mut a = Vec::new();
            push_opt(&mut a, "declaredType", declared_type);
            for (k, v) in [("min", min), ("max", max), ("start", start)] {
                if let Some(v) = v {
                    a.push((k, v.to_string()));
                }
            }
            o.start("Integer", &a, true);
        }
        VariableType::Boolean {
            start,
            declared_type,
        } => {
            let mut a = Vec::new();
            push_opt(&mut a, "declaredType", declared_type);
            if let Some(s) = start {
                a.push(("start", bool_str(*s).to_string()));
            }
            o.start("Boolean", &a, true);
        }
        VariableType::String {
            start,
            declared_type,
        } => {
            let mut a = Vec::new();
            push_opt(&mut a, "declaredType", declared_type);
            push_opt(&mut a, "start", start);
            o.start("String", &a, true);
        }
        VariableType::Enumeration {
            start,
            declared_type,
        } => {
            let mut a = Vec::new();
            push_opt(&mut a, "declaredType", declared_type);
            if let Some(s) = start {
                a.push(("start", s.to_string()));
            }
            o.start("Enumeration", &a, true);
        }
    }
}

fn write_unknowns(o: &mut Out, element: &str, unknowns: &[Unknown]) {
    if unknowns.is_empty() {
        return;
    }
    o.start(element, &[], false);
    for u in unknowns {
        let mut a = vec![("index", u.index.to_string())];
        if let Some(deps) = &u.dependencies {
            let list: Vec<String> = deps.iter().map(|d| d.to_string()).collect();
            a.push(("dependencies", list.join(" ")));
        }
        if let Some(kinds) = &u.dependencies_kind {
            a.push(("dependenciesKind", kinds.join(" ")));
        }
        o.start("Unknown", &a, true);
    }
    o.end(element);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_round_trip_through_their_text() {
        for v in [
            0.0215,
            1e-9,
            1e-6,
            9.81,
            -0.0027,
            1e20,
            0.1 + 0.2,
            f64::MIN_POSITIVE,
        ] {
            let s = format_real(v);
            assert_eq!(s.parse::<f64>().unwrap(), v, "{s}");
        }
        assert_eq!(format_real(1e-9), "1e-9");
        assert_eq!(format_real(0.001), "0.001");
    }
}
