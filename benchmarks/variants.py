"""Model variants for the rollout benchmarks and tests: Mars with a density given the target.

``mars_density_mission(folder)`` writes the Mars pack into ``folder`` with one change, the
rocks' density given L (3, 4 and 5 rocks per cell on average for desert, riverbed and
crater), and returns the mission file.  The plant model's variant is a file of its own
(``benchmarks/models/plant-density.yaml``).
"""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_CONSTANT = "      probability: 0.01\n"
_GIVEN_L = "      given: L\n      probability: {desert: 0.0075, riverbed: 0.01, crater: 0.0125}\n"


def mars_density_mission(folder: str | Path) -> Path:
    """The Mars mission, its rock density given the target L, written into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    src = ROOT / "domains" / "mars"
    text = (src / "knowledge.yaml").read_text()
    if text.count(_CONSTANT) != 1:
        raise RuntimeError("domains/mars/knowledge.yaml no longer has the constant density this variant replaces")
    (folder / "knowledge.yaml").write_text(text.replace(_CONSTANT, _GIVEN_L))
    shutil.copy(src / "mission.yaml", folder / "mission.yaml")
    return folder / "mission.yaml"
