"""The fmpy master loop (master_loop.py) with both FMUs against the original notebook's runs.

docs/design.md §8: reference row k (every 10 ms) holds the state, reference and voltages at t_k and the
f̂ used in those voltages (= our fhat_* at t_k, no shift); its J_hat, phi and residual_norm come
from the learning update that uses X_{k+1}, i.e. our controller's outputs at t_k + h (one
communication step later), so the comparison uses output recorded at every step. The §6 metrics
of our run must match the reference metrics.json within 0.1 %.
"""

from __future__ import annotations

import csv
import json
import sys

import numpy as np
import pytest

import master_loop
import metrics
from conftest import PYTHON_TESTS, run_captured

pytestmark = pytest.mark.controller

STOP, STEP = 25.0, 0.001
STATE = ["theta", "psi", "dtheta", "dpsi"]

# Parity tolerances of docs/design.md §8 (an independent implementation got ≤ 3e-13 rad
# learning on, ≤ 7e-11 rad learning off, ≤ 3e-8 V). The measured deviations are printed.
TOL_STATE = 1e-9
TOL_VOLTAGE = 1e-4
TOL_FHAT = 1e-4
TOL_LEARNING_DIAG = 1e-6   # J_hat, phi, residual_norm (absolute)
TOL_REFERENCE = 1e-10      # theta_d, psi_d: closed-form sinusoid of t_k
TOL_METRIC = 1e-3          # relative


def load_reference(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return {name: data[:, j] for j, name in enumerate(header)}


_runs: dict = {}


def coupled_run(plant_fmu, controller_fmu, learning: bool) -> dict:
    """The 25 s original scenario under the fmpy master loop (cached per session)."""
    if learning not in _runs:
        _runs[learning] = master_loop.run(plant_fmu, controller_fmu, stop_time=STOP, step=STEP,
                                          learning=learning)
    return _runs[learning]


@pytest.mark.parametrize("scenario,learning", [("default_on", True), ("default_off", False)])
def test_master_loop_reproduces_reference_trajectory(plant_fmu, controller_fmu, reference_dir,
                                                      scenario, learning):
    ours = coupled_run(plant_fmu, controller_fmu, learning)
    ref = load_reference(reference_dir / scenario / "trajectory.csv")
    n = round(STOP / STEP)
    assert len(ours["time"]) == n + 1
    assert np.array_equal(ours["time"], np.arange(n + 1) * STEP)

    stride = round(0.01 / STEP)
    j = np.arange(len(ref["t"]))
    k = j * stride
    assert k[-1] + 1 <= n, "reference rows beyond our run"
    assert np.allclose(ours["time"][k], ref["t"], rtol=0, atol=1e-9)

    pairs = {  # reference column -> (our column, row offset, tolerance)
        "theta": ("plant.theta", 0, TOL_STATE),
        "psi": ("plant.psi", 0, TOL_STATE),
        "dtheta": ("plant.dtheta", 0, TOL_STATE),
        "dpsi": ("plant.dpsi", 0, TOL_STATE),
        "theta_ref": ("controller.theta_d", 0, TOL_REFERENCE),
        "psi_ref": ("controller.psi_d", 0, TOL_REFERENCE),
        "Vp": ("controller.Vp", 0, TOL_VOLTAGE),
        "Vy": ("controller.Vy", 0, TOL_VOLTAGE),
        "fhat1": ("controller.fhat_theta", 0, TOL_FHAT),
        "fhat2": ("controller.fhat_psi", 0, TOL_FHAT),
        "J_hat": ("controller.J_hat", 1, TOL_LEARNING_DIAG),
        "phi": ("controller.phi", 1, TOL_LEARNING_DIAG),
        "residual_norm": ("controller.residual_norm", 1, TOL_LEARNING_DIAG),
    }
    deviations = {}
    worst_rows = {}
    for ref_col, (our_col, offset, _) in pairs.items():
        diff = np.abs(ours[our_col][k + offset] - ref[ref_col])
        deviations[ref_col] = float(np.max(diff))
        worst_rows[ref_col] = float(ref["t"][int(np.argmax(diff))])
    print(f"\n{scenario}: max |fmpy master loop - reference| per column (at t):")
    for col, dev in deviations.items():
        print(f"  {col:14s} {dev:.3e}  (t = {worst_rows[col]})")
    failures = [f"{col}: {deviations[col]:.3e} > {tol:.0e} (worst at t = {worst_rows[col]})"
                for col, (_, _, tol) in pairs.items() if not deviations[col] <= tol]
    assert failures == [], f"{scenario}: " + "; ".join(failures)

    # Row 0 (t = 0) is exactly the documented first sample: f̂_0 = 0 and the learning
    # diagnostics are 0 before the first update.
    for col in ("controller.fhat_theta", "controller.fhat_psi", "controller.J_hat",
                "controller.phi", "controller.residual_norm"):
        assert ours[col][0] == 0.0, col


@pytest.mark.parametrize("scenario,learning", [("default_on", True), ("default_off", False)])
def test_master_loop_metrics_match_reference(plant_fmu, controller_fmu, reference_dir, scenario,
                                             learning):
    ours = metrics.compute(coupled_run(plant_fmu, controller_fmu, learning))
    ref = json.loads((reference_dir / scenario / "metrics.json").read_text())
    assert ours["n_steps"] == ref["n_steps"]
    print(f"\n{scenario}: metric, ours, reference, relative deviation")
    failures = []
    for name in metrics.REFERENCE_FIELDS:
        a, b = ours[name], ref[name]
        rel = abs(a - b) / abs(b) if b != 0 else abs(a - b)
        print(f"  {name:30s} {a!r:>24} {b!r:>24} {rel:.2e}")
        if not (abs(a - b) <= TOL_METRIC * abs(b) or abs(a - b) <= 1e-12):
            failures.append(f"{name}: ours {a!r} vs reference {b!r}")
    assert failures == [], f"{scenario}: " + "; ".join(failures)


def test_learning_cuts_tracking_error(plant_fmu, controller_fmu):
    """The headline of docs/design.md §8: learning on cuts the RMS errors several-fold."""
    on = metrics.compute(coupled_run(plant_fmu, controller_fmu, True))
    off = metrics.compute(coupled_run(plant_fmu, controller_fmu, False))
    assert on["rms_err_theta_deg"] < 0.2 * off["rms_err_theta_deg"]
    assert on["rms_err_psi_deg"] < 0.2 * off["rms_err_psi_deg"]


def test_master_loop_cli_writes_the_same_csv(plant_fmu, controller_fmu, tmp_path):
    """The CLI writes the documented header and full-precision numbers equal to run()."""
    out = tmp_path / "run.csv"
    proc = run_captured([sys.executable, PYTHON_TESTS / "master_loop.py", "--plant", plant_fmu,
                         "--controller", controller_fmu, "--stop-time", "0.5", "--step", "0.001",
                         "--learning", "on", "--out", out])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == master_loop.COLUMNS
    assert len(rows) == 502
    assert rows[-1][0] == repr(0.5)
    expected = master_loop.run(plant_fmu, controller_fmu, stop_time=0.5, step=0.001,
                               learning=True)
    got = np.array([[float(x) for x in r] for r in rows[1:]])
    for j, name in enumerate(master_loop.COLUMNS):
        assert np.array_equal(got[:, j], expected[name]), name
    # It agrees with the first half second of the 25 s run too (nothing depends on stop time).
    full = coupled_run(plant_fmu, controller_fmu, True)
    for name in master_loop.COLUMNS:
        assert np.array_equal(expected[name], full[name][:501]), name
