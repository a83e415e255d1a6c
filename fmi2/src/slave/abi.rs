//! The C ABI edge: raw pointers in, [`Instance`] methods called, `fmi2Status` out.
//!
//! Every function here is what one exported `fmi2*` symbol calls (see
//! [`export_fmu!`](crate::export_fmu)). Each one checks its pointers, runs the call under a
//! panic guard, logs failures through the host's logger (prefixed with the function name), and
//! moves the instance to the state the outcome implies. Enumerations arriving from C
//! (`fmi2Type`, `fmi2StatusKind`) are taken as `c_int`: an out-of-range value must be an error,
//! not undefined behaviour.

use super::Model;
use super::fmu_state::{STATE_TAG, SavedState};
use super::instance::{CallResult, Failure, Instance};
use super::logger::{Logger, Severity};
use super::meta_cell::MetaCell;
use super::state::Call;
use crate::ffi::*;
use std::any::Any;
use std::ffi::{CStr, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

/// `fmi2GetTypesPlatform`.
pub fn types_platform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
pub fn version() -> *const c_char {
    c"2.0".as_ptr()
}

fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// Run `f` on the instance behind `c` with the panic guard; log and apply its failure.
///
/// # Safety
/// `c` must be null or a pointer returned by [`instantiate`] for the same `M` and not yet freed.
#[inline(always)]
unsafe fn with_instance<M: Model>(
    c: fmi2Component,
    function: &'static str,
    call: Call,
    f: impl FnOnce(&mut Instance<M>) -> CallResult,
) -> fmi2Status {
    if c.is_null() {
        return fmi2Status::fmi2Error;
    }
    // SAFETY: per this function's contract `c` came from `instantiate::<M>` (a leaked
    // Box<Instance<M>>) and is still alive; the tag check catches some misuse cheaply.
    let inst = unsafe { &mut *(c as *mut Instance<M>) };
    if !inst.is_live() {
        return fmi2Status::fmi2Error;
    }
    if inst.logger().traces_calls() {
        trace_call(inst, function);
    }
    match catch_unwind(AssertUnwindSafe(|| f(inst))) {
        Ok(Ok(severity)) => severity.status(),
        Ok(Err(failure)) => report_failure(inst, function, &failure, call),
        Err(payload) => report_panic(inst, function, payload.as_ref()),
    }
}

/// The `logCalls` line of a call (out of line: formatting `function` in place would keep it
/// in a stack slot on every call, traced or not).
#[cold]
#[inline(never)]
fn trace_call<M: Model>(inst: &Instance<M>, function: &str) {
    inst.logger().log_in(
        Severity::Ok,
        "logCalls",
        &format!("{function} (state {}, t = {})", inst.state(), inst.time()),
    );
}

/// Log a failed call and move the instance to the state it implies (out of line: the inlined
/// [`with_instance`] stays small on the path every successful call takes).
#[cold]
#[inline(never)]
fn report_failure<M: Model>(
    inst: &mut Instance<M>,
    function: &str,
    failure: &Failure,
    call: Call,
) -> fmi2Status {
    let message = if failure.message.starts_with(function) {
        failure.message.clone()
    } else {
        format!("{function}: {}", failure.message)
    };
    inst.logger().log(failure.severity, &message);
    inst.apply_failure(failure, call);
    failure.severity.status()
}

/// Log a caught panic and make the instance Fatal.
#[cold]
#[inline(never)]
fn report_panic<M: Model>(
    inst: &mut Instance<M>,
    function: &str,
    payload: &(dyn Any + Send),
) -> fmi2Status {
    inst.set_fatal();
    inst.logger().log(
        Severity::Fatal,
        &format!(
            "{function}: internal error (panic): {}; the instance is unusable, \
             call fmi2Reset or fmi2FreeInstance",
            panic_message(payload)
        ),
    );
    fmi2Status::fmi2Fatal
}

/// Turn a C string into Rust text (lossy), `None` for NULL.
///
/// # Safety
/// `s` must be null or a NUL-terminated string.
unsafe fn text(s: fmi2String) -> Option<String> {
    if s.is_null() {
        None
    } else {
        // SAFETY: non-null and NUL-terminated per contract.
        Some(unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned())
    }
}

/// Build a slice from a C array, accepting NULL when the length is zero.
///
/// # Safety
/// `p` must point to `n` valid elements unless `n == 0`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: non-null and `n` elements per contract.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// Mutable counterpart of [`slice`].
///
/// # Safety
/// `p` must point to `n` valid, writable elements unless `n == 0`.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: non-null and `n` writable elements per contract.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

fn null_argument(function: &str, what: &str) -> Failure {
    Failure::reject(format!("{function}: {what} is NULL"))
}

/// The resource folder from `fmuResourceLocation`, parsed leniently: `file:///a/b`,
/// `file:////a/b`, `file://localhost/a/b`, `file:/a/b`, percent-encoded, with or without a
/// trailing slash. `None` if it is not a `file:` URI.
pub fn resource_path(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let path = match rest.strip_prefix("//") {
        Some(r) => {
            if let Some(after) = r.strip_prefix("localhost") {
                after
            } else if r.starts_with('/') {
                r
            } else {
                // An authority other than localhost: skip it.
                &r[r.find('/')?..]
            }
        }
        None => rest,
    };
    let mut bytes = Vec::with_capacity(path.len());
    let raw = path.as_bytes();
    let mut i = 0;
    while i < raw.len() {
        if raw[i] == b'%'
            && i + 2 < raw.len()
            && path.is_char_boundary(i + 3)
            && let Ok(b) = u8::from_str_radix(&path[i + 1..i + 3], 16)
        {
            bytes.push(b);
            i += 3;
            continue;
        }
        bytes.push(raw[i]);
        i += 1;
    }
    let decoded = String::from_utf8_lossy(&bytes).into_owned();
    let trimmed = format!("/{}", decoded.trim_start_matches('/'));
    Some(PathBuf::from(trimmed))
}

/// `fmi2Instantiate`: returns NULL (after logging, when a logger is given) on a wrong GUID or
/// `fmuType`, a NULL instance name or callback struct, or a panic. A returned instance counts
/// as live in `cell` until [`free_instance`].
///
/// # Safety
/// String arguments must be null or NUL-terminated; `functions` null or valid for the call.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: Model>(
    cell: &'static MetaCell<M>,
    instance_name: fmi2String,
    fmu_type: c_int,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-null; the host keeps the struct valid during the call. We copy it.
    let callbacks = unsafe { *functions };
    // Counted before the metadata is touched, so that it cannot be released under us.
    cell.instance_created();
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: string arguments are null or NUL-terminated per the FMI contract.
        let name = unsafe { text(instance_name) };
        let logger = Logger::new(
            callbacks.logger,
            callbacks.componentEnvironment,
            name.as_deref().unwrap_or("?"),
            logging_on != fmi2False,
        );
        let fail = |msg: String| {
            logger.log(Severity::Error, &format!("fmi2Instantiate: {msg}"));
            None
        };
        let Some(name) = name else {
            return fail("instanceName is NULL".into());
        };
        if name.is_empty() {
            return fail("instanceName is empty".into());
        }
        if fmu_type != fmi2Type::fmi2CoSimulation as c_int {
            return fail(format!(
                "fmuType {fmu_type} is not fmi2CoSimulation: {} is a co-simulation FMU only",
                M::MODEL_IDENTIFIER
            ));
        }
        let meta = cell.get();
        // SAFETY: as above.
        let given = unsafe { text(guid) }.unwrap_or_default();
        if given != meta.guid() {
            return fail(format!(
                "GUID {given:?} does not match this FMU's {:?} (modelDescription.xml and \
                 binary are from different builds)",
                meta.guid()
            ));
        }
        // SAFETY: as above.
        let resources = unsafe { text(resource_location) }
            .filter(|s| !s.is_empty())
            .and_then(|s| resource_path(&s));
        let inst = Instance::new(meta, logger, resources);
        Some(Box::into_raw(Box::new(inst)) as fmi2Component)
    }));
    match result {
        Ok(Some(c)) => c,
        Ok(None) | Err(_) => {
            cell.instance_freed();
            std::ptr::null_mut()
        }
    }
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// `c` must be null or a live instance of `M` created with `cell`; it is invalid afterwards.
pub unsafe fn free_instance<M: Model>(cell: &'static MetaCell<M>, c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `c` is a leaked Box<Instance<M>> per contract; we take it back once.
        let mut inst = unsafe { Box::from_raw(c as *mut Instance<M>) };
        if inst.is_live() {
            inst.retire();
            drop(inst);
            cell.instance_freed();
        } else {
            // Not ours or already freed: leak rather than double-free.
            std::mem::forget(inst);
        }
    }));
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// `c` a live instance; `categories` points to `n` C strings (or is NULL with `n == 0`).
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::SetDebugLogging, |inst| {
            inst.check(Call::SetDebugLogging, F)?;
            let cats = slice(categories, n).ok_or_else(|| null_argument(F, "categories"))?;
            let names: Vec<String> = cats.iter().map(|&s| text(s).unwrap_or_default()).collect();
            let unknown = inst
                .logger_mut()
                .set_debug_logging(logging_on != fmi2False, &names);
            if unknown.is_empty() {
                Ok(Severity::Ok)
            } else {
                Err(Failure::reject(format!(
                    "{F}: unknown log categories {unknown:?}"
                )))
            }
        })
    }
}

/// `fmi2SetupExperiment`.
///
/// # Safety
/// `c` a live instance.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: fmi2Boolean,
    stop_time: f64,
) -> fmi2Status {
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, "fmi2SetupExperiment", Call::SetupExperiment, |inst| {
            inst.setup_experiment(
                (tolerance_defined != fmi2False).then_some(tolerance),
                start_time,
                (stop_time_defined != fmi2False).then_some(stop_time),
            )
        })
    }
}

macro_rules! simple_call {
    ($(#[$doc:meta])* $fn_name:ident, $fmi:literal, $call:expr, $method:ident) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// `c` must be null or a live instance of `M`.
        pub unsafe fn $fn_name<M: Model>(c: fmi2Component) -> fmi2Status {
            // SAFETY: contract of this function.
            unsafe { with_instance::<M>(c, $fmi, $call, |inst| inst.$method()) }
        }
    };
}

simple_call!(
    /// `fmi2EnterInitializationMode`.
    enter_initialization_mode,
    "fmi2EnterInitializationMode",
    Call::EnterInitializationMode,
    enter_initialization_mode
);
simple_call!(
    /// `fmi2ExitInitializationMode`.
    exit_initialization_mode,
    "fmi2ExitInitializationMode",
    Call::ExitInitializationMode,
    exit_initialization_mode
);
simple_call!(
    /// `fmi2Terminate`.
    terminate,
    "fmi2Terminate",
    Call::Terminate,
    terminate
);
simple_call!(
    /// `fmi2Reset`.
    reset,
    "fmi2Reset",
    Call::Reset,
    reset
);

/// `fmi2GetReal`.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements.
pub unsafe fn get_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetReal";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Get, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let out = slice_mut(value, n).ok_or_else(|| null_argument(F, "value"))?;
            inst.get_real(vrs, out)
        })
    }
}

/// `fmi2GetInteger`.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements.
pub unsafe fn get_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    const F: &str = "fmi2GetInteger";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Get, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let out = slice_mut(value, n).ok_or_else(|| null_argument(F, "value"))?;
            inst.get_integer(vrs, out)
        })
    }
}

/// `fmi2GetBoolean`.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements.
pub unsafe fn get_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2GetBoolean";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Get, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let out = slice_mut(value, n).ok_or_else(|| null_argument(F, "value"))?;
            let mut b = vec![false; n];
            let r = inst.get_boolean(vrs, &mut b)?;
            for (o, v) in out.iter_mut().zip(b) {
                *o = if v { fmi2True } else { fmi2False };
            }
            Ok(r)
        })
    }
}

/// `fmi2GetString`: the strings stay valid until the next `fmi2GetString` on this instance.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements.
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2GetString";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Get, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let out = slice_mut(value, n).ok_or_else(|| null_argument(F, "value"))?;
            let (r, strings) = inst.get_string(vrs)?;
            for (o, s) in out.iter_mut().zip(strings) {
                *o = s.as_ptr();
            }
            Ok(r)
        })
    }
}

/// `fmi2SetReal`.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements.
pub unsafe fn set_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2SetReal";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Set, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let vals = slice(value, n).ok_or_else(|| null_argument(F, "value"))?;
            inst.set_real(vrs, vals)
        })
    }
}

/// `fmi2SetInteger`.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements.
pub unsafe fn set_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    const F: &str = "fmi2SetInteger";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Set, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let vals = slice(value, n).ok_or_else(|| null_argument(F, "value"))?;
            inst.set_integer(vrs, vals)
        })
    }
}

/// `fmi2SetBoolean`.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements.
pub unsafe fn set_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2SetBoolean";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Set, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let vals = slice(value, n).ok_or_else(|| null_argument(F, "value"))?;
            let b: Vec<bool> = vals.iter().map(|&v| v != fmi2False).collect();
            inst.set_boolean(vrs, &b)
        })
    }
}

/// `fmi2SetString`.
///
/// # Safety
/// `c` a live instance; `vr` and `value` point to `n` elements, each a C string.
pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetString";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::Set, |inst| {
            let vrs = slice(vr, n).ok_or_else(|| null_argument(F, "vr"))?;
            let vals = slice(value, n).ok_or_else(|| null_argument(F, "value"))?;
            let mut owned = Vec::with_capacity(n);
            for (i, &s) in vals.iter().enumerate() {
                owned.push(text(s).ok_or_else(|| null_argument(F, &format!("value[{i}]")))?);
            }
            let refs: Vec<&str> = owned.iter().map(String::as_str).collect();
            inst.set_string(vrs, &refs)
        })
    }
}

/// `fmi2DoStep`.
///
/// # Safety
/// `c` a live instance.
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, "fmi2DoStep", Call::DoStep, |inst| {
            inst.do_step(current_communication_point, communication_step_size)
        })
    }
}

/// A function this FMU does not provide: `fmi2Error` with a message.
///
/// # Safety
/// `c` must be null or a live instance of `M`.
pub unsafe fn unsupported<M: Model>(c: fmi2Component, function: &'static str) -> fmi2Status {
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, function, Call::Unsupported, |_| {
            Err(Failure::reject(format!(
                "{function} is not supported by {} (see the capability flags in \
                 modelDescription.xml)",
                M::MODEL_IDENTIFIER
            )))
        })
    }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is supported.
///
/// # Safety
/// `c` a live instance; `value` writable.
pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetRealStatus";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::GetStatus, |inst| {
            if kind != fmi2StatusKind::fmi2LastSuccessfulTime as c_int {
                return Err(Failure::reject(format!(
                    "{F}: status kind {kind} is not available (only fmi2LastSuccessfulTime)"
                )));
            }
            let out = slice_mut(value, 1).ok_or_else(|| null_argument(F, "value"))?;
            out[0] = inst.last_successful_time()?;
            Ok(Severity::Ok)
        })
    }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is supported (always false: our FMUs never ask
/// to end the simulation).
///
/// # Safety
/// `c` a live instance; `value` writable.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2GetBooleanStatus";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::GetStatus, |inst| {
            inst.check(Call::GetStatus, F)?;
            if kind != fmi2StatusKind::fmi2Terminated as c_int {
                return Err(Failure::reject(format!(
                    "{F}: status kind {kind} is not available (only fmi2Terminated)"
                )));
            }
            let out = slice_mut(value, 1).ok_or_else(|| null_argument(F, "value"))?;
            out[0] = fmi2False;
            Ok(Severity::Ok)
        })
    }
}

/// `fmi2GetFMUstate`: saves into `*state`, reusing a state passed in.
///
/// # Safety
/// `c` a live instance; `state` writable, `*state` null or a state of this FMU.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::FmuState, |inst| {
            if state.is_null() {
                return Err(null_argument(F, "FMUstate"));
            }
            let saved = inst.save_state()?;
            let existing = *state as *mut SavedState<M>;
            if !existing.is_null() && (*existing).tag == STATE_TAG {
                *existing = saved;
            } else {
                *state = Box::into_raw(Box::new(saved)) as fmi2FMUstate;
            }
            Ok(Severity::Ok)
        })
    }
}

/// Borrow a saved state from its pointer, checking the tag.
///
/// # Safety
/// `state` null or a pointer from [`get_fmu_state`]/[`deserialize_fmu_state`] of this `M`.
unsafe fn saved<'a, M: Model>(
    state: fmi2FMUstate,
    function: &str,
) -> Result<&'a SavedState<M>, Failure> {
    if state.is_null() {
        return Err(null_argument(function, "FMUstate"));
    }
    // SAFETY: per contract.
    let s = unsafe { &*(state as *const SavedState<M>) };
    if s.tag != STATE_TAG {
        return Err(Failure::reject(format!(
            "{function}: FMUstate is not a live state of this FMU"
        )));
    }
    Ok(s)
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// `c` a live instance; `state` a state of this FMU.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2SetFMUstate";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::FmuState, |inst| {
            let s = saved::<M>(state, F)?;
            inst.restore_state(s)
        })
    }
}

/// `fmi2FreeFMUstate`: frees `*state` and sets it to NULL.
///
/// # Safety
/// `c` a live instance; `state` writable, `*state` null or a state of this FMU.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::FmuState, |_inst| {
            if state.is_null() || (*state).is_null() {
                return Ok(Severity::Ok);
            }
            saved::<M>(*state, F)?;
            let mut b = Box::from_raw(*state as *mut SavedState<M>);
            b.tag = 0;
            drop(b);
            *state = std::ptr::null_mut();
            Ok(Severity::Ok)
        })
    }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `c` a live instance; `state` a state of this FMU; `size` writable.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::FmuState, |inst| {
            let s = saved::<M>(state, F)?;
            let out = slice_mut(size, 1).ok_or_else(|| null_argument(F, "size"))?;
            out[0] = inst.serialize_state(s)?.len();
            Ok(Severity::Ok)
        })
    }
}

/// `fmi2SerializeFMUstate`.
///
/// # Safety
/// `c` a live instance; `state` a state of this FMU; `bytes` writable for `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::FmuState, |inst| {
            let s = saved::<M>(state, F)?;
            let data = inst.serialize_state(s)?;
            if data.len() > size {
                return Err(Failure::reject(format!(
                    "{F}: buffer of {size} bytes is too small, {} needed \
                     (ask fmi2SerializedFMUstateSize)",
                    data.len()
                )));
            }
            let out = slice_mut(bytes as *mut u8, data.len())
                .ok_or_else(|| null_argument(F, "serializedState"))?;
            out.copy_from_slice(&data);
            Ok(Severity::Ok)
        })
    }
}

/// `fmi2DeSerializeFMUstate`: rejects garbage, truncated bytes and states of other models.
///
/// # Safety
/// `c` a live instance; `bytes` readable for `size` bytes; `state` writable.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    // SAFETY: contract of this function.
    unsafe {
        with_instance::<M>(c, F, Call::FmuState, |inst| {
            let data = slice(bytes as *const u8, size)
                .ok_or_else(|| null_argument(F, "serializedState"))?;
            if state.is_null() {
                return Err(null_argument(F, "FMUstate"));
            }
            let s = inst.deserialize_state(data)?;
            *state = Box::into_raw(Box::new(s)) as fmi2FMUstate;
            Ok(Severity::Ok)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::resource_path;
    use std::path::PathBuf;

    #[test]
    fn resource_locations_are_parsed_leniently() {
        let want = Some(PathBuf::from("/tmp/a b/resources"));
        assert_eq!(resource_path("file:///tmp/a%20b/resources"), want);
        assert_eq!(resource_path("file:////tmp/a%20b/resources"), want);
        assert_eq!(resource_path("file://localhost/tmp/a%20b/resources"), want);
        assert_eq!(resource_path("file:/tmp/a%20b/resources"), want);
        assert_eq!(
            resource_path("file:///tmp/x/"),
            Some(PathBuf::from("/tmp/x/"))
        );
        assert_eq!(resource_path("http://example.org/x"), None);
        assert_eq!(
            resource_path("file:///bad%zzpct"),
            Some(PathBuf::from("/bad%zzpct"))
        );
    }
}
