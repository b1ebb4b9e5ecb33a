#!/usr/bin/env python3
"""Runs two builds of InsCoast.fmu through fmpy on the same four scenarios (stationary,
every sensor block with deterministic biases, coordinated turn, truth from inputs; GNSS
for the first seconds, then coasting) and counts the output values that differ in any bit.
Each FMU runs in a process of its own, B optionally with an environment variable set.

Made to check that the FMU's outputs do not depend on the CPU's kernels: build one FMU as
usual and one with matrixmultiply's SSE2 kernel forced, then compare them:

    cargo xtask fmu
    MMTEST_FEATURE=sse2 CARGO_TARGET_DIR=/tmp/sse2-target cargo xtask fmu
    target/venv/bin/python examples/compare_fmus.py target/fmu/InsCoast.fmu /tmp/sse2-target/fmu/InsCoast.fmu

or one FMU against itself with glibc's libm held to its variants without FMA and AVX2:

    target/venv/bin/python examples/compare_fmus.py target/fmu/InsCoast.fmu target/fmu/InsCoast.fmu \
        --env-b GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA

Exit status 1 when any value differs.
"""
import os
import pickle
import subprocess
import sys
import tempfile

import numpy as np
import fmpy
from fmpy.model_description import read_model_description

USAGE = "usage: compare_fmus.py A.fmu B.fmu [--env-b NAME=VALUE]  (or --dump FMU OUT.pkl)"


def inputs_level_rest(stop, gnss_until):
    t = np.arange(0.0, stop + 1e-9, 0.01)
    dt = [("time", np.float64), ("gnss_available", np.bool_), ("truth_fx_mps2", np.float64),
          ("truth_fy_mps2", np.float64), ("truth_fz_mps2", np.float64),
          ("truth_wx_dps", np.float64), ("truth_wy_dps", np.float64), ("truth_wz_dps", np.float64)]
    s = np.zeros(len(t), dtype=dt)
    s["time"] = t
    s["gnss_available"] = t < gnss_until
    s["truth_fz_mps2"] = -9.80665
    s["truth_wz_dps"] = 0.5 * np.sin(0.2 * t)
    return s

def gnss_input(stop, gnss_until):
    t = np.arange(0.0, stop + 1e-9, 0.01)
    s = np.zeros(len(t), dtype=[("time", np.float64), ("gnss_available", np.bool_)])
    s["time"] = t
    s["gnss_available"] = t < gnss_until
    return s

scenarios = [
    ("stationary, 20 s", dict(), 20.0, gnss_input(20.0, 0.5)),
    ("stationary, every block, biases, 60 s", dict(gyro_turnon_sigma_dps=0.01, accel_turnon_sigma_g=1e-3,
        gyro_rrw_dps_per_rts=1e-3, accel_rrw_g_per_rts=1e-4, accel_bias_x_g=1e-3, gyro_bias_z_dps=1e-3), 60.0, gnss_input(60.0, 2.0)),
    ("coordinated turn, 60 s", dict(truth_trajectory=1), 60.0, gnss_input(60.0, 0.5)),
    ("truth from inputs, 30 s", dict(truth_from_inputs=True), 30.0, inputs_level_rest(30.0, 3.0)),
]


def simulate(path):
    """The outputs of `path` in every scenario: {scenario: {output: array}}."""
    md = read_model_description(path)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    out = {}
    for name, start, stop, inp in scenarios:
        r = fmpy.simulate_fmu(path, start_time=0.0, stop_time=stop, step_size=0.01,
                              output_interval=0.1, start_values=start, input=inp, output=outputs)
        out[name] = {c: np.array(r[c]) for c in outputs}
    return out


def in_process_of_its_own(path, env):
    """`simulate(path)` in a child process with `env` added to the environment."""
    with tempfile.TemporaryDirectory() as d:
        dump = os.path.join(d, "outputs.pkl")
        subprocess.run([sys.executable, __file__, "--dump", path, dump],
                       env={**os.environ, **env}, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with open(dump, "rb") as f:
            return pickle.load(f)


def main(argv):
    if len(argv) == 3 and argv[0] == "--dump":
        with open(argv[2], "wb") as f:
            pickle.dump(simulate(argv[1]), f)
        return 0
    if len(argv) == 4 and argv[2] == "--env-b" and "=" in argv[3]:
        name, value = argv[3].split("=", 1)
        env_b = {name: value}
    elif len(argv) == 2:
        env_b = {}
    else:
        sys.exit(USAGE)
    a = in_process_of_its_own(argv[0], {})
    b = in_process_of_its_own(argv[1], env_b)
    total = differ = 0
    for name in a:
        n_s = d_s = 0
        per = {}
        for col, x in a[name].items():
            y = b[name][col]
            if x.dtype == np.float64:
                dif = int(np.count_nonzero(x.view(np.uint64) != y.view(np.uint64)))
                if dif:
                    per[col] = (dif, np.max(np.abs(x - y) / np.maximum(np.abs(x), 1e-300)))
            else:
                dif = int(np.count_nonzero(x != y))
            n_s += len(x)
            d_s += dif
        total += n_s
        differ += d_s
        print(f"{name}: {d_s} of {n_s} output values differ"
              + "".join(f"; {c}: {d} (max rel {r:.1e})" for c, (d, r) in per.items()))
    print(f"all scenarios: {differ} of {total} output values differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
