//! [`FmuInstance`]: one co-simulation instance of an FMU, driven through a safe, typed API.

use std::ffi::{CStr, CString, c_int, c_void};
use std::sync::Arc;

use crate::ffi::{
    fmi2Boolean, fmi2CallbackFunctions, fmi2Component, fmi2FMUstate, fmi2Status, fmi2StatusKind,
    fmi2String, fmi2Type,
};

use super::Fmu;
use super::booleans::{get_booleans, set_booleans};
use super::error::{ErrorStatus, FmiError, ImportError, Status};
use super::library::{Library, StatusCode, allocate_memory, free_memory};
use super::logger::{LogRecord, LoggerEnv, fmi2rs_import_logger, status_from_code};

/// A saved FMU state (`fmi2FMUstate`), obtained from [`FmuInstance::get_fmu_state`] or
/// [`FmuInstance::deserialize_fmu_state`].
///
/// It belongs to the instance that made it and can only be used with (and freed by) that
/// instance. Dropping it without [`FmuInstance::free_fmu_state`] leaks it until the instance is
/// freed (`fmi2FreeInstance` releases all memory of an instance).
#[derive(Debug)]
pub struct FmuState {
    ptr: fmi2FMUstate,
    owner: usize,
}

// SAFETY: an FmuState is an opaque handle that is only ever passed back to its own instance's
// functions (checked by `owner`), which requires `&mut FmuInstance`; moving the handle between
// threads moves no access to the state's memory.
unsafe impl Send for FmuState {}

/// A co-simulation instance of an FMU.
///
/// Made by [`Fmu::instantiate`]. Every method maps to one FMI 2.0 function; `Ok` carries
/// [`Status::Ok`] or [`Status::Warning`], `Err` an [`FmiError`] with the function, the status,
/// the instance name and the FMU's last log messages. `fmi2FreeInstance` is called on drop, except
/// after `fmi2Fatal` (when the standard forbids any further call; the instance, its callbacks and
/// the library are then deliberately leaked so that a misbehaving FMU cannot reach freed memory).
///
/// # Threads
/// `FmuInstance` is `Send` but not `Sync`. FMI 2.0 does not require an FMU to be thread-safe, but it
/// allows an instance to be used from different threads as long as the calls are not
/// concurrent. Moving an `FmuInstance` to another thread moves all access with it; not being `Sync`
/// means no two threads can call it at once, not even through `&self`. The logger's per-instance
/// state is behind a mutex, and the shared [`Library`] is `Sync`. (An FMU that keeps per-thread
/// state would break this; such an FMU does not conform to the standard.)
///
/// ```compile_fail
/// fn assert_sync<T: Sync>() {}
/// assert_sync::<fmi2::import::FmuInstance>(); // an FmuInstance cannot be shared between threads
/// ```
pub struct FmuInstance {
    // Order matters for drop: the FMU instance is freed in `Drop::drop`; then the library
    // reference, then the FMU (which may remove the temporary directory), then the callbacks.
    component: fmi2Component,
    lib: Arc<Library>,
    fmu: Fmu,
    name: String,
    callbacks: Box<fmi2CallbackFunctions>,
    env: Box<LoggerEnv>,
}

// SAFETY: see "Threads" above. The raw component pointer is only used through `&self`/`&mut self`
// methods of this non-`Sync` type; the callbacks and logger environment are heap-pinned and
// thread-safe (`LoggerEnv` synchronises through a mutex); `Library` and `Fmu` are `Send + Sync`.
unsafe impl Send for FmuInstance {}

impl std::fmt::Debug for FmuInstance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuInstance")
            .field("name", &self.name)
            .field("model", &self.fmu.model_description().model_name)
            .field("component", &self.component)
            .finish()
    }
}

fn c_string(what: &'static str, value: &str) -> Result<CString, ImportError> {
    CString::new(value).map_err(|_| ImportError::InvalidString {
        what,
        value: value.to_owned(),
    })
}

#[inline]
fn bool_to_fmi(b: bool) -> fmi2Boolean {
    b as fmi2Boolean
}

/// Why a call was refused without calling the FMU.
const NOT_CALLED_AFTER_FATAL: &str = "not called: an earlier call into this FMU returned fmi2Fatal";

impl FmuInstance {
    pub(crate) fn instantiate(
        fmu: &Fmu,
        lib: Arc<Library>,
        instance_name: &str,
        visible: bool,
        logging_on: bool,
    ) -> Result<FmuInstance, ImportError> {
        let md = fmu.model_description();
        let name_c = c_string("instance name", instance_name)?;
        let guid_c = c_string("guid", &md.guid)?;
        let uri_c = c_string("resource location", fmu.resource_uri())?;
        let only_once = md
            .co_simulation
            .as_ref()
            .is_some_and(|cs| cs.can_be_instantiated_only_once_per_process);

        let env = LoggerEnv::new(instance_name);
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(fmi2rs_import_logger),
            allocateMemory: Some(allocate_memory),
            freeMemory: Some(free_memory),
            stepFinished: None,
            componentEnvironment: &*env as *const LoggerEnv as *mut c_void,
        });
        let fail = |detail: String, env: &LoggerEnv| FmiError {
            function: "fmi2Instantiate",
            status: if lib.is_fatal() {
                ErrorStatus::Fatal
            } else {
                ErrorStatus::Error
            },
            instance_name: instance_name.to_owned(),
            detail: Some(detail),
            log: env.recent(),
        };
        if lib.is_fatal() {
            return Err(fail(NOT_CALLED_AFTER_FATAL.into(), &env).into());
        }
        if lib.instance_created() > 0 && only_once {
            lib.instance_dropped();
            return Err(ImportError::OnlyOncePerProcess {
                model: md.model_name.clone(),
            });
        }
        // SAFETY: all strings are NUL-terminated and outlive the call; `callbacks` and the
        // environment it points to are boxed and kept alive by the returned FmuInstance until after
        // fmi2FreeInstance (or forever, after fmi2Fatal), so the FMU may keep the pointer.
        let component = unsafe {
            (lib.functions().instantiate)(
                name_c.as_ptr(),
                fmi2Type::fmi2CoSimulation,
                guid_c.as_ptr(),
                uri_c.as_ptr(),
                &*callbacks,
                bool_to_fmi(visible),
                bool_to_fmi(logging_on),
            )
        };
        if component.is_null() {
            lib.instance_dropped();
            return Err(fail("returned NULL".into(), &env).into());
        }
        Ok(FmuInstance {
            component,
            lib,
            fmu: fmu.clone(),
            name: instance_name.to_owned(),
            callbacks,
            env,
        })
    }

    /// The instance name given at instantiation.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The FMU this is an instance of.
    pub fn fmu(&self) -> &Fmu {
        &self.fmu
    }

    /// The value reference of the variable called `name` (see [`Fmu::value_reference`]).
    pub fn value_reference(&self, name: &str) -> Result<u32, ImportError> {
        self.fmu.value_reference(name)
    }

    /// The FMU's most recent log messages for this instance (at most
    /// [`LOG_RING_CAPACITY`](super::LOG_RING_CAPACITY)), oldest first.
    pub fn last_log_messages(&self) -> Vec<LogRecord> {
        self.env.recent()
    }

    // --- status plumbing -----------------------------------------------------------------

    #[inline]
    fn guard(&self, function: &'static str) -> Result<(), FmiError> {
        if self.lib.is_fatal() {
            Err(self.not_called(function, ErrorStatus::Fatal, NOT_CALLED_AFTER_FATAL))
        } else {
            Ok(())
        }
    }

    #[cold]
    fn not_called(&self, function: &'static str, status: ErrorStatus, why: &str) -> FmiError {
        FmiError {
            function,
            status,
            instance_name: self.name.clone(),
            detail: Some(why.to_owned()),
            log: self.env.recent(),
        }
    }

    #[inline]
    fn check(&self, function: &'static str, code: StatusCode) -> Result<Status, FmiError> {
        match code {
            0 => Ok(Status::Ok),
            1 => Ok(Status::Warning),
            _ => Err(self.failure(function, code)),
        }
    }

    #[cold]
    #[inline(never)]
    fn failure(&self, function: &'static str, code: StatusCode) -> FmiError {
        let status = ErrorStatus::from_code(code);
        if status == ErrorStatus::Fatal {
            self.lib.set_fatal();
        }
        FmiError {
            function,
            status,
            instance_name: self.name.clone(),
            detail: match status {
                ErrorStatus::Pending => {
                    Some("asynchronous steps are not supported by this importer".into())
                }
                ErrorStatus::Invalid(_) => {
                    Some("the FMU returned a value that is not an fmi2Status".into())
                }
                _ => None,
            },
            log: self.env.recent(),
        }
    }

    // --- lifecycle ------------------------------------------------------------------------

    /// `fmi2SetDebugLogging(loggingOn, categories)`; an empty `categories` means all.
    pub fn set_debug_logging(
        &mut self,
        logging_on: bool,
        categories: &[&str],
    ) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetDebugLogging";
        self.guard(F)?;
        let owned = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| {
                self.not_called(
                    F,
                    ErrorStatus::Error,
                    "not called: a category contains a NUL byte",
                )
            })?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: the component is live (not freed before drop); `ptrs` holds `ptrs.len()` valid
        // C strings that outlive the call.
        let code = unsafe {
            (self.lib.functions().set_debug_logging)(
                self.component,
                bool_to_fmi(logging_on),
                ptrs.len(),
                ptrs.as_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2SetupExperiment(toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetupExperiment";
        self.guard(F)?;
        // SAFETY: the component is live; all arguments are plain values.
        let code = unsafe {
            (self.lib.functions().setup_experiment)(
                self.component,
                bool_to_fmi(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                start,
                bool_to_fmi(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        };
        self.check(F, code)
    }

    fn component_call(
        &mut self,
        function: &'static str,
        f: unsafe extern "C" fn(fmi2Component) -> StatusCode,
    ) -> Result<Status, FmiError> {
        self.guard(function)?;
        // SAFETY: the component is live and `f` is one of its library's functions that take only
        // the component.
        let code = unsafe { f(self.component) };
        self.check(function, code)
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<Status, FmiError> {
        let f = self.lib.functions().enter_initialization_mode;
        self.component_call("fmi2EnterInitializationMode", f)
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<Status, FmiError> {
        let f = self.lib.functions().exit_initialization_mode;
        self.component_call("fmi2ExitInitializationMode", f)
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<Status, FmiError> {
        let f = self.lib.functions().terminate;
        self.component_call("fmi2Terminate", f)
    }

    /// `fmi2Reset`: back to the Instantiated state with start values restored.
    pub fn reset(&mut self) -> Result<Status, FmiError> {
        let f = self.lib.functions().reset;
        let r = self.component_call("fmi2Reset", f);
        if r.is_ok() {
            self.env.clear();
        }
        r
    }

    /// `fmi2DoStep(currentCommunicationPoint, communicationStepSize,
    /// noSetFMUStatePriorToCurrentPoint)`. `fmi2Discard` comes back as an error with
    /// [`ErrorStatus::Discard`].
    #[inline]
    pub fn do_step(
        &mut self,
        current_communication_point: f64,
        communication_step_size: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<Status, FmiError> {
        const F: &str = "fmi2DoStep";
        self.guard(F)?;
        // SAFETY: the component is live; all arguments are plain values.
        let code = unsafe {
            (self.lib.functions().do_step)(
                self.component,
                current_communication_point,
                communication_step_size,
                bool_to_fmi(no_set_fmu_state_prior),
            )
        };
        self.check(F, code)
    }

    /// `fmi2CancelStep`.
    pub fn cancel_step(&mut self) -> Result<Status, FmiError> {
        let f = self.lib.functions().cancel_step;
        self.component_call("fmi2CancelStep", f)
    }

    // --- values ---------------------------------------------------------------------------

    /// `fmi2GetReal`: `out[i]` = value of `vrs[i]`. No allocation.
    ///
    /// # Panics
    /// If `vrs` and `out` differ in length.
    #[inline]
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> Result<Status, FmiError> {
        const F: &str = "fmi2GetReal";
        assert_eq!(vrs.len(), out.len(), "{F}: vrs and out differ in length");
        self.guard(F)?;
        // SAFETY: the component is live; `vrs` and `out` are valid for `vrs.len()` elements.
        let code = unsafe {
            (self.lib.functions().get_real)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2SetReal`: sets `vrs[i]` to `values[i]`. No allocation.
    ///
    /// # Panics
    /// If `vrs` and `values` differ in length.
    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetReal";
        assert_eq!(
            vrs.len(),
            values.len(),
            "{F}: vrs and values differ in length"
        );
        self.guard(F)?;
        // SAFETY: the component is live; `vrs` and `values` are valid for `vrs.len()` elements.
        let code = unsafe {
            (self.lib.functions().set_real)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2GetInteger` (also for enumerations). No allocation.
    ///
    /// # Panics
    /// If `vrs` and `out` differ in length.
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Result<Status, FmiError> {
        const F: &str = "fmi2GetInteger";
        assert_eq!(vrs.len(), out.len(), "{F}: vrs and out differ in length");
        self.guard(F)?;
        // SAFETY: the component is live; `vrs` and `out` are valid for `vrs.len()` elements.
        let code = unsafe {
            (self.lib.functions().get_integer)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2SetInteger` (also for enumerations). No allocation.
    ///
    /// # Panics
    /// If `vrs` and `values` differ in length.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetInteger";
        assert_eq!(
            vrs.len(),
            values.len(),
            "{F}: vrs and values differ in length"
        );
        self.guard(F)?;
        // SAFETY: the component is live; `vrs` and `values` are valid for `vrs.len()` elements.
        let code = unsafe {
            (self.lib.functions().set_integer)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2GetBoolean`.
    ///
    /// # Panics
    /// If `vrs` and `out` differ in length.
    pub fn get_boolean(&self, vrs: &[u32], out: &mut [bool]) -> Result<Status, FmiError> {
        const F: &str = "fmi2GetBoolean";
        assert_eq!(vrs.len(), out.len(), "{F}: vrs and out differ in length");
        self.guard(F)?;
        // SAFETY: the component is live; `vrs` and `out` have equal lengths.
        let code =
            unsafe { get_booleans(self.lib.functions().get_boolean, self.component, vrs, out) };
        self.check(F, code)
    }

    /// `fmi2SetBoolean`.
    ///
    /// # Panics
    /// If `vrs` and `values` differ in length.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetBoolean";
        assert_eq!(
            vrs.len(),
            values.len(),
            "{F}: vrs and values differ in length"
        );
        self.guard(F)?;
        // SAFETY: the component is live; `vrs` and `values` have equal lengths.
        let code = unsafe {
            set_booleans(
                self.lib.functions().set_boolean,
                self.component,
                vrs,
                values,
            )
        };
        self.check(F, code)
    }

    /// `fmi2GetString`: the values, copied (a NULL string reads as empty; invalid UTF-8 is
    /// replaced).
    pub fn get_string(&self, vrs: &[u32]) -> Result<Vec<String>, FmiError> {
        const F: &str = "fmi2GetString";
        self.guard(F)?;
        let mut raw: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: the component is live; `vrs` and `raw` are valid for `vrs.len()` elements.
        let code = unsafe {
            (self.lib.functions().get_string)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                raw.as_mut_ptr(),
            )
        };
        self.check(F, code)?;
        Ok(raw
            .iter()
            .map(|&p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: the FMU returned NUL-terminated strings that stay valid until its
                    // next call; they are copied right here.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    /// `fmi2SetString`.
    ///
    /// # Panics
    /// If `vrs` and `values` differ in length.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetString";
        assert_eq!(
            vrs.len(),
            values.len(),
            "{F}: vrs and values differ in length"
        );
        self.guard(F)?;
        let owned = values
            .iter()
            .map(|v| CString::new(*v))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| {
                self.not_called(
                    F,
                    ErrorStatus::Error,
                    "not called: a value contains a NUL byte",
                )
            })?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: the component is live; `vrs` and `ptrs` are valid for `vrs.len()` elements and
        // the strings outlive the call (the FMU copies them).
        let code = unsafe {
            (self.lib.functions().set_string)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                ptrs.as_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2SetRealInputDerivatives`: the `orders[i]`-th derivative of input `vrs[i]`.
    ///
    /// # Panics
    /// If the slices differ in length.
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetRealInputDerivatives";
        assert!(
            vrs.len() == orders.len() && vrs.len() == values.len(),
            "{F}: slices differ in length"
        );
        self.guard(F)?;
        // SAFETY: the component is live; all slices are valid for `vrs.len()` elements.
        let code = unsafe {
            (self.lib.functions().set_real_input_derivatives)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                values.as_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2GetRealOutputDerivatives`: the `orders[i]`-th derivative of output `vrs[i]`.
    ///
    /// # Panics
    /// If the slices differ in length.
    pub fn get_real_output_derivatives(
        &self,
        vrs: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<Status, FmiError> {
        const F: &str = "fmi2GetRealOutputDerivatives";
        assert!(
            vrs.len() == orders.len() && vrs.len() == out.len(),
            "{F}: slices differ in length"
        );
        self.guard(F)?;
        // SAFETY: the component is live; all slices are valid for `vrs.len()` elements.
        let code = unsafe {
            (self.lib.functions().get_real_output_derivatives)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        self.check(F, code)
    }

    /// `fmi2GetDirectionalDerivative`: `dv_unknown = J · dv_known` for the given unknowns and
    /// knowns.
    ///
    /// # Panics
    /// If `unknowns`/`dv_unknown` or `knowns`/`dv_known` differ in length.
    pub fn get_directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<Status, FmiError> {
        const F: &str = "fmi2GetDirectionalDerivative";
        assert_eq!(unknowns.len(), dv_unknown.len(), "{F}: unknowns length");
        assert_eq!(knowns.len(), dv_known.len(), "{F}: knowns length");
        self.guard(F)?;
        // SAFETY: the component is live; each slice is valid for the length passed with it.
        let code = unsafe {
            (self.lib.functions().get_directional_derivative)(
                self.component,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                dv_known.as_ptr(),
                dv_unknown.as_mut_ptr(),
            )
        };
        self.check(F, code)
    }

    // --- status queries -------------------------------------------------------------------

    /// `fmi2GetStatus(kind)` (an `fmi2Status` value, e.g. for `fmi2DoStepStatus`).
    pub fn get_status(&self, kind: fmi2StatusKind) -> Result<fmi2Status, FmiError> {
        const F: &str = "fmi2GetStatus";
        self.guard(F)?;
        let mut value: c_int = 0;
        // SAFETY: the component is live; `value` is a valid out-pointer.
        let code = unsafe { (self.lib.functions().get_status)(self.component, kind, &mut value) };
        self.check(F, code)?;
        status_from_code(value).ok_or_else(|| {
            self.not_called(
                F,
                ErrorStatus::Invalid(value),
                "the FMU returned a value that is not an fmi2Status",
            )
        })
    }

    /// `fmi2GetRealStatus(kind)`.
    pub fn get_real_status(&self, kind: fmi2StatusKind) -> Result<f64, FmiError> {
        const F: &str = "fmi2GetRealStatus";
        self.guard(F)?;
        let mut value = 0.0;
        // SAFETY: the component is live; `value` is a valid out-pointer.
        let code =
            unsafe { (self.lib.functions().get_real_status)(self.component, kind, &mut value) };
        self.check(F, code)?;
        Ok(value)
    }

    /// `fmi2GetIntegerStatus(kind)`.
    pub fn get_integer_status(&self, kind: fmi2StatusKind) -> Result<i32, FmiError> {
        const F: &str = "fmi2GetIntegerStatus";
        self.guard(F)?;
        let mut value = 0;
        // SAFETY: the component is live; `value` is a valid out-pointer.
        let code =
            unsafe { (self.lib.functions().get_integer_status)(self.component, kind, &mut value) };
        self.check(F, code)?;
        Ok(value)
    }

    /// `fmi2GetBooleanStatus(kind)`.
    pub fn get_boolean_status(&self, kind: fmi2StatusKind) -> Result<bool, FmiError> {
        const F: &str = "fmi2GetBooleanStatus";
        self.guard(F)?;
        let mut value: fmi2Boolean = 0;
        // SAFETY: the component is live; `value` is a valid out-pointer.
        let code =
            unsafe { (self.lib.functions().get_boolean_status)(self.component, kind, &mut value) };
        self.check(F, code)?;
        Ok(value != 0)
    }

    /// `fmi2GetStringStatus(kind)`, copied.
    pub fn get_string_status(&self, kind: fmi2StatusKind) -> Result<String, FmiError> {
        const F: &str = "fmi2GetStringStatus";
        self.guard(F)?;
        let mut value: fmi2String = std::ptr::null();
        // SAFETY: the component is live; `value` is a valid out-pointer.
        let code =
            unsafe { (self.lib.functions().get_string_status)(self.component, kind, &mut value) };
        self.check(F, code)?;
        Ok(if value.is_null() {
            String::new()
        } else {
            // SAFETY: the FMU returned a NUL-terminated string valid until its next call; copied
            // right here.
            unsafe { CStr::from_ptr(value) }
                .to_string_lossy()
                .into_owned()
        })
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`: the end time of the last successful step.
    pub fn last_successful_time(&self) -> Result<f64, FmiError> {
        self.get_real_status(fmi2StatusKind::fmi2LastSuccessfulTime)
    }

    /// `fmi2GetBooleanStatus(fmi2Terminated)`: whether the slave wants to end the simulation.
    pub fn terminated(&self) -> Result<bool, FmiError> {
        self.get_boolean_status(fmi2StatusKind::fmi2Terminated)
    }

    // --- FMU state ------------------------------------------------------------------------

    fn owns(&self, function: &'static str, state: &FmuState) -> Result<(), FmiError> {
        if state.owner == self.component as usize {
            Ok(())
        } else {
            Err(self.not_called(
                function,
                ErrorStatus::Error,
                "not called: the FMU state belongs to another instance",
            ))
        }
    }

    /// `fmi2GetFMUstate` into a new state.
    pub fn get_fmu_state(&self) -> Result<FmuState, FmiError> {
        const F: &str = "fmi2GetFMUstate";
        self.guard(F)?;
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: the component is live; `ptr` is NULL, which asks the FMU for a new state.
        let code = unsafe { (self.lib.functions().get_fmu_state)(self.component, &mut ptr) };
        self.check(F, code)?;
        if ptr.is_null() {
            return Err(self.not_called(F, ErrorStatus::Error, "returned no state (NULL)"));
        }
        Ok(FmuState {
            ptr,
            owner: self.component as usize,
        })
    }

    /// `fmi2GetFMUstate` into an existing state (overwriting it, no new allocation by the FMU).
    pub fn update_fmu_state(&self, state: &mut FmuState) -> Result<Status, FmiError> {
        const F: &str = "fmi2GetFMUstate";
        self.guard(F)?;
        self.owns(F, state)?;
        // SAFETY: the component is live; `state.ptr` is a state this instance made.
        let code = unsafe { (self.lib.functions().get_fmu_state)(self.component, &mut state.ptr) };
        self.check(F, code)
    }

    /// `fmi2SetFMUstate`: restore a state taken earlier.
    pub fn set_fmu_state(&mut self, state: &FmuState) -> Result<Status, FmiError> {
        const F: &str = "fmi2SetFMUstate";
        self.guard(F)?;
        self.owns(F, state)?;
        // SAFETY: the component is live; `state.ptr` is a state this instance made.
        let code = unsafe { (self.lib.functions().set_fmu_state)(self.component, state.ptr) };
        self.check(F, code)
    }

    /// `fmi2FreeFMUstate`.
    pub fn free_fmu_state(&mut self, state: FmuState) -> Result<Status, FmiError> {
        const F: &str = "fmi2FreeFMUstate";
        self.guard(F)?;
        self.owns(F, &state)?;
        let mut ptr = state.ptr;
        // SAFETY: the component is live; `ptr` is a state this instance made, and `state` is
        // consumed so it cannot be used again.
        let code = unsafe { (self.lib.functions().free_fmu_state)(self.component, &mut ptr) };
        self.check(F, code)
    }

    /// `fmi2SerializedFMUstateSize` + `fmi2SerializeFMUstate`: the state as bytes.
    pub fn serialize_fmu_state(&self, state: &FmuState) -> Result<Vec<u8>, FmiError> {
        const F: &str = "fmi2SerializedFMUstateSize";
        const G: &str = "fmi2SerializeFMUstate";
        self.guard(F)?;
        self.owns(F, state)?;
        let mut size = 0usize;
        // SAFETY: the component is live; `state.ptr` is its state; `size` is a valid out-pointer.
        let code = unsafe {
            (self.lib.functions().serialized_fmu_state_size)(self.component, state.ptr, &mut size)
        };
        self.check(F, code)?;
        let mut bytes = vec![0u8; size];
        // SAFETY: as above; `bytes` is valid for `size` bytes.
        let code = unsafe {
            (self.lib.functions().serialize_fmu_state)(
                self.component,
                state.ptr,
                bytes.as_mut_ptr().cast(),
                size,
            )
        };
        self.check(G, code)?;
        Ok(bytes)
    }

    /// `fmi2DeSerializeFMUstate`: a new state from bytes made by
    /// [`serialize_fmu_state`](Self::serialize_fmu_state).
    pub fn deserialize_fmu_state(&self, bytes: &[u8]) -> Result<FmuState, FmiError> {
        const F: &str = "fmi2DeSerializeFMUstate";
        self.guard(F)?;
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: the component is live; `bytes` is valid for its length; `ptr` is NULL, which
        // asks for a new state.
        let code = unsafe {
            (self.lib.functions().de_serialize_fmu_state)(
                self.component,
                bytes.as_ptr().cast(),
                bytes.len(),
                &mut ptr,
            )
        };
        self.check(F, code)?;
        if ptr.is_null() {
            return Err(self.not_called(F, ErrorStatus::Error, "returned no state (NULL)"));
        }
        Ok(FmuState {
            ptr,
            owner: self.component as usize,
        })
    }
}

impl Drop for FmuInstance {
    fn drop(&mut self) {
        if self.lib.is_fatal() {
            log::warn!(
                target: "fmu",
                "[{}] not calling fmi2FreeInstance after fmi2Fatal; the instance is leaked",
                self.name
            );
            // The FMU may still hold pointers to the callbacks and the logger environment, and its
            // code must stay mapped: leak all three rather than risk a use after free.
            let env = std::mem::replace(&mut self.env, LoggerEnv::new(&self.name));
            Box::leak(env);
            let callbacks = std::mem::replace(
                &mut self.callbacks,
                Box::new(fmi2CallbackFunctions {
                    logger: None,
                    allocateMemory: None,
                    freeMemory: None,
                    stepFinished: None,
                    componentEnvironment: std::ptr::null_mut(),
                }),
            );
            Box::leak(callbacks);
            std::mem::forget(Arc::clone(&self.lib));
        } else {
            // SAFETY: the component is live and freed exactly once, here; the callbacks and the
            // logger environment are still alive (they drop after this function).
            unsafe { (self.lib.functions().free_instance)(self.component) };
        }
        self.lib.instance_dropped();
    }
}
