//! [`StepCalls`]: the calls a master makes every communication step, as bare C calls.
//!
//! The safe methods of [`Instance`] turn every status into a `Result` carrying an [`FmiError`]
//! (function, status, instance name, the FMU's recent log). That is right for a call made once,
//! but a master exchanging a handful of values per step pays for the conversion on every call,
//! through two or three layers of large results. Here a call is the C call and one comparison:
//! success is `Ok(())` (`fmi2OK` or `fmi2Warning`, which the FMU has already logged), a failure
//! is a two-word [`StepFailure`] that [`Instance::step_error`] turns into the full [`FmiError`]
//! once the loop is left.

use std::marker::PhantomData;

use crate::ffi::{fmi2Boolean, fmi2Component};

use super::error::{ErrorStatus, FmiError};
use super::instance::{Instance, NOT_CALLED_AFTER_FATAL};
use super::library::{DoStepFn, GetFn, Library, SetFn, StatusCode};

/// Which per-step function failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepCall {
    /// `fmi2GetReal`.
    GetReal,
    /// `fmi2GetInteger`.
    GetInteger,
    /// `fmi2GetBoolean`.
    GetBoolean,
    /// `fmi2SetReal`.
    SetReal,
    /// `fmi2SetInteger`.
    SetInteger,
    /// `fmi2SetBoolean`.
    SetBoolean,
    /// `fmi2DoStep`.
    DoStep,
}

impl StepCall {
    /// The FMI function's name, e.g. `"fmi2DoStep"`.
    pub fn function(self) -> &'static str {
        match self {
            StepCall::GetReal => "fmi2GetReal",
            StepCall::GetInteger => "fmi2GetInteger",
            StepCall::GetBoolean => "fmi2GetBoolean",
            StepCall::SetReal => "fmi2SetReal",
            StepCall::SetInteger => "fmi2SetInteger",
            StepCall::SetBoolean => "fmi2SetBoolean",
            StepCall::DoStep => "fmi2DoStep",
        }
    }
}

/// A failed [`StepCalls`] call: small enough to travel in registers. Turn it into the full
/// error with [`Instance::step_error`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepFailure {
    /// The function.
    pub call: StepCall,
    /// What it returned, or `None` if it was not called because an earlier call into the same
    /// library returned `fmi2Fatal`.
    pub code: Option<StatusCode>,
}

/// How many Booleans are converted to `fmi2Boolean` on the stack per C call (a longer batch is
/// passed in several calls of this many values).
const BOOLEAN_CHUNK: usize = 64;

/// `fmi2GetBoolean` of `vrs` into `out` (equal lengths) through a buffer on the stack, in
/// calls of at most [`BOOLEAN_CHUNK`] values; the first status other than OK or Warning ends it.
///
/// # Safety
/// `component` must be a live instance of the library `get` comes from.
pub(super) unsafe fn get_booleans(
    get: GetFn<fmi2Boolean>,
    component: fmi2Component,
    vrs: &[u32],
    out: &mut [bool],
) -> StatusCode {
    let mut raw: [fmi2Boolean; BOOLEAN_CHUNK] = [0; BOOLEAN_CHUNK];
    let mut code = 0;
    for (vrs, out) in vrs.chunks(BOOLEAN_CHUNK).zip(out.chunks_mut(BOOLEAN_CHUNK)) {
        // SAFETY: per the contract; `raw` holds at least `vrs.len()` elements.
        let c = unsafe { get(component, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr()) };
        if c != 0 && c != 1 {
            return c;
        }
        code = code.max(c);
        for (o, r) in out.iter_mut().zip(&raw) {
            *o = *r != 0;
        }
    }
    code
}

/// `fmi2SetBoolean` of `vrs` to `values` (equal lengths), like [`get_booleans`].
///
/// # Safety
/// `component` must be a live instance of the library `set` comes from.
pub(super) unsafe fn set_booleans(
    set: SetFn<fmi2Boolean>,
    component: fmi2Component,
    vrs: &[u32],
    values: &[bool],
) -> StatusCode {
    let mut raw: [fmi2Boolean; BOOLEAN_CHUNK] = [0; BOOLEAN_CHUNK];
    let mut code = 0;
    for (vrs, values) in vrs.chunks(BOOLEAN_CHUNK).zip(values.chunks(BOOLEAN_CHUNK)) {
        for (r, v) in raw.iter_mut().zip(values) {
            *r = fmi2Boolean::from(*v);
        }
        // SAFETY: per the contract; `raw` holds at least `vrs.len()` elements.
        let c = unsafe { set(component, vrs.as_ptr(), vrs.len(), raw.as_ptr()) };
        if c != 0 && c != 1 {
            return c;
        }
        code = code.max(c);
    }
    code
}

/// The per-step FMI functions of one [`Instance`] (`fmi2Get*`/`fmi2Set*` of the numeric types,
/// `fmi2DoStep`), bound to it. Made by [`Instance::step_calls`], which borrows the instance
/// mutably: while this exists the instance is alive and nothing else calls it.
///
/// Every call first checks the library's fatal flag (after `fmi2Fatal` from any instance of the
/// library nothing may be called), like the safe methods do.
pub struct StepCalls<'a> {
    component: fmi2Component,
    lib: &'a Library,
    get_real: GetFn<f64>,
    get_integer: GetFn<i32>,
    get_boolean: GetFn<fmi2Boolean>,
    set_real: SetFn<f64>,
    set_integer: SetFn<i32>,
    set_boolean: SetFn<fmi2Boolean>,
    do_step: DoStepFn,
    _instance: PhantomData<&'a mut Instance>,
}

impl std::fmt::Debug for StepCalls<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepCalls")
            .field("component", &self.component)
            .finish_non_exhaustive()
    }
}

impl<'a> StepCalls<'a> {
    pub(crate) fn new(component: fmi2Component, lib: &'a Library) -> Self {
        let f = lib.functions();
        StepCalls {
            component,
            lib,
            get_real: f.get_real,
            get_integer: f.get_integer,
            get_boolean: f.get_boolean,
            set_real: f.set_real,
            set_integer: f.set_integer,
            set_boolean: f.set_boolean,
            do_step: f.do_step,
            _instance: PhantomData,
        }
    }

    /// `Err` if the library is fatal (nothing may be called).
    #[inline]
    fn callable(&self, call: StepCall) -> Result<(), StepFailure> {
        if self.lib.is_fatal() {
            Err(StepFailure { call, code: None })
        } else {
            Ok(())
        }
    }

    /// `fmi2OK` and `fmi2Warning` are success; anything else a failure (and `fmi2Fatal` marks
    /// the library fatal at once, before any other instance is called).
    #[inline]
    fn status(&self, call: StepCall, code: StatusCode) -> Result<(), StepFailure> {
        if code == 0 || code == 1 {
            Ok(())
        } else {
            Err(self.failed(call, code))
        }
    }

    #[cold]
    #[inline(never)]
    fn failed(&self, call: StepCall, code: StatusCode) -> StepFailure {
        if ErrorStatus::from_code(code) == ErrorStatus::Fatal {
            self.lib.set_fatal();
        }
        StepFailure {
            call,
            code: Some(code),
        }
    }

    /// `fmi2GetReal`: `out[i]` = value of `vrs[i]`.
    ///
    /// # Panics
    /// If `vrs` and `out` differ in length.
    #[inline]
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> Result<(), StepFailure> {
        assert_eq!(vrs.len(), out.len(), "fmi2GetReal: vrs and out differ");
        self.callable(StepCall::GetReal)?;
        // SAFETY: the component is live (the instance is borrowed for 'a); both slices hold
        // `vrs.len()` elements.
        let code =
            unsafe { (self.get_real)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.status(StepCall::GetReal, code)
    }

    /// `fmi2GetInteger`.
    ///
    /// # Panics
    /// If `vrs` and `out` differ in length.
    #[inline]
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Result<(), StepFailure> {
        assert_eq!(vrs.len(), out.len(), "fmi2GetInteger: vrs and out differ");
        self.callable(StepCall::GetInteger)?;
        // SAFETY: as in `get_real`.
        let code = unsafe {
            (self.get_integer)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.status(StepCall::GetInteger, code)
    }

    /// `fmi2GetBoolean` (converted through a buffer on the stack: no allocation).
    ///
    /// # Panics
    /// If `vrs` and `out` differ in length.
    pub fn get_boolean(&self, vrs: &[u32], out: &mut [bool]) -> Result<(), StepFailure> {
        assert_eq!(vrs.len(), out.len(), "fmi2GetBoolean: vrs and out differ");
        self.callable(StepCall::GetBoolean)?;
        // SAFETY: the component is live (the instance is borrowed for 'a).
        let code = unsafe { get_booleans(self.get_boolean, self.component, vrs, out) };
        self.status(StepCall::GetBoolean, code)
    }

    /// `fmi2SetReal`.
    ///
    /// # Panics
    /// If `vrs` and `values` differ in length.
    #[inline]
    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> Result<(), StepFailure> {
        assert_eq!(
            vrs.len(),
            values.len(),
            "fmi2SetReal: vrs and values differ"
        );
        self.callable(StepCall::SetReal)?;
        // SAFETY: as in `get_real`.
        let code =
            unsafe { (self.set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.status(StepCall::SetReal, code)
    }

    /// `fmi2SetInteger`.
    ///
    /// # Panics
    /// If `vrs` and `values` differ in length.
    #[inline]
    pub fn set_integer(&self, vrs: &[u32], values: &[i32]) -> Result<(), StepFailure> {
        assert_eq!(
            vrs.len(),
            values.len(),
            "fmi2SetInteger: vrs and values differ"
        );
        self.callable(StepCall::SetInteger)?;
        // SAFETY: as in `get_real`.
        let code =
            unsafe { (self.set_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.status(StepCall::SetInteger, code)
    }

    /// `fmi2SetBoolean` (converted through a buffer on the stack: no allocation).
    ///
    /// # Panics
    /// If `vrs` and `values` differ in length.
    pub fn set_boolean(&self, vrs: &[u32], values: &[bool]) -> Result<(), StepFailure> {
        assert_eq!(
            vrs.len(),
            values.len(),
            "fmi2SetBoolean: vrs and values differ"
        );
        self.callable(StepCall::SetBoolean)?;
        // SAFETY: the component is live (the instance is borrowed for 'a).
        let code = unsafe { set_booleans(self.set_boolean, self.component, vrs, values) };
        self.status(StepCall::SetBoolean, code)
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)`.
    #[inline]
    pub fn do_step(&self, t: f64, h: f64) -> Result<(), StepFailure> {
        self.callable(StepCall::DoStep)?;
        // SAFETY: the component is live; all arguments are plain values.
        let code = unsafe { (self.do_step)(self.component, t, h, 1) };
        self.status(StepCall::DoStep, code)
    }
}

impl Instance {
    /// The per-step calls of this instance as bare C calls (see [`StepCalls`]), for a master's
    /// inner loop; the instance stays borrowed while they exist.
    pub fn step_calls(&mut self) -> StepCalls<'_> {
        StepCalls::new(self.component(), self.library())
    }

    /// The full error of a failed [`StepCalls`] call: what [`Instance`]'s safe method would have
    /// returned, with the FMU's log as it is now.
    pub fn step_error(&self, failure: StepFailure) -> FmiError {
        let function = failure.call.function();
        match failure.code {
            Some(code) => self.failure(function, code),
            None => self.not_called(function, ErrorStatus::Fatal, NOT_CALLED_AFTER_FATAL),
        }
    }
}
