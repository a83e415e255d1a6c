"""target/ssp/helicopter.ssp in two other SSP tools, fmpy's `simulate_ssp` and libcosim's
`CosimExecution.from_ssp_file`, against our orchestrator (2 s at h = 1 ms).

Notation: x_k = plant state at t_k = k·h; u_k = the controller's voltages computed from the state
it is given at t_k (its reference at t_k). The plant integrates [t_k, t_{k+1}] with whatever
voltages it holds. How each master orders one step:

- orchestrator, Gauss–Seidel (default, docs/design.md §5): plant outputs → controller inputs, controller
  outputs (direct feedthrough) → plant inputs, then doStep(t_k, h) on both: the plant integrates
  [t_k, t_{k+1}] with u_k = C(x_k). Row k: x_k and u_k.
- orchestrator, `--algorithm jacobi`: connected values propagated once in initialization mode
  (the plant gets u_0); per step every connected output is read before any input is set, so the
  plant integrates [t_k, t_{k+1}] with u_{k−1} (u_0 for k = 0): a one-step transport delay of the
  voltages. Row k: x_k and the voltages just read, u_{k−1} (row 0: u_0) — the ones applied over
  [t_k, t_{k+1}]. Clock t_k = k·h, step h.
- libcosim (fixed-step algorithm): also propagates during initialization; per step it steps every
  FMU, then transfers outputs to inputs: the same Jacobi ordering as ours. Its time-series sample
  of step k (k ≥ 1) holds x_k and the controller's held u_{k−1}: it lines up with our Jacobi row k.
  Its clock is integer nanoseconds: t_k = (k·10⁶)/10⁹ and h_k = t_{k+1} − t_k (libcosim's
  `to_double_time_point` / `to_double_duration`), which differ from k·h and h by an ulp; the
  reference and the integration step then differ by ~1e-16, worth ~1e-14 rad over 2 s.
- fmpy `simulate_ssp` (fmpy/ssp/simulation.py): every connector starts at 0.0 and nothing is
  propagated in initialization; per step each component in SSD order sets its inputs from the
  connectors, does doStep(τ, h) and reads its outputs, then all connections are copied and a row
  appended: Jacobi again, but the plant integrates [t_0, t_1] with V = 0 instead of u_0 (the
  controller's first input is 0 too, which equals x_0 = 0 here). Row k is labelled τ_k ≈ t_k but
  holds the values *after* step k: x_{k+1} and u_k. τ is accumulated (τ += h), so
  `while τ < 2.0` takes 2001 steps (τ_2000 = 1.99999999999989) and the last row holds x at
  2.001 s. It ignores ParameterBindings (the FMU defaults apply: mismatch factors 1 and the random
  seed-42 network), takes Reals through `parameter_set`, and raises `Unsupported type: String`
  for the `network_file` binding, so its controller always has the random network.

To compare one difference at a time, `jacobi_loop.py` reproduces these Jacobi orderings on fmpy's
FMU2Slave with the two details switchable (first-step voltages propagated/zero; clock integer/
accumulated/libcosim): each tool's run must equal its replica bit for bit, the orchestrator's
Jacobi must equal the (propagated, integer) one, and what is left is quantified.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

import jacobi_loop
import orchestrator_cli
from conftest import run_captured

pytestmark = pytest.mark.controller

HERE = Path(__file__).resolve().parent
STOP, H = 2.0, 0.001
N = round(STOP / H)  # 2000 communication steps
STATE = ["theta", "psi", "dtheta", "dpsi"]
VOLTAGES = ["Vp", "Vy"]

# Where two masters make the same calls in the same order with the same (t, h), the results are
# bit-identical (0 measured everywhere below); 1e-12 rad leaves room for
# an ulp of libm difference only. The controller's gains amplify any state difference into the
# voltages (libcosim's 1e-14 rad clock residual shows up as 7e-13 V), hence 1e-9 V for them.
TOL_SAME = 1e-12
TOL_VOLTAGE = 1e-9


def _state(data: dict, prefix: str = "plant.") -> np.ndarray:
    return np.column_stack([data[prefix + v] for v in STATE])


def _volts(data: dict, prefix: str = "controller.") -> np.ndarray:
    return np.column_stack([data[prefix + v] for v in VOLTAGES])


def _maxabs(a, b) -> np.ndarray:
    """Per-column max |a − b|."""
    return np.max(np.abs(np.asarray(a) - np.asarray(b)), axis=0)


@pytest.fixture(scope="module")
def bindings(ssp_file) -> dict:
    """The controller's inline ParameterBinding as fmpy itself parses it: {name: (type, value)}."""
    ssd = read_ssd(str(ssp_file))
    (controller,) = [e for e in ssd.system.elements if e.name == "controller"]
    found = {p.name: (p.type, p.value)
             for b in controller.parameterBindings for ps in b.parameterValues
             for p in ps.parameters}
    assert found == {"network_file": ("String", "seed42_network.json"),
                     "mismatch.M": ("Real", "1.2"), "mismatch.Jy": ("Real", "0.2"),
                     "mismatch.Jp": ("Real", "0.1"), "mismatch.Kpy": ("Real", "1.35"),
                     "mismatch.Kyy": ("Real", "0.4")}, found
    return found


@pytest.fixture(scope="module")
def bound_reals(bindings) -> dict:
    """The Real bindings (the mismatch factors): what fmpy's parameter_set can apply."""
    return {name: float(value) for name, (kind, value) in bindings.items() if kind == "Real"}


def _parameter_set(values: dict, component: str = "controller") -> ParameterSet:
    return ParameterSet(parameters=[Parameter(name=f"{component}.{k}", type="Real", value=v)
                                    for k, v in values.items()])


@pytest.fixture(scope="module")
def fmpy_run(ssp_file, bound_reals) -> np.ndarray:
    """fmpy simulate_ssp of the .ssp with the mismatch factors passed as parameter_set."""
    return simulate_ssp(str(ssp_file), stop_time=STOP, step_size=H,
                        parameter_set=_parameter_set(bound_reals))


@pytest.fixture(scope="module")
def fmpy_plain(ssp_file) -> np.ndarray:
    """fmpy simulate_ssp of the .ssp as is (no parameter_set)."""
    return simulate_ssp(str(ssp_file), stop_time=STOP, step_size=H)


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("ssp_tools")


def _orchestrator(binary, ssp, runs_dir, name, **kwargs) -> dict:
    return orchestrator_cli.run(binary, ssp, runs_dir / f"{name}.csv", **kwargs)


@pytest.fixture(scope="module")
def orch_jacobi_bound(orchestrator_bin, ssp_file, runs_dir) -> dict:
    """Our Jacobi run of the .ssp with its bindings (seed-42 network file, original mismatch)."""
    return _orchestrator(orchestrator_bin, ssp_file, runs_dir, "jacobi_bound", stop_time=STOP,
                         step=H, algorithm="jacobi")


@pytest.fixture(scope="module")
def orch_jacobi_as_fmpy(orchestrator_bin, ssp_file, runs_dir, bound_reals) -> dict:
    """Our Jacobi run with the parameters fmpy applies: the mismatch Reals (given with -p, as
    fmpy gets them through parameter_set) and no network file (an empty `network_file` makes the
    controller build its default random seed-42 network, which is what fmpy's controller uses)."""
    params = {f"controller.{k}": v for k, v in bound_reals.items()}
    params["controller.network_file"] = ""
    return _orchestrator(orchestrator_bin, ssp_file, runs_dir, "jacobi_as_fmpy", stop_time=STOP,
                         step=H, algorithm="jacobi", params=params)


# ---------------------------------------------------------------------------------------------
# fmpy simulate_ssp


def test_fmpy_simulate_ssp_ignores_bindings_and_cannot_set_strings(
        ssp_file, fmpy_plain, bindings, plant_fmu, controller_fmu, tmp_path, monkeypatch):
    """Which parameters fmpy really applies: without parameter_set its run equals (bit for bit)
    a replica of its ordering with the FMUs' defaults (mismatch factors 1, no network_file), so
    the SSD's ParameterBindings are ignored; and the String binding cannot be passed at all."""
    plain = fmpy_plain
    X, V, U = jacobi_loop.run(plant_fmu, controller_fmu, len(plain), H, {}, start="zero",
                              clock="accumulate")
    dx, du = _maxabs(_state(plain), X[1:]), _maxabs(_volts(plain), U)
    print(f"fmpy without parameter_set vs replica (defaults): states {dx}, voltages {du}")
    assert np.all(dx <= TOL_SAME) and np.all(du <= TOL_VOLTAGE)

    # The network_file binding: fmpy's set_value knows Real, Integer, Enumeration and Boolean.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # fmpy's extract() dirs, left behind
    kind, value = bindings["network_file"]
    with pytest.raises(Exception, match="Unsupported type: String"):
        simulate_ssp(str(ssp_file), stop_time=0.01, step_size=H, parameter_set=ParameterSet(
            parameters=[Parameter(name="controller.network_file", type=kind, value=value)]))


def test_fmpy_simulate_ssp_rows_and_ordering(fmpy_run, plant_fmu, controller_fmu, bound_reals):
    """What fmpy's row k holds, checked against a replica of its ordering (connectors start at
    0, Jacobi, accumulated clock) that must agree bit for bit."""
    rows = fmpy_run
    # τ accumulated: 2000·0.001 falls short of 2.0, so one step more than N.
    assert len(rows) == N + 1
    assert rows["time"][-1] < STOP
    assert np.allclose(rows["time"], np.arange(N + 1) * H, rtol=0, atol=1e-12)
    X, V, U = jacobi_loop.run(plant_fmu, controller_fmu, len(rows), H, bound_reals, start="zero",
                              clock="accumulate")
    assert np.all(V[0] == 0.0)
    # Row k: the plant state after step k (x_{k+1}), in the plant's outputs and, copied by the
    # connections, in the controller's inputs; the voltages u_k of the controller's step k, in
    # its outputs and (copied) in the plant's inputs.
    dx = _maxabs(_state(rows), X[1:])
    dxc = _maxabs(_state(rows, "controller."), X[1:])
    du = _maxabs(_volts(rows), U)
    dup = _maxabs(_volts(rows, "plant."), U)
    print(f"fmpy simulate_ssp vs its replica: states {dx}, voltages {du}")
    assert np.all(dx <= TOL_SAME) and np.all(dxc <= TOL_SAME)
    assert np.all(du <= TOL_VOLTAGE) and np.all(dup <= TOL_VOLTAGE)


def test_fmpy_simulate_ssp_vs_orchestrator_jacobi(fmpy_run, orch_jacobi_as_fmpy, plant_fmu,
                                                   controller_fmu, bound_reals):
    """fmpy's run against our Jacobi run with the same effective parameters. The orderings are
    identical but for the first step, where fmpy's plant gets V = 0 and ours gets u_0; that
    difference is isolated, predicted and bounded here."""
    ours, rows = orch_jacobi_as_fmpy, fmpy_run
    params = dict(bound_reals, network_file="")
    assert len(ours["time"]) == N + 1
    assert np.array_equal(ours["time"], np.arange(N + 1) * H)

    # 1. Our Jacobi is exactly the (propagated, integer-clock) ordering: row k = x_k and the
    #    voltages applied over [t_k, t_{k+1}] (and after the last step, the held u_{N−1}).
    X, V, U = jacobi_loop.run(plant_fmu, controller_fmu, N, H, params, start="propagated",
                              clock="integer")
    d_ours = _maxabs(_state(ours), X)
    d_ours_v = _maxabs(_volts(ours)[:-1], V)
    print(f"orchestrator jacobi vs (propagated, integer) replica: states {d_ours}, "
          f"voltages {d_ours_v}")
    assert np.all(d_ours <= TOL_SAME) and np.all(d_ours_v <= TOL_VOLTAGE)
    assert np.all(np.abs(_volts(ours)[-1] - U[-1]) <= TOL_VOLTAGE)

    # 2. fmpy's clock (τ accumulated) against k·h, with fmpy's zero start: a 1-ulp-scale drift of
    #    the reference time, ~1e-14 rad. So apart from the first-step voltages the two orderings
    #    agree to the floor.
    Xz, Vz, Uz = jacobi_loop.run(plant_fmu, controller_fmu, N, H, params, start="zero",
                                 clock="integer")
    d_clock = _maxabs(_state(rows)[:N], Xz[1:])
    d_clock_v = _maxabs(_volts(rows)[:N], Uz)
    print(f"fmpy vs (zero, integer) replica, i.e. the clock alone: states {d_clock}, "
          f"voltages {d_clock_v}")
    assert np.all(d_clock <= TOL_SAME) and np.all(d_clock_v <= TOL_VOLTAGE)

    # 3. The same effective parameters: both controllers compute u_0 from x = 0 at t = 0 (fmpy's
    #    row 0 voltages, our row 0); it depends on the mismatch factors, and the whole run on the
    #    network, so step 1 and 2 above would not hold with other parameters either.
    u0_fmpy, u0_ours = _volts(rows)[0], _volts(ours)[0]
    assert np.all(np.abs(u0_fmpy - u0_ours) <= TOL_VOLTAGE), (u0_fmpy, u0_ours)

    # 4. The first step: our plant integrated [0, h] with u_0, fmpy's with 0. At x = 0 the input
    #    enters as G(0)·V with G = [[Kpp, Kpy]/β1, [Kyp, Kyy]/γ1], β1 = Jp + M·Lcm²,
    #    γ1 = Jy + M·Lcm² (environments/src/helicopter.rs), so after one step the rates
    #    differ by h·G(0)·u_0, to within the friction acting during that step (Dy/γ1·h/2 ≈ 0.5 %
    #    on the yaw rate).
    md = read_model_description(str(plant_fmu))
    p = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    beta1 = p["Jp"] + p["M"] * p["Lcm"] ** 2
    gamma1 = p["Jy"] + p["M"] * p["Lcm"] ** 2
    predicted = H * np.array([(p["Kpp"] * u0_ours[0] + p["Kpy"] * u0_ours[1]) / beta1,
                              (p["Kyp"] * u0_ours[0] + p["Kyy"] * u0_ours[1]) / gamma1])
    jump = _state(ours)[1, 2:] - _state(rows)[0, 2:]  # our x_1 − fmpy's x_1 (rates)
    print(f"rate difference after the first step: {jump}, predicted h·G(0)·u_0 = {predicted}")
    assert np.allclose(jump, predicted, rtol=0.02, atol=0)

    # 5. Over the horizon (fmpy row k ↔ our row k + 1, both x_{k+1}): the first-step rate deficit
    #    is all that separates the runs. Without feedback it would grow into an angle offset of
    #    |Δrate|·T by t = T; the controller pulls it back, so the offset stays well inside that
    #    bound. It must be non-zero: it is a real, explained difference of the two tools'
    #    initialization.
    d = _maxabs(_state(rows)[:N], _state(ours)[1:])
    d_v = _maxabs(_volts(rows)[:N], _volts(ours)[1:])
    bound = np.abs(predicted) * STOP
    print(f"fmpy simulate_ssp vs orchestrator jacobi over {STOP} s: max |Δθ| = {d[0]:.3e}, "
          f"|Δψ| = {d[1]:.3e} rad, |Δθ'| = {d[2]:.3e}, |Δψ'| = {d[3]:.3e} rad/s, "
          f"|ΔVp| = {d_v[0]:.3e}, |ΔVy| = {d_v[1]:.3e} V; open-loop bound {bound}")
    assert np.all(d[:2] > 1e-6)
    assert np.all(d[:2] <= bound)
    # ... and it is exactly the replicas' zero-versus-propagated difference (up to the clock).
    assert np.all(np.abs(d - _maxabs(Xz[1:], X[1:])) <= TOL_SAME)


# ---------------------------------------------------------------------------------------------
# libcosim from_ssp_file


def _libcosim_ssp(ssp_file: Path, observe) -> dict:
    spec = {"ssp": str(ssp_file), "step": H, "stop_time": STOP, "observe": observe}
    proc = run_captured([sys.executable, HERE / "libcosim_ssp.py", json.dumps(spec)],
                        timeout=600)
    out = proc.stdout + proc.stderr
    fmi2xml = [line for line in out.splitlines() if "[FMI Library: FMI2XML]" in line]
    assert fmi2xml == [], "libcosim's FMI Library complained about modelDescription.xml:\n" + \
        "\n".join(fmi2xml)
    assert proc.returncode == 0, f"libcosim SSP run failed (exit {proc.returncode}):\n{out}"
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    assert lines, f"libcosim printed no result:\n{out}"
    return json.loads(lines[-1])


def test_libcosim_ssp_vs_orchestrator_jacobi(ssp_file, orch_jacobi_bound, orch_jacobi_as_fmpy,
                                             fmpy_run, fmpy_plain, plant_fmu, controller_fmu,
                                             bindings, bound_reals):
    """libcosim runs the .ssp with its bindings honoured and the same Jacobi ordering as ours:
    its sample k equals our Jacobi row k to ~1e-14 rad, the residual being libcosim's
    nanosecond clock (reproduced exactly by the replica with that clock)."""
    observe = [["plant", v] for v in STATE] + [["controller", v] for v in VOLTAGES]
    result = _libcosim_ssp(ssp_file, observe)
    assert abs(result["time"] - STOP) <= 1e-12
    series = result["series"]
    steps = series["plant.theta"]["step"]
    assert steps == list(range(1, N + 1))
    times = np.array(series["plant.theta"]["time"])
    ours = orch_jacobi_bound
    assert np.allclose(times, ours["time"][1:], rtol=0, atol=1e-12)
    lx = np.column_stack([series[f"plant.{v}"]["value"] for v in STATE])
    lu = np.column_stack([series[f"controller.{v}"]["value"] for v in VOLTAGES])

    d = _maxabs(lx, _state(ours)[1:])
    d_v = _maxabs(lu, _volts(ours)[1:])
    print(f"libcosim vs orchestrator jacobi over {STOP} s: states {d}, voltages {d_v}")
    assert np.all(d <= TOL_SAME), d
    assert np.all(d_v <= TOL_VOLTAGE), d_v

    # The residual is the clock: the replica with libcosim's (t_k, h_k) reproduces it exactly.
    params = dict(bound_reals, network_file=bindings["network_file"][1])
    X, V, U = jacobi_loop.run(plant_fmu, controller_fmu, N, H, params, start="propagated",
                              clock="libcosim")
    d_rep, d_rep_v = _maxabs(lx, X[1:]), _maxabs(lu, U)  # sample k: x_k and u_{k-1} = U[k-1]
    print(f"libcosim vs (propagated, libcosim-clock) replica: states {d_rep}, voltages {d_rep_v}")
    assert np.all(d_rep <= TOL_SAME) and np.all(d_rep_v <= TOL_VOLTAGE)

    # The bindings were honoured, both of them: with the random network instead of
    # seed42_network.json the states differ by orders of magnitude more than the tolerance (the
    # network's effect grows as it learns: 6e-5 rad by 2 s), and with mismatch factors 1 (fmpy
    # without parameter_set) so does the very first voltage u_0 = C(0, 0).
    d_net = np.max(np.abs(lx - _state(orch_jacobi_as_fmpy)[1:]), axis=0)
    print(f"libcosim vs orchestrator jacobi with the random network: states {d_net}")
    assert np.max(d_net) > 1e-6
    assert np.max(np.abs(lu[0] - _volts(fmpy_plain)[0])) > 1.0
    assert np.all(np.abs(lu[0] - _volts(fmpy_run)[0]) <= TOL_VOLTAGE)


# ---------------------------------------------------------------------------------------------
# Jacobi versus Gauss–Seidel in our orchestrator


def test_jacobi_differs_from_gauss_seidel_by_a_one_step_delay(orchestrator_bin, ssp_file,
                                                              runs_dir):
    """Jacobi applies u_{k−1} over [t_k, t_{k+1}] where Gauss–Seidel applies u_k: a one-step
    transport delay of the voltages. If the closed loop simply responded one step later, the
    state would lag by one step, |Δx| ≈ h·|ẋ|; the delay (1 ms) is far below the loop's time
    constants, so feedback does not amplify it and max |Δθ| ≤ h·max|θ'|, max |Δψ| ≤ h·max|ψ'|
    (measured: 0.62 and 0.18 of those bounds). A delay effect is first order in h: halving h
    must halve the difference (measured ratios 2.12 and 2.00), which a wrong connection or a
    wrong ordering would not do."""
    diffs = {}
    for h in (H, H / 2):
        gs = _orchestrator(orchestrator_bin, ssp_file, runs_dir, f"gs_{h}", stop_time=STOP,
                           step=h)
        jac = _orchestrator(orchestrator_bin, ssp_file, runs_dir, f"jacobi_{h}", stop_time=STOP,
                            step=h, algorithm="jacobi")
        d = _maxabs(_state(jac), _state(gs))
        rate = np.max(np.abs(_state(gs)[:, 2:]), axis=0)
        bound = h * rate
        diffs[h] = d
        print(f"h = {h}: jacobi vs gauss-seidel over {STOP} s: max |Δθ| = {d[0]:.4e}, "
              f"|Δψ| = {d[1]:.4e} rad, |Δθ'| = {d[2]:.4e}, |Δψ'| = {d[3]:.4e} rad/s; "
              f"bounds h·max|θ'| = {bound[0]:.4e}, h·max|ψ'| = {bound[1]:.4e} rad")
        # Non-zero: far above round-off, so the two algorithms really order differently.
        assert np.all(d[:2] > 1e-6), d
        assert np.all(d[:2] <= bound), (d, bound)
    ratio = diffs[H][:2] / diffs[H / 2][:2]
    print(f"ratio of the differences at h and h/2: {ratio}")
    assert np.all((ratio > 1.6) & (ratio < 2.6)), ratio
