"""Compile-time benchmark: cold minus warm wall time of one short MCTS mission.

Run:  python benchmarks/bench_compile.py [--geoplan PATH] [--repeats 2]

Runs ``geoplan simulate mars --planner mcts --budget 10 -o <tmp>`` twice per repeat in fresh
subprocesses sharing one fresh ``NUMBA_CACHE_DIR``: the first run compiles every kernel it
uses (cold), the second loads them from the cache (warm).  Their difference is the time spent
compiling.  ``--geoplan`` names the ``geoplan`` executable to time (default: the one beside
this Python), so that two checkouts, each with its own environment, can be compared in the
same session on the same machine.  Prints wall and CPU (user + system of the child) per run
and the median compile time over the repeats.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds of one run of ``cmd`` in a new process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--geoplan", default=str(Path(sys.executable).with_name("geoplan")),
                    help="geoplan executable to time (default: the one beside this Python)")
    ap.add_argument("--repeats", type=int, default=2, help="cold/warm pairs (default 2)")
    ap.add_argument("--budget", default="10", help="mission budget (default 10)")
    args = ap.parse_args(argv)
    compile_times = []
    for r in range(args.repeats):
        cache = tempfile.mkdtemp(prefix="bench-compile-cache-")
        out = tempfile.mkdtemp(prefix="bench-compile-out-")
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)

        def cmd(run: str) -> list[str]:  # a folder per run: simulate refuses to overwrite outputs
            return [args.geoplan, "simulate", "mars", "--planner", "mcts", "--budget", args.budget,
                    "-o", os.path.join(out, run), "-q"]
        try:
            cold = _run(cmd("cold"), env)
            warm = _run(cmd("warm"), env)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
            shutil.rmtree(out, ignore_errors=True)
        compile_times.append(cold[0] - warm[0])
        print(f"repeat {r + 1}: cold {cold[0]:.2f} s wall ({cold[1]:.2f} s CPU), "
              f"warm {warm[0]:.2f} s wall ({warm[1]:.2f} s CPU), compile {cold[0] - warm[0]:.2f} s",
              flush=True)
    print(f"{args.geoplan}: compile time (cold - warm wall), median of {args.repeats}: "
          f"{statistics.median(compile_times):.2f} s")


if __name__ == "__main__":
    main()
