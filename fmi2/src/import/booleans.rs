//! `fmi2Boolean` conversion for `fmi2GetBoolean`/`fmi2SetBoolean`: the C type is an `int`, so
//! Rust `bool`s go through a small buffer on the stack (no allocation per call).

use crate::ffi::{fmi2Boolean, fmi2Component};

use super::library::{GetFn, SetFn, StatusCode};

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
