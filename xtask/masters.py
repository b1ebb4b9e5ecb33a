"""Runs InsCoast.fmu in an external FMI master and writes the outputs as CSV.

Used by `cargo xtask test`, which compares the CSV with the Rust import's run of the same
experiment. Values are written with repr(), which round-trips every float exactly.

    python xtask/masters.py libcosim FMU OUT.csv --seed 7 --step 0.01 --stop 20 --every 10
    python xtask/masters.py fmpy     FMU OUT.csv --seed 7 --step 0.037 --stop 18.5 --every 100

`libcosim` drives the FMU with DNV's libcosim (times in integer nanoseconds); `fmpy` runs a
hand-written co-simulation loop with fmpy's FMU2Slave.
"""

import argparse
import csv
import sys


def write(path, names, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + names)
        for t, values in rows:
            w.writerow([repr(float(t))] + [repr(float(v)) for v in values])


def run_libcosim(fmu, out, seed, step_s, stop_s, every):
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    step_ns = round(step_s * 1e9)
    steps = round(stop_s / step_s)
    execution = CosimExecution.from_step_size(step_size=step_ns)
    slave = CosimLocalSlave(fmu_path=fmu, instance_name="inscoast")
    index = execution.add_local_slave(local_slave=slave)
    if index < 0:
        sys.exit(f"libcosim could not load {fmu}")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)

    variables = execution.slave_variables(index)
    by_name = {v.name.decode(): v for v in variables}
    if not execution.integer_initial_value(index, by_name["seed"].reference, seed):
        sys.exit("libcosim refused the start value of seed")
    outputs = [v for v in variables if v.causality == CosimVariableCausality.OUTPUT.value]
    reals = [v for v in outputs if v.type == CosimVariableType.REAL.value]
    bools = [v for v in outputs if v.type == CosimVariableType.BOOLEAN.value]
    rows = []
    for k in range(steps // every):
        if not execution.step(every):
            sys.exit(f"libcosim step failed near t = {k * every * step_s} s")
        t_ns = execution.status().current_time
        r = observer.last_real_values(index, [v.reference for v in reals])
        b = observer.last_boolean_values(index, [v.reference for v in bools])
        values = dict(zip([v.name.decode() for v in reals], r))
        values.update(zip([v.name.decode() for v in bools], [1.0 if x else 0.0 for x in b]))
        names = [v.name.decode() for v in outputs]
        rows.append((t_ns * 1e-9, [values[n] for n in names]))
    write(out, [v.name.decode() for v in outputs], rows)


def run_fmpy(fmu, out, seed, step_s, stop_s, every):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    unzipdir = extract(fmu)
    vr = {v.name: v for v in md.modelVariables}
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="inscoast")
    slave.instantiate()
    steps = round(stop_s / step_s)
    slave.setupExperiment(startTime=0.0, stopTime=steps * step_s * (1 + 1e-12))
    slave.setInteger([vr["seed"].valueReference], [seed])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    rows = []
    t = 0.0
    for k in range(steps):
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=step_s)
        t += step_s  # accumulated, as many masters do: the FMU must not care
        if (k + 1) % every == 0:
            values = []
            for v in outputs:
                if v.type == "Boolean":
                    values.append(1.0 if slave.getBoolean([v.valueReference])[0] else 0.0)
                else:
                    values.append(slave.getReal([v.valueReference])[0])
            rows.append((t, values))
    slave.terminate()
    slave.freeInstance()
    write(out, [v.name for v in outputs], rows)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("master", choices=["libcosim", "fmpy"])
    p.add_argument("fmu")
    p.add_argument("out")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--step", type=float, default=0.01, help="communication step (s)")
    p.add_argument("--stop", type=float, default=20.0, help="stop time (s)")
    p.add_argument("--every", type=int, default=10, help="record every N steps")
    a = p.parse_args()
    run = run_libcosim if a.master == "libcosim" else run_fmpy
    run(a.fmu, a.out, a.seed, a.step, a.stop, a.every)


if __name__ == "__main__":
    main()
