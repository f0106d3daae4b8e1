"""A Python twin of the general engine's compiled rollout (geoplan/planners/_rollout_cluster.py).

:func:`twin_rollout` plays the rollout ``_rollout_cluster.rollout`` plays -- the given
actions, then random ones until no action is affordable (or ``horizon`` of them), every
reading drawn from the belief as updated by the readings before it -- but written apart
from the compiled function, on the belief's typed interface
(:class:`knowledge.inference.interface.CompiledClusterBelief`: its arrays, ``plan``,
``instance_lam``, ``instance_factors``, ``instance_ids``, ``trial_tol``):

- the available actions are :func:`geoplan.rover.action_mask`, the motion
  :func:`geoplan.rover.apply_motion`, the cost :meth:`Mission.cost`;
- what a footprint covers is :func:`geoplan.sensors.view.coverage` (the sub-cells in view,
  the cells touched, each cell's sub-cells not searched before), the cells it reads
  :func:`geoplan.sensors.view.read_cells` (the sensor's ``cell_coverage`` rule), the
  recognised instances in view :func:`geoplan.footprint.inside_footprint`, the map's
  bookkeeping :meth:`RoverMap.recognise` / :meth:`RoverMap.mark_searched`;
- a new instance is :meth:`ClusterBelief.add_instance` (through ``RoverMap.recognise``);
- an instance's posterior (the draw of its state) is computed here with NumPy from its
  meaning (docs/model.md sections 3 and 12: the host's cavity, the kernel window's
  cavities on the parent, the link table and the instance's likelihood), not from the
  compiled loops; draws are ``searchsorted`` on a cumulative sum;
- the count evidence of a density given a cell variable is
  :func:`knowledge.inference.grid.survey_log_likelihood`;
- the message passing is the engine's own: :func:`cluster_kernels.recompute` after a change
  of a cell's local factor, :func:`cluster_kernels.instance_table` for an instance's link
  table, and :func:`cluster_kernels.local_update` for every update -- including each
  instance read, where the compiled rollout writes out the update of a factor with no kernel
  window besides its host (the plant model) and claims the same arithmetic bit for bit;
  this twin checks that claim -- and once per view along the kernels;
- everything is undone by :meth:`ClusterBelief.trial` (a snapshot of the arrays) and
  :meth:`RoverMap.trial`, not by the rollout's own journal.

Where bit-equality needs it the twin follows the compiled arithmetic order rather than the
Python engine's (``ClusterBelief._fold``, which would agree up to rounding only):

- an instance's readings are added to its log-likelihood row one by one and the row is
  shifted to a maximum of 0 once, after all of them (``_fold`` shifts after each reading);
- a cell reading adds ``log(P(v | x) / max_x P(v | x))`` computed by ``math.log`` per state;
- the gain is the sum, over the cells in the order each was first changed, of the entropy
  of the targets before the rollout less after it.  That order is kept in journal arrays of
  the layout ``local_update`` takes, which it appends to (the twin appends the cells it
  changes itself); the journal's copies are never used to undo anything.

The order of the random draws (docs/model.md section 12 leaves it free) is the compiled
rollout's, per action:

1. a random action: ``avail[int(u * n_available)]``, one uniform ``u``;
2. cell readings (a local sensor: the rover's cell; a footprint: the cells its coverage
   rule reads, by flat index): for each cell and each of the sensor's cell readings in
   turn, the cell's joint state from its belief, then the reading given it; each reading is
   folded in (and spread along the kernels) before the next is drawn;
3. under a footprint with instance readings, the cells touched by flat index: first each
   cell's number of new instances in its newly searched sub-cells (the density's
   condition drawn from the cell's belief when the density depends on it, one uniform,
   then ``Binomial(n, rho)``); then cell by cell where they lie (Floyd's sampling of ``k``
   of the ``n`` new sub-cells, one uniform each, read in row-major order) and, with a
   density given a cell variable, the count folded in as evidence;
4. the readings of the instances in view: the recognised ones first, cell by cell, the most
   recently recognised first, then the new ones; per instance its joint state from its
   posterior, then each reading given it (drawn even when flat; a flat reading changes
   nothing), folded in before the next instance is drawn; the view's changes then spread
   along the kernels once.

Every draw of a single number is ``Generator.random()``, except the counts,
``Generator.binomial(n, p)`` (numba's follows NumPy's algorithm: tests/test_rollout_exact.py
checks it).  Readings through a kernel (``ckread`` in the plan) are not played: no sensor of a
knowledge file can declare one (a sensor's readings take no ``kernel``), so the compiled
rollout's branch for them is unreachable from a mission and :func:`twin_rollout` refuses
them.

Like the compiled rollout, the twin stops before an action that could add more factors,
edges, instance rows or instances than its preallocated room holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from geoplan.footprint import inside_footprint
from geoplan.mission import Mission
from geoplan.rover import Pose, apply_motion
from geoplan.sensors import RoverMap
from geoplan.sensors.view import coverage, read_cells
from knowledge.inference import ClusterBelief
from knowledge.inference import cluster_kernels as CK
from knowledge.inference.grid import survey_log_likelihood
from knowledge.inference.interface import CompiledClusterBelief
from knowledge.language import CELL
from rollout_twin import next_action

__all__ = ["ClusterTwinResult", "Room", "twin_rollout", "most_per_action"]

Cell = tuple[int, int]


@dataclass
class ClusterTwinResult:
    """What :func:`twin_rollout` played and found."""

    gain: float                     #: information gain of the targets, bits
    steps: int                      #: actions played
    created: int                    #: factors created (one per new instance)
    actions: list[int] = field(default_factory=list)
    #: the sub-cells searched for the first time, in order, as sy * (cols * subgrid) + sx
    flips: list[int] = field(default_factory=list)
    #: the cells in the order the rollout first changed them
    journal: list[int] = field(default_factory=list)
    #: the new instances in the order created: sub-cell (sx, sy)
    instances: list[tuple[int, int]] = field(default_factory=list)
    cell_reads: int = 0             #: cell readings drawn
    known_reads: int = 0            #: readings of instances recognised before the view
    old_reads: int = 0              #: ... of them, recognised before the rollout
    surveys: int = 0                #: counts of new instances folded in as evidence
    windowed: int = 0               #: instance reads whose factor has a kernel window
    stop: str = ""                  #: why it stopped: "sequence+horizon", "budget", "room" or "impossible"


@dataclass(frozen=True)
class Room:
    """The compiled rollout's preallocated room (``_rollout_cluster.prepare``): instance rows
    of the plate read and instances in its map arrays (the belief's factor and edge arrays
    are read from the belief)."""

    lam_rows: int
    instances: int


def most_per_action(mission: Mission, belief: CompiledClusterBelief) -> int:
    """The most factors (or instances) one action may add, as the compiled rollout bounds it:
    (along + 2) (across + 2) sub-cells for the widest footprint (a sensor without one counts
    as 0 x 0), plus one factor per cell for each cell reading of the model."""
    most = 1
    for spec in mission.sensors.values():
        along, across = (spec.footprint.along, spec.footprint.across) if spec.footprint is not None else (0.0, 0.0)
        most = max(most, int(math.ceil((along + 2.0) * (across + 2.0))))
    p = belief.plan
    return int(most + mission.rows * mission.cols * max(len(p.cchan) + len(p.ckread), 1))


def _draw(prob: np.ndarray, rng: np.random.Generator) -> int:
    """A state drawn with probability proportional to ``prob`` (one uniform)."""
    cum = np.cumsum(prob)
    i = int(np.searchsorted(cum, rng.random() * cum[-1], side="right"))
    if i < len(prob):
        return i
    return int(np.nonzero(prob > 0.0)[0][-1])  # u * total rounded up to the total


class _Twin:
    """The rollout's state besides the belief and the map: the journal of first changes and
    the engine kernels' scratch."""

    def __init__(self, mission: Mission, belief: CompiledClusterBelief) -> None:
        p = belief.plan
        self.m, self.b, self.p = mission, belief, p
        n, kc, W, kp = p.n_cells, p.kc, p.win_idx.shape[2], p.kpmax
        nf = max(belief.n_f, 1)
        # the journal, in local_update's layout; only the flags and the order are used
        self.jcount = np.zeros(2, dtype=np.int64)
        self.jr = (True, np.zeros(n, dtype=np.bool_), np.empty(n, dtype=np.int64), np.empty((n, kc)),
                   np.empty((n, kc)), np.empty(n), np.empty(n, dtype=np.int64),
                   np.zeros(belief.n_f, dtype=np.bool_), np.empty(nf, dtype=np.int64), np.empty((nf, kc)),
                   np.empty((nf, W, kp)), np.empty((nf, kc, kp)))
        kmax = max([kc, kp] + [int(x) for x in p.ccard])
        self.skc, self.sw = np.zeros((5, kc)), np.zeros((3, W, max(kc, kp)))
        self.tmp, self.changes = np.zeros((2, kmax)), np.zeros(W + 1)
        self.mark, self.moved = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.n_ck, self.tol = len(p.ckern_vars), float(belief.trial_tol)
        self.ent0 = belief.ent.copy()

    # -- the journal of first changes ------------------------------------------------------
    def touch(self, c: int) -> None:
        """Cell c is about to change (the compiled rollout journals it here)."""
        jc, jc_ids = self.jr[1], self.jr[2]
        if not jc[c]:
            jc[c] = True
            jc_ids[self.jcount[0]] = c
            self.jcount[0] += 1

    def order(self) -> list[int]:
        return [int(c) for c in self.jr[2][: self.jcount[0]]]

    # -- the engine's kernels ----------------------------------------------------------------
    def local(self, seed: int | None, moved: Sequence[int], spread: bool) -> tuple[int, list[int]]:
        """``cluster_kernels.local_update`` from factor ``seed`` and the cells ``moved``."""
        b, p = self.b, self.p
        self.moved[: len(moved)] = moved
        seeds = np.array([-1 if seed is None else seed], dtype=np.int64)
        status, n1 = CK.local_update(
            seeds, 0 if seed is None else 1, self.moved, len(moved), self.mark, spread, self.tol, self.n_ck, b.fh, b.fk,
            b.fp, b.fkp, b.G, b.mh, b.mw, p.win_idx, p.win_w, b.logloc, b.head, b.enext, b.ef, b.eslot, p.cdec, b.bel,
            b.ent, p.tidx, p.ccard, self.skc, self.sw, self.tmp, self.changes, self.jr, self.jcount)
        return int(status), [int(c) for c in self.moved[:n1]]

    def fold_cell(self, c: int, delta: np.ndarray) -> int:
        """Add ``delta`` to cell c's local log factor, shift it to a maximum of 0, rebuild the
        cell's belief and spread along the kernels; the status."""
        b, p = self.b, self.p
        self.touch(c)
        b.logloc[c] += delta
        top = b.logloc[c].max()
        if top > -np.inf:
            b.logloc[c] -= top
        status = int(CK.recompute(c, b.logloc, b.head, b.enext, b.ef, b.eslot, b.mh, b.mw, b.fp, p.cdec, b.bel, b.ent,
                                  p.tidx, p.ccard, self.tmp[1], self.skc[3]))
        if status != CK.OK:
            return status
        return self.local(None, [c], True)[0]

    def entropy(self, c: int) -> float:
        p = self.p
        return float(CK.cluster_entropy(self.b.bel[c], p.tidx, p.cdec, p.ccard, self.tmp[1]))

    # -- an instance's posterior, from its meaning ---------------------------------------------
    def _cavity(self, c: int, f: int) -> np.ndarray:
        """Cell c's belief without factor f's message to it, unnormalised."""
        b, p = self.b, self.p
        mh = b.mh[f]
        cav = np.where(mh > 0.0, b.bel[c] / np.where(mh > 0.0, mh, 1.0), 0.0)
        if cav.sum() > 0.0:
            return np.asarray(cav)
        # a zero in the message: the local factor times every other incoming message
        out = np.exp(b.logloc[c] - b.logloc[c].max())
        e = int(b.head[c])
        while e >= 0:
            g, s = int(b.ef[e]), int(b.eslot[e])
            if not (g == f and s < 0):
                out = out * (b.mh[g] if s < 0 else b.mw[g, s][p.cdec[b.fp[g]]])
            e = int(b.enext[e])
        return np.asarray(out)

    def posterior(self, plate: str, f: int, lr: int) -> np.ndarray:
        """P(instance joint state | evidence) of the instance of factor f, row lr."""
        b, p = self.b, self.p
        pp = p.plates[plate]
        h = int(b.fh[f])
        cav = self._cavity(h, f)
        cav = cav / cav.sum()
        if pp.par < 0:
            pred = cav @ pp.psi[:, 0, :]
        else:
            pstate = p.cdec[pp.par]
            pred = np.zeros(pp.ki)
            for j, k in enumerate(p.win_idx[pp.kid, h]):
                if k < 0:
                    continue
                w = p.win_w[pp.kid, h, j]
                if k == h:  # the host's own parent state
                    pred += w * (cav[:, None] * pp.psi[np.arange(p.kc), pstate, :]).sum(axis=0)
                else:  # window cell k's cavity on the parent
                    q = np.bincount(pstate, weights=b.bel[k], minlength=pp.kp)[: pp.kp]
                    mw = b.mw[f, j, : pp.kp]
                    q = np.where(mw > 0.0, q / np.where(mw > 0.0, mw, 1.0), q)
                    pred += w * np.einsum("x,p,xpi->i", cav, q / q.sum(), pp.psi)
        lam = self.b.instance_lam(plate)[lr]
        post = pred * np.exp(lam - lam.max())
        return np.asarray(post / post.sum())

    def read_instance(self, plate: str, f: int, lr: int, reads: list[str], rng: np.random.Generator) -> tuple[int, list[int]]:
        """Draw the readings of the instance of factor f (row lr) and fold them in (no
        spread); the status and the cells that moved."""
        b, p = self.b, self.p
        pp = p.plates[plate]
        s = _draw(self.posterior(plate, f, lr), rng)
        lam = b.instance_lam(plate)[lr]
        changed = False
        for r in reads:
            T = pp.chan[r][1]                     # P(v | instance state), (Ki, Kv)
            v = _draw(T[s], rng)
            col = T[:, v]
            if np.all(col == col[0]):
                continue                          # a flat reading changes nothing
            changed = True
            with np.errstate(divide="ignore"):
                lam += np.log(col / col.max())
        if not changed:
            return CK.OK, []
        top = lam.max()
        if top == -np.inf:
            return CK.IMPOSSIBLE, []
        lam -= top
        table = np.zeros((p.kc, pp.kp))
        CK.instance_table(pp.psi, lam, table)
        b.G[f, :, : pp.kp] = table / table.max()
        return self.local(f, [], False)


def twin_rollout(mission: Mission, belief: CompiledClusterBelief, rmap: RoverMap, pose: Pose, budget: float,
                 seq: Sequence[int], rng: np.random.Generator, *, room: Room, horizon: int = -1) -> ClusterTwinResult:
    """Play ``seq`` and then random actions as the compiled rollout does (module docstring);
    undo everything.  ``room``: the compiled rollout's preallocated instance room."""
    model = mission.model
    p = belief.plan
    rows, cols, sub = mission.rows, mission.cols, mission.subgrid
    if p.ckread:
        raise NotImplementedError("readings through a kernel are not played by the twin (module docstring)")
    twin = _Twin(mission, belief)
    most = most_per_action(mission, belief)
    W = p.win_idx.shape[2]
    # the instance plate the footprint sensors read (at most one)
    iplates = {model.variables[r].plate for spec in mission.sensors.values()
               for r in model.sensors[spec.reads].readings if model.variables[r].plate != CELL}
    assert len(iplates) <= 1, "the compiled rollout reads instances of one plate"
    plate = next(iter(iplates)) if iplates else None
    n_inst = sum(1 for key in rmap.known if key[0] == plate)
    old = set(rmap.known)
    n_f0 = belief.n_f
    out = ClusterTwinResult(0.0, 0, 0)
    status = CK.OK
    with belief.trial(local=True), rmap.trial():
        k = 0
        while status == CK.OK:
            n_lam = len(belief.instance_factors(plate)) if plate is not None else 0
            if (belief.n_f + most + 1 > len(belief.fh) or belief.n_e + (most + 1) * (W + 1) > len(belief.ef)
                    or n_lam + most + 1 > room.lam_rows or n_inst + most + 1 > room.instances):
                out.stop = "room"
                break
            # -- the next action --------------------------------------------------------------
            nxt, why = next_action(mission, pose, budget, seq, k, horizon, rng)
            if nxt is None:
                out.stop = why
                break
            a = nxt
            k += 1
            action = mission.actions[a]
            pose = apply_motion(pose, action.motion)
            budget -= mission.cost(action)
            out.steps += 1
            out.actions.append(a)
            if action.sensor is None:
                continue
            spec = mission.sensors[action.sensor]
            readings = list(model.sensors[spec.reads].readings)
            creads = [r for r in readings if model.variables[r].plate == CELL]
            ireads = [r for r in readings if model.variables[r].plate != CELL]
            # -- what the footprint covers ------------------------------------------------------
            cov = None
            if spec.kind == "footprint":
                cov = coverage(spec, pose, rmap)
                fresh = ~rmap.searched[cov.subcells[:, 1], cov.subcells[:, 0]] if len(cov.subcells) else []
                out.flips += [int(sy) * cols * sub + int(sx) for sx, sy in cov.subcells[fresh]]
                rmap.mark_searched(cov.subcells)
            # -- cell readings: the rover's cell, or the cells the footprint reads ------------------
            if creads:
                cells = [pose.cell] if cov is None else read_cells(spec, cov.subcells, sub, cols)
                for cell in cells:
                    c = cell[0] * cols + cell[1]
                    for r in creads:
                        if status != CK.OK:
                            break
                        T = p.cchan[r]                    # P(v | cell joint state), (Kc, Kv)
                        v = _draw(T[_draw(belief.bel[c], rng)], rng)
                        out.cell_reads += 1
                        col = T[:, v]
                        if np.all(col == col[0]):
                            continue
                        top = float(col.max())
                        delta = np.array([math.log(x / top) if x > 0.0 else -math.inf for x in col])
                        status = twin.fold_cell(c, delta)
            if status != CK.OK:
                break
            if cov is None or not ireads or not cov.cells:
                continue
            assert plate is not None
            pp = p.plates[plate]
            fp = spec.footprint
            assert fp is not None
            # -- the recognised instances in view: cell by cell, the latest first -----------------
            members: list[tuple[Cell, int]] = []
            for cell in cov.cells:
                for pos in reversed(rmap.by_cell.get((plate, cell), [])):
                    if inside_footprint(pose, fp, sub, np.array([pos], dtype=np.int64))[0]:
                        members.append((cell, rmap.known[(plate, pos[0], pos[1])]))
                        out.old_reads += (plate, pos[0], pos[1]) in old
            out.known_reads += len(members)
            # -- how many new instances each cell's new sub-cells hold ------------------------------
            dens = pp.density
            given = dens is not None and not np.all(dens == dens[0])
            counts: dict[Cell, int] = {}
            for cell in cov.cells:
                n = len(cov.new.get(cell, ()))
                counts[cell] = 0
                if dens is not None and n > 0:
                    c = cell[0] * cols + cell[1]
                    rho = float(dens[p.cdec[pp.density_given, _draw(belief.bel[c], rng)]] if given else dens[0])
                    counts[cell] = int(rng.binomial(n, rho)) if rho > 0.0 else 0
            # -- cell by cell: where they lie (Floyd's sampling), then the count as evidence ----------
            for cell in cov.cells:
                new = cov.new.get(cell)
                if new is None or not len(new):
                    continue
                n, kk = len(new), min(counts[cell], len(new))
                picks: list[int] = []
                for jj in range(n - kk, n):
                    pick = int(rng.random() * (jj + 1))
                    picks.append(jj if pick in picks else pick)
                c = cell[0] * cols + cell[1]
                if picks:  # the host and its window are journalled before the new factors link in
                    twin.touch(c)
                    for kw in p.win_idx[pp.kid, c]:
                        if kw >= 0:
                            twin.touch(int(kw))
                for j in sorted(picks):
                    pos = (int(new[j, 0]), int(new[j, 1]))
                    assert isinstance(belief, ClusterBelief)  # RoverMap.recognise takes a concrete engine
                    members.append((cell, rmap.recognise(belief, plate, pos, cell)))
                    out.instances.append(pos)
                    n_inst += 1
                if given:
                    assert dens is not None
                    term = np.asarray(survey_log_likelihood(dens[p.cdec[pp.density_given]], n, kk), dtype=float)
                    if not np.all(term == term[0]) and term.max() > -np.inf:
                        out.surveys += 1
                        status = twin.fold_cell(c, term - term.max())
                        if status != CK.OK:
                            break
            if status != CK.OK:
                break
            # -- the readings of every instance in view, one instance after the other -----------------
            factors = belief.instance_factors(plate)
            win = p.win_idx[pp.kid]
            windowed = np.any((win >= 0) & (win != np.arange(len(win))[:, None]), axis=1)
            view: list[int] = []
            for cell, i in members:
                lr = belief.instance_ids[(plate, cell)][i]
                f = int(factors[lr])
                h = int(belief.fh[f])
                out.windowed += pp.par >= 0 or bool(windowed[h])
                status, moved = twin.read_instance(plate, f, lr, ireads, rng)
                if status != CK.OK:
                    break
                view += [c for c in moved if c not in view]
            # the view's changes spread along the kernels once
            if status == CK.OK and view:
                status = twin.local(None, view, True)[0]
        if status != CK.OK and not out.stop:
            out.stop = "impossible"
        out.created = belief.n_f - n_f0
        out.journal = twin.order()
        gain = 0.0
        for c in out.journal:
            gain += float(twin.ent0[c]) - twin.entropy(c)
        out.gain = gain
    return out


def room_of(arr: Any) -> Room:
    """The :class:`Room` of ``_rollout_cluster.prepare``'s arrays."""
    lam = arr.state.lam
    nxt = arr.inst[1]
    return Room(int(lam.shape[0]), int(nxt.shape[0]))
