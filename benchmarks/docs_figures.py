"""Regenerate the figures of docs/figures.md and docs/mission.md (docs/img/).

Run:  python benchmarks/docs_figures.py [--only mars,landcover,networks]

- the Mars pack: ``geoplan simulate mars --planner greedy --seed 1 --figures all`` (the
  mission of docs/mission.md), written as ``docs/img/mission-<figure>.png`` and
  ``docs/img/mission-belief.gif``;
- the landcover benchmark model (benchmarks/models/landcover-mission.yaml):
  ``geoplan simulate benchmarks/models/landcover-mission.yaml --planner greedy --seed 1
  --figures all``, written as ``docs/img/landcover-<figure>.png`` and ``landcover-belief.gif``;
- the template networks (``geoplan show``) of Mars, landcover and plant, and the
  conventions figure of docs/mission.md.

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
    "landcover": (str(ROOT / "benchmarks" / "models" / "landcover-mission.yaml"), "landcover"),
}
NETWORKS = {"mars": "mars-network.png", str(ROOT / "benchmarks" / "models" / "landcover.yaml"): "landcover-network.png",
            str(ROOT / "benchmarks" / "models" / "plant.yaml"): "plant-network.png"}


def main(argv: list[str] | None = None) -> int:
    from geoplan.cli import main as geoplan
    from geoplan.report import FIGURE_FILES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="mars,landcover,networks", help="comma-separated parts to draw")
    args = ap.parse_args(argv)
    parts = set(args.only.split(","))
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
    if "networks" in parts:
        for source, file in NETWORKS.items():
            status = geoplan(["show", source, "-o", str(IMG / file), "--force"])
            if status:
                return status
        from geoplan.plots.mission import plot_conventions

        plot_conventions(IMG / "conventions.png")
        print(f"wrote {(IMG / 'conventions.png').relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
