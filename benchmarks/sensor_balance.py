"""Does the sensor choice matter?  Per-cost gains of each sensor, and each planner's budget per sensor.

Run:  python benchmarks/sensor_balance.py [--pack domains/mars] [--gain-seeds 10] [--samples 100]
                                          [--seeds 20] [--budget 100] [--planners greedy mcts random fixed]
                                          [--jobs 2] [-o OUTDIR] [--no-share]

Part 1, the per-cost gains.  For each of ``--gain-seeds`` seeded worlds and start poses it
estimates the expected information gain of every available action (``--samples`` readings
drawn from the belief, the estimator Greedy uses with 20) and divides by its cost, in two
situations:

- *start*: the prior belief at the start pose;
- *covered*: after the camera has covered the region around the start: the rover has
  turned round on its start cell taking a camera view at each of the 8 headings and then
  driven 3 cells forward with a view after each move (11 real readings of the seeded
  world).

It prints, for each sensor, the mean and the range over the worlds of the best action's
gain per cost, and the ratio of the best camera to the best UV action (above 1: the
camera is the better buy).

Part 1b, along Greedy's missions.  It plays ``--trace-seeds`` seeded Greedy missions (the
same missions as part 2's first seeds: the planner is Greedy itself, its scores recorded
as it plans) and prints, by quarter of the budget spent, Greedy's own estimate (20
samples) of the best camera and the best UV action's gain per cost, and how often the UV
action scored higher.

Part 2, the budget per sensor.  It plays ``--seeds`` seeded missions (seeds 0..N-1) of each
planner at ``--budget`` through :func:`geoplan.experiments.run_experiment` (trial i = seed
i, the rows of ``OUTDIR/results.jsonl``) and prints the share of the budget spent on each
sensor (mean, min and max over the missions), the readings per mission and the
information gain.  The acceptance of the Mars pack (docs/reproduction.md) is that Greedy
spends at least 15 % of the budget on each sensor on average.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any, cast

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
warnings.filterwarnings("ignore")

#: the planners' names in the paper, and the options of each (Greedy: 20 samples per action)
POLICIES = {"greedy": ("Greedy", {"planner": "greedy", "options": {"samples": 20}}),
            "mcts": ("MCTS-50", {"planner": "mcts", "options": {"iterations": 50, "cp": 0.1}}),
            "mcts100": ("MCTS-100", {"planner": "mcts", "options": {"iterations": 100, "cp": 0.1}}),
            "random": ("Random", {"planner": "random"}),
            "fixed": ("Fixed", {"planner": "fixed"})}


def _best_per_sensor(state, samples: int, rng: np.random.Generator) -> dict[str, tuple[float, float, str]]:
    """For each sensor: (best gain per cost, that action's gain, its name) over the available actions."""
    from geoplan.planners.builtin import expected_gain

    best: dict[str, tuple[float, float, str]] = {}
    for a in state.available():
        if a.sensor is None:
            continue
        cost = state.mission.cost(a)
        gain = expected_gain(state, a, samples, rng)
        if a.sensor not in best or gain / cost > best[a.sensor][0]:
            best[a.sensor] = (gain / cost, gain, a.name)
    return best


def _cover(mission, world, state, rng):
    """The covering walk of part 1: 8 views turning on the start cell, then 3 moves forward with a view."""
    from geoplan.planners import MissionState
    from geoplan.rover import Action, Motion, action_mask, apply_motion
    from geoplan.sensors import assimilate, observe_world

    camera = next(n for n, s in mission.sensors.items() if s.kind == "footprint")
    turn = Action(Motion("left45", 1, 0), camera)
    fwd = Action(Motion("forward", 0, 1), camera)
    pose, belief, rmap = state.pose, state.belief, state.rmap
    walk = [turn] * 8 + [fwd] * 3
    for act in walk:
        if not action_mask(pose, [act], mission.rows, mission.cols, 1e9, mission.costs, mission.obstacles)[0]:
            act = turn  # at a border: keep turning
        pose = apply_motion(pose, act.motion)
        obs = observe_world(world, mission.sensors[camera], pose, rmap, rng)
        assimilate(belief, rmap, obs)
        belief.converge()
    return MissionState(mission, pose, state.budget, belief, rmap, len(walk))


def gains(pack: Path, seeds: int, samples: int) -> dict:
    from knowledge.inference import new_belief
    from geoplan.mission import load_mission
    from geoplan.planners import MissionState
    from geoplan.sensors import RoverMap
    from geoplan.simulate import mission_rngs, start_pose
    from geoplan.world import generate_world

    mission = load_mission(pack)
    out: dict[str, dict[str, list]] = {"start": {}, "covered": {}}
    for seed in range(seeds):
        rngs = mission_rngs(seed)
        world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, rngs["world"], mission.regions)
        pose = start_pose(mission, rngs["start"])
        belief = new_belief(mission.model, mission.rows, mission.cols, capacity=1024)
        state = MissionState(mission, pose, mission.budget, belief, RoverMap(mission.rows, mission.cols, mission.subgrid))
        rng = np.random.default_rng([seed, 7])
        for when in ("start", "covered"):
            if when == "covered":
                state = _cover(mission, world, state, rngs["sensors"])
            for sensor, (per_cost, gain, name) in _best_per_sensor(state, samples, rng).items():
                out[when].setdefault(sensor, []).append((per_cost, gain, name))
    return {"mission": mission, "table": out}


def print_gains(res: dict, seeds: int, samples: int) -> None:
    mission, table = res["mission"], res["table"]
    print(f"## Per-cost gains ({seeds} worlds, seeds 0-{seeds - 1}; {samples} sampled readings per action)\n")
    print("| situation | sensor (cost) | best gain per cost: mean [min, max] | that action's gain, bits: mean |")
    print("|---|---|---|---|")
    for when, per in table.items():
        for sensor, rows in per.items():
            pc = np.array([r[0] for r in rows])
            g = np.array([r[1] for r in rows])
            print(f"| {when} | {sensor} ({mission.sensors[sensor].cost:g}) | {pc.mean():.3f} [{pc.min():.3f}, "
                  f"{pc.max():.3f}] | {g.mean():.3f} |")
    print("\n| situation | best camera / best UV per cost: mean [min, max] | worlds where UV is the better buy |")
    print("|---|---|---|")
    names = list(mission.sensors)
    cam = next(n for n in names if mission.sensors[n].kind == "footprint")
    loc = next(n for n in names if mission.sensors[n].kind == "local")
    for when, per in table.items():
        r = np.array([c[0] / max(u[0], 1e-12) for c, u in zip(per[cam], per[loc])])
        print(f"| {when} | {r.mean():.2f} [{r.min():.2f}, {r.max():.2f}] | {int((r < 1).sum())} of {len(r)} |")
    print()


class _Traced:
    """Greedy, recording at each decision the best score (gain per cost) of each sensor."""

    trace: list[tuple[int, float, dict[str, float]]] = []
    seed = 0

    def __init__(self, mission, rng, samples: int = 20) -> None:
        from geoplan.planners.builtin import GreedyPlanner

        self.inner = GreedyPlanner(mission, rng, samples=samples)
        self.mission = mission

    def plan(self, state):
        action = self.inner.plan(state)
        acts = {a.name: a for a in self.mission.actions}
        best: dict[str, float] = {}
        for name, score in self.inner.last_scores:
            s = acts[name].sensor
            best[s] = max(best.get(s, -np.inf), score)
        _Traced.trace.append((self.seed, self.mission.budget - state.budget, best))
        return action

    def update(self, action, observation) -> None:
        self.inner.update(action, observation)


def trace(pack: Path, seeds: int, budget: float) -> tuple[dict, list]:
    from geoplan.mission import load_mission
    from geoplan.planners import register_planner
    from geoplan.simulate import run_mission

    register_planner("greedy-traced", cast(Any, _Traced))
    mission = load_mission(pack).with_budget(budget)
    _Traced.trace = []
    spent = []
    for seed in range(seeds):
        _Traced.seed = seed
        res = run_mission(mission, "greedy-traced", seed, {"samples": 20})
        spent.append(sum(s["cost"] for s in res.log["steps"] if s["observation"].get("sensor") == "uv"))
    return {"mission": mission, "spent": spent}, _Traced.trace


def print_trace(res: dict, rows: list, seeds: int, budget: float) -> None:
    mission = res["mission"]
    cam = next(n for n, s in mission.sensors.items() if s.kind == "footprint")
    loc = next(n for n, s in mission.sensors.items() if s.kind == "local")
    print(f"## Along Greedy's missions ({seeds} missions, seeds 0-{seeds - 1}, budget {budget:g}; Greedy's own "
          "estimates, 20 samples per action)\n")
    print(f"| budget spent | decisions | best {cam} per cost: mean [10th percentile] | best {loc} per cost: mean (where affordable) | "
          f"decisions where {loc} scored higher |")
    print("|---|---|---|---|---|")
    q = budget / 4
    for k in range(4):
        sel = [r for r in rows if k * q <= r[1] < (k + 1) * q]
        c = np.array([r[2].get(cam, np.nan) for r in sel])
        u = np.array([r[2][loc] for r in sel if loc in r[2]])
        wins = sum(1 for r in sel if loc in r[2] and r[2][loc] > r[2].get(cam, -np.inf))
        print(f"| {k * q:g}-{(k + 1) * q:g} | {len(sel)} | {np.nanmean(c):.3f} [{np.nanpercentile(c, 10):.3f}] | "
              f"{u.mean() if len(u) else float('nan'):.3f} | {wins} ({100 * wins / max(len(sel), 1):.0f} %) |")
    sp = np.array(res["spent"]) / budget
    print(f"\n(these missions spent {100 * sp.mean():.1f} % of the budget on {loc}, [{100 * sp.min():.0f}, "
          f"{100 * sp.max():.0f}])\n")


def shares(pack: Path, planners: list[str], seeds: int, budget: float, jobs: int, outdir: Path) -> list[dict]:
    from geoplan.experiments import load_experiment, run_experiment
    from geoplan.experiments.results import read_results

    policies = {POLICIES[p][0]: POLICIES[p][1] for p in planners}
    spec = {"geoplan-experiment": 1, "name": "sensor-balance", "pack": str(pack.resolve()), "policies": policies,
            "budgets": [budget], "trials": seeds, "seed": 0}
    outdir.mkdir(parents=True, exist_ok=True)
    path = outdir / "spec.yaml"
    path.write_text(json.dumps(spec, indent=1) + "\n", encoding="utf-8")  # JSON is YAML
    wall, cpu = time.perf_counter(), time.process_time()
    run_experiment(load_experiment(path), outdir, workers=jobs, resume=True, report=False, progress=False)
    print(f"(part 2: {time.perf_counter() - wall:.0f} s wall in this run; rows in {outdir / 'results.jsonl'})\n")
    return read_results(outdir / "results.jsonl")[0]


def print_shares(rows: list[dict], budget: float, seeds: int) -> None:
    print(f"## Budget per sensor ({seeds} missions per planner, seeds 0-{seeds - 1}, budget {budget:g})\n")
    print("| planner | sensor | share of budget: mean [min, max] | readings per mission: mean | information gain, bits: "
          "mean (sd) | CPU s per mission: mean [max] |")
    print("|---|---|---|---|---|---|")
    by: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("error"):
            print(f"(failed: {r['policy']} trial {r['trial']}: {r['error']})")
            continue
        by.setdefault(r["policy"], []).append(r)
    for policy, rs in by.items():
        sensors = sorted({s for r in rs for s in r["spent"]})
        ig = np.array([r["information_gain"] for r in rs])
        cpu = np.array([r["cpu_seconds"] for r in rs])
        for k, s in enumerate(sensors):
            share = np.array([r["spent"].get(s, 0.0) / r["budget"] for r in rs])
            n = np.array([r["readings"].get(s, 0) for r in rs])
            tail = f" {ig.mean():.2f} ({ig.std(ddof=1) if len(ig) > 1 else 0:.2f}) | {cpu.mean():.1f} [{cpu.max():.1f}] |" \
                if k == 0 else " | |"
            print(f"| {policy} | {s} | {100 * share.mean():.1f} % [{100 * share.min():.0f}, {100 * share.max():.0f}] | "
                  f"{n.mean():.1f} |{tail}")
    print()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pack", default=str(ROOT / "domains" / "mars"))
    ap.add_argument("--gain-seeds", type=int, default=10)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--budget", type=float, default=100)
    ap.add_argument("--planners", nargs="+", default=["greedy", "mcts", "random", "fixed"], choices=sorted(POLICIES))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--trace-seeds", type=int, default=10)
    ap.add_argument("--no-share", action="store_true", help="part 1 only")
    ap.add_argument("--no-gains", action="store_true", help="part 2 only")
    ap.add_argument("-o", "--output", help="folder of part 2's results (default: a temporary one; reused with --resume)")
    args = ap.parse_args(argv)
    pack = Path(args.pack)
    print(f"pack {pack}; load {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}\n")
    if not args.no_gains:
        t = time.perf_counter()
        print_gains(gains(pack, args.gain_seeds, args.samples), args.gain_seeds, args.samples)
        print(f"(part 1: {time.perf_counter() - t:.0f} s wall)\n")
        if args.trace_seeds > 0:
            t = time.perf_counter()
            res, rows = trace(pack, args.trace_seeds, args.budget)
            print_trace(res, rows, args.trace_seeds, args.budget)
            print(f"(part 1b: {time.perf_counter() - t:.0f} s wall)\n")
    if not args.no_share:
        out = Path(args.output or tempfile.mkdtemp(prefix="sensor_balance-"))
        print_shares(shares(pack, args.planners, args.seeds, args.budget, args.jobs, out), args.budget, args.seeds)


if __name__ == "__main__":
    main()
