"""Run FMUs under libcosim (libcosimpy) and print the observed values as one JSON line.

Run in a subprocess by the tests, so that everything libcosim and its FMI Library print (on the
C++ side, straight to file descriptors 1 and 2) can be captured and checked: libcosim logs
`[FMI Library: FMI2XML]` errors about a model description and carries on, so the caller treats
any such line as a failure. A failed FMU load makes `CosimLocalSlave.ptr()` NULL (using it would
segfault Python); this script then exits 2 with libcosim's last error message.

    python libcosim_run.py SPEC_JSON

SPEC_JSON: {
  "step": 0.001, "stop_time": 1.0,
  "slaves": {"plant": "path/HelicopterPlant.fmu", ...},
  "initial": [["plant", "Vp", 2.5], ["controller", "network_file", "x.json"], ...],
  "connections": [["plant", "theta", "controller", "theta"], ...],     (output -> input, Real)
  "observe": [["plant", "theta"], ...]
}
Output (last stdout line): {"values": {"plant.theta": ..., ...}, "time": t_end_seconds}
"""

from __future__ import annotations

import json
import sys

NS = 1_000_000_000


def main() -> int:
    spec = json.loads(sys.argv[1])
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    # libcosimpy starts at trace level, where the FMI Library narrates its parse ("[debug]
    # [FMI Library: FMI2XML] Parsing XML element ..."). From info up, an FMI2XML line is a
    # complaint about the model description.
    log_output_level(CosimLogLevel.INFO)

    step_ns = round(spec["step"] * NS)
    stop_ns = round(spec["stop_time"] * NS)
    execution = CosimExecution.from_step_size(step_size=step_ns)

    slaves = {}
    keep_alive = []
    for name, path in spec["slaves"].items():
        slave = CosimLocalSlave(fmu_path=str(path), instance_name=name)
        if not slave.ptr():
            print(f"libcosim could not load {path}: {get_last_error_message()}", flush=True)
            return 2
        keep_alive.append(slave)
        index = execution.add_local_slave(local_slave=slave)
        if index < 0:
            print(f"libcosim could not add {path}: {get_last_error_message()}", flush=True)
            return 2
        variables = {}
        for v in execution.slave_variables(index):
            variables[v.name.decode()] = (v.reference, CosimVariableType(v.type))
        slaves[name] = (index, variables)

    def lookup(slave: str, var: str):
        index, variables = slaves[slave]
        if var not in variables:
            raise SystemExit(f"{slave} has no variable {var!r} (libcosim sees {sorted(variables)})")
        ref, vtype = variables[var]
        return index, ref, vtype

    for slave, var, value in spec.get("initial", []):
        index, ref, vtype = lookup(slave, var)
        setter = {
            CosimVariableType.REAL: lambda: execution.real_initial_value(index, ref, float(value)),
            CosimVariableType.INTEGER: lambda: execution.integer_initial_value(index, ref, int(value)),
            CosimVariableType.BOOLEAN: lambda: execution.boolean_initial_value(index, ref, bool(value)),
            CosimVariableType.STRING: lambda: execution.string_initial_value(index, ref, str(value)),
        }[vtype]
        if not setter():
            print(f"libcosim refused initial value {slave}.{var} = {value!r}: "
                  f"{get_last_error_message()}", flush=True)
            return 3

    for out_slave, out_var, in_slave, in_var in spec.get("connections", []):
        oi, oref, _ = lookup(out_slave, out_var)
        ii, iref, _ = lookup(in_slave, in_var)
        if execution.connect_real_variables(oi, oref, ii, iref) != 0:
            print(f"libcosim could not connect {out_slave}.{out_var} -> {in_slave}.{in_var}: "
                  f"{get_last_error_message()}", flush=True)
            return 3

    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    if not execution.simulate_until(target_time=stop_ns):
        print(f"libcosim simulate_until({stop_ns} ns) failed: {get_last_error_message()}", flush=True)
        return 4
    status = execution.status()

    values = {}
    for slave, var in spec.get("observe", []):
        index, ref, vtype = lookup(slave, var)
        assert vtype == CosimVariableType.REAL, f"{slave}.{var} is not Real"
        values[f"{slave}.{var}"] = observer.last_real_values(index, [ref])[0]
    print(json.dumps({"values": values, "time": status.current_time / NS}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
