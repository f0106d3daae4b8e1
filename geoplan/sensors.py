"""Sensors: readings from the ground truth, or sampled from the belief for planning.

The same code serves both: a sensor decides *what* a reading covers (the instances inside a
footprint, or the rover's own cell) and asks a *source* for the values — the world (readings
drawn through the sensor model from the true states) or the belief (readings drawn from the
belief's predictive, each folded in before the next is drawn, docs/model.md section 12).

The rover's map (:class:`RoverMap`) remembers which sub-cells it has searched and which
instance each sub-cell holds, so that a rock seen twice is recognised as the same rock.
"""

from __future__ import annotations

from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ContextManager, Iterator, Protocol, runtime_checkable

import numpy as np

from knowledge import KnowledgeModel
if TYPE_CHECKING:  # pragma: no cover - the engine (numba) loads only where beliefs are built
    from knowledge.inference import AnyBelief
from knowledge.language import CELL

from .footprint import Footprint, footprint_subcells, inside_footprint
from .rover import Pose
from .world import World

__all__ = ["SensorSpec", "mission_engine", "RoverMap", "Observation", "InstanceReading", "Coverage", "coverage", "observe_world",
           "observe_belief", "assimilate", "observation_to_json", "observation_from_json"]


@dataclass(frozen=True)
class SensorSpec:
    """A sensor of a mission: which knowledge sensor it is, what it covers and what it costs.

    ``kind`` is ``footprint`` (a remote sensor reading the instances inside ``footprint``, and
    the cell variables of every location cell under it) or ``local`` (reading the cell
    variables of the rover's own cell).  A cell under a footprint is read when at least
    ``cell_coverage`` of its sub-cells lie inside (docs/model.md section 4).
    """

    name: str
    reads: str
    kind: str
    cost: float
    footprint: Footprint | None = None
    detection: float = 1.0
    false_detection: float = 0.0
    #: how a location cell the footprint covers in part counts when the sensor reads a cell
    #: variable: ``any``, ``centre`` or ``fraction>=X`` (docs/model.md section 10.4)
    cell_coverage: str | None = None


def mission_engine(model: KnowledgeModel, sensors: "dict[str, SensorSpec]", engine: str = "auto") -> str:
    """The belief engine for a mission: ``engine``, except that ``auto`` takes the general
    engine when a sensor may see clutter on a plate whose density depends on a cell variable
    (the tree engine weighs clutter only under a constant density, docs/model.md section 10.3)."""
    if engine != "auto":
        return engine
    for spec in sensors.values():
        if spec.kind != "footprint" or spec.false_detection <= 0.0 or spec.reads not in model.sensors:
            continue
        for r in model.sensors[spec.reads].readings:
            plate = model.plates.get(model.variables[r].plate)
            dens = getattr(plate, "density", None)
            if dens is not None and dens.given is not None and not np.all(dens.probability == dens.probability[0]):
                return "cluster"
    return engine


@dataclass
class RoverMap:
    """What the rover knows of where things are: searched sub-cells and recognised instances."""

    rows: int
    cols: int
    subgrid: int
    searched: np.ndarray = field(init=False)
    #: belief instance index of each recognised instance, by (plate, sx, sy)
    known: dict[tuple[str, int, int], int] = field(default_factory=dict)
    #: positions of the recognised instances of each (plate, cell)
    by_cell: dict[tuple[str, tuple[int, int]], list[tuple[int, int]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.searched = np.zeros((self.rows * self.subgrid, self.cols * self.subgrid), dtype=bool)
        self._undo: list | None = None

    def copy(self) -> "RoverMap":
        new = RoverMap.__new__(RoverMap)
        new.rows, new.cols, new.subgrid = self.rows, self.cols, self.subgrid
        new._undo = None
        new.searched = self.searched.copy()
        new.known = dict(self.known)
        new.by_cell = {k: list(v) for k, v in self.by_cell.items()}
        return new

    def recognise(self, belief: AnyBelief, plate: str, pos: tuple[int, int], cell: tuple[int, int]) -> int:
        """The belief's index of the instance at ``pos``, adding it to the belief when new."""
        key = (plate, pos[0], pos[1])
        if key not in self.known:
            self.known[key] = belief.add_instance(plate, cell)
            self.by_cell.setdefault((plate, cell), []).append(pos)
            if self._undo is not None:
                self._undo.append(("known", key, (plate, cell)))
        return self.known[key]

    def mark_searched(self, sub: np.ndarray) -> None:
        """Mark sub-cells ``(sx, sy)`` (shape (n, 2)) as searched."""
        if not len(sub):
            return
        if self._undo is not None:
            fresh = sub[~self.searched[sub[:, 1], sub[:, 0]]]
            if len(fresh):
                self._undo.append(("searched", fresh, None))
        self.searched[sub[:, 1], sub[:, 0]] = True

    @contextmanager
    def trial(self) -> Iterator["RoverMap"]:
        """Like :meth:`Belief.trial`: everything marked or recognised inside is forgotten on leaving."""
        if self._undo is not None:
            raise ValueError("map trials do not nest")
        self._undo = []
        try:
            yield self
        finally:
            undo, self._undo = self._undo, None
            for kind, a, b in reversed(undo):
                if kind == "searched":
                    self.searched[a[:, 1], a[:, 0]] = False
                else:
                    del self.known[a]
                    lst = self.by_cell[b]
                    lst.pop()
                    if not lst:
                        del self.by_cell[b]

    def known_in_view(self, plate: str, pose: Pose, fp: Footprint, cells: list[tuple[int, int]]) -> list[tuple[int, int]]:
        """Positions of recognised instances of ``plate`` inside the footprint (cells: those it touches)."""
        out: list[tuple[int, int]] = []
        for cell in cells:
            pts = self.by_cell.get((plate, cell))
            if pts:
                arr = np.array(pts, dtype=np.int64)
                out.extend(pts[k] for k in np.nonzero(inside_footprint(pose, fp, self.subgrid, arr))[0])
        return out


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

    def summary(self) -> dict:
        """A JSON-ready summary for the mission log."""
        out: dict = {"sensor": self.sensor}
        if self.cell_values:
            out["readings"] = dict(self.cell_values)
        if self.searched or self.instances:
            out["instances"] = len(self.instances)
            out["new_subcells"] = int(sum(self.searched.values()))
        if self.cell_readings:
            out["cells_read"] = len(self.cell_readings)
        return out


def observation_to_json(obs: Observation) -> dict:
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


def observation_from_json(data: dict) -> Observation:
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
        from knowledge.errors import GeoplanError

        raise GeoplanError(f"not an observation: {exc!r} (expected the form geoplan writes)") from None


@runtime_checkable
class _Deferring(Protocol):
    """A belief that can fold several readings in and propagate once (the general engine)."""

    def deferred(self) -> ContextManager[object]: ...


def _readings_of(model: KnowledgeModel, sensor: str, plate: str) -> list[str]:
    return [r for r in model.sensors[sensor].readings if model.variables[r].plate == plate]


def read_cells(spec: SensorSpec, sub: np.ndarray, subgrid: int, cols: int) -> list[tuple[int, int]]:
    """The location cells a footprint reads, by the sensor's ``cell_coverage`` rule
    (docs/model.md section 10.4): ``any`` sub-cell in view, the cell's ``centre`` sub-cell in
    view, or a ``fraction>=X`` of its sub-cells in view.  ``sub``: the sub-cells in view,
    shape (n, 2) as (sx, sy); row-major order."""
    from .mission import parse_cell_coverage

    if not len(sub):
        return []
    rule = parse_cell_coverage(spec.cell_coverage or "fraction>=0.5") or ("fraction", 0.5)
    flat = (sub[:, 1] // subgrid) * cols + sub[:, 0] // subgrid
    if rule[0] == "centre":
        mid = subgrid // 2
        centre = (sub[:, 0] % subgrid == mid) & (sub[:, 1] % subgrid == mid)
        return [divmod(int(f), cols) for f in np.unique(flat[centre])]
    cells, counts = np.unique(flat, return_counts=True)
    need = rule[1] * subgrid * subgrid - 1e-9 if rule[0] == "fraction" else 1
    return [divmod(int(f), cols) for f, n in zip(cells, counts) if n >= need]


@dataclass
class Coverage:
    """What a footprint covers from a pose: every sub-cell in view, the cells it touches, the
    sub-cells not searched before (by cell), and the recognised instances in view (by plate,
    filled on first use)."""

    subcells: np.ndarray
    cells: list[tuple[int, int]]
    new: dict[tuple[int, int], np.ndarray]
    known: dict[str, list[tuple[int, int]]] = field(default_factory=dict)


def coverage(spec: SensorSpec, pose: Pose, rmap: RoverMap) -> Coverage:
    """The :class:`Coverage` of ``spec``'s footprint from ``pose`` given what ``rmap`` has searched."""
    assert spec.footprint is not None
    sub = footprint_subcells(pose, spec.footprint, rmap.subgrid, rmap.rows, rmap.cols)
    if not len(sub):
        return Coverage(sub, [], {})
    flat = (sub[:, 1] // rmap.subgrid) * rmap.cols + sub[:, 0] // rmap.subgrid
    cells = [divmod(int(f), rmap.cols) for f in np.unique(flat)]
    fresh = ~rmap.searched[sub[:, 1], sub[:, 0]]
    new_sub, new_flat = sub[fresh], flat[fresh]
    order = np.argsort(new_flat, kind="stable")
    new_sub, new_flat = new_sub[order], new_flat[order]
    keys, starts = np.unique(new_flat, return_index=True)
    bounds = list(starts) + [len(new_flat)]
    new = {divmod(int(k), rmap.cols): new_sub[bounds[i]:bounds[i + 1]] for i, k in enumerate(keys)}
    return Coverage(sub, cells, new)


def _reading_probs(world: World, v, cell: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """P(reading | the true states of its parents in ``cell``); a kernel parent is taken from a
    window cell drawn with the kernel weights (docs/model.md section 2)."""
    idx = []
    for p in v.parents:
        src = cell
        if v.kernel is not None and v.kernel.radius > 0 and v.kernel.parent == p:
            cells, w = v.kernel.window(cell, world.rows, world.cols)
            src = cells[int(rng.choice(len(cells), p=w))]
        idx.append(int(world.cells[p][src]))
    return np.asarray(v.table[(slice(None),) + tuple(idx)], dtype=float)


def observe_world(world: World, spec: SensorSpec, pose: Pose, rmap: RoverMap, rng: np.random.Generator) -> Observation:
    """A reading of the ground truth (readings drawn through the sensor models)."""
    model = world.model
    obs = Observation(spec.name, pose.cell)
    if spec.kind == "local":
        for r in model.sensors[spec.reads].readings:
            v = model.variables[r]
            if v.plate != CELL:
                continue
            obs.cell_values[r] = int(rng.choice(v.card, p=_reading_probs(world, v, pose.cell, rng)))
        return obs
    cov = coverage(spec, pose, rmap)
    sub, per_cell = cov.subcells, cov.new
    obs.searched = {c: len(s) for c, s in per_cell.items()}
    obs.covered = sub
    creads = _readings_of(model, spec.reads, CELL)
    if creads:
        for cell in read_cells(spec, sub, rmap.subgrid, rmap.cols):
            for r in creads:
                v = model.variables[r]
                obs.cell_readings.append((cell, r, int(rng.choice(v.card, p=_reading_probs(world, v, cell, rng)))))
    for plate, table in world.instances.items():
        reads = _readings_of(model, spec.reads, plate)
        if not reads or not len(sub):
            continue
        idx = table.at[sub[:, 1], sub[:, 0]]
        for n in idx[idx >= 0]:
            if spec.detection < 1.0 and rng.random() >= spec.detection:
                continue
            values = {}
            for r in reads:
                v = model.variables[r]
                x = table.values[v.parents[0]][n]
                values[r] = int(rng.choice(v.card, p=v.table[:, x]))
            sx, sy = table.pos[n]
            obs.instances.append(InstanceReading(plate, (int(sx), int(sy)), (int(table.cell[n][0]), int(table.cell[n][1])),
                                                 values))
        if spec.false_detection > 0.0:
            for cell, subs in per_cell.items():
                empty = subs[table.at[subs[:, 1], subs[:, 0]] < 0]
                hit = empty[rng.random(len(empty)) < spec.false_detection]
                for sx, sy in hit:
                    values = {r: int(rng.integers(model.variables[r].card)) for r in reads}
                    obs.instances.append(InstanceReading(plate, (int(sx), int(sy)), cell, values))
    obs.instances.sort(key=lambda i: (i.pos[1], i.pos[0]))
    return obs


def assimilate(belief: AnyBelief, rmap: RoverMap, obs: Observation, spec: SensorSpec | None = None) -> float:
    """Fold an observation into the belief and the map; returns the entropy change (bits).

    New instances are added first, then each searched cell's count of new sub-cells is
    recorded (density evidence, under ``spec``'s detection rates: docs/model.md section
    10.3), then every instance's readings are folded in.  With a false-detection rate, each
    detection in a sub-cell searched for the first time may be clutter.
    """
    det, fdet = (1.0, 0.0) if spec is None or spec.kind != "footprint" else (spec.detection, spec.false_detection)
    dh = 0.0
    for r, value in obs.cell_values.items():
        dh += belief.update(r, obs.cell, value)
    for cell, r, value in obs.cell_readings:
        dh += belief.update(r, cell, value)
    # the density evidence counts the instances found in sub-cells searched for the first time
    # (with imperfect detection a rock missed before may turn up in one searched already)
    found: dict[tuple[str, tuple[int, int]], int] = {}
    first: set[int] = set()
    for j, inst in enumerate(obs.instances):
        if (inst.plate, inst.pos[0], inst.pos[1]) not in rmap.known and not rmap.searched[inst.pos[1], inst.pos[0]]:
            found[(inst.plate, inst.cell)] = found.get((inst.plate, inst.cell), 0) + 1
            first.add(j)
    keyed = [(inst, rmap.recognise(belief, inst.plate, inst.pos, inst.cell)) for inst in obs.instances]
    if fdet > 0.0:
        for j in sorted(first):
            inst, i = keyed[j]
            belief.may_be_clutter(inst.plate, inst.cell, i, det, fdet)
    if obs.covered is not None:
        rmap.mark_searched(obs.covered)
    for cell, n in obs.searched.items():
        for plate in belief.model.instance_plates:
            if (det, fdet) == (1.0, 0.0):
                dh += belief.survey(plate, cell, n, found=found.get((plate, cell), 0))
            else:
                dh += belief.survey(plate, cell, n, found=found.get((plate, cell), 0), detection=det,
                                    false_detection=fdet)
    # the readings of the view's instances in one propagation where the engine offers it (the
    # general engine converges once for the whole view instead of once per instance)
    h0 = belief.entropy()
    with (belief.deferred() if isinstance(belief, _Deferring) else nullcontext()):
        for inst, i in keyed:
            belief.update_view(inst.cell, inst.values, instance=i)
    return dh + belief.entropy() - h0


def observe_belief(belief: AnyBelief, rmap: RoverMap, spec: SensorSpec, pose: Pose, rng: np.random.Generator,
                   update_map: bool = True, cov: Coverage | None = None) -> tuple[Observation, float]:
    """A reading sampled from the belief, folded into ``belief`` (and ``rmap``) as it is drawn.

    Known instances in view are read from the predictive; each searched cell's new
    sub-cells hold a number of new instances drawn from the density model, placed uniformly
    among them.  With ``update_map=False`` the map is left as it was (a one-step look-ahead
    inside :meth:`Belief.trial` needs no copy of it; ``cov``, the footprint's
    :func:`coverage`, may be passed in when it is reused).  Returns the observation and the
    entropy change.
    """
    model = belief.model
    obs = Observation(spec.name, pose.cell)
    dh = 0.0
    if spec.kind == "local":
        reads = [r for r in model.sensors[spec.reads].readings if model.variables[r].plate == CELL]
        for r in reads:
            value = belief.sample_readings(pose.cell, [r], rng)[r]
            obs.cell_values[r] = value
            dh += belief.update(r, pose.cell, value)
        return obs, dh
    assert spec.footprint is not None
    if cov is None:
        cov = coverage(spec, pose, rmap)
    sub, per_cell, touched = cov.subcells, cov.new, cov.cells
    obs.searched = {c: len(s) for c, s in per_cell.items()}
    creads = [r for r in model.sensors[spec.reads].readings if model.variables[r].plate == CELL]
    if creads:
        for cell in read_cells(spec, sub, rmap.subgrid, rmap.cols):
            for r in creads:
                value = belief.sample_readings(cell, [r], rng)[r]
                obs.cell_readings.append((cell, r, value))
                dh += belief.update(r, cell, value)
    for plate in model.instance_plates:
        reads = _readings_of(model, spec.reads, plate)
        if not reads:
            continue
        members: list[tuple[tuple[int, int], int]] = []
        positions: list[tuple[int, int]] = []
        if plate not in cov.known:
            cov.known[plate] = rmap.known_in_view(plate, pose, spec.footprint, touched)
        for pos in cov.known[plate]:
            cell = (pos[1] // rmap.subgrid, pos[0] // rmap.subgrid)
            members.append((cell, rmap.known[(plate, pos[0], pos[1])]))
            positions.append(pos)
        cells = list(per_cell)
        perfect = spec.detection == 1.0 and spec.false_detection == 0.0
        clutter = np.zeros(len(cells), dtype=np.int64)
        if belief.has_density(plate) and cells and perfect:
            counts = belief.sample_instance_counts(plate, cells, [len(per_cell[c]) for c in cells], rng)
        elif belief.has_density(plate) and cells:  # docs/model.md section 10.3: misses and clutter
            counts, clutter = belief.sample_detections(plate, cells, [len(per_cell[c]) for c in cells], rng,
                                                       spec.detection, spec.false_detection)
        else:
            counts = np.zeros(len(cells), dtype=np.int64)
        is_clutter: list[bool] = [False] * len(members)
        for cell, k, kc in zip(cells, counts, clutter):
            subs = per_cell[cell]
            k_all = int(k) + int(kc)
            fresh: list[int] = []
            if update_map:
                for j in np.sort(rng.choice(len(subs), size=k_all, replace=False)):
                    pos = (int(subs[j][0]), int(subs[j][1]))
                    fresh.append(rmap.recognise(belief, plate, pos, cell))
                    positions.append(pos)
            else:  # a look-ahead: where the new instances lie does not matter
                fresh = belief.add_instances(plate, cell, k_all)
                positions.extend([(-1, -1)] * k_all)
            ghost = np.zeros(k_all, dtype=bool)
            if kc:  # which of the detections are clutter: kc of them, at random
                ghost[rng.choice(k_all, size=int(kc), replace=False)] = True
            for i, g in zip(fresh, ghost):
                if spec.false_detection > 0.0:
                    belief.may_be_clutter(plate, cell, i, spec.detection, spec.false_detection)
                members.append((cell, i))
                is_clutter.append(bool(g))
            # the count is given: instances met later in sub-cells searched before (a rock missed
            # by an imperfect sensor) were added to the cell too, and are no detection of these
            if perfect:
                dh += belief.survey(plate, cell, len(subs), found=k_all)
            else:
                dh += belief.survey(plate, cell, len(subs), found=k_all, detection=spec.detection,
                                    false_detection=spec.false_detection)
        if spec.false_detection > 0.0:
            # one instance at a time through update_view (the mixture of a possible clutter
            # detection is kept there); clutter readings are uniform over their states
            values = np.zeros((len(members), len(reads)), dtype=np.int64)
            for j, (cell, i) in enumerate(members):
                if is_clutter[j]:
                    drawn = {r: int(rng.integers(model.variables[r].card)) for r in reads}
                else:
                    drawn = belief.sample_readings(cell, reads, rng, instance=i)
                values[j] = [drawn[r] for r in reads]
                dh += belief.update_view(cell, drawn, instance=i)
        else:
            values, d = belief.sample_and_update(plate, members, reads, rng)
            dh += d
        for (cell, _), pos, row in zip(members, positions, values):
            obs.instances.append(InstanceReading(plate, pos, cell, {r: int(v) for r, v in zip(reads, row)}))
    if update_map:
        rmap.mark_searched(sub)
    return obs, dh
