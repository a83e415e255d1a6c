//! Logging through the host's `fmi2CallbackLogger`, and the [`Context`] a model's hooks receive.
//!
//! Policy: warnings, discards, errors and fatals always reach the host (a user must hear about
//! a clamped value or a failed step even with debug logging off); `logEvents`, `logAll` and the
//! per-call trace `logCalls` only when `fmi2SetDebugLogging` turned them on.

use crate::ffi::{fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status};
use std::cell::Cell;
use std::ffi::CString;
use std::path::PathBuf;

/// Log categories this runtime declares in `LogCategories` (name, description).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Initialization, steps that change mode, resets",
    ),
    (
        "logStatusWarning",
        "Messages of calls that return fmi2Warning",
    ),
    (
        "logStatusDiscard",
        "Messages of calls that return fmi2Discard",
    ),
    ("logStatusError", "Messages of calls that return fmi2Error"),
    ("logStatusFatal", "Messages of calls that return fmi2Fatal"),
    ("logAll", "Everything, including model diagnostics"),
    ("logCalls", "A trace line for every FMI function call"),
];

/// Index of `logCalls` in [`LOG_CATEGORIES`] (checked by a test): every FMI call asks whether to
/// trace, so that question must not search the table by name.
const LOG_CALLS: usize = 6;

/// Severity of a message, in the order of `fmi2Status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// Informational.
    Ok,
    /// Something the user should know; the call still succeeds (returns `fmi2Warning`).
    Warning,
    /// The step could not be completed (returns `fmi2Discard`).
    Discard,
    /// The call failed (returns `fmi2Error`).
    Error,
    /// The instance is unusable (returns `fmi2Fatal`).
    Fatal,
}

impl Severity {
    /// The matching `fmi2Status`.
    pub fn status(self) -> fmi2Status {
        match self {
            Severity::Ok => fmi2Status::fmi2OK,
            Severity::Warning => fmi2Status::fmi2Warning,
            Severity::Discard => fmi2Status::fmi2Discard,
            Severity::Error => fmi2Status::fmi2Error,
            Severity::Fatal => fmi2Status::fmi2Fatal,
        }
    }

    fn category(self) -> &'static str {
        match self {
            Severity::Ok => "logAll",
            Severity::Warning => "logStatusWarning",
            Severity::Discard => "logStatusDiscard",
            Severity::Error => "logStatusError",
            Severity::Fatal => "logStatusFatal",
        }
    }
}

/// The host's logger callback plus this instance's logging switches.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    logging_on: bool,
    enabled: [bool; LOG_CATEGORIES.len()],
    /// `logging_on && enabled[LOG_CALLS] && callback.is_some()`, kept up to date by
    /// [`Self::set_debug_logging`]: asked on every FMI call.
    trace_calls: bool,
}

// SAFETY: the environment pointer is only passed back to the host's own callback, on whatever
// thread the host calls us from; FMI leaves thread discipline to the host.
unsafe impl Send for Logger {}

impl Logger {
    /// A logger for one instance. `callback` may be `None` (messages are then dropped).
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Self {
        Logger {
            callback,
            environment,
            instance_name: to_cstring(instance_name),
            logging_on,
            enabled: [true; LOG_CATEGORIES.len()],
            trace_calls: logging_on && callback.is_some(),
        }
    }

    /// The instance name as given to `fmi2Instantiate`.
    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("?")
    }

    /// `fmi2SetDebugLogging`: switch debug logging, for all categories (empty list) or the named
    /// ones. Returns the names that are not categories of this FMU.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Vec<String> {
        if categories.is_empty() {
            self.logging_on = on;
            self.enabled = [true; LOG_CATEGORIES.len()];
            self.update_trace_calls();
            return Vec::new();
        }
        if on && !self.logging_on {
            // Turning debug logging on for named categories: only those.
            self.enabled = [false; LOG_CATEGORIES.len()];
        }
        let mut unknown = Vec::new();
        for c in categories {
            match LOG_CATEGORIES.iter().position(|(n, _)| n == c) {
                Some(i) => self.enabled[i] = on,
                None => unknown.push(c.clone()),
            }
        }
        self.logging_on = self.enabled.iter().any(|&e| e) && (on || self.logging_on);
        self.update_trace_calls();
        unknown
    }

    fn update_trace_calls(&mut self) {
        self.trace_calls = self.logging_on && self.enabled[LOG_CALLS] && self.callback.is_some();
    }

    fn category_enabled(&self, category: &str) -> bool {
        LOG_CATEGORIES
            .iter()
            .position(|(n, _)| *n == category)
            .map(|i| self.enabled[i])
            .unwrap_or(true)
    }

    /// Whether every FMI call should be traced (`logCalls` on): one branch, no name search.
    pub fn traces_calls(&self) -> bool {
        self.trace_calls
    }

    /// Whether a message of this severity and category would reach the host.
    pub fn would_log(&self, severity: Severity, category: &str) -> bool {
        if self.callback.is_none() {
            return false;
        }
        if severity >= Severity::Warning {
            return true;
        }
        self.logging_on && self.category_enabled(category)
    }

    /// Log `message` with the category implied by `severity`.
    pub fn log(&self, severity: Severity, message: &str) {
        self.log_in(severity, severity.category(), message);
    }

    /// Log `message` in an explicit category.
    pub fn log_in(&self, severity: Severity, category: &str, message: &str) {
        if !self.would_log(severity, category) {
            return;
        }
        if let Some(cb) = self.callback {
            let cat = to_cstring(category);
            let msg = to_cstring(message);
            // SAFETY: the callback comes from the host's fmi2CallbackFunctions; we pass
            // NUL-terminated strings that outlive the call, and the message as the argument of
            // a "%s" format so a '%' in it is never interpreted.
            unsafe {
                cb(
                    self.environment,
                    self.instance_name.as_ptr(),
                    severity.status(),
                    cat.as_ptr(),
                    c"%s".as_ptr(),
                    msg.as_ptr(),
                );
            }
        }
    }
}

/// A C string from Rust text, with interior NULs replaced (they cannot cross the ABI).
pub fn to_cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "\u{FFFD}")).expect("NULs were replaced")
}

/// The experiment as set by `fmi2SetupExperiment`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Experiment {
    /// Tolerance suggested by the master, if defined.
    pub tolerance: Option<f64>,
    /// Start time.
    pub start_time: f64,
    /// Stop time, if defined.
    pub stop_time: Option<f64>,
}

/// What an instance lends every [`Context`]: its logger, experiment and resources folder. Kept
/// together so that a context holds one reference instead of copies of each (a context is
/// built on every `fmi2DoStep` and before every `fmi2Get*`).
pub struct Environment {
    /// The instance's logger.
    pub logger: Logger,
    /// The experiment of `fmi2SetupExperiment`.
    pub experiment: Experiment,
    /// The FMU's `resources/` folder, if the host passed a usable location.
    pub resources: Option<PathBuf>,
}

/// What a model's hooks get from the runtime: the time, the experiment, the resources folder,
/// and a logger. Messages logged at [`Severity::Warning`] make the FMI call return
/// `fmi2Warning`.
pub struct Context<'a> {
    env: &'a Environment,
    worst: Cell<Severity>,
    /// The FMU's current time (communication point).
    pub time: f64,
}

impl<'a> Context<'a> {
    /// A context for one call at time `time`.
    #[inline]
    pub fn new(env: &'a Environment, time: f64) -> Self {
        Context {
            env,
            worst: Cell::new(Severity::Ok),
            time,
        }
    }

    /// The experiment of `fmi2SetupExperiment`.
    pub fn experiment(&self) -> &'a Experiment {
        &self.env.experiment
    }

    /// The FMU's `resources/` folder, if the host passed a usable location.
    pub fn resources(&self) -> Option<&'a PathBuf> {
        self.env.resources.as_ref()
    }

    /// Log a warning; the call returns `fmi2Warning`.
    pub fn warning(&self, message: &str) {
        self.note(Severity::Warning);
        self.env.logger.log(Severity::Warning, message);
    }

    /// Log a diagnostic message in `logAll` (only with debug logging on).
    pub fn info(&self, message: &str) {
        self.env.logger.log_in(Severity::Ok, "logAll", message);
    }

    /// Log an event message in `logEvents` (only with debug logging on).
    pub fn event(&self, message: &str) {
        self.env.logger.log_in(Severity::Ok, "logEvents", message);
    }

    /// Whether a debug message in `category` would be delivered (skip formatting otherwise).
    pub fn debug_enabled(&self, category: &str) -> bool {
        self.env.logger.would_log(Severity::Ok, category)
    }

    fn note(&self, s: Severity) {
        if s > self.worst.get() {
            self.worst.set(s);
        }
    }

    /// The most severe message logged through this context.
    pub fn worst(&self) -> Severity {
        self.worst.get()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_calls_index_names_log_calls() {
        assert_eq!(LOG_CATEGORIES[LOG_CALLS].0, "logCalls");
    }
}
