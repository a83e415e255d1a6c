//! The C ABI of FMI 2.0 (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`): types shared by the
//! slave runtime (which exports these functions) and the importer (which calls them).
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: an opaque pointer to an FMU instance.
pub type fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: an opaque pointer the host passes back to its callbacks.
pub type fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: an opaque pointer to a saved FMU state.
pub type fmi2FMUstate = *mut c_void;
/// `fmi2ValueReference`.
pub type fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type fmi2Real = f64;
/// `fmi2Integer`.
pub type fmi2Integer = c_int;
/// `fmi2Boolean` (an `int`: 0 false, anything else true).
pub type fmi2Boolean = c_int;
/// `fmi2Char`.
pub type fmi2Char = c_char;
/// `fmi2String`: a NUL-terminated C string.
pub type fmi2String = *const fmi2Char;
/// `fmi2Byte`.
pub type fmi2Byte = c_char;

/// `fmi2True`.
pub const fmi2True: fmi2Boolean = 1;
/// `fmi2False`.
pub const fmi2False: fmi2Boolean = 0;

/// `fmi2Status`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum fmi2Status {
    /// All well.
    fmi2OK = 0,
    /// Something is not quite right, the result may still be usable.
    fmi2Warning = 1,
    /// The step was not completed; the master may retry with a smaller step.
    fmi2Discard = 2,
    /// The instance is in error; only reset, free or state restore are possible.
    fmi2Error = 3,
    /// The instance is unusable; only free is possible.
    fmi2Fatal = 4,
    /// An asynchronous `fmi2DoStep` is still running (never returned by our FMUs).
    fmi2Pending = 5,
}

/// `fmi2Type`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum fmi2Type {
    /// Model exchange.
    fmi2ModelExchange = 0,
    /// Co-simulation.
    fmi2CoSimulation = 1,
}

/// `fmi2StatusKind`, the selector of `fmi2Get*Status`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum fmi2StatusKind {
    /// Status of an asynchronous `fmi2DoStep`.
    fmi2DoStepStatus = 0,
    /// Status string of a pending step.
    fmi2PendingStatus = 1,
    /// Time of the last successful step.
    fmi2LastSuccessfulTime = 2,
    /// Whether the slave wants to terminate the simulation.
    fmi2Terminated = 3,
}

/// `fmi2CallbackLogger`: variadic, `printf`-style. Rust cannot define variadic functions on
/// stable, so the importer implements it in a small C shim.
pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        componentEnvironment: fmi2ComponentEnvironment,
        instanceName: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    ),
>;
/// `fmi2CallbackAllocateMemory`.
pub type fmi2CallbackAllocateMemory =
    Option<unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void>;
/// `fmi2CallbackFreeMemory`.
pub type fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(obj: *mut c_void)>;
/// `fmi2StepFinished`.
pub type fmi2StepFinished = Option<
    unsafe extern "C" fn(componentEnvironment: fmi2ComponentEnvironment, status: fmi2Status),
>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct fmi2CallbackFunctions {
    /// Logger.
    pub logger: fmi2CallbackLogger,
    /// Allocator (our FMUs use Rust's allocator instead).
    pub allocateMemory: fmi2CallbackAllocateMemory,
    /// Deallocator.
    pub freeMemory: fmi2CallbackFreeMemory,
    /// Asynchronous step callback (unused: our steps are synchronous).
    pub stepFinished: fmi2StepFinished,
    /// Passed back as the first argument of every callback.
    pub componentEnvironment: fmi2ComponentEnvironment,
}
