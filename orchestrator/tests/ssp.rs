//! SSP 1.0 reading and packing on hand-written system files (no real FMU needed: the reader only
//! checks that component sources exist).

use std::fs;
use std::io::Write;
use std::path::Path;

use orchestrator::slave::Value;
use orchestrator::ssp::{SSD_NAME, SspError, SystemDescription, pack_ssp};

const HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="demo"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
"#;

fn good_ssd() -> String {
    format!(
        r#"{HEAD}  <ssd:System name="demo">
    <ssd:Elements>
      <ssd:Component name="a" source="fmus/A.fmu">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p">
                <ssv:Parameters>
                  <ssv:Parameter name="k"><ssv:Real value="1.5"/></ssv:Parameter>
                  <ssv:Parameter name="n"><ssv:Integer value="-3"/></ssv:Parameter>
                  <ssv:Parameter name="on"><ssv:Boolean value="false"/></ssv:Parameter>
                  <ssv:Parameter name="file"><ssv:String value="x &amp; y.json"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="fmus/B.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
    </ssd:Connections>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="sys">
            <ssv:Parameters>
              <ssv:Parameter name="b.gain"><ssv:Real value="2"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.5" stopTime="2.5">
    <ssd:Annotations>
      <ssc:Annotation type="org.neural-fmu.orchestrator.experiment">
        <orc:Experiment xmlns:orc="urn:neural-fmu:orchestrator" stepSize="0.01"/>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"#
    )
}

/// A directory with `fmus/A.fmu`, `fmus/B.fmu` (dummy files) and `system.ssd` = `ssd`.
fn setup(ssd: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    fs::create_dir_all(dir.path().join("fmus")).unwrap();
    fs::write(dir.path().join("fmus/A.fmu"), b"fmu a").unwrap();
    fs::write(dir.path().join("fmus/B.fmu"), b"fmu b").unwrap();
    fs::write(dir.path().join("system.ssd"), ssd).unwrap();
    dir
}

fn read(dir: &Path) -> Result<SystemDescription, SspError> {
    SystemDescription::read(&dir.join("system.ssd"))
}

#[test]
fn a_bare_ssd_is_read_with_sources_relative_to_it() {
    let dir = setup(&good_ssd());
    let sys = read(dir.path()).unwrap();
    assert_eq!(sys.name, "demo");
    assert_eq!(sys.components.len(), 2);
    let a = &sys.components[0];
    assert_eq!(a.name, "a");
    assert_eq!(a.path, dir.path().join("fmus/A.fmu"));
    assert_eq!(fs::read(&a.path).unwrap(), b"fmu a");
    assert_eq!(a.connectors[0].name, "y");
    assert_eq!(a.connectors[0].kind, "output");
    assert_eq!(a.connectors[0].type_name.as_deref(), Some("Real"));
    let values: Vec<(&str, &Value)> = a
        .parameters
        .iter()
        .map(|p| (p.name.as_str(), &p.value))
        .collect();
    assert_eq!(
        values,
        [
            ("k", &Value::Real(1.5)),
            ("n", &Value::Integer(-3)),
            ("on", &Value::Boolean(false)),
            ("file", &Value::String("x & y.json".into())),
        ]
    );
    // The system-level binding `b.gain` goes to component b as `gain`.
    assert_eq!(sys.components[1].parameters[0].name, "gain");
    assert_eq!(sys.components[1].parameters[0].value, Value::Real(2.0));
    assert_eq!(sys.connections.len(), 1);
    assert_eq!(sys.connections[0].label(), "a.y → b.u");
    assert_eq!(sys.start_time, Some(0.5));
    assert_eq!(sys.stop_time, Some(2.5));
    assert_eq!(sys.step_size, Some(0.01));
}

fn expect_invalid(ssd: String, wants: &[&str]) -> String {
    let dir = setup(&ssd);
    let e = read(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("system.ssd"), "the file is named: {msg}");
    for w in wants {
        assert!(msg.contains(w), "{w:?} missing from: {msg}");
    }
    msg
}

#[test]
fn malformed_xml_is_reported_with_file_and_line() {
    let ssd = good_ssd().replace("</ssd:Connections>", "</ssd:Connection>");
    let dir = setup(&ssd);
    let e = read(dir.path()).unwrap_err();
    assert!(matches!(e, SspError::Xml { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("malformed XML"), "{msg}");
    assert!(msg.contains("system.ssd:"), "{msg}");
    // Truncated file.
    let ssd = good_ssd()[..good_ssd().len() / 2].to_owned();
    let dir = setup(&ssd);
    assert!(matches!(read(dir.path()), Err(SspError::Xml { .. })));
}

#[test]
fn a_missing_source_names_the_component_and_where_it_looked() {
    let ssd = good_ssd().replace("fmus/B.fmu", "fmus/Missing.fmu");
    let msg = expect_invalid(ssd, &["component \"b\"", "fmus/Missing.fmu", "not found"]);
    assert!(
        msg.contains("system.ssd:26:"),
        "line of the component: {msg}"
    );
}

#[test]
fn connections_must_name_known_components_on_both_ends() {
    expect_invalid(
        good_ssd().replace(r#"endElement="b""#, r#"endElement="c""#),
        &[
            "ssd:Connection a.y → c.u",
            "endElement \"c\" is not a component",
        ],
    );
    expect_invalid(
        good_ssd().replace(r#"startElement="a" "#, ""),
        &["startElement and endElement", "not supported"],
    );
    expect_invalid(
        good_ssd().replace(r#"endConnector="u""#, ""),
        &["endConnector", "missing"],
    );
}

#[test]
fn unsupported_structures_are_refused_clearly() {
    expect_invalid(
        good_ssd().replace(
            r#"<ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="fmus/B.fmu"/>"#,
            r#"<ssd:System name="inner"/>"#,
        ),
        &["nested systems are not supported"],
    );
    expect_invalid(
        good_ssd().replace(r#"<ssv:Real value="1.5"/>"#, r#"<ssv:Real value="fast"/>"#),
        &["\"fast\" is not a valid Real"],
    );
    expect_invalid(
        good_ssd().replace(r#"name="b.gain""#, r#"name="gain""#),
        &["does not start with a component name"],
    );
    expect_invalid(
        good_ssd().replace(r#"<ssd:Component name="b""#, r#"<ssd:Component name="a""#),
        &["duplicate component name"],
    );
    expect_invalid(
        good_ssd()
            .replace(
                "ssd:SystemStructureDescription version",
                "ssd:Other version",
            )
            .replace("</ssd:SystemStructureDescription>", "</ssd:Other>"),
        &["must be ssd:SystemStructureDescription"],
    );
}

#[test]
fn pack_ssp_makes_a_self_contained_archive_that_reads_back() {
    let dir = setup(&good_ssd());
    let out = dir.path().join("out/demo.ssp");
    // Replace B.fmu by another file of the same name.
    let other = dir.path().join("elsewhere");
    fs::create_dir_all(&other).unwrap();
    fs::write(other.join("B.fmu"), b"new b").unwrap();
    let report = pack_ssp(&dir.path().join("system.ssd"), &[other.join("B.fmu")], &out).unwrap();
    assert_eq!(report.fmus.len(), 2);
    assert_eq!(report.fmus[0].2, "resources/A.fmu");
    let sys = SystemDescription::read(&out).unwrap();
    assert_ne!(sys.ssd_path, out);
    assert!(sys.ssd_path.ends_with(SSD_NAME));
    assert_eq!(sys.components[0].source, "resources/A.fmu");
    assert_eq!(fs::read(&sys.components[0].path).unwrap(), b"fmu a");
    assert_eq!(fs::read(&sys.components[1].path).unwrap(), b"new b");
    assert_eq!(sys.components[0].parameters.len(), 4);
    assert_eq!(sys.step_size, Some(0.01));
    // The extraction directory lives as long as the description.
    let extracted = sys.components[0].path.clone();
    drop(sys);
    assert!(!extracted.exists());
    // Everything but the sources is kept (comments included).
    let mut zip = zip::ZipArchive::new(fs::File::open(&out).unwrap()).unwrap();
    let mut text = String::new();
    std::io::Read::read_to_string(&mut zip.by_name(SSD_NAME).unwrap(), &mut text).unwrap();
    assert!(text.contains(r#"<ssv:Parameter name="b.gain">"#), "{text}");
    assert!(!text.contains("fmus/"), "{text}");
}

fn write_zip(path: &Path, entries: &[(&str, &[u8])]) {
    let mut zip = zip::ZipWriter::new(fs::File::create(path).unwrap());
    for (name, data) in entries {
        zip.start_file(*name, zip::write::SimpleFileOptions::default())
            .unwrap();
        zip.write_all(data).unwrap();
    }
    zip.finish().unwrap();
}

#[test]
fn hostile_or_broken_archives_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // A `../` entry: refused, nothing written outside.
    let evil = dir.path().join("evil.ssp");
    write_zip(
        &evil,
        &[(SSD_NAME, good_ssd().as_bytes()), ("../escaped.txt", b"x")],
    );
    let msg = SystemDescription::read(&evil).unwrap_err().to_string();
    assert!(msg.contains("would leave the archive"), "{msg}");
    assert!(!dir.path().join("escaped.txt").exists());
    assert!(!std::env::temp_dir().join("escaped.txt").exists());
    // No SystemStructure.ssd.
    let empty = dir.path().join("empty.ssp");
    write_zip(&empty, &[("readme.txt", b"nothing")]);
    let e = SystemDescription::read(&empty).unwrap_err();
    assert!(matches!(e, SspError::MissingSsd { .. }), "{e}");
    // Not a zip.
    let text = dir.path().join("text.ssp");
    fs::write(&text, "hello").unwrap();
    let msg = SystemDescription::read(&text).unwrap_err().to_string();
    assert!(msg.contains("not a zip archive"), "{msg}");
    // Missing file.
    let msg = SystemDescription::read(&dir.path().join("nope.ssd"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("nope.ssd"), "{msg}");
}

#[test]
fn an_external_parameter_file_and_a_prefix_are_honoured() {
    let ssd = good_ssd().replace(
        r#"<ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="fmus/B.fmu"/>"#,
        r#"<ssd:Component name="b" source="fmus/B.fmu">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="params.ssv" prefix="sub."/>
        </ssd:ParameterBindings>
      </ssd:Component>"#,
    );
    let dir = setup(&ssd);
    fs::write(
        dir.path().join("params.ssv"),
        r#"<?xml version="1.0"?>
<ssv:ParameterSet version="1.0" name="ext" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="sub.x"><ssv:Real value="-0.25"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>"#,
    )
    .unwrap();
    let sys = read(dir.path()).unwrap();
    let b = sys.component("b").unwrap();
    assert_eq!(b.parameters[0].name, "x");
    assert_eq!(b.parameters[0].value, Value::Real(-0.25));
    assert_eq!(b.parameters[1].name, "gain"); // the system-level binding comes after
}
