"""The original Python the benchmark times (docs/design.md §10 B1 (c)) is really the original.

`bench/python/notebook.py` runs the notebook's loop on the real c4dynamics 2.6.0 environment;
`bench/python/original.py` runs the replica (environments/tests/data/generate_scipy_vectors.py),
which copies c4dynamics' helicopter model so the test vectors need no c4dynamics. These tests
pin both claims: the copied model terms equal c4dynamics' bit for bit, and the notebook loop on
c4dynamics reproduces the reference run.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np

from conftest import REPO_ROOT

from c4dynamics.envs.environments import helicopter


def _replica():
    path = REPO_ROOT / "environments/tests/data/generate_scipy_vectors.py"
    spec = importlib.util.spec_from_file_location("replica", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_replica_model_equals_c4dynamics_bit_for_bit():
    replica = _replica()
    c4d_env = helicopter()
    rng = np.random.default_rng(5)
    for _ in range(500):
        x = rng.uniform(-1, 1, size=4) * np.array([np.pi, np.pi, 6.0, 6.0])
        u = rng.uniform(-50, 50, size=2)
        t = float(rng.uniform(0, 100))
        kw = dict(mass=1.075 * 1.2, jy=0.0237 * 0.2, jp=0.0215 * 0.1)
        assert np.array_equal(replica.env.dynamics(t, x, u), c4d_env.dynamics(t, x, u))
        assert np.array_equal(replica.env.F(x, **kw), c4d_env.F(x, **kw))
        assert np.array_equal(replica.env.G(x, **kw, kpy=0.0021 * 1.35, kyy=0.0014 * 0.4),
                              c4d_env.G(x, **kw, kpy=0.0021 * 1.35, kyy=0.0014 * 0.4))
        for a, b in zip(replica.env.reference(t), c4d_env.reference(t)):
            assert np.array_equal(a, b)


def test_notebook_on_c4dynamics_reproduces_the_reference_run():
    out = subprocess.run(
        [sys.executable, str(REPO_ROOT / "bench/python/notebook.py"), "--stop-time", "0.5",
         "--check"],
        capture_output=True, text=True, check=False,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["steps"] == 500
    assert result["c4dynamics"] == "2.6.0"
    assert result["max_abs_diff_to_reference"] == 0.0
