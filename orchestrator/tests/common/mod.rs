//! What the orchestrator's integration tests share: the packaged FMUs of the workspace, built
//! on demand, so that `cargo test` on a fresh clone needs no `cargo xtask fmu` first.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the orchestrator lives inside the workspace")
        .to_path_buf()
}

/// `target/fmu`, with `HelicopterPlant.fmu` and `LearningController.fmu` as `cargo xtask fmu`
/// makes them (release build, the same packaging code), made once per test binary. Cargo
/// rebuilds nothing when the FMU crates are up to date, so this costs about a second then.
pub fn fmu_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(root())
            .args(["run", "--quiet", "--package", "xtask", "--", "fmu"])
            .status()
            .expect("cannot start cargo to build the FMUs");
        assert!(status.success(), "`cargo xtask fmu` failed: {status}");
        root().join("target/fmu")
    })
}

/// The packaged FMU `name` (e.g. `"HelicopterPlant"`), built if needed.
#[allow(dead_code)] // not every test binary opens an FMU by name
pub fn fmu(name: &str) -> PathBuf {
    let p = fmu_dir().join(format!("{name}.fmu"));
    assert!(p.is_file(), "{} was not packaged", p.display());
    p
}

/// `systems/helicopter.ssd`, with the FMUs it points at built.
#[allow(dead_code)]
pub fn helicopter_system() -> PathBuf {
    fmu_dir();
    root().join("systems/helicopter.ssd")
}
