"""What exact inference on small grids costs (docs/model.md section 8.7), beside loopy BP in the same run.

Run:  python benchmarks/bench_exact.py [--steps 40] [--rocks 3]

For Mars on 2x2, 3x3, 3x4 and 2x6 and for the two-parent plant model of benchmarks/models/
on 2x2, two general-engine beliefs get the same evidence (``--rocks`` instances per cell,
each read once with two of its readings, drawn from a seeded generator): one as missions
hold it (``ClusterBelief(model, rows, cols)``: exact where it fits) and one with
``exact=False`` (loopy BP's converged fixed point).  Then ``--steps`` times: a new instance
in a random cell, one reading of it, and ``entropy()`` -- a mission step through the public
API.  Prints per grid the median and 90th percentile CPU time of a step on each belief, their
ratio, the largest difference of the two beliefs' target marginals at the end, the sizes of
the exact computation (the joint of link states, the largest cell table), and the CPU and
wall time of the run and the machine load.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import knowledge  # noqa: E402
from knowledge.inference import ClusterBelief  # noqa: E402
from knowledge.inference.cluster_exact import exact_layout  # noqa: E402

CASES = [("mars", "domains/mars", "rock", (2, 2)), ("mars", "domains/mars", "rock", (3, 3)),
         ("mars", "domains/mars", "rock", (3, 4)), ("mars", "domains/mars", "rock", (2, 6)),
         ("plant", "benchmarks/models/plant.yaml", "plant", (2, 2))]


def _reads(model: knowledge.KnowledgeModel, plate: str) -> list[str]:
    return [n for n, v in model.variables.items() if v.plate == plate and v.role == "observable"
            and not model.children[n]]


def _fill(b: ClusterBelief, plate: str, reads: list[str], rocks: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for r in range(b.rows):
        for c in range(b.cols):
            for _ in range(rocks):
                i = b.add_instance(plate, (r, c))
                b.update_view((r, c), {z: int(rng.integers(b.model.variables[z].card)) for z in reads[:2]}, instance=i)


def _step(b: ClusterBelief, plate: str, reads: list[str], cell: tuple[int, int], value: int) -> float:
    t0 = time.process_time()
    i = b.add_instance(plate, cell)
    b.update(reads[0], cell, value, instance=i)
    b.entropy()
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--rocks", type=int, default=3, help="instances per cell read before the steps")
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    cpu0, wall0 = time.process_time(), time.perf_counter()
    print("| model | grid | joint of link states | largest cell table | exact step, median (p90) ms | "
          "loopy step, median (p90) ms | ratio of medians | largest target difference |")
    print("|---|---|---|---|---|---|---|---|")
    for name, path, plate, (rows, cols) in CASES:
        model = knowledge.load(ROOT / path)
        reads = _reads(model, plate)
        held, loopy = ClusterBelief(model, rows, cols), ClusterBelief(model, rows, cols, exact=False)
        if not held.is_exact:
            print(f"| {name} | {rows}x{cols} | too large to solve exactly | | | | | |")
            continue
        for b in (held, loopy):
            _fill(b, plate, reads, args.rocks, seed=rows * 100 + cols)
        rng = np.random.default_rng(7)
        te, tl = [], []
        for _ in range(args.steps):
            cell = (int(rng.integers(rows)), int(rng.integers(cols)))
            value = int(rng.integers(model.variables[reads[0]].card))
            te.append(_step(held, plate, reads, cell, value))
            tl.append(_step(loopy, plate, reads, cell, value))
        lay = exact_layout(held.plan)
        joint = lay.kl ** held.plan.n_cells
        table = max(held.plan.kc * lay.kl ** len(r) for r in lay.reach)
        diff = max(float(np.abs(held.marginals_flat(t) - loopy.marginals_flat(t)).max()) for t in held.targets)
        me, ml = float(np.median(te)), float(np.median(tl))
        print(f"| {name} | {rows}x{cols} | {joint:,} | {table:,} | {me * 1e3:.2f} ({np.percentile(te, 90) * 1e3:.2f}) "
              f"| {ml * 1e3:.2f} ({np.percentile(tl, 90) * 1e3:.2f}) | {me / ml:.1f} | {diff:.4f} |", flush=True)
    print(f"\nCPU {time.process_time() - cpu0:.1f} s, wall {time.perf_counter() - wall0:.1f} s, "
          f"load average {load0:.2f} at the start, {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
