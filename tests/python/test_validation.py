"""XML and packaging gates (docs/design.md §7): fmpy's validator (API and CLI) and fmutool's checker,
on every FMU that a `systems/*.ssd` names (six today: a plant and a controller per environment)."""

from __future__ import annotations

import re
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from conftest import _require_fmu, run_captured, venv_tool
from systems import all_components

FMUS = [
    pytest.param(c.model_identifier, id=c.model_identifier,
                 marks=[pytest.mark.controller] if c.name == "controller" else [])
    for c in all_components()
]

# fmutool logs "LEVEL    | message"; anything at ERROR or above is a failed check.
FMUTOOL_ERROR = re.compile(r"^\s*(ERROR|CRITICAL|FATAL)\b", re.IGNORECASE)


@pytest.mark.parametrize("model_identifier", FMUS)
def test_fmpy_validate_fmu_finds_no_problems(model_identifier):
    fmu = _require_fmu(model_identifier)
    problems = validate_fmu(str(fmu))
    assert problems == [], f"fmpy.validation.validate_fmu({fmu.name}):\n" + "\n".join(problems)
    md = read_model_description(str(fmu), validate=True)
    assert md.fmiVersion == "2.0"
    assert md.coSimulation is not None
    assert md.coSimulation.modelIdentifier == model_identifier
    assert md.modelExchange is None
    with zipfile.ZipFile(fmu) as zf:
        names = zf.namelist()
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{model_identifier}.so" in names
    assert "documentation/index.html" in names


@pytest.mark.parametrize("model_identifier", FMUS)
def test_fmpy_validate_cli_exits_zero(model_identifier):
    fmu = _require_fmu(model_identifier)
    proc = run_captured([venv_tool("fmpy"), "validate", fmu])
    out = proc.stdout + proc.stderr
    print(out)
    assert proc.returncode == 0, f"`fmpy validate {fmu.name}` exited {proc.returncode}:\n{out}"
    assert "No problems found." in proc.stdout, out


@pytest.mark.parametrize("model_identifier", FMUS)
def test_fmutool_check_passes(model_identifier):
    fmu = _require_fmu(model_identifier)
    proc = run_captured([venv_tool("fmutool"), "-input", fmu, "-check"])
    out = proc.stdout + proc.stderr
    print(out)
    assert proc.returncode == 0, f"`fmutool -input {fmu.name} -check` exited {proc.returncode}:\n{out}"
    errors = [line for line in out.splitlines() if FMUTOOL_ERROR.match(line)]
    assert errors == [], "fmutool reported errors:\n" + "\n".join(errors)
    # The checker really ran (and did not just print its banner).
    assert re.search(r"no semantic error", out, re.IGNORECASE), out


def test_every_packaged_fmu_is_covered():
    """No FMU in target/fmu/ escapes the gates: each is named by some systems/*.ssd."""
    from conftest import FMU_DIR

    packaged = sorted(p.stem for p in FMU_DIR.glob("*.fmu"))
    covered = sorted(c.model_identifier for c in all_components())
    print(f"packaged {packaged}, covered {covered}")
    assert len(covered) >= 6, covered
    assert set(packaged) <= set(covered), set(packaged) - set(covered)
