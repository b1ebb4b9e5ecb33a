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

Native path (``--native``): each task runs the ``inscoast`` binary on a range of run indices
(``inscoast campaign --run-range A..B --partial FILE``, one thread, whole blocks of 1024 runs)
and the partials are merged here by ``inscoast campaign --merge``, which writes the
``summary.json`` and ``timeseries.csv`` that one machine running every run writes, bit for bit.
The binary is read here and shipped to the workers like the FMU::

    python examples/dask_campaign.py --native target/release/inscoast --runs 5000 \
        --native-out dask_native/

Both paths print their throughput in runs per second per core (runs over wall time times
workers, cluster start excluded, and for the native path also over the tasks' own time).

Needs: ``pip install fmpy "dask[distributed]"`` (fmpy only for the FMU path).

The FMU and the binary are written into each worker's own local directory, which Dask
removes when the worker closes, so a campaign leaves nothing behind on the workers.

Integrity (importance-sampling) runs: ``python examples/dask_campaign.py integrity --runs N
[--plain-runs P] --out DIR -- ARGS...`` splits the run indices into ranges aligned to the
estimator's chunks of 16 runs, runs ``inscoast integrity --runs N ARGS --run-range A..B
--partial FILE`` for each range on a worker (the binary is shipped to the workers) and merges
the partials here with ``inscoast integrity --merge``: each run's likelihood ratio travels
with its events in the chunk sums, and DIR/integrity.json is byte for byte the one of
``inscoast integrity --runs N ARGS --out DIR`` on one machine. ``integrity-check`` runs both
on a small configuration and compares them.
"""

import argparse
import hashlib
import json
import logging
import os
import subprocess
import sys
import tempfile
import time

# Runs per block of the native engine's fixed reduction; a run range starts on a block edge.
BLOCK_RUNS = 1024

# Per worker process: (prefix, digest) -> path of the file written from those bytes.
_WRITTEN = {}

# Per worker process: FMU path -> (extracted directory, model description).
_EXTRACTED = {}


def _worker_directory():
    """The running Dask worker's local directory (removed by Dask when the worker closes), or
    None outside a worker (then ``tempfile`` picks the system's temporary directory)."""
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError):
        return None


def _written(data, prefix, name, executable=False):
    """Writes ``data`` to a fresh temporary directory once per worker process; returns the path."""
    key = (prefix, hashlib.sha256(data).hexdigest())
    if key not in _WRITTEN:
        d = tempfile.mkdtemp(prefix=prefix, dir=_worker_directory())
        path = os.path.join(d, name)
        with open(path, "wb") as f:
            f.write(data)
        if executable:
            os.chmod(path, 0o755)
        _WRITTEN[key] = path
    return _WRITTEN[key]


def _written_in(d, named):
    """Writes each ``(file name, bytes)`` into directory ``d``; returns the paths in order."""
    paths = []
    for name, data in named:
        path = os.path.join(d, name)
        with open(path, "wb") as f:
            f.write(data)
        paths.append(path)
    return paths


def _unpacked(fmu_bytes):
    """Extracts the FMU once per worker process and reuses the directory for later tasks."""
    from fmpy import extract, read_model_description

    path = _written(fmu_bytes, "inscoast-fmu-", "InsCoast.fmu")
    if path not in _EXTRACTED:
        unzipdir = extract(path, unzipdir=os.path.join(os.path.dirname(path), "unzipped"))
        _EXTRACTED[path] = (unzipdir, read_model_description(path))
    return _EXTRACTED[path]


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


def _binary(exe_bytes):
    """Writes the shipped ``inscoast`` binary once per worker process."""
    return _written(exe_bytes, "inscoast-bin-", "inscoast", executable=True)


def run_range(first, end, exe_bytes, config):
    """Runs first..end with the native engine on one thread: (first, partial bytes, seconds)."""
    exe = _binary(exe_bytes)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="inscoast-part-") as d:
        out = os.path.join(d, "partial.bin")
        cmd = [exe, "campaign", "--run-range", f"{first}..{end}", "--partial", out, "--threads", "1", *config]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"runs {first}..{end}: {p.stderr.strip()}")
        with open(out, "rb") as f:
            data = f.read()
    return first, data, time.perf_counter() - t0


def native_campaign(client, exe, a, workers):
    """The native path: run ranges on the workers, partials merged here into a.native_out."""
    with open(exe, "rb") as f:
        exe_bytes = f.read()
    config = ["--seed", str(a.seed), "--duration-s", repr(a.duration_s)]
    for s in a.set:
        config += ["--set", s]
    per = a.runs_per_task
    n = a.native_runs or a.runs
    t0 = time.perf_counter()
    shipped = client.scatter(exe_bytes, broadcast=True)
    ranges = [(i, min(i + per, n)) for i in range(0, n, per)]
    futures = client.map(run_range, [r[0] for r in ranges], [r[1] for r in ranges], exe_bytes=shipped,
                         config=config, pure=False)
    parts = sorted(client.gather(futures))
    task_s = sum(p[2] for p in parts)
    with tempfile.TemporaryDirectory(prefix="inscoast-merge-") as d:
        files = _written_in(d, ((f"runs_{first}.bin", data) for first, data, _ in parts))
        p = subprocess.run([exe, "campaign", "--merge", *files, "--out", a.native_out],
                           capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"merge: {p.stderr.strip()}")
    wall = time.perf_counter() - t0
    print(f"native: {n} runs of {a.duration_s} s in {len(ranges)} tasks on {workers} Dask workers in "
          f"{wall:.1f} s -> {a.native_out}: {n / (wall * workers):.0f} runs/s per core "
          f"(wall), {n / task_s:.0f} runs/s per core (tasks' own time)")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["integrity"]:
        return integrity_main(argv[1:])
    if argv[:1] == ["integrity-check"]:
        return integrity_check(argv[1:])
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
    ap.add_argument("--native", default=None, metavar="INSCOAST",
                    help="path of the inscoast binary: run the native path (with --native-out)")
    ap.add_argument("--native-out", default="dask_native", metavar="DIR",
                    help="directory for the native path's merged summary.json and timeseries.csv")
    ap.add_argument("--native-runs", type=int, default=None, metavar="N",
                    help="runs of the native path (default: --runs)")
    ap.add_argument("--runs-per-task", type=int, default=BLOCK_RUNS,
                    help=f"runs per native task, a multiple of {BLOCK_RUNS}")
    ap.add_argument("--no-fmu", action="store_true", help="skip the FMU path (with --native)")
    a = ap.parse_args(argv)
    if a.runs_per_task < 1 or a.runs_per_task % BLOCK_RUNS != 0:
        ap.error(f"--runs-per-task {a.runs_per_task}: must be a positive multiple of {BLOCK_RUNS}")
    if a.native_runs is not None and a.native_runs < 1:
        ap.error(f"--native-runs {a.native_runs}: must be at least 1")
    if a.no_fmu and not a.native:
        ap.error("--no-fmu needs --native")
    if a.runs < 1:
        ap.error(f"--runs {a.runs}: must be at least 1")
    if not (a.duration_s > 0 and a.step_s > 0):
        ap.error("--duration-s and --step-s must be > 0 (s)")

    from dask.distributed import Client, LocalCluster

    fmu_bytes = None
    if not a.no_fmu:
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
        workers = len(client.scheduler_info()["workers"])
        if a.native:
            native_campaign(client, a.native, a, workers)
        if a.no_fmu:
            return 0
        t0 = time.perf_counter()
        fmu = client.scatter(fmu_bytes, broadcast=True)
        futures = client.map(run_one, range(a.runs), fmu_bytes=fmu, seed=a.seed, duration_s=a.duration_s,
                             step_s=a.step_s, assignments=a.set, pure=False)
        runs = sorted(client.gather(futures), key=lambda r: r["run_index"])
        wall = time.perf_counter() - t0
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
    print(f"fmu: {a.runs} runs of {a.duration_s} s on {workers} Dask workers in "
          f"{wall:.1f} s -> {a.out}: {a.runs / (wall * workers):.1f} runs/s per core (wall)")
    return 0


# --- Integrity runs: inscoast integrity --run-range / --merge on Dask ---------------------

# The estimator sums runs in chunks of this many (inscoast::campaign::CHUNK_RUNS); a range
# must not split one.
CHUNK_RUNS = 16

def integrity_ranges(total_runs, tasks):
    """Splits run indices 0..total_runs into at most ``tasks`` chunk-aligned ranges."""
    chunks = -(-total_runs // CHUNK_RUNS)
    tasks = max(1, min(tasks, chunks))
    cuts = [CHUNK_RUNS * (chunks * i // tasks) for i in range(tasks)] + [total_runs]
    return [(a, b) for a, b in zip(cuts, cuts[1:]) if a < b]


def run_integrity_range(blob, args, lo, hi):
    """One range on a worker: the partial file's bytes (and the range, for the merge)."""
    import subprocess

    exe = _binary(blob)
    with tempfile.TemporaryDirectory(prefix="inscoast-part-") as d:
        part = os.path.join(d, "partial.json")
        cmd = [exe, "integrity", *args, "--threads", "1", "--run-range", f"{lo}..{hi}", "--partial", part]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"runs {lo}..{hi}: {r.stderr.strip()}")
        with open(part, "rb") as f:
            return lo, hi, f.read()


def run_integrity(inscoast, args, total_runs, out, tasks, scheduler=None, workers=2, merge_args=()):
    """Runs ``inscoast integrity ARGS`` as chunk-aligned run ranges on Dask and merges them
    into ``out`` with ``inscoast integrity --merge``; returns the number of workers."""
    import subprocess

    from dask.distributed import Client, LocalCluster

    with open(inscoast, "rb") as f:
        blob = f.read()
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.WARNING)
        client = Client(cluster)
    try:
        shipped = client.scatter(blob, broadcast=True)
        futures = [client.submit(run_integrity_range, shipped, list(args), lo, hi, pure=False)
                   for lo, hi in integrity_ranges(total_runs, tasks)]
        parts = client.gather(futures)
        n_workers = len(client.scheduler_info()["workers"])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    with tempfile.TemporaryDirectory(prefix="inscoast-merge-") as d:
        files = _written_in(d, ((f"runs-{lo}-{hi}.json", data) for lo, hi, data in parts))
        r = subprocess.run([inscoast, "integrity", "--merge", *files, "--out", out, *merge_args],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"merge: {r.stderr.strip()}")
    return n_workers


def _split_passthrough(argv):
    if "--" in argv:
        i = argv.index("--")
        return argv[:i], argv[i + 1:]
    return argv, []


def integrity_main(argv):
    """``integrity [options] -- ARGS``: ARGS go to every ``inscoast integrity`` range."""
    own, rest = _split_passthrough(argv)
    ap = argparse.ArgumentParser(prog="dask_campaign.py integrity",
                                 description="inscoast integrity run ranges on Dask, merged bit for bit")
    ap.add_argument("--inscoast", default="target/release/inscoast", help="the inscoast binary (shipped to the workers)")
    ap.add_argument("--runs", type=int, default=4000, help="IS runs per limit (inscoast integrity --runs)")
    ap.add_argument("--plain-runs", type=int, default=0, help="plain Monte Carlo runs (--plain-runs)")
    ap.add_argument("--tasks", type=int, default=0, help="run ranges (default: 4 per worker)")
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster")
    ap.add_argument("--no-figures", action="store_true", help="merge without the figures")
    ap.add_argument("--out", required=True, help="directory for integrity.json")
    a = ap.parse_args(own)
    if a.runs < 2 or a.plain_runs < 0 or a.plain_runs == 1:
        ap.error(f"--runs {a.runs} / --plain-runs {a.plain_runs}: runs >= 2, plain runs 0 or >= 2")
    if any(x in ("--run-range", "--partial", "--merge", "--out", "--runs", "--plain-runs") for x in rest):
        ap.error("ARGS after -- must not contain --runs, --plain-runs, --run-range, --partial, --merge or --out")
    args = ["--runs", str(a.runs), "--plain-runs", str(a.plain_runs), *rest]
    t0 = time.perf_counter()
    n = run_integrity(a.inscoast, args, max(a.runs, a.plain_runs), a.out,
                      a.tasks or 4 * (a.workers if not a.scheduler else 8), a.scheduler, a.workers,
                      ["--no-figures"] if a.no_figures else [])
    print(f"inscoast integrity {' '.join(args)}: run ranges on {n} Dask workers, merged in "
          f"{time.perf_counter() - t0:.1f} s -> {a.out}/integrity.json")
    return 0


def integrity_check(argv):
    """Runs a small integrity configuration on one machine and as Dask run ranges (two
    workers of a LocalCluster) and checks that the two integrity.json are the same bytes."""
    import subprocess

    ap = argparse.ArgumentParser(prog="dask_campaign.py integrity-check")
    ap.add_argument("--inscoast", default="target/release/inscoast")
    a = ap.parse_args(argv)
    args = ["--duration-s", "3", "--runs", "70", "--plain-runs", "90", "--limit-m", "2",
            "--vertical-limit-m", "1", "--risk", "1e-3"]
    with tempfile.TemporaryDirectory(prefix="inscoast-check-") as d:
        one, dask_out = os.path.join(d, "one"), os.path.join(d, "dask")
        r = subprocess.run([a.inscoast, "integrity", *args, "--no-figures", "--out", one],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"one-machine run: {r.stderr.strip()}")
        t0 = time.perf_counter()
        # 6 ranges of unequal length, the last ending at the plain runs' 90.
        n = run_integrity(a.inscoast, args, 90, dask_out, 6, merge_args=["--no-figures"])
        with open(os.path.join(one, "integrity.json"), "rb") as f:
            want = f.read()
        with open(os.path.join(dask_out, "integrity.json"), "rb") as f:
            got = f.read()
    if got != want:
        print("integrity-check: the Dask run ranges' merged integrity.json differs from the one-machine run's",
              file=sys.stderr)
        return 1
    print(f"integrity-check: merged integrity.json of 6 run ranges on {n} Dask workers equals the "
          f"one-machine run's, {len(want)} bytes ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
