//! Property tests of the model-description reader (docs/limits.md): random and mutated inputs
//! never panic; they parse or are refused with an error; what parses respects the limits it was
//! read with; error messages stay short whatever the input.
//!
//! Bounded runs here (a few hundred cases, seconds); the `#[ignore]`d `_long` variants run
//! 100,000 cases each: `cargo test --release -p fmi2 --test import_fuzz -- --ignored`.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use fmi2::model_description::limits::XmlLimits;
use fmi2::model_description::read::{check, lint, parse, parse_with_limits, validate};

fn seed() -> String {
    let path = format!("{}/tests/data/md_full.xml", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// One edit of the bytes of a file.
#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the byte at (position mod length).
    Flip(usize, u8),
    /// Insert a fragment.
    Insert(usize, String),
    /// Delete up to n bytes.
    Delete(usize, usize),
    /// Repeat a slice (start, length) k times in place: duplicated elements and attributes.
    Repeat(usize, usize, usize),
    /// Cut the file.
    Truncate(usize),
}

fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("<".to_owned()),
        Just(">".to_owned()),
        Just("<a>".to_owned()),
        Just("</a>".to_owned()),
        Just("<a/>".to_owned()),
        Just("\"".to_owned()),
        Just("&amp;".to_owned()),
        Just("&#0;".to_owned()),
        Just("&#x110000;".to_owned()),
        Just("&bogus;".to_owned()),
        Just("<![CDATA[".to_owned()),
        Just("]]>".to_owned()),
        Just("<!--".to_owned()),
        Just("<?pi x?>".to_owned()),
        Just("<!DOCTYPE x [<!ENTITY e \"&e;&e;\">]>".to_owned()),
        Just(" name=\"x\"".to_owned()),
        Just(" valueReference=\"4294967296\"".to_owned()),
        Just(" index=\"0\"".to_owned()),
        Just(" dependencies=\"1 2 99999999999999999999\"".to_owned()),
        Just("<ScalarVariable name=\"d\" valueReference=\"1\"><Real/></ScalarVariable>".to_owned()),
        Just("<Unknown index=\"1\" dependencies=\"\"/>".to_owned()),
        "[a-zA-Z<>/=\" &;#0-9:]{0,24}",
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

fn apply(text: &str, mutations: &[Mutation]) -> String {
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
    String::from_utf8_lossy(&b).into_owned()
}

/// Small limits, so that mutations reach them.
fn small() -> XmlLimits {
    XmlLimits {
        max_file_size: 64 << 10,
        max_depth: 8,
        max_elements: 400,
        max_attributes: 16,
        max_attribute_len: 512,
        max_name_len: 48,
    }
}

/// Everything the reader offers, on one input: no panic, and the properties of the results.
fn exercise(xml: &str) {
    for result in [parse(xml), parse_with_limits(xml, &small())] {
        match result {
            Ok(md) => {
                let _ = check(&md);
            }
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.len() < 2000, "{} bytes: {msg:.300}", msg.len());
            }
        }
    }
    if let Ok(md) = parse_with_limits(xml, &small()) {
        assert!(md.model_variables.len() <= small().max_elements);
        for v in &md.model_variables {
            // Entities may shorten a name, never lengthen it past the written form's limit.
            assert!(v.name.len() <= small().max_name_len, "{}", v.name.len());
        }
    }
    let _ = lint(xml);
    let _ = validate(xml);
}

fn run(cases: u32, strategy: impl Strategy<Value = String>) {
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&strategy, |xml| {
            exercise(&xml);
            Ok(())
        })
        .unwrap();
}

fn mutated() -> impl Strategy<Value = String> {
    let seed = seed();
    prop::collection::vec(mutation(), 1..8).prop_map(move |m| apply(&seed, &m))
}

fn random_text() -> impl Strategy<Value = String> {
    prop_oneof![
        "\\PC{0,200}",
        prop::collection::vec(fragment(), 0..60).prop_map(|v| v.concat()),
    ]
}

fn nested() -> impl Strategy<Value = (usize, String)> {
    (0..200usize, "[a-z]{1,3}").prop_map(|(n, tag)| {
        let xml = format!(
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"M\" guid=\"g\">{}{}</fmiModelDescription>",
            format!("<{tag}>").repeat(n),
            format!("</{tag}>").repeat(n)
        );
        (n, xml)
    })
}

#[test]
fn mutated_model_descriptions_never_panic() {
    run(300, mutated());
}

#[test]
fn random_text_never_panics() {
    run(300, random_text());
}

#[test]
fn nesting_is_refused_exactly_past_the_depth_limit() {
    let mut runner = TestRunner::new(Config {
        cases: 200,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&nested(), |(n, xml)| {
            let r = parse_with_limits(&xml, &small());
            // The root is level 1.
            let refused = matches!(
                &r,
                Err(e) if e.to_string().contains("nesting depth limit of 8")
            );
            prop_assert_eq!(refused, n + 1 > small().max_depth, "{} levels: {:?}", n, r);
            Ok(())
        })
        .unwrap();
}

#[test]
#[ignore = "long: 100,000 mutated model descriptions"]
fn mutated_model_descriptions_never_panic_long() {
    run(100_000, mutated());
}

#[test]
#[ignore = "long: 100,000 random texts"]
fn random_text_never_panics_long() {
    run(100_000, random_text());
}
