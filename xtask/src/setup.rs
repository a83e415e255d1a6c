//! What a command needs beyond a Rust toolchain, checked before anything is built, and provided
//! when the machine allows it: missing system packages are installed with apt-get when running
//! as root or with password-less `sudo -n` (one line says what and why); otherwise the command
//! stops at once with one message naming the packages and the command that installs them.
//! `XTASK_NO_INSTALL=1` never installs, only reports.

mod libclang;
pub mod tools;

use anyhow::{Result, bail};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Set to `1` to only report what is missing, never install it.
pub const NO_INSTALL_VAR: &str = "XTASK_NO_INSTALL";

/// For tests: the directory clang-sys's system library patterns (`usr/lib*`, ...) are searched
/// under (default `/`).
pub const SYSTEM_ROOT_VAR: &str = "XTASK_SYSTEM_ROOT";

/// Something a command needs from the system, beyond a Rust toolchain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Need {
    /// libclang and clang's builtin headers: rust-fmi's `fmi-sys` runs bindgen at build time.
    Libclang,
    /// A Python 3 with `venv` and `ensurepip`, for the cross-tool tests' `.venv`.
    PythonVenv,
    /// valgrind: callgrind counts the benchmarks' instructions per step, memcheck checks a short
    /// co-simulation for leaks and invalid accesses.
    Valgrind,
}

impl Need {
    /// The Debian/Ubuntu package that provides it.
    pub fn package(self) -> &'static str {
        match self {
            Need::Libclang => "libclang-dev",
            Need::PythonVenv => "python3-venv",
            Need::Valgrind => "valgrind",
        }
    }

    /// Why the command needs it, for the messages.
    pub fn why(self) -> &'static str {
        match self {
            Need::Libclang => "the rust-fmi cross-check's bindgen loads libclang",
            Need::PythonVenv => "the cross-tool tests make a Python venv",
            Need::Valgrind => {
                "the benchmarks count instructions with callgrind, and a memcheck run checks a short co-simulation"
            }
        }
    }
}

/// The machine as the checks see it: the environment variables they read and the root of the
/// system directories. [`Probe::from_env`] is the real one; tests build their own.
#[derive(Clone, Debug)]
pub struct Probe {
    /// `PATH`, where executables (llvm-config, python3, valgrind, apt-get, sudo) are looked up.
    pub path: Option<OsString>,
    /// `LIBCLANG_PATH`: when set, the only place clang-sys looks for libclang.
    pub libclang_path: Option<OsString>,
    /// `LLVM_CONFIG_PATH`: the llvm-config clang-sys runs instead of the one on `PATH`.
    pub llvm_config_path: Option<OsString>,
    /// `LD_LIBRARY_PATH`, searched by clang-sys.
    pub ld_library_path: Option<OsString>,
    /// `LIBRARY_PATH`, searched by clang-sys.
    pub library_path: Option<OsString>,
    /// The directory the system library patterns are searched under (`/`).
    pub system_root: PathBuf,
    /// The Python that makes the venv (`$PYTHON`, default `python3`).
    pub python: OsString,
}

impl Probe {
    /// This process's environment.
    pub fn from_env() -> Probe {
        let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
        Probe {
            path: var("PATH"),
            libclang_path: var("LIBCLANG_PATH"),
            llvm_config_path: var("LLVM_CONFIG_PATH"),
            ld_library_path: var("LD_LIBRARY_PATH"),
            library_path: var("LIBRARY_PATH"),
            system_root: var(SYSTEM_ROOT_VAR).map_or_else(|| PathBuf::from("/"), PathBuf::from),
            python: var("PYTHON").unwrap_or_else(|| "python3".into()),
        }
    }

    /// An executable by name on `PATH` (a name with a `/` is taken as a path).
    pub fn find_executable(&self, name: impl AsRef<Path>) -> Option<PathBuf> {
        let name = name.as_ref();
        if name.components().count() > 1 {
            return is_executable(name).then(|| name.to_path_buf());
        }
        std::env::split_paths(self.path.as_ref()?)
            .map(|dir| dir.join(name))
            .find(|p| is_executable(p))
    }

    /// Whether `need` is there; otherwise what is missing, in one line.
    pub fn check(&self, need: Need) -> Result<(), String> {
        match need {
            Need::Libclang => {
                libclang::find(self).and_then(|lib| libclang::check_parses_stddef(&lib))
            }
            Need::PythonVenv => {
                let Some(python) = self.find_executable(&self.python) else {
                    return Err(format!("no {} on PATH", self.python.to_string_lossy()));
                };
                let ok = Command::new(&python)
                    .args(["-c", "import ensurepip, venv"])
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .status()
                    .is_ok_and(|s| s.success());
                if ok {
                    Ok(())
                } else {
                    Err(format!(
                        "{} cannot import venv and ensurepip",
                        python.display()
                    ))
                }
            }
            Need::Valgrind => match self.find_executable("valgrind") {
                Some(_) => Ok(()),
                None => Err("no valgrind on PATH".into()),
            },
        }
    }
}

fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// What the checks found missing: each need with the reason.
fn missing(probe: &Probe, needs: &[Need]) -> Vec<(Need, String)> {
    needs
        .iter()
        .filter_map(|&n| probe.check(n).err().map(|why| (n, why)))
        .collect()
}

/// Whether `XTASK_NO_INSTALL` asks to only report.
pub fn no_install() -> bool {
    std::env::var_os(NO_INSTALL_VAR).is_some_and(|v| !v.is_empty() && v != "0")
}

/// Make sure every need of `command` (e.g. `"cargo xtask test"`) is met before it builds
/// anything: install what is missing with apt-get when allowed and possible, or stop with one
/// message naming the packages and the command that installs them.
pub fn provide(command: &str, needs: &[Need], probe: &Probe, install: bool) -> Result<()> {
    let lacking = missing(probe, needs);
    if lacking.is_empty() {
        return Ok(());
    }
    let packages: Vec<&str> = lacking.iter().map(|(n, _)| n.package()).collect();
    let installer = if install {
        apt_installer(probe)
    } else {
        Err(format!("{NO_INSTALL_VAR} is set"))
    };
    let sudo = match installer {
        Ok(sudo) => sudo,
        Err(why_not) => bail!("{}", report(command, &lacking, &why_not, is_root())),
    };
    let reasons: Vec<String> = lacking
        .iter()
        .map(|(n, _)| format!("{} ({})", n.package(), n.why()))
        .collect();
    eprintln!("{command}: installing {} with apt-get", reasons.join(", "));
    for args in [
        vec!["update"],
        [
            &["install", "-y", "--no-install-recommends"][..],
            &packages[..],
        ]
        .concat(),
    ] {
        let mut c = match &sudo {
            Some(sudo) => {
                let mut c = Command::new(sudo);
                c.args(["-n", "env", "DEBIAN_FRONTEND=noninteractive", "apt-get"]);
                c
            }
            None => Command::new("apt-get"),
        };
        c.env("DEBIAN_FRONTEND", "noninteractive")
            .args(args)
            .stdin(Stdio::null());
        crate::run(&mut c)?;
    }
    let still = missing(probe, needs);
    if !still.is_empty() {
        let lines: Vec<String> = still
            .iter()
            .map(|(n, why)| format!("  {}: {why}", n.package()))
            .collect();
        bail!(
            "{command}: installed {} but still missing:\n{}",
            packages.join(" "),
            lines.join("\n")
        );
    }
    Ok(())
}

/// How apt-get can be run: directly (`None`, as root) or through sudo (`Some(sudo)`); otherwise
/// why it cannot.
fn apt_installer(probe: &Probe) -> Result<Option<PathBuf>, String> {
    if probe.find_executable("apt-get").is_none() {
        return Err(
            "there is no apt-get on this machine (install the equivalent packages \
                    with its package manager)"
                .into(),
        );
    }
    if is_root() {
        return Ok(None);
    }
    let Some(sudo) = probe.find_executable("sudo") else {
        return Err("not running as root and there is no sudo".into());
    };
    let works = Command::new(&sudo)
        .args(["-n", "true"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if works {
        Ok(Some(sudo))
    } else {
        Err("not running as root and sudo asks for a password".into())
    }
}

fn is_root() -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0)
}

/// The one message for needs that cannot be installed here.
fn report(command: &str, lacking: &[(Need, String)], why_not: &str, root: bool) -> String {
    let packages: Vec<&str> = lacking.iter().map(|(n, _)| n.package()).collect();
    let lines: Vec<String> = lacking
        .iter()
        .map(|(n, why)| format!("  {}: {} — {why}", n.package(), n.why()))
        .collect();
    let sudo = if root { "" } else { "sudo " };
    format!(
        "{command} needs system packages this machine lacks:\n{}\nThey were not installed \
         automatically ({why_not}). Install them with:\n  {sudo}apt-get update && \
         {sudo}apt-get install -y --no-install-recommends {}\nand run {command} again.",
        lines.join("\n"),
        packages.join(" ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_names_the_package_and_the_install_command() {
        let lacking = [(Need::Libclang, "no libclang".to_string())];
        let text = report(
            "cargo xtask test",
            &lacking,
            "XTASK_NO_INSTALL is set",
            false,
        );
        assert!(text.contains("libclang-dev: the rust-fmi"), "{text}");
        assert!(
            text.contains("sudo apt-get install -y --no-install-recommends libclang-dev"),
            "{text}"
        );
        assert!(text.contains("XTASK_NO_INSTALL is set"), "{text}");
        let as_root = report("cargo xtask test", &lacking, "x", true);
        assert!(!as_root.contains("sudo"), "{as_root}");
    }

    #[test]
    fn missing_needs_stop_before_anything_runs_when_installing_is_off() {
        let t = tempfile::tempdir().unwrap();
        let probe = Probe {
            path: Some(t.path().into()),
            libclang_path: None,
            llvm_config_path: None,
            ld_library_path: None,
            library_path: None,
            system_root: t.path().into(),
            python: "python3".into(),
        };
        let err = provide(
            "cargo xtask test",
            &[Need::Libclang, Need::PythonVenv, Need::Valgrind],
            &probe,
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains(
                "apt-get install -y --no-install-recommends libclang-dev python3-venv valgrind"
            ),
            "{err}"
        );
        assert!(err.contains("no python3 on PATH"), "{err}");
        assert!(provide("cargo xtask demo", &[], &probe, false).is_ok());
    }
}
