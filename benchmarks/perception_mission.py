"""A perception-in-the-loop mission beside the same mission with ideal readings.

Run:  python benchmarks/perception_mission.py [--planner greedy] [--budget 20] [--seeds 1-3]

For each seed the built-in Mars mission is played twice with the same world, start and
planner seed: once with ideal readings (drawn from the sensor models of the knowledge file,
``geoplan simulate mars``), once with the rendering camera (``geoplan simulate mars --camera
render``: the camera renders each image of the world and perception reads it; the UV sensor
renders the ground under UV light).  The information gain and accuracy score of each are
printed, with the wall time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geoplan.mission import load_mission  # noqa: E402
from geoplan.perception import Perception, load_perception, render_observer  # noqa: E402
from geoplan.simulate import run_mission  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planner", default="greedy")
    ap.add_argument("--budget", type=float, default=20)
    ap.add_argument("--seeds", default="1-3")
    args = ap.parse_args(argv)
    lo, _, hi = args.seeds.partition("-")
    pack = ROOT / "domains" / "mars"
    mission = load_mission(pack).with_budget(args.budget)
    perception = Perception(load_perception(pack, mission.model))
    rows = []
    for seed in range(int(lo), int(hi or lo) + 1):
        for camera in ("ideal", "render"):
            t = time.perf_counter()
            observe = render_observer(perception) if camera == "render" else None
            f = run_mission(mission, args.planner, seed, observe=observe).log["final"]
            rows.append({"seed": seed, "camera": camera, "information_gain": round(f["information_gain"], 3),
                         "accuracy": round(f["accuracy"], 2), "uniform_accuracy": round(f["uniform_accuracy"], 2),
                         "steps": f["steps"], "rocks_seen": f["instances_seen"],
                         "wall_seconds": round(time.perf_counter() - t, 1)})
            print(json.dumps(rows[-1]), flush=True)
    for camera in ("ideal", "render"):
        sel = [r for r in rows if r["camera"] == camera]
        print(f"{camera:>6}: mean information gain {sum(r['information_gain'] for r in sel) / len(sel):.3f} bits, "
              f"mean accuracy {sum(r['accuracy'] for r in sel) / len(sel):.2f} over {len(sel)} seeds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
