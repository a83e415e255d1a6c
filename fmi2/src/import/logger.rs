//! The host side of FMU logging: the `fmi2CallbackLogger` (a C shim, `csrc/logger.c`, because
//! the callback is variadic), the Rust sink it calls, and the per-instance ring buffer of recent
//! messages that errors quote.
//!
//! Every message goes to the [`log`] crate with target `"fmu"` (level from its status: OK →
//! info, Warning/Discard → warn, Error/Fatal → error) and into the instance's ring buffer of the
//! last [`LOG_RING_CAPACITY`] messages.

use std::collections::VecDeque;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::fmt;
use std::sync::Mutex;

use crate::ffi::{fmi2ComponentEnvironment, fmi2Status, fmi2String};

/// How many recent log messages each instance keeps for error reports.
pub const LOG_RING_CAPACITY: usize = 50;

/// One message an FMU sent to the logger callback.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogRecord {
    /// The instance name the FMU passed (normally the name given at instantiation).
    pub instance_name: String,
    /// The status the FMU passed; an out-of-range value is recorded as `fmi2Error`.
    pub status: fmi2Status,
    /// The category the FMU passed (e.g. `logStatusError`), empty if NULL.
    pub category: String,
    /// The formatted message.
    pub message: String,
}

impl fmt::Display for LogRecord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "[{}] {} {}: {}",
            status_name(self.status),
            self.instance_name,
            self.category,
            self.message
        )
    }
}

/// The FMI name of a status, e.g. `fmi2Warning`.
pub fn status_name(s: fmi2Status) -> &'static str {
    match s {
        fmi2Status::fmi2OK => "fmi2OK",
        fmi2Status::fmi2Warning => "fmi2Warning",
        fmi2Status::fmi2Discard => "fmi2Discard",
        fmi2Status::fmi2Error => "fmi2Error",
        fmi2Status::fmi2Fatal => "fmi2Fatal",
        fmi2Status::fmi2Pending => "fmi2Pending",
    }
}

/// An FMI status from its C value, if in range.
pub(crate) fn status_from_code(code: c_int) -> Option<fmi2Status> {
    Some(match code {
        0 => fmi2Status::fmi2OK,
        1 => fmi2Status::fmi2Warning,
        2 => fmi2Status::fmi2Discard,
        3 => fmi2Status::fmi2Error,
        4 => fmi2Status::fmi2Fatal,
        5 => fmi2Status::fmi2Pending,
        _ => return None,
    })
}

type Sink = unsafe extern "C" fn(
    env: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
);

unsafe extern "C" {
    /// The variadic logger of `csrc/logger.c`. Its `componentEnvironment` must point to a
    /// [`LoggerEnv`] (whose first field is the sink it calls).
    pub(crate) fn fmi2rs_import_logger(
        componentEnvironment: fmi2ComponentEnvironment,
        instanceName: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

/// What the component environment pointer of one instance points to.
///
/// `#[repr(C)]` with the sink first: that is the layout the C shim reads
/// (`struct fmi2rs_logger_env`). Lives in a `Box` owned by the instance, so its address is stable
/// from before `fmi2Instantiate` until after `fmi2FreeInstance`.
#[repr(C)]
pub(crate) struct LoggerEnv {
    sink: Sink,
    instance_name: String,
    ring: Mutex<VecDeque<LogRecord>>,
}

impl LoggerEnv {
    pub(crate) fn new(instance_name: &str) -> Box<LoggerEnv> {
        Box::new(LoggerEnv {
            sink: log_sink,
            instance_name: instance_name.to_owned(),
            ring: Mutex::new(VecDeque::with_capacity(LOG_RING_CAPACITY)),
        })
    }

    /// The recent messages, oldest first.
    pub(crate) fn recent(&self) -> Vec<LogRecord> {
        let ring = self.ring.lock().unwrap_or_else(|e| e.into_inner());
        ring.iter().cloned().collect()
    }

    /// Forget the recent messages (after `fmi2Reset`: a new run's errors must not quote the
    /// previous run's messages).
    pub(crate) fn clear(&self) {
        self.ring.lock().unwrap_or_else(|e| e.into_inner()).clear();
    }

    fn record(&self, record: LogRecord) {
        let level = match record.status {
            fmi2Status::fmi2OK | fmi2Status::fmi2Pending => log::Level::Info,
            fmi2Status::fmi2Warning | fmi2Status::fmi2Discard => log::Level::Warn,
            fmi2Status::fmi2Error | fmi2Status::fmi2Fatal => log::Level::Error,
        };
        log::log!(target: "fmu", level, "{record}");
        let mut ring = self.ring.lock().unwrap_or_else(|e| e.into_inner());
        if ring.len() == LOG_RING_CAPACITY {
            ring.pop_front();
        }
        ring.push_back(record);
    }
}

/// # Safety
/// `p` is NULL or a NUL-terminated string valid for the duration of the call.
unsafe fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: non-NULL, and the caller guarantees a valid NUL-terminated string.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Called by the C shim with the formatted message.
///
/// # Safety
/// `env` points to a live [`LoggerEnv`] (the shim only calls the sink it found there); the
/// strings are NULL or NUL-terminated and valid for the duration of the call.
unsafe extern "C" fn log_sink(
    env: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    // No panic may unwind into the FMU's C code.
    let _ = std::panic::catch_unwind(|| {
        // SAFETY: see the function's safety contract; LoggerEnv is only read through `&`, and its
        // mutable part is behind a Mutex (an FMU may log from any thread).
        let env = unsafe { &*(env as *const LoggerEnv) };
        // SAFETY: the strings are valid for this call (contract above).
        let (instance, category, message) =
            unsafe { (lossy(instance_name), lossy(category), lossy(message)) };
        env.record(LogRecord {
            instance_name: if instance.is_empty() {
                env.instance_name.clone()
            } else {
                instance
            },
            status: status_from_code(status).unwrap_or(fmi2Status::fmi2Error),
            category,
            message,
        });
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;

    fn call(env: &LoggerEnv, status: fmi2Status, format: &CStr, arg: &CStr) {
        let inst = CString::new("inst").unwrap();
        let cat = CString::new("logAll").unwrap();
        // SAFETY: env is a live LoggerEnv; the format takes exactly one string argument.
        unsafe {
            fmi2rs_import_logger(
                env as *const LoggerEnv as *mut c_void,
                inst.as_ptr(),
                status,
                cat.as_ptr(),
                format.as_ptr(),
                arg.as_ptr(),
            )
        };
    }

    #[test]
    fn formats_and_keeps_the_last_messages() {
        let env = LoggerEnv::new("inst");
        call(&env, fmi2Status::fmi2OK, c"hello %s!", c"world");
        let r = env.recent();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].message, "hello world!");
        assert_eq!(r[0].category, "logAll");
        assert_eq!(r[0].instance_name, "inst");
        assert_eq!(r[0].status, fmi2Status::fmi2OK);

        // A message far longer than the shim's stack buffer.
        let long = CString::new("x".repeat(100_000)).unwrap();
        call(&env, fmi2Status::fmi2Error, c"<%s>", &long);
        let r = env.recent();
        assert_eq!(r[1].message.len(), 100_002);
        assert!(r[1].message.starts_with("<xxx") && r[1].message.ends_with("x>"));

        // `%` text passed as the argument of "%s" stays verbatim.
        call(&env, fmi2Status::fmi2Warning, c"%s", c"100% done %d");
        assert_eq!(env.recent()[2].message, "100% done %d");

        for i in 0..(LOG_RING_CAPACITY + 7) {
            let s = CString::new(i.to_string()).unwrap();
            call(&env, fmi2Status::fmi2OK, c"%s", &s);
        }
        let r = env.recent();
        assert_eq!(r.len(), LOG_RING_CAPACITY);
        assert_eq!(r[0].message, "7");
        assert_eq!(
            r.last().unwrap().message,
            (LOG_RING_CAPACITY + 6).to_string()
        );
    }

    #[test]
    fn null_strings_and_null_env_are_harmless() {
        let env = LoggerEnv::new("fallback");
        // SAFETY: env is live; NULL strings are allowed by the sink; NULL env is ignored by C.
        unsafe {
            fmi2rs_import_logger(
                &*env as *const LoggerEnv as *mut c_void,
                std::ptr::null(),
                fmi2Status::fmi2OK,
                std::ptr::null(),
                std::ptr::null(),
            );
            fmi2rs_import_logger(
                std::ptr::null_mut(),
                std::ptr::null(),
                fmi2Status::fmi2OK,
                std::ptr::null(),
                c"ignored".as_ptr(),
            );
        }
        let r = env.recent();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].instance_name, "fallback");
        assert_eq!(r[0].message, "");
    }
}
