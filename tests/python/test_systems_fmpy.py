"""Every environment co-simulates under our orchestrator and under fmpy, with the same result
(docs/design.md §11): for each `systems/<env>.ssd`, `orchestrator run` of the SSD (its
bindings, its default experiment: 25 s at h = 1 ms) against the independent fmpy master loop
`system_loop.run` of the same SSD, learning on and off (`-p controller.learning=false`).

Both masters are the Gauss–Seidel of docs/design.md §5 and make the same FMI calls in the same
order on the same binaries, so every column is expected to be bit-identical. As in
test_orchestrator_vs_fmpy.py, the tolerances leave room for an ulp of libm difference only:
1e-12 for the plant's states, 1e-9 for the controller's outputs (its gains amplify any state
difference). And the learning must pay: per tracked position, the RMS tracking error with
learning is at most a third of the one without (from the fmpy runs).
"""

from __future__ import annotations

import numpy as np
import pytest

import orchestrator_cli
import system_loop
from systems import discover

pytestmark = pytest.mark.controller

TOL_STATE = 1e-12
TOL_OUTPUT = 1e-9
LEARNING_GAIN = 3.0  # learning on must cut the RMS tracking error at least this much

SYSTEMS = [pytest.param(s, id=s.name) for s in discover()]
LEARNING = [pytest.param(True, id="learning_on"), pytest.param(False, id="learning_off")]

_runs: dict = {}


def _overrides(learning: bool) -> dict:
    return {} if learning else {"controller.learning": False}


def fmpy_run(system, learning: bool) -> dict:
    """system_loop.run of the SSD as it stands (cached per session)."""
    key = ("fmpy", system.name, learning)
    if key not in _runs:
        _runs[key] = system_loop.run(system, overrides=_overrides(learning))
    return _runs[key]


def orchestrator_run(binary, system, out_dir, learning: bool) -> dict:
    key = ("orchestrator", system.name, learning)
    if key not in _runs:
        out = out_dir / f"{system.name}_learning_{learning}.csv"
        _runs[key] = orchestrator_cli.run(binary, system.ssd, out, stop_time=system.stop_time,
                                          step=system.step, params=_overrides(learning))
    return _runs[key]


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("systems_fmpy")


@pytest.fixture(scope="module")
def fmus_present():
    """Every FMU the SSDs name exists (fails with instructions otherwise)."""
    from conftest import _require_fmu

    for system in discover():
        for c in system.components:
            _require_fmu(c.model_identifier)


def test_every_environment_has_a_system():
    """The discovery really finds the environments (three today), each a plant and a controller
    connected both ways."""
    systems = discover()
    names = [s.name for s in systems]
    print(f"systems: {names}")
    assert len(systems) >= 3, names
    for s in systems:
        assert [c.name for c in s.components] == ["plant", "controller"], s.name
        directions = {(a, b) for a, _, b, _ in s.connections}
        assert directions == {("plant", "controller"), ("controller", "plant")}, s.name


@pytest.mark.parametrize("learning", LEARNING)
@pytest.mark.parametrize("system", SYSTEMS)
def test_orchestrator_equals_fmpy_master_loop(fmus_present, orchestrator_bin, runs_dir, system,
                                              learning):
    ours = orchestrator_run(orchestrator_bin, system, runs_dir, learning)
    theirs = fmpy_run(system, learning)
    n = round(system.stop_time / system.step)
    assert list(ours) == list(theirs), (list(ours), list(theirs))
    assert len(ours["time"]) == n + 1
    assert np.array_equal(ours["time"], theirs["time"])
    assert np.array_equal(ours["time"], np.arange(n + 1) * system.step)

    deviations = {c: float(np.max(np.abs(ours[c] - theirs[c]))) for c in ours}
    print(f"{system.name}, learning {'on' if learning else 'off'}: max |orchestrator − fmpy| "
          f"per column over {n + 1} rows: {deviations}")
    for column, dev in deviations.items():
        tol = TOL_STATE if column.startswith("plant.") else TOL_OUTPUT
        assert dev <= tol, f"{column}: max deviation {dev} > {tol}"
    assert np.all(np.isfinite(np.column_stack(list(theirs.values()))))


@pytest.mark.parametrize("system", SYSTEMS)
def test_learning_beats_no_learning_threefold(fmus_present, system):
    """From the fmpy runs: per position, RMS(pos − pos_d) with learning ≤ RMS without / 3."""
    on, off = fmpy_run(system, True), fmpy_run(system, False)
    pos = system_loop.positions(on)
    assert pos, f"{system.name}: no <pos>_d outputs found"
    ratios = {}
    for p in pos:
        rms_on = system_loop.rms_tracking_error(on, p)
        rms_off = system_loop.rms_tracking_error(off, p)
        ratios[p] = rms_off / rms_on
        print(f"{system.name}.{p}: RMS tracking error learning on {rms_on:.4e}, off "
              f"{rms_off:.4e} rad, off/on = {ratios[p]:.2f}")
    # The learning flag really reached the controller (a flag both masters ignored would pass
    # the equality test above trivially).
    assert all(r >= LEARNING_GAIN for r in ratios.values()), ratios
