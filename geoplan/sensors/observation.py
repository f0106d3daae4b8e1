"""What a sensor reading produced (:class:`Observation`), and its JSON form for the on-board commands."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import GeoplanError

__all__ = ["Observation", "InstanceReading", "observation_to_json", "observation_from_json"]


@dataclass(frozen=True)
class InstanceReading:
    """The readings of one instance: ``values[variable]`` is a state index."""

    plate: str
    pos: tuple[int, int]
    cell: tuple[int, int]
    values: dict[str, int]


@dataclass
class Observation:
    """What one sensor reading produced."""

    sensor: str
    cell: tuple[int, int]
    searched: dict[tuple[int, int], int] = field(default_factory=dict)
    covered: np.ndarray | None = None
    instances: list[InstanceReading] = field(default_factory=list)
    cell_values: dict[str, int] = field(default_factory=dict)
    #: readings of cell variables of the cells under a footprint: ((row, col), variable, state)
    cell_readings: list[tuple[tuple[int, int], str, int]] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary for the mission log."""
        out: dict[str, Any] = {"sensor": self.sensor}
        if self.cell_values:
            out["readings"] = dict(self.cell_values)
        if self.searched or self.instances:
            out["instances"] = len(self.instances)
            out["new_subcells"] = int(sum(self.searched.values()))
        if self.cell_readings:
            out["cells_read"] = len(self.cell_readings)
        return out


def observation_to_json(obs: Observation) -> dict[str, Any]:
    """A JSON-ready form of an observation (read back by :func:`observation_from_json`)."""
    return {
        "sensor": obs.sensor, "cell": list(obs.cell),
        "searched": [[r, c, n] for (r, c), n in obs.searched.items()],
        "covered": [] if obs.covered is None else obs.covered.tolist(),
        "instances": [{"plate": i.plate, "pos": list(i.pos), "cell": list(i.cell), "values": i.values}
                      for i in obs.instances],
        "cell_values": obs.cell_values,
        "cell_readings": [[list(c), v, int(x)] for c, v, x in obs.cell_readings],
    }


def observation_from_json(data: dict[str, Any]) -> Observation:
    """The observation of :func:`observation_to_json`."""
    try:
        return Observation(
            data["sensor"], (int(data["cell"][0]), int(data["cell"][1])),
            {(int(r), int(c)): int(n) for r, c, n in data.get("searched", [])},
            np.array(data.get("covered", []), dtype=np.int64).reshape(-1, 2),
            [InstanceReading(i["plate"], (int(i["pos"][0]), int(i["pos"][1])), (int(i["cell"][0]), int(i["cell"][1])),
                             {k: int(v) for k, v in i["values"].items()}) for i in data.get("instances", [])],
            {k: int(v) for k, v in data.get("cell_values", {}).items()},
            [((int(c[0]), int(c[1])), str(v), int(x)) for c, v, x in data.get("cell_readings", [])],
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise GeoplanError(f"not an observation: {exc!r} (expected the form geoplan writes)") from None
