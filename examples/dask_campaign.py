#!/usr/bin/env python3
"""A Monte Carlo campaign of InsCoast.fmu spread over a Dask cluster.

Each task simulates one run of the FMU with fmpy: parameters ``seed`` and ``run_index``
select the run, exactly as ``inscoast campaign --seed S`` numbers its runs 0..N-1, so run i
here is run i of the native CLI, bit for bit. The final north/east/down position error of
every run is written to JSON in the same layout as ``inscoast campaign --dump-final``; compare
the two with ``examples/check_final_errors.py``.

Local (two worker processes on this machine)::

    python examples/dask_campaign.py --fmu target/fmu/InsCoast.fmu --runs 50 --out dask.json

Any Dask cluster: start ``dask scheduler`` somewhere and ``dask worker tcp://host:8786`` on
each machine (with fmpy installed), then pass ``--scheduler tcp://host:8786``. The FMU file
is read here and shipped to the workers, so they need no shared file system.

Needs: ``pip install fmpy "dask[distributed]"``.
"""

import argparse
import hashlib
import json
import logging
import os
import sys
import tempfile
import time

# Per worker process: FMU digest -> (extracted directory, model description).
_EXTRACTED = {}


def _unpacked(fmu_bytes):
    """Extracts the FMU once per worker process and reuses the directory for later tasks."""
    from fmpy import extract, read_model_description

    key = hashlib.sha256(fmu_bytes).hexdigest()
    if key not in _EXTRACTED:
        d = tempfile.mkdtemp(prefix="inscoast-fmu-")
        path = os.path.join(d, "InsCoast.fmu")
        with open(path, "wb") as f:
            f.write(fmu_bytes)
        unzipdir = extract(path, unzipdir=os.path.join(d, "unzipped"))
        _EXTRACTED[key] = (unzipdir, read_model_description(path))
    return _EXTRACTED[key]


def _typed(md, assignments):
    """Converts ``name=value`` strings to start values of the variables' FMI types."""
    kinds = {v.name: v.type for v in md.modelVariables}
    out = {}
    for a in assignments:
        name, sep, text = a.partition("=")
        if not sep or name not in kinds:
            raise ValueError(f"--set {a}: expected name=value with a variable of the FMU")
        kind = kinds[name]
        if kind == "Real":
            out[name] = float(text)
        elif kind == "Integer":
            out[name] = int(text)
        elif kind == "Boolean":
            out[name] = text.strip().lower() in ("1", "true")
        else:
            raise ValueError(f"--set {a}: unsupported type {kind}")
    return out


def run_one(run_index, fmu_bytes, seed, duration_s, step_s, assignments):
    """One run of the FMU: its final north/east/down position error (m)."""
    from fmpy import simulate_fmu

    unzipdir, md = _unpacked(fmu_bytes)
    start = _typed(md, assignments)
    start.update({"seed": seed, "run_index": run_index})
    res = simulate_fmu(
        unzipdir,
        model_description=md,
        start_values=start,
        start_time=0.0,
        stop_time=duration_s,
        output_interval=step_s,
        output=["pos_err_n_m", "pos_err_e_m", "pos_err_d_m"],
    )
    last = res[-1]
    if abs(float(last["time"]) - duration_s) > 1e-9 * max(1.0, duration_s):
        raise RuntimeError(f"run {run_index}: last output at {last['time']} s, not {duration_s} s")
    return {
        "run_index": int(run_index),
        "pos_err_n_m": float(last["pos_err_n_m"]),
        "pos_err_e_m": float(last["pos_err_e_m"]),
        "pos_err_d_m": float(last["pos_err_d_m"]),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default="target/fmu/InsCoast.fmu", help="path of InsCoast.fmu (cargo xtask fmu)")
    ap.add_argument("--runs", type=int, default=50, help="number of runs, run indices 0..N-1")
    ap.add_argument("--seed", type=int, default=1, help="FMU parameter seed (the CLI's --seed)")
    ap.add_argument("--duration-s", type=float, default=20.0, help="coasting time per run (s)")
    ap.add_argument("--step-s", type=float, default=0.1, help="communication step of the master (s)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="FMU parameter start value in the table's unit (as the CLI's --set)")
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, e.g. tcp://host:8786")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster")
    ap.add_argument("--out", default="dask_final.json", help="JSON file for the final errors")
    a = ap.parse_args(argv)
    if a.runs < 1:
        ap.error(f"--runs {a.runs}: must be at least 1")
    if not (a.duration_s > 0 and a.step_s > 0):
        ap.error("--duration-s and --step-s must be > 0 (s)")

    from dask.distributed import Client, LocalCluster

    with open(a.fmu, "rb") as f:
        fmu_bytes = f.read()
    t0 = time.perf_counter()
    cluster = None
    if a.scheduler:
        client = Client(a.scheduler)
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.WARNING)
        client = Client(cluster)
    try:
        fmu = client.scatter(fmu_bytes, broadcast=True)
        futures = client.map(run_one, range(a.runs), fmu_bytes=fmu, seed=a.seed, duration_s=a.duration_s,
                             step_s=a.step_s, assignments=a.set, pure=False)
        runs = sorted(client.gather(futures), key=lambda r: r["run_index"])
        workers = len(client.scheduler_info()["workers"])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    doc = {
        "source": "dask.distributed + fmpy (InsCoast.fmu)",
        "seed": a.seed,
        "duration_s": a.duration_s,
        "set": a.set,
        "workers": workers,
        "runs": runs,
    }
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    tmp = a.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=2)
    os.replace(tmp, a.out)
    print(f"{a.runs} runs of {a.duration_s} s on {workers} Dask workers in "
          f"{time.perf_counter() - t0:.1f} s -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
