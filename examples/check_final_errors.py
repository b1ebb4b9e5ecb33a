#!/usr/bin/env python3
"""Compares two files of final position errors run by run.

Both files have the layout of ``inscoast campaign --dump-final`` (``examples/dask_campaign.py``
writes the same): seed, duration, parameter assignments and, per run, ``run_index`` and
``pos_err_n_m``/``pos_err_e_m``/``pos_err_d_m``. Passes (exit 0) when both describe the same
campaign, hold the same run indices and every component agrees within ``--tol`` metres;
otherwise prints what differs and exits 1. Standard library only.

    python examples/check_final_errors.py native.json dask.json --tol 1e-12
"""

import argparse
import json
import math
import sys

KEYS = ("pos_err_n_m", "pos_err_e_m", "pos_err_d_m")


def compare(a, b, tol):
    """Returns (problems, report lines)."""
    problems = []
    for k in ("seed", "duration_s"):
        if a.get(k) != b.get(k):
            problems.append(f"{k} differs: {a.get(k)!r} vs {b.get(k)!r}")
    if sorted(a.get("set") or []) != sorted(b.get("set") or []):
        problems.append(f"parameter assignments differ: {a.get('set')!r} vs {b.get('set')!r}")
    ra = {r["run_index"]: r for r in a["runs"]}
    rb = {r["run_index"]: r for r in b["runs"]}
    if set(ra) != set(rb):
        only_a = sorted(set(ra) - set(rb))[:10]
        only_b = sorted(set(rb) - set(ra))[:10]
        problems.append(f"run indices differ (only in first: {only_a}, only in second: {only_b})")
    if not ra:
        problems.append("no runs to compare")
    worst = 0.0
    identical = 0
    for i in sorted(set(ra) & set(rb)):
        diffs = [abs(ra[i][k] - rb[i][k]) for k in KEYS]
        if any(math.isnan(d) for d in diffs):
            problems.append(f"run {i}: NaN in {[ra[i][k] for k in KEYS]} / {[rb[i][k] for k in KEYS]}")
            continue
        worst = max(worst, *diffs)
        identical += all(ra[i][k] == rb[i][k] for k in KEYS)
        if max(diffs) > tol:
            problems.append(f"run {i}: |diff| {max(diffs):.3e} m > {tol:g} m "
                            f"({[ra[i][k] for k in KEYS]} vs {[rb[i][k] for k in KEYS]})")
    lines = [f"{len(set(ra) & set(rb))} runs compared: {identical} bit-identical, "
             f"max |difference| {worst:.3e} m (tolerance {tol:g} m)"]
    return problems, lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("first")
    ap.add_argument("second")
    ap.add_argument("--tol", type=float, default=1e-12, help="largest accepted difference (m)")
    a = ap.parse_args(argv)
    with open(a.first) as f:
        first = json.load(f)
    with open(a.second) as f:
        second = json.load(f)
    problems, lines = compare(first, second, a.tol)
    for line in lines:
        print(line)
    for p in problems[:20]:
        print("MISMATCH:", p, file=sys.stderr)
    if problems:
        print(f"FAILED: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print("OK")
    return 0


if __name__ == "__main__":
    sys.exit(main())
