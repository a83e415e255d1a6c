"""libcosim (Open Simulation Platform, via libcosimpy) as a second, independent C++ master.

Each run happens in a subprocess (`libcosim_run.py`) so that what libcosim and its FMI Library
print on file descriptors 1 and 2 is captured; any `[FMI Library: FMI2XML]` line is a failure
(libcosim logs model-description errors there and carries on).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import run_captured

HERE = Path(__file__).resolve().parent
STATE = ["theta", "psi", "dtheta", "dpsi"]
VOLTAGES = {"Vp": 2.5, "Vy": -1.5}


def run_libcosim(spec: dict) -> dict:
    proc = run_captured([sys.executable, HERE / "libcosim_run.py", json.dumps(spec)], timeout=600)
    out = proc.stdout + proc.stderr
    print(out)
    fmi2xml = [line for line in out.splitlines() if "[FMI Library: FMI2XML]" in line]
    assert fmi2xml == [], "libcosim's FMI Library complained about modelDescription.xml:\n" + \
        "\n".join(fmi2xml)
    assert proc.returncode == 0, f"libcosim run failed (exit {proc.returncode}):\n{out}"
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    assert lines, f"libcosim run printed no result:\n{out}"
    return json.loads(lines[-1])


@pytest.mark.parametrize("fixture", [
    "plant_fmu",
    pytest.param("controller_fmu", marks=pytest.mark.controller),
])
def test_libcosim_loads_fmu(request, fixture):
    """CosimLocalSlave loads the FMU (non-null pointer) and libcosim sees its variables and can
    step it for a few steps."""
    fmu = request.getfixturevalue(fixture)
    name = "plant" if fixture == "plant_fmu" else "controller"
    initial = [] if name == "plant" else [["controller", "network_file", "seed42_network.json"]]
    observe = [["plant", v] for v in STATE] if name == "plant" else \
        [["controller", "Vp"], ["controller", "Vy"]]
    result = run_libcosim({"step": 0.001, "stop_time": 0.01, "slaves": {name: str(fmu)},
                           "initial": initial, "observe": observe})
    assert math.isclose(result["time"], 0.01, abs_tol=1e-12)
    for key, value in result["values"].items():
        assert math.isfinite(value), f"{key} = {value}"


def test_libcosim_plant_matches_fmpy(plant_fmu):
    """The plant alone under libcosim with constant voltages for 1 s equals fmpy's run."""
    libcosim = run_libcosim({
        "step": 0.001, "stop_time": 1.0, "slaves": {"plant": str(plant_fmu)},
        "initial": [["plant", k, v] for k, v in VOLTAGES.items()],
        "observe": [["plant", v] for v in STATE],
    })
    assert math.isclose(libcosim["time"], 1.0, abs_tol=1e-12)
    ref = simulate_fmu(str(plant_fmu), start_time=0.0, stop_time=1.0, output_interval=0.001,
                       start_values=dict(VOLTAGES), output=STATE)
    assert math.isclose(ref["time"][-1], 1.0, abs_tol=1e-12)
    deviations = {v: abs(libcosim["values"][f"plant.{v}"] - float(ref[v][-1])) for v in STATE}
    print("libcosim vs fmpy at t = 1 s:", {v: libcosim["values"][f"plant.{v}"] for v in STATE},
          "max deviation", max(deviations.values()))
    # The voltages really reached the plant: with Vp = Vy = 0 it would only fall under gravity.
    zero = simulate_fmu(str(plant_fmu), start_time=0.0, stop_time=1.0, output_interval=0.001,
                        output=STATE)
    assert abs(float(zero["psi"][-1]) - float(ref["psi"][-1])) > 1e-3
    for v in STATE:
        assert deviations[v] <= 1e-9, f"{v}: libcosim {libcosim['values'][f'plant.{v}']!r} " \
                                       f"vs fmpy {float(ref[v][-1])!r}"


@pytest.mark.controller
def test_libcosim_coupled_plant_and_controller(plant_fmu, controller_fmu):
    """Both FMUs connected in libcosim (a Jacobi-type master: the controller acts as a
    sampled-data controller with one step of transport delay, docs/design.md §3): the run completes and
    gives finite, bounded outputs that stay near the reference trajectory."""
    connections = [["plant", v, "controller", v] for v in STATE] + \
        [["controller", v, "plant", v] for v in ("Vp", "Vy")]
    initial = [["controller", "network_file", "seed42_network.json"]]
    observe = [["plant", v] for v in STATE] + \
        [["controller", v] for v in ("Vp", "Vy", "theta_d", "psi_d")]
    result = run_libcosim({"step": 0.001, "stop_time": 5.0,
                           "slaves": {"plant": str(plant_fmu), "controller": str(controller_fmu)},
                           "initial": initial, "connections": connections, "observe": observe})
    values = result["values"]
    assert math.isclose(result["time"], 5.0, abs_tol=1e-9)
    assert all(np.isfinite(list(values.values()))), values
    assert abs(values["controller.Vp"]) <= 50 and abs(values["controller.Vy"]) <= 50
    # Tracking stays within the barrier bounds kb = [0.5, 1.6] rad.
    assert abs(values["plant.theta"] - values["controller.theta_d"]) < 0.5, values
    assert abs(values["plant.psi"] - values["controller.psi_d"]) < 1.6, values
