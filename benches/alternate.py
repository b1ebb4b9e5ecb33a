#!/usr/bin/env python3
"""Whole-process wall times of several commands run in turn, round after round.

hyperfine runs all of one command's repetitions before the next command's, so a machine
that changes speed within a session (a shared host) moves one command's mean and not the
other's. Alternating the commands within every round exposes them to the same drift; the
ratio of the first command to each other is taken per round and summarised by its median
and range.

    python3 benches/alternate.py --rounds 30 -- 'CMD1' 'CMD2' ...

Each command is split on whitespace and run without a shell, its output discarded; one
warm-up round is not counted. A command that fails stops the measurement.
"""

import argparse
import shlex
import statistics
import subprocess
import sys
import time


def wall_s(argv):
    t0 = time.perf_counter()
    r = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"command failed (exit {r.returncode}): {shlex.join(argv)}")
    return t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=30, help="counted rounds (default 30)")
    ap.add_argument("commands", nargs="+", help="two or more commands, each one argument")
    a = ap.parse_args()
    if a.rounds < 1 or len(a.commands) < 2:
        sys.exit("--rounds must be >= 1 and at least two commands are needed")
    argvs = [shlex.split(c) for c in a.commands]
    for argv in argvs:
        wall_s(argv)
    times = [[] for _ in argvs]
    for _ in range(a.rounds):
        for i, argv in enumerate(argvs):
            times[i].append(wall_s(argv))
    for c, t in zip(a.commands, times):
        print(
            f"{statistics.median(t) * 1e3:8.1f} ms median ({min(t) * 1e3:.1f}-{max(t) * 1e3:.1f}) {c}"
        )
    for c, t in zip(a.commands[1:], times[1:]):
        r = [b / f for f, b in zip(times[0], t)]
        print(
            f"{statistics.median(r):8.2f} x median ({min(r):.2f}-{max(r):.2f}) per round: {c} / first"
        )


if __name__ == "__main__":
    main()
