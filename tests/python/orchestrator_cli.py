"""Run our orchestrator's CLI (`target/release/orchestrator run …`) and read its CSV exactly."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO_ROOT, run_captured


def read_csv(path: str | Path) -> dict:
    """A results CSV as {column: numpy array}. Python's float() parses the round-trip decimal
    strings back to the very doubles that were written."""
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = next(rows)
        data = np.array([[float(x) for x in row] for row in rows])
    return {name: data[:, j] for j, name in enumerate(header)}


def run(binary: Path, system: str | Path, out: str | Path, *, stop_time: float, step: float,
        algorithm: str | None = None, params: dict | None = None) -> dict:
    """`orchestrator run SYSTEM --stop-time S --step-size H [--algorithm A] [-p K=V]… -o OUT`;
    returns the CSV as {column: array}. A non-zero exit fails the test with the tool's output."""
    cmd = [binary, "run", system, "--stop-time", repr(float(stop_time)),
           "--step-size", repr(float(step)), "-o", out]
    if algorithm is not None:
        cmd += ["--algorithm", algorithm]
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        elif isinstance(value, float):
            value = repr(value)
        cmd += ["-p", f"{key}={value}"]
    proc = run_captured(cmd, timeout=600, cwd=REPO_ROOT)
    if proc.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))} exited with {proc.returncode}:\n"
                    f"{proc.stdout}\n{proc.stderr}", pytrace=False)
    return read_csv(out)
