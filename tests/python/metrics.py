"""The run metrics of docs/design.md §6, computed from a result recorded at every communication step.

Rows k = 0 … N of the result hold t_k = k·h, the plant state at t_k and the controller outputs at
t_k (the voltages applied over [t_k, t_k + h]; `residual_norm`, `J_hat` from the learning update
that used X_k). Conventions (those of the reference `metrics.json`, `metric_conventions`):

- tracking errors θ − θd, ψ − ψd (degrees), voltages, saturation and constraint violation over the
  rows where voltages were computed and applied: k = 0 … N−1 (the row at t_end is not counted);
  "last 5 s" is t_k ≥ t_end − 5;
- residual norm over the learning updates, reported at rows k = 1 … N (t_end included);
  "last 5 s" is t_end − 5 < t_k ≤ t_end;
- `final_J_hat` is `J_hat` at row t_end.

Windows are chosen by integer step index (t_k = k·h exactly as the master computes it), so a
boundary row never flips in or out through rounding.
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_KB = (0.5, 1.6)
DEFAULT_U_MAX = 50.0


def compute(result: dict, u_max: float = DEFAULT_U_MAX, kb=DEFAULT_KB,
            last_window: float = 5.0) -> dict:
    """The §6 metrics of a master-loop result (`master_loop.run` output: column name → array)."""
    t = np.asarray(result["time"], dtype=float)
    n = len(t) - 1  # number of communication steps; rows 0 … n
    if n < 1:
        raise ValueError("a result needs at least one communication step")
    h = (t[-1] - t[0]) / n
    window = int(round(last_window / h))  # steps in the last-5-s window

    applied = slice(0, n)  # k = 0 … N−1
    err_theta = np.degrees(result["plant.theta"][applied] - result["controller.theta_d"][applied])
    err_psi = np.degrees(result["plant.psi"][applied] - result["controller.psi_d"][applied])
    last_applied = slice(max(0, n - window), n)  # t_k ≥ t_end − 5
    et_last = np.degrees(result["plant.theta"][last_applied]
                         - result["controller.theta_d"][last_applied])
    ep_last = np.degrees(result["plant.psi"][last_applied]
                         - result["controller.psi_d"][last_applied])
    vp = np.asarray(result["controller.Vp"][applied])
    vy = np.asarray(result["controller.Vy"][applied])
    z1 = np.stack([np.radians(err_theta), np.radians(err_psi)])

    residual = np.asarray(result["controller.residual_norm"])
    updates = residual[1:n + 1]  # k = 1 … N
    updates_last = residual[max(1, n - window + 1):n + 1]  # t_end − 5 < t_k ≤ t_end

    def rms(x):
        return math.sqrt(float(np.mean(np.square(x))))

    def max_abs(x):
        return float(np.max(np.abs(x)))

    return {
        "n_steps": n,
        "rms_err_theta_deg": rms(err_theta),
        "rms_err_psi_deg": rms(err_psi),
        "max_abs_err_theta_deg": max_abs(err_theta),
        "max_abs_err_psi_deg": max_abs(err_psi),
        "rms_err_theta_deg_last5s": rms(et_last),
        "rms_err_psi_deg_last5s": rms(ep_last),
        "max_abs_err_theta_deg_last5s": max_abs(et_last),
        "max_abs_err_psi_deg_last5s": max_abs(ep_last),
        "rms_Vp": rms(vp),
        "rms_Vy": rms(vy),
        "max_abs_Vp": max_abs(vp),
        "max_abs_Vy": max_abs(vy),
        "frac_steps_u_saturated": float(np.mean((np.abs(vp) >= u_max) | (np.abs(vy) >= u_max))),
        "frac_steps_constraint_violated": float(np.mean(
            (np.abs(z1[0]) >= kb[0]) | (np.abs(z1[1]) >= kb[1]))),
        "mean_residual_norm_last5s": float(np.mean(updates_last)),
        "mean_residual_norm_all": float(np.mean(updates)),
        "final_J_hat": float(result["controller.J_hat"][n]),
    }


# The fields of the reference metrics.json that compute() reproduces (docs/design.md §6).
REFERENCE_FIELDS = [
    "rms_err_theta_deg", "rms_err_psi_deg", "max_abs_err_theta_deg", "max_abs_err_psi_deg",
    "rms_err_theta_deg_last5s", "rms_err_psi_deg_last5s", "max_abs_err_theta_deg_last5s",
    "max_abs_err_psi_deg_last5s", "rms_Vp", "rms_Vy", "max_abs_Vp", "max_abs_Vy",
    "frac_steps_u_saturated", "mean_residual_norm_last5s", "mean_residual_norm_all",
    "final_J_hat",
]
