//! Output files (results CSVs, sweep summaries, JSON, archives) that are never written through
//! a symbolic link found at their name and never look complete when they are not.
//!
//! A regular file is written under a temporary name next to it, `NAME.partial`
//! ([`partial_path`]), and renamed to `NAME` by [`OutputFile::commit`] once it is complete: a run
//! that fails, is interrupted or is killed leaves `NAME.partial` (whole records only) and no
//! `NAME`, so a partial file is never mistaken for a whole one. A file already at `NAME` is
//! removed when the new one is created (a failed run leaves no stale results under the name
//! either). `NAME.partial` is created with `O_EXCL | O_NOFOLLOW` (a left-over partial file or
//! link is removed first, never followed), and `rename` replaces whatever is at `NAME` without
//! following it.
//!
//! A symbolic link at `NAME` is refused with a message, except under `/dev/` and `/proc/`
//! (`/dev/stdout`, `/dev/fd/3`), which name streams. A character device or FIFO (`/dev/null`,
//! a named pipe) is written directly, as a stream: it cannot be renamed or cut back, so its
//! reader sees the records as they come.
//!
//! Records are written whole: [`OutputFile::write_records`] is given whole lines, and if a
//! write fails part-way (a full disk, `EFBIG` past `RLIMIT_FSIZE`) a regular file is cut back
//! to its last whole line, after writing as many of the given lines as still fit.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// What is appended to an output's file name while it is being written.
pub const PARTIAL_SUFFIX: &str = ".partial";

/// `path` with [`PARTIAL_SUFFIX`] appended to its file name (`results.csv` →
/// `results.csv.partial`).
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(PARTIAL_SUFFIX);
    PathBuf::from(name)
}

/// Whether a symbolic link at `path` names a stream of the system (`/dev/stdout`,
/// `/proc/self/fd/1`) rather than a file in someone's folder.
fn is_system_stream_path(path: &Path) -> bool {
    path.starts_with("/dev") || path.starts_with("/proc")
}

/// An error about `path`, keeping the kind of `e`.
fn with_path(what: &str, path: &Path, e: &io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{what} {}: {e}", path.display()))
}

/// An output being written: see the [module documentation](self).
#[derive(Debug)]
pub struct OutputFile {
    file: File,
    /// Where the bytes go now (`NAME.partial`, or the stream itself).
    writing: PathBuf,
    /// `NAME`, while `writing` is its temporary name (taken by [`commit`](Self::commit)).
    final_path: Option<PathBuf>,
    /// Bytes of whole records written (a regular file is cut back to this on failure).
    len: u64,
    /// Whether the file can be cut back (a regular file).
    regular: bool,
}

impl OutputFile {
    /// Start writing the output `path` (creating its folder): a regular file at
    /// `path.partial`, or the device or FIFO at `path` itself. Refuses a symbolic link at
    /// `path` (outside `/dev/` and `/proc/`), a directory and a block device.
    pub fn create(path: &Path) -> io::Result<OutputFile> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            fs::create_dir_all(dir).map_err(|e| with_path("cannot create", dir, &e))?;
        }
        match fs::symlink_metadata(path) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => Self::create_regular(path),
            Err(e) => Err(with_path("cannot write", path, &e)),
            Ok(m) => {
                let t = m.file_type();
                if t.is_file() {
                    // Removed now, so that a run that fails leaves no stale results under the
                    // name (and no replace-by-rename, which ext4 flushes at the rename).
                    fs::remove_file(path).map_err(|e| with_path("cannot replace", path, &e))?;
                    Self::create_regular(path)
                } else if t.is_symlink() {
                    if is_system_stream_path(path) {
                        Self::open_stream(path, true)
                    } else {
                        Err(io::Error::new(
                            io::ErrorKind::AlreadyExists,
                            format!(
                                "{} is a symbolic link: not writing through it (remove it or \
                                 choose another name)",
                                path.display()
                            ),
                        ))
                    }
                } else if t.is_dir() {
                    Err(io::Error::new(
                        io::ErrorKind::IsADirectory,
                        format!("{} is a directory", path.display()),
                    ))
                } else if is_stream_type(&t) {
                    Self::open_stream(path, false)
                } else {
                    Err(io::Error::new(
                        io::ErrorKind::InvalidInput,
                        format!(
                            "{} is not a regular file, character device or FIFO: not writing \
                             to it",
                            path.display()
                        ),
                    ))
                }
            }
        }
    }

    fn create_regular(path: &Path) -> io::Result<OutputFile> {
        let partial = partial_path(path);
        // A partial file (or anything but a folder) left by an earlier run: unlinked, never
        // followed.
        if fs::symlink_metadata(&partial).is_ok_and(|m| !m.is_dir()) {
            fs::remove_file(&partial).map_err(|e| with_path("cannot replace", &partial, &e))?;
        }
        let mut options = OpenOptions::new();
        options.write(true).create_new(true);
        no_follow(&mut options);
        let file = options
            .open(&partial)
            .map_err(|e| with_path("cannot create", &partial, &e))?;
        Ok(OutputFile {
            file,
            writing: partial,
            final_path: Some(path.to_owned()),
            len: 0,
            regular: true,
        })
    }

    fn open_stream(path: &Path, follow: bool) -> io::Result<OutputFile> {
        let mut options = OpenOptions::new();
        options.write(true);
        if !follow {
            no_follow(&mut options);
        }
        let file = options
            .open(path)
            .map_err(|e| with_path("cannot write", path, &e))?;
        // Never cut back: a stream may be shared (`-o /dev/stdout` of a redirected shell).
        Ok(OutputFile {
            file,
            writing: path.to_owned(),
            final_path: None,
            len: 0,
            regular: false,
        })
    }

    /// Where the bytes are now: `NAME.partial` until [`commit`](Self::commit), then `NAME`; a
    /// stream's own path.
    pub fn path(&self) -> &Path {
        &self.writing
    }

    /// Whether this is written under a temporary name that [`commit`](Self::commit) renames.
    pub fn is_partial(&self) -> bool {
        self.final_path.is_some()
    }

    /// Append `records`, whole lines (each ending in `\n`, the last one possibly not). If the
    /// write fails, a regular file keeps every line that still fits and is cut back to the last
    /// whole one; the error names the file.
    pub fn write_records(&mut self, records: &[u8]) -> io::Result<()> {
        match self.file.write_all(records) {
            Ok(()) => {
                self.len += records.len() as u64;
                Ok(())
            }
            Err(e) => {
                if self.regular {
                    self.cut_back();
                    for line in records.split_inclusive(|&b| b == b'\n') {
                        if self.file.write_all(line).is_err() {
                            self.cut_back();
                            break;
                        }
                        self.len += line.len() as u64;
                    }
                }
                Err(with_path("cannot write", &self.writing, &e))
            }
        }
    }

    /// Cut a regular file back to its last whole record.
    fn cut_back(&mut self) {
        let _ = self.file.set_len(self.len);
        let _ = self.file.seek(SeekFrom::Start(self.len));
    }

    /// The output is complete: rename `NAME.partial` to `NAME` (nothing for a stream). Returns
    /// the final path. Safe to call again.
    pub fn commit(&mut self) -> io::Result<PathBuf> {
        if let Some(path) = self.final_path.take() {
            if let Err(e) = fs::rename(&self.writing, &path) {
                self.final_path = Some(path.clone());
                return Err(io::Error::new(
                    e.kind(),
                    format!(
                        "cannot rename {} to {}: {e}",
                        self.writing.display(),
                        path.display()
                    ),
                ));
            }
            self.writing = path;
        }
        Ok(self.writing.clone())
    }
}

#[cfg(unix)]
fn is_stream_type(t: &fs::FileType) -> bool {
    use std::os::unix::fs::FileTypeExt;
    t.is_char_device() || t.is_fifo()
}

#[cfg(not(unix))]
fn is_stream_type(_t: &fs::FileType) -> bool {
    false
}

#[cfg(unix)]
fn no_follow(options: &mut OpenOptions) {
    use std::os::unix::fs::OpenOptionsExt;
    options.custom_flags(libc::O_NOFOLLOW);
}

#[cfg(not(unix))]
fn no_follow(_options: &mut OpenOptions) {}

/// Write the whole output `path` at once (see [`OutputFile`]): `bytes`, then commit.
pub fn write_file(path: &Path, bytes: &[u8]) -> io::Result<PathBuf> {
    let mut out = OutputFile::create(path)?;
    out.write_records(bytes)?;
    out.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_appears_under_its_name_only_when_committed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        fs::write(&path, "stale\n").unwrap();
        let mut out = OutputFile::create(&path).unwrap();
        assert!(!path.exists(), "the stale file is removed at once");
        out.write_records(b"a\nb\n").unwrap();
        assert_eq!(out.path(), partial_path(&path));
        assert!(!path.exists());
        assert_eq!(out.commit().unwrap(), path);
        assert_eq!(fs::read_to_string(&path).unwrap(), "a\nb\n");
        assert!(!partial_path(&path).exists());
        // An output never committed stays under the partial name.
        let mut out = OutputFile::create(&path).unwrap();
        out.write_records(b"c\n").unwrap();
        drop(out);
        assert!(!path.exists());
        assert_eq!(fs::read_to_string(partial_path(&path)).unwrap(), "c\n");
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_is_refused_and_its_target_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("precious");
        fs::write(&target, "keep me\n").unwrap();
        let link = dir.path().join("r.csv");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = OutputFile::create(&link).unwrap_err();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        // A link planted at the partial name is removed, not followed.
        let other = dir.path().join("s.csv");
        std::os::unix::fs::symlink(&target, partial_path(&other)).unwrap();
        write_file(&other, b"new\n").unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "keep me\n");
        assert_eq!(fs::read_to_string(&other).unwrap(), "new\n");
        // A dangling link too.
        let dangling = dir.path().join("d.csv");
        std::os::unix::fs::symlink(dir.path().join("nowhere"), &dangling).unwrap();
        assert!(OutputFile::create(&dangling).is_err());
        assert!(!dir.path().join("nowhere").exists());
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn devices_are_streams() {
        write_file(Path::new("/dev/null"), b"x\n").unwrap();
        use std::os::unix::fs::FileTypeExt;
        assert!(
            fs::symlink_metadata("/dev/null")
                .unwrap()
                .file_type()
                .is_char_device()
        );
        let e = write_file(Path::new("/dev/full"), b"x\n").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::StorageFull, "{e}");
        assert!(e.to_string().contains("/dev/full"), "{e}");
    }
}
