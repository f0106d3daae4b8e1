"""MCTS benchmark: iterations per second at the paper's scale, on both engines, compiled.

Run:  python benchmarks/bench_mcts.py [--iterations 100] [--seeds 3] [--rounds 11] [--python 20] [--mission]

Each rate is measured on one core at the start of a budget-100 mission (3 seeds: start
poses and planner streams of ``mission_rngs(seed)``; mean and max printed), in ``--rounds``
rounds that measure the four compiled missions in turn, the order reversed every other round,
so that a variant and its base run next to each other; the ratios printed are the median of
the rounds' ratios (with their range), which this machine's changes of speed between runs
move far less than the rates themselves.  The missions:

- Mars (domains/mars, tree engine), the paper's 2-5 iterations per second (MATLAB) as a
  ratio, and the mean number of rocks per camera view (the rate means nothing without it);
- Mars with the rock density given the target L (benchmarks/variants.py): the same engine,
  every count of new rocks is evidence; printed as a ratio to Mars;
- the two-parent plant model (benchmarks/models/plant-mission.yaml, general engine) and its
  variant with the density given the soil status (plant-density-mission.yaml), the latter
  as a ratio to the former;
- the same plant mission with Python rollouts (``compiled=False``, ``--python`` iterations):
  the same-run baseline of the compiled rollout.

Every compiled run checks that the planner ran compiled rollouts (no Python fallback).
With ``--mission``, also the wall time of one whole budget-100 Mars mission with 100
iterations per decision.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
warnings.filterwarnings("ignore")


def rates(mission, iterations: int, seeds: int, compiled: bool = True) -> tuple[list[float], list[float]]:
    """MCTS iterations per second (wall, CPU) at the start of ``mission`` for each seed."""
    from geoplan.planners import MissionState, make_planner
    from geoplan.sensors import RoverMap
    from geoplan.simulate import mission_rngs, start_pose
    from knowledge.inference import new_belief

    wall, cpu = [], []
    for seed in range(seeds):
        rngs = mission_rngs(seed)
        pose = start_pose(mission, rngs["start"])
        belief = new_belief(mission.model, mission.rows, mission.cols, capacity=4096)
        state = MissionState(mission, pose, mission.budget, belief, RoverMap(mission.rows, mission.cols,
                                                                             mission.subgrid))
        if seed == 0:  # compile (or load the cache) outside the timing
            make_planner("mcts", mission, np.random.default_rng(0), iterations=3, compiled=compiled).plan(state)
        planner: Any = make_planner("mcts", mission, rngs["planner"], iterations=iterations, compiled=compiled)
        t, c = time.perf_counter(), time.process_time()
        planner.plan(state)
        w, p = time.perf_counter() - t, time.process_time() - c
        d = planner.diagnostics()
        if d["rollout"] != ("compiled" if compiled else "python"):
            raise SystemExit(f"{mission.name}: MCTS ran {d['rollout']} rollouts, expected "
                             f"{'compiled' if compiled else 'python'}")
        wall.append(d["iterations"] / w)
        cpu.append(d["iterations"] / p)
    return wall, cpu


def _fmt(r: tuple[list[float], list[float]]) -> str:
    wall, cpu = r
    return (f"{np.mean(wall):,.1f} per second (max {np.max(wall):,.1f}; per CPU second {np.mean(cpu):,.1f}, "
            f"max {np.max(cpu):,.1f})")


def main(argv: list[str] | None = None) -> None:
    from geoplan.mission import load_mission
    from geoplan.footprint import footprint_subcells
    from geoplan.simulate import mission_rngs, run_mission, start_pose
    from variants import mars_density_mission

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=11, help="rounds over the four compiled missions")
    ap.add_argument("--python", type=int, default=20, help="iterations of the Python-rollout baseline (0: skip)")
    ap.add_argument("--mission", action="store_true", help="also time one whole budget-100 Mars mission")
    args = ap.parse_args(argv)
    n, s = args.iterations, args.seeds
    print(f"load before: {os.getloadavg()[0]:.2f} (1-minute average); {n} iterations, {s} seeds, "
          f"{args.rounds} rounds, one process")
    mars = load_mission(ROOT / "domains" / "mars")
    plant = load_mission(ROOT / "benchmarks" / "models" / "plant-mission.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        missions = {"mars": mars, "mars_density": load_mission(mars_density_mission(tmp)), "plant": plant,
                    "plant_density": load_mission(ROOT / "benchmarks" / "models" / "plant-density-mission.yaml")}
        got: dict[str, list[tuple[list[float], list[float]]]] = {name: [] for name in missions}
        for k in range(args.rounds):
            for name in (list(missions) if k % 2 == 0 else list(missions)[::-1]):
                got[name].append(rates(missions[name], n, s))

    def pooled(name: str) -> tuple[list[float], list[float]]:
        return [w for r in got[name] for w in r[0]], [c for r in got[name] for c in r[1]]

    def ratio(a: str, b: str) -> str:
        per_round = [float(np.mean(x[0]) / np.mean(y[0])) for x, y in zip(got[a], got[b])]
        return f"{np.median(per_round):.2f}x (rounds {min(per_round):.2f}-{max(per_round):.2f})"

    rocks = []
    cam = mars.sensors["camera"]
    assert cam.footprint is not None
    for seed in range(s):
        pose = start_pose(mars, mission_rngs(seed)["start"])
        n_sub = len(footprint_subcells(pose, cam.footprint, mars.subgrid, mars.rows, mars.cols))
        rocks.append(n_sub * float(mars.model.plates["rock"].density.probability[0]))  # type: ignore[union-attr]
    r_mars, r_plant = pooled("mars"), pooled("plant")
    rate = float(np.mean(r_mars[0]))
    print(f"MCTS, Mars (40x40, tree engine): {_fmt(r_mars)}; target >= 2,000 per second")
    print(f"  expected rocks per camera view: {np.mean(rocks):.1f}; paper (MATLAB) 2-5 per second -> ratio "
          f"{rate / 5:.1f}x to {rate / 2:.1f}x")
    print(f"MCTS, Mars with the rock density given L (tree engine, compiled): {_fmt(pooled('mars_density'))}; "
          f"Mars / this = {ratio('mars', 'mars_density')} (target <= 2x)")
    print(f"MCTS, two-parent plant model (40x40, general engine, compiled): {_fmt(r_plant)}; "
          "target >= 1,000 per second")
    print(f"MCTS, plant model with the density given S (general engine, compiled): {_fmt(pooled('plant_density'))}; "
          f"plant / this = {ratio('plant', 'plant_density')} (target <= 2x)")
    if args.python > 0:
        r_py = rates(plant, args.python, 1, compiled=False)
        print(f"baseline, the plant model with Python rollouts ({args.python} iterations, 1 seed): {_fmt(r_py)}; "
              f"compiled / Python = {np.mean(r_plant[0]) / np.mean(r_py[0]):.1f}x")
    if args.mission:
        t = time.perf_counter()
        r = run_mission(mars, "mcts", seed=1, options={"iterations": 100})
        print(f"one budget-100 Mars mission, 100 iterations per decision: {time.perf_counter() - t:.1f} s "
              f"({r.log['final']['steps']} decisions, information gain {r.log['final']['information_gain']:.1f} bits)")
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
