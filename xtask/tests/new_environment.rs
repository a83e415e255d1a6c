//! `cargo xtask new-environment Pendulum` writes a template that works end to end: in a copy of
//! the repository (its tracked files, as they are in the working tree) the scaffold runs, the
//! two new FMUs build and package with `cargo xtask fmu`, and `orchestrator compare` on the new
//! system shows learning beating no learning by a wide margin.
//!
//! xtask runs as this test's binary pointed at the copy (`XTASK_ROOT`), so the copy builds only
//! the FMUs. The copy lives at a fixed place, `target/new-environment/repo` (its files keep their
//! modification times, so cargo rebuilds only what the scaffold changed), with its own target
//! directory `target/new-environment/target`: builds of the copy never touch the artefacts of
//! the real workspace, whose tests may be running at the same time. The first run builds the
//! copy's dependencies (minutes); later runs rebuild only what the scaffold changed (under a
//! minute).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The real workspace root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives inside the workspace")
        .to_path_buf()
}

/// The real workspace's target directory.
fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"))
}

/// This test's xtask (the working tree's code) working on the copy at `dir` (`XTASK_ROOT`),
/// as `cargo xtask` run there would, without building xtask in the copy. Its cargo builds use
/// the copy's own target directory (the `target` symlink), so `CARGO_TARGET_DIR` is removed.
fn xtask_in(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.current_dir(dir)
        .env("XTASK_ROOT", dir)
        .env_remove("CARGO_TARGET_DIR");
    c
}

/// Runs `cmd`, panicking with its output if it fails; returns stdout.
fn run(cmd: &mut Command) -> String {
    let shown = format!("{cmd:?}");
    let start = Instant::now();
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot start {shown}: {e}"));
    eprintln!("{shown}: {:.1} s", start.elapsed().as_secs_f64());
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(
        out.status.success(),
        "{shown} failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    stdout
}

/// Copies the tracked files of the repository at `from` (working-tree contents, modification
/// times kept) into `to`.
fn copy_tracked(from: &Path, to: &Path) {
    let listing = run(Command::new("git")
        .current_dir(from)
        .args(["ls-files", "-z"]));
    for rel in listing.split('\0').filter(|p| !p.is_empty()) {
        let src = from.join(rel);
        let Ok(meta) = std::fs::symlink_metadata(&src) else {
            continue; // deleted in the working tree but not yet in the index
        };
        if !meta.is_file() {
            continue; // a submodule or a symlink: not part of the build
        }
        let dst = to.join(rel);
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        std::fs::copy(&src, &dst).unwrap();
        let file = std::fs::File::options().write(true).open(&dst).unwrap();
        file.set_modified(meta.modified().unwrap()).unwrap();
    }
}

/// A fresh copy of the repository at `target/new-environment/repo` whose `target` links to
/// `target/new-environment/target`; returns the copy's root.
fn fresh_copy() -> PathBuf {
    let base = target_dir().join("new-environment");
    let repo = base.join("repo");
    if repo.exists() {
        std::fs::remove_dir_all(&repo).unwrap();
    }
    std::fs::create_dir_all(base.join("target")).unwrap();
    copy_tracked(&root(), &repo);
    std::os::unix::fs::symlink(base.join("target"), repo.join("target")).unwrap();
    repo
}

#[test]
fn scaffolded_pendulum_builds_and_learning_wins() {
    let repo = fresh_copy();

    let said = run(xtask_in(&repo).args(["new-environment", "Pendulum"]));
    for wrote in [
        "environments/src/pendulum.rs",
        "fmus/pendulum-plant/Cargo.toml",
        "fmus/pendulum-controller/src/lib.rs",
        "systems/pendulum.ssd",
        "cargo xtask fmu",
        "compare systems/pendulum.ssd --out results/pendulum",
    ] {
        assert!(said.contains(wrote), "{wrote} not in:\n{said}");
    }

    // The definition's own unit tests would need a debug build of the whole crate graph; the
    // release build below compiles the definition, and its numbers are checked by the run.
    run(xtask_in(&repo).args(["fmu", "pendulum-plant", "pendulum-controller"]));
    for fmu in ["PendulumPlant.fmu", "PendulumLearningController.fmu"] {
        assert!(
            repo.join("target/fmu").join(fmu).is_file(),
            "{fmu} not packaged"
        );
    }

    // The orchestrator is environment-agnostic: the real workspace's binary runs the new system.
    run(Command::new(env!("CARGO")).current_dir(root()).args([
        "build",
        "--release",
        "--quiet",
        "-p",
        "orchestrator",
    ]));
    let orchestrator = target_dir().join("release/orchestrator");
    let out = repo.join("results/pendulum");
    run(Command::new(&orchestrator)
        .current_dir(&repo)
        .args(["compare", "systems/pendulum.ssd", "--no-plots", "--out"])
        .arg(&out));

    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let rms = |run: &str| {
        metrics[run]["rms_err_angle_deg"]
            .as_f64()
            .unwrap_or_else(|| panic!("no {run}.rms_err_angle_deg in {metrics}"))
    };
    let (off, on) = (rms("learning_off"), rms("learning_on"));
    eprintln!(
        "rms_err_angle_deg: learning off {off:.4}, on {on:.4} ({:.0}x)",
        off / on
    );
    // Measured: off 2.47°, on 0.0043° (≈ 570×). The template promises a clear win: ≥ 3×.
    assert!(
        off > 1.0,
        "without learning the half-mass model should miss by > 1°: {off}"
    );
    assert!(
        on * 3.0 < off,
        "learning must win by ≥ 3×: off {off}, on {on}"
    );
    for run in ["learning_off", "learning_on"] {
        let violated = metrics[run]["frac_steps_constraint_violated"]
            .as_f64()
            .unwrap();
        assert_eq!(violated, 0.0, "{run} left the barrier corridor");
    }
}
