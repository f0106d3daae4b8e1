"""Each step's change of the logged information gain against exact inference, on small Mars missions.

Run:  python benchmarks/step_gain_accuracy.py [--seeds 20] [--sizes 2,3] [--planners random,greedy]
                                              [--engines auto] [--threshold 0.01]

Issue 8's acceptance line: "on 2x2 and 3x3 Mars missions, each step's change in logged gain
matches exact inference within 0.01 bits".  For each grid side n, planner and seed 0 .. N-1,
plays the n x n Mars mission of tests/test_belief_consistency.py (``grid_mission``: 10 x 10
sub-cells per cell, the scaled-down camera footprint, budget 20 at 2x2 and 14 at 3x3; Greedy
with 3 samples, MCTS with 20 iterations) with ``run_mission`` and, after every step that observed something, compares
the step's change of the logged gain (``information_gain`` of the log) with the change of the
joint target entropy that pgmpy's variable elimination gives on the expanded network of the
evidence so far (tests/consistency.py: ``tiled_evidence``, ``exact_entropy``).  ``--engines``
names the belief engines the mission holds its belief on: ``auto`` (as missions run: on these
grids the general engine with its exact solver, docs/model.md section 8.7), ``tree`` (the tree
engine, loopy BP), ``loopy`` (the general engine with the exact solver off).

Prints, per size, planner and engine: missions, steps compared, the steps beyond the threshold
and the seeds they are on, the largest difference (and where), the mean difference; then one
line per step beyond the threshold, and the CPU time, wall time and machine load of the run.
tests/test_belief_consistency.py runs the same comparison on a few of these missions.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(HERE))

from _report import num, timing  # noqa: E402
warnings.filterwarnings("ignore")

TINY_FOOTPRINT = "{along: 25, across: 20, offset: 5}"
BUDGETS = {2: 20.0, 3: 14.0}


def grid_mission(folder: Path, n: int, budget: float):
    """The n x n Mars mission of tests/test_belief_consistency.py."""
    from geoplan.mission import load_mission
    from missions import mars_text

    path = folder / f"mission-{n}.yaml"
    path.write_text(mars_text(ROOT / "domains" / "mars", rows=n, cols=n, subgrid=10, regions=max(n // 2, 1),
                              footprint=TINY_FOOTPRINT, budget=budget, name=f"mars-{n}x{n}"), encoding="utf-8")
    return load_mission(path)


def step_differences(mission, planner: str, seed: int, engine: str) -> list[tuple[int, str, float, float]]:
    """(step, action, logged change, exact change) of every step of one mission that observed something."""
    from consistency import exact_entropy, tiled_evidence
    from geoplan.simulate import run_mission

    options = {"samples": 3} if planner == "greedy" else {"iterations": 20} if planner == "mcts" else None
    result = run_mission(mission, planner, seed=seed, options=options, engine=engine)
    n = mission.rows
    exact_prev, logged_prev = result.log["initial_entropy"], 0.0
    out = []
    for i, step in enumerate(result.log["steps"]):
        logged = step["information_gain"]
        if result.observations[i] is None:
            continue
        tiled, ev = tiled_evidence(mission.model, n, n, result.observations[: i + 1])
        exact_now = exact_entropy(tiled, ev)
        out.append((i + 1, step["action"], logged - logged_prev, exact_prev - exact_now))
        exact_prev, logged_prev = exact_now, logged
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="missions per size, planner and engine (seeds 0 .. N-1)")
    ap.add_argument("--sizes", default="2,3", help="grid sides (budget 20 at 2, 14 at 3)")
    ap.add_argument("--planners", default="random,greedy")
    ap.add_argument("--engines", default="auto", help="auto (as missions run: exact on these grids), tree, loopy (the general engine without "
                    "its exact solver), comma-separated")
    ap.add_argument("--threshold", type=float, default=0.01, help="bits")
    args = ap.parse_args(argv)
    print(f"load average at start (1/5/15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())}, "
          f"{os.cpu_count()} cores\n")
    cpu0, wall0 = time.process_time(), time.perf_counter()
    lines = ["| grid | planner | engine | missions | steps compared | steps beyond | seeds | max difference (bits) "
             "| at | mean difference |", "|---|---|---|---|---|---|---|---|---|---|"]
    beyond: list[str] = []
    overall = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in args.sizes.split(",")):
            mission = grid_mission(Path(tmp), n, BUDGETS.get(n, 14.0))
            for planner in args.planners.split(","):
                for engine in args.engines.split(","):
                    diffs: list[float] = []
                    seeds: list[int] = []
                    worst, at = 0.0, "-"
                    for seed in range(args.seeds):
                        for step, action, logged, exact in step_differences(mission, planner, seed, engine):
                            d = abs(logged - exact)
                            diffs.append(d)
                            if d > worst:
                                worst, at = d, f"seed {seed} step {step}"
                            if d > args.threshold:
                                if seed not in seeds:
                                    seeds.append(seed)
                                beyond.append(f"  {n}x{n} {planner} {engine} seed {seed} step {step} ({action}): "
                                              f"logged {logged:+.4f}, exact {exact:+.4f} bits, difference {d:.4f}")
                    overall = max(overall, worst)
                    n_beyond = sum(d > args.threshold for d in diffs)
                    mean = sum(diffs) / len(diffs) if diffs else float("nan")
                    lines.append(f"| {n}x{n} | {planner} | {engine} | {args.seeds} | {len(diffs)} | {n_beyond} "
                                 f"| {', '.join(map(str, seeds)) or '-'} | {num(worst)} | {at} | {num(mean)} |")
                    print(f"  {n}x{n} {planner} {engine}: max {num(worst)}, {n_beyond} beyond "
                          f"(wall {time.perf_counter() - wall0:.0f} s)", file=sys.stderr, flush=True)
    print("Each step's change of the logged gain against variable elimination\n")
    print("\n".join(lines))
    print(f"\nLargest difference: {num(overall)} bits; steps beyond {args.threshold} bits: {len(beyond)}")
    if beyond:
        print("\n".join(beyond))
    print(f"\n{timing((cpu0, wall0))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
