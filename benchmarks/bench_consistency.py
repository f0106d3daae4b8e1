"""The mission log against a belief rebuilt from scratch, on the full Mars mission.

Run:  python benchmarks/bench_consistency.py [--seeds 50] [--planners fixed,greedy,mcts,random]
                                              [--mcts-iterations 100] [--greedy-samples 20]
                                              [--workers 1] [--engine auto]

For every registered planner (or those named) and seeds 0 .. N-1, plays the mission of
domains/mars/mission.yaml (40 x 40 cells, budget 100) and compares the final information
gain and accuracy of its log (``mission.json``'s ``final``) with those of a belief rebuilt
from the mission's evidence: every observation replayed with ``geoplan.sensors.assimilate``
into a fresh belief and a fresh rover map, then ``refine()``d (tests/consistency.py,
:func:`rebuild_difference`).  The acceptance bound (issue 8) is 0.1% relative.  Prints, per
planner, the worst and mean relative differences and the seed of the worst, and the CPU
time, wall time and machine load of the run.  tests/test_belief_consistency.py checks the
same on 10 seeds per planner of the scaled-down mission.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
warnings.filterwarnings("ignore")

MISSION = ROOT / "domains" / "mars" / "mission.yaml"


def options_for(planner: str, args: argparse.Namespace) -> dict | None:
    if planner == "mcts":
        return {"iterations": args.mcts_iterations}
    if planner == "greedy":
        return {"samples": args.greedy_samples}
    return None


def one(job: tuple[str, int, dict | None, str]) -> dict:
    """Play one mission and compare its log with the rebuilt belief."""
    planner, seed, options, engine = job
    from consistency import rebuild_difference
    from geoplan.mission import load_mission
    from geoplan.simulate import run_mission

    mission = load_mission(MISSION)
    t = time.perf_counter()
    result = run_mission(mission, planner, seed=seed, options=options)
    played = time.perf_counter() - t
    d = rebuild_difference(result, mission.model, mission.subgrid, engine=engine)
    d.update(planner=planner, seed=seed, steps=len(result.log["steps"]), seconds=played)
    return d


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--planners", default="", help="comma-separated (default: every registered planner)")
    ap.add_argument("--mcts-iterations", type=int, default=100)
    ap.add_argument("--greedy-samples", type=int, default=20)
    ap.add_argument("--workers", type=int, default=1, help="processes (the machine may be shared)")
    ap.add_argument("--engine", default="auto", help="engine of the rebuilt belief: auto, tree or cluster")
    args = ap.parse_args(argv)

    from geoplan.planners import available_planners

    planners = [p for p in args.planners.split(",") if p] or available_planners()
    jobs = [(p, s, options_for(p, args), args.engine) for p in planners for s in range(args.seeds)]
    load0 = os.getloadavg()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(one, jobs))
    else:
        rows = [one(j) for j in jobs]
    wall = time.perf_counter() - wall0
    child = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = time.process_time() - cpu0 + child.ru_utime + child.ru_stime
    load1 = os.getloadavg()

    print(f"mission {MISSION.relative_to(ROOT)}, seeds 0..{args.seeds - 1}, mcts iterations "
          f"{args.mcts_iterations}, greedy samples {args.greedy_samples}, rebuilt on engine {args.engine}")
    print(f"{'planner':8} {'missions':>8} {'worst gain':>11} {'(seed)':>6} {'mean gain':>10} "
          f"{'worst acc.':>11} {'(seed)':>6} {'mean acc.':>10} {'gain range (bits)':>18} {'s/mission':>9}")
    worst_all = 0.0
    for p in planners:
        mine = [r for r in rows if r["planner"] == p]
        g = max(mine, key=lambda r: r["gain"])
        a = max(mine, key=lambda r: r["accuracy"])
        gains = [r["gain_log"] for r in mine]
        worst_all = max(worst_all, g["gain"], a["accuracy"])
        print(f"{p:8} {len(mine):8d} {g['gain']:11.3g} {g['seed']:6d} {sum(r['gain'] for r in mine) / len(mine):10.3g} "
              f"{a['accuracy']:11.3g} {a['seed']:6d} {sum(r['accuracy'] for r in mine) / len(mine):10.3g} "
              f"{min(gains):8.2f}..{max(gains):<8.2f} {sum(r['seconds'] for r in mine) / len(mine):9.2f}")
        bad = [r for r in mine if r["instances"][0] != r["instances"][1]]
        if bad:
            print(f"  {len(bad)} mission(s) where the rebuilt map recognised another number of instances")
    print(f"worst relative difference over all: {worst_all:.3g} (bound 1e-3: {'met' if worst_all <= 1e-3 else 'NOT met'})")
    print(f"wall {wall:.1f} s, CPU {cpu:.1f} s, workers {args.workers}, load average before "
          f"{load0[0]:.2f} / after {load1[0]:.2f} (1 min), {os.cpu_count()} cores")
    return 0 if worst_all <= 1e-3 else 1


if __name__ == "__main__":
    raise SystemExit(main())
