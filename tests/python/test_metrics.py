"""metrics.py on hand-made results: the windows of docs/design.md §6 (needs no FMU)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import master_loop
import metrics


def synthetic(n: int, h: float) -> dict:
    t = np.arange(n + 1) * h
    r = {name: np.zeros(n + 1) for name in master_loop.COLUMNS}
    r["time"] = t
    return r


def test_error_windows_use_rows_0_to_n_minus_1():
    # 10 steps of 1 s, last window 5 s: errors over rows 0..9, last 5 s = rows 5..9.
    r = synthetic(10, 1.0)
    r["plant.theta"][:] = np.radians(np.arange(11.0))  # error k degrees at row k
    r["controller.psi_d"][:] = np.radians(-2.0)          # psi error +2 degrees everywhere
    r["plant.psi"][10] = 1e3                             # the row at t_end is never counted
    m = metrics.compute(r, last_window=5.0)
    assert m["n_steps"] == 10
    assert math.isclose(m["rms_err_theta_deg"], math.sqrt(sum(k * k for k in range(10)) / 10))
    assert math.isclose(m["max_abs_err_theta_deg"], 9.0)
    assert math.isclose(m["rms_err_theta_deg_last5s"],
                        math.sqrt(sum(k * k for k in range(5, 10)) / 5))
    assert math.isclose(m["max_abs_err_theta_deg_last5s"], 9.0)
    assert math.isclose(m["rms_err_psi_deg"], 2.0)
    assert math.isclose(m["max_abs_err_psi_deg_last5s"], 2.0)


def test_voltage_and_saturation_over_applied_rows():
    r = synthetic(4, 0.5)
    r["controller.Vp"][:] = [50.0, -3.0, 4.0, 0.0, 99.0]
    r["controller.Vy"][:] = [0.0, -50.0, 0.0, 1.0, 99.0]
    m = metrics.compute(r, last_window=1.0)
    assert math.isclose(m["rms_Vp"], math.sqrt((2500 + 9 + 16) / 4))
    assert m["max_abs_Vp"] == 50.0 and m["max_abs_Vy"] == 50.0
    assert m["frac_steps_u_saturated"] == 0.5


def test_residual_windows_use_rows_1_to_n_and_final_j_hat_is_last_row():
    r = synthetic(10, 1.0)
    r["controller.residual_norm"][:] = np.arange(11.0)  # row 0 is no update
    r["controller.residual_norm"][0] = 1e6
    r["controller.J_hat"][:] = np.arange(11.0) / 100
    m = metrics.compute(r, last_window=5.0)
    assert m["mean_residual_norm_all"] == pytest.approx(np.mean(np.arange(1.0, 11.0)))
    # t_end − 5 < t_k ≤ t_end: rows 6..10.
    assert m["mean_residual_norm_last5s"] == pytest.approx(8.0)
    assert m["final_J_hat"] == 0.1


def test_constraint_violation_fraction():
    r = synthetic(4, 1.0)
    r["plant.theta"][:] = [0.6, 0.0, 0.0, -0.5, 0.0]  # |z1| ≥ kb_theta = 0.5 at rows 0, 3
    r["plant.psi"][:] = [0.0, 1.7, 0.0, 0.0, 9.0]     # |z1| ≥ kb_psi = 1.6 at row 1
    m = metrics.compute(r)
    assert m["frac_steps_constraint_violated"] == 0.75
