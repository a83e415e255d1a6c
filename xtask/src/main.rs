//! Project workflows as `cargo xtask <verb>`: build and package the FMUs, run every test.
//!
//! `cargo xtask fmu` builds the release `cdylib`s and packages `target/fmu/<id>.fmu`. The
//! `modelDescription.xml` and `documentation/index.html` are taken from the built binary itself
//! (its `fmi2rsModelDescription`/`fmi2rsDocumentation` exports), so the XML always matches the
//! code that ships.
//!
//! `cargo xtask new-environment <Name>` writes a working pendulum environment to edit into a
//! new plant (docs/new-environment.md).
//!
//! `test` and `bench` first check what they need beyond a Rust toolchain (libclang, a Python
//! with venv, valgrind, cargo-deny) and install what is missing when they can (`setup`), so
//! that nothing fails halfway through a build for want of a system package.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::Command;

mod bench;
mod package;
mod python;
mod scaffold;
mod setup;

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "Build, package and test the FMUs of this workspace"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build the FMUs in release mode and package them into target/fmu/*.fmu.
    Fmu {
        /// Only the FMUs of these packages (e.g. `pendulum-plant pendulum-controller`); every
        /// FMU when none is given.
        packages: Vec<String>,
    },
    /// The main job: package the FMUs, co-simulate the helicopter with learning on and off
    /// (`orchestrator compare`), write results/ (CSVs, metrics.json, plots), print the metrics;
    /// then the same for the other environments into results/arm2/ and results/attitude/.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "results")]
        out: PathBuf,
    },
    /// Write a new environment from the pendulum template (docs/new-environment.md):
    /// `environments/src/<snake>.rs`, its two FMU crates in fmus/, `systems/<snake>.ssd`, and
    /// the module in environments/src/lib.rs. Refuses a name that is not UpperCamelCase or that
    /// clashes with what exists, writing nothing.
    NewEnvironment {
        /// UpperCamelCase type name (`Pendulum`, `CartPole`); the module is its snake_case.
        name: String,
    },
    /// Pack target/ssp/helicopter.ssp: systems/helicopter.ssd with both FMUs inside.
    Ssp,
    /// The benchmarks of docs/design.md §10 (B1 one scenario vs floor/fmpy/original Python, B2 where a
    /// step's time goes, B3 sweep throughput); table on stdout, JSON in target/bench/.
    Bench {
        /// Short horizon and one repetition (what the test suite runs).
        #[arg(long)]
        quick: bool,
        /// Repetitions of each B1 measurement (the runs take 20–250 ms, so the median of
        /// several is needed on a shared machine).
        #[arg(long, default_value_t = 15)]
        repetitions: usize,
    },
    /// Run every test: the dependency-licence check (cargo-deny), cargo tests, the rust-fmi
    /// importer cross-check, a 200-step co-simulation under valgrind (no invalid access, no
    /// definite leak), then the cross-tool tests (fmpy, fmutool, libcosim) in a local
    /// Python venv (.venv, created on first use with pinned versions) and the quick benchmarks.
    /// First installs what is missing (libclang-dev, python3-venv, valgrind with apt-get when
    /// root or with password-less sudo; cargo-deny into target/xtask-tools);
    /// XTASK_NO_INSTALL=1 only reports.
    Test {
        /// Skip the Python cross-tool tests (and the quick benchmarks, which need the venv).
        #[arg(long)]
        no_python: bool,
        /// Also run the long tests (`#[ignore = "long: ..."]`: heavy randomized accuracy
        /// checks), in release mode.
        #[arg(long)]
        long: bool,
    },
}

/// One FMU crate of the workspace (a `cdylib` in `fmus/` with `[package.metadata.fmu]`).
pub struct FmuCrate {
    /// Cargo package name.
    pub package: String,
    /// File stem of the cdylib cargo builds (`lib<stem>.so`).
    pub lib_stem: String,
    /// `modelIdentifier` (name of the `.fmu` and of its binary).
    pub model_identifier: String,
    /// Files copied into the FMU's `resources/` folder (relative to the workspace root).
    pub resources: Vec<String>,
}

/// The FMUs this workspace ships: every package with `[package.metadata.fmu]` (the crates of
/// `fmus/`, one per FMU), found with `cargo metadata`, sorted by model identifier.
pub fn fmu_crates() -> Result<Vec<FmuCrate>> {
    let out = cargo()
        .args([
            "metadata",
            "--no-deps",
            "--format-version",
            "1",
            "--offline",
        ])
        .output()
        .context("cannot run cargo metadata")?;
    if !out.status.success() {
        bail!(
            "cargo metadata failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let mut fmus = Vec::new();
    for p in meta["packages"].as_array().into_iter().flatten() {
        let Some(fmu) = p["metadata"].get("fmu") else {
            continue;
        };
        let package = p["name"].as_str().unwrap_or_default().to_string();
        let lib_stem = p["targets"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|t| {
                t["kind"]
                    .as_array()
                    .is_some_and(|k| k.iter().any(|k| k == "cdylib"))
            })
            .and_then(|t| t["name"].as_str())
            .with_context(|| format!("{package}: [package.metadata.fmu] but no cdylib target"))?
            .replace('-', "_");
        let model_identifier = fmu["model-identifier"]
            .as_str()
            .with_context(|| format!("{package}: [package.metadata.fmu] has no model-identifier"))?
            .to_string();
        let resources = fmu["resources"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|r| r.as_str().map(str::to_string))
            .collect();
        fmus.push(FmuCrate {
            package,
            lib_stem,
            model_identifier,
            resources,
        });
    }
    fmus.sort_by(|a, b| a.model_identifier.cmp(&b.model_identifier));
    Ok(fmus)
}

/// Names another workspace to work on instead of this binary's own (the new-environment test
/// runs the built xtask in a copy of the repository, without building xtask there again).
pub const ROOT_VAR: &str = "XTASK_ROOT";

/// The workspace root: `$XTASK_ROOT` if set, else the parent of this crate's manifest dir.
pub fn root() -> PathBuf {
    if let Some(dir) = std::env::var_os(ROOT_VAR) {
        return PathBuf::from(dir);
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives inside the workspace")
        .to_path_buf()
}

/// Run a command, failing with its command line if it does not succeed.
pub fn run(cmd: &mut Command) -> Result<()> {
    let shown = format!("{cmd:?}");
    eprintln!("+ {shown}");
    let status = cmd
        .status()
        .with_context(|| format!("cannot start {shown}"))?;
    if !status.success() {
        bail!("{shown} failed with {status}");
    }
    Ok(())
}

/// `cargo` in the workspace root.
pub fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    c
}

/// Build and package every FMU; returns the `.fmu` paths.
pub fn build_fmus() -> Result<Vec<PathBuf>> {
    build_some_fmus(&[])
}

/// Build and package the FMUs of `packages` (every FMU when empty); returns the `.fmu` paths.
pub fn build_some_fmus(packages: &[String]) -> Result<Vec<PathBuf>> {
    let mut fmus = fmu_crates()?;
    if let Some(unknown) = packages
        .iter()
        .find(|p| !fmus.iter().any(|f| &f.package == *p))
    {
        let known: Vec<&str> = fmus.iter().map(|f| f.package.as_str()).collect();
        bail!(
            "{unknown} is not an FMU crate (known: {})",
            known.join(", ")
        );
    }
    if !packages.is_empty() {
        fmus.retain(|f| packages.contains(&f.package));
    }
    let mut build = cargo();
    build.args(["build", "--release"]);
    for f in &fmus {
        build.args(["-p", &f.package]);
    }
    run(&mut build)?;
    let out_dir = root().join("target/fmu");
    std::fs::create_dir_all(&out_dir)?;
    let mut paths = Vec::new();
    for f in &fmus {
        let so = root().join(format!("target/release/lib{}.so", f.lib_stem));
        let path = package::package_fmu(f, &so, &out_dir)?;
        eprintln!("packaged {}", path.display());
        paths.push(path);
    }
    Ok(paths)
}

/// Pack `target/ssp/helicopter.ssp` with the orchestrator; returns its path.
pub fn pack_ssp() -> Result<PathBuf> {
    let out = root().join("target/ssp/helicopter.ssp");
    run(cargo().args([
        "run",
        "--release",
        "--quiet",
        "-p",
        "orchestrator",
        "--",
        "pack-ssp",
        "systems/helicopter.ssd",
        "--out",
        "target/ssp/helicopter.ssp",
    ]))?;
    Ok(out)
}

/// A short co-simulation (200 steps of systems/helicopter.ssd, both FMUs loaded, stepped,
/// freed and unloaded) under valgrind's memcheck: fails on any invalid access or use of
/// uninitialised memory and on any definite leak (of the orchestrator or of the FMUs). The
/// report is kept in target/memcheck/valgrind.log.
pub fn memcheck() -> Result<()> {
    run(cargo().args(["build", "--release", "-p", "orchestrator"]))?;
    let dir = root().join("target/memcheck");
    std::fs::create_dir_all(&dir)?;
    let log = dir.join("valgrind.log");
    let mut vg = Command::new("valgrind");
    vg.current_dir(root())
        .args([
            "--tool=memcheck",
            "--error-exitcode=99",
            "--child-silent-after-fork=yes",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite",
            "--show-leak-kinds=definite",
        ])
        .arg(format!("--log-file={}", log.display()))
        .arg(root().join("target/release/orchestrator"))
        .args(["run", "systems/helicopter.ssd", "--stop-time", "0.2", "-o"])
        .arg(dir.join("helicopter.csv"));
    let shown = format!("{vg:?}");
    eprintln!("+ {shown}");
    let status = vg
        .status()
        .with_context(|| format!("cannot start {shown}"))?;
    let report = std::fs::read_to_string(&log).unwrap_or_default();
    let summary: Vec<&str> = report
        .lines()
        .filter(|l| l.contains("definitely lost:") || l.contains("ERROR SUMMARY"))
        .collect();
    eprintln!("memcheck: {}", summary.join(" | "));
    if !status.success() {
        bail!(
            "valgrind found errors or definite leaks in a 200-step co-simulation ({status}); \
             see {}",
            log.display()
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let probe = setup::Probe::from_env();
    let install = !setup::no_install();
    match cli.command {
        Cmd::Fmu { packages } => {
            build_some_fmus(&packages)?;
        }
        Cmd::Demo { out } => {
            build_fmus()?;
            pack_ssp()?;
            run(cargo()
                .args(["run", "--release", "--quiet", "-p", "orchestrator", "--"])
                .args(["compare", "systems/helicopter.ssd", "--out"])
                .arg(&out))?;
            // The other environments' demo scenarios, each in its own folder.
            for env in ["arm2", "attitude"] {
                run(cargo()
                    .args(["run", "--release", "--quiet", "-p", "orchestrator", "--"])
                    .arg("compare")
                    .arg(format!("systems/{env}.ssd"))
                    .arg("--out")
                    .arg(out.join(env)))?;
            }
        }
        Cmd::NewEnvironment { name } => scaffold::new_environment(&root(), &name)?,
        Cmd::Ssp => {
            build_fmus()?;
            let path = pack_ssp()?;
            eprintln!("packed {}", path.display());
        }
        Cmd::Bench { quick, repetitions } => {
            let needs = [setup::Need::PythonVenv, setup::Need::Valgrind];
            setup::provide("cargo xtask bench", &needs, &probe, install)?;
            bench::bench(&bench::BenchOptions { quick, repetitions })?;
        }
        Cmd::Test { no_python, long } => {
            const COMMAND: &str = "cargo xtask test";
            let mut needs = vec![setup::Need::Libclang, setup::Need::Valgrind];
            if !no_python {
                needs.push(setup::Need::PythonVenv);
            }
            setup::provide(COMMAND, &needs, &probe, install)?;
            let cargo_deny = setup::tools::cargo_deny(COMMAND, &probe, install)?;
            setup::tools::check_licences(&cargo_deny)?;
            build_fmus()?;
            pack_ssp()?;
            let mut tests = cargo();
            tests.args(["test", "--workspace", "--release"]);
            if long {
                // One run with the long tests included, rather than the suite twice.
                tests.args(["--", "--include-ignored"]);
            }
            run(&mut tests)?;
            // The rust-fmi importer (the Rust ecosystem's FMI master) loads and steps our FMUs.
            // A separate crate: its bindgen build needs libclang, which the workspace must not.
            run(cargo().args(["test", "--manifest-path", "tests/rust-fmi/Cargo.toml"]))?;
            memcheck()?;
            if !no_python {
                python::run_tests()?;
                // The benchmarks in quick mode, so the command cannot rot (timings are
                // reported, never asserted).
                bench::bench(&bench::BenchOptions {
                    quick: true,
                    repetitions: 1,
                })?;
            }
        }
    }
    Ok(())
}
