//! Support for FMU crates' own tests: open the `cdylib` that cargo just built for the test run
//! as an FMU, without packaging (`cargo test` alone must be enough to test an FMU through its C
//! ABI and our importer).

use crate::import::{Fmu, ImportError, LIBRARY_EXTENSION, PLATFORM};
pub mod call_fuzz;
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub mod load_cycles;
use std::path::{Path, PathBuf};

/// The directory cargo builds libraries into for the running test (`target/<profile>`), found
/// from the test executable (`target/<profile>/deps/<test>`).
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable has a path");
    let deps = exe
        .parent()
        .expect("test executables live in target/<profile>/deps");
    deps.parent()
        .expect("target/<profile> exists")
        .to_path_buf()
}

/// An FMU made from the test build: `modelDescription.xml` = `xml`, the binary
/// `target/<profile>/lib<lib_stem>.so` as `binaries/<platform>/<model_identifier>.so`, and
/// `resources` in `resources/`. `crate_dir` is the FMU crate's manifest directory (its sources,
/// with those of the crates an FMU is built from, must not be newer than the library). Zipped into a temporary `.fmu` and opened with [`Fmu::open`],
/// so it is extracted (and later removed) exactly like a shipped FMU.
pub fn fmu_from_cdylib(
    crate_dir: &Path,
    lib_stem: &str,
    model_identifier: &str,
    xml: &str,
    resources: &[&Path],
) -> Result<Fmu, ImportError> {
    use std::io::Write;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source: std::io::Error| ImportError::Io { path, source }
    };
    let dir = tempfile::tempdir().map_err(io(&std::env::temp_dir()))?;
    let fmu_path = dir.path().join(format!("{model_identifier}.fmu"));
    let lib = profile_dir().join(format!("lib{lib_stem}.{LIBRARY_EXTENSION}"));
    check_fresh(&lib, crate_dir)?;
    let binary = std::fs::read(&lib).map_err(io(&lib))?;
    let file = std::fs::File::create(&fmu_path).map_err(io(&fmu_path))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .unix_permissions(0o755);
    let zerr = |e: zip::result::ZipError| std::io::Error::other(e.to_string());
    let mut add = |name: String, data: &[u8]| -> std::io::Result<()> {
        zip.start_file(name, opts).map_err(zerr)?;
        zip.write_all(data)
    };
    add("modelDescription.xml".into(), xml.as_bytes()).map_err(io(&fmu_path))?;
    add(
        format!("binaries/{PLATFORM}/{model_identifier}.{LIBRARY_EXTENSION}"),
        &binary,
    )
    .map_err(io(&fmu_path))?;
    for r in resources {
        let data = std::fs::read(r).map_err(io(r))?;
        let name = r
            .file_name()
            .expect("resource files have names")
            .to_string_lossy();
        add(format!("resources/{name}"), &data).map_err(io(r))?;
    }
    zip.finish().map_err(zerr).map_err(io(&fmu_path))?;
    Fmu::open(&fmu_path)
}

/// `cargo test` builds a package's rlib for the test binary but not necessarily its cdylib (and
/// dev-dependencies may change the rlib's features), so the shared library may be missing or
/// older than the code under test. Refuse it when a Rust source it is built from (the FMU
/// crate's, `fmi2`'s, `dynamics`') is newer, with the command that fixes it (`cargo xtask test` builds the cdylibs first).
fn check_fresh(lib: &Path, crate_dir: &Path) -> Result<(), ImportError> {
    let stale = |why: String| ImportError::Io {
        path: lib.to_path_buf(),
        source: std::io::Error::other(format!(
            "{why}; build it first with `cargo build{} -p <the FMU crate>` (cargo xtask test \
             does this)",
            if profile_dir().ends_with("release") {
                " --release"
            } else {
                ""
            }
        )),
    };
    let so_time = std::fs::metadata(lib)
        .and_then(|m| m.modified())
        .map_err(|_| stale(format!("{} does not exist", lib.display())))?;
    // target/<profile> → the workspace root.
    let Some(root) = profile_dir()
        .parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
    else {
        return Ok(());
    };
    let mut newest: Option<(std::time::SystemTime, PathBuf)> = None;
    let mut stack: Vec<PathBuf> = vec![
        root.join("fmi2/src"),
        root.join("dynamics/src"),
        root.join("controller/src"),
        root.join("environments/src"),
        root.join("fmu-plant/src"),
        root.join("fmu-controller/src"),
        crate_dir.join("src"),
    ];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let path = e.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|x| x == "rs")
                && let Ok(t) = e.metadata().and_then(|m| m.modified())
                && newest.as_ref().is_none_or(|(n, _)| t > *n)
            {
                newest = Some((t, path));
            }
        }
    }
    match newest {
        Some((t, path)) if t > so_time => Err(stale(format!(
            "{} is older than {}",
            lib.display(),
            path.display()
        ))),
        _ => Ok(()),
    }
}

thread_local! {
    /// Allocations made by this thread under [`CountingAllocator`] (const-initialised, no
    /// destructor: touching it never allocates).
    static ALLOCATIONS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// A global allocator for allocation-counting tests: forwards every call to the system
/// allocator and counts the allocations (and reallocations) of the calling thread, so other test
/// threads do not disturb a count. Install it in a test binary with
/// `#[global_allocator] static A: fmi2::testing::CountingAllocator = fmi2::testing::CountingAllocator;`
/// and read [`allocations_on_this_thread`] before and after the code under test.
pub struct CountingAllocator;

fn count_one() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// thread-local `Cell` accessed with `try_with`, which neither allocates nor panics.
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: std::alloc::Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

/// Allocations the calling thread has made under [`CountingAllocator`] so far.
pub fn allocations_on_this_thread() -> u64 {
    ALLOCATIONS.try_with(std::cell::Cell::get).unwrap_or(0)
}
