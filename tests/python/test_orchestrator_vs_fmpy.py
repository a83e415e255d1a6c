"""Our orchestrator's CSV for the original scenario against the independent fmpy master loop.

`orchestrator run systems/helicopter.ssd --stop-time 25 --step-size 0.001` (Gauss–Seidel, the
SSD's bindings: seed-42 network file, mismatch M 1.2, Jy 0.2, Jp 0.1, Kpy 1.35, Kyy 0.4; learning
on, and off with `-p controller.learning=false`) against `master_loop.run(...)` with the same
parameters.

Ordering: both masters are the Gauss–Seidel of docs/design.md §5 and make the same FMI calls in the same
order on the same binaries: setupExperiment, parameters in the Instantiated state, propagation
plant → controller → plant in initialization mode; per step k, t_k = k·h (integer count, never
accumulated): get plant outputs, set controller inputs, get controller outputs (direct
feedthrough: u_k computed from x_k), set plant inputs, record row k, doStep(t_k, h) on both; at
t_end propagate once more and record the last row. Both FMUs are deterministic (no threads, no
randomness once the network is loaded), so every column — states, voltages, f̂, the critic's
Ĵ/φ/‖e‖, the reference, and time — is expected to be bit-identical, and is (measured max
deviation 0 in every column, learning on and off). No column has a reason to differ; the
tolerances below leave room for an ulp of libm difference only (1e-12 rad for the states; 1e-9 for the voltages and the
other controller outputs, which the controller's gains make more sensitive to any state
difference than the states themselves).
"""

from __future__ import annotations

import numpy as np
import pytest

import master_loop
import orchestrator_cli

pytestmark = pytest.mark.controller

STOP, STEP = 25.0, 0.001
N = round(STOP / STEP)
TOL_STATE = 1e-12
TOL_OUTPUT = 1e-9

_runs: dict = {}


def _orchestrator(binary, ssd, tmp_dir, learning: bool) -> dict:
    key = ("orchestrator", learning)
    if key not in _runs:
        params = {} if learning else {"controller.learning": False}
        _runs[key] = orchestrator_cli.run(binary, ssd, tmp_dir / f"learning_{learning}.csv",
                                          stop_time=STOP, step=STEP, params=params)
    return _runs[key]


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("orchestrator_vs_fmpy")


@pytest.mark.parametrize("learning", [True, False], ids=["learning_on", "learning_off"])
def test_orchestrator_csv_equals_fmpy_master_loop(orchestrator_bin, helicopter_ssd, plant_fmu,
                                                  controller_fmu, runs_dir, learning):
    ours = _orchestrator(orchestrator_bin, helicopter_ssd, runs_dir, learning)
    theirs = master_loop.run(plant_fmu, controller_fmu, stop_time=STOP, step=STEP,
                             learning=learning)  # seed-42 network file, ORIGINAL_MISMATCH
    assert list(ours) == master_loop.COLUMNS, list(ours)
    assert len(ours["time"]) == N + 1
    assert np.array_equal(ours["time"], theirs["time"])
    assert np.array_equal(ours["time"], np.arange(N + 1) * STEP)

    deviations = {c: float(np.max(np.abs(ours[c] - theirs[c]))) for c in master_loop.COLUMNS}
    print(f"learning {'on' if learning else 'off'}: max |orchestrator − fmpy master loop| per "
          f"column over {N + 1} rows: {deviations}")
    for column, dev in deviations.items():
        tol = TOL_STATE if column.startswith("plant.") else TOL_OUTPUT
        assert dev <= tol, f"{column}: max deviation {dev} > {tol}"


def test_learning_flag_reaches_the_controller(orchestrator_bin, helicopter_ssd, runs_dir):
    """`-p controller.learning=false` really changes the run (the comparison above would pass
    trivially for a parameter both masters ignored)."""
    on = _orchestrator(orchestrator_bin, helicopter_ssd, runs_dir, True)
    off = _orchestrator(orchestrator_bin, helicopter_ssd, runs_dir, False)
    rms = {name: [float(np.sqrt(np.mean((r[f"plant.{a}"] - r[f"controller.{a}_d"]) ** 2)))
                  for a in ("theta", "psi")] for name, r in (("on", on), ("off", off))}
    print(f"RMS tracking error (rad) [pitch, yaw]: {rms}")
    # docs/design.md §8: learning cuts the RMS error from 13.17° to 0.356° (pitch), 27.52° to 2.53° (yaw).
    assert rms["on"][0] < 0.1 * rms["off"][0] and rms["on"][1] < 0.2 * rms["off"][1]
