"""Quick paired screening of planner variants on seeded Mars missions, in one process.

Run:  python benchmarks/planner_variants.py --budget 50 --seeds 1-8 greedy lookahead 'lookahead:{"depth": 2}'

Each policy is ``NAME`` or ``NAME:{JSON options}``; every policy plays the same seeds (the
mission of seed s is the one ``geoplan simulate mars --seed s`` plays, and trial s of an
experiment with base seed 0).  A mission at budget 5 is played first so that the numbers
leave out the compilation.  Prints, per policy, the information gain of every seed, its mean
and the mean CPU seconds per mission (this process's ``time.process_time``).  For a paired
test with a report use ``geoplan experiment`` (``domains/mars/experiments/planners.yaml``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def main() -> None:
    from geoplan.mission import load_mission
    from geoplan.simulate import run_mission

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+")
    ap.add_argument("--budget", type=float, default=50)
    ap.add_argument("--seeds", default="1-8")
    ap.add_argument("--pack", default=str(ROOT / "domains" / "mars" / "mission.yaml"))
    args = ap.parse_args()
    mission = load_mission(args.pack)
    seeds = _seeds(args.seeds)
    for text in args.policies:
        name, _, opts = text.partition(":")
        options = json.loads(opts) if opts else {}
        run_mission(mission.with_budget(5), name, 10_000, options)  # compile outside the timing
        gains, cpu = [], []
        for s in seeds:
            t = time.process_time()
            r = run_mission(mission.with_budget(args.budget), name, s, options)
            cpu.append(time.process_time() - t)
            gains.append(r.log["final"]["information_gain"])
        print(f"{text}: gain {np.round(gains, 1).tolist()} mean {np.mean(gains):.2f} cpu {np.mean(cpu):.2f} s",
              flush=True)


if __name__ == "__main__":
    main()
