//! Loading shared libraries, and driving a real (tiny, C) FMU through the safe `FmuInstance` API.
//!
//! The fake FMU (`tests/data/fake_fmu/fake_fmu.c`) is compiled here with the system C compiler
//! (`$CC` or `cc`, which the crate's own build needs anyway). Each test gets its own copy of the
//! `.so` (a distinct file is a distinct library for the dynamic loader), so the C globals the
//! tests read through `fake_counters` are per test even though tests run in parallel.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock};

use fmi2::ffi::{fmi2Status, fmi2StatusKind};
use fmi2::import::library::FUNCTION_NAMES;
use fmi2::import::{
    ErrorStatus, ExtractOptions, FmiError, Fmu, FmuInstance, ImportError, LIBRARY_EXTENSION,
    Library, PLATFORM, Status,
};

// ---------------------------------------------------------------------------------------------
// Loading errors.

#[test]
fn loading_a_non_library_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notalib.so");
    fs::write(&path, "just text").unwrap();
    let err = Library::load(&path).unwrap_err();
    // Refused by the ELF check on Linux, by the loader elsewhere.
    assert!(
        matches!(
            err,
            ImportError::Load { .. } | ImportError::InvalidBinary { .. }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(msg.contains("cannot load shared library"), "{msg}");
    assert!(msg.contains("notalib.so"), "{msg}");

    let err = Library::load(&dir.path().join("missing.so")).unwrap_err();
    assert!(matches!(err, ImportError::Load { .. }), "{err:?}");
}

#[test]
fn a_library_without_fmi_functions_names_the_first_missing_symbol() {
    let libm = Path::new("/lib/x86_64-linux-gnu/libm.so.6");
    let libm = if libm.exists() {
        libm
    } else {
        Path::new("libm.so.6") // found by the loader's search path
    };
    let err = Library::load(libm).unwrap_err();
    match &err {
        ImportError::MissingSymbol { symbol, path, .. } => {
            assert_eq!(*symbol, "fmi2GetTypesPlatform");
            assert_eq!(path, libm);
        }
        other => panic!("{other:?}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("fmi2GetTypesPlatform") && msg.contains("libm"),
        "{msg}"
    );
}

#[test]
fn a_library_missing_one_function_names_it() {
    // The fake FMU without fmi2CancelStep (the symbol libcosim/fmpy users meet most often).
    let src = fs::read_to_string(fake_source()).unwrap().replace(
        "fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, \"fmi2CancelStep\"); }",
        "",
    );
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("partial.c");
    fs::write(&c, src).unwrap();
    let so = dir.path().join("partial.so");
    compile(&c, &so);
    let err = Library::load(&so).unwrap_err();
    assert!(
        matches!(
            err,
            ImportError::MissingSymbol {
                symbol: "fmi2CancelStep",
                ..
            }
        ),
        "{err:?}"
    );
}

/// Issue 15, item 6: a truncated binary was mapped by the loader and the process died of SIGBUS
/// when the missing part was touched. It is refused before `dlopen`, with the reason.
#[cfg(target_os = "linux")]
#[test]
fn a_truncated_binary_is_refused_before_it_is_loaded() {
    let whole = fs::read(fake_so()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (i, keep) in [whole.len() / 2, whole.len() / 20, 40, 3]
        .into_iter()
        .enumerate()
    {
        let so = dir.path().join(format!("cut{i}.{LIBRARY_EXTENSION}"));
        fs::write(&so, &whole[..keep]).unwrap();
        let err = Library::load(&so).unwrap_err();
        let ImportError::InvalidBinary { path, reason } = &err else {
            panic!("{keep} of {} bytes: {err:?}", whole.len());
        };
        assert_eq!(path, &so);
        let expected = if keep < 4 { "ELF magic" } else { "truncated" };
        assert!(reason.contains(expected), "{keep} bytes: {reason}");
        assert!(
            err.to_string().contains("cannot load shared library"),
            "{err}"
        );
    }
    // The same binary whole loads, and a foreign machine type is named.
    Library::load(fake_so()).unwrap();
    let mut foreign = whole.clone();
    foreign[18] = 0x28; // EM_ARM
    foreign[19] = 0;
    let so = dir.path().join(format!("arm.{LIBRARY_EXTENSION}"));
    fs::write(&so, &foreign).unwrap();
    let err = Library::load(&so).unwrap_err().to_string();
    assert!(err.contains("ELF machine 40"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// The fake FMU.

fn fake_source() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fake_fmu/fake_fmu.c")
}

fn compile(src: &Path, out: &Path) {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let status = Command::new(&cc)
        .args(["-shared", "-fPIC", "-O1", "-Wall", "-o"])
        .arg(out)
        .arg(src)
        .status()
        .unwrap_or_else(|e| panic!("cannot run the C compiler {cc:?}: {e}"));
    assert!(status.success(), "{cc} failed on {}", src.display());
}

/// The compiled fake FMU library (once per test process).
fn fake_so() -> &'static Path {
    static SO: OnceLock<PathBuf> = OnceLock::new();
    SO.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fmi2-fake-fmu");
        fs::create_dir_all(&dir).unwrap();
        let tmp = dir.join(format!("Fake.{}.tmp", std::process::id()));
        compile(&fake_source(), &tmp);
        let so = dir.join(format!("Fake.{}.{LIBRARY_EXTENSION}", std::process::id()));
        fs::rename(&tmp, &so).unwrap();
        so
    })
}

/// A fresh extracted FMU directory with its own copy of the binary; `edit` may change the XML.
fn fake_fmu_dir(edit: impl Fn(String) -> String) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let md = fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fake_fmu/modelDescription.xml"),
    )
    .unwrap();
    fs::write(dir.path().join("modelDescription.xml"), edit(md)).unwrap();
    let bin = dir.path().join("binaries").join(PLATFORM);
    fs::create_dir_all(&bin).unwrap();
    fs::copy(fake_so(), bin.join(format!("Fake.{LIBRARY_EXTENSION}"))).unwrap();
    dir
}

/// (instantiated, freed) as counted by this copy of the fake FMU.
fn counters(fmu: &Fmu) -> (i32, i32) {
    // SAFETY (test): the same file is already loaded by the Fmu, so this returns the same handle;
    // `fake_counters` has exactly this signature in fake_fmu.c.
    unsafe {
        let lib = libloading::Library::new(fmu.binary_path()).unwrap();
        let f: libloading::Symbol<unsafe extern "C" fn(*mut i32, *mut i32)> =
            lib.get(b"fake_counters\0").unwrap();
        let (mut a, mut b) = (0, 0);
        f(&mut a, &mut b);
        (a, b)
    }
}

fn initialized(fmu: &Fmu, name: &str) -> FmuInstance {
    let mut inst = fmu.instantiate(name, true).unwrap();
    assert_eq!(
        inst.setup_experiment(Some(1e-6), 0.0, Some(10.0)).unwrap(),
        Status::Ok
    );
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

fn y(inst: &FmuInstance) -> f64 {
    let mut out = [f64::NAN];
    inst.get_real(&[1], &mut out).unwrap();
    out[0]
}

#[test]
fn every_fmi2_function_is_resolved() {
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let lib = fmu.library().unwrap();
    assert_eq!(lib.version(), "2.0");
    assert_eq!(lib.types_platform(), "default");
    assert_eq!(FUNCTION_NAMES.len(), 34);
    assert!(
        std::sync::Arc::ptr_eq(&lib, &fmu.library().unwrap()),
        "loaded once"
    );
}

#[test]
fn lifecycle_values_and_status_queries() {
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let mut inst = fmu.instantiate("plant one", true).unwrap();
    assert_eq!(inst.name(), "plant one");
    let log = inst.last_log_messages();
    let first = &log[0];
    assert_eq!(first.instance_name, "plant one");
    assert_eq!(first.status, fmi2Status::fmi2OK);
    assert_eq!(first.category, "logAll");
    assert!(
        first
            .message
            .contains("instantiated plant one, visible=0, logging=1"),
        "{first}"
    );
    assert!(
        first
            .message
            .ends_with(&format!("resources {}", fmu.resource_uri())),
        "{first}"
    );

    inst.setup_experiment(None, 0.0, None).unwrap();
    assert!(
        inst.last_log_messages()
            .last()
            .unwrap()
            .message
            .contains("setup tolerance 0 0 start 0 stop 0 0")
    );
    inst.enter_initialization_mode().unwrap();
    let u = inst.value_reference("u").unwrap();
    inst.set_real(&[u], &[3.0]).unwrap();
    inst.exit_initialization_mode().unwrap();
    assert_eq!(y(&inst), 6.0);

    let mut both = [0.0; 3];
    inst.get_real(&[0, 1, 2], &mut both).unwrap();
    assert_eq!(both, [3.0, 6.0, 2.0]);

    assert_eq!(inst.do_step(0.0, 0.5, true).unwrap(), Status::Ok);
    assert_eq!(y(&inst), 2.0 * 3.0 * 0.5);
    assert_eq!(inst.last_successful_time().unwrap(), 0.5);
    assert!(!inst.terminated().unwrap());
    assert_eq!(
        inst.get_status(fmi2StatusKind::fmi2DoStepStatus).unwrap(),
        fmi2Status::fmi2OK
    );
    assert_eq!(
        inst.get_string_status(fmi2StatusKind::fmi2PendingStatus)
            .unwrap(),
        "fake"
    );

    let mut n = [0];
    inst.get_integer(&[0], &mut n).unwrap();
    assert_eq!(n, [3]);
    inst.set_integer(&[0], &[-5]).unwrap();
    inst.get_integer(&[0], &mut n).unwrap();
    assert_eq!(n, [-5]);

    let mut flag = [true];
    inst.get_boolean(&[0], &mut flag).unwrap();
    assert_eq!(flag, [false]);
    inst.set_boolean(&[0], &[true]).unwrap();
    inst.get_boolean(&[0], &mut flag).unwrap();
    assert_eq!(flag, [true], "non-zero fmi2Boolean (7) reads as true");

    assert_eq!(inst.get_string(&[0]).unwrap(), ["hello"]);
    inst.set_string(&[0], &["wörld"]).unwrap();
    assert_eq!(inst.get_string(&[0]).unwrap(), ["wörld"]);
    let err = inst.set_string(&[0], &["a\0b"]).unwrap_err();
    assert!(err.to_string().contains("NUL"), "{err}");

    inst.set_debug_logging(true, &["logAll", "logStatusError"])
        .unwrap();
    assert!(
        inst.last_log_messages()
            .last()
            .unwrap()
            .message
            .contains("debug logging on with 2 categories, first logAll")
    );

    for k in 1..30 {
        inst.do_step(k as f64 * 0.5, 0.5, true).unwrap();
    }
    assert!(inst.terminated().unwrap(), "time 15 >= 10");
    inst.terminate().unwrap();
    inst.reset().unwrap();
    let mut uv = [0.0];
    inst.get_real(&[u], &mut uv).unwrap();
    assert_eq!(uv, [1.0], "start value after reset");

    assert_eq!(counters(&fmu), (1, 0));
    drop(inst);
    assert_eq!(counters(&fmu), (1, 1), "fmi2FreeInstance on drop");
}

fn expect_error(
    r: Result<Status, FmiError>,
    function: &str,
    status: ErrorStatus,
    text: &str,
) -> FmiError {
    let err = r.unwrap_err();
    assert_eq!(err.function, function, "{err}");
    assert_eq!(err.status, status, "{err}");
    assert!(
        err.log.iter().any(|r| r.message.contains(text)),
        "log lacks {text:?}: {err}"
    );
    let msg = err.to_string();
    assert!(msg.contains(function) && msg.contains(text), "{msg}");
    err
}

#[test]
fn warnings_errors_and_discards() {
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let mut inst = initialized(&fmu, "errs");

    assert_eq!(inst.set_real(&[0], &[13.0]).unwrap(), Status::Warning);
    assert_eq!(
        inst.last_log_messages().last().unwrap().status,
        fmi2Status::fmi2Warning
    );

    let err = expect_error(
        inst.do_step(0.0, 0.0, true),
        "fmi2DoStep",
        ErrorStatus::Error,
        "step size 0 must be positive",
    );
    assert_eq!(err.instance_name, "errs");
    let msg = err.to_string();
    assert!(
        msg.contains("fmi2DoStep failed with fmi2Error on instance \"errs\""),
        "{msg}"
    );
    assert!(msg.contains("[fmi2Error] errs logStatusError:"), "{msg}");

    expect_error(
        inst.do_step(0.0, 2.0, true),
        "fmi2DoStep",
        ErrorStatus::Discard,
        "step 2 too long",
    );
    let mut out = [0.0];
    expect_error(
        inst.get_real(&[99], &mut out),
        "fmi2GetReal",
        ErrorStatus::Error,
        "unknown value reference 99",
    );
    expect_error(
        inst.cancel_step(),
        "fmi2CancelStep",
        ErrorStatus::Error,
        "fmi2CancelStep is not supported",
    );
    let mut d = [0.0];
    expect_error(
        inst.get_directional_derivative(&[1], &[0], &[1.0], &mut d),
        "fmi2GetDirectionalDerivative",
        ErrorStatus::Error,
        "not supported",
    );
    let err = inst
        .get_integer_status(fmi2StatusKind::fmi2DoStepStatus)
        .unwrap_err();
    assert_eq!(err.status, ErrorStatus::Invalid(17));
    // Errors are not sticky in the importer: the FMU decides what works after an error.
    inst.do_step(0.0, 0.1, true).unwrap();
}

#[test]
fn long_log_messages_are_complete() {
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let mut inst = initialized(&fmu, "long");
    inst.set_string(&[0], &["long"]).unwrap();
    let last = inst.last_log_messages().pop().unwrap();
    assert_eq!(last.message.len(), 5002);
    assert_eq!(last.message, format!("[{}]", "L".repeat(5000)));
}

#[test]
fn fmu_state_get_set_serialize() {
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let mut inst = initialized(&fmu, "state");
    inst.do_step(0.0, 0.5, true).unwrap();
    let mut saved = inst.get_fmu_state().unwrap();
    let y_saved = y(&inst);
    inst.do_step(0.5, 0.5, false).unwrap();
    assert_ne!(y(&inst), y_saved);
    inst.set_fmu_state(&saved).unwrap();
    assert_eq!(y(&inst), y_saved);
    assert_eq!(inst.last_successful_time().unwrap(), 0.5);

    let bytes = inst.serialize_fmu_state(&saved).unwrap();
    assert_eq!(&bytes[..4], &0x46414b45u32.to_ne_bytes());
    inst.do_step(0.5, 0.5, false).unwrap();
    inst.update_fmu_state(&mut saved).unwrap();
    let restored = inst.deserialize_fmu_state(&bytes).unwrap();
    inst.set_fmu_state(&restored).unwrap();
    assert_eq!(y(&inst), y_saved);
    inst.set_fmu_state(&saved).unwrap();
    assert_eq!(inst.last_successful_time().unwrap(), 1.0);
    inst.free_fmu_state(restored).unwrap();
    inst.free_fmu_state(saved).unwrap();

    let err = inst.deserialize_fmu_state(&bytes[..7]).unwrap_err();
    assert_eq!(err.status, ErrorStatus::Error);
    assert!(err.to_string().contains("7 bytes"), "{err}");
    let mut garbage = bytes.clone();
    garbage[0] ^= 0xff;
    let err = inst.deserialize_fmu_state(&garbage).unwrap_err();
    assert!(err.to_string().contains("bad magic"), "{err}");

    // A state can only go back to the instance that made it.
    let mut other = initialized(&fmu, "other");
    let theirs = other.get_fmu_state().unwrap();
    let err = inst.set_fmu_state(&theirs).unwrap_err();
    assert!(err.to_string().contains("another instance"), "{err}");
    other.free_fmu_state(theirs).unwrap();
}

#[test]
fn fatal_stops_all_calls_and_skips_free() {
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let mut a = initialized(&fmu, "a");
    let b = initialized(&fmu, "b");
    a.set_real(&[0], &[666.0]).unwrap();
    expect_error(
        a.do_step(0.0, 0.1, true),
        "fmi2DoStep",
        ErrorStatus::Fatal,
        "the number of the beast at t=0",
    );
    assert!(fmu.library().unwrap().is_fatal());
    let mut out = [0.0];
    for inst in [&a, &b] {
        let err = inst.get_real(&[1], &mut out).unwrap_err();
        assert_eq!(err.status, ErrorStatus::Fatal);
        assert!(
            err.detail.as_deref().unwrap().contains("not called"),
            "{err}"
        );
    }
    let err = fmu.instantiate("c", false).unwrap_err();
    assert!(
        matches!(&err, ImportError::Fmi(e) if e.status == ErrorStatus::Fatal),
        "{err:?}"
    );
    drop(a);
    drop(b);
    assert_eq!(
        counters(&fmu),
        (2, 0),
        "no fmi2FreeInstance after fmi2Fatal"
    );
}

#[test]
fn booleans_beyond_one_stack_chunk_are_all_converted() {
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let mut safe = initialized(&fmu, "safe");
    // More Booleans than one stack chunk: passed in several calls, all converted (on the
    // stack, no allocation per call).
    let many = vec![0u32; 150];
    safe.set_boolean(&many, &[true; 150]).unwrap();
    let mut out = vec![false; 150];
    assert_eq!(safe.get_boolean(&many, &mut out).unwrap(), Status::Ok);
    assert!(out.iter().all(|&b| b));
    let mut bad = many.clone();
    bad[100] = 5;
    expect_error(
        safe.get_boolean(&bad, &mut out),
        "fmi2GetBoolean",
        ErrorStatus::Error,
        "unknown value reference 5",
    );
}

#[test]
fn wrong_guid_instantiation_fails_with_the_fmus_message() {
    let dir = fake_fmu_dir(|s| s.replace("000000000001}", "000000000002}"));
    let fmu = Fmu::open(dir.path()).unwrap();
    let err = fmu.instantiate("g", false).unwrap_err();
    let ImportError::Fmi(e) = &err else {
        panic!("{err:?}")
    };
    assert_eq!(e.function, "fmi2Instantiate");
    assert_eq!(e.detail.as_deref(), Some("returned NULL"));
    assert!(
        e.log[0]
            .message
            .contains("wrong GUID {fake-fmu-0000-0000-0000-000000000002}"),
        "{err}"
    );
    assert_eq!(fmu.library().unwrap().live_instances(), 0);
    let err = fmu.instantiate("bad\0name", false).unwrap_err();
    assert!(matches!(err, ImportError::InvalidString { .. }), "{err:?}");
}

#[test]
fn only_once_per_process_is_enforced() {
    let dir = fake_fmu_dir(|s| {
        s.replace(
            "canHandleVariableCommunicationStepSize",
            "canBeInstantiatedOnlyOncePerProcess=\"true\" canHandleVariableCommunicationStepSize",
        )
    });
    let fmu = Fmu::open(dir.path()).unwrap();
    let first = fmu.instantiate("one", false).unwrap();
    let err = fmu.instantiate("two", false).unwrap_err();
    assert!(
        matches!(err, ImportError::OnlyOncePerProcess { .. }),
        "{err:?}"
    );
    drop(first);
    fmu.instantiate("three", false).unwrap();
}

#[test]
fn instances_are_independent_send_and_keep_the_fmu_alive() {
    fn assert_send<T: Send>() {}
    assert_send::<FmuInstance>();
    assert_send::<Fmu>();

    let dir = tempfile::tempdir().unwrap();
    // Zip the fake FMU so that it is extracted to a temporary directory.
    let src = fake_fmu_dir(|s| s);
    let fmu_path = dir.path().join("Fake.fmu");
    {
        use std::io::Write;
        let mut zip = zip::ZipWriter::new(fs::File::create(&fmu_path).unwrap());
        let opts = zip::write::SimpleFileOptions::default();
        zip.start_file("modelDescription.xml", opts).unwrap();
        zip.write_all(&fs::read(src.path().join("modelDescription.xml")).unwrap())
            .unwrap();
        zip.start_file(
            format!("binaries/{PLATFORM}/Fake.{LIBRARY_EXTENSION}"),
            opts,
        )
        .unwrap();
        zip.write_all(
            &fs::read(
                src.path()
                    .join(format!("binaries/{PLATFORM}/Fake.{LIBRARY_EXTENSION}")),
            )
            .unwrap(),
        )
        .unwrap();
        zip.finish().unwrap();
    }
    let options = ExtractOptions {
        temp_parent: Some(dir.path().to_owned()),
        ..ExtractOptions::default()
    };
    let fmu = Fmu::open_with(&fmu_path, &options).unwrap();
    let extracted = fmu.dir().to_owned();
    let mut a = initialized(&fmu, "a");
    let mut b = initialized(&fmu, "b");
    drop(fmu);
    assert!(extracted.exists(), "kept while instances live");

    a.set_real(&[0], &[10.0]).unwrap();
    let handle = std::thread::spawn(move || {
        a.do_step(0.0, 0.5, true).unwrap();
        y(&a)
    });
    b.do_step(0.0, 0.5, true).unwrap();
    assert_eq!(handle.join().unwrap(), 2.0 * 10.0 * 0.5);
    assert_eq!(y(&b), 2.0 * 1.0 * 0.5);
    drop(b);
    assert!(!extracted.exists(), "removed with the last instance");
}

// ---------------------------------------------------------------------------------------------
// Routing to the `log` crate.

struct Capture(Mutex<Vec<(log::Level, String, String)>>);

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata<'_>) -> bool {
        true
    }
    fn log(&self, record: &log::Record<'_>) {
        self.0.lock().unwrap().push((
            record.level(),
            record.target().to_owned(),
            record.args().to_string(),
        ));
    }
    fn flush(&self) {}
}

static CAPTURE: Capture = Capture(Mutex::new(Vec::new()));

#[test]
fn messages_reach_the_log_crate() {
    log::set_logger(&CAPTURE).unwrap();
    log::set_max_level(log::LevelFilter::Trace);
    let dir = fake_fmu_dir(|s| s);
    let fmu = Fmu::open(dir.path()).unwrap();
    let mut inst = initialized(&fmu, "logged instance");
    let _ = inst.do_step(0.0, -1.0, true);
    let records = CAPTURE.0.lock().unwrap();
    let mine: Vec<_> = records
        .iter()
        .filter(|(_, _, m)| m.contains("logged instance"))
        .collect();
    assert!(mine.iter().all(|(_, t, _)| t == "fmu"));
    assert!(
        mine.iter()
            .any(|(l, _, m)| *l == log::Level::Info && m.contains("instantiated")),
        "{mine:?}"
    );
    assert!(
        mine.iter().any(|(l, _, m)| *l == log::Level::Error
            && m.contains("logStatusError")
            && m.contains("step size -1 must be positive")),
        "{mine:?}"
    );
}
