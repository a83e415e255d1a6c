"""An fmpy master loop for any `systems/<env>.ssd`: the Gauss–Seidel of docs/design.md §5, driven by
the SSD's connections and the FMUs' own model descriptions (no environment's names in the code).

Independent of our Rust orchestrator: only fmpy's `FMU2Slave`. `master_loop.py` is the same
algorithm written out for the helicopter; this one reads what to connect from the SSD:

    instantiate all, setupExperiment, set the SSD's ParameterBindings and any overrides
    (Instantiated state), enterInitializationMode, propagate, exitInitializationMode;
    for k = 0 … N−1, t_k = k·h (an integer count times h, never accumulated):
        propagate, record row k, doStep(t_k, h) on every component;
    at t_end: propagate once more (no doStep) and record row N.

"Propagate" visits the components in order, those without direct feedthrough first (the plant:
its outputs are valid before its inputs are set), and for each reads its outputs and sets the
inputs they are connected to. Columns are `time` and then every output of every component in
that order, `<component>.<variable>` in model-description order: the layout of the
orchestrator's CSV.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from master_loop import MasterError, _call, _Slave
from systems import System


class _Node:
    """A component of the loop: its slave, output buffer and outgoing connections."""

    def __init__(self, name: str, fmu: Path):
        self.slave = _Slave(fmu, name)
        outputs = [v for v in self.slave.md.modelVariables
                   if v.causality == "output" and v.type == "Real"]
        self.output_names = [v.name for v in outputs]
        self.vr_out = (ctypes.c_uint32 * len(outputs))(*[v.valueReference for v in outputs])
        self.out = (ctypes.c_double * len(outputs))()
        self.out_view = np.ctypeslib.as_array(self.out)
        self.feedthrough = any(u.dependencies is None or u.dependencies
                               for u in self.slave.md.outputs)
        self.links = []  # (destination node, destination vrs, indices into self.out, buffer)

    def connect(self, dest: "_Node", pairs):
        idx = [self.output_names.index(src) for src, _ in pairs]
        vrs = (ctypes.c_uint32 * len(pairs))(*dest.slave.vr([dst for _, dst in pairs]))
        self.links.append((dest, vrs, np.array(idx), (ctypes.c_double * len(pairs))()))


def _build(system: System) -> list[_Node]:
    nodes = {c.name: _Node(c.name, c.fmu) for c in system.components}
    grouped: dict = {}
    for src, src_var, dst, dst_var in system.connections:
        if src not in nodes or dst not in nodes:
            raise MasterError(f"{system.ssd.name}: connection {src}.{src_var} -> {dst}.{dst_var} "
                              f"names an unknown component")
        grouped.setdefault((src, dst), []).append((src_var, dst_var))
    for (src, dst), pairs in grouped.items():
        missing = [s for s, _ in pairs if s not in nodes[src].output_names]
        if missing:
            raise MasterError(f"{src} has no Real output(s) {missing}")
        nodes[src].connect(nodes[dst], pairs)
    # Stable: SSD order within each group, outputs-without-feedthrough first.
    return sorted(nodes.values(), key=lambda n: n.feedthrough)


def columns(system: System) -> list[str]:
    """The CSV columns `run(system)` returns, without running it."""
    nodes = _build(system)
    try:
        return ["time"] + [f"{n.slave.name}.{v}" for n in nodes for v in n.output_names]
    finally:
        for n in nodes:
            n.slave.close()


def run(system: System, stop_time: float | None = None, step: float | None = None,
        overrides: dict | None = None) -> dict:
    """Run the system; returns {column: numpy array} with rows k = 0 … N.

    `overrides` maps "component.variable" to a value set after the SSD's bindings (e.g.
    {"controller.learning": False}). Stop time and step default to the SSD's experiment.
    """
    h = float(system.step if step is None else step)
    stop = float(system.stop_time if stop_time is None else stop_time)
    n = int(round(stop / h))
    if n < 1 or not np.isclose(n * h, stop, rtol=0, atol=1e-9 * max(1.0, h)):
        raise MasterError(f"stop time {stop} is not a whole number of steps of {h}")
    values = {c.name: dict(c.bindings) for c in system.components}
    for key, value in (overrides or {}).items():
        comp, _, var = key.partition(".")
        if comp not in values or not var:
            raise MasterError(f"override {key!r}: expected COMPONENT.VARIABLE")
        values[comp][var] = value

    nodes = []
    try:
        nodes = _build(system)
        for node in nodes:
            s = node.slave
            _call(s, "fmi2Instantiate", 0.0, s.fmu.instantiate)
            s.instantiated = True
            _call(s, "fmi2SetupExperiment", 0.0, s.fmu.setupExperiment, None, 0.0)
        for node in nodes:
            for name, value in values[node.slave.name].items():
                _call(node.slave, f"setting {name} = {value!r}", 0.0, node.slave.set, name, value)

        def propagate():
            for node in nodes:
                f = node.slave.fmu
                f.fmi2GetReal(f.component, node.vr_out, len(node.vr_out), node.out)
                for dest, vrs, idx, buf in node.links:
                    np.ctypeslib.as_array(buf)[:] = node.out_view[idx]
                    d = dest.slave.fmu
                    d.fmi2SetReal(d.component, vrs, len(vrs), buf)

        for node in nodes:
            _call(node.slave, "fmi2EnterInitializationMode", 0.0,
                  node.slave.fmu.enterInitializationMode)
        _call(nodes[0].slave, "initial propagation", 0.0, propagate)
        for node in nodes:
            _call(node.slave, "fmi2ExitInitializationMode", 0.0,
                  node.slave.fmu.exitInitializationMode)

        names = ["time"] + [f"{nd.slave.name}.{v}" for nd in nodes for v in nd.output_names]
        data = np.empty((n + 1, len(names)))
        spans, j = [], 1
        for node in nodes:
            spans.append((node.out_view, j, j + len(node.output_names)))
            j += len(node.output_names)

        def record(k: int, t: float):
            row = data[k]
            row[0] = t
            for view, a, b in spans:
                row[a:b] = view

        steppers = [(nd.slave, nd.slave.fmu.fmi2DoStep, nd.slave.fmu.component) for nd in nodes]
        k, t = 0, 0.0
        try:
            for k in range(n):
                t = k * h
                propagate()
                record(k, t)
                for slave, do_step, comp in steppers:
                    do_step(comp, t, h, 1)
        except Exception as e:  # fmpy raises FMICallException on fmi2Error/fmi2Fatal/fmi2Discard
            raise MasterError(f"step k = {k} at t = {t!r}: {e} (rows 0 … {k - 1} recorded)") from e
        propagate()
        record(n, n * h)
    finally:
        for node in nodes:
            node.slave.close()
    return {name: data[:, j].copy() for j, name in enumerate(names)}


def positions(result: dict, controller: str = "controller") -> list[str]:
    """The positions a result tracks: every `<controller>.<pos>_d` output whose plant state
    `plant.<pos>` is recorded too (docs/design.md §11: the controller outputs `<pos>_d`)."""
    prefix = f"{controller}."
    return [c[len(prefix):-2] for c in result
            if c.startswith(prefix) and c.endswith("_d") and f"plant.{c[len(prefix):-2]}" in result]


def rms_tracking_error(result: dict, position: str, controller: str = "controller") -> float:
    """RMS of plant.<pos> − <controller>.<pos>_d over the rows k = 0 … N−1 (docs/design.md §6)."""
    e = result[f"plant.{position}"][:-1] - result[f"{controller}.{position}_d"][:-1]
    return float(np.sqrt(np.mean(np.square(e))))
