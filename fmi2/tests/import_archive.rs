//! Opening FMU archives: extraction safety (hostile entries write nothing anywhere), limits, and
//! clear errors for a missing file, a non-zip, a zip without modelDescription.xml, a missing
//! binary, a bad description.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use fmi2::import::{Archive, ExtractOptions, Fmu, ImportError, LIBRARY_EXTENSION, PLATFORM};
use zip::write::SimpleFileOptions;

const MD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Z" guid="{z}">
  <CoSimulation modelIdentifier="Z"/>
  <ModelVariables>
    <ScalarVariable name="controller var" valueReference="7" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

enum Entry<'a> {
    File(&'a str, &'a [u8]),
    Dir(&'a str),
    Symlink(&'a str, &'a str),
}

fn write_zip(path: &Path, entries: &[Entry<'_>]) {
    let file = fs::File::create(path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for e in entries {
        match e {
            Entry::File(name, data) => {
                zip.start_file(*name, options).unwrap();
                zip.write_all(data).unwrap();
            }
            Entry::Dir(name) => zip.add_directory(*name, options).unwrap(),
            Entry::Symlink(name, target) => zip.add_symlink(*name, *target, options).unwrap(),
        }
    }
    zip.finish().unwrap();
}

fn binary_name() -> String {
    format!("binaries/{PLATFORM}/Z.{LIBRARY_EXTENSION}")
}

/// A scratch area with an (initially empty) extraction parent inside it.
struct Scratch {
    base: tempfile::TempDir,
}

impl Scratch {
    fn new() -> Scratch {
        let base = tempfile::tempdir().unwrap();
        fs::create_dir(base.path().join("work")).unwrap();
        Scratch { base }
    }
    fn path(&self, name: &str) -> PathBuf {
        self.base.path().join(name)
    }
    fn options(&self) -> ExtractOptions {
        ExtractOptions {
            temp_parent: Some(self.path("work")),
            ..ExtractOptions::default()
        }
    }
    /// Everything under the base directory except the given zip files.
    fn listing(&self) -> Vec<String> {
        let mut out = Vec::new();
        fn walk(dir: &Path, base: &Path, out: &mut Vec<String>) {
            for e in fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                out.push(p.strip_prefix(base).unwrap().display().to_string());
                if p.is_dir() && !p.is_symlink() {
                    walk(&p, base, out);
                }
            }
        }
        walk(self.base.path(), self.base.path(), &mut out);
        out.retain(|p| !p.ends_with(".fmu"));
        out.sort();
        out
    }
}

#[test]
fn good_archive_extracts_and_cleans_up() {
    let s = Scratch::new();
    let fmu_path = s.path("good.fmu");
    write_zip(
        &fmu_path,
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::Dir("binaries/"),
            Entry::File(&binary_name(), b"not really a library"),
            Entry::File("resources/data.txt", b"hello"),
            Entry::File("./documentation\\index.html", b"<html/>"),
        ],
    );
    let archive = Archive::open_with(&fmu_path, &s.options()).unwrap();
    assert!(archive.is_temporary());
    let root = archive.root().to_owned();
    assert!(root.starts_with(fs::canonicalize(s.path("work")).unwrap()));
    assert_eq!(
        fs::read_to_string(root.join("resources/data.txt")).unwrap(),
        "hello"
    );
    assert!(root.join("documentation/index.html").is_file());
    assert_eq!(
        archive.model_description_path(),
        root.join("modelDescription.xml")
    );
    drop(archive);
    assert!(!root.exists(), "temporary directory removed on drop");
    assert_eq!(s.listing(), ["work"]);
}

#[test]
fn fmu_open_knows_binary_resources_and_variables() {
    let s = Scratch::new();
    // A space and a non-ASCII character in the path, to see the URI percent-encoded.
    let parent = s.path("work/with space é");
    fs::create_dir(&parent).unwrap();
    let fmu_path = s.path("z.fmu");
    write_zip(
        &fmu_path,
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File(&binary_name(), b"\x7fELF not really"),
        ],
    );
    let options = ExtractOptions {
        temp_parent: Some(parent.clone()),
        ..ExtractOptions::default()
    };
    let fmu = Fmu::open_with(&fmu_path, &options).unwrap();
    assert_eq!(fmu.model_identifier(), "Z");
    assert_eq!(fmu.model_description().guid, "{z}");
    assert_eq!(fmu.binary_path(), fmu.dir().join(binary_name()));
    assert_eq!(fmu.resources_dir(), fmu.dir().join("resources"));
    let uri = fmu.resource_uri();
    assert!(uri.starts_with("file:///"), "{uri}");
    assert!(uri.contains("/with%20space%20%C3%A9/"), "{uri}");
    assert!(uri.ends_with("/resources"), "{uri}");
    assert_eq!(fmu.value_reference("controller var").unwrap(), 7);
    assert!(fmu.variable("controller var").is_some());
    let err = fmu.value_reference("nope").unwrap_err();
    assert!(matches!(err, ImportError::UnknownVariable { .. }));
    assert!(err.to_string().contains("\"nope\""), "{err}");

    // The library is loaded lazily; this one is garbage, so loading fails, naming the file.
    let err = fmu.instantiate("i", false).unwrap_err();
    match &err {
        // Refused by the ELF check before the loader where there is one.
        ImportError::Load { path, .. } | ImportError::InvalidBinary { path, .. } => {
            assert_eq!(path, fmu.binary_path())
        }
        other => panic!("{other:?}"),
    }
    let dir = fmu.dir().to_owned();
    drop(fmu);
    assert!(!dir.exists());
}

#[test]
fn extracted_directory_is_used_in_place() {
    let s = Scratch::new();
    let dir = s.path("unpacked");
    fs::create_dir_all(dir.join(format!("binaries/{PLATFORM}"))).unwrap();
    fs::write(dir.join("modelDescription.xml"), MD).unwrap();
    fs::write(dir.join(binary_name()), b"x").unwrap();
    let fmu = Fmu::open(&dir).unwrap();
    assert_eq!(fmu.dir(), fs::canonicalize(&dir).unwrap());
    drop(fmu);
    assert!(dir.join("modelDescription.xml").exists(), "never removed");

    let empty = s.path("empty");
    fs::create_dir(&empty).unwrap();
    assert!(matches!(
        Archive::open(&empty).unwrap_err(),
        ImportError::MissingModelDescription { .. }
    ));
}

fn assert_refused(entries: &[Entry<'_>], reason_part: &str) {
    let s = Scratch::new();
    let fmu_path = s.path("evil.fmu");
    write_zip(&fmu_path, entries);
    let err = Archive::open_with(&fmu_path, &s.options()).unwrap_err();
    match &err {
        ImportError::UnsafeEntry { reason, .. } => {
            assert!(reason.contains(reason_part), "{err}")
        }
        other => panic!("expected UnsafeEntry ({reason_part}), got {other:?}"),
    }
    assert!(err.to_string().contains("evil"), "{err}");
    // Nothing written anywhere: not the target, not even the temporary directory.
    assert_eq!(s.listing(), ["work"], "{err}");
}

#[test]
fn parent_directory_entry_is_refused() {
    assert_refused(
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File("../evil", b"gotcha"),
        ],
        "..",
    );
    assert_refused(
        &[
            Entry::File("resources/../../evil", b"gotcha"),
            Entry::File("modelDescription.xml", MD.as_bytes()),
        ],
        "..",
    );
    assert_refused(
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File("..\\evil", b"gotcha"),
        ],
        "..",
    );
}

#[test]
fn absolute_entry_is_refused() {
    let s = Scratch::new();
    let target = s.path("abs_evil");
    let name = target.to_str().unwrap().to_owned();
    let fmu_path = s.path("evil.fmu");
    write_zip(
        &fmu_path,
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File(&name, b"gotcha"),
        ],
    );
    let err = Archive::open_with(&fmu_path, &s.options()).unwrap_err();
    assert!(
        matches!(err, ImportError::UnsafeEntry { reason, .. } if reason.contains("absolute")),
        "{err:?}"
    );
    assert!(!target.exists());
    assert_eq!(s.listing(), ["work"]);

    assert_refused(
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File("C:/evil", b"gotcha"),
        ],
        "absolute",
    );
}

#[test]
fn symlink_entry_is_refused() {
    assert_refused(
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::Symlink("resources", "/etc"),
            Entry::File("resources/evil", b"gotcha"),
        ],
        "symbolic link",
    );
}

#[test]
fn size_and_entry_limits() {
    let s = Scratch::new();
    let fmu_path = s.path("big.fmu");
    let big = vec![0u8; 100_000];
    write_zip(
        &fmu_path,
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File("resources/zeros.bin", &big),
        ],
    );
    let options = ExtractOptions {
        max_total_size: 50_000,
        ..s.options()
    };
    let err = Archive::open_with(&fmu_path, &options).unwrap_err();
    assert!(
        matches!(err, ImportError::TooLarge { limit: 50_000, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("50000"), "{err}");
    assert_eq!(s.listing(), ["work"]);

    let options = ExtractOptions {
        max_entries: 1,
        ..s.options()
    };
    let err = Archive::open_with(&fmu_path, &options).unwrap_err();
    assert!(
        matches!(
            err,
            ImportError::TooManyEntries {
                count: 2,
                limit: 1,
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(s.listing(), ["work"]);

    // Within the limits it extracts.
    let options = ExtractOptions {
        max_total_size: 200_000,
        max_entries: 2,
        ..s.options()
    };
    let a = Archive::open_with(&fmu_path, &options).unwrap();
    assert_eq!(
        fs::metadata(a.root().join("resources/zeros.bin"))
            .unwrap()
            .len(),
        100_000
    );
}

#[test]
fn missing_file_non_zip_and_no_model_description() {
    let s = Scratch::new();
    let missing = s.path("missing.fmu");
    let err = Fmu::open(&missing).unwrap_err();
    assert!(matches!(err, ImportError::NotFound { .. }), "{err:?}");
    assert!(err.to_string().contains("missing.fmu"), "{err}");

    let text = s.path("text.fmu");
    fs::write(&text, "this is not a zip file").unwrap();
    let err = Fmu::open_with(&text, &s.options()).unwrap_err();
    assert!(matches!(err, ImportError::NotZip { .. }), "{err:?}");
    assert!(err.to_string().contains("not a zip"), "{err}");

    let no_md = s.path("nomd.fmu");
    write_zip(&no_md, &[Entry::File("binaries/linux64/Z.so", b"x")]);
    let err = Fmu::open_with(&no_md, &s.options()).unwrap_err();
    assert!(
        matches!(err, ImportError::MissingModelDescription { .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("modelDescription.xml"), "{err}");
    // A modelDescription.xml that is not at the root does not count.
    write_zip(
        &no_md,
        &[Entry::File("Z/modelDescription.xml", MD.as_bytes())],
    );
    assert!(matches!(
        Fmu::open_with(&no_md, &s.options()).unwrap_err(),
        ImportError::MissingModelDescription { .. }
    ));
    assert_eq!(s.listing(), ["work"]);
}

#[test]
fn missing_binary_bad_description_and_no_cosimulation() {
    let s = Scratch::new();
    let p = s.path("nobin.fmu");
    write_zip(&p, &[Entry::File("modelDescription.xml", MD.as_bytes())]);
    let err = Fmu::open_with(&p, &s.options()).unwrap_err();
    match &err {
        ImportError::MissingBinary { path } => {
            assert!(path.ends_with(binary_name()), "{}", path.display())
        }
        other => panic!("{other:?}"),
    }
    assert!(err.to_string().contains(&binary_name()), "{err}");

    let bad = MD.replace("valueReference=\"7\" ", "");
    write_zip(&p, &[Entry::File("modelDescription.xml", bad.as_bytes())]);
    let err = Fmu::open_with(&p, &s.options()).unwrap_err();
    assert!(
        matches!(err, ImportError::ModelDescription { .. }),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("valueReference") && msg.contains("line 5"),
        "{msg}"
    );

    let me = MD.replace("<CoSimulation", "<ModelExchange");
    write_zip(&p, &[Entry::File("modelDescription.xml", me.as_bytes())]);
    let err = Fmu::open_with(&p, &s.options()).unwrap_err();
    assert!(
        matches!(err, ImportError::NotCoSimulation { .. }),
        "{err:?}"
    );

    let sneaky = MD.replace("modelIdentifier=\"Z\"", "modelIdentifier=\"../../x\"");
    write_zip(
        &p,
        &[Entry::File("modelDescription.xml", sneaky.as_bytes())],
    );
    let err = Fmu::open_with(&p, &s.options()).unwrap_err();
    assert!(
        matches!(err, ImportError::InvalidModelIdentifier { .. }),
        "{err:?}"
    );

    write_zip(&p, &[Entry::File("modelDescription.xml", b"\xff\xfe<\x00")]);
    let err = Fmu::open_with(&p, &s.options()).unwrap_err();
    assert!(matches!(err, ImportError::NotUtf8 { .. }), "{err:?}");
    assert_eq!(s.listing(), ["work"]);
}

/// Set the uncompressed size of entry `name` in both its local and its central directory header
/// (a lying archive: what zip bombs do).
fn patch_declared_size(path: &Path, name: &str, size: u32) {
    let mut bytes = fs::read(path).unwrap();
    let find = |bytes: &[u8], sig: &[u8], name_at: usize| -> Vec<usize> {
        (0..bytes.len() - name_at - name.len())
            .filter(|&i| {
                bytes[i..].starts_with(sig) && bytes[i + name_at..].starts_with(name.as_bytes())
            })
            .collect()
    };
    let local = find(&bytes, b"PK\x03\x04", 30);
    let central = find(&bytes, b"PK\x01\x02", 46);
    assert_eq!((local.len(), central.len()), (1, 1), "{name}");
    bytes[local[0] + 22..local[0] + 26].copy_from_slice(&size.to_le_bytes());
    bytes[central[0] + 24..central[0] + 28].copy_from_slice(&size.to_le_bytes());
    fs::write(path, bytes).unwrap();
}

/// Issue 15, item 10: declared sizes are checked before anything is written, and an entry that
/// inflates past its declared size is stopped there (a bomb wrote 4 GiB before the total cap).
#[test]
fn declared_sizes_are_checked_first_and_enforced_while_inflating() {
    let s = Scratch::new();
    let zeros = vec![0u8; 1 << 20];

    // Declares 3 GiB: refused before the temporary directory is even made.
    let declared_big = s.path("declared.fmu");
    write_zip(
        &declared_big,
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File("resources/zeros.bin", &zeros),
        ],
    );
    patch_declared_size(&declared_big, "resources/zeros.bin", 3 << 30);
    let err = Archive::open_with(&declared_big, &s.options()).unwrap_err();
    assert!(
        matches!(err, ImportError::TooLarge { limit, .. } if limit == 1 << 30),
        "{err:?}"
    );
    assert_eq!(s.listing(), ["work"]);

    // Declares 10 bytes, inflates to 1 MiB: stopped after 11 bytes, everything removed.
    let lying = s.path("lying.fmu");
    write_zip(
        &lying,
        &[
            Entry::File("modelDescription.xml", MD.as_bytes()),
            Entry::File("resources/zeros.bin", &zeros),
        ],
    );
    patch_declared_size(&lying, "resources/zeros.bin", 10);
    let err = Archive::open_with(&lying, &s.options()).unwrap_err();
    match &err {
        ImportError::UnsafeEntry { entry, reason, .. } => {
            assert_eq!(entry, "resources/zeros.bin");
            assert_eq!(*reason, "inflates to more than its declared size");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(s.listing(), ["work"]);
}

#[test]
fn any_archive_can_be_extracted_with_the_same_checks() {
    let s = Scratch::new();
    let ssp = s.path("system.fmu");
    write_zip(&ssp, &[Entry::File("SystemStructure.ssd", b"<x/>")]);
    let (dir, root) =
        fmi2::import::extract_zip(&ssp, &s.options(), "ssp-", "SystemStructure.ssd").unwrap();
    assert_eq!(fs::read(root.join("SystemStructure.ssd")).unwrap(), b"<x/>");
    drop(dir);
    assert!(!root.exists());
    let err = fmi2::import::extract_zip(&ssp, &s.options(), "ssp-", "Other.ssd").unwrap_err();
    assert!(
        matches!(&err, ImportError::MissingEntry { entry, .. } if entry == "Other.ssd"),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        format!("{}: no Other.ssd at the root of the archive", ssp.display())
    );
    assert_eq!(s.listing(), ["work"]);
}
