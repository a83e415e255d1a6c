//! Reading modelDescription.xml: the typed result, the defaults, tolerance of legal content,
//! errors with their positions, and `check`.

use fmi2::model_description::read::{
    ReadErrorKind, check, effective_initial, lint, parse, validate,
};
use fmi2::model_description::{Causality, Initial, Variability, VariableType};

fn data(name: &str) -> String {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A description with one `ScalarVariable` (whatever `var` is) and nothing else.
fn with_variables(vars: &str, structure: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g">
  <CoSimulation modelIdentifier="M"/>
  <ModelVariables>
{vars}
  </ModelVariables>
  <ModelStructure>{structure}</ModelStructure>
</fmiModelDescription>"#
    )
}

#[test]
fn full_description_reads_every_attribute() {
    let md = parse(&data("md_full.xml")).unwrap();
    assert_eq!(md.fmi_version, "2.0");
    assert_eq!(md.model_name, "Full & <Complete>");
    assert_eq!(md.guid, "{8c4e810f-3df3-4a00-8276-176fa3c9f000}");
    assert_eq!(md.description.as_deref(), Some("A \"test\" model \u{263A}"));
    assert_eq!(md.author.as_deref(), Some("Someone"));
    assert_eq!(md.version.as_deref(), Some("1.2"));
    assert_eq!(md.copyright.as_deref(), Some("(c) nobody"));
    assert_eq!(md.license.as_deref(), Some("MIT"));
    assert_eq!(md.generation_tool.as_deref(), Some("by hand"));
    assert_eq!(
        md.generation_date_and_time.as_deref(),
        Some("2024-01-01T00:00:00Z")
    );
    assert_eq!(md.variable_naming_convention.as_deref(), Some("structured"));
    assert_eq!(md.number_of_event_indicators, Some(0));
    assert_eq!(md.model_exchange_identifier, None);

    let cs = md.co_simulation.as_ref().unwrap();
    assert_eq!(cs.model_identifier, "FullModel");
    assert!(!cs.needs_execution_tool);
    assert!(cs.can_handle_variable_communication_step_size);
    assert!(cs.can_interpolate_inputs, "xs:boolean 1 is true");
    assert_eq!(cs.max_output_derivative_order, 2);
    assert!(!cs.can_run_asynchronuously);
    assert!(!cs.can_be_instantiated_only_once_per_process);
    assert!(cs.can_not_use_memory_management_functions);
    assert!(cs.can_get_and_set_fmu_state);
    assert!(cs.can_serialize_fmu_state);
    assert!(!cs.provides_directional_derivative);

    assert_eq!(md.units, ["rad", "V"]);
    assert_eq!(md.log_categories.len(), 2);
    assert_eq!(md.log_categories[0].name, "logStatusError");
    assert_eq!(md.log_categories[0].description.as_deref(), Some("errors"));
    assert_eq!(md.log_categories[1].description, None);
    let de = md.default_experiment.as_ref().unwrap();
    assert_eq!(de.start_time, Some(0.0));
    assert_eq!(de.stop_time, Some(25.0));
    assert_eq!(de.tolerance, Some(1e-6));
    assert_eq!(de.step_size, Some(0.001));

    let v = &md.model_variables;
    assert_eq!(v.len(), 11);
    assert_eq!(v[0].causality, Causality::Independent);
    let u = md.variable("u").unwrap();
    assert_eq!(u.value_reference, 1);
    assert_eq!(u.description.as_deref(), Some("input & more"));
    assert_eq!(u.causality, Causality::Input);
    assert_eq!(u.variability, Variability::Continuous);
    assert_eq!(u.initial, None);
    assert_eq!(
        u.kind,
        VariableType::Real {
            start: Some(0.5),
            unit: Some("V".into()),
            declared_type: None,
            min: Some(-50.0),
            max: Some(50.0),
            nominal: Some(10.0),
            derivative: None,
        }
    );
    let x = md.variable("x").unwrap();
    assert_eq!(x.initial, Some(Initial::Exact));
    match &x.kind {
        VariableType::Real {
            start,
            declared_type,
            ..
        } => {
            assert_eq!(*start, Some(f64::NEG_INFINITY));
            assert_eq!(declared_type.as_deref(), Some("Angle"));
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        md.variable("der(x)").unwrap().kind,
        VariableType::Real {
            derivative: Some(3),
            ..
        }
    ));
    assert_eq!(
        md.variable("n").unwrap().kind,
        VariableType::Integer {
            start: Some(42),
            declared_type: None,
            min: Some(-7),
            max: Some(100)
        }
    );
    let flag = md.variable("flag").unwrap();
    assert_eq!(flag.variability, Variability::Tunable);
    assert_eq!(
        flag.kind,
        VariableType::Boolean {
            start: Some(true),
            declared_type: None
        }
    );
    assert_eq!(
        md.variable("label").unwrap().kind,
        VariableType::String {
            start: Some("a <b> & \"c\"".into()),
            declared_type: None
        }
    );
    assert_eq!(
        md.variable("mode").unwrap().kind,
        VariableType::Enumeration {
            start: Some(1),
            declared_type: Some("Mode".into())
        }
    );
    let count = md.variable("count").unwrap();
    assert_eq!(count.variability, Variability::Discrete);
    assert_eq!(md.index_of("count"), Some(10));

    // Dependencies: empty, absent, list with kinds.
    let ms = &md.model_structure;
    assert_eq!(ms.outputs.len(), 3);
    assert_eq!(ms.outputs[0].index, 3);
    assert_eq!(ms.outputs[0].dependencies, Some(vec![]));
    assert_eq!(ms.outputs[1].dependencies, None);
    assert_eq!(ms.outputs[1].dependencies_kind, None);
    assert_eq!(ms.outputs[2].dependencies, Some(vec![2, 3]));
    assert_eq!(
        ms.outputs[2].dependencies_kind,
        Some(vec!["dependent".to_string(), "fixed".to_string()])
    );
    assert_eq!(ms.derivatives[0].dependencies, Some(vec![2, 3]));
    assert_eq!(ms.initial_unknowns.len(), 4);
    assert_eq!(ms.initial_unknowns[2].dependencies, Some(vec![]));

    assert_eq!(check(&md), Vec::<String>::new());
}

#[test]
fn defaults_follow_the_standard() {
    let xml = with_variables(
        r#"<ScalarVariable name="a" valueReference="0"><Real/></ScalarVariable>
           <ScalarVariable name="b" valueReference="0"><Integer/></ScalarVariable>
           <ScalarVariable name="c" valueReference="0"><Boolean/></ScalarVariable>
           <ScalarVariable name="d" valueReference="0"><String/></ScalarVariable>"#,
        "",
    );
    let md = parse(&xml).unwrap();
    let cs = md.co_simulation.as_ref().unwrap();
    assert_eq!(cs.max_output_derivative_order, 0);
    assert!(!cs.can_handle_variable_communication_step_size);
    assert!(!cs.can_get_and_set_fmu_state);
    assert!(!cs.needs_execution_tool);
    for v in &md.model_variables {
        assert_eq!(v.causality, Causality::Local, "{}", v.name);
        assert_eq!(v.initial, None);
        assert!(!v.kind.has_start());
        assert_eq!(effective_initial(v), Some(Initial::Calculated));
    }
    assert_eq!(md.model_variables[0].variability, Variability::Continuous);
    for v in &md.model_variables[1..] {
        assert_eq!(v.variability, Variability::Discrete, "{}", v.name);
    }
    assert_eq!(md.description, None);
    assert_eq!(md.default_experiment, None);
    assert!(md.model_structure.outputs.is_empty());
}

#[test]
fn minimal_description_is_clean() {
    let md = parse(&data("md_minimal.xml")).unwrap();
    assert_eq!(md.model_variables.len(), 3);
    assert_eq!(
        md.model_structure.initial_unknowns[0].dependencies,
        Some(vec![1, 3])
    );
    assert_eq!(check(&md), Vec::<String>::new());
}

#[test]
fn tolerates_bom_doctype_pi_and_whitespace_in_numbers() {
    let xml = format!(
        "\u{feff}<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<!DOCTYPE fmiModelDescription>\n<?tool hint?>\n{}",
        with_variables(
            r#"<ScalarVariable name="a" valueReference=" 7 " causality="parameter" variability="fixed"><Real start=" 1.5e3 "/></ScalarVariable>"#,
            ""
        )
        .split_once("?>")
        .unwrap()
        .1
    );
    let md = parse(&xml).unwrap();
    assert_eq!(md.model_variables[0].value_reference, 7);
    assert!(matches!(
        md.model_variables[0].kind,
        VariableType::Real {
            start: Some(1500.0),
            ..
        }
    ));
}

#[test]
fn malformed_xml_reports_position() {
    let xml = "<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"M\" guid=\"g\">\n  <ModelVariables>\n  </ModelVariable>\n</fmiModelDescription>";
    let err = parse(xml).unwrap_err();
    assert!(matches!(err.kind(), ReadErrorKind::Xml(_)), "{err:?}");
    let pos = err.position().unwrap();
    assert_eq!(pos.line, 4, "{err}");
    let msg = err.to_string();
    assert!(msg.contains("line 4"), "{msg}");

    let err = parse(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"M\" guid=\"g\">\n<ModelVariables>",
    )
    .unwrap_err();
    assert!(err.to_string().contains("never closed"), "{err}");

    let err = parse("").unwrap_err();
    assert!(matches!(err.kind(), ReadErrorKind::Xml(_)));

    let err = parse(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"M\" modelName=\"N\" guid=\"g\"/>",
    )
    .unwrap_err();
    assert!(matches!(err.kind(), ReadErrorKind::Xml(_)), "{err:?}");
    assert_eq!(err.position().unwrap().line, 1);

    let err = parse("<other/>").unwrap_err();
    assert!(err.to_string().contains("fmiModelDescription"), "{err}");
}

#[test]
fn missing_value_reference_names_variable_and_attribute() {
    let xml = with_variables(
        r#"    <ScalarVariable name="ok" valueReference="0"><Real/></ScalarVariable>
    <ScalarVariable name="x" causality="output"><Real/></ScalarVariable>"#,
        "",
    );
    let err = parse(&xml).unwrap_err();
    assert_eq!(*err.kind(), ReadErrorKind::MissingAttribute);
    assert_eq!(err.attribute(), Some("valueReference"));
    assert_eq!(err.variable(), Some("x"));
    assert_eq!(err.element(), Some("ScalarVariable"));
    let pos = err.position().unwrap();
    assert_eq!((pos.line, pos.column), (6, 5));
    assert_eq!(&xml[pos.byte..pos.byte + 15], "<ScalarVariable");
    let msg = err.to_string();
    for part in ["valueReference", "\"x\"", "line 6", "ScalarVariable"] {
        assert!(msg.contains(part), "{msg} lacks {part}");
    }
}

#[test]
fn missing_required_attributes() {
    let err = parse(r#"<fmiModelDescription fmiVersion="2.0" guid="g"/>"#).unwrap_err();
    assert_eq!(err.attribute(), Some("modelName"));
    let err = parse(r#"<fmiModelDescription modelName="M" guid="g"/>"#).unwrap_err();
    assert_eq!(err.attribute(), Some("fmiVersion"));
    let err = parse(
        r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><CoSimulation/></fmiModelDescription>"#,
    )
    .unwrap_err();
    assert_eq!(err.attribute(), Some("modelIdentifier"));
    assert_eq!(err.element(), Some("CoSimulation"));
    let err = parse(&with_variables(
        r#"<ScalarVariable valueReference="0"><Real/></ScalarVariable>"#,
        "",
    ))
    .unwrap_err();
    assert_eq!(err.attribute(), Some("name"));
    let err = parse(&with_variables(
        r#"<ScalarVariable name="a" valueReference="0"><Real/></ScalarVariable>"#,
        "<Outputs><Unknown/></Outputs>",
    ))
    .unwrap_err();
    assert_eq!(err.attribute(), Some("index"));
    assert_eq!(err.element(), Some("Unknown"));
}

#[test]
fn scalar_variable_without_type_element() {
    let err = parse(&with_variables(
        r#"<ScalarVariable name="v" valueReference="0"><Annotations/></ScalarVariable>"#,
        "",
    ))
    .unwrap_err();
    assert!(matches!(err.kind(), ReadErrorKind::MissingElement(_)));
    assert_eq!(err.variable(), Some("v"));
    assert!(err.to_string().contains("Real"), "{err}");

    let err = parse(&with_variables(
        r#"<ScalarVariable name="v" valueReference="0"><Real/><Integer/></ScalarVariable>"#,
        "",
    ))
    .unwrap_err();
    assert_eq!(
        *err.kind(),
        ReadErrorKind::UnexpectedElement("Integer".into())
    );
}

#[test]
fn invalid_values() {
    let cases = [
        (r#"<Real start="abc"/>"#, "start", "abc"),
        (r#"<Real start=""/>"#, "start", ""),
        (r#"<Real min="1,5"/>"#, "min", "1,5"),
        (r#"<Integer start="1.5"/>"#, "start", "1.5"),
        (r#"<Integer start="4294967296"/>"#, "start", "4294967296"),
        (r#"<Boolean start="yes"/>"#, "start", "yes"),
        (r#"<Enumeration declaredType="E" start="x"/>"#, "start", "x"),
        (r#"<Real derivative="-1"/>"#, "derivative", "-1"),
    ];
    for (ty, attr, value) in cases {
        let err = parse(&with_variables(
            &format!(r#"<ScalarVariable name="v" valueReference="0">{ty}</ScalarVariable>"#),
            "",
        ))
        .unwrap_err();
        match err.kind() {
            ReadErrorKind::InvalidValue { value: v, .. } => assert_eq!(v, value, "{ty}"),
            other => panic!("{ty}: {other:?}"),
        }
        assert_eq!(err.attribute(), Some(attr), "{ty}");
        assert_eq!(err.variable(), Some("v"), "{ty}");
        assert!(err.to_string().contains(attr), "{err}");
    }
    for (attrs, attr) in [
        (r#"valueReference="-1""#, "valueReference"),
        (r#"valueReference="0" causality="inptu""#, "causality"),
        (r#"valueReference="0" variability="often""#, "variability"),
        (r#"valueReference="0" initial="maybe""#, "initial"),
        (
            r#"valueReference="0" description="a &bogus; b""#,
            "description",
        ),
    ] {
        let err = parse(&with_variables(
            &format!(r#"<ScalarVariable name="v" {attrs}><Real/></ScalarVariable>"#),
            "",
        ))
        .unwrap_err();
        assert_eq!(err.attribute(), Some(attr), "{attrs}: {err}");
    }
    let err = parse(
        r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><CoSimulation modelIdentifier="M" canGetAndSetFMUstate="True"/></fmiModelDescription>"#,
    )
    .unwrap_err();
    assert_eq!(err.attribute(), Some("canGetAndSetFMUstate"));
}

#[test]
fn duplicate_variable_name() {
    let xml = with_variables(
        r#"<ScalarVariable name="a" valueReference="0"><Real/></ScalarVariable>
<ScalarVariable name="b" valueReference="1"><Real/></ScalarVariable>
<ScalarVariable name="a" valueReference="2"><Real/></ScalarVariable>"#,
        "",
    );
    let err = parse(&xml).unwrap_err();
    assert_eq!(
        *err.kind(),
        ReadErrorKind::DuplicateName {
            first_index: 1,
            second_index: 3
        }
    );
    assert_eq!(err.variable(), Some("a"));
    assert!(err.to_string().contains("duplicate"), "{err}");
}

#[test]
fn indices_out_of_range() {
    let vars = r#"<ScalarVariable name="a" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
<ScalarVariable name="b" valueReference="1" causality="output"><Real/></ScalarVariable>"#;
    for (structure, attr, index) in [
        (r#"<Outputs><Unknown index="3"/></Outputs>"#, "index", 3),
        (r#"<Outputs><Unknown index="0"/></Outputs>"#, "index", 0),
        (
            r#"<Outputs><Unknown index="2" dependencies="1 5"/></Outputs>"#,
            "dependencies",
            5,
        ),
        (
            r#"<InitialUnknowns><Unknown index="2" dependencies="0"/></InitialUnknowns>"#,
            "dependencies",
            0,
        ),
    ] {
        let err = parse(&with_variables(vars, structure)).unwrap_err();
        assert_eq!(
            *err.kind(),
            ReadErrorKind::IndexOutOfRange { index, count: 2 },
            "{structure}"
        );
        assert_eq!(err.attribute(), Some(attr));
        assert!(err.to_string().contains("out of range"), "{err}");
    }
    let err = parse(&with_variables(
        vars,
        r#"<Outputs><Unknown index="2" dependencies="1 x"/></Outputs>"#,
    ))
    .unwrap_err();
    assert!(matches!(err.kind(), ReadErrorKind::InvalidValue { .. }));
    let err = parse(&with_variables(
        r#"<ScalarVariable name="a" valueReference="0"><Real derivative="2"/></ScalarVariable>"#,
        "",
    ))
    .unwrap_err();
    assert_eq!(
        *err.kind(),
        ReadErrorKind::IndexOutOfRange { index: 2, count: 1 }
    );
    assert_eq!(err.variable(), Some("a"));
}

#[test]
fn dependencies_absent_empty_and_listed() {
    let md = parse(&with_variables(
        r#"<ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
<ScalarVariable name="y1" valueReference="1" causality="output"><Real/></ScalarVariable>
<ScalarVariable name="y2" valueReference="2" causality="output"><Real/></ScalarVariable>
<ScalarVariable name="y3" valueReference="3" causality="output"><Real/></ScalarVariable>"#,
        r#"<Outputs>
  <Unknown index="2"/>
  <Unknown index="3" dependencies=""/>
  <Unknown index="4" dependencies="1" dependenciesKind="dependent"/>
</Outputs>"#,
    ))
    .unwrap();
    let o = &md.model_structure.outputs;
    assert_eq!(o[0].dependencies, None);
    assert_eq!(o[1].dependencies, Some(vec![]));
    assert_eq!(o[2].dependencies, Some(vec![1]));
    assert_eq!(o[2].dependencies_kind, Some(vec!["dependent".to_string()]));
    assert!(md.model_structure.derivatives.is_empty());
    assert!(md.model_structure.initial_unknowns.is_empty());
}

#[test]
fn annotations_and_vendor_elements_everywhere_legal() {
    let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g">
  <CoSimulation modelIdentifier="M" canHandleVariableCommunicationStepSize="true"/>
  <VendorAnnotations><Tool name="T"><x><![CDATA[<<>>]]></x></Tool></VendorAnnotations>
  <ModelVariables>
    <vendor:Thing xmlns:vendor="urn:v" a="1"/>
    <ScalarVariable name="a" valueReference="0" causality="input" canHandleMultipleSetPerTimeInstant="false">
      <Annotations><Tool name="T"><Real start="not a number"/></Tool></Annotations>
      <Real start="1"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
  <Trailing/>
</fmiModelDescription>"#;
    let md = parse(xml).unwrap();
    assert_eq!(md.model_variables.len(), 1);
    assert!(matches!(
        md.model_variables[0].kind,
        VariableType::Real {
            start: Some(1.0),
            ..
        }
    ));
}

#[test]
fn check_reports_problems() {
    let xml = r#"<fmiModelDescription fmiVersion="2.0.1" modelName="M" guid="g">
  <CoSimulation modelIdentifier="bad-id"/>
  <DefaultExperiment startTime="10" stopTime="1" stepSize="0"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real/></ScalarVariable>
    <ScalarVariable name="y" valueReference="0" causality="output"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="z" valueReference="1" causality="output"><Real unit="furlong"/></ScalarVariable>
    <ScalarVariable name="p" valueReference="2" causality="parameter" variability="fixed"><Real min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="q" valueReference="3" causality="parameter"><Real start="5" max="1"/></ScalarVariable>
    <ScalarVariable name="i" valueReference="0" causality="input" initial="exact"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="l" valueReference="4"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="8" dependenciesKind="dependent fixed"/><Unknown index="7"/></Outputs>
    <InitialUnknowns><Unknown index="7"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#
        .replace("dependencies=\"8\"", "dependencies=\"4\"");
    let md = parse(&xml).unwrap();
    let problems = check(&md);
    let expect = [
        "fmiVersion is \"2.0.1\"",
        "\"bad-id\" is not a C identifier",
        "startTime 10 is not before stopTime 1",
        "stepSize 0 is not positive",
        "variable \"u\": an input needs a start value",
        "variable \"y\": value reference 0 of type Real is also used by variable \"u\"",
        "variable \"y\": has a start value but initial is calculated by default",
        "variable \"z\": unit \"furlong\" is not declared",
        "variable \"p\": a parameter needs a start value",
        "variable \"q\": causality parameter with variability continuous is not allowed",
        "variable \"q\": start 5 is greater than max 1",
        "variable \"i\": initial=\"exact\" is not allowed for causality input",
        "variable \"y\" (index 2) depends on variable \"p\" (index 4), which is not a known here",
        "variable \"y\" (index 2) has 1 dependencies but 2 dependenciesKind",
        "ModelStructure/Outputs lists variable \"l\" (index 7), whose causality is local",
        "output variable \"z\" (index 3) is missing from ModelStructure/Outputs",
        "variable \"y\" (index 2) must be listed in ModelStructure/InitialUnknowns",
        "variable \"z\" (index 3) must be listed in ModelStructure/InitialUnknowns",
        "ModelStructure/InitialUnknowns lists variable \"l\" (index 7)",
    ];
    for e in expect {
        assert!(
            problems.iter().any(|p| p.contains(e)),
            "missing problem {e:?} in:\n{}",
            problems.join("\n")
        );
    }
    assert_eq!(problems.len(), expect.len(), "{}", problems.join("\n"));
}

#[test]
fn check_flags_missing_cosimulation_and_duplicates_in_hand_built_descriptions() {
    let mut md = parse(&data("md_minimal.xml")).unwrap();
    md.co_simulation = None;
    md.model_variables[2].name = "u".into();
    let problems = check(&md);
    assert!(
        problems.iter().any(|p| p.contains("no CoSimulation")),
        "{problems:?}"
    );
    assert!(
        problems
            .iter()
            .any(|p| p.contains("duplicate name (indices 1 and 3)")),
        "{problems:?}"
    );
}

#[test]
fn written_descriptions_read_back_identically() {
    for file in ["md_full.xml", "md_minimal.xml"] {
        let md = parse(&data(file)).unwrap();
        let xml = fmi2::model_description::to_xml(&md);
        let again = parse(&xml).unwrap_or_else(|e| panic!("{file}: {e}\n{xml}"));
        assert_eq!(again, md, "{file}:\n{xml}");
        assert_eq!(lint(&xml).unwrap(), Vec::<String>::new(), "{file}:\n{xml}");
    }
}

#[test]
fn lint_finds_what_the_typed_description_cannot_show() {
    let lints = lint(&data("md_full.xml")).unwrap();
    let expect = [
        "<CoSimulation>: attribute `canInterpolateInputs` is \"1\"; write \"true\" or \"false\"",
        "<SomeVendorElement>: unknown element inside <fmiModelDescription>",
        "<ScalarVariable> of variable \"u\": `canHandleMultipleSetPerTimeInstant` is legal but rejected",
        "<Annotations> of variable \"u\": <Annotations> inside a ScalarVariable",
        "<Annotations> of variable \"flag\": <Annotations> inside a ScalarVariable",
        "<Boolean> of variable \"flag\": out of order",
    ];
    for e in expect {
        assert!(
            lints.iter().any(|l| l.contains(e)),
            "missing {e:?} in:\n{}",
            lints.join("\n")
        );
    }
    assert_eq!(lints.len(), expect.len(), "{}", lints.join("\n"));
    assert!(lints.iter().all(|l| l.starts_with("line ")));
    assert_eq!(lint(&data("md_minimal.xml")).unwrap(), Vec::<String>::new());

    let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g" colour="red">
  <ModelVariables>
    <ScalarVariable name="a" valueReference="0" causality="output"><Real strat="1"/></ScalarVariable>
  </ModelVariables>
  <CoSimulation modelIdentifier="M"/>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs><InitialUnknowns/></ModelStructure>
</fmiModelDescription>"#;
    let lints = lint(xml).unwrap();
    let expect = [
        "line 1: <fmiModelDescription>: unknown attribute `colour`",
        "line 3: <Real> of variable \"a\": unknown attribute `strat`",
        "line 5: <CoSimulation>: out of order: must come before <ModelVariables>",
        "line 6: <InitialUnknowns>: empty; the schema needs at least one <Unknown>",
    ];
    for e in expect {
        assert!(
            lints.iter().any(|l| l.contains(e)),
            "missing {e:?} in:\n{}",
            lints.join("\n")
        );
    }
    assert_eq!(lints.len(), expect.len(), "{}", lints.join("\n"));

    // validate = parse + check + lint.
    let all = validate(xml).unwrap();
    assert!(
        all.iter()
            .any(|p| p.contains("must be listed in ModelStructure/InitialUnknowns"))
    );
    assert!(all.iter().any(|p| p.contains("unknown attribute `strat`")));
    assert!(validate("<fmiModelDescription").is_err());
}
