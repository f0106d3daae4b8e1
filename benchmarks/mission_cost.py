"""Where a mission's CPU time goes: the planner's decisions against the rest of the mission loop.

Run:  python benchmarks/mission_cost.py [--pack mars] [--seeds 1 2 3] [--budgets 50 100]

For each policy of the paper's Tables I and II (Random, Fixed, Greedy with 20 samples,
MCTS-50 and MCTS-100 with Cp 0.1) it plays the seeded missions in this process, one after
the other, after one warm-up mission (numba's cache loaded), and prints per mission: the
CPU seconds in all, those spent inside the planner's ``plan`` (a wrapper planner times each
call with ``time.process_time``; the wrapper changes no decision), the rest (world
generation, belief, readings, convergence, log), the decisions and the CPU milliseconds per
decision.  CPU time, not wall time: the machine may be shared.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any, cast

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
warnings.filterwarnings("ignore")

POLICIES: list[tuple[str, str, dict[str, Any]]] = [("Random", "random", {}), ("Fixed", "fixed", {}), ("Greedy", "greedy", {"samples": 20}),
            ("MCTS-50", "mcts", {"iterations": 50, "cp": 0.1}), ("MCTS-100", "mcts", {"iterations": 100, "cp": 0.1})]

_PLAN_CPU = [0.0]


def _timed(inner: str) -> Any:
    from geoplan.planners import make_planner

    class Timed:
        """``inner`` with its ``plan`` calls timed."""

        def __init__(self, mission: Any, rng: Any, **options: Any) -> None:
            self.planner = make_planner(inner, mission, rng, **options)

        def plan(self, state: Any) -> Any:
            t = time.process_time()
            action = self.planner.plan(state)
            _PLAN_CPU[0] += time.process_time() - t
            return action

        def update(self, action: Any, observation: Any) -> None:
            self.planner.update(action, observation)

        def finished(self, state: Any) -> bool:
            done = getattr(self.planner, "finished", None)
            return bool(done(state)) if callable(done) else False

        def __getattr__(self, name: str) -> Any:  # get_state, diagnostics, ...
            return getattr(self.planner, name)

    return Timed


def main(argv: list[str] | None = None) -> None:
    from geoplan.mission import load_mission
    from geoplan.planners import register_planner
    from geoplan.simulate import run_mission

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pack", default="mars")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--budgets", type=float, nargs="+", default=[50, 100])
    args = ap.parse_args(argv)
    mission = load_mission(args.pack)
    load = os.getloadavg()
    print(f"pack {args.pack}; seeds {args.seeds}; load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}\n")
    print("| policy | budget | CPU s per mission | in the planner | rest of the mission | decisions | planner CPU ms "
          "per decision |")
    print("|---|---|---|---|---|---|---|")
    for name, planner, options in POLICIES:
        register_planner("timed-" + planner, cast(Any, _timed(planner)))
        run_mission(mission, "timed-" + planner, 10_000, options)  # warm-up: numba's cache, imports
        for budget in args.budgets:
            _PLAN_CPU[0] = 0.0
            total, steps = 0.0, 0
            for seed in args.seeds:
                t = time.process_time()
                result = run_mission(mission.with_budget(budget), "timed-" + planner, seed, options)
                total += time.process_time() - t
                steps += result.log["final"]["steps"]
            n = len(args.seeds)
            print(f"| {name} | {budget:g} | {total / n:.3f} | {_PLAN_CPU[0] / n:.3f} | {(total - _PLAN_CPU[0]) / n:.3f} | "
                  f"{steps / n:.1f} | {1000 * _PLAN_CPU[0] / max(steps, 1):.1f} |", flush=True)


if __name__ == "__main__":
    main()
