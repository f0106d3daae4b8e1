"""Model variants for the rollout benchmarks and tests: Mars with a density given the target.

``mars_density_mission(folder)`` writes the Mars pack into ``folder`` with one change, the
rocks' constant density p replaced by one given L (0.75 p, p and 1.25 p for desert,
riverbed and crater: 3, 4 and 5 rocks per cell at the pack's p = 0.01), and returns the
mission file.  The plant model's variant is a file of its own
(``benchmarks/models/plant-density.yaml``).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: the rocks' constant density in the pack (``probability: p`` under ``density:``)
_CONSTANT = re.compile(r"^(      )probability: ([0-9.eE+-]+)[ \t]*$", re.M)


def mars_density_mission(folder: str | Path) -> Path:
    """The Mars mission, its rock density given the target L, written into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    src = ROOT / "domains" / "mars"
    text = (src / "knowledge.yaml").read_text()
    found = _CONSTANT.findall(text)
    if len(found) != 1:
        raise RuntimeError("domains/mars/knowledge.yaml no longer has the one constant density this variant replaces")
    p = float(found[0][1])

    def given_l(m: re.Match) -> str:
        return (f"{m.group(1)}given: L\n{m.group(1)}probability: "
                f"{{desert: {0.75 * p:g}, riverbed: {p:g}, crater: {1.25 * p:g}}}")

    (folder / "knowledge.yaml").write_text(_CONSTANT.sub(given_l, text))
    shutil.copy(src / "mission.yaml", folder / "mission.yaml")
    return folder / "mission.yaml"
