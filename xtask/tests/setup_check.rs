//! `cargo xtask test` on a machine without libclang stops before it builds anything, with one
//! message naming `libclang-dev` and the command that installs it (issue: it used to die deep in
//! rust-fmi's build script).

use std::path::Path;
use std::process::{Command, Output};

/// `xtask test` in an environment that hides libclang: an empty PATH (no llvm-config), no
/// library path variables, the system directories searched under an empty folder, and
/// installing switched off.
fn xtask_test_without_libclang(sandbox: &Path, libclang_path: Option<&Path>) -> Output {
    let bin = sandbox.join("bin");
    let root = sandbox.join("root");
    std::fs::create_dir_all(&bin).unwrap();
    std::fs::create_dir_all(&root).unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.arg("test")
        .env_clear()
        .env("PATH", &bin)
        .env("XTASK_SYSTEM_ROOT", &root)
        .env("XTASK_NO_INSTALL", "1");
    if let Some(p) = libclang_path {
        c.env("LIBCLANG_PATH", p);
    }
    c.output().expect("xtask runs")
}

fn assert_stops_early_naming_libclang_dev(out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail:\n{stderr}");
    assert!(stderr.contains("libclang-dev"), "{stderr}");
    assert!(
        stderr.contains("apt-get install -y --no-install-recommends libclang-dev"),
        "{stderr}"
    );
    // `run` prints every command it starts as `+ ...`: nothing was built or installed.
    assert!(
        !stderr.lines().any(|l| l.starts_with("+ ")),
        "started a command:\n{stderr}"
    );
    assert!(
        !stderr.contains("failed to run custom build command"),
        "{stderr}"
    );
}

#[test]
fn stops_before_building_when_no_libclang_is_found() {
    let t = tempfile::tempdir().unwrap();
    let out = xtask_test_without_libclang(t.path(), None);
    assert_stops_early_naming_libclang_dev(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("llvm-config (not found)"), "{stderr}");
}

#[test]
fn stops_before_building_when_libclang_path_points_nowhere() {
    let t = tempfile::tempdir().unwrap();
    let nowhere = t.path().join("nowhere");
    let out = xtask_test_without_libclang(t.path(), Some(&nowhere));
    assert_stops_early_naming_libclang_dev(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("LIBCLANG_PATH="), "{stderr}");
}
