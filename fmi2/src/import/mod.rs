//! The importer (master side): open a `.fmu`, parse its description, load its binary and drive
//! co-simulation instances through a safe API.
//!
//! ```no_run
//! use fmi2::import::Fmu;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let fmu = Fmu::open("HelicopterPlant.fmu")?;
//! let theta = fmu.value_reference("theta")?;
//! let mut plant = fmu.instantiate("plant", false)?;
//! plant.setup_experiment(None, 0.0, Some(25.0))?;
//! plant.enter_initialization_mode()?;
//! plant.exit_initialization_mode()?;
//! let mut out = [0.0];
//! for k in 0..25_000 {
//!     plant.get_real(&[theta], &mut out)?;
//!     plant.do_step(k as f64 * 1e-3, 1e-3, true)?;
//! }
//! plant.terminate()?;
//! # Ok(()) }
//! ```
//!
//! - [`archive`]: extraction into a private temporary directory (or use of a directory).
//! - [`library`]: the shared library and its resolved functions.
//! - [`FmuInstance`]: one instance; FMI errors are [`FmiError`]s quoting the FMU's last log lines.
//! - Logging: FMU messages go to the `log` crate (target `"fmu"`) and a per-instance ring
//!   buffer ([`LogRecord`]).

pub mod archive;
mod booleans;
#[cfg(all(unix, not(target_os = "macos")))]
mod elf;
mod error;
mod instance;
pub mod library;
mod logger;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

pub use archive::{Archive, ExtractOptions, extract_zip};
pub use error::{ErrorStatus, FmiError, ImportError, Status};
pub use instance::{FmuInstance, FmuState};
pub use library::Library;
pub use logger::{LOG_RING_CAPACITY, LogRecord, status_name};

use crate::model_description::limits::{LimitExceeded, XmlLimits};
use crate::model_description::{self, ModelDescription, ReadError, ScalarVariable};

/// The FMI 2.0 platform folder under `binaries/` for this build (`linux64`, `darwin64`, `win64`,
/// …).
pub const PLATFORM: &str = if cfg!(all(target_os = "linux", target_pointer_width = "64")) {
    "linux64"
} else if cfg!(target_os = "linux") {
    "linux32"
} else if cfg!(all(target_os = "macos", target_pointer_width = "64")) {
    "darwin64"
} else if cfg!(target_os = "macos") {
    "darwin32"
} else if cfg!(all(windows, target_pointer_width = "64")) {
    "win64"
} else {
    "win32"
};

/// The shared library file extension for this platform, without the dot.
pub const LIBRARY_EXTENSION: &str = if cfg!(target_os = "macos") {
    "dylib"
} else if cfg!(windows) {
    "dll"
} else {
    "so"
};

/// An opened FMU: its files on disk, its parsed description, and (once loaded) its library.
///
/// Cheap to clone (shared). The temporary directory is removed, and the library unloaded, when
/// the last clone and the last [`FmuInstance`] made from it are dropped.
#[derive(Debug, Clone)]
pub struct Fmu {
    inner: Arc<FmuInner>,
}

#[derive(Debug)]
struct FmuInner {
    // Drop order: the library is unloaded before the directory holding it is removed.
    library: Mutex<Option<Arc<Library>>>,
    model_description: ModelDescription,
    model_identifier: String,
    binary_path: PathBuf,
    resources_dir: PathBuf,
    resource_uri: String,
    archive: Archive,
}

/// The bytes of `modelDescription.xml`, refused without reading it whole if it is larger than
/// the file size limit of the model-description reader (docs/limits.md).
/// `shown` is the name used in errors.
fn read_model_description(path: &Path, shown: &Path) -> Result<Vec<u8>, ImportError> {
    use std::io::Read;
    let io = |source| ImportError::Io {
        path: shown.to_owned(),
        source,
    };
    let limit = XmlLimits::default().max_file_size;
    let too_large = |size| ImportError::ModelDescription {
        path: shown.to_owned(),
        source: ReadError::limit(LimitExceeded::FileSize { size, limit }),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    if size > limit {
        return Err(too_large(size));
    }
    // Read at most one byte past the limit, in case the file grows meanwhile.
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

impl Fmu {
    /// Open a `.fmu` file (extracted with the default [`ExtractOptions`]) or an extracted FMU
    /// directory, and parse its `modelDescription.xml`.
    ///
    /// Fails if the path is missing, is not a zip, has no `modelDescription.xml`, if the
    /// description does not parse or has no `CoSimulation` element, or if
    /// `binaries/<PLATFORM>/<modelIdentifier>.<ext>` does not exist (the error names the path).
    /// The library itself is loaded by the first [`instantiate`](Self::instantiate) (or
    /// [`library`](Self::library)).
    pub fn open(path: impl AsRef<Path>) -> Result<Fmu, ImportError> {
        Fmu::open_with(path, &ExtractOptions::default())
    }

    /// [`open`](Self::open) with explicit extraction options.
    pub fn open_with(path: impl AsRef<Path>, options: &ExtractOptions) -> Result<Fmu, ImportError> {
        Fmu::from_archive(Archive::open_with(path, options)?)
    }

    /// Make an FMU of an already opened [`Archive`].
    pub fn from_archive(archive: Archive) -> Result<Fmu, ImportError> {
        // Errors about the description name the `.fmu` it came from (`x.fmu!modelDescription.xml`),
        // not the temporary directory, which is gone by the time the message is read.
        let md_path = if archive.is_temporary() {
            PathBuf::from(format!(
                "{}!{}",
                archive.source().display(),
                archive::MODEL_DESCRIPTION
            ))
        } else {
            archive.model_description_path()
        };
        let bytes = read_model_description(&archive.model_description_path(), &md_path)?;
        let text = String::from_utf8(bytes).map_err(|_| ImportError::NotUtf8 {
            path: md_path.clone(),
        })?;
        let model_description =
            model_description::parse(&text).map_err(|source| ImportError::ModelDescription {
                path: md_path.clone(),
                source,
            })?;
        let model_identifier = match &model_description.co_simulation {
            Some(cs) => cs.model_identifier.clone(),
            None => return Err(ImportError::NotCoSimulation { path: md_path }),
        };
        if model_identifier.is_empty()
            || model_identifier == "."
            || model_identifier == ".."
            || model_identifier.contains(['/', '\\', '\0'])
        {
            return Err(ImportError::InvalidModelIdentifier {
                path: md_path,
                identifier: model_identifier,
            });
        }
        let binary_path = archive
            .root()
            .join("binaries")
            .join(PLATFORM)
            .join(format!("{model_identifier}.{LIBRARY_EXTENSION}"));
        if !binary_path.is_file() {
            return Err(ImportError::MissingBinary { path: binary_path });
        }
        let resources_dir = archive.root().join("resources");
        let resource_uri = archive::file_uri(&resources_dir);
        Ok(Fmu {
            inner: Arc::new(FmuInner {
                library: Mutex::new(None),
                model_description,
                model_identifier,
                binary_path,
                resources_dir,
                resource_uri,
                archive,
            }),
        })
    }

    /// The parsed `modelDescription.xml`.
    pub fn model_description(&self) -> &ModelDescription {
        &self.inner.model_description
    }

    /// The co-simulation `modelIdentifier`.
    pub fn model_identifier(&self) -> &str {
        &self.inner.model_identifier
    }

    /// The directory the FMU's files are in (absolute; temporary for a `.fmu`).
    pub fn dir(&self) -> &Path {
        self.inner.archive.root()
    }

    /// The `.fmu` file or directory this was opened from.
    pub fn source(&self) -> &Path {
        self.inner.archive.source()
    }

    /// `binaries/<PLATFORM>/<modelIdentifier>.<ext>` (exists).
    pub fn binary_path(&self) -> &Path {
        &self.inner.binary_path
    }

    /// The `resources/` directory (it may not exist; the URI is passed anyway).
    pub fn resources_dir(&self) -> &Path {
        &self.inner.resources_dir
    }

    /// The `file://` URI of [`resources_dir`](Self::resources_dir), percent-encoded, without a
    /// trailing slash: what `fmi2Instantiate` gets as `fmuResourceLocation`.
    pub fn resource_uri(&self) -> &str {
        &self.inner.resource_uri
    }

    /// The loaded library, loading it (and resolving all FMI functions) on first use.
    pub fn library(&self) -> Result<Arc<Library>, ImportError> {
        let mut slot = self.inner.library.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(lib) = &*slot {
            return Ok(Arc::clone(lib));
        }
        let lib = Arc::new(Library::load(&self.inner.binary_path)?);
        let version = lib.version();
        if version != "2.0" {
            log::warn!(
                target: "fmu",
                "{}: fmi2GetVersion returned {version:?}, expected \"2.0\"",
                self.inner.binary_path.display()
            );
        }
        *slot = Some(Arc::clone(&lib));
        Ok(lib)
    }

    /// Instantiate for co-simulation (`fmi2Instantiate` with `visible = false`), loading the
    /// library first if needed. With `logging_on` false the FMU still reports errors to the
    /// logger.
    pub fn instantiate(
        &self,
        instance_name: &str,
        logging_on: bool,
    ) -> Result<FmuInstance, ImportError> {
        let lib = self.library()?;
        FmuInstance::instantiate(self, lib, instance_name, false, logging_on)
    }

    /// The variable called `name`, if any.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.inner.model_description.variable(name)
    }

    /// The value reference of the variable called `name` (names are unique: the parser rejects
    /// duplicates), or [`ImportError::UnknownVariable`].
    pub fn value_reference(&self, name: &str) -> Result<u32, ImportError> {
        self.variable(name)
            .map(|v| v.value_reference)
            .ok_or_else(|| ImportError::UnknownVariable {
                model: self.inner.model_description.model_name.clone(),
                name: name.to_owned(),
            })
    }
}
