"""Public batch API against the one-by-one API, same run (docs/benchmarks.md).

    python benchmarks/bench_batch.py [--n 200000]

Mars 40 x 40, ``n`` rocks spread over the grid; each rock gets one Z_colour reading.  Times
``Belief.update_handles`` (handles from ``instance_handles``, taken outside the timing, as a
caller that keeps its rocks would) beside ``Belief.update`` one reading at a time, both
through the public API, on fresh beliefs, CPU and wall time, with the machine's load.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import knowledge
from knowledge.inference import Belief


def _setup(model, n: int, rng: np.random.Generator):
    b = Belief(model, 40, 40, capacity=n + 16)
    cells = [(int(r), int(c)) for r, c in rng.integers(0, 40, size=(n, 2))]
    members = [(cell, b.add_instance("rock", cell)) for cell in cells]
    return b, members, rng.integers(0, 3, n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000)
    args = ap.parse_args()
    model = knowledge.load("domains/mars")
    rng = np.random.default_rng(0)
    b, members, vals = _setup(model, 1000, rng)  # warm-up (compilation)
    b.update_handles("Z_colour", b.instance_handles("rock", members), vals)
    b.update("Z_colour", members[0][0], int(vals[0]), instance=members[0][1])
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    b, members, vals = _setup(model, args.n, np.random.default_rng(1))
    h = b.instance_handles("rock", members)
    w, c = time.perf_counter(), time.process_time()
    b.update_handles("Z_colour", h, vals)
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    print(f"update_handles: {args.n} readings, wall {wall * 1e3:.1f} ms, cpu {cpu * 1e3:.1f} ms, "
          f"{args.n / wall:,.0f} readings/s")
    m = min(args.n, 20_000)
    b, members, vals = _setup(model, m, np.random.default_rng(1))
    w, c = time.perf_counter(), time.process_time()
    for (cell, i), v in zip(members, vals):
        b.update("Z_colour", cell, int(v), instance=i)
    wall2, cpu2 = time.perf_counter() - w, time.process_time() - c
    print(f"update (one by one): {m} readings, wall {wall2 * 1e3:.1f} ms, cpu {cpu2 * 1e3:.1f} ms, "
          f"{m / wall2:,.0f} readings/s")
    print(f"ratio: {(args.n / wall) / (m / wall2):.1f}x")


if __name__ == "__main__":
    main()
