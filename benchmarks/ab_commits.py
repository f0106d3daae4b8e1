"""Speed of two revisions of geoplan side by side, in the same run: before and after a change.

Run:  python benchmarks/ab_commits.py --before REV [--after REV] [--rounds 10] [--measures a,b]

Each revision is exported with ``git archive`` into a temporary folder (``--after`` defaults to
the working tree itself; a revision that names a folder is that source tree, as it is, for
trying a change before committing it), and each measurement runs in a fresh process that imports that
revision's ``knowledge`` and ``geoplan`` (its own numba cache, keyed by content).  The
processes alternate, before / after / before / ..., so that a change of the machine's speed
during the run falls on both sides; the first round of each side compiles or loads its cache
and is not counted.  What each process measures, through the public API only, with the code
of this file (the same on both sides):

- ``mcts_mars``, ``mcts_plant``: MCTS iterations per CPU second at the start of the 40 x 40
  Mars mission (tree engine) and of the two-parent plant mission (general engine,
  benchmarks/models/plant-mission.yaml), 100 iterations, seeds 0-2, mean;
- ``view_tree``, ``view_cluster``: the median CPU milliseconds of folding a camera view in and
  converging (``assimilate`` then ``converge()``), 30 views of a Random planner's Mars mission
  (seed 1), on each engine;
- ``batch``: rock readings per CPU second through ``instance_handles`` / ``update_handles``
  on a 40 x 40 Mars belief holding 4 rocks per cell (tree engine).

Printed per measure: the median of the counted rounds on each side, the after / before ratio
of the medians (speeds: above 1 is faster after; times: below 1 is faster after), the mean
per-round ratio with its standard error, and the load average before and after.
``--measures mcts_mars,batch`` runs only those (the default is all five).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
#: measure name -> True when larger is faster
MEASURES = {"mcts_mars": True, "mcts_plant": True, "view_tree": False, "view_cluster": False, "batch": True}


# -- one process: the measures of the source tree at ``root`` -------------------------------------
def _mcts_rate(mission: Any, seeds: int = 3, iterations: int = 100) -> float:
    from geoplan.planners import MissionState, make_planner
    from geoplan.sensors import RoverMap
    from geoplan.simulate import mission_rngs, start_pose
    from knowledge.inference import new_belief

    rates = []
    for seed in range(seeds):
        rngs = mission_rngs(seed)
        pose = start_pose(mission, rngs["start"])
        belief = new_belief(mission.model, mission.rows, mission.cols, capacity=4096)
        state = MissionState(mission, pose, mission.budget, belief,
                             RoverMap(mission.rows, mission.cols, mission.subgrid))
        if seed == 0:
            make_planner("mcts", mission, np.random.default_rng(0), iterations=3).plan(state)
        planner: Any = make_planner("mcts", mission, rngs["planner"], iterations=iterations)
        c = time.process_time()
        planner.plan(state)
        c = time.process_time() - c
        if planner.diagnostics()["rollout"] != "compiled":
            raise SystemExit(f"{mission.name}: MCTS did not run compiled rollouts")
        rates.append(planner.diagnostics()["iterations"] / c)
    return float(np.mean(rates))


def _view_ms(root: Path, engine: str, views: int = 30, seed: int = 1) -> float:
    # the loop of bench_belief.view_convergence, kept here so that both sides run the same code
    from geoplan.mission import load_mission
    from geoplan.planners import MissionState, make_planner
    from geoplan.rover import apply_motion
    from geoplan.sensors import RoverMap, assimilate, observe_world
    from geoplan.simulate import mission_rngs, start_pose
    from geoplan.world import generate_world
    from knowledge.inference import new_belief

    mission = load_mission(root / "domains" / "mars")
    rngs = mission_rngs(seed)
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, rngs["world"], mission.regions)
    pose = start_pose(mission, rngs["start"])
    belief = new_belief(mission.model, mission.rows, mission.cols, engine=engine)
    rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
    agent = make_planner("random", mission, rngs["planner"])
    budget = 10_000.0
    cpus: list[float] = []
    while len(cpus) <= views:
        action = agent.plan(MissionState(mission, pose, budget, belief, rmap, len(cpus)))
        pose = apply_motion(pose, action.motion)
        budget -= mission.cost(action)
        if action.sensor != "camera":
            continue
        obs = observe_world(world, mission.sensors["camera"], pose, rmap, rngs["sensors"])
        c = time.process_time()
        assimilate(belief, rmap, obs)
        belief.converge()
        cpus.append(time.process_time() - c)
    return float(np.median(cpus[1:]) * 1e3)


def _batch_rate(root: Path, n: int = 100_000, rocks: int = 4) -> float:
    import knowledge
    from knowledge.inference import new_belief

    model = knowledge.load(root / "domains" / "mars")
    belief = new_belief(model, 40, 40, engine="tree", capacity=40 * 40 * (rocks + 1))
    members = []
    for r in range(40):
        for q in range(40):
            for k in range(rocks):
                belief.add_instance("rock", (r, q))
                members.append(((r, q), k))
    rng = np.random.default_rng(0)
    handles = belief.instance_handles("rock", [members[k] for k in rng.integers(0, len(members), n)])
    values = rng.integers(0, 3, size=(3, n))
    belief.copy().update_handles("Z_colour", handles[:10], values[2, :10])  # compile outside the timing
    c = time.process_time()
    for f, v in zip(("Z_circularity", "Z_size", "Z_colour"), values):
        belief.update_handles(f, handles, v)
    return 3 * n / (time.process_time() - c)


def child(root: Path, measures: list[str]) -> dict[str, float]:
    sys.path.insert(0, str(root))
    warnings.filterwarnings("ignore")
    from geoplan.mission import load_mission

    import knowledge

    if not Path(knowledge.__file__).resolve().is_relative_to(root.resolve()):
        raise SystemExit(f"imported {knowledge.__file__}, not the source at {root}")
    run = {
        "mcts_mars": lambda: _mcts_rate(load_mission(root / "domains" / "mars")),
        "mcts_plant": lambda: _mcts_rate(load_mission(root / "benchmarks" / "models" / "plant-mission.yaml")),
        "view_tree": lambda: _view_ms(root, "tree"),
        "view_cluster": lambda: _view_ms(root, "cluster"),
        "batch": lambda: _batch_rate(root),
    }
    return {name: run[name]() for name in measures}


# -- the driver -----------------------------------------------------------------------------------
def export(rev: str, folder: Path) -> Path:
    """The tree of ``rev`` in ``folder`` (``git archive``); ``.`` is the working tree itself, and
    a ``rev`` that names a folder is that folder, as it is."""
    if rev == ".":
        return REPO
    if Path(rev).is_dir():
        return Path(rev).resolve()
    folder.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def run_child(root: Path, measures: list[str]) -> dict[str, float]:
    out = subprocess.run([sys.executable, __file__, "--child", str(root), "--measures", ",".join(measures)],
                         check=True, capture_output=True, text=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="git revision before the change")
    ap.add_argument("--after", default=".", help="git revision after it (default: the working tree)")
    ap.add_argument("--rounds", type=int, default=10, help="counted rounds (one more, first, is not counted)")
    ap.add_argument("--measures", default=",".join(MEASURES), help="which measures, comma-separated (default: all)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    measures = [m for m in args.measures.split(",") if m]
    unknown = sorted(set(measures) - set(MEASURES))
    if unknown or not measures:
        ap.error(f"--measures: unknown {', '.join(unknown) or '(none given)'}; choose from {', '.join(MEASURES)}")
    if args.child:
        print(json.dumps(child(Path(args.child), measures)))
        return
    if not args.before:
        ap.error("--before REV is required")
    with tempfile.TemporaryDirectory() as tmp:
        roots = {"before": export(args.before, Path(tmp) / "before"), "after": export(args.after, Path(tmp) / "after")}
        revs = {"before": args.before, "after": args.after if args.after != "." else "working tree"}
        print(f"before: {revs['before']}; after: {revs['after']}; {args.rounds} counted rounds, "
              f"alternating processes; load {os.getloadavg()[0]:.2f} (1-minute average)")
        got: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
        for k in range(args.rounds + 1):
            for side in (("before", "after") if k % 2 == 0 else ("after", "before")):
                m = run_child(roots[side], measures)
                if k > 0:
                    got[side].append(m)
            print(f"  round {k}{' (not counted)' if k == 0 else ''} done, load {os.getloadavg()[0]:.2f}", flush=True)
    print(f"{'measure':14s} {'before':>12s} {'after':>12s} {'after/before':>13s}  per-round ratio")
    for name in measures:
        faster_up = MEASURES[name]
        b = np.array([m[name] for m in got["before"]])
        a = np.array([m[name] for m in got["after"]])
        r = a / b
        se = r.std(ddof=1) / np.sqrt(len(r)) if len(r) > 1 else float("nan")
        unit = "/CPU s" if faster_up else " ms CPU"
        print(f"{name:14s} {np.median(b):12,.2f} {np.median(a):12,.2f} {np.median(a) / np.median(b):13.3f}  "
              f"{r.mean():.3f} +- {se:.3f}   ({unit.strip()}; {'higher' if faster_up else 'lower'} is faster)")
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
