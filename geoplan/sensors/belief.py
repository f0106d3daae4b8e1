"""The belief's side of a reading: folded into the belief (:func:`assimilate`), or sampled from
its predictive for planning (:func:`observe_belief`, docs/model.md section 12)."""

from __future__ import annotations

from contextlib import nullcontext
from typing import TYPE_CHECKING, ContextManager, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - the engine (numba) loads only where beliefs are built
    from knowledge.inference import AnyBelief
from knowledge.language import CELL

from ..rover import Pose
from .observation import InstanceReading, Observation
from .rover_map import RoverMap
from .spec import SensorSpec, readings_of
from .view import Coverage, coverage, read_cells

__all__ = ["assimilate", "observe_belief"]


@runtime_checkable
class _Deferring(Protocol):
    """A belief that can fold several readings in and propagate once (the general engine)."""

    def deferred(self) -> ContextManager[object]: ...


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
        reads = readings_of(model, spec.reads, plate)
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
