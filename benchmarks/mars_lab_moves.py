"""Where the planners drive in the Mars Lab yard (domains/mars_lab): does Greedy get stuck?

Run:  python benchmarks/mars_lab_moves.py [--trials 10]

Plays the seeds 0..trials-1 of ``domains/mars_lab/experiments/table3.yaml`` (budget 30) with
Greedy (20 samples), MCTS-50 (Cp 0.1) and Random, and prints per planner the distinct cells
visited per mission, the share of steps that are rotations on the spot, and the share of
steps that end in a pocket cell (a free cell with obstacles or the yard's wall on two or
more of its four sides). The paper's Greedy "often got stuck in local minima" in the
concave areas of the lab's occupancy map (Section VI).
"""

from __future__ import annotations

import argparse

import numpy as np

from geoplan.mission import load_mission
from geoplan.simulate import run_mission


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    args = ap.parse_args()
    m = load_mission("mars_lab")
    assert m.obstacles is not None
    occ = np.pad(m.obstacles, 1, constant_values=True)
    sides = occ[:-2, 1:-1].astype(int) + occ[2:, 1:-1] + occ[1:-1, :-2] + occ[1:-1, 2:]
    pocket = (sides >= 2) & ~m.obstacles
    rotations = {mo.name for mo in m.motions if mo.advance == 0}
    print(f"pocket cells: {int(pocket.sum())} of {int((~m.obstacles).sum())} free cells")
    for planner, opts in [("greedy", {"samples": 20}), ("mcts", {"iterations": 50, "cp": 0.1}), ("random", {})]:
        cells: list[int] = []
        rot = inpocket = steps = 0
        for seed in range(args.trials):
            r = run_mission(m, planner, seed, opts)
            cells.append(len({(p.x, p.y) for p in r.path}))
            for s in r.log["steps"]:
                steps += 1
                rot += s["action"].split("+")[0] in rotations
                x, y, _ = s["pose"]
                inpocket += bool(pocket[y, x])
        print(f"{planner}: distinct cells visited per mission {np.mean(cells):.1f} (min {min(cells)}, max {max(cells)}); "
              f"rotations {rot / steps:.0%} of {steps} steps; steps ending in a pocket cell {inpocket / steps:.0%}")


if __name__ == "__main__":
    main()
