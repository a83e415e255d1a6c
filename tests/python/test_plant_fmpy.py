"""The plant FMU under fmpy against the same model integrated in-process by Rust.

`fmus/helicopter-plant/examples/open_loop.rs` integrates the helicopter exactly as the FMU's `fmi2DoStep`
does (one `DormandPrince::<4>::integrate` per communication step, t_k = k·h), so the two agree to
rounding: fmpy's communication step sizes are (k+1)·h − k·h, which differ from h by an ulp or so.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
from fmpy import read_model_description, simulate_fmu

from conftest import open_loop_binary, run_captured

STATE = ["theta", "psi", "dtheta", "dpsi"]
PARAMS = {"Dp": 0.02, "M": 1.1}
# The initial state is the parameters `<state>_0` (docs/design.md §11), in the FMU and in the
# open_loop example alike.
INITIAL = {"theta_0": 0.1, "dpsi_0": -0.2}
VOLTAGES = {"Vp": 2.5, "Vy": -1.5}
STEP, STOP = 0.001, 2.0


def open_loop_csv(args: dict) -> np.ndarray:
    cmd = [open_loop_binary()]
    for name, value in args.items():
        cmd += [f"--{name}", repr(value)]
    proc = run_captured(cmd)
    assert proc.returncode == 0, f"{cmd} failed:\n{proc.stderr}"
    rows = list(csv.reader(io.StringIO(proc.stdout)))
    assert rows[0] == ["time", *STATE], rows[0]
    return np.array([[float(x) for x in row] for row in rows[1:]])


def test_model_description_of_plant(plant_fmu):
    md = read_model_description(str(plant_fmu), validate=True)
    by_name = {v.name: v for v in md.modelVariables}
    for name in ("Vp", "Vy", "tau_p", "tau_y"):
        assert by_name[name].causality == "input" and float(by_name[name].start) == 0.0
    for name in STATE:
        v = by_name[name]
        # Calculated outputs (from `<state>_0`), so no start value.
        assert (v.causality, v.initial, v.start) == ("output", "calculated", None), name
        v0 = by_name[f"{name}_0"]
        assert (v0.causality, v0.variability, float(v0.start)) == ("parameter", "fixed", 0.0)
    nominal = {"Jp": 0.0215, "Jy": 0.0237, "Dp": 0.0171, "Dy": 0.232, "Kpp": 0.0015,
               "Kpy": 0.0021, "Kyp": -0.0027, "Kyy": 0.0014, "Lcm": 0.0071, "M": 1.075,
               "g": 9.81, "max_step": 0.001, "rtol": 1e-6, "atol": 1e-9}
    for name, value in nominal.items():
        v = by_name[name]
        assert (v.causality, v.variability) == ("parameter", "fixed"), name
        assert float(v.start) == value, name
    assert by_name["max_internal_steps"].type == "Integer"
    # No direct feedthrough: every output depends on no input; the states are initial unknowns.
    assert [u.variable.name for u in md.outputs] == STATE
    assert [u.variable.name for u in md.initialUnknowns] == STATE
    assert all(u.dependencies == [] for u in md.outputs)
    cs = md.coSimulation
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate and not cs.canBeInstantiatedOnlyOncePerProcess
    assert not cs.needsExecutionTool


def test_plant_under_fmpy_matches_in_process_rust(plant_fmu):
    start_values = {**VOLTAGES, **PARAMS, **INITIAL}
    fmpy_result = simulate_fmu(str(plant_fmu), start_time=0.0, stop_time=STOP,
                               output_interval=STEP, start_values=start_values, output=STATE)
    rust = open_loop_csv({**start_values, "step": STEP, "stop-time": STOP})

    n = round(STOP / STEP)
    assert len(fmpy_result) == n + 1, len(fmpy_result)
    assert rust.shape == (n + 1, 5), rust.shape
    assert np.allclose(fmpy_result["time"], np.arange(n + 1) * STEP, rtol=0, atol=1e-12)
    assert np.array_equal(rust[:, 0], np.arange(n + 1) * STEP)
    # The initial state and the parameters were really applied (row 0 is the start value).
    assert (rust[0, 1], rust[0, 4]) == (0.1, -0.2)
    assert (float(fmpy_result["theta"][0]), float(fmpy_result["dpsi"][0])) == (0.1, -0.2)

    deviations = {}
    for j, name in enumerate(STATE, start=1):
        deviations[name] = float(np.max(np.abs(fmpy_result[name] - rust[:, j])))
    print(f"fmpy vs in-process Rust over {n} steps: max |deviation| per state {deviations}")
    for name, dev in deviations.items():
        assert dev <= 1e-9, f"{name}: max deviation {dev:.3e} > 1e-9"

    # Sanity of the motion itself: the run is not trivially constant and stays finite.
    assert np.all(np.isfinite(rust[:, 1:]))
    assert np.ptp(rust[:, 1]) > 1e-2 and np.ptp(rust[:, 2]) > 1e-3

    # A different parameter really changes the answer (the overrides are not ignored).
    nominal_m = simulate_fmu(str(plant_fmu), start_time=0.0, stop_time=STOP,
                             output_interval=STEP,
                             start_values={**VOLTAGES, **INITIAL, "Dp": PARAMS["Dp"]},
                             output=STATE)
    assert abs(float(nominal_m["theta"][-1]) - float(fmpy_result["theta"][-1])) > 1e-6


def test_open_loop_example_prints_summary_without_arguments():
    proc = run_captured([open_loop_binary()])
    assert proc.returncode == 0, proc.stderr
    print(proc.stdout)
    assert "HelicopterPlant open loop" in proc.stdout
    assert "5000 steps" in proc.stdout


def test_gravity_pull_at_start_matches_the_model(plant_fmu):
    """From rest at θ = 0 with no voltage, θ̈(0) = −M·g·Lcm/(Jp + M·Lcm²) (docs/design.md §2): after one
    1 ms step θ ≈ ½·θ̈·h² (to first order)."""
    r = simulate_fmu(str(plant_fmu), start_time=0.0, stop_time=0.001, output_interval=0.001,
                     output=STATE)
    M, g, Lcm, Jp = 1.075, 9.81, 0.0071, 0.0215
    acc = -M * g * Lcm / (Jp + M * Lcm ** 2)
    assert math.isclose(float(r["theta"][-1]), 0.5 * acc * 1e-6, rel_tol=1e-2)
    assert math.isclose(float(r["dtheta"][-1]), acc * 1e-3, rel_tol=1e-2)
    assert float(r["psi"][-1]) == 0.0 and float(r["dpsi"][-1]) == 0.0
