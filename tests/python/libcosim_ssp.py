"""Run an `.ssp` under libcosim (libcosimpy's `CosimExecution.from_ssp_file`) and print the time
series of some Real variables as one JSON line.

Run in a subprocess by the tests, like `libcosim_run.py`, so that everything libcosim and its FMI
Library print on file descriptors 1 and 2 is captured (the caller treats any
`[FMI Library: FMI2XML]` line as a failure). libcosim builds the whole system from the SSP: the
components, the connections and the inline ParameterBindings (it honours them, fmpy does not).

    python libcosim_ssp.py SPEC_JSON

SPEC_JSON: {"ssp": "path/system.ssp", "step": 0.001, "stop_time": 2.0,
            "observe": [["plant", "theta"], ...]}
Output (last stdout line): {"time": t_end_seconds,
                            "series": {"plant.theta": {"step": [...], "time": [...],
                                                       "value": [...]}, ...}}

libcosim's time-series observer samples every observed variable after initialization (step 0)
and after every step (step number k, time k·h, values after the k-th `fmi2DoStep` and the
connection transfer that follows it). We return the samples of steps 1 … N: libcosimpy's sample
getter trims its result by the number of zero step numbers, which would drop a sample if step 0
were asked for.
"""

from __future__ import annotations

import json
import sys

NS = 1_000_000_000


def main() -> int:
    spec = json.loads(sys.argv[1])
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message

    # From info up, an FMI2XML line is a complaint about a model description (see libcosim_run).
    log_output_level(CosimLogLevel.INFO)

    step_ns = round(spec["step"] * NS)
    stop_ns = round(spec["stop_time"] * NS)
    if stop_ns % step_ns:
        raise SystemExit(f"stop time {spec['stop_time']} is not a whole number of steps")
    n_steps = stop_ns // step_ns
    try:
        execution = CosimExecution.from_ssp_file(str(spec["ssp"]), step_size=step_ns)
    except AssertionError:
        print(f"libcosim could not load {spec['ssp']}: {get_last_error_message()}", flush=True)
        return 2

    # A buffer for every sample, or the observer would keep only the most recent ones.
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 10)
    if not execution.add_observer(observer=observer):
        print(f"libcosim could not add the observer: {get_last_error_message()}", flush=True)
        return 3

    observed = []
    for slave, var in spec["observe"]:
        index = execution.slave_index_from_instance_name(slave)
        if index is None:
            raise SystemExit(f"libcosim has no component {slave!r}")
        refs = {v.name.decode(): (v.reference, CosimVariableType(v.type))
                for v in execution.slave_variables(index)}
        if var not in refs:
            raise SystemExit(f"{slave} has no variable {var!r} (libcosim sees {sorted(refs)})")
        ref, vtype = refs[var]
        if vtype != CosimVariableType.REAL:
            raise SystemExit(f"{slave}.{var} is not Real")
        if not observer.start_time_series(index, ref, vtype):
            print(f"libcosim could not observe {slave}.{var}: {get_last_error_message()}",
                  flush=True)
            return 3
        observed.append((f"{slave}.{var}", index, ref))

    if not execution.simulate_until(target_time=stop_ns):
        print(f"libcosim simulate_until({stop_ns} ns) failed: {get_last_error_message()}",
              flush=True)
        return 4
    status = execution.status()

    series = {}
    for key, index, ref in observed:
        times, steps, values = observer.time_series_real_samples(index, ref, from_step=1,
                                                                 sample_count=n_steps)
        series[key] = {"step": list(steps), "time": [t / NS for t in times],
                       "value": list(values)}
    print(json.dumps({"time": status.current_time / NS, "series": series}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
