//! Finding libclang where clang-sys (the loader bindgen uses in rust-fmi's `fmi-sys` build
//! script) finds it, so that "found" here means the rust-fmi build finds it too.
//!
//! clang-sys (runtime loading, Linux) searches, in this order: only `LIBCLANG_PATH` when it is
//! set (a directory, or the library file itself); otherwise `llvm-config --prefix`'s `bin`,
//! `lib` and `lib64`, the directories of `LD_LIBRARY_PATH` and `LIBRARY_PATH`, and the
//! directory patterns [`SYSTEM_DIRECTORIES`]. In each directory it takes the files named
//! `libclang.so`, `libclang-*.so`, `libclang.so.*` or `libclang-*.so.*`, except the C++ API
//! library `libclang-cpp.so.*` (installed by LLVM packages without libclang itself), keeps the
//! ELF files of the target's word size and loads the one with the highest version.
//!
//! Parsing the FMI headers also needs clang's builtin headers (`stddef.h`), which come in a
//! separate package (libclang1 without libclang-common has the library but not these). Where
//! libclang looks for them depends on how it was built, so [`check_parses_stddef`] simply asks
//! the library found: it loads it and parses `#include <stddef.h>`.

use super::Probe;
use std::ffi::{CString, OsStr, c_char, c_int, c_uint, c_ulong, c_void};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The directory patterns clang-sys searches on Linux, in its order of preference (`*`
/// matches within one path component, case-insensitively). Relative to [`Probe::system_root`].
pub const SYSTEM_DIRECTORIES: &[&str] = &[
    "usr/local/llvm*/lib*",
    "usr/local/lib*/*/*",
    "usr/local/lib*/*",
    "usr/local/lib*",
    "usr/lib*/*/*",
    "usr/lib*/*",
    "usr/lib*",
];

/// File name patterns of a libclang shared library (runtime loading accepts the versioned
/// names too).
const FILE_PATTERNS: &[&str] = &[
    "libclang.so",
    "libclang-*.so",
    "libclang.so.*",
    "libclang-*.so.*",
];

/// The libclang the rust-fmi build would load; otherwise a one-line reason.
pub fn find(probe: &Probe) -> Result<PathBuf, String> {
    let (candidates, searched) = candidates(probe);
    let valid: Vec<&PathBuf> = candidates.iter().filter(|p| is_native_elf(p)).collect();
    match highest_version(&valid) {
        Some(best) => Ok(best.clone()),
        None => Err(format!(
            "no libclang shared library ({}; libclang-cpp does not count) in {searched}",
            FILE_PATTERNS.join(", ")
        )),
    }
}

/// Every matching file in clang-sys's search order, and a description of where was searched.
fn candidates(probe: &Probe) -> (Vec<PathBuf>, String) {
    if let Some(given) = &probe.libclang_path {
        let given = PathBuf::from(given);
        // The variable may name the library file itself.
        if let (Some(dir), Some(name)) = (given.parent(), given.file_name()) {
            let in_dir = search_directory(dir);
            if let Some(file) = in_dir.into_iter().find(|p| p.file_name() == Some(name)) {
                return (vec![file], format!("LIBCLANG_PATH={}", given.display()));
            }
        }
        return (
            search_directory(&given),
            format!(
                "LIBCLANG_PATH={} (nothing else is searched when it is set)",
                given.display()
            ),
        );
    }
    let mut found = Vec::new();
    let mut searched = Vec::new();
    match llvm_config_prefix(probe) {
        Some(prefix) => {
            for sub in ["bin", "lib", "lib64"] {
                found.extend(search_directory(&prefix.join(sub)));
            }
            searched.push(format!("llvm-config --prefix ({})", prefix.display()));
        }
        None => searched.push("llvm-config (not found)".to_string()),
    }
    for (name, value) in [
        ("LD_LIBRARY_PATH", &probe.ld_library_path),
        ("LIBRARY_PATH", &probe.library_path),
    ] {
        if let Some(value) = value {
            for dir in std::env::split_paths(value) {
                found.extend(search_directory(&dir));
            }
            searched.push(name.to_string());
        }
    }
    for pattern in SYSTEM_DIRECTORIES {
        for dir in expand_pattern(&probe.system_root, pattern) {
            found.extend(search_directory(&dir));
        }
    }
    let patterns: Vec<String> = SYSTEM_DIRECTORIES
        .iter()
        .map(|p| probe.system_root.join(p).display().to_string())
        .collect();
    searched.push(patterns.join(", "));
    (found, searched.join(", "))
}

/// `llvm-config --prefix` (or `$LLVM_CONFIG_PATH --prefix`), when it runs.
fn llvm_config_prefix(probe: &Probe) -> Option<PathBuf> {
    let program = match &probe.llvm_config_path {
        Some(given) => PathBuf::from(given),
        None => probe.find_executable("llvm-config")?,
    };
    let out = Command::new(program).arg("--prefix").output().ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().next()?.trim();
    (!line.is_empty()).then(|| PathBuf::from(line))
}

/// The libclang files in one directory, pattern by pattern, each in name order.
fn search_directory(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .collect();
    names.sort();
    let mut found = Vec::new();
    for pattern in FILE_PATTERNS {
        for name in &names {
            if wildcard_match(pattern, name, false) && !name.contains("-cpp.") {
                let path = dir.join(name);
                if path.is_file() && !found.contains(&path) {
                    found.push(path);
                }
            }
        }
    }
    found
}

/// The existing directories a pattern such as `usr/lib*/*` names under `root`.
fn expand_pattern(root: &Path, pattern: &str) -> Vec<PathBuf> {
    let mut current = vec![root.to_path_buf()];
    for component in pattern.split('/').filter(|c| !c.is_empty()) {
        let mut next = Vec::new();
        for dir in &current {
            if !component.contains('*') {
                next.push(dir.join(component));
                continue;
            }
            let Ok(entries) = std::fs::read_dir(dir) else {
                continue;
            };
            let mut matched: Vec<PathBuf> = entries
                .filter_map(|e| e.ok())
                .filter(|e| {
                    e.file_name()
                        .to_str()
                        .is_some_and(|n| wildcard_match(component, n, true))
                })
                .map(|e| e.path())
                .collect();
            matched.sort();
            next.extend(matched);
        }
        current = next;
    }
    current.retain(|p| p.is_dir());
    current
}

/// Whether `name` matches `pattern`, where `*` stands for any run of characters.
fn wildcard_match(pattern: &str, name: &str, ignore_case: bool) -> bool {
    let fold = |s: &str| {
        if ignore_case {
            s.to_ascii_lowercase()
        } else {
            s.to_string()
        }
    };
    let (pattern, name) = (fold(pattern), fold(name));
    let mut parts = pattern.split('*');
    let first = parts.next().unwrap_or("");
    let Some(mut rest) = name.strip_prefix(first) else {
        return false;
    };
    let parts: Vec<&str> = parts.collect();
    let Some((last, middle)) = parts.split_last() else {
        return rest.is_empty(); // no `*`: the whole name must be the pattern
    };
    for part in middle {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    rest.ends_with(last)
}

/// Whether the file is an ELF shared object of this program's word size (clang-sys rejects the
/// others).
fn is_native_elf(path: &Path) -> bool {
    let mut header = [0u8; 5];
    let read = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut header))
        .is_ok();
    let class = if cfg!(target_pointer_width = "64") {
        2
    } else {
        1
    };
    read && header[..4] == *b"\x7fELF" && header[4] == class
}

/// The candidate with the highest version in its file name; the first of equals.
fn highest_version<'a>(candidates: &[&'a PathBuf]) -> Option<&'a PathBuf> {
    let mut best: Option<(&PathBuf, Vec<u32>)> = None;
    for &path in candidates {
        let version = file_version(path.file_name().unwrap_or(OsStr::new("")));
        if best.as_ref().is_none_or(|(_, v)| version > *v) {
            best = Some((path, version));
        }
    }
    best.map(|(p, _)| p)
}

/// The version clang-sys reads from a file name, by its rule (the text after `libclang.so.`,
/// or between `libclang-` and the last three characters), so that the same file wins:
/// `libclang.so.1` → `[1]`, `libclang-14.0.6.so` → `[14, 0, 6]`, `libclang-14.so.14.0.6` →
/// `14.so.14.` → `[14, 0, 14, 0]` (which beats the former, as in clang-sys).
fn file_version(name: &OsStr) -> Vec<u32> {
    let name = name.to_string_lossy();
    let version = if let Some(v) = name.strip_prefix("libclang.so.") {
        v
    } else if name.starts_with("libclang-") {
        name.get(9..name.len().saturating_sub(3)).unwrap_or("")
    } else {
        return Vec::new();
    };
    version.split('.').map(|s| s.parse().unwrap_or(0)).collect()
}

/// libclang's `CXUnsavedFile`: a file given to the parser from memory.
#[repr(C)]
struct UnsavedFile {
    filename: *const c_char,
    contents: *const c_char,
    length: c_ulong,
}

/// `CXDiagnostic_Error`: diagnostics of this severity or worse mean the parse failed.
const SEVERITY_ERROR: c_uint = 3;

/// Load `library` and parse a C file that includes `<stddef.h>`, as bindgen will the FMI
/// headers: an error when it cannot be loaded, or the parse reports an error (no builtin
/// headers).
pub fn check_parses_stddef(library: &Path) -> Result<(), String> {
    type CreateIndex = unsafe extern "C" fn(c_int, c_int) -> *mut c_void;
    type Parse = unsafe extern "C" fn(
        *mut c_void,
        *const c_char,
        *const *const c_char,
        c_int,
        *mut UnsavedFile,
        c_uint,
        c_uint,
    ) -> *mut c_void;
    type NumDiagnostics = unsafe extern "C" fn(*mut c_void) -> c_uint;
    type GetDiagnostic = unsafe extern "C" fn(*mut c_void, c_uint) -> *mut c_void;
    type Severity = unsafe extern "C" fn(*mut c_void) -> c_uint;
    type Dispose = unsafe extern "C" fn(*mut c_void);

    let shown = library.display();
    // SAFETY: loading libclang runs its initialisers, as bindgen's build script does when it
    // loads the same file.
    let lib = unsafe { libloading::Library::new(library) }
        .map_err(|e| format!("{shown} cannot be loaded: {e}"))?;
    // SAFETY: the types are those of the libclang C API (clang-c/Index.h) for these names.
    let (create_index, parse, num_diagnostics, get_diagnostic, severity) = unsafe {
        let sym = |name: &[u8]| {
            lib.get::<*mut c_void>(name)
                .map(|s| *s)
                .map_err(|e| format!("{shown} is not libclang: {e}"))
        };
        (
            std::mem::transmute::<*mut c_void, CreateIndex>(sym(b"clang_createIndex\0")?),
            std::mem::transmute::<*mut c_void, Parse>(sym(b"clang_parseTranslationUnit\0")?),
            std::mem::transmute::<*mut c_void, NumDiagnostics>(sym(b"clang_getNumDiagnostics\0")?),
            std::mem::transmute::<*mut c_void, GetDiagnostic>(sym(b"clang_getDiagnostic\0")?),
            std::mem::transmute::<*mut c_void, Severity>(sym(b"clang_getDiagnosticSeverity\0")?),
        )
    };
    let dispose = |name: &[u8]| -> Result<Dispose, String> {
        // SAFETY: the disposal functions all take the one handle they free.
        unsafe { lib.get::<Dispose>(name).map(|s| *s) }
            .map_err(|e| format!("{shown} is not libclang: {e}"))
    };
    let (dispose_diagnostic, dispose_unit, dispose_index) = (
        dispose(b"clang_disposeDiagnostic\0")?,
        dispose(b"clang_disposeTranslationUnit\0")?,
        dispose(b"clang_disposeIndex\0")?,
    );

    let filename = CString::new("xtask_libclang_probe.c").expect("no NUL");
    let contents = CString::new("#include <stddef.h>\nsize_t probe;\n").expect("no NUL");
    let mut unsaved = UnsavedFile {
        filename: filename.as_ptr(),
        contents: contents.as_ptr(),
        length: contents.as_bytes().len() as c_ulong,
    };
    // SAFETY: every pointer passed lives until the calls return; each handle is disposed of
    // once, diagnostics before their unit, the unit before its index.
    unsafe {
        let index = create_index(0, 0);
        if index.is_null() {
            return Err(format!("{shown}: clang_createIndex failed"));
        }
        let unit = parse(
            index,
            filename.as_ptr(),
            std::ptr::null(),
            0,
            &mut unsaved,
            1,
            0,
        );
        let result = if unit.is_null() {
            Err(format!("{shown} cannot parse a C file"))
        } else {
            let mut errors = 0;
            for i in 0..num_diagnostics(unit) {
                let d = get_diagnostic(unit, i);
                if severity(d) >= SEVERITY_ERROR {
                    errors += 1;
                }
                dispose_diagnostic(d);
            }
            dispose_unit(unit);
            if errors == 0 {
                Ok(())
            } else {
                Err(format!(
                    "{shown} cannot parse `#include <stddef.h>`: clang's builtin headers are \
                     missing"
                ))
            }
        };
        dispose_index(index);
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    /// A probe that sees only `root` (no environment variables, an empty PATH).
    fn probe(root: &Path) -> Probe {
        Probe {
            path: Some(root.join("no-bin").into()),
            libclang_path: None,
            llvm_config_path: None,
            ld_library_path: None,
            library_path: None,
            system_root: root.to_path_buf(),
            python: "python3".into(),
        }
    }

    /// A file starting with a 64-bit (class 2) or 32-bit (class 1) ELF header.
    fn elf(path: &Path, class: u8) {
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, [0x7f, b'E', b'L', b'F', class, 1, 1, 0]).unwrap();
    }

    #[test]
    fn finds_the_debian_layout() {
        let t = tempfile::tempdir().unwrap();
        let lib = t.path().join("usr/lib/llvm-14/lib");
        elf(&lib.join("libclang-14.so.1"), 2);
        assert_eq!(find(&probe(t.path())), Ok(lib.join("libclang-14.so.1")));
    }

    #[test]
    fn libclang_cpp_alone_is_not_libclang() {
        // What this machine had before libclang-dev: LLVM's packages without libclang.
        let t = tempfile::tempdir().unwrap();
        let lib = t.path().join("usr/lib/x86_64-linux-gnu");
        elf(&lib.join("libclang-cpp.so.14"), 2);
        elf(&t.path().join("usr/lib/llvm-14/lib/libclang-cpp.so.14"), 2);
        let err = find(&probe(t.path())).unwrap_err();
        assert!(err.contains("no libclang shared library"), "{err}");
    }

    #[test]
    fn a_32_bit_library_does_not_count() {
        let t = tempfile::tempdir().unwrap();
        let lib = t.path().join("usr/lib32");
        elf(&lib.join("libclang.so"), 1);
        assert!(find(&probe(t.path())).is_err());
    }

    #[test]
    fn a_file_that_is_not_libclang_does_not_pass_the_parse_check() {
        let t = tempfile::tempdir().unwrap();
        let fake = t.path().join("libclang.so.1");
        elf(&fake, 2);
        let err = check_parses_stddef(&fake).unwrap_err();
        assert!(err.contains("cannot be loaded"), "{err}");
    }

    #[test]
    fn the_library_found_on_this_machine_parses_stddef_when_there_is_one() {
        // Machine-dependent by nature: passes trivially where no libclang is installed.
        if let Ok(lib) = find(&Probe::from_env()) {
            let parsed = check_parses_stddef(&lib);
            // Only an installed libclang-dev makes this a promise.
            if Path::new("/usr/share/doc/libclang-dev").exists() {
                assert_eq!(parsed, Ok(()), "{}", lib.display());
            }
        }
    }

    #[test]
    fn the_file_clang_sys_prefers_wins() {
        // Debian 12's libclang-14-dev: the same library under several names; clang-sys's
        // version rule makes the multiarch `libclang-14.so.14.0.6` win.
        let t = tempfile::tempdir().unwrap();
        let multiarch = t.path().join("usr/lib/x86_64-linux-gnu");
        let real = multiarch.join("libclang-14.so.14.0.6");
        elf(&real, 2);
        let llvm = t.path().join("usr/lib/llvm-14/lib");
        fs::create_dir_all(&llvm).unwrap();
        for name in [
            "libclang-14.0.6.so",
            "libclang-14.so.1",
            "libclang.so.1",
            "libclang.so",
        ] {
            std::os::unix::fs::symlink(&real, llvm.join(name)).unwrap();
        }
        std::os::unix::fs::symlink(&real, multiarch.join("libclang-14.so.1")).unwrap();
        assert_eq!(find(&probe(t.path())), Ok(real));
    }

    #[test]
    fn libclang_path_is_the_only_place_searched_when_set() {
        let t = tempfile::tempdir().unwrap();
        let system = t.path().join("usr/lib/llvm-14/lib");
        elf(&system.join("libclang.so.1"), 2);
        let mut p = probe(t.path());
        p.libclang_path = Some(t.path().join("nowhere").into());
        let err = find(&p).unwrap_err();
        assert!(err.contains("LIBCLANG_PATH"), "{err}");

        let own = t.path().join("opt/llvm/lib");
        elf(&own.join("libclang.so"), 2);
        p.libclang_path = Some(own.clone().into());
        assert_eq!(find(&p), Ok(own.join("libclang.so")));
        p.libclang_path = Some(own.join("libclang.so").into());
        assert_eq!(find(&p), Ok(own.join("libclang.so")));
    }

    #[test]
    fn llvm_config_prefix_is_searched() {
        let t = tempfile::tempdir().unwrap();
        let prefix = t.path().join("opt/llvm-18");
        elf(&prefix.join("lib/libclang.so.18"), 2);
        let bin = t.path().join("bin");
        fs::create_dir_all(&bin).unwrap();
        let script = bin.join("llvm-config");
        fs::write(&script, format!("#!/bin/sh\necho {}\n", prefix.display())).unwrap();
        use std::os::unix::fs::PermissionsExt;
        fs::set_permissions(&script, fs::Permissions::from_mode(0o755)).unwrap();
        let mut p = probe(t.path());
        p.path = Some(bin.into());
        assert_eq!(find(&p), Ok(prefix.join("lib/libclang.so.18")));
    }

    #[test]
    fn wildcards_match_within_a_name() {
        assert!(wildcard_match("libclang-*.so.*", "libclang-14.so.1", false));
        assert!(wildcard_match("libclang.so", "libclang.so", false));
        assert!(!wildcard_match("libclang.so", "libclang.so.1", false));
        assert!(!wildcard_match("libclang-*.so", "libclang-14.so.1", false));
        assert!(wildcard_match("lib*", "LIB64", true));
        assert!(!wildcard_match("llvm*", "lib", true));
        assert_eq!(
            file_version(OsStr::new("libclang.so.13.0.1")),
            vec![13, 0, 1]
        );
        assert_eq!(
            file_version(OsStr::new("libclang-14.0.6.so")),
            vec![14, 0, 6]
        );
        assert_eq!(file_version(OsStr::new("libclang-14.so.1")), vec![14, 0]);
        assert_eq!(
            file_version(OsStr::new("libclang-14.so.14.0.6")),
            vec![14, 0, 14, 0]
        );
        assert_eq!(file_version(OsStr::new("libclang.so")), Vec::<u32>::new());
    }
}
