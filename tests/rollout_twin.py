"""A Python twin of the tree engine's compiled rollout (geoplan/planners/_rollout.py).

:func:`twin_rollout` plays the same rollout as ``_rollout.rollout`` -- the given actions,
then random ones until no action is affordable (or ``horizon`` of them), every reading
drawn from the belief as updated by the readings before it -- but through the project's
Python pieces instead of the compiled function's written-out copies of them:

- the available actions are :func:`geoplan.rover.action_mask`, the motion
  :func:`geoplan.rover.apply_motion`;
- the sub-cells in view are :func:`geoplan.footprint.footprint_subcells`, the recognised
  instances in view :func:`geoplan.footprint.inside_footprint`, the map's bookkeeping
  :meth:`RoverMap.recognise` / :meth:`RoverMap.mark_searched`;
- readings are drawn by :meth:`Belief.sample_readings` and folded in by
  :meth:`Belief.update_view` / :meth:`Belief.update` (the compiled ``sample_one`` and
  ``update_one``, where the rollout inlines the fused ``sample_update_copy``); new instances
  are :meth:`Belief.add_instance`; the counts of new instances under a density given the
  target are folded in by :meth:`Belief.survey` (the compiled rollout folds each view's
  count as a factor of its own, ``Belief.survey`` replaces the cell's whole survey factor:
  equal up to rounding);
- everything is undone by :meth:`Belief.trial` and :meth:`RoverMap.trial`, not by the
  rollout's own journal.

What it shares with the compiled rollout is only the *order of the random draws*, so that a
NumPy generator seeded alike gives both the same numbers.  That order (docs/model.md
section 12 leaves it free) is, per action:

1. a random action: ``avail[int(u * n_available)]``, one uniform ``u``;
2. a local reading: the readings of the cell unit drawn together (the unit's nodes root
   first, then each reading), or a bare reading of the target (its root);
3. a footprint: first the recognised instances in view, cell by cell in the order the view
   first meets the cells (row-major over sub-cells), the most recently recognised first;
   then for each cell with sub-cells searched for the first time the number of new
   instances, ``Binomial(n, p_l)`` with ``l`` drawn from the cell's marginal by one uniform
   when the density depends on the target; then cell by cell the new instances' sub-cells
   (Floyd's sampling of ``k`` of the ``n`` new sub-cells, one uniform each, in row-major
   order of the sub-cells) and their readings, in the order drawn.

Every draw of a single number is ``Generator.random()``, except the counts,
``Generator.binomial(n, p)``: numba's ``Generator.binomial`` follows NumPy's algorithm
(inversion for ``n p < 30``, BTPE above), and ``test_rollout_exact`` checks that it gives
NumPy's numbers over the range the rollouts use.

The twin also stops where the compiled rollout stops for want of room in its preallocated
arrays (``room_copies``, ``room_instances``): before an action that could add more copies
or instances than fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from geoplan.footprint import footprint_subcells, inside_footprint
from geoplan.mission import Mission
from geoplan.rover import Pose, action_mask, apply_motion
from geoplan.sensors import RoverMap
from knowledge.inference import Belief
from knowledge.inference import kernels as _kernels
from knowledge.language import CELL

__all__ = ["TwinResult", "twin_rollout", "most_per_action"]

Cell = tuple[int, int]


@dataclass
class TwinResult:
    """What :func:`twin_rollout` played and found."""

    gain: float                     #: information gain of the targets, bits
    steps: int                      #: actions played
    created: int                    #: unit copies created (instances, cell units, bare readings)
    actions: list[int] = field(default_factory=list)
    #: the new instances in the order created: (sub-cell (sx, sy), the copy read)
    instances: list[tuple[tuple[int, int], int]] = field(default_factory=list)
    units: int = 0                  #: cell units created by local readings
    bare: int = 0                   #: bare readings of the target
    known_reads: int = 0            #: readings of instances recognised before the view
    old_reads: int = 0              #: ... of them, recognised before the rollout
    surveys: int = 0                #: counts of new instances folded in as evidence
    stop: str = ""                  #: why it stopped: "sequence+horizon", "budget" or "room"


def most_per_action(mission: Mission) -> int:
    """The most copies (or instances) one action may add, as the compiled rollout bounds it:
    (along + 2) (across + 2) sub-cells for the widest footprint, every sensor without a
    footprint counting as a 0 x 0 one."""
    most = 1
    for spec in mission.sensors.values():
        along, across = (spec.footprint.along, spec.footprint.across) if spec.footprint is not None else (0.0, 0.0)
        most = max(most, int(math.ceil((along + 2.0) * (across + 2.0))))
    return most


def _instance_reads(mission: Mission, sensor: str) -> tuple[str | None, list[str]]:
    model = mission.model
    reads = [r for r in model.sensors[mission.sensors[sensor].reads].readings if model.variables[r].plate != CELL]
    return (model.variables[reads[0]].plate if reads else None), reads


def next_action(mission: Mission, pose: Pose, budget: float, seq: Sequence[int], k: int, horizon: int,
                rng: np.random.Generator) -> tuple[int | None, str]:
    """A rollout's k-th action: ``seq[k]``, then actions drawn uniformly (one ``rng.random()``)
    among those the budget affords and the ground allows, as both compiled rollouts draw them.
    Returns (action, "") or (None, why the rollout stops)."""
    if k < len(seq):
        return int(seq[k]), ""
    if horizon >= 0 and k - len(seq) >= horizon:
        return None, "sequence+horizon"
    avail = np.nonzero(action_mask(pose, mission.actions, mission.rows, mission.cols, budget, mission.costs,
                                   mission.obstacles))[0]
    if len(avail) == 0:
        return None, "budget"
    return int(avail[int(rng.random() * len(avail))]), ""


def twin_rollout(mission: Mission, belief: Belief, rmap: RoverMap, pose: Pose, budget: float, seq: Sequence[int],
                 rng: np.random.Generator, *, room_copies: int, room_instances: int,
                 horizon: int = -1) -> TwinResult:
    """Play ``seq`` and then random actions as the compiled rollout does (module docstring);
    undo everything.  ``room_copies`` / ``room_instances``: the rows of the belief's copy
    arrays and of the rollout's instance arrays (``len(belief.copy_type)`` and
    ``RolloutArrays.inst[1].shape[0]`` after ``_rollout.prepare``)."""
    model = mission.model
    plan = belief.plan
    cols, rows, sub = mission.cols, mission.rows, mission.subgrid
    most = most_per_action(mission)
    # the rollout's instance arrays hold the instances recognised of one plate (the plate
    # the footprint sensors read)
    plates = {p for p in (_instance_reads(mission, s)[0] for s in mission.sensors) if p is not None}
    assert len(plates) <= 1, "the compiled rollout keeps the instances of one plate"
    n_inst = sum(1 for key in rmap.known if key[0] in plates)
    old = set(rmap.known)
    marg0 = belief.marg.copy()
    n0 = belief.n_copies
    out = TwinResult(0.0, 0, 0)
    with belief.trial(), rmap.trial():
        k = 0
        while True:
            if belief.n_copies + most + 1 > room_copies or n_inst + most + 1 > room_instances:
                out.stop = "room"
                break
            nxt, why = next_action(mission, pose, budget, seq, k, horizon, rng)
            if nxt is None:
                out.stop = why
                break
            a = nxt
            k += 1
            action = mission.actions[a]
            pose = apply_motion(pose, action.motion)
            out.steps += 1
            out.actions.append(a)
            if action.sensor is None:
                continue
            budget -= mission.cost(action)
            spec = mission.sensors[action.sensor]
            if spec.kind == "local":
                cell_reads = [r for r in model.sensors[spec.reads].readings if model.variables[r].plate == CELL]
                if cell_reads[0] in plan.chan_names:
                    # the cell unit's readings, drawn together and folded in together
                    units = len(belief._cell_units)
                    values = belief.sample_readings(pose.cell, cell_reads, rng)
                    belief.update_view(pose.cell, values)
                    out.units += len(belief._cell_units) - units
                else:
                    # a bare reading of the target: a copy of its own, drawn and folded in
                    r0 = cell_reads[0]
                    belief.update(r0, pose.cell, belief.sample_readings(pose.cell, [r0], rng)[r0])
                    out.bare += 1
                continue
            assert spec.footprint is not None
            fp = spec.footprint
            assert not [r for r in model.sensors[spec.reads].readings if model.variables[r].plate == CELL], \
                "the compiled rollout reads no cell variables under a footprint"
            plate, reads = _instance_reads(mission, action.sensor)
            view = footprint_subcells(pose, fp, sub, rows, cols)  # row-major: sy, then sx
            flat = (view[:, 1] // sub) * cols + view[:, 0] // sub
            touched = list(dict.fromkeys(int(f) for f in flat))  # in the order the view meets them
            fresh = ~rmap.searched[view[:, 1], view[:, 0]]
            new = {f: view[fresh & (flat == f)] for f in touched}
            rmap.mark_searched(view)
            if plate is None:
                continue
            unit = plan.type_of_channel(plan.channel_of(reads[0]))  # the unit type the readings are of

            def read(members: list[tuple[Cell, int]]) -> None:
                for cell, i in members:
                    belief.update_view(cell, belief.sample_readings(cell, reads, rng, instance=i), instance=i)

            # the instances recognised before, in view: cell by cell, the latest first
            known: list[tuple[Cell, int]] = []
            for f in touched:
                cell = divmod(f, cols)
                for pos in reversed(rmap.by_cell.get((plate, cell), [])):
                    if inside_footprint(pose, fp, sub, np.array([pos], dtype=np.int64))[0]:
                        known.append((cell, rmap.known[(plate, pos[0], pos[1])]))
                        out.old_reads += (plate, pos[0], pos[1]) in old
            read(known)
            out.known_reads += len(known)
            # how many new instances each cell's new sub-cells hold (l ~ the cell's marginal,
            # k ~ Binomial(n, p_l)), each count folded in as evidence when p depends on l
            dens = plan.density_target.get(plate)
            counts: dict[int, int] = {}
            for f in touched:
                n = len(new[f])
                if n == 0 or dens is None:
                    counts[f] = 0
                    continue
                given = not np.all(dens == dens[0])
                if given:
                    u = rng.random()
                    level, acc = len(dens) - 1, 0.0
                    for ll in range(len(dens)):
                        acc += belief.marg[f, ll]
                        if u < acc:
                            level = ll
                            break
                    pr = float(dens[level])
                else:
                    pr = float(dens[0])
                counts[f] = int(rng.binomial(n, pr)) if pr > 0.0 else 0
                if given:
                    belief.survey(plate, divmod(f, cols), n, found=counts[f])
                    out.surveys += 1
            # cell by cell: where the new instances lie (Floyd's sampling), then their readings
            for f in touched:
                n, kc = len(new[f]), min(counts[f], len(new[f]))
                picks: list[int] = []
                for jj in range(n - kc, n):
                    pick = int(rng.random() * (jj + 1))
                    picks.append(jj if pick in picks else pick)
                cell = divmod(f, cols)
                members: list[tuple[Cell, int]] = []
                for j in picks:
                    pos = (int(new[f][j, 0]), int(new[f][j, 1]))
                    i = rmap.recognise(belief, plate, pos, cell)
                    out.instances.append((pos, belief._unit_copy(unit, cell, i, reads[0])))
                    members.append((cell, i))
                    n_inst += 1
                read(members)
        out.created = belief.n_copies - n0
        changed = np.nonzero(np.any(belief.marg != marg0, axis=1))[0]
        out.gain = float(sum(_kernels.entropy_bits(marg0[i]) - _kernels.entropy_bits(belief.marg[i])
                             for i in changed))
    return out
