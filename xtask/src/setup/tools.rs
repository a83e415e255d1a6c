//! Cargo tools the commands run, installed with `cargo install` when the pinned version is not
//! there: cargo-deny for the dependency-licence check (`deny.toml`).

use super::{NO_INSTALL_VAR, Probe};
use crate::{cargo, root, run};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The cargo-deny the licence check runs: the newest release whose `rust-version` (1.88) the
/// workspace's own (1.89) satisfies, so it builds wherever the workspace does.
pub const CARGO_DENY_VERSION: &str = "0.20.2";

/// Where xtask installs its tools when `PATH` has no copy of the pinned version (inside
/// `target/`, so that a user's own `~/.cargo/bin` is left alone).
pub fn tools_root() -> PathBuf {
    root().join("target/xtask-tools")
}

/// The pinned cargo-deny: the one on `PATH` or in [`tools_root`] when it is that version,
/// otherwise installed into [`tools_root`] (unless `install` is false: then a message with the
/// install command).
pub fn cargo_deny(command: &str, probe: &Probe, install: bool) -> Result<PathBuf> {
    let wanted = format!("cargo-deny {CARGO_DENY_VERSION}");
    let on_path = probe.find_executable("cargo-deny");
    let own = tools_root().join("bin/cargo-deny");
    for candidate in [on_path.clone(), Some(own.clone())].into_iter().flatten() {
        if version_of(&candidate).as_deref() == Some(wanted.as_str()) {
            return Ok(candidate);
        }
    }
    let found = match &on_path {
        Some(p) => format!(
            "{} is {}",
            p.display(),
            version_of(p).unwrap_or_else(|| "of an unknown version".into())
        ),
        None => "none on PATH".into(),
    };
    let install_command = format!(
        "cargo install --locked --root {} cargo-deny@{CARGO_DENY_VERSION}",
        tools_root().display()
    );
    if !install {
        bail!(
            "{command} needs {wanted} for the dependency-licence check ({found}); it was not \
             installed automatically ({NO_INSTALL_VAR} is set). Install it with:\n  \
             {install_command}"
        );
    }
    eprintln!(
        "{command}: installing {wanted} into {} for the dependency-licence check ({found}; \
         a few minutes, once)",
        tools_root().display()
    );
    run(cargo()
        .args(["install", "--locked", "--root"])
        .arg(tools_root())
        .arg(format!("cargo-deny@{CARGO_DENY_VERSION}")))?;
    match version_of(&own) {
        Some(v) if v == wanted => Ok(own),
        other => bail!(
            "after `{install_command}`, {} reports {other:?}",
            own.display()
        ),
    }
}

/// `cargo-deny --version`'s first line, e.g. `cargo-deny 0.20.2`.
fn version_of(program: &Path) -> Option<String> {
    let out = Command::new(program).arg("--version").output().ok()?;
    out.status.success().then(|| {
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .next()
            .unwrap_or("")
            .trim()
            .to_string()
    })
}

/// The dependency trees the licence check covers: the workspace and the separate rust-fmi
/// cross-check crate, with the diagnostics silenced for each (the `dejavu` exception of
/// `deny.toml` belongs to the workspace's tree only).
pub const LICENCE_CHECKED_TREES: &[(&str, &[&str])] = &[
    ("Cargo.toml", &[]),
    (
        "tests/rust-fmi/Cargo.toml",
        &["license-exception-not-encountered"],
    ),
];

/// `cargo deny check licenses` over every tree of [`LICENCE_CHECKED_TREES`] (dev-dependencies
/// included), against the allowlist in `deny.toml`. Only licences: the advisory check needs
/// the advisory database from the internet.
pub fn check_licences(cargo_deny: &Path) -> Result<()> {
    for (manifest, silenced) in LICENCE_CHECKED_TREES {
        let mut c = Command::new(cargo_deny);
        c.current_dir(root())
            .args([
                "--manifest-path",
                manifest,
                "--config",
                "deny.toml",
                "--locked",
            ])
            .arg("check");
        for code in *silenced {
            c.args(["--allow", code]);
        }
        run(c.arg("licenses"))?;
    }
    Ok(())
}
