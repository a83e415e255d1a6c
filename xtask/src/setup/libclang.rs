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
//! Parsing the FMI headers also needs clang's builtin headers (`stddef.h`), which libclang
//! takes from `clang/<version>/include` next to its real location; libclang1 without
//! libclang-common has the library but not these, so they are checked as well.

use super::Probe;
use std::ffi::OsStr;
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

/// The libclang the rust-fmi build would load, with its builtin headers checked; otherwise a
/// one-line reason.
pub fn find(probe: &Probe) -> Result<PathBuf, String> {
    let (candidates, searched) = candidates(probe);
    let valid: Vec<&PathBuf> = candidates.iter().filter(|p| is_native_elf(p)).collect();
    let Some(best) = highest_version(&valid) else {
        return Err(format!(
            "no libclang shared library ({}; libclang-cpp does not count) in {searched}",
            FILE_PATTERNS.join(", ")
        ));
    };
    let real = std::fs::canonicalize(best).unwrap_or_else(|_| best.clone());
    let dir = real.parent().unwrap_or(Path::new("/"));
    if has_builtin_headers(dir) {
        Ok(best.clone())
    } else {
        Err(format!(
            "{} has no builtin headers ({}/clang/*/include/stddef.h), so bindgen cannot parse \
             the FMI headers",
            best.display(),
            dir.display()
        ))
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

/// `libclang.so.1.2` → [1, 2], `libclang-14.so` and `libclang-14.so.1` → [14], else [].
fn file_version(name: &OsStr) -> Vec<u32> {
    let name = name.to_string_lossy();
    let version = if let Some(v) = name.strip_prefix("libclang.so.") {
        v
    } else if let Some(v) = name.strip_prefix("libclang-") {
        v.split(".so").next().unwrap_or("")
    } else {
        ""
    };
    version
        .split('.')
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap_or(0))
        .collect()
}

/// Whether `dir/clang/<version>/include/stddef.h` exists for some version.
fn has_builtin_headers(dir: &Path) -> bool {
    let Ok(versions) = std::fs::read_dir(dir.join("clang")) else {
        return false;
    };
    versions
        .filter_map(|e| e.ok())
        .any(|e| e.path().join("include/stddef.h").is_file())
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

    fn headers(lib_dir: &Path, version: &str) {
        let include = lib_dir.join("clang").join(version).join("include");
        fs::create_dir_all(&include).unwrap();
        fs::write(include.join("stddef.h"), "").unwrap();
    }

    #[test]
    fn finds_the_debian_layout() {
        let t = tempfile::tempdir().unwrap();
        let lib = t.path().join("usr/lib/llvm-14/lib");
        elf(&lib.join("libclang-14.so.1"), 2);
        headers(&lib, "14.0.6");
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
        headers(&lib, "14");
        assert!(find(&probe(t.path())).is_err());
    }

    #[test]
    fn the_library_without_builtin_headers_is_reported() {
        let t = tempfile::tempdir().unwrap();
        elf(&t.path().join("usr/lib/llvm-14/lib/libclang.so.1"), 2);
        let err = find(&probe(t.path())).unwrap_err();
        assert!(err.contains("stddef.h"), "{err}");
    }

    #[test]
    fn a_symlink_is_checked_at_its_real_location() {
        let t = tempfile::tempdir().unwrap();
        let real = t.path().join("usr/lib/llvm-14/lib");
        elf(&real.join("libclang-14.so.1"), 2);
        headers(&real, "14.0.6");
        let multiarch = t.path().join("usr/lib/x86_64-linux-gnu");
        fs::create_dir_all(&multiarch).unwrap();
        std::os::unix::fs::symlink(
            real.join("libclang-14.so.1"),
            multiarch.join("libclang-15.so.1"),
        )
        .unwrap();
        // The higher version in the name wins, and its headers are found through the link.
        assert_eq!(
            find(&probe(t.path())),
            Ok(multiarch.join("libclang-15.so.1"))
        );
    }

    #[test]
    fn libclang_path_is_the_only_place_searched_when_set() {
        let t = tempfile::tempdir().unwrap();
        let system = t.path().join("usr/lib/llvm-14/lib");
        elf(&system.join("libclang.so.1"), 2);
        headers(&system, "14");
        let mut p = probe(t.path());
        p.libclang_path = Some(t.path().join("nowhere").into());
        let err = find(&p).unwrap_err();
        assert!(err.contains("LIBCLANG_PATH"), "{err}");

        let own = t.path().join("opt/llvm/lib");
        elf(&own.join("libclang.so"), 2);
        headers(&own, "17");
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
        headers(&prefix.join("lib"), "18");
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
        assert_eq!(file_version(OsStr::new("libclang-14.so.1")), vec![14]);
        assert_eq!(file_version(OsStr::new("libclang.so")), Vec::<u32>::new());
    }
}
