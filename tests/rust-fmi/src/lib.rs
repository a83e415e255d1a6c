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

/// One FMU that a `systems/*.ssd` names: the system, the component's name in it and the FMU.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SystemFmu {
    /// The SSD's file stem (`helicopter`, `arm2`, ...).
    pub system: String,
    /// The component's name in the SSD (`plant`, `controller`).
    pub component: String,
    /// The packaged FMU (`target/fmu/<model identifier>.fmu`).
    pub path: PathBuf,
}

impl SystemFmu {
    /// The FMU's file stem, which `cargo xtask fmu` makes its model identifier.
    pub fn model_identifier(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }
}

/// The value of `attr="..."` inside one XML start tag, if present.
fn attribute<'a>(tag: &'a str, attr: &str) -> Option<&'a str> {
    let key = format!(" {attr}=\"");
    let start = tag.find(&key)? + key.len();
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}

/// Every `<ssd:Component name=... source=...>` of every `systems/*.ssd` (sorted by file name, SSD
/// order within a file): the list of FMUs to check, kept in one place, the systems themselves.
/// Sources are resolved relative to the SSD's folder, as the SSP standard says.
pub fn system_fmus() -> Vec<SystemFmu> {
    let dir = repo_root().join("systems");
    let mut ssds: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "ssd"))
        .collect();
    ssds.sort();
    let mut out = Vec::new();
    for ssd in ssds {
        let text = std::fs::read_to_string(&ssd)
            .unwrap_or_else(|e| panic!("reading {}: {e}", ssd.display()));
        let system = ssd
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for piece in text.split("<ssd:Component ").skip(1) {
            let tag = &piece[..piece.find('>').unwrap_or(piece.len())];
            let tag = format!(" {tag}");
            let (Some(name), Some(source)) = (attribute(&tag, "name"), attribute(&tag, "source"))
            else {
                panic!("{}: a Component without name or source", ssd.display());
            };
            out.push(SystemFmu {
                system: system.clone(),
                component: name.to_string(),
                path: dir.join(source),
            });
        }
    }
    out
}
