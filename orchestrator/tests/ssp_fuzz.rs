//! Property tests of the SSD reader (docs/limits.md): random and mutated system files never
//! panic; they are read or refused with an error naming the file; error messages stay short;
//! what is read has unique component names and one source per input.
//!
//! Bounded runs here (a few hundred cases); the `#[ignore]`d `_long` variants run 25,000 cases:
//! `cargo test --release -p orchestrator --test ssp_fuzz -- --ignored`.

use std::collections::HashSet;
use std::fs;
use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use orchestrator::ssp::SystemDescription;

const SEED: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="demo"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="demo">
    <ssd:Elements>
      <ssd:Component name="a" source="A.fmu">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p">
                <ssv:Parameters>
                  <ssv:Parameter name="k"><ssv:Real value="1.5"/></ssv:Parameter>
                  <ssv:Parameter name="on"><ssv:Boolean value="false"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="b" source="B.fmu"/>
      <ssd:Component name="a.b" source="B.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
    </ssd:Connections>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding prefix="">
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="sys">
            <ssv:Parameters>
              <ssv:Parameter name="a.b.gain"><ssv:Real value="2"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"#;

#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Insert(usize, String),
    Delete(usize, usize),
    /// Repeat a slice (start, length) k times in place: duplicated elements.
    Repeat(usize, usize, usize),
    Truncate(usize),
}

fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("<".to_owned()),
        Just(">".to_owned()),
        Just("<x>".to_owned()),
        Just("</x>".to_owned()),
        Just("\"".to_owned()),
        Just("&#0;".to_owned()),
        Just("&bogus;".to_owned()),
        Just(" name=\"b\"".to_owned()),
        Just(" source=\"/dev/null\"".to_owned()),
        Just(" source=\".\"".to_owned()),
        Just(" source=\"file:///%00\"".to_owned()),
        Just("<ssd:Component name=\"b\" source=\"B.fmu\"/>".to_owned()),
        Just("<ssd:Connection startElement=\"a\" startConnector=\"y\" endElement=\"b\" endConnector=\"u\"/>".to_owned()),
        Just("<ssd:System name=\"inner\"/>".to_owned()),
        Just("<ssd:ParameterBinding source=\"missing.ssv\"/>".to_owned()),
        "[a-zA-Z<>/=\" &;#0-9:.]{0,24}",
        "\\PC{0,8}",
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (any::<usize>(), fragment()).prop_map(|(i, f)| Mutation::Insert(i, f)),
        (any::<usize>(), 0..64usize).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<usize>(), 1..300usize, 1..40usize).prop_map(|(i, n, k)| Mutation::Repeat(i, n, k)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn apply(text: &str, mutations: &[Mutation]) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    for m in mutations {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % (len + 1) };
        match m {
            Mutation::Flip(i, v) if !b.is_empty() => {
                let i = i % b.len();
                b[i] = *v;
            }
            Mutation::Flip(..) => {}
            Mutation::Insert(i, f) => {
                let i = at(*i, b.len());
                b.splice(i..i, f.bytes());
            }
            Mutation::Delete(i, n) => {
                let i = at(*i, b.len());
                let end = (i + n).min(b.len());
                b.drain(i..end);
            }
            Mutation::Repeat(i, n, k) => {
                let i = at(*i, b.len());
                let end = (i + n).min(b.len());
                let slice = b[i..end].to_vec();
                for _ in 0..*k {
                    b.splice(end..end, slice.iter().copied());
                }
            }
            Mutation::Truncate(i) => {
                let i = at(*i, b.len());
                b.truncate(i);
            }
        }
    }
    b
}

fn exercise(dir: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    let ssd = dir.join("system.ssd");
    fs::write(&ssd, bytes).unwrap();
    match SystemDescription::read(&ssd) {
        Ok(sys) => {
            let mut names = HashSet::new();
            for c in &sys.components {
                prop_assert!(names.insert(c.name.as_str()), "duplicate {:?}", c.name);
                prop_assert!(c.path.is_file(), "{}", c.path.display());
                prop_assert!(sys.component(&c.name).is_some());
            }
            let mut inputs = HashSet::new();
            for c in &sys.connections {
                prop_assert!(names.contains(c.start_element.as_str()));
                prop_assert!(names.contains(c.end_element.as_str()));
                prop_assert!(inputs.insert((&c.end_element, &c.end_connector)));
            }
        }
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(msg.contains("system.ssd"), "the file is named: {}", msg);
            prop_assert!(msg.len() < 2500, "{} bytes: {:.300}", msg.len(), msg);
        }
    }
    Ok(())
}

fn run(cases: u32, strategy: impl Strategy<Value = Vec<u8>>) {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("A.fmu"), b"a").unwrap();
    fs::write(dir.path().join("B.fmu"), b"b").unwrap();
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&strategy, |bytes| exercise(dir.path(), &bytes))
        .unwrap();
}

fn mutated() -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(mutation(), 1..8).prop_map(|m| apply(SEED, &m))
}

fn random() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..300),
        prop::collection::vec(fragment(), 0..60).prop_map(|v| v.concat().into_bytes()),
    ]
}

#[test]
fn seed_is_a_valid_system() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("A.fmu"), b"a").unwrap();
    fs::write(dir.path().join("B.fmu"), b"b").unwrap();
    fs::write(dir.path().join("system.ssd"), SEED).unwrap();
    let sys = SystemDescription::read(&dir.path().join("system.ssd")).unwrap();
    assert_eq!(sys.components.len(), 3);
    // The longest component name wins: `a.b.gain` is `gain` of component `a.b`.
    assert_eq!(sys.components[2].parameters[0].name, "gain");
}

#[test]
fn mutated_systems_never_panic() {
    run(300, mutated());
}

#[test]
fn random_bytes_never_panic() {
    run(200, random());
}

#[test]
#[ignore = "long: 25,000 mutated system files"]
fn mutated_systems_never_panic_long() {
    run(25_000, mutated());
}
