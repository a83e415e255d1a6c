//! Opening an FMU archive: a `.fmu` zip is extracted into a private temporary directory (removed
//! when the [`Archive`] drops); an already-extracted directory is used in place.
//!
//! Extraction is defensive, because an FMU is a file from somewhere else: every entry is checked
//! before anything is written, and an archive with an absolute path, a `..` component, a
//! symbolic link, more than [`ExtractOptions::max_entries`] entries or more than
//! [`ExtractOptions::max_total_size`] unpacked bytes (as declared in the central directory,
//! checked before anything is written, and as really inflated, counted while writing) is refused
//! as a whole. [`extract_zip`] applies the same checks to any archive (the orchestrator's `.ssp`). Nothing is ever
//! written outside the temporary directory: entries are plain relative paths below it, the
//! directory starts empty and never contains a link, and files are created with `create_new`.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Component, Path, PathBuf};

use tempfile::TempDir;

use super::ImportError;

/// The file name every FMU has at its root.
pub const MODEL_DESCRIPTION: &str = "modelDescription.xml";

/// Limits and location for extracting a `.fmu`.
#[derive(Debug, Clone)]
pub struct ExtractOptions {
    /// Maximum total unpacked size in bytes (default 1 GiB).
    pub max_total_size: u64,
    /// Maximum number of entries, files and directories together (default 100 000).
    pub max_entries: usize,
    /// Where to create the temporary directory (default: the system's temporary directory). The
    /// binary is loaded from there, so it must not be mounted `noexec`.
    pub temp_parent: Option<PathBuf>,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            max_total_size: 1 << 30,
            max_entries: 100_000,
            temp_parent: None,
        }
    }
}

/// An FMU's files on disk: extracted into a temporary directory, or a directory given by the
/// user.
#[derive(Debug)]
pub struct Archive {
    root: PathBuf,
    source: PathBuf,
    // Removed on drop (None for a user's directory, which is never touched).
    temp: Option<TempDir>,
}

impl Archive {
    /// Open `path` with the default [`ExtractOptions`].
    pub fn open(path: impl AsRef<Path>) -> Result<Archive, ImportError> {
        Archive::open_with(path, &ExtractOptions::default())
    }

    /// Open `path`: a directory is used as it is (it must contain `modelDescription.xml`);
    /// anything else is read as a zip archive and extracted with `options`.
    pub fn open_with(
        path: impl AsRef<Path>,
        options: &ExtractOptions,
    ) -> Result<Archive, ImportError> {
        let path = path.as_ref();
        let meta = fs::metadata(path).map_err(|e| io_error(path, e))?;
        if meta.is_dir() {
            let root = fs::canonicalize(path).map_err(|e| io_error(path, e))?;
            if !root.join(MODEL_DESCRIPTION).is_file() {
                return Err(ImportError::MissingModelDescription {
                    path: path.to_owned(),
                });
            }
            return Ok(Archive {
                source: root.clone(),
                root,
                temp: None,
            });
        }

        let (temp, root) = extract_zip(path, options, "fmi2-fmu-", MODEL_DESCRIPTION)?;
        Ok(Archive {
            root,
            source: fs::canonicalize(path).unwrap_or_else(|_| path.to_owned()),
            temp: Some(temp),
        })
    }

    /// The directory holding `modelDescription.xml`, `binaries/`, `resources/`, … (absolute).
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The `.fmu` file or directory this was opened from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// Whether [`root`](Self::root) is a temporary directory that is removed on drop.
    pub fn is_temporary(&self) -> bool {
        self.temp.is_some()
    }

    /// `root/modelDescription.xml`.
    pub fn model_description_path(&self) -> PathBuf {
        self.root.join(MODEL_DESCRIPTION)
    }
}

/// Extract any zip archive (an FMU, an SSP) into a new private temporary directory named
/// `prefix…`, with the checks described in the [module documentation](self): entry count and the
/// declared sizes of all entries are checked against `options` before anything is written, and
/// the bytes really inflated are counted while writing (an entry that inflates past its declared
/// size, or the total past the limit, stops the extraction). `required` is a file that must be at
/// the archive's root. Returns the directory (removed when dropped) and its canonical path; on
/// error whatever was written is removed.
pub fn extract_zip(
    path: &Path,
    options: &ExtractOptions,
    prefix: &str,
    required: &str,
) -> Result<(TempDir, PathBuf), ImportError> {
    let file = File::open(path).map_err(|e| io_error(path, e))?;
    let mut zip =
        zip::ZipArchive::new(io::BufReader::new(file)).map_err(|source| ImportError::NotZip {
            path: path.to_owned(),
            source,
        })?;
    let plan = plan_extraction(&mut zip, path, options, required)?;

    let mut builder = tempfile::Builder::new();
    builder.prefix(prefix);
    let temp = match &options.temp_parent {
        Some(parent) => builder.tempdir_in(parent),
        None => builder.tempdir(),
    }
    .map_err(|e| {
        io_error(
            options
                .temp_parent
                .as_deref()
                .unwrap_or(Path::new("$TMPDIR")),
            e,
        )
    })?;
    let root = fs::canonicalize(temp.path()).map_err(|e| io_error(temp.path(), e))?;
    // On error `temp` drops here and removes whatever was written.
    extract(&mut zip, path, &root, &plan, options.max_total_size)?;
    Ok((temp, root))
}

fn io_error(path: &Path, e: io::Error) -> ImportError {
    if e.kind() == io::ErrorKind::NotFound {
        ImportError::NotFound {
            path: path.to_owned(),
        }
    } else {
        ImportError::Io {
            path: path.to_owned(),
            source: e,
        }
    }
}

/// What to do with one zip entry.
struct Planned {
    index: usize,
    target: PathBuf,
    is_dir: bool,
    /// The uncompressed size the central directory declares.
    declared: u64,
}

/// Check every entry before writing anything.
fn plan_extraction<R: Read + io::Seek>(
    zip: &mut zip::ZipArchive<R>,
    archive: &Path,
    options: &ExtractOptions,
    required: &str,
) -> Result<Vec<Planned>, ImportError> {
    if zip.len() > options.max_entries {
        return Err(ImportError::TooManyEntries {
            archive: archive.to_owned(),
            count: zip.len(),
            limit: options.max_entries,
        });
    }
    let mut plan = Vec::with_capacity(zip.len());
    let mut declared: u64 = 0;
    let mut has_required = false;
    for index in 0..zip.len() {
        let entry = zip.by_index_raw(index).map_err(|source| ImportError::Zip {
            archive: archive.to_owned(),
            entry: format!("#{index}"),
            source,
        })?;
        let name = entry.name().to_owned();
        let unsafe_entry = |reason| ImportError::UnsafeEntry {
            archive: archive.to_owned(),
            entry: name.clone(),
            reason,
        };
        let target = safe_relative_path(&name).map_err(unsafe_entry)?;
        if entry.is_symlink() {
            return Err(unsafe_entry("symbolic link"));
        }
        if let Some(mode) = entry.unix_mode() {
            let kind = mode & 0o170000;
            if kind != 0 && kind != 0o100000 && kind != 0o040000 {
                return Err(unsafe_entry("not a regular file or directory"));
            }
        }
        if entry.encrypted() {
            return Err(unsafe_entry("encrypted"));
        }
        declared = declared.saturating_add(entry.size());
        if declared > options.max_total_size {
            return Err(ImportError::TooLarge {
                archive: archive.to_owned(),
                limit: options.max_total_size,
            });
        }
        let is_dir = entry.is_dir();
        if target.as_os_str().is_empty() {
            if is_dir {
                continue; // "./" or "/"-less root entry
            }
            return Err(unsafe_entry("empty file name"));
        }
        if !is_dir && target == Path::new(required) {
            has_required = true;
        }
        plan.push(Planned {
            index,
            target,
            is_dir,
            declared: entry.size(),
        });
    }
    if !has_required {
        return Err(if required == MODEL_DESCRIPTION {
            ImportError::MissingModelDescription {
                path: archive.to_owned(),
            }
        } else {
            ImportError::MissingEntry {
                archive: archive.to_owned(),
                entry: required.to_owned(),
            }
        });
    }
    Ok(plan)
}

/// A zip entry name as a relative path with only normal components, or why not.
///
/// Both `/` and `\` separate components (archives made on Windows use either); empty and `.`
/// components are dropped.
fn safe_relative_path(name: &str) -> Result<PathBuf, &'static str> {
    if name.contains('\0') {
        return Err("NUL byte in name");
    }
    if name.starts_with('/') || name.starts_with('\\') {
        return Err("absolute path");
    }
    let bytes = name.as_bytes();
    if bytes.len() >= 2 && bytes[1] == b':' && bytes[0].is_ascii_alphabetic() {
        return Err("absolute path (drive letter)");
    }
    let mut out = PathBuf::new();
    for part in name.split(['/', '\\']) {
        match part {
            "" | "." => {}
            ".." => return Err("`..` component"),
            part => {
                // Belt and braces: the part must be a single normal component on this platform.
                let mut comps = Path::new(part).components();
                match (comps.next(), comps.next()) {
                    (Some(Component::Normal(_)), None) => out.push(part),
                    _ => return Err("unusual path component"),
                }
            }
        }
    }
    Ok(out)
}

fn extract<R: Read + io::Seek>(
    zip: &mut zip::ZipArchive<R>,
    archive: &Path,
    root: &Path,
    plan: &[Planned],
    max_total_size: u64,
) -> Result<(), ImportError> {
    let mut remaining = max_total_size;
    for p in plan {
        let dest = root.join(&p.target);
        if p.is_dir {
            fs::create_dir_all(&dest).map_err(|e| io_error(&dest, e))?;
            continue;
        }
        if let Some(parent) = dest.parent() {
            fs::create_dir_all(parent).map_err(|e| io_error(parent, e))?;
        }
        let mut entry = zip.by_index(p.index).map_err(|source| ImportError::Zip {
            archive: archive.to_owned(),
            entry: p.target.display().to_string(),
            source,
        })?;
        let mut out = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&dest)
            .map_err(|e| {
                if e.kind() == io::ErrorKind::AlreadyExists {
                    ImportError::UnsafeEntry {
                        archive: archive.to_owned(),
                        entry: entry.name().to_owned(),
                        reason: "duplicate entry",
                    }
                } else {
                    io_error(&dest, e)
                }
            })?;
        // The declared sizes were checked already; this enforces them (and the limit) on what
        // the data really inflates to, so no more than the checked total is ever written.
        let allowed = remaining.min(p.declared);
        let copied = io::copy(&mut (&mut entry).take(allowed.saturating_add(1)), &mut out)
            .map_err(|e| ImportError::Zip {
                archive: archive.to_owned(),
                entry: p.target.display().to_string(),
                source: e.into(),
            })?;
        if copied > p.declared {
            return Err(ImportError::UnsafeEntry {
                archive: archive.to_owned(),
                entry: p.target.display().to_string(),
                reason: "inflates to more than its declared size",
            });
        }
        if copied > remaining {
            return Err(ImportError::TooLarge {
                archive: archive.to_owned(),
                limit: max_total_size,
            });
        }
        remaining -= copied;
        out.flush().map_err(|e| io_error(&dest, e))?;
    }
    Ok(())
}

/// `file://` URI of an absolute path, percent-encoding every byte outside the RFC 3986
/// unreserved set and `/`, e.g. `file:///tmp/my%20fmu/resources`.
pub fn file_uri(path: &Path) -> String {
    let mut uri = String::from("file://");
    #[cfg(unix)]
    let bytes = {
        use std::os::unix::ffi::OsStrExt;
        path.as_os_str().as_bytes().to_vec()
    };
    #[cfg(not(unix))]
    let bytes = {
        let s = path.to_string_lossy().replace('\\', "/");
        if s.starts_with('/') {
            s.into_bytes()
        } else {
            format!("/{s}").into_bytes()
        }
    };
    for b in bytes {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => {
                uri.push(b as char)
            }
            _ => uri.push_str(&format!("%{b:02X}")),
        }
    }
    uri
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entry_names() {
        assert_eq!(
            safe_relative_path("binaries/linux64/a.so").unwrap(),
            Path::new("binaries/linux64/a.so")
        );
        assert_eq!(
            safe_relative_path("./resources//x\\y.txt").unwrap(),
            Path::new("resources/x/y.txt")
        );
        assert_eq!(safe_relative_path("./").unwrap(), Path::new(""));
        assert_eq!(safe_relative_path("/etc/passwd"), Err("absolute path"));
        assert_eq!(safe_relative_path("\\x"), Err("absolute path"));
        assert!(safe_relative_path("C:/x").is_err());
        assert_eq!(safe_relative_path("a/../../b"), Err("`..` component"));
        assert_eq!(safe_relative_path("..\\b"), Err("`..` component"));
        assert!(safe_relative_path("a\0b").is_err());
    }

    #[test]
    fn uris() {
        assert_eq!(
            file_uri(Path::new("/tmp/a b/ü%#?")),
            "file:///tmp/a%20b/%C3%BC%25%23%3F"
        );
        assert_eq!(file_uri(Path::new("/x/res-1_2.3~")), "file:///x/res-1_2.3~");
    }
}
