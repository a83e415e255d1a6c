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
from fmpy import read_model_description, simulate_fmu

import orchestrator_cli
from conftest import _require_fmu, run_captured
from systems import all_components, discover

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


def _real_outputs(fmu: Path) -> list[str]:
    md = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def _initial(component) -> list:
    """The SSD's ParameterBindings of a component as libcosim_run initial values."""
    return [[component.name, k, v] for k, v in component.bindings.items()]


@pytest.mark.parametrize("component", [
    pytest.param(c, id=c.model_identifier,
                 marks=[pytest.mark.controller] if c.name == "controller" else [])
    for c in all_components()
])
def test_libcosim_loads_fmu(component):
    """CosimLocalSlave loads the FMU (non-null pointer), libcosim sees its variables, sets the
    SSD's bindings and steps it for ten steps; every output stays finite."""
    fmu = _require_fmu(component.model_identifier)
    outputs = _real_outputs(fmu)
    assert outputs, f"{fmu.name} has no Real outputs"
    result = run_libcosim({"step": 0.001, "stop_time": 0.01, "slaves": {component.name: str(fmu)},
                           "initial": _initial(component),
                           "observe": [[component.name, v] for v in outputs]})
    assert math.isclose(result["time"], 0.01, abs_tol=1e-12)
    assert len(result["values"]) == len(outputs)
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


COUPLED_STOP = 5.0
# libcosim's Jacobi equals ours up to its nanosecond clock (test_ssp_tools.py: ~1e-14 rad over
# 2 s for the helicopter); 1e-9 leaves room for the longer run and the other plants.
TOL_COUPLED = 1e-9


@pytest.fixture(scope="module")
def jacobi_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("libcosim_jacobi")


@pytest.mark.controller
@pytest.mark.parametrize("system", [pytest.param(s, id=s.name) for s in discover()])
def test_libcosim_coupled_system(system, orchestrator_bin, jacobi_dir):
    """Both FMUs of systems/<env>.ssd connected in libcosim as the SSD connects them, with its
    bindings (libcosim's master is Jacobi-type: the controller acts with one step of transport
    delay, docs/design.md §3). At t = 5 s every observed value equals our orchestrator's
    `--algorithm jacobi` run of the same SSD, and each position is inside its barrier kb."""
    plant, controller = system.component("plant"), system.component("controller")
    slaves = {c.name: str(_require_fmu(c.model_identifier)) for c in system.components}
    observe = [["plant", v] for v in _real_outputs(plant.fmu)] + \
        [["controller", v] for v in _real_outputs(controller.fmu)]
    result = run_libcosim({"step": system.step, "stop_time": COUPLED_STOP, "slaves": slaves,
                           "initial": _initial(plant) + _initial(controller),
                           "connections": [list(c) for c in system.connections],
                           "observe": observe})
    values = result["values"]
    assert math.isclose(result["time"], COUPLED_STOP, abs_tol=1e-9)
    assert all(np.isfinite(list(values.values()))), values

    ours = orchestrator_cli.run(orchestrator_bin, system.ssd, jacobi_dir / f"{system.name}.csv",
                                stop_time=COUPLED_STOP, step=system.step, algorithm="jacobi")
    deviations = {k: abs(v - float(ours[k][-1])) for k, v in values.items()}
    print(f"{system.name}: libcosim vs orchestrator jacobi at t = {COUPLED_STOP} s: "
          f"max deviation {max(deviations.values()):.3e} ({max(deviations, key=deviations.get)})")
    bad = {k: d for k, d in deviations.items() if not d <= TOL_COUPLED}
    assert bad == {}, bad

    md = read_model_description(str(controller.fmu))
    start = {v.name: v.start for v in md.modelVariables}
    positions = [v[len("controller."):-2] for v in values
                 if v.startswith("controller.") and v.endswith("_d")]
    assert positions, values
    for i, p in enumerate(positions, start=1):
        kb = float(start[f"kb[{i}]"])
        err = abs(values[f"plant.{p}"] - values[f"controller.{p}_d"])
        assert err < kb, f"{p}: |error| {err} ≥ kb {kb}"
