//! Loading an FMU's shared library and resolving every FMI 2.0 common and co-simulation function.
//!
//! All functions are resolved at load time (as fmpy and libcosim do), so a binary that lacks one
//! fails early with the symbol's name. Status returns are declared as `c_int`, not as the
//! `fmi2Status` enum, so that an out-of-range value from a non-conforming FMU is not undefined
//! behaviour; [`FmuInstance`](super::FmuInstance) maps it to [`ErrorStatus::Invalid`](super::ErrorStatus).

use std::ffi::{CStr, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::ffi::{
    fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2Component, fmi2FMUstate, fmi2Integer,
    fmi2Real, fmi2StatusKind, fmi2String, fmi2Type, fmi2ValueReference,
};

use super::ImportError;

/// A status return (`fmi2Status` as its C value).
pub type StatusCode = c_int;

/// `fmi2GetTypesPlatform` / `fmi2GetVersion`.
pub type GetStringFn = unsafe extern "C" fn() -> *const c_char;
/// `fmi2SetDebugLogging`.
pub type SetDebugLoggingFn = unsafe extern "C" fn(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n_categories: usize,
    categories: *const fmi2String,
) -> StatusCode;
/// `fmi2Instantiate`.
pub type InstantiateFn = unsafe extern "C" fn(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    fmu_resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component;
/// `fmi2FreeInstance`.
pub type FreeInstanceFn = unsafe extern "C" fn(c: fmi2Component);
/// `fmi2SetupExperiment`.
pub type SetupExperimentFn = unsafe extern "C" fn(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> StatusCode;
/// Functions taking only the instance: `fmi2EnterInitializationMode`,
/// `fmi2ExitInitializationMode`, `fmi2Terminate`, `fmi2Reset`, `fmi2CancelStep`.
pub type ComponentFn = unsafe extern "C" fn(c: fmi2Component) -> StatusCode;
/// `fmi2GetReal`, `fmi2GetInteger`, `fmi2GetBoolean`, `fmi2GetString` (with `T` the value type).
pub type GetFn<T> = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut T,
) -> StatusCode;
/// `fmi2SetReal`, `fmi2SetInteger`, `fmi2SetBoolean`, `fmi2SetString` (with `T` the value type).
pub type SetFn<T> = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
) -> StatusCode;
/// `fmi2GetFMUstate`.
pub type GetFmuStateFn =
    unsafe extern "C" fn(c: fmi2Component, state: *mut fmi2FMUstate) -> StatusCode;
/// `fmi2SetFMUstate`.
pub type SetFmuStateFn = unsafe extern "C" fn(c: fmi2Component, state: fmi2FMUstate) -> StatusCode;
/// `fmi2FreeFMUstate`.
pub type FreeFmuStateFn =
    unsafe extern "C" fn(c: fmi2Component, state: *mut fmi2FMUstate) -> StatusCode;
/// `fmi2SerializedFMUstateSize`.
pub type SerializedFmuStateSizeFn =
    unsafe extern "C" fn(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> StatusCode;
/// `fmi2SerializeFMUstate`.
pub type SerializeFmuStateFn = unsafe extern "C" fn(
    c: fmi2Component,
    state: fmi2FMUstate,
    serialized: *mut fmi2Byte,
    size: usize,
) -> StatusCode;
/// `fmi2DeSerializeFMUstate`.
pub type DeSerializeFmuStateFn = unsafe extern "C" fn(
    c: fmi2Component,
    serialized: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> StatusCode;
/// `fmi2GetDirectionalDerivative`.
pub type GetDirectionalDerivativeFn = unsafe extern "C" fn(
    c: fmi2Component,
    v_unknown_ref: *const fmi2ValueReference,
    n_unknown: usize,
    v_known_ref: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> StatusCode;
/// `fmi2SetRealInputDerivatives`.
pub type SetRealInputDerivativesFn = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> StatusCode;
/// `fmi2GetRealOutputDerivatives`.
pub type GetRealOutputDerivativesFn = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> StatusCode;
/// `fmi2DoStep`.
pub type DoStepFn = unsafe extern "C" fn(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> StatusCode;
/// `fmi2GetStatus`, `fmi2GetRealStatus`, `fmi2GetIntegerStatus`, `fmi2GetBooleanStatus`,
/// `fmi2GetStringStatus` (with `T` the value type; `fmi2GetStatus` writes an `fmi2Status`, read
/// as `c_int`).
pub type GetStatusFn<T> =
    unsafe extern "C" fn(c: fmi2Component, kind: fmi2StatusKind, value: *mut T) -> StatusCode;

/// Every FMI 2.0 common and co-simulation function of one shared library.
///
/// The pointers are valid only while the [`Library`] they came from is loaded; calling them is
/// `unsafe` and must follow the FMI 2.0 standard. [`FmuInstance`](super::FmuInstance) is the safe API.
#[derive(Debug, Clone, Copy)]
pub struct Functions {
    /// `fmi2GetTypesPlatform`.
    pub get_types_platform: GetStringFn,
    /// `fmi2GetVersion`.
    pub get_version: GetStringFn,
    /// `fmi2SetDebugLogging`.
    pub set_debug_logging: SetDebugLoggingFn,
    /// `fmi2Instantiate`.
    pub instantiate: InstantiateFn,
    /// `fmi2FreeInstance`.
    pub free_instance: FreeInstanceFn,
    /// `fmi2SetupExperiment`.
    pub setup_experiment: SetupExperimentFn,
    /// `fmi2EnterInitializationMode`.
    pub enter_initialization_mode: ComponentFn,
    /// `fmi2ExitInitializationMode`.
    pub exit_initialization_mode: ComponentFn,
    /// `fmi2Terminate`.
    pub terminate: ComponentFn,
    /// `fmi2Reset`.
    pub reset: ComponentFn,
    /// `fmi2GetReal`.
    pub get_real: GetFn<fmi2Real>,
    /// `fmi2GetInteger`.
    pub get_integer: GetFn<fmi2Integer>,
    /// `fmi2GetBoolean`.
    pub get_boolean: GetFn<fmi2Boolean>,
    /// `fmi2GetString`.
    pub get_string: GetFn<fmi2String>,
    /// `fmi2SetReal`.
    pub set_real: SetFn<fmi2Real>,
    /// `fmi2SetInteger`.
    pub set_integer: SetFn<fmi2Integer>,
    /// `fmi2SetBoolean`.
    pub set_boolean: SetFn<fmi2Boolean>,
    /// `fmi2SetString`.
    pub set_string: SetFn<fmi2String>,
    /// `fmi2GetFMUstate`.
    pub get_fmu_state: GetFmuStateFn,
    /// `fmi2SetFMUstate`.
    pub set_fmu_state: SetFmuStateFn,
    /// `fmi2FreeFMUstate`.
    pub free_fmu_state: FreeFmuStateFn,
    /// `fmi2SerializedFMUstateSize`.
    pub serialized_fmu_state_size: SerializedFmuStateSizeFn,
    /// `fmi2SerializeFMUstate`.
    pub serialize_fmu_state: SerializeFmuStateFn,
    /// `fmi2DeSerializeFMUstate`.
    pub de_serialize_fmu_state: DeSerializeFmuStateFn,
    /// `fmi2GetDirectionalDerivative`.
    pub get_directional_derivative: GetDirectionalDerivativeFn,
    /// `fmi2SetRealInputDerivatives`.
    pub set_real_input_derivatives: SetRealInputDerivativesFn,
    /// `fmi2GetRealOutputDerivatives`.
    pub get_real_output_derivatives: GetRealOutputDerivativesFn,
    /// `fmi2DoStep`.
    pub do_step: DoStepFn,
    /// `fmi2CancelStep`.
    pub cancel_step: ComponentFn,
    /// `fmi2GetStatus`.
    pub get_status: GetStatusFn<c_int>,
    /// `fmi2GetRealStatus`.
    pub get_real_status: GetStatusFn<fmi2Real>,
    /// `fmi2GetIntegerStatus`.
    pub get_integer_status: GetStatusFn<fmi2Integer>,
    /// `fmi2GetBooleanStatus`.
    pub get_boolean_status: GetStatusFn<fmi2Boolean>,
    /// `fmi2GetStringStatus`.
    pub get_string_status: GetStatusFn<fmi2String>,
}

/// The names of the functions in [`Functions`], in the order they are resolved.
pub const FUNCTION_NAMES: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// A loaded FMU shared library with all its FMI 2.0 functions resolved.
///
/// Shared (`Arc`) by the [`Fmu`](super::Fmu) and every [`FmuInstance`](super::FmuInstance) made from
/// it, so the library stays loaded as long as any of them lives. It also carries the FMU-wide
/// "fatal" flag: after any call returned `fmi2Fatal`, no instance of this library is called
/// again.
#[derive(Debug)]
pub struct Library {
    functions: Functions,
    path: PathBuf,
    fatal: AtomicBool,
    live_instances: AtomicUsize,
    // Last: unloaded after everything else is gone.
    _library: libloading::Library,
}

impl Library {
    /// Load the shared library at `path` (immediate binding, local symbols) and resolve every
    /// FMI 2.0 common and co-simulation function.
    ///
    /// Errors: [`ImportError::Load`] if the dynamic loader refuses the file (not a library, wrong
    /// architecture, unresolved dependency), [`ImportError::MissingSymbol`] naming the first
    /// function (in [`FUNCTION_NAMES`] order) the library does not export.
    ///
    /// Loading a library runs its initialisers: only load FMUs you trust.
    pub fn load(path: &Path) -> Result<Library, ImportError> {
        let load_error = |source| ImportError::Load {
            path: path.to_owned(),
            source,
        };
        // A truncated or foreign binary would be mapped and then kill the process (SIGBUS);
        // refuse it first. A bare name (no such file here) is left to the loader's search path.
        #[cfg(all(unix, not(target_os = "macos")))]
        if path.is_file() {
            super::elf::check_shared_library(path).map_err(|reason| {
                ImportError::InvalidBinary {
                    path: path.to_owned(),
                    reason,
                }
            })?;
        }
        #[cfg(unix)]
        // SAFETY: loading a library runs its initialisers, which is inherent to importing an FMU
        // (documented above). RTLD_LOCAL keeps its symbols out of the global namespace, so several
        // FMUs exporting the same `fmi2*` names coexist.
        let library: libloading::Library = unsafe {
            libloading::os::unix::Library::open(
                Some(path),
                libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_LOCAL,
            )
        }
        .map_err(load_error)?
        .into();
        #[cfg(not(unix))]
        // SAFETY: as above.
        let library = unsafe { libloading::Library::new(path) }.map_err(load_error)?;

        macro_rules! resolve {
            ($name:literal) => {{
                // SAFETY: the symbol is looked up by its FMI 2.0 name and given the signature the
                // standard defines for it (the type of the `Functions` field it is stored in).
                // The pointer is copied out of the `Symbol`; it stays valid because `library` is
                // kept alive in the same `Library` struct and unloaded only when it drops.
                let symbol = unsafe { library.get(concat!($name, "\0").as_bytes()) };
                let symbol = symbol.map_err(|source| ImportError::MissingSymbol {
                    symbol: $name,
                    path: path.to_owned(),
                    source,
                })?;
                *symbol
            }};
        }

        let functions = Functions {
            get_types_platform: resolve!("fmi2GetTypesPlatform"),
            get_version: resolve!("fmi2GetVersion"),
            set_debug_logging: resolve!("fmi2SetDebugLogging"),
            instantiate: resolve!("fmi2Instantiate"),
            free_instance: resolve!("fmi2FreeInstance"),
            setup_experiment: resolve!("fmi2SetupExperiment"),
            enter_initialization_mode: resolve!("fmi2EnterInitializationMode"),
            exit_initialization_mode: resolve!("fmi2ExitInitializationMode"),
            terminate: resolve!("fmi2Terminate"),
            reset: resolve!("fmi2Reset"),
            get_real: resolve!("fmi2GetReal"),
            get_integer: resolve!("fmi2GetInteger"),
            get_boolean: resolve!("fmi2GetBoolean"),
            get_string: resolve!("fmi2GetString"),
            set_real: resolve!("fmi2SetReal"),
            set_integer: resolve!("fmi2SetInteger"),
            set_boolean: resolve!("fmi2SetBoolean"),
            set_string: resolve!("fmi2SetString"),
            get_fmu_state: resolve!("fmi2GetFMUstate"),
            set_fmu_state: resolve!("fmi2SetFMUstate"),
            free_fmu_state: resolve!("fmi2FreeFMUstate"),
            serialized_fmu_state_size: resolve!("fmi2SerializedFMUstateSize"),
            serialize_fmu_state: resolve!("fmi2SerializeFMUstate"),
            de_serialize_fmu_state: resolve!("fmi2DeSerializeFMUstate"),
            get_directional_derivative: resolve!("fmi2GetDirectionalDerivative"),
            set_real_input_derivatives: resolve!("fmi2SetRealInputDerivatives"),
            get_real_output_derivatives: resolve!("fmi2GetRealOutputDerivatives"),
            do_step: resolve!("fmi2DoStep"),
            cancel_step: resolve!("fmi2CancelStep"),
            get_status: resolve!("fmi2GetStatus"),
            get_real_status: resolve!("fmi2GetRealStatus"),
            get_integer_status: resolve!("fmi2GetIntegerStatus"),
            get_boolean_status: resolve!("fmi2GetBooleanStatus"),
            get_string_status: resolve!("fmi2GetStringStatus"),
        };

        Ok(Library {
            functions,
            path: path.to_owned(),
            fatal: AtomicBool::new(false),
            live_instances: AtomicUsize::new(0),
            _library: library,
        })
    }

    /// The resolved functions (raw; see [`Functions`]).
    #[inline]
    pub fn functions(&self) -> &Functions {
        &self.functions
    }

    /// The path the library was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `fmi2GetVersion()`, normally `"2.0"`.
    pub fn version(&self) -> String {
        // SAFETY: fmi2GetVersion takes no argument and may be called at any time.
        let p = unsafe { (self.functions.get_version)() };
        c_string(p)
    }

    /// `fmi2GetTypesPlatform()`, normally `"default"`.
    pub fn types_platform(&self) -> String {
        // SAFETY: fmi2GetTypesPlatform takes no argument and may be called at any time.
        let p = unsafe { (self.functions.get_types_platform)() };
        c_string(p)
    }

    /// Whether any call into this library returned `fmi2Fatal` (then no instance of it is called
    /// again, as the standard requires).
    #[inline]
    pub fn is_fatal(&self) -> bool {
        self.fatal.load(Ordering::Relaxed)
    }

    pub(crate) fn set_fatal(&self) {
        self.fatal.store(true, Ordering::Relaxed);
    }

    /// The number of instances of this library not yet dropped.
    pub fn live_instances(&self) -> usize {
        self.live_instances.load(Ordering::SeqCst)
    }

    pub(crate) fn instance_created(&self) -> usize {
        self.live_instances.fetch_add(1, Ordering::SeqCst)
    }

    pub(crate) fn instance_dropped(&self) {
        self.live_instances.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Copy a C string returned by the FMU (NULL → empty).
fn c_string(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: the FMU returns a NUL-terminated static string (fmi2GetVersion and
        // fmi2GetTypesPlatform return string constants by the standard).
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// `calloc` as `fmi2CallbackAllocateMemory`.
pub(crate) unsafe extern "C" fn allocate_memory(nobj: usize, size: usize) -> *mut c_void {
    unsafe extern "C" {
        fn calloc(nobj: usize, size: usize) -> *mut c_void;
    }
    // SAFETY: calloc accepts any sizes (returning NULL on overflow or exhaustion).
    unsafe { calloc(nobj, size) }
}

/// `free` as `fmi2CallbackFreeMemory`.
pub(crate) unsafe extern "C" fn free_memory(obj: *mut c_void) {
    unsafe extern "C" {
        fn free(obj: *mut c_void);
    }
    // SAFETY: the FMU passes NULL or a pointer it got from `allocate_memory` (calloc).
    unsafe { free(obj) }
}
