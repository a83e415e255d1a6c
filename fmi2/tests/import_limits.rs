//! Hostile model descriptions (docs/limits.md): deep nesting, too many elements, long names and
//! values, oversized files, are refused while parsing with an error that names the limit, never
//! by a stack overflow, and never by echoing the hostile text whole.

use std::fs;
use std::io::Write;

use fmi2::import::{Fmu, ImportError};
use fmi2::model_description::limits::{ECHO_LEN, LimitExceeded, MAX_NAME_LEN, XmlLimits};
use fmi2::model_description::read::{ReadErrorKind, lint, parse, parse_with_limits, validate};

const HEAD: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><CoSimulation modelIdentifier="M"/>"#;
const TAIL: &str = "</fmiModelDescription>";

fn nested(levels: usize) -> String {
    format!(
        "{HEAD}{}{}{TAIL}",
        "<a>".repeat(levels),
        "</a>".repeat(levels)
    )
}

fn one_variable(name: &str, value_reference: &str) -> String {
    format!(
        r#"{HEAD}<ModelVariables><ScalarVariable name="{name}" valueReference="{value_reference}" causality="output"><Real/></ScalarVariable></ModelVariables>
<ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>{TAIL}"#
    )
}

fn limit_of(xml: &str, limits: &XmlLimits) -> LimitExceeded {
    match parse_with_limits(xml, limits) {
        Err(e) => match e.kind() {
            ReadErrorKind::Limit(l) => l.clone(),
            other => panic!("expected a limit error, got {other:?}: {e}"),
        },
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn deep_nesting_is_refused_not_a_stack_overflow() {
    // 150,000 levels overflowed the stack when the tree was dropped (issue 15, item 2). A thread
    // with a small stack, like the orchestrator's loader threads, must survive it too.
    let xml = nested(150_000);
    let handle = std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || {
            let e = parse(&xml).unwrap_err();
            let l = lint(&xml).unwrap_err();
            let v = validate(&xml).unwrap_err();
            (e, l, v)
        })
        .unwrap();
    let (e, l, v) = handle.join().unwrap();
    assert!(
        matches!(
            e.kind(),
            ReadErrorKind::Limit(LimitExceeded::Depth { limit: 64 })
        ),
        "{e:?}"
    );
    assert_eq!(e, l);
    assert_eq!(e, v);
    let msg = e.to_string();
    assert!(msg.contains("nesting depth limit of 64"), "{msg}");
    assert!(msg.starts_with("modelDescription.xml line 2"), "{msg}");
}

#[test]
fn depth_limit_is_exact() {
    let limits = XmlLimits {
        max_depth: 5,
        ..XmlLimits::default()
    };
    // Root + 4 levels = 5: fine; one more is refused (an empty element counts as a level).
    assert!(parse_with_limits(&nested(4), &limits).is_ok());
    assert_eq!(
        limit_of(&nested(5), &limits),
        LimitExceeded::Depth { limit: 5 }
    );
    let empty_at_6 = format!("{HEAD}<a><a><a><a><b/></a></a></a></a>{TAIL}");
    assert_eq!(
        limit_of(&empty_at_6, &limits),
        LimitExceeded::Depth { limit: 5 }
    );
}

#[test]
fn element_count_is_limited() {
    let limits = XmlLimits {
        max_elements: 1000,
        ..XmlLimits::default()
    };
    let many = |n| format!("{HEAD}{}{TAIL}", "<x/>".repeat(n));
    // The root and CoSimulation are 2 elements.
    assert!(parse_with_limits(&many(998), &limits).is_ok());
    assert_eq!(
        limit_of(&many(999), &limits),
        LimitExceeded::Elements { limit: 1000 }
    );
    let e = parse_with_limits(&many(5000), &limits).unwrap_err();
    assert!(e.to_string().contains("element count limit of 1000"), "{e}");
}

#[test]
fn attributes_per_element_are_limited_and_duplicates_refused() {
    let attrs: String = (0..300).map(|i| format!(" a{i}=\"1\"")).collect();
    let xml = format!("{HEAD}<x{attrs}/>{TAIL}");
    assert_eq!(
        limit_of(&xml, &XmlLimits::default()),
        LimitExceeded::Attributes { limit: 256 }
    );
    let dup = format!("{HEAD}<x a=\"1\" b=\"2\" a=\"3\"/>{TAIL}");
    let e = parse(&dup).unwrap_err();
    assert!(matches!(e.kind(), ReadErrorKind::Xml(_)), "{e:?}");
    assert!(e.to_string().contains("duplicate attribute `a`"), "{e}");
}

#[test]
fn a_long_name_is_refused_and_not_echoed() {
    // Issue 15, item 3: a 4 MB variable name.
    let name = "v".repeat(4 << 20);
    let e = parse(&one_variable(&name, "1")).unwrap_err();
    match e.kind() {
        ReadErrorKind::Limit(LimitExceeded::NameLength { len, limit, .. }) => {
            assert_eq!(*len, 4 << 20);
            assert_eq!(*limit, MAX_NAME_LEN);
        }
        other => panic!("{other:?}"),
    }
    let msg = e.to_string();
    assert!(msg.len() < 400, "{} bytes: {msg:.500}", msg.len());
    assert!(msg.contains("name length limit of 4096"), "{msg}");
    assert!(
        msg.contains(&format!("\"{}\"…", "v".repeat(ECHO_LEN))),
        "{msg}"
    );

    // Exactly at the limit is fine.
    let md = parse(&one_variable(&"v".repeat(MAX_NAME_LEN), "1")).unwrap();
    assert_eq!(md.model_variables[0].name.len(), MAX_NAME_LEN);
    // A long element name is a name too.
    let tag = "t".repeat(MAX_NAME_LEN + 1);
    let e = parse(&format!("{HEAD}<{tag}/>{TAIL}")).unwrap_err();
    assert!(e.to_string().contains("element name"), "{e}");
    assert!(e.to_string().len() < 400);
}

#[test]
fn long_values_are_echoed_as_a_bounded_excerpt() {
    // An invalid value of 1 MB (within the attribute length limit) in a variable with a long
    // (legal) name: both are quoted in part.
    let name = "n".repeat(MAX_NAME_LEN);
    let e = parse(&one_variable(&name, &"9".repeat(1 << 20))).unwrap_err();
    assert!(
        matches!(e.kind(), ReadErrorKind::InvalidValue { .. }),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(msg.len() < 500, "{} bytes: {msg:.600}", msg.len());
    assert!(msg.contains(&format!("({} bytes)", 1 << 20)), "{msg}");
    assert!(msg.contains(&format!("({MAX_NAME_LEN} bytes)")), "{msg}");

    let limits = XmlLimits {
        max_attribute_len: 100,
        ..XmlLimits::default()
    };
    let xml = format!("{HEAD}<x description=\"{}\"/>{TAIL}", "d".repeat(101));
    assert!(matches!(
        limit_of(&xml, &limits),
        LimitExceeded::AttributeLength {
            len: 101,
            limit: 100,
            ..
        }
    ));
}

#[test]
fn file_size_is_limited() {
    let limits = XmlLimits {
        max_file_size: 200,
        ..XmlLimits::default()
    };
    let xml = one_variable("x", "1");
    assert!(xml.len() > 200);
    assert_eq!(
        limit_of(&xml, &limits),
        LimitExceeded::FileSize {
            size: xml.len() as u64,
            limit: 200
        }
    );
}

/// An extracted FMU directory whose modelDescription.xml is `md` (no binary: the description
/// is refused first).
fn fmu_dir(md: &[u8]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("modelDescription.xml"), md).unwrap();
    dir
}

#[test]
fn an_oversized_model_description_is_refused_before_it_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let md = dir.path().join("modelDescription.xml");
    // Sparse: 200 MiB that take no disk space and must not be read into memory.
    fs::File::create(&md).unwrap().set_len(200 << 20).unwrap();
    let err = Fmu::open(dir.path()).unwrap_err();
    match &err {
        ImportError::ModelDescription { path, source } => {
            assert_eq!(path, &fs::canonicalize(&md).unwrap());
            assert!(matches!(
                source.kind(),
                ReadErrorKind::Limit(LimitExceeded::FileSize { .. })
            ));
        }
        other => panic!("{other:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("modelDescription.xml"), "{msg}");
    assert!(msg.contains("file size limit of 134217728 bytes"), "{msg}");
}

#[test]
fn a_deeply_nested_fmu_archive_is_refused_on_a_small_stack() {
    // The 350 KB .fmu of the probe: 150,000 levels, deflated.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("deep.fmu");
    let mut zip = zip::ZipWriter::new(fs::File::create(&path).unwrap());
    zip.start_file(
        "modelDescription.xml",
        zip::write::SimpleFileOptions::default(),
    )
    .unwrap();
    zip.write_all(nested(150_000).as_bytes()).unwrap();
    zip.finish().unwrap();
    let err = std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || Fmu::open(&path).unwrap_err().to_string())
        .unwrap()
        .join()
        .unwrap();
    assert!(
        err.contains("deep.fmu") || err.contains("modelDescription.xml"),
        "{err}"
    );
    assert!(err.contains("nesting depth limit"), "{err}");
    // The directory form too.
    let d = fmu_dir(nested(150_000).as_bytes());
    let err = Fmu::open(d.path()).unwrap_err().to_string();
    assert!(err.contains("nesting depth limit"), "{err}");
}
