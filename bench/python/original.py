#!/usr/bin/env python3
"""Time the original notebook's closed loop (docs/design.md §10 B1 (c)).

Uses the replica in environments/tests/data/generate_scipy_vectors.py: the notebook's controller
functions and c4dynamics 2.6.0's helicopter model code verbatim, integrated with scipy's
solve_ivp(RK45) per 1 ms step, which reproduces the reference runs bit for bit. Prints one JSON
line: {"wall_s": ..., "steps": ..., "us_per_step": ...}.

    python bench/python/original.py [--stop-time 25]
"""
import argparse
import importlib.util
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=25.0)
    args = ap.parse_args()
    path = ROOT / "environments/tests/data/generate_scipy_vectors.py"
    spec = importlib.util.spec_from_file_location("original", path)
    original = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(original)
    start = time.perf_counter()
    rows, _ = original.run_controller(dt=0.001, T=args.stop_time, learning=True)
    wall = time.perf_counter() - start
    print(json.dumps({"wall_s": wall, "steps": len(rows), "us_per_step": wall * 1e6 / len(rows)}))


if __name__ == "__main__":
    main()
