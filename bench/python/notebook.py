#!/usr/bin/env python3
"""Time the original notebook itself (docs/design.md §10 B1 (c)): its `run_controller` loop on the real
c4dynamics 2.6.0 `helicopter` environment (a `c4dynamics.state`: `env.X` is rebuilt from the
state attributes on every read, `env.store(t)` records every step), the notebook's controller
functions, and scipy's solve_ivp(RK45) per 1 ms step.

The controller functions and constants are taken from the replica
(environments/tests/data/generate_scipy_vectors.py), where they are the notebook's code verbatim; the
loop below is the notebook's `run_controller` verbatim (only its docstring shortened). So the
difference to `original.py` (the replica's loop on a plain-numpy copy of the model) is exactly
what c4dynamics' state machinery costs.

Prints one JSON line {"wall_s", "steps", "us_per_step", "c4dynamics"}; exits with status 3 when
c4dynamics is not installed (the bench then reports the row as skipped). `--check` also
compares the stored trajectory with tests/data/reference/default_on/trajectory.csv (every 10th
step) and fails on any difference beyond 1e-12.

    python bench/python/notebook.py [--stop-time 25] [--check]
"""
import argparse
import csv
import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[2]

try:
    import c4dynamics
    from c4dynamics.envs.environments import helicopter
except ImportError:
    print("c4dynamics is not installed", file=sys.stderr)
    sys.exit(3)

_spec = importlib.util.spec_from_file_location(
    "replica", ROOT / "environments/tests/data/generate_scipy_vectors.py")
replica = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(replica)
backstepping, blf_control = replica.backstepping, replica.blf_control
rbf_basis, critic_update, actor_update = replica.rbf_basis, replica.critic_update, replica.actor_update
K1, K2, kb, omega = replica.K1, replica.K2, replica.kb, replica.omega
lc, la, bc, ba, Nc, Na = replica.lc, replica.la, replica.bc, replica.ba, replica.Nc, replica.Na
gamma, Qe, kappa, Wc_max, Wa_max = replica.gamma, replica.Qe, replica.kappa, replica.Wc_max, replica.Wa_max
mass_factor, jy_factor, jp_factor = replica.mass_factor, replica.jy_factor, replica.jp_factor
kpy_factor, kyy_factor = replica.kpy_factor, replica.kyy_factor
seed = replica.seed
# The notebook draws both centre sets from one generator, critic first (as the replica does).
critic_centers, actor_centers = replica.critic_centers, replica.actor_centers

env = helicopter(theta=0.0, psi=0.0, dtheta=0.0, dpsi=0.0)

u_hist = []
J_hat_hist = []
phi_hist = []
residual_hist = []


def run_controller(dt: float = 0.001, T: float = 25.0, learning: bool = True):
    """The notebook's run_controller, verbatim."""

    # Clear history from previous runs
    u_hist.clear()
    J_hat_hist.clear()
    phi_hist.clear()
    residual_hist.clear()
    env.reset()
    env.X = env.X0.copy()

    # Weight initialisation
    Wc = np.random.default_rng(seed).normal(0, 0.01, size=Nc)
    Wa = np.random.default_rng(seed).normal(0, 0.01, size=(Na, 2))

    Hc_prev = np.zeros(Nc)
    u = np.zeros(2)
    f_hat = np.zeros(2)
    J_hat = 0.0
    phi_td = 0.0
    residual = np.zeros(2)

    for t in np.arange(0, T, dt):

        env.store(t)
        u_hist.append(u.copy())
        J_hat_hist.append(J_hat)
        phi_hist.append(phi_td)
        residual_hist.append(np.linalg.norm(residual))

        # Model with intentionally perturbed parameters (uncertainty)
        F_control = env.F(mass=env.M * mass_factor, jy=env.Jy * jy_factor, jp=env.Jp * jp_factor)
        G_control = env.G(mass=env.M * mass_factor, jy=env.Jy * jy_factor, jp=env.Jp * jp_factor,
                          kpy=env.Kpy * kpy_factor, kyy=env.Kyy * kyy_factor)

        # Reference trajectory
        xd, xd_d, xd_dd = env.reference(t)
        x1, x2 = env.split(env.X.copy())

        # Backstepping error variables
        z1, z2, alpha_d = backstepping(x1, x2, xd, xd_d, xd_dd, K1)

        # Compute control signal using RLC_BLF control law
        F = F_control + f_hat

        u = blf_control(
            z1, z2, F, G_control, alpha_d, K2, omega, kb
        )

        # Integrate ODE
        sol_env = solve_ivp(
            env.dynamics,
            [t, t + dt],
            env.X,
            args=(u,),
            method='RK45',
            max_step=dt,
            rtol=1e-6,
            atol=1e-9
        )
        env.X = sol_env.y[:, -1]

        # Measured acceleration residual
        _, x2_update = env.split(env.X)
        x2_dot_meas = (x2_update - x2) / dt
        residual = (
            x2_dot_meas
            - F_control
            - G_control @ u
            - f_hat
        )

        # Actor - critic

        # Critic NN
        Hc = rbf_basis(env.X, critic_centers, bc)
        # Critic update - produces phi for the actor's gain modulation
        Wc, J_hat, phi_td = critic_update(
            Wc, Hc_prev, Hc, residual, Qe, gamma, lc, dt,
            weight_limit=Wc_max,
        )
        # features at next state
        Hc_prev = Hc.copy()

        # Neural Network Compensation
        Ha = rbf_basis(env.X, actor_centers, ba)
        Wa = actor_update(
            Wa, Ha, residual, Qe, phi_td, la, kappa, dt,
            weight_limit=Wa_max,
        )
        f_hat = np.clip(Wa.T @ Ha, -20.0, 20.0) * learning


def check(stop_time):
    """Compare the stored states and voltages with the reference run (learning on)."""
    path = ROOT / "tests/data/reference/default_on/trajectory.csv"
    ref = list(csv.DictReader(open(path)))
    t, theta = env.data("theta")
    _, psi = env.data("psi")
    _, dtheta = env.data("dtheta")
    _, dpsi = env.data("dpsi")
    u = np.array(u_hist)
    worst = 0.0
    for i, row in enumerate(ref):
        k = 10 * i
        if k >= len(t):
            break
        # u_hist[k] is the voltage applied over the step before t_k; the reference row k holds
        # the voltage computed at t_k, i.e. u_hist[k + 1].
        if k + 1 >= len(u):
            break
        ours = [t[k], theta[k], psi[k], dtheta[k], dpsi[k], u[k + 1][0], u[k + 1][1]]
        theirs = [float(row[c]) for c in ("t", "theta", "psi", "dtheta", "dpsi", "Vp", "Vy")]
        worst = max(worst, max(abs(a - b) for a, b in zip(ours, theirs)))
    if worst > 1e-12:
        sys.exit(f"the notebook on c4dynamics differs from the reference by {worst:.3g}")
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=25.0)
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    start = time.perf_counter()
    run_controller(dt=0.001, T=args.stop_time, learning=True)
    wall = time.perf_counter() - start
    steps = len(u_hist)
    out = {"wall_s": wall, "steps": steps, "us_per_step": wall * 1e6 / steps,
           "c4dynamics": c4dynamics.__version__}
    if args.check:
        out["max_abs_diff_to_reference"] = check(args.stop_time)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
