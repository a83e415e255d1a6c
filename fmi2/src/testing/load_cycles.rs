//! Load-and-unload cycles of an FMU binary, measuring the heap it leaves behind: a host that
//! reloads FMUs (an fmpy session, a GUI) must not grow with every reload.
//!
//! Each cycle `dlopen`s the library (through [`Library::load`]), runs one instance through
//! instantiate, setup, initialization, one step, terminate and free, and `dlclose`s it. The heap
//! in use is glibc's `mallinfo2` (`uordblks + hblkhd`): exact bytes, not pages, so a leak of a
//! few hundred bytes per cycle shows after a thousand cycles while allocator caching does not.

use crate::ffi::{fmi2CallbackFunctions, fmi2Type};
use crate::import::{ImportError, Library};
use std::ffi::CString;
use std::path::Path;

/// What [`load_unload_cycles`] measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CycleReport {
    /// Cycles measured (after the warm-up cycles).
    pub cycles: usize,
    /// Heap in use before the measured cycles, bytes.
    pub heap_before: usize,
    /// Heap in use after them, bytes.
    pub heap_after: usize,
}

impl CycleReport {
    /// Heap growth over the measured cycles, bytes (negative: shrank).
    pub fn growth(&self) -> i64 {
        self.heap_after as i64 - self.heap_before as i64
    }
}

/// Heap bytes in use by the whole process (all arenas, mmapped chunks included), from glibc's
/// `mallinfo2`.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn heap_in_use() -> usize {
    /// `struct mallinfo2` of glibc ≥ 2.33: ten `size_t` fields.
    #[repr(C)]
    struct MallInfo2 {
        arena: usize,
        ordblks: usize,
        smblks: usize,
        hblks: usize,
        hblkhd: usize,
        usmblks: usize,
        fsmblks: usize,
        uordblks: usize,
        fordblks: usize,
        keepcost: usize,
    }
    unsafe extern "C" {
        fn mallinfo2() -> MallInfo2;
    }
    // SAFETY: `mallinfo2` takes no arguments and returns a struct by value.
    let m = unsafe { mallinfo2() };
    m.uordblks + m.hblkhd
}

/// Allowed heap growth over the 1,000 measured cycles of [`assert_reloads_keep_the_heap_flat`]:
/// 131 bytes a cycle, 200 times less than the smallest metadata table that used to leak per
/// cycle (26 KB, the plant's), and above the one-off growth of the allocator's and the dynamic
/// loader's own bookkeeping, which settles during the warm-up (measured for the controller:
/// 94 KB after 5 warm-up cycles, 17 KB after 50, 2 KB after 200, the same after 1,000 or 3,000
/// measured cycles: not a leak).
pub const FLAT_HEAP_BOUND: i64 = 128 * 1024;

/// The FMU crate test shared by every FMU: its cdylib (built from `crate_dir`, `lib_stem`,
/// checked fresh by [`super::fmu_from_cdylib`] with the description `xml`) loaded and unloaded
/// 50 + 1,000 times leaves the heap within [`FLAT_HEAP_BOUND`].
pub fn assert_reloads_keep_the_heap_flat(
    crate_dir: &Path,
    lib_stem: &str,
    model_identifier: &str,
    xml: &str,
    guid: &str,
) {
    drop(super::fmu_from_cdylib(crate_dir, lib_stem, model_identifier, xml, &[]).unwrap());
    let lib = super::profile_dir().join(format!("lib{lib_stem}.so"));
    let report = load_unload_cycles(&lib, guid, 50, 1000).unwrap();
    eprintln!(
        "{model_identifier}: {} cycles, heap {} -> {} bytes ({:+} bytes, {:.1} per cycle)",
        report.cycles,
        report.heap_before,
        report.heap_after,
        report.growth(),
        report.growth() as f64 / report.cycles as f64
    );
    assert!(
        report.growth() < FLAT_HEAP_BOUND,
        "heap grew by {} bytes over {} cycles",
        report.growth(),
        report.cycles
    );
}

/// Load the binary at `library`, run one instance of the FMU with GUID `guid` through a short
/// life (instantiate, setup, initialization, one step of 1 ms, terminate, free) and unload it,
/// `warm_up + cycles` times; report the heap in use around the last `cycles`.
///
/// Errors: the library does not load; panics if an FMI call fails (the FMU is broken).
pub fn load_unload_cycles(
    library: &Path,
    guid: &str,
    warm_up: usize,
    cycles: usize,
) -> Result<CycleReport, ImportError> {
    let guid = CString::new(guid).expect("a GUID has no NUL");
    let name = c"cycle";
    let mut heap_before = 0;
    for k in 0..warm_up + cycles {
        if k == warm_up {
            heap_before = heap_in_use();
        }
        let lib = Library::load(library)?;
        let f = lib.functions();
        let callbacks = fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        // SAFETY: the functions come from `lib`, which stays loaded until the end of this
        // iteration; the instance is freed before it is unloaded; all strings are
        // NUL-terminated and outlive the calls.
        unsafe {
            let c = (f.instantiate)(
                name.as_ptr(),
                fmi2Type::fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            );
            assert!(!c.is_null(), "fmi2Instantiate returned NULL");
            let ok = |status: i32, what: &str| assert_eq!(status, 0, "{what} failed");
            ok((f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0), "setup");
            ok((f.enter_initialization_mode)(c), "enter initialization");
            ok((f.exit_initialization_mode)(c), "exit initialization");
            ok((f.do_step)(c, 0.0, 0.001, 1), "fmi2DoStep");
            ok((f.terminate)(c), "fmi2Terminate");
            (f.free_instance)(c);
        }
        drop(lib);
    }
    Ok(CycleReport {
        cycles,
        heap_before,
        heap_after: heap_in_use(),
    })
}
