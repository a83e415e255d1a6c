"""Shared fixtures of the cross-tool tests.

The FMUs are the ones `cargo xtask fmu` packages into `target/fmu/` of this repository. A missing
FMU or missing reference data is a test *failure* with a message that says how to produce it, never
a silent skip: `cargo xtask test` builds the FMUs before it runs these tests, so a missing file
means something upstream is broken.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = REPO_ROOT / "target" / "fmu"
REFERENCE_DIR = REPO_ROOT / "tests" / "data" / "reference"
PYTHON_TESTS = Path(__file__).resolve().parent

if str(PYTHON_TESTS) not in sys.path:
    sys.path.insert(0, str(PYTHON_TESTS))


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "controller: needs a controller FMU (target/fmu/LearningController.fmu or another "
        "environment's <Env>LearningController.fmu; fails, never skips, while it is missing); "
        "deselect with -m 'not controller' while a controller FMU is unfinished",
    )


def _require_fmu(model_identifier: str) -> Path:
    path = FMU_DIR / f"{model_identifier}.fmu"
    if not path.is_file():
        pytest.fail(
            f"{path} does not exist: build and package the FMUs with `cargo xtask fmu` "
            f"(run from {REPO_ROOT}) before running the cross-tool tests",
            pytrace=False,
        )
    return path


@pytest.fixture(scope="session")
def plant_fmu() -> Path:
    """Path of target/fmu/HelicopterPlant.fmu (the test fails if it is missing)."""
    return _require_fmu("HelicopterPlant")


@pytest.fixture(scope="session")
def controller_fmu() -> Path:
    """Path of target/fmu/LearningController.fmu (the test fails if it is missing)."""
    return _require_fmu("LearningController")


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """tests/data/reference (the original notebook's runs, docs/design.md §8)."""
    for needed in ("default_on/trajectory.csv", "default_off/trajectory.csv",
                   "default_on/metrics.json", "default_off/metrics.json", "seed42_network.json"):
        if not (REFERENCE_DIR / needed).is_file():
            pytest.fail(f"reference data {REFERENCE_DIR / needed} is missing (docs/design.md §8: "
                        f"tests/data/reference/ holds the original notebook's runs)", pytrace=False)
    return REFERENCE_DIR


def venv_tool(name: str) -> Path:
    """A console script installed beside this interpreter (the test venv's bin/)."""
    path = Path(sys.executable).parent / name
    if not path.is_file():
        pytest.fail(f"{name} is not installed beside {sys.executable}; install "
                    f"tests/requirements.txt into this venv", pytrace=False)
    return path


def run_captured(cmd, timeout: float = 600, **kwargs) -> subprocess.CompletedProcess:
    """Run a command with stdout and stderr captured at the file-descriptor level."""
    return subprocess.run([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL, **kwargs)


_built_open_loop: Path | None = None


def open_loop_binary() -> Path:
    """Builds `fmus/helicopter-plant/examples/open_loop.rs` in release (once per session) and returns the
    executable's path."""
    global _built_open_loop
    if _built_open_loop is None:
        proc = run_captured(["cargo", "build", "--release", "--quiet", "-p", "helicopter-plant",
                             "--example", "open_loop", "--message-format=json"], cwd=REPO_ROOT,
                            timeout=1800)
        if proc.returncode != 0:
            pytest.fail(f"cargo build of the open_loop example failed:\n{proc.stderr}",
                        pytrace=False)
        import json
        exe = None
        for line in proc.stdout.splitlines():
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if (msg.get("reason") == "compiler-artifact" and msg.get("executable")
                    and msg.get("target", {}).get("name") == "open_loop"):
                exe = Path(msg["executable"])
        if exe is None or not exe.is_file():
            pytest.fail(f"cargo did not report the open_loop executable:\n{proc.stdout[-2000:]}",
                        pytrace=False)
        _built_open_loop = exe
    return _built_open_loop


SSP_FILE = REPO_ROOT / "target" / "ssp" / "helicopter.ssp"
HELICOPTER_SSD = REPO_ROOT / "systems" / "helicopter.ssd"
ORCHESTRATOR = REPO_ROOT / "target" / "release" / "orchestrator"


@pytest.fixture(scope="session")
def ssp_file(plant_fmu, controller_fmu) -> Path:
    """target/ssp/helicopter.ssp, the self-contained SSP that `cargo xtask ssp` packs. Fails if it
    is missing, or if the FMUs inside it are not the ones in target/fmu/ (packed before the last
    `cargo xtask fmu`): the tests compare runs of the .ssp with runs of target/fmu/*.fmu."""
    import zipfile

    if not SSP_FILE.is_file():
        pytest.fail(f"{SSP_FILE} does not exist: pack it with `cargo xtask ssp` (run from "
                    f"{REPO_ROOT}; it also builds the FMUs) before running the cross-tool tests",
                    pytrace=False)
    with zipfile.ZipFile(SSP_FILE) as z:
        for fmu in (plant_fmu, controller_fmu):
            inside = f"resources/{fmu.name}"
            try:
                packed = z.read(inside)
            except KeyError:
                pytest.fail(f"{SSP_FILE} has no {inside}: re-pack it with `cargo xtask ssp`",
                            pytrace=False)
            if packed != fmu.read_bytes():
                pytest.fail(f"{SSP_FILE} holds an older {fmu.name} than {fmu}: re-pack it with "
                            f"`cargo xtask ssp`", pytrace=False)
    return SSP_FILE


@pytest.fixture(scope="session")
def helicopter_ssd(plant_fmu, controller_fmu) -> Path:
    """systems/helicopter.ssd (its component sources are ../target/fmu/*.fmu)."""
    if not HELICOPTER_SSD.is_file():
        pytest.fail(f"{HELICOPTER_SSD} is missing from the repository", pytrace=False)
    return HELICOPTER_SSD


@pytest.fixture(scope="session")
def orchestrator_bin() -> Path:
    """target/release/orchestrator, our master's CLI (the test fails if it is missing)."""
    if not ORCHESTRATOR.is_file():
        pytest.fail(f"{ORCHESTRATOR} does not exist: build it with `cargo build --release -p "
                    f"orchestrator` (run from {REPO_ROOT}) before running the cross-tool tests",
                    pytrace=False)
    return ORCHESTRATOR
