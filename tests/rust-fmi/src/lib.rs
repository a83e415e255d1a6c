//! Cross-check of the workspace's FMUs with the rust-fmi importer (`fmi` crate): see
//! `tests/crosscheck.rs`. This library only locates the packaged FMUs.

use std::path::PathBuf;

/// The workspace root (two levels above this crate).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("tests/rust-fmi lives two levels below the workspace root")
}

/// `target/fmu/<model_identifier>.fmu` of the workspace; panics with instructions if it is
/// missing (`cargo xtask fmu` packages it).
pub fn fmu_path(model_identifier: &str) -> PathBuf {
    let path = repo_root()
        .join("target/fmu")
        .join(format!("{model_identifier}.fmu"));
    assert!(
        path.is_file(),
        "{} does not exist: run `cargo xtask fmu` in {} first",
        path.display(),
        repo_root().display()
    );
    path
}
