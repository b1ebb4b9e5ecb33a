#!/usr/bin/env python3
"""Runs two builds of InsCoast.fmu through fmpy on the same four scenarios (stationary,
every sensor block with deterministic biases, coordinated turn, truth from inputs; GNSS
for the first seconds, then coasting) and counts the output values that differ in any bit.

Made to check that the FMU's outputs do not depend on the CPU's kernels: build one FMU as
usual and one with matrixmultiply's SSE2 kernel forced, then compare them:

    cargo xtask fmu
    MMTEST_FEATURE=sse2 CARGO_TARGET_DIR=/tmp/sse2-target cargo xtask fmu
    target/venv/bin/python examples/compare_fmus.py target/fmu/InsCoast.fmu /tmp/sse2-target/fmu/InsCoast.fmu
"""
import sys
import numpy as np
import fmpy
from fmpy.model_description import read_model_description

if len(sys.argv) != 3:
    sys.exit("usage: compare_fmus.py A.fmu B.fmu")
a_path, b_path = sys.argv[1], sys.argv[2]
md = read_model_description(a_path)
outputs = [v.name for v in md.modelVariables if v.causality == "output"]
reals = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]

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
total = differ = 0
for name, start, stop, inp in scenarios:
    res = []
    for path in (a_path, b_path):
        r = fmpy.simulate_fmu(path, start_time=0.0, stop_time=stop, step_size=0.01,
                              output_interval=0.1, start_values=start, input=inp, output=outputs)
        res.append(r)
    n_s = d_s = 0
    per = {}
    for col in reals:
        x, y = res[0][col].astype(np.float64), res[1][col].astype(np.float64)
        dif = int(np.count_nonzero(x.view(np.uint64) != y.view(np.uint64)))
        n_s += len(x); d_s += dif
        if dif:
            rel = np.max(np.abs(x - y) / np.maximum(np.abs(x), 1e-300))
            per[col] = (dif, rel)
    for col in outputs:
        if col not in reals:
            n_s += len(res[0][col]); d_s += int(np.count_nonzero(res[0][col] != res[1][col]))
    total += n_s; differ += d_s
    print(f"{name}: {d_s} of {n_s} output values differ" + "".join(f"; {c}: {d} (max rel {r:.1e})" for c, (d, r) in per.items()))
print(f"all scenarios: {differ} of {total} output values differ")
sys.exit(1 if differ else 0)
