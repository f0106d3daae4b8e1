"""The rover's on-board state in one file: belief, map, planner state, budget and log.

A real rover runs the loop one step at a time (``geoplan init``, then ``geoplan plan`` and
``geoplan observe`` in turn) with the same code as the simulator; this module saves and loads
what has to survive between the steps.  The file is a compressed ``.npz`` archive.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from knowledge.errors import GeoplanError
from knowledge.inference import AnyBelief, Belief, ClusterBelief

from .files import WriteError, atomic_write
from .mission import Mission
from .sensors import RoverMap

__all__ = ["RoverState", "save_state", "load_state", "StateError", "fingerprint"]


def fingerprint(mission: Mission) -> str:
    """A digest of what a saved belief depends on: the grid, the sub-grid and the knowledge."""
    h = hashlib.sha256(f"{mission.rows}x{mission.cols}/{mission.subgrid}".encode())
    for v in mission.model.variables.values():
        h.update(f"{v.name}|{v.plate}|{v.parents}|{v.states}|{v.kernel}".encode())
        h.update(np.ascontiguousarray(v.table).tobytes())
    return h.hexdigest()[:16]


class StateError(GeoplanError, ValueError):
    """A state file is missing, unreadable or belongs to another mission."""


#: Format version of state files; other versions are refused with a message.
STATE_FORMAT = 2

@dataclass
class RoverState:
    """Everything the rover carries from one step to the next."""

    belief: AnyBelief
    rmap: RoverMap
    budget: float
    planner_rng: dict[str, Any]
    planner_state: dict[str, Any] = field(default_factory=dict)
    log: list[dict[str, Any]] = field(default_factory=list)
    initial_entropy: float = 0.0
    mission: str = ""
    #: what the state was made for: grid, sub-grid and the knowledge's variables and tables
    fingerprint: str = ""


def save_state(state: RoverState, path: str | Path) -> None:
    """Write ``state`` to ``path`` (written to a temporary file first, so no work is lost)."""
    p = Path(path)
    meta = {
        "format": STATE_FORMAT, "engine": state.belief.engine,
        "mission": state.mission, "fingerprint": state.fingerprint, "budget": state.budget, "planner_rng": state.planner_rng,
        "planner_state": state.planner_state, "log": state.log, "initial_entropy": state.initial_entropy,
        "map": {"rows": state.rmap.rows, "cols": state.rmap.cols, "subgrid": state.rmap.subgrid,
                "known": [[k[0], k[1], k[2], v] for k, v in state.rmap.known.items()],
                "by_cell": [[k[0], list(k[1]), [list(q) for q in v]] for k, v in state.rmap.by_cell.items()]},
    }
    arrays = {f"belief_{k}": v for k, v in state.belief.to_arrays().items()}
    arrays["searched"] = np.packbits(state.rmap.searched)
    arrays["meta"] = np.array(json.dumps(meta))
    try:
        atomic_write(p, lambda fh: np.savez_compressed(fh, **arrays), "state file")  # type: ignore[arg-type]
    except WriteError as exc:
        raise StateError(str(exc)) from None


def load_state(path: str | Path, mission: Mission) -> RoverState:
    """Read a state file written by :func:`save_state` for ``mission``."""
    p = Path(path)
    if not p.is_file():
        raise StateError(f"{p}: no such state file (create one with 'geoplan init')")
    try:
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays["meta"]))
        saved_for = (meta["mission"], meta.get("fingerprint", ""))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise StateError(f"{p}: not a geoplan state file, or a damaged one ({type(exc).__name__}: {exc})") from None
    version = meta.get("format", 1)
    if version != STATE_FORMAT:
        raise StateError(f"{p}: this state file has format {version}; this version of geoplan reads format "
                         f"{STATE_FORMAT} only (its belief is kept differently): finish the mission with the "
                         "geoplan that started it, or start a new state with 'geoplan init'")
    if saved_for[0] != mission.name:
        raise StateError(f"{p}: this state belongs to mission '{meta['mission']}', not '{mission.name}'")
    if saved_for[1] and saved_for[1] != fingerprint(mission):
        raise StateError(f"{p}: this state was made for another grid or other knowledge than mission "
                         f"'{mission.name}' has now; start a new one with 'geoplan init'")
    engines: dict[str, Any] = {"tree": Belief, "cluster": ClusterBelief}
    engine = engines.get(meta.get("engine", ""))
    if engine is None:
        raise StateError(f"{p}: unknown belief engine {meta.get('engine')!r} in the state file")
    belief = engine.from_arrays(mission.model, {k[len("belief_"):]: v for k, v in arrays.items()
                                                if k.startswith("belief_")})
    m = meta["map"]
    rmap = RoverMap(m["rows"], m["cols"], m["subgrid"])  # its __post_init__ sets up an empty map
    rmap.searched = np.unpackbits(arrays["searched"])[: rmap.searched.size].reshape(rmap.searched.shape).astype(bool)
    rmap.known = {(k[0], int(k[1]), int(k[2])): int(k[3]) for k in m["known"]}
    rmap.by_cell = {(k[0], tuple(k[1])): [tuple(q) for q in k[2]] for k in m["by_cell"]}
    return RoverState(belief, rmap, float(meta["budget"]), meta["planner_rng"], meta["planner_state"], meta["log"],
                      float(meta["initial_entropy"]), meta["mission"])
