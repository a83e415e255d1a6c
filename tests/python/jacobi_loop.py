"""A Jacobi master loop of HelicopterPlant and LearningController on fmpy's `FMU2Slave`, with the
two details in which the Jacobi-type masters here differ made explicit, so each tool's ordering
can be reproduced exactly and the tools compared one difference at a time:

- `start`: what the plant's voltage inputs hold over the first step.
  "propagated": connected values are propagated during initialization mode (the plant gets the
  controller's outputs computed from the initial state, u_0), as our orchestrator and libcosim do.
  "zero": no propagation, connectors start at 0 (the plant gets V = 0 over [t_0, t_1], the
  controller gets x = 0), as fmpy's `simulate_ssp` does.
- `clock`: the (t, h) passed to `fmi2DoStep`.
  "integer": t_k = k·h, h (our orchestrator, docs/design.md §5);
  "accumulate": t_{k+1} = t_k + h by repeated addition (fmpy's `simulate_ssp`);
  "libcosim": integer nanoseconds, t_k = (k·h_ns)/10⁹ and h_k = t_{k+1} − t_k (libcosim's
  `to_double_time_point` / `to_double_duration`, which differ from k·h and h by an ulp).

Per step k (Jacobi: every FMU sees the others' outputs of the previous communication point):
set the plant's voltages and the controller's state inputs from the connectors, `doStep(t_k, h)`
on both, read the plant's state and the controller's voltages into the connectors.

`run(...)` returns (X, V, U), k counting steps from 0:
X[k] = plant state at t_k (k = 0 … n);
U[k] = the controller's voltages after its step at t_k, u_k, computed from the state it was given
       for that step, X[k] (under "zero", 0 at k = 0; the plant's initial state is 0 here too);
V[k] = the voltages the plant was given over [t_k, t_{k+1}]: U[k−1] for k ≥ 1, and for k = 0 the
       controller's initialization outputs ("propagated", = U[0]) or 0 ("zero").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from master_loop import _Slave

STATE = ["theta", "psi", "dtheta", "dpsi"]
VOLTAGES = ["Vp", "Vy"]


def run(plant: str | Path, controller: str | Path, steps: int, h: float,
        controller_parameters: dict, start: str = "propagated", clock: str = "integer"):
    """Run `steps` Jacobi steps of size h from t = 0; returns (X, V, U) as numpy arrays."""
    if start not in ("propagated", "zero"):
        raise ValueError(f"start = {start!r}")
    if clock not in ("integer", "accumulate", "libcosim"):
        raise ValueError(f"clock = {clock!r}")
    p = _Slave(Path(plant), "plant")
    c = _Slave(Path(controller), "controller")
    try:
        for s in (p, c):
            s.fmu.instantiate()
            s.instantiated = True
            s.fmu.setupExperiment(startTime=0.0)
        for name, value in controller_parameters.items():
            c.set(name, value)
        for s in (p, c):
            s.fmu.enterInitializationMode()
        vr_x, vr_xin = p.vr(STATE), c.vr(STATE)
        vr_u, vr_uin = c.vr(VOLTAGES), p.vr(VOLTAGES)
        x0 = p.fmu.getReal(vr_x)
        if start == "zero":
            x_conn, u_conn = [0.0] * 4, [0.0] * 2
        else:
            c.fmu.setReal(vr_xin, x0)
            u_conn = c.fmu.getReal(vr_u)
            p.fmu.setReal(vr_uin, u_conn)
            x_conn = x0
        for s in (p, c):
            s.fmu.exitInitializationMode()

        xs, vs, us = [x0], [], []
        t, ns = 0.0, round(h * 1e9)
        for k in range(steps):
            hk = h
            if clock == "integer":
                t = k * h
            elif clock == "libcosim":
                t = (k * ns) / 1e9
                hk = ((k + 1) * ns) / 1e9 - t
            p.fmu.setReal(vr_uin, u_conn)
            c.fmu.setReal(vr_xin, x_conn)
            p.fmu.doStep(t, hk)
            c.fmu.doStep(t, hk)
            vs.append(u_conn)
            x_conn = p.fmu.getReal(vr_x)
            u_conn = c.fmu.getReal(vr_u)
            xs.append(x_conn)
            us.append(u_conn)
            if clock == "accumulate":
                t += h
        return np.array(xs), np.array(vs), np.array(us)
    finally:
        p.close()
        c.close()
