//! The cross-tool tests: a local venv with pinned FMI tools (fmpy, fmu-manipulation-toolbox,
//! libcosimpy), then pytest over `tests/python`.

use crate::{root, run};
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::Command;

/// The venv's Python interpreter, creating the venv and installing `tests/requirements.txt`
/// when the requirements changed since the last install.
pub fn venv_python() -> Result<PathBuf> {
    let venv = root().join(".venv");
    let python = venv.join("bin/python");
    let requirements = root().join("tests/requirements.txt");
    let stamp = venv.join(".requirements-installed");
    let wanted = std::fs::read_to_string(&requirements)
        .with_context(|| format!("reading {}", requirements.display()))?;
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(wanted.as_str()) && python.exists() {
        return Ok(python);
    }
    let base = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    run(Command::new(&base).args(["-m", "venv"]).arg(&venv))?;
    run(Command::new(&python).args(["-m", "pip", "install", "--quiet", "--upgrade", "pip"]))?;
    run(Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", "-r"])
        .arg(&requirements))?;
    std::fs::write(&stamp, wanted)?;
    Ok(python)
}

/// Run pytest on `tests/python` with the venv.
pub fn run_tests() -> Result<()> {
    let python = venv_python()?;
    run(Command::new(&python)
        .current_dir(root())
        .args(["-m", "pytest", "-q", "tests/python"]))
}
