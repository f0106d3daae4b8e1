"""MCTS benchmark: iterations per second at the paper's scale, on both engines, compiled.

Run:  python benchmarks/bench_mcts.py [--iterations 100] [--seeds 3] [--python 20] [--mission]

Each rate is measured on one core at the start of a budget-100 mission (3 seeds: start
poses and planner streams of ``mission_rngs(seed)``; mean and max printed), next to:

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
    ap.add_argument("--python", type=int, default=20, help="iterations of the Python-rollout baseline (0: skip)")
    ap.add_argument("--mission", action="store_true", help="also time one whole budget-100 Mars mission")
    args = ap.parse_args(argv)
    n, s = args.iterations, args.seeds
    print(f"load before: {os.getloadavg()[0]:.2f} (1-minute average); {n} iterations, {s} seeds, one process")
    mars = load_mission(ROOT / "domains" / "mars")
    r_mars = rates(mars, n, s)
    rocks = []
    cam = mars.sensors["camera"]
    assert cam.footprint is not None
    for seed in range(s):
        pose = start_pose(mars, mission_rngs(seed)["start"])
        n_sub = len(footprint_subcells(pose, cam.footprint, mars.subgrid, mars.rows, mars.cols))
        rocks.append(n_sub * float(mars.model.plates["rock"].density.probability[0]))  # type: ignore[union-attr]
    rate = float(np.mean(r_mars[0]))
    print(f"MCTS, Mars (40x40, tree engine): {_fmt(r_mars)}; target >= 2,000 per second")
    print(f"  expected rocks per camera view: {np.mean(rocks):.1f}; paper (MATLAB) 2-5 per second -> ratio "
          f"{rate / 5:.1f}x to {rate / 2:.1f}x")
    with tempfile.TemporaryDirectory() as tmp:
        r_md = rates(load_mission(mars_density_mission(tmp)), n, s)
    print(f"MCTS, Mars with the rock density given L (tree engine, compiled): {_fmt(r_md)}; "
          f"Mars / this = {np.mean(r_mars[0]) / np.mean(r_md[0]):.2f}x (target <= 2x)")
    plant = load_mission(ROOT / "benchmarks" / "models" / "plant-mission.yaml")
    r_plant = rates(plant, n, s)
    print(f"MCTS, two-parent plant model (40x40, general engine, compiled): {_fmt(r_plant)}; "
          "target >= 1,000 per second")
    r_pd = rates(load_mission(ROOT / "benchmarks" / "models" / "plant-density-mission.yaml"), n, s)
    print(f"MCTS, plant model with the density given S (general engine, compiled): {_fmt(r_pd)}; "
          f"plant / this = {np.mean(r_plant[0]) / np.mean(r_pd[0]):.2f}x (target <= 2x)")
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
