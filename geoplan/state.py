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

from knowledge.inference import AnyBelief, Belief, ClusterBelief

from .errors import StateError, WriteError
from .files import atomic_write
from .mission import Mission
from .sensors import RoverMap

__all__ = ["RoverState", "save_state", "load_state", "StateError", "fingerprint", "knowledge_digest",
           "mission_digest", "planner_settings", "planner_digest", "check_planner", "STATE_FORMAT"]


def _digest(*parts: Any) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part if isinstance(part, bytes) else repr(part).encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def knowledge_digest(mission: Mission) -> str:
    """A digest of the knowledge a saved belief depends on: every variable (states, parents,
    role, plate, kernel, table), every plate (with its density) and every sensor's readings."""
    model = mission.model
    parts: list[Any] = []
    for v in model.variables.values():
        parts += [(v.name, v.states, v.parents, v.role, v.plate, v.kernel, v.sensor),
                  np.ascontiguousarray(v.table, dtype=float).tobytes()]
    for pl in model.plates.values():
        d = pl.density
        parts += [(pl.name, pl.inside, None if d is None else d.given),
                  b"" if d is None else np.ascontiguousarray(d.probability, dtype=float).tobytes()]
    parts += [(s.name, s.readings) for s in model.sensors.values()]
    return _digest(*parts)


def mission_digest(mission: Mission) -> str:
    """A digest of the mission around the knowledge: grid, sub-grid, regions, start, motions,
    sensors, fixed pattern and obstacles (not the budget: the state keeps its own)."""
    obstacles = b"" if mission.obstacles is None else np.packbits(np.asarray(mission.obstacles, dtype=bool)).tobytes()
    return _digest((mission.rows, mission.cols, mission.subgrid, mission.regions, mission.start),
                   tuple(mission.motions), tuple(mission.sensors.items()), tuple(mission.fixed_pattern),
                   obstacles)


def planner_settings(name: str, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """The planner's name and its options as the planner gets them, the declared defaults filled
    in (so that ``samples=20`` and no option are the same settings for greedy)."""
    from .planners import planner_options
    from .planners.options import check_options

    declared = planner_options(name)
    checked = check_options(name, declared, dict(options or {}))
    full = {} if declared is None else {o.name: o.default for o in declared}
    full.update(checked)
    return {"name": name, "options": {k: full[k] for k in sorted(full)}}


def planner_digest(settings: dict[str, Any]) -> str:
    """A digest of :func:`planner_settings`."""
    return _digest(json.dumps(settings, sort_keys=True))


def fingerprint(mission: Mission, settings: dict[str, Any]) -> dict[str, str]:
    """What a state is made for, in three parts: the knowledge, the mission and the planner
    settings (each a digest, compared part by part so that a refusal says which differs)."""
    return {"knowledge": knowledge_digest(mission), "mission": mission_digest(mission),
            "planner": planner_digest(settings)}


#: Format version of state files; other versions are refused with a message.
#: 3: the fingerprint has three parts and the planner settings and the seed are kept (no
#: generator state: each decision's generator is derived from the seed and the step).
STATE_FORMAT = 3


def _settings_text(settings: dict[str, Any]) -> str:
    opts = ", ".join(f"{k}={v!r}" for k, v in settings.get("options", {}).items())
    return f"{settings.get('name')}" + (f" ({opts})" if opts else "")


@dataclass
class RoverState:
    """Everything the rover carries from one step to the next."""

    belief: AnyBelief
    rmap: RoverMap
    budget: float
    #: the mission's seed: decision k's planner generator is ``decision_rng(seed, k)``
    seed: int
    #: the planner's name and options (:func:`planner_settings`)
    planner: dict[str, Any]
    #: what the planner carries between steps (``get_state``), advanced by ``observe``
    planner_state: dict[str, Any] = field(default_factory=dict)
    log: list[dict[str, Any]] = field(default_factory=list)
    initial_entropy: float = 0.0
    mission: str = ""
    #: what the state was made for (:func:`fingerprint`): knowledge, mission and planner digests
    fingerprint: dict[str, str] = field(default_factory=dict)
    #: the pose before the first step ([x, y, heading]; None before it)
    start: list[int] | None = None


def check_planner(state: RoverState, settings: dict[str, Any], where: str | Path = "") -> None:
    """Refuse ``settings`` unless they are those the state was made for."""
    if planner_digest(settings) != state.fingerprint.get("planner"):
        raise StateError(f"{where}: the planner settings differ: this state was made for planner "
                         f"{_settings_text(state.planner)}, not {_settings_text(settings)}; plan with the "
                         "state's planner (leave out --planner and --option), or start a new state with "
                         "'geoplan init --planner ...'")


def save_state(state: RoverState, path: str | Path) -> None:
    """Write ``state`` to ``path`` (written to a temporary file first, so no work is lost)."""
    p = Path(path)
    meta = {
        "format": STATE_FORMAT, "engine": state.belief.engine,
        "mission": state.mission, "fingerprint": state.fingerprint, "budget": state.budget, "seed": state.seed,
        "planner": state.planner, "planner_state": state.planner_state, "log": state.log,
        "initial_entropy": state.initial_entropy, "start": state.start,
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
        saved_for = meta["mission"]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise StateError(f"{p}: not a geoplan state file, or a damaged one ({type(exc).__name__}: {exc})") from None
    version = meta.get("format", 1)
    if version != STATE_FORMAT:
        raise StateError(f"{p}: this state file has format {version}; this version of geoplan reads format "
                         f"{STATE_FORMAT} only (the file is laid out differently): finish the mission with the "
                         "geoplan that started it, or start a new state with 'geoplan init'")
    if saved_for != mission.name:
        raise StateError(f"{p}: this state belongs to mission '{meta['mission']}', not '{mission.name}'")
    saved = meta.get("fingerprint")
    if not isinstance(saved, dict) or not all(isinstance(saved.get(k), str) for k in ("knowledge", "mission", "planner")):
        raise StateError(f"{p}: the state file has no valid fingerprint (damaged?); start a new one with 'geoplan init'")
    differs = []
    if saved["knowledge"] != knowledge_digest(mission):
        differs.append("the knowledge differs (a variable, state, parent, table, kernel, plate density or sensor "
                       "has changed)")
    if saved["mission"] != mission_digest(mission):
        m = meta.get("map", {})
        grid = (m.get("rows"), m.get("cols"), m.get("subgrid"))
        now = (mission.rows, mission.cols, mission.subgrid)
        detail = (f"its grid was {grid[0]}x{grid[1]} cells of {grid[2]} sub-cells, now {now[0]}x{now[1]} of {now[2]}"
                  if grid != now else "its motions, sensors, fixed pattern, obstacles, start or regions have changed")
        differs.append(f"the mission differs ({detail})")
    if differs:
        raise StateError(f"{p}: this state was made for other settings than mission '{mission.name}' has now: "
                         + "; ".join(differs) + ". Finish the mission with the files that started it, or start "
                         "a new state with 'geoplan init'")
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
    return RoverState(belief, rmap, float(meta["budget"]), int(meta["seed"]), dict(meta["planner"]),
                      meta["planner_state"], meta["log"], float(meta["initial_entropy"]), meta["mission"],
                      dict(saved), meta.get("start"))
