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
        msg.contains("system.ssd:27:"),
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
    assert!(
        msg.contains("refusing to extract entry \"../escaped.txt\""),
        "{msg}"
    );
    assert!(msg.contains("evil.ssp"), "{msg}");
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

// -------------------------------------------------------------------------------------------
// Hostile system files (issue 15, items 2, 3, 4, 10, 11; docs/limits.md).

/// A system of `n` components (named by `name(k)`), all of `fmus/A.fmu`, and `connections`.
fn generated_ssd(n: usize, name: impl Fn(usize) -> String, connections: &str) -> String {
    let mut s = format!("{HEAD}  <ssd:System name=\"big\">\n    <ssd:Elements>\n");
    for k in 0..n {
        s.push_str(&format!(
            "      <ssd:Component name=\"{}\" source=\"fmus/A.fmu\"><ssd:Connectors><ssd:Connector name=\"u\" kind=\"input\"/></ssd:Connectors></ssd:Component>\n",
            name(k)
        ));
    }
    s.push_str(&format!(
        "    </ssd:Elements>\n    <ssd:Connections>{connections}</ssd:Connections>\n  </ssd:System>\n</ssd:SystemStructureDescription>\n"
    ));
    s
}

#[test]
fn a_deeply_nested_ssd_is_refused_not_a_stack_overflow() {
    let deep = format!(
        "{HEAD}<ssd:System name=\"s\">{}{}</ssd:System></ssd:SystemStructureDescription>",
        "<x>".repeat(150_000),
        "</x>".repeat(150_000)
    );
    let dir = setup(&deep);
    let path = dir.path().join("system.ssd");
    // On a small stack, like the orchestrator's loader threads.
    let msg = std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || SystemDescription::read(&path).unwrap_err().to_string())
        .unwrap()
        .join()
        .unwrap();
    assert!(msg.contains("system.ssd:6: refused"), "{msg}");
    assert!(msg.contains("nesting depth limit of 64"), "{msg}");
}

#[test]
fn a_long_name_is_refused_without_echoing_it() {
    let name = "n".repeat(4 << 20);
    let dir = setup(&generated_ssd(1, |_| name.clone(), ""));
    let e = read(dir.path()).unwrap_err();
    assert!(matches!(e, SspError::Limit { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.len() < 400, "{} bytes", msg.len());
    assert!(msg.contains("name length limit of 4096"), "{msg}");
    assert!(msg.contains("4194304 bytes"), "{msg}");
}

#[test]
fn many_duplicated_components_get_a_clear_error() {
    // 20,000 components all named "c": the old pairwise check was quadratic.
    let dir = setup(&generated_ssd(20_000, |_| "c".into(), ""));
    let msg = read(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains(
            "system.ssd:9: ssd:Component \"c\": duplicate component name (first on line 8)"
        ),
        "{msg}"
    );
}

#[test]
fn duplicated_connections_to_one_input_get_a_clear_error() {
    let conn = "<ssd:Connection startElement=\"c0\" startConnector=\"y\" endElement=\"c1\" endConnector=\"u\"/>\n";
    let dir = setup(&generated_ssd(2, |k| format!("c{k}"), &conn.repeat(20_000)));
    let msg = read(dir.path()).unwrap_err().to_string();
    assert!(msg.contains("ssd:Connection c0.y → c1.u"), "{msg}");
    assert!(
        msg.contains("the input is already connected (by the connection on line 11)"),
        "{msg}"
    );
}

#[test]
fn an_unknown_component_in_a_large_system_lists_a_bounded_number_of_names() {
    let conn = "<ssd:Connection startElement=\"c0\" startConnector=\"y\" endElement=\"zz\" endConnector=\"u\"/>";
    let dir = setup(&generated_ssd(5_000, |k| format!("c{k}"), conn));
    let msg = read(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("endElement \"zz\" is not a component"),
        "{msg}"
    );
    assert!(msg.contains("c0, c1, c2"), "{msg}");
    assert!(msg.contains("… 5000 in all"), "{msg}");
    assert!(msg.len() < 600, "{msg}");
}

#[test]
fn a_large_generated_system_reads_whole() {
    // 30,000 components (90,000 elements, ~4 MB) and a system binding per component; names
    // with dots resolve to the longest component name.
    let n = 30_000;
    let mut ssd = generated_ssd(n, |k| format!("c.{k}"), "");
    let mut bindings = String::from(
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version=\"1.0\" name=\"p\"><ssv:Parameters>",
    );
    for k in 0..n {
        bindings.push_str(&format!(
            "<ssv:Parameter name=\"c.{k}.gain\"><ssv:Real value=\"{k}\"/></ssv:Parameter>"
        ));
    }
    bindings.push_str("</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>");
    ssd = ssd.replace("  </ssd:System>", &format!("{bindings}\n  </ssd:System>"));
    let dir = setup(&ssd);
    let sys = read(dir.path()).unwrap();
    assert_eq!(sys.components.len(), n);
    assert_eq!(sys.components[n - 1].name, format!("c.{}", n - 1));
    assert_eq!(sys.components[n - 1].parameters[0].name, "gain");
    assert_eq!(
        sys.components[n - 1].parameters[0].value,
        Value::Real((n - 1) as f64)
    );
    assert_eq!(sys.component("c.17").unwrap().line, 8 + 17);
}

/// Timing of the reader on large generated systems (a benchmark: printed, not asserted). Run with
/// `cargo test --release -p orchestrator --test ssp -- --ignored --nocapture large_ssd_timing`.
#[test]
#[ignore = "long: a timing benchmark of the SSD reader on systems up to 960,000 elements"]
fn large_ssd_timing() {
    // 240,000 components are 959,999 elements, just within the element limit.
    for n in [10_000, 40_000, 160_000, 240_000] {
        let conns: String = (1..n)
            .map(|k| {
                format!(
                    "<ssd:Connection startElement=\"c{}\" startConnector=\"y\" endElement=\"c{k}\" endConnector=\"u\"/>\n",
                    k - 1
                )
            })
            .collect();
        let ssd = generated_ssd(n, |k| format!("c{k}"), &conns);
        let dir = setup(&ssd);
        let t = std::time::Instant::now();
        let sys = read(dir.path()).unwrap();
        let dt = t.elapsed();
        let elements = 3 * n + n - 1;
        println!(
            "{n:>7} components, {elements:>8} elements, {:>6.1} MB: {:>8.3} s ({:.2} µs/element)",
            ssd.len() as f64 / 1e6,
            dt.as_secs_f64(),
            dt.as_secs_f64() * 1e6 / elements as f64
        );
        assert_eq!(sys.connections.len(), n - 1);
    }
}

#[cfg(unix)]
#[test]
fn a_source_that_is_not_a_regular_file_says_what_it_is() {
    let cases = [
        ("fmus", "is a directory"),
        ("fifo.fmu", "is a FIFO (named pipe), not a regular file"),
        ("/dev/null", "is a device, not a regular file"),
    ];
    for (source, what) in cases {
        let dir = setup(&good_ssd().replace("fmus/A.fmu", source));
        if source == "fifo.fmu" {
            let fifo = dir.path().join(source);
            let status = std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap();
            assert!(status.success());
        }
        let e = read(dir.path()).unwrap_err();
        assert!(matches!(e, SspError::NotAFile { .. }), "{source}: {e:?}");
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("component \"a\": source \"{source}\" {what}")),
            "{msg}"
        );
        assert!(!msg.contains("not found"), "{msg}");
    }
    // Nothing there at all is still "not found".
    let dir = setup(&good_ssd().replace("fmus/A.fmu", "nothing.fmu"));
    assert!(matches!(
        read(dir.path()).unwrap_err(),
        SspError::MissingSource { .. }
    ));
}

#[test]
fn an_ssp_with_too_many_entries_is_refused_before_extraction() {
    let dir = tempfile::tempdir().unwrap();
    let many = dir.path().join("many.ssp");
    let mut zip = zip::ZipWriter::new(fs::File::create(&many).unwrap());
    let stored =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file(SSD_NAME, stored).unwrap();
    zip.write_all(good_ssd().as_bytes()).unwrap();
    for k in 0..orchestrator::ssp::MAX_SSP_ENTRIES {
        zip.start_file(format!("e/{k}"), stored).unwrap();
    }
    zip.finish().unwrap();
    let e = SystemDescription::read(&many).unwrap_err();
    assert!(matches!(e, SspError::Archive { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("many.ssp"), "{msg}");
    assert!(
        msg.contains("10001 entries exceed the limit of 10000"),
        "{msg}"
    );
}

#[test]
fn an_ssp_declaring_more_than_the_size_limit_is_refused_before_extraction() {
    let dir = tempfile::tempdir().unwrap();
    let bomb = dir.path().join("bomb.ssp");
    write_zip(
        &bomb,
        &[(SSD_NAME, good_ssd().as_bytes()), ("zeros", &[0u8; 1000])],
    );
    // Make the central directory declare 3 GiB for "zeros".
    let mut bytes = fs::read(&bomb).unwrap();
    let at = (0..bytes.len() - 51)
        .find(|&i| bytes[i..].starts_with(b"PK\x01\x02") && bytes[i + 46..].starts_with(b"zeros"))
        .unwrap();
    bytes[at + 24..at + 28].copy_from_slice(&(3u32 << 30).to_le_bytes());
    fs::write(&bomb, bytes).unwrap();
    let msg = SystemDescription::read(&bomb).unwrap_err().to_string();
    assert!(msg.contains("bomb.ssp"), "{msg}");
    assert!(
        msg.contains(&format!(
            "exceeds the limit of {} bytes",
            orchestrator::ssp::MAX_SSP_SIZE
        )),
        "{msg}"
    );
}
