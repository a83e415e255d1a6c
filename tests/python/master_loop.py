"""An fmpy master loop that couples HelicopterPlant and LearningController exactly as docs/design.md §5.

Independent of our Rust orchestrator: it uses only fmpy's `FMU2Slave`. Fixed-step Gauss–Seidel:

    instantiate both, setupExperiment, set parameters (Instantiated state),
    enterInitializationMode, plant outputs -> controller inputs, controller outputs -> plant
    inputs, exitInitializationMode;
    for k = 0 … N−1, t_k = k·h (an integer count times h, never accumulated):
        read plant outputs at t_k, set controller inputs, read controller outputs (valid at t_k by
        direct feedthrough), set plant inputs, record row k, doStep(t_k, h) on both;
    at t_end: propagate once more (no doStep) and record row N.

CLI:
    python tests/python/master_loop.py --plant P.fmu --controller C.fmu --stop-time 25 \
        --step 0.001 --learning on|off --out file.csv

writes CSV `time,plant.theta,…,controller.psi_d` (COLUMNS) with repr() floats. As a module,
`run(...)` returns the result as a dict of column name -> numpy array.
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

PLANT_OUTPUTS = ["theta", "psi", "dtheta", "dpsi"]
CONTROLLER_STATE_INPUTS = ["theta", "psi", "dtheta", "dpsi"]  # connected 1:1 to PLANT_OUTPUTS
CONTROLLER_OUTPUTS = ["Vp", "Vy", "fhat_theta", "fhat_psi", "J_hat", "phi", "residual_norm",
                      "theta_d", "psi_d"]  # Vp, Vy first: they go to the plant
PLANT_INPUTS = ["Vp", "Vy"]
COLUMNS = (["time"] + [f"plant.{n}" for n in PLANT_OUTPUTS]
           + [f"controller.{n}" for n in CONTROLLER_OUTPUTS])

# The original notebook's scenario (docs/design.md §3, §8).
ORIGINAL_MISMATCH = {"mismatch.M": 1.2, "mismatch.Jy": 0.2, "mismatch.Jp": 0.1,
                     "mismatch.Kpy": 1.35, "mismatch.Kyy": 0.4}
SEED42_NETWORK = "seed42_network.json"  # shipped in the controller FMU's resources/


class MasterError(RuntimeError):
    pass


class _Slave:
    """One FMU instance with its value references by name."""

    def __init__(self, path: Path, name: str):
        self.name = name
        self.md = read_model_description(str(path), validate=True)
        if self.md.coSimulation is None:
            raise MasterError(f"{name}: {path} is not a co-simulation FMU")
        self.dir = extract(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.instantiated = False

    def vr(self, names):
        missing = [n for n in names if n not in self.vars]
        if missing:
            raise MasterError(f"{self.name} has no variable(s) {missing}")
        return [self.vars[n].valueReference for n in names]

    def set(self, name: str, value):
        """Set one variable by name, dispatching on its declared type."""
        (vr,) = self.vr([name])
        kind = self.vars[name].type
        if kind == "Real":
            self.fmu.setReal([vr], [float(value)])
        elif kind in ("Integer", "Enumeration"):
            self.fmu.setInteger([vr], [int(value)])
        elif kind == "Boolean":
            if isinstance(value, str):
                value = value.lower() in ("1", "true", "on", "yes")
            self.fmu.setBoolean([vr], [bool(value)])
        elif kind == "String":
            self.fmu.setString([vr], [str(value)])
        else:
            raise MasterError(f"{self.name}.{name}: cannot set a variable of type {kind}")

    def close(self):
        try:
            if self.instantiated:
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
                self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


def _call(slave: _Slave, what: str, t: float, fn, *args):
    try:
        return fn(*args)
    except Exception as e:  # fmpy raises FMICallException on fmi2Error/fmi2Fatal/fmi2Discard
        raise MasterError(f"{slave.name}: {what} failed at t = {t!r}: {e}") from e


def run(plant: str | Path, controller: str | Path, stop_time: float = 25.0, step: float = 0.001,
        learning: bool = True, network_file: str | None = SEED42_NETWORK,
        mismatch: dict | None = None, controller_parameters: dict | None = None,
        plant_parameters: dict | None = None, start_time: float = 0.0) -> dict:
    """Run the coupled system; returns {column: numpy array} with rows k = 0 … N.

    `mismatch` defaults to the original scenario (ORIGINAL_MISMATCH); pass {} for none.
    `controller_parameters` / `plant_parameters` are further {variable: value} overrides set in
    the Instantiated state.
    """
    h = float(step)
    n = int(round((stop_time - start_time) / h))
    if n < 1 or not np.isclose(n * h, stop_time - start_time, rtol=0, atol=1e-9 * max(1.0, h)):
        raise MasterError(f"stop time {stop_time} is not a whole number of steps of {h}")
    ctrl_params = {"learning": bool(learning)}
    if network_file is not None:
        ctrl_params["network_file"] = network_file
    ctrl_params.update(ORIGINAL_MISMATCH if mismatch is None else mismatch)
    ctrl_params.update(controller_parameters or {})

    p = _Slave(Path(plant), "plant")
    c = None
    try:
        c = _Slave(Path(controller), "controller")
        for s in (p, c):
            _call(s, "fmi2Instantiate", start_time, s.fmu.instantiate)
            s.instantiated = True
            _call(s, "fmi2SetupExperiment", start_time, s.fmu.setupExperiment, None, start_time)
        for name, value in (plant_parameters or {}).items():
            _call(p, f"setting {name} = {value!r}", start_time, p.set, name, value)
        for name, value in ctrl_params.items():
            _call(c, f"setting {name} = {value!r}", start_time, c.set, name, value)

        # Preallocated ctypes buffers: the plant's outputs buffer is passed straight to the
        # controller's SetReal, the controller's first two outputs straight to the plant.
        u32 = ctypes.c_uint32
        vr_p_out = (u32 * 4)(*p.vr(PLANT_OUTPUTS))
        vr_c_in = (u32 * 4)(*c.vr(CONTROLLER_STATE_INPUTS))
        vr_c_out = (u32 * len(CONTROLLER_OUTPUTS))(*c.vr(CONTROLLER_OUTPUTS))
        vr_p_in = (u32 * 2)(*p.vr(PLANT_INPUTS))
        x = (ctypes.c_double * 4)()
        y = (ctypes.c_double * len(CONTROLLER_OUTPUTS))()
        x_view = np.ctypeslib.as_array(x)
        y_view = np.ctypeslib.as_array(y)
        pf, cf = p.fmu, c.fmu
        pc, cc = pf.component, cf.component
        ny = len(CONTROLLER_OUTPUTS)

        def propagate(t: float):
            _call(p, "fmi2GetReal(outputs)", t, pf.fmi2GetReal, pc, vr_p_out, 4, x)
            _call(c, "fmi2SetReal(state inputs)", t, cf.fmi2SetReal, cc, vr_c_in, 4, x)
            _call(c, "fmi2GetReal(outputs)", t, cf.fmi2GetReal, cc, vr_c_out, ny, y)
            _call(p, "fmi2SetReal(voltages)", t, pf.fmi2SetReal, pc, vr_p_in, 2, y)

        for s in (p, c):
            _call(s, "fmi2EnterInitializationMode", start_time, s.fmu.enterInitializationMode)
        propagate(start_time)
        for s in (p, c):
            _call(s, "fmi2ExitInitializationMode", start_time, s.fmu.exitInitializationMode)

        data = np.empty((n + 1, len(COLUMNS)))
        p_do, c_do = pf.fmi2DoStep, cf.fmi2DoStep
        get_p, set_c, get_c, set_p = pf.fmi2GetReal, cf.fmi2SetReal, cf.fmi2GetReal, pf.fmi2SetReal
        k, t, stage = 0, start_time, 0
        try:
            for k in range(n):
                t = start_time + k * h
                stage = 0
                get_p(pc, vr_p_out, 4, x)
                stage = 1
                set_c(cc, vr_c_in, 4, x)
                stage = 2
                get_c(cc, vr_c_out, ny, y)
                stage = 3
                set_p(pc, vr_p_in, 2, y)
                row = data[k]
                row[0] = t
                row[1:5] = x_view
                row[5:] = y_view
                stage = 4
                p_do(pc, t, h, 1)
                stage = 5
                c_do(cc, t, h, 1)
        except Exception as e:
            who = ["plant", "controller", "controller", "plant", "plant", "controller"][stage]
            raise MasterError(f"{who}: step k = {k} at t = {t!r}: {e} (rows 0 … {k - 1} were "
                              f"recorded)") from e
        t_end = start_time + n * h
        propagate(t_end)
        data[n, 0] = t_end
        data[n, 1:5] = x_view
        data[n, 5:] = y_view
    finally:
        p.close()
        if c is not None:
            c.close()
    return {name: data[:, j].copy() for j, name in enumerate(COLUMNS)}


def write_csv(result: dict, path: str | Path) -> None:
    cols = [result[name] for name in COLUMNS]
    with open(path, "w", newline="") as f:
        f.write(",".join(COLUMNS) + "\n")
        for row in zip(*(c.tolist() for c in cols)):
            f.write(",".join(map(repr, row)) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plant", required=True, help="HelicopterPlant.fmu")
    ap.add_argument("--controller", required=True, help="LearningController.fmu")
    ap.add_argument("--stop-time", type=float, default=25.0)
    ap.add_argument("--step", type=float, default=0.001)
    ap.add_argument("--learning", choices=["on", "off"], default="on")
    ap.add_argument("--network-file", default=SEED42_NETWORK,
                    help="controller network_file (default: the shipped seed-42 network)")
    ap.add_argument("--set", action="append", default=[], metavar="COMPONENT.VAR=VALUE",
                    help="extra parameter override, e.g. controller.mismatch.M=1.0 or plant.M=1.1")
    ap.add_argument("--out", required=True, help="CSV file to write")
    args = ap.parse_args(argv)

    overrides = {"plant": {}, "controller": {}}
    for item in args.set:
        key, _, value = item.partition("=")
        comp, _, var = key.partition(".")
        if comp not in overrides or not var or not value:
            ap.error(f"--set {item!r}: expected plant.VAR=VALUE or controller.VAR=VALUE")
        try:
            value = float(value)
        except ValueError:
            pass
        overrides[comp][var] = value
    try:
        result = run(args.plant, args.controller, stop_time=args.stop_time, step=args.step,
                     learning=args.learning == "on", network_file=args.network_file,
                     controller_parameters=overrides["controller"],
                     plant_parameters=overrides["plant"])
    except MasterError as e:
        print(f"master_loop: {e}", file=sys.stderr)
        return 1
    write_csv(result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
