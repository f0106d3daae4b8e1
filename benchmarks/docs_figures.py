"""Regenerate the figures of docs/figures.md and docs/mission.md (docs/img/).

Run:  python benchmarks/docs_figures.py [--only mars,agriculture,networks,agriculture-network]

- the Mars pack: ``geoplan simulate mars --planner greedy --seed 1 --figures all`` (the
  mission of docs/mission.md), written as ``docs/img/mission-<figure>.png`` and
  ``docs/img/mission-belief.gif``;
- the agriculture pack (domains/agriculture): ``geoplan simulate agriculture --planner greedy
  --seed 1 --figures all``, written as ``docs/img/agriculture-<figure>.png`` and
  ``docs/img/agriculture-belief.gif``;
- the template networks (``geoplan show``) of the Mars pack, the agriculture pack and the
  plant benchmark model, and the conventions figure of docs/mission.md (part ``networks``;
  part ``agriculture-network`` draws the agriculture pack's network alone).

Every figure comes from the command named; nothing is edited by hand.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMG = ROOT / "docs" / "img"
RUNS = {
    "mars": ("mars", "mission"),
    "agriculture": ("agriculture", "agriculture"),
}
NETWORKS = {"mars": "mars-network.png", "agriculture": "agriculture-network.png",
            str(ROOT / "benchmarks" / "models" / "plant.yaml"): "plant-network.png"}


def main(argv: list[str] | None = None) -> int:
    from geoplan.cli import main as geoplan
    from geoplan.report import FIGURE_FILES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="mars,agriculture,networks",
                    help="comma-separated parts to draw: mars, agriculture, networks (every network and the "
                         "conventions figure), agriculture-network (that network alone)")
    args = ap.parse_args(argv)
    parts = set(args.only.split(","))
    known = set(RUNS) | {"networks", "agriculture-network"}
    if parts - known:
        ap.error(f"unknown part(s) {', '.join(sorted(parts - known))}; choose from {', '.join(sorted(known))}")
    IMG.mkdir(parents=True, exist_ok=True)
    for part, (source, prefix) in RUNS.items():
        if part not in parts:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / part
            status = geoplan(["simulate", source, "--planner", "greedy", "--seed", "1", "--figures", "all", "-q",
                              "-o", str(out)])
            if status:
                return status
            for name, file in FIGURE_FILES.items():
                target = IMG / (f"{prefix}-{file}" if name != "animation" else f"{prefix}-belief.gif")
                shutil.copyfile(out / file, target)
                print(f"wrote {target.relative_to(ROOT)}")
    if "networks" in parts or "agriculture-network" in parts:
        for source, file in NETWORKS.items():
            if "networks" not in parts and source != "agriculture":
                continue
            status = geoplan(["show", source, "-o", str(IMG / file), "--force"])
            if status:
                return status
    if "networks" in parts:
        from geoplan.plots.conventions import plot_conventions

        plot_conventions(IMG / "conventions.png")
        print(f"wrote {(IMG / 'conventions.png').relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
