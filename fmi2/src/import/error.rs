//! Errors of the importer: [`ImportError`] (opening, extracting, parsing, loading,
//! instantiating) and [`FmiError`] (an FMI function that did not return OK or Warning).

use std::ffi::c_int;
use std::fmt;
use std::path::PathBuf;

use super::logger::LogRecord;
use crate::model_description::ReadError;

/// The outcome of an FMI call that succeeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// `fmi2OK`.
    Ok,
    /// `fmi2Warning`: succeeded, but the FMU has something to say (see its log).
    Warning,
}

/// The status of an FMI call that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorStatus {
    /// `fmi2Discard`: e.g. a step was not completed; the master may retry differently.
    Discard,
    /// `fmi2Error`: the instance is in error; reset, restore a state or free it.
    Error,
    /// `fmi2Fatal`: all instances of this FMU are unusable; no further call is made to any of them
    /// (not even `fmi2FreeInstance`).
    Fatal,
    /// `fmi2Pending`: an asynchronous step is running (not supported by this importer).
    Pending,
    /// A value outside the `fmi2Status` enumeration (a non-conforming FMU); treated like
    /// `fmi2Error`.
    Invalid(i32),
}

impl ErrorStatus {
    /// The failure status for a C status value other than OK (0) and Warning (1).
    pub(crate) fn from_code(code: c_int) -> ErrorStatus {
        match code {
            2 => ErrorStatus::Discard,
            3 => ErrorStatus::Error,
            4 => ErrorStatus::Fatal,
            5 => ErrorStatus::Pending,
            other => ErrorStatus::Invalid(other),
        }
    }
}

impl fmt::Display for ErrorStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ErrorStatus::Discard => f.write_str("fmi2Discard"),
            ErrorStatus::Error => f.write_str("fmi2Error"),
            ErrorStatus::Fatal => f.write_str("fmi2Fatal"),
            ErrorStatus::Pending => f.write_str("fmi2Pending"),
            ErrorStatus::Invalid(c) => write!(f, "invalid status {c}"),
        }
    }
}

/// An FMI function of an instance failed (or was not called because it could not succeed).
///
/// Its `Display` names the function, the status and the instance, adds [`detail`](Self::detail)
/// if any, and quotes the instance's last log messages.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.describe())]
pub struct FmiError {
    /// The FMI function, e.g. `"fmi2DoStep"`.
    pub function: &'static str,
    /// What it returned.
    pub status: ErrorStatus,
    /// The instance name given at instantiation.
    pub instance_name: String,
    /// Extra explanation from the importer (e.g. "returned NULL", or why the call was not made).
    pub detail: Option<String>,
    /// The instance's most recent log messages at the time of the failure, oldest first.
    pub log: Vec<LogRecord>,
}

impl FmiError {
    fn describe(&self) -> String {
        let mut s = format!(
            "{} failed with {} on instance {:?}",
            self.function, self.status, self.instance_name
        );
        if let Some(d) = &self.detail {
            s.push_str(": ");
            s.push_str(d);
        }
        if self.log.is_empty() {
            s.push_str(" (the FMU logged nothing)");
        } else {
            s.push_str("; last FMU log messages:");
            for r in &self.log {
                s.push_str("\n  ");
                s.push_str(&r.to_string());
            }
        }
        s
    }
}

/// Why an FMU could not be opened, loaded or instantiated.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The path does not exist.
    #[error("{}: no such file or directory", path.display())]
    NotFound {
        /// The path given.
        path: PathBuf,
    },
    /// An I/O error on a path.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The file is not a zip archive.
    #[error("{} is not an FMU: not a zip archive ({source})", path.display())]
    NotZip {
        /// The file.
        path: PathBuf,
        /// What the zip reader said.
        source: zip::result::ZipError,
    },
    /// A zip entry could not be read (corrupt, unsupported compression, encrypted, bad CRC).
    #[error("{}: cannot read entry {entry:?}: {source}", archive.display())]
    Zip {
        /// The archive.
        archive: PathBuf,
        /// The entry name (or index) concerned.
        entry: String,
        /// What the zip reader said.
        source: zip::result::ZipError,
    },
    /// An entry that would escape the extraction directory or is not a plain file/directory.
    #[error("{}: refusing to extract entry {entry:?}: {reason}", archive.display())]
    UnsafeEntry {
        /// The archive.
        archive: PathBuf,
        /// The entry name as stored.
        entry: String,
        /// Why, e.g. "absolute path", "`..` component", "symbolic link".
        reason: &'static str,
    },
    /// The archive unpacks to more than the configured maximum.
    #[error("{}: unpacked size exceeds the limit of {limit} bytes", archive.display())]
    TooLarge {
        /// The archive.
        archive: PathBuf,
        /// The limit in bytes.
        limit: u64,
    },
    /// The archive has more entries than the configured maximum.
    #[error("{}: {count} entries exceed the limit of {limit}", archive.display())]
    TooManyEntries {
        /// The archive.
        archive: PathBuf,
        /// The number of entries.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// No `modelDescription.xml` at the root of the archive or directory.
    #[error("{} is not an FMU: it has no modelDescription.xml at its root", path.display())]
    MissingModelDescription {
        /// The archive or directory.
        path: PathBuf,
    },
    /// A file that must be at the root of an archive is not there.
    #[error("{}: no {entry} at the root of the archive", archive.display())]
    MissingEntry {
        /// The archive.
        archive: PathBuf,
        /// The file that is missing, e.g. `SystemStructure.ssd`.
        entry: String,
    },
    /// `modelDescription.xml` is not UTF-8 text.
    #[error("{}: not UTF-8 text (FMI 2.0 requires UTF-8)", path.display())]
    NotUtf8 {
        /// The modelDescription.xml file (`x.fmu!modelDescription.xml` when it was extracted from
        /// `x.fmu`).
        path: PathBuf,
    },
    /// `modelDescription.xml` could not be parsed.
    #[error("{}: {source}", path.display())]
    ModelDescription {
        /// The modelDescription.xml file (`x.fmu!modelDescription.xml` when it was extracted from
        /// `x.fmu`).
        path: PathBuf,
        /// The parse error (with position).
        source: ReadError,
    },
    /// The FMU does not support co-simulation.
    #[error("{}: the FMU has no CoSimulation element (only co-simulation is supported)", path.display())]
    NotCoSimulation {
        /// The modelDescription.xml file (`x.fmu!modelDescription.xml` when it was extracted from
        /// `x.fmu`).
        path: PathBuf,
    },
    /// The `modelIdentifier` cannot name a file in `binaries/<platform>/`.
    #[error("{}: modelIdentifier {identifier:?} is not a valid file name", path.display())]
    InvalidModelIdentifier {
        /// The modelDescription.xml file (`x.fmu!modelDescription.xml` when it was extracted from
        /// `x.fmu`).
        path: PathBuf,
        /// The identifier.
        identifier: String,
    },
    /// The FMU has no binary for this platform.
    #[error("the FMU has no binary for this platform: {} does not exist", path.display())]
    MissingBinary {
        /// The expected path, `binaries/<platform>/<modelIdentifier>.<ext>`.
        path: PathBuf,
    },
    /// The binary was refused before it was loaded: not an ELF shared library for this
    /// platform, or truncated (a program header or segment past the end of the file).
    #[error("cannot load shared library {}: {reason}", path.display())]
    InvalidBinary {
        /// The library.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The shared library could not be loaded.
    #[error("cannot load shared library {}: {source}", path.display())]
    Load {
        /// The library.
        path: PathBuf,
        /// What the dynamic loader said.
        source: libloading::Error,
    },
    /// The shared library lacks an FMI 2.0 function.
    #[error("{} does not export the FMI 2.0 function {symbol} ({source})", path.display())]
    MissingSymbol {
        /// The missing symbol, e.g. `fmi2CancelStep`.
        symbol: &'static str,
        /// The library.
        path: PathBuf,
        /// What the dynamic loader said.
        source: libloading::Error,
    },
    /// No variable of this name.
    #[error("FMU {model:?} has no variable named {name:?}")]
    UnknownVariable {
        /// The model name.
        model: String,
        /// The name looked up.
        name: String,
    },
    /// A string argument that cannot be passed to C (it contains a NUL byte).
    #[error("{what} {value:?} contains a NUL byte")]
    InvalidString {
        /// What the string is, e.g. "instance name".
        what: &'static str,
        /// The string.
        value: String,
    },
    /// The FMU can be instantiated only once per process and already is.
    #[error(
        "{model:?} can be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess) and an instance exists"
    )]
    OnlyOncePerProcess {
        /// The model name.
        model: String,
    },
    /// An FMI call failed (e.g. `fmi2Instantiate` returned NULL).
    #[error(transparent)]
    Fmi(#[from] FmiError),
}
