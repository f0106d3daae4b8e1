"""Compiled rollouts for MCTS on the general (cluster) engine.

Why one module over 400 lines: :func:`_play` is written out as one compiled function for
the reason :mod:`geoplan.planners._rollout` gives (every non-inlined call costs a reference
count up and down per array argument, and the rollout's calls sit in its innermost loops);
writing the per-instance re-send into it took the plant model from about 255 to about 616
MCTS iterations per CPU second (docs/mcts.md).

:func:`rollout` plays an action sequence and then random actions until the budget is spent,
drawing every reading from the belief as updated by the readings before it, as
:func:`geoplan.planners.mcts.rollout_reward` does in Python on a
:class:`~knowledge.inference.ClusterBelief` (:func:`geoplan.sensors.observe_belief`): cell
readings of local sensors and of the cells under a footprint (by the sensor's
``cell_coverage`` rule), the known instances in view, new instances drawn from the density
(given any cell variable: the counts are then evidence, folded into the cell like
:meth:`ClusterBelief.survey` does), each update followed by the engine's residual schedule
at the trial tolerance.  Everything runs on the engine's own arrays with the engine's own
kernels (:mod:`knowledge.inference.cluster_kernels`); a journal inside the compiled code
saves each cell row, factor row and instance row before its first change and puts them
back at the end, so the belief and the map leave the rollout as they came in.

The reward counts only what the rollout's readings change: the belief starts at its
converged fixed point and every message update is driven by a new reading (a flat reading
moves nothing), so no information comes from re-processing old evidence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from knowledge._jit import njit
from knowledge.inference import cluster_kernels as CK
from knowledge.language import CELL

from ..mission import Mission, parse_cell_coverage
from ..rover import STEPS
from ..sensors import RoverMap
from ._coverage import footprint_offsets

__all__ = ["ClusterRolloutArrays", "supported", "unsupported_reason", "prepare", "rollout"]

_STEPS = np.array(STEPS, dtype=np.int64)
#: sensor kinds
FOOTPRINT, LOCAL = 0, 1
#: cell readings: local evidence (no kernel) or a kernel factor
R_LOCAL, R_KERNEL = 0, 1
#: cell coverage rules
COV_ANY, COV_CENTRE, COV_FRACTION = 0, 1, 2
_LOG2E = 1.4426950408889634


class RolloutState(NamedTuple):
    """The belief's arrays a rollout reads, writes and restores (``ClusterRolloutArrays.state``;
    the meanings are those of :class:`~knowledge.inference.cluster.ClusterBelief`).

    :func:`rollout` passes it to the compiled ``_play`` as a plain tuple (numba types a named
    tuple from Python on a slow path, knowledge/inference/tree_arrays.py), where it is
    unpacked in this order.  The fields repeat the array attributes of the belief protocol
    ``CompiledClusterBelief`` (knowledge/inference/interface.py): there what a belief offers,
    here the order the compiled code takes them in."""

    logloc: np.ndarray
    bel: np.ndarray
    ent: np.ndarray
    fh: np.ndarray
    fk: np.ndarray
    fp: np.ndarray
    fkp: np.ndarray
    G: np.ndarray
    mh: np.ndarray
    mw: np.ndarray
    inq: np.ndarray
    queue: np.ndarray
    head: np.ndarray
    enext: np.ndarray
    ef: np.ndarray
    eslot: np.ndarray
    #: (rows, Ki): each instance's log likelihood of its own readings
    lam: np.ndarray
    #: (rows,) int64: the factor of each instance row
    inst_f: np.ndarray


class RolloutScratch(NamedTuple):
    """Buffers of a rollout, allocated once per :func:`prepare` (``ClusterRolloutArrays.scratch``;
    passed to ``_play`` as a plain tuple, like :class:`RolloutState`)."""

    #: the plan's arrays: (win_idx, win_w, cdec, tidx, ccard)
    plan: tuple[Any, ...]
    #: (5, Kc), (3, W, max(Kc, KP)), (2, kmax), (W + 1,): local_update's scratch
    skc: np.ndarray
    sw: np.ndarray
    tmp: np.ndarray
    changes: np.ndarray
    #: the journal of cells (CK.JournalArrays): flags, order saved, logloc, bel, ent, head
    cells_saved: np.ndarray
    cell_ids: np.ndarray
    j_log: np.ndarray
    j_bel: np.ndarray
    j_ent: np.ndarray
    j_head: np.ndarray
    #: ... of the factors older than the rollout: flags, order, mh, mw, G
    factors_saved: np.ndarray
    factor_ids: np.ndarray
    j_mh: np.ndarray
    j_mw: np.ndarray
    j_G: np.ndarray
    #: ... of the instance rows older than the rollout: flags, order, lam
    lam_saved: np.ndarray
    lam_ids: np.ndarray
    j_lam: np.ndarray
    #: the sub-cells the rollout searched first, in order (flat indices)
    flips: np.ndarray
    #: (cap, 2): the instance lists' heads before each change, to undo them
    heads: np.ndarray
    #: new sub-cells of each touched cell in a view
    bucket: np.ndarray
    #: pending factors
    queue: np.ndarray


@dataclass
class ClusterRolloutArrays:
    """Everything :func:`rollout` needs besides the belief's own arrays."""

    geometry: tuple[Any, ...]   # (rows, cols, subgrid, obstacles, the map's searched sub-cells)
    actions: tuple[Any, ...]    # (turn, advance, sensor, cost) per action
    sensors: tuple[Any, ...]    # (kind, footprint (n, 3), coverage rule, threshold, cell reads (n, m), n cell reads,
    #                    instance reads (n, m), n instance reads, footprint offsets (n, 8, m, 5) and counts
    #                    (n, 8): _coverage.footprint_offsets)
    readings: tuple[Any, ...]   # cell readings: (kind, kid, parent, kp, kv, T (n, Kc, KP, Kv))
    plate: tuple[Any, ...]      # (psi, kid, parent, kp, has density, density given, density, channel kv, channels,
    #                    log channels (n, Kv, Ki), flat channel columns (n, Kv))
    inst: tuple[Any, ...]       # (head (cells,), next, pos (n, 2), lam row (n,)) recognised instances by cell
    n_inst: int
    state: RolloutState         # the belief's arrays
    counts: tuple[Any, ...]     # (n_f, n_e, n_lam, cell kernel variables, tol)
    scratch: RolloutScratch


def unsupported_reason(mission: Mission, belief: Any) -> str | None:
    """Why :func:`rollout` cannot play ``mission`` on ``belief`` (None when it can)."""
    if getattr(belief, "engine", "") != "cluster":
        return "the belief is not on the general engine"
    p = belief.plan
    model = mission.model
    plates = set()
    for spec in mission.sensors.values():
        for r in model.sensors[spec.reads].readings:
            v = model.variables[r]
            if v.plate == CELL:
                if r not in p.cchan and r not in p.ckread:
                    return f"the reading '{r}' is evidence on a latent cell variable"
                if spec.kind == "footprint" and parse_cell_coverage(spec.cell_coverage or "fraction>=0.5") is None:
                    return f"sensor '{spec.name}' has an unknown cell coverage rule"
            else:
                if spec.kind != "footprint":
                    return f"the local sensor '{spec.name}' reads instances"
                if r not in p.plates[v.plate].chan:
                    return f"the reading '{r}' is evidence on a latent instance variable"
                plates.add(v.plate)
    if len(plates) > 1:
        return "the sensors read instances of more than one plate"
    return None


def supported(mission: Mission, belief: Any) -> bool:
    """Whether :func:`rollout` plays ``mission`` exactly like the Python rollout."""
    return unsupported_reason(mission, belief) is None


def prepare(mission: Mission, belief: Any, rmap: RoverMap, spare: int = 20000) -> ClusterRolloutArrays:
    """Arrays of ``mission``, ``belief`` and ``rmap`` for :func:`rollout`; reserves room for
    ``spare`` new factors and instances (a rollout that would need more stops early)."""
    why = unsupported_reason(mission, belief)
    if why is not None:
        raise ValueError(f"compiled cluster rollouts cannot play this mission: {why}")
    p = belief.plan
    model = mission.model
    names = list(mission.sensors)
    turn = np.array([a.motion.turn for a in mission.actions], dtype=np.int64)
    adv = np.array([a.motion.advance for a in mission.actions], dtype=np.int64)
    sens = np.array([names.index(a.sensor) if a.sensor else -1 for a in mission.actions], dtype=np.int64)
    acost = np.array([mission.cost(a) for a in mission.actions], dtype=float)
    # the cell readings of the model, in one table
    creads = [r for r in list(p.cchan) + list(p.ckread)]
    kvmax = max([model.variables[r].card for r in creads] + [1])
    kc, kpmax = p.kc, p.kpmax
    rkind = np.zeros(max(len(creads), 1), dtype=np.int64)
    rkid = np.zeros_like(rkind)
    rpar = np.zeros_like(rkind)
    rkp = np.ones_like(rkind)
    rkv = np.ones_like(rkind)
    rT = np.zeros((max(len(creads), 1), kc, kpmax, kvmax))
    for i, r in enumerate(creads):
        rkv[i] = model.variables[r].card
        if r in p.cchan:
            rkind[i] = R_LOCAL
            rT[i, :, 0, : rkv[i]] = p.cchan[r]
        else:
            kid, par, kp, T = p.ckread[r]
            rkind[i], rkid[i], rpar[i], rkp[i] = R_KERNEL, kid, par, kp
            rT[i, :, :kp, : rkv[i]] = T
    # the instance plate the sensors read (at most one)
    plate = None
    for spec in mission.sensors.values():
        for r in model.sensors[spec.reads].readings:
            if model.variables[r].plate != CELL:
                plate = model.variables[r].plate
    pp = p.plates[plate] if plate is not None else None
    ichan_names = list(pp.chan) if pp is not None else []
    ikvmax = max([model.variables[r].card for r in ichan_names] + [1])
    ki = pp.ki if pp is not None else 1
    ichan = np.zeros((max(len(ichan_names), 1), ki, ikvmax))
    ikv = np.ones(max(len(ichan_names), 1), dtype=np.int64)
    for i, r in enumerate(ichan_names):
        assert pp is not None
        T = pp.chan[r][1]
        ikv[i] = T.shape[1]
        ichan[i, :, : T.shape[1]] = T
    n_s = len(names)
    kind = np.zeros(n_s, dtype=np.int64)
    fp = np.zeros((n_s, 3))
    cov_rule = np.zeros(n_s, dtype=np.int64)
    cov_x = np.zeros(n_s)
    scr = -np.ones((n_s, max(len(creads), 1)), dtype=np.int64)
    nscr = np.zeros(n_s, dtype=np.int64)
    sir = -np.ones((n_s, max(len(ichan_names), 1)), dtype=np.int64)
    nsir = np.zeros(n_s, dtype=np.int64)
    for s, name in enumerate(names):
        spec = mission.sensors[name]
        reads = list(model.sensors[spec.reads].readings)
        cr = [creads.index(r) for r in reads if model.variables[r].plate == CELL]
        ir = [ichan_names.index(r) for r in reads if model.variables[r].plate != CELL]
        scr[s, : len(cr)] = cr
        nscr[s] = len(cr)
        sir[s, : len(ir)] = ir
        nsir[s] = len(ir)
        if spec.kind == "footprint":
            assert spec.footprint is not None
            kind[s] = FOOTPRINT
            fp[s] = (spec.footprint.along, spec.footprint.across, spec.footprint.offset)
            rule = parse_cell_coverage(spec.cell_coverage or "fraction>=0.5") or ("fraction", 0.5)
            cov_rule[s] = {"any": COV_ANY, "centre": COV_CENTRE, "fraction": COV_FRACTION}[rule[0]]
            cov_x[s] = rule[1]
        else:
            kind[s] = LOCAL
    # log P(v | i) / max_i P(v | i) by reading and value, and which columns are flat
    ilog = np.full((ichan.shape[0], ikvmax, ki), -np.inf)
    iflat = np.ones((ichan.shape[0], ikvmax), dtype=np.bool_)
    for c in range(len(ichan_names)):
        for v in range(int(ikv[c])):
            colv = ichan[c, :, v]
            iflat[c, v] = bool(np.all(colv == colv[0]))
            with np.errstate(divide="ignore"):
                ilog[c, v] = np.log(colv / colv.max())
    if pp is not None:
        has_dens = pp.density is not None
        dens = np.asarray(pp.density if pp.density is not None else [0.0], dtype=float)
        dgiven = pp.density_given if has_dens and not np.all(dens == dens[0]) else -1
        plate_t = (pp.psi, int(pp.kid), int(pp.par), int(pp.kp), has_dens, int(dgiven), dens, ikv, ichan, ilog, iflat)
    else:
        plate_t = (np.ones((kc, 1, 1)), int(p.win_idx.shape[0] - 1), -1, 1, False, -1, np.zeros(1), ikv, ichan, ilog,
                   iflat)
    obstacles = mission.obstacles if mission.obstacles is not None else np.zeros((mission.rows, mission.cols), bool)
    n_cells = mission.rows * mission.cols
    known = [(key, i) for key, i in rmap.known.items() if plate is not None and key[0] == plate]
    cap_i = len(known) + spare
    head = -np.ones(n_cells, dtype=np.int64)
    nxt = -np.ones(cap_i, dtype=np.int64)
    pos = np.zeros((cap_i, 2), dtype=np.int64)
    row = np.zeros(cap_i, dtype=np.int64)
    for k, ((_, sx, sy), i) in enumerate(known):
        cell = (sy // rmap.subgrid) * mission.cols + sx // rmap.subgrid
        pos[k] = (sx, sy)
        row[k] = belief.instance_ids[(plate, (sy // rmap.subgrid, sx // rmap.subgrid))][i]
        nxt[k] = head[cell]
        head[cell] = k
    # room: factors, edges and instance rows for ``spare`` more
    n_f, n_e = belief.n_f, belief.n_e
    belief.reserve(n_f + spare)
    if plate is not None:
        factors = belief.instance_factors(plate)
        n_lam = len(factors)
        belief.reserve_instances(plate, n_lam + spare)
        lam = belief.instance_lam(plate)
        inst_f = np.zeros(n_lam + spare, dtype=np.int64)
        inst_f[:n_lam] = factors
    else:
        lam, n_lam, inst_f = np.zeros((spare + 1, 1)), 0, np.zeros(spare + 1, dtype=np.int64)
    cap_f = len(belief.fh)
    W = p.win_idx.shape[2]
    b = belief
    state = RolloutState(b.logloc, b.bel, b.ent, b.fh, b.fk, b.fp, b.fkp, b.G, b.mh, b.mw, b.inq, b.queue, b.head,
                         b.enext, b.ef, b.eslot, lam, inst_f)
    plan = (p.win_idx, p.win_w, p.cdec, p.tidx, p.ccard)
    kmax = max([kc, kpmax] + [int(x) for x in p.ccard])
    reach = max([abs(f[2]) + float(np.hypot(f[0], f[1] / 2.0)) for f in fp] + [0.0])
    span = 2 * int(np.ceil(reach / mission.subgrid)) + 3
    scratch = RolloutScratch(
        plan,
        np.zeros((5, kc)), np.zeros((3, W, max(kc, kpmax))), np.zeros((2, kmax)), np.zeros(W + 1),
        # the journal: cells, old factors, old instance rows
        np.zeros(n_cells, dtype=np.bool_), np.empty(n_cells, dtype=np.int64),
        np.empty((n_cells, kc)), np.empty((n_cells, kc)), np.empty(n_cells), np.empty(n_cells, dtype=np.int64),
        np.zeros(n_f, dtype=np.bool_), np.empty(max(n_f, 1), dtype=np.int64),
        np.empty((max(n_f, 1), kc)), np.empty((max(n_f, 1), W, kpmax)), np.empty((max(n_f, 1), kc, kpmax)),
        np.zeros(max(n_lam, 1), dtype=np.bool_), np.empty(max(n_lam, 1), dtype=np.int64),
        np.empty((max(n_lam, 1), lam.shape[1])),
        np.empty(rmap.searched.size, dtype=np.int64),               # flipped sub-cells
        np.empty((cap_i, 2), dtype=np.int64),                       # instance list heads
        np.empty((min(span * span, n_cells), mission.subgrid ** 2, 2), dtype=np.int64),  # new sub-cells by cell
        np.empty(cap_f, dtype=np.int64),                            # pending factors
    )
    return ClusterRolloutArrays(
        (mission.rows, mission.cols, mission.subgrid, obstacles, rmap.searched), (turn, adv, sens, acost),
        (kind, fp, cov_rule, cov_x, scr, nscr, sir, nsir, *footprint_offsets(fp, mission.subgrid)),
        (rkind, rkid, rpar, rkp, rkv, rT), plate_t,
        (head, nxt, pos, row), len(known), state,
        (n_f, n_e, n_lam, len(p.ckern_vars), belief.trial_tol), scratch)


def rollout(seq: np.ndarray | list[int], x: int, y: int, h: int, budget: float, rng: np.random.Generator,
            arr: ClusterRolloutArrays, horizon: int = -1) -> tuple[float, int, int]:
    """Play ``seq`` then random actions until no affordable action remains (or ``horizon``
    random actions, when it is not negative); undo everything.

    Returns (information gain in bits, actions played, factors created).  ``arr`` comes from
    :func:`prepare` for the belief and map as they are now (prepare again after a real
    reading).
    """
    n_f, n_e, n_lam, n_ck, tol = arr.counts
    return _play(np.ascontiguousarray(seq, dtype=np.int64), int(x), int(y), int(h), float(budget), rng,
                 arr.geometry, arr.actions, arr.sensors, arr.readings, arr.plate, arr.inst, int(arr.n_inst),
                 tuple(arr.state), int(n_f), int(n_e), int(n_lam), int(n_ck), float(tol), tuple(arr.scratch),
                 int(horizon))


@njit(cache=True, inline="always")
def _draw(p: np.ndarray, n: int, rng: np.random.Generator) -> int:
    """An index drawn with weights p[:n] (kernels._draw again: one shared helper would make the
    general engine's rollout import the tree engine's kernels)."""
    tot = 0.0
    for i in range(n):
        tot += p[i]
    u = rng.random() * tot
    acc = 0.0
    for i in range(n):
        acc += p[i]
        if u < acc:
            return i
    for i in range(n - 1, -1, -1):
        if p[i] > 0.0:
            return i
    return n - 1


@njit(cache=True, inline="always")
def _add_factor(host: int, kid: int, par: int, kp: int, Gsrc: np.ndarray, n_f: int, n_e: int, fh: np.ndarray,
                fk: np.ndarray, fp: np.ndarray, fkp: np.ndarray, G: np.ndarray, mh: np.ndarray, mw: np.ndarray,
                inq: np.ndarray, head: np.ndarray, enext: np.ndarray, ef: np.ndarray, eslot: np.ndarray,
                win_idx: np.ndarray) -> int:
    """A new factor (host, window kid, parent par) with table Gsrc (Kc, kp); returns n_e after.

    The edge pushes are kernels.index_copies' linked-list push again, on this engine's arrays."""
    kc = G.shape[1]
    fh[n_f] = host
    fk[n_f] = kid
    fp[n_f] = par
    fkp[n_f] = kp
    for x in range(kc):
        mh[n_f, x] = 1.0 / kc
        for a in range(G.shape[2]):
            G[n_f, x, a] = Gsrc[x, a] if a < kp else 0.0
    for j in range(mw.shape[1]):
        for a in range(mw.shape[2]):
            mw[n_f, j, a] = 1.0 / kp
    inq[n_f] = 0
    ef[n_e] = n_f
    eslot[n_e] = -1
    enext[n_e] = head[host]
    head[host] = n_e
    n_e += 1
    for j in range(win_idx.shape[2]):
        k = win_idx[kid, host, j]
        if k >= 0 and k != host:
            ef[n_e] = n_f
            eslot[n_e] = j
            enext[n_e] = head[k]
            head[k] = n_e
            n_e += 1
    return n_e


@njit(cache=True)
def _rebuild_cell(cell: int, logloc: np.ndarray, bel: np.ndarray, ent: np.ndarray, head: np.ndarray, enext: np.ndarray,
                  ef: np.ndarray, eslot: np.ndarray, mh: np.ndarray, mw: np.ndarray, fp: np.ndarray, cdec: np.ndarray,
                  tidx: np.ndarray, ccard: np.ndarray, tmp1: np.ndarray, out: np.ndarray, journal: tuple[Any, ...],
                  jcount: np.ndarray) -> int:
    """Cell ``cell``'s local factor changed: journal it, shift it to a maximum of 0 and rebuild
    its belief (before the local update spreads it)."""
    CK.journal_cell(cell, logloc, bel, ent, head, journal, jcount)
    m = -np.inf
    for x in range(logloc.shape[1]):
        if logloc[cell, x] > m:
            m = logloc[cell, x]
    if m > -np.inf:
        for x in range(logloc.shape[1]):
            logloc[cell, x] -= m
    return CK.recompute(cell, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, bel, ent, tidx, ccard, tmp1, out)


@njit(cache=True, inline="always")
def _instance_posterior(f: int, lrow: int, logloc: np.ndarray, bel: np.ndarray, fh: np.ndarray, fp: np.ndarray,
                        mh: np.ndarray, mw: np.ndarray, head: np.ndarray, enext: np.ndarray, ef: np.ndarray,
                        eslot: np.ndarray, lam: np.ndarray, win_idx: np.ndarray, win_w: np.ndarray, cdec: np.ndarray,
                        psi: np.ndarray, kid: int, par: int, kp: int, post: np.ndarray, cav: np.ndarray,
                        q: np.ndarray) -> bool:
    """P(instance joint | evidence) of the instance of factor f (ClusterBelief._instance_posterior).

    Leaves the host's cavity (its belief without the factor's message, normalised) in ``cav``
    and returns whether it came from the division (every message entry positive, a positive
    total), which is what the solo re-send computes: it then reuses ``cav``."""
    kc = bel.shape[1]
    ki = psi.shape[2]
    hst = fh[f]
    tot = 0.0
    for x in range(kc):
        v = bel[hst, x] / mh[f, x] if mh[f, x] > 0.0 else 0.0
        cav[x] = v
        tot += v
    direct = tot > 0.0
    if not direct:
        tot = CK._product(hst, f, -1, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, cav)
    if tot > 1e-300:  # as CK.local_update's host cavity
        inv = 1.0 / tot
        for x in range(kc):
            cav[x] *= inv
    else:
        for x in range(kc):
            cav[x] /= tot
    for i in range(ki):
        post[i] = 0.0
    if par < 0:
        for x in range(kc):
            for i in range(ki):
                post[i] += cav[x] * psi[x, 0, i]
    else:
        for j in range(win_idx.shape[2]):
            k = win_idx[kid, hst, j]
            if k < 0:
                continue
            w = win_w[kid, hst, j]
            if k == hst:
                for x in range(kc):
                    a = cdec[par, x]
                    for i in range(ki):
                        post[i] += w * cav[x] * psi[x, a, i]
            else:
                for a in range(kp):
                    q[a] = 0.0
                for x in range(kc):
                    q[cdec[par, x]] += bel[k, x]
                qt = 0.0
                for a in range(kp):
                    if mw[f, j, a] > 0.0:
                        q[a] /= mw[f, j, a]
                    qt += q[a]
                for a in range(kp):
                    q[a] /= qt
                for x in range(kc):
                    for a in range(kp):
                        wq = w * cav[x] * q[a]
                        for i in range(ki):
                            post[i] += wq * psi[x, a, i]
    m = -np.inf
    for i in range(ki):
        if lam[lrow, i] > m:
            m = lam[lrow, i]
    tot = 0.0
    for i in range(ki):
        post[i] *= math.exp(lam[lrow, i] - m)
        tot += post[i]
    for i in range(ki):
        post[i] /= tot
    return direct



@njit(cache=True)
def _sort_by(keys: np.ndarray, idx: np.ndarray, n: int) -> None:
    """Insertion sort of idx[:n] by keys[idx] (small n)."""
    for i in range(1, n):
        v = idx[i]
        j = i - 1
        while j >= 0 and keys[idx[j]] > keys[v]:
            idx[j + 1] = idx[j]
            j -= 1
        idx[j + 1] = v


@njit(cache=True)
def _play(seq: np.ndarray, x: int, y: int, h: int, budget: float, rng: np.random.Generator, geometry: tuple[Any, ...],
          actions: tuple[Any, ...], sensors: tuple[Any, ...], readings: tuple[Any, ...], pl: tuple[Any, ...],
          inst: tuple[Any, ...], n_inst: int, st: tuple[Any, ...], n_f: int, n_e: int, n_lam: int, n_ck: int,
          tol: float, scratch: tuple[Any, ...], horizon: int) -> tuple[float, int, int]:
    """The compiled :func:`rollout` (all arguments given, with fixed types)."""
    logloc, bel, ent, fh, fk, fp, fkp, G, mh, mw, inq, _, head, enext, ef, eslot, lam, inst_f = st
    rows, cols, sub, obstacles, searched = geometry
    turn, adv, sens, acost = actions
    kind, fpr, cov_rule, cov_x, scr_ids, nscr, sir, nsir, fpo, fpn = sensors
    rkind, rkid, rpar, rkp, rkv, rT = readings
    psi, pkid, ppar, pkp, has_dens, dgiven, dens, ikv, ichan, ilog, iflat = pl
    ihead, inxt, ipos, irow = inst
    (plan, skc, sw, tmp, changes, jc, jc_ids, j_log, j_bel, j_ent, j_head, jf, jf_ids, j_mh, j_mw, j_G,
     jl, jl_ids, j_lam, flips, heads, bucket, queue) = scratch
    win_idx, win_w, cdec, tidx, ccard = plan
    # the counts and flags passed to CK.local_update, _draw and _sort_by are run-time values
    # (read from an array, compared), never literal constants: numba compiles one
    # specialisation of a function per combination of literal arguments (a variable that
    # starts at a literal 0 counts too); these are the types ClusterBelief passes, so one
    # compiled local_update serves both
    counts = np.zeros(2, dtype=np.int64)   # journal lengths: cells, factors
    zero, one = counts[0], counts[0] + 1
    yes, no = n_f >= 0, n_f < 0
    jr = (yes, jc, jc_ids, j_log, j_bel, j_ent, j_head, jf, jf_ids, j_mh, j_mw, j_G)
    seed1 = np.zeros(1, dtype=np.int64)  # the factor a local update starts from
    tmp1 = tmp[1]
    skc3 = skc[3]
    moved = np.empty(rows * cols, dtype=np.int64)
    mark = np.zeros(rows * cols, dtype=np.int64)
    vmoved = np.empty(rows * cols, dtype=np.int64)
    vmark = np.zeros(rows * cols, dtype=np.int64)
    kc = bel.shape[1]
    ki = psi.shape[2]
    n_cells = rows * cols
    n_old_l = n_lam
    n0_f = n_f
    n_jl = 0
    n_flip = 0
    n_h = 0
    room_f = fh.shape[0]
    room_e = ef.shape[0]
    room_l = lam.shape[0]
    room_i = inxt.shape[0]
    W = win_idx.shape[2]
    most = 1  # the most factors (and instances) one action can add
    for q in range(fpr.shape[0]):
        most = max(most, int(math.ceil((fpr[q, 0] + 2.0) * (fpr[q, 1] + 2.0))))
    most += n_cells * rkind.shape[0]
    avail = np.empty(turn.shape[0], dtype=np.int64)
    chosen = np.empty(sub * sub, dtype=np.int64)
    newc = np.empty(n_cells, dtype=np.int64)
    incount = np.empty(n_cells, dtype=np.int64)
    centre = np.zeros(n_cells, dtype=np.bool_)
    kcount = np.empty(n_cells, dtype=np.int64)
    slot = -np.ones(n_cells, dtype=np.int64)
    tc = np.empty(n_cells, dtype=np.int64)
    order = np.empty(n_cells, dtype=np.int64)
    rcells = np.empty(n_cells, dtype=np.int64)
    members = np.empty(room_i, dtype=np.int64)     # instance rows read in this view, in order
    post = np.zeros(ki)
    lamx = np.zeros(ki)
    icav = np.zeros(kc)
    inew = np.zeros(kc)
    iold = np.zeros(kc)
    cav = np.zeros(kc)
    qv = np.zeros(max(pkp, 1))
    col = np.zeros(kc)
    Gk = np.zeros((kc, G.shape[2]))
    Gi = np.zeros((kc, pkp))
    Gflat = np.zeros((kc, pkp))
    for xx in range(kc):
        for aa in range(pkp):
            for ii in range(ki):
                Gflat[xx, aa] += psi[xx, aa, ii]
    term = np.zeros(kc)
    wbuf = np.zeros(W)
    pbuf = np.zeros(max(kc, G.shape[2]))
    steps = 0
    k = 0
    status = CK.OK
    eps = 1e-9
    while status == CK.OK:
        # stop early rather than overrun the reserved room
        if n_f + most + 1 > room_f or n_e + (most + 1) * (W + 1) > room_e or n_lam + most + 1 > room_l \
                or n_inst + most + 1 > room_i:
            break
        # -- the next action ----------------------------------------------------------
        if k < seq.shape[0]:
            a = seq[k]
        elif horizon >= 0 and k - seq.shape[0] >= horizon:
            break
        else:
            # the action mask, footprint, instances in view and undo below stand again in
            # _rollout._play on the tree engine's arrays: written out in each (split into
            # helpers, MCTS ran about a fifth slower, _rollout's docstring); keep them in step
            n_av = 0
            for b in range(turn.shape[0]):
                if acost[b] > budget + 1e-12:
                    continue
                hh = (h + turn[b]) % 8
                ok = True
                for stp in range(1, adv[b] + 1):
                    xx = x + stp * _STEPS[hh, 0]
                    yy = y + stp * _STEPS[hh, 1]
                    if xx < 0 or yy < 0 or xx >= cols or yy >= rows or obstacles[yy, xx]:
                        ok = False
                        break
                if ok:
                    avail[n_av] = b
                    n_av += 1
            if n_av == 0:
                break
            a = avail[int(rng.random() * n_av)]
        k += 1
        h = (h + turn[a]) % 8
        x += adv[a] * _STEPS[h, 0]
        y += adv[a] * _STEPS[h, 1]
        budget -= acost[a]
        steps += 1
        s = sens[a]
        if s < 0:
            continue
        # -- the footprint: touched cells, sub-cells in view, new sub-cells by cell -----
        n_tc = zero
        cx = cy = ux = uy = vx = vy = a0 = a1 = hw = 0.0
        if kind[s] == FOOTPRINT:
            along, across, off = fpr[s, 0], fpr[s, 1], fpr[s, 2]
            cx = (x + 0.5) * sub
            cy = (y + 0.5) * sub
            ux = float(_STEPS[h, 0])
            uy = float(_STEPS[h, 1])
            nrm = math.sqrt(ux * ux + uy * uy)
            ux /= nrm
            uy /= nrm
            vx, vy = -uy, ux
            # the footprint rectangle (for the known instances' test below), as in _rollout._play;
            # the sub-cells in view are the footprint's offsets at this heading
            # (_coverage.footprint_offsets: geoplan.footprint's test and eps, row by row) shifted
            # to this cell; tests/test_rollout_cluster_exact.py checks the sub-cells it searches
            a0, a1, hw = off, off + along, across / 2.0
            offs = fpo[s, h]
            bx = x * sub
            by = y * sub
            for r in range(fpn[s, h]):
                gx = x + offs[r, 2]
                gy = y + offs[r, 3]
                if gx < 0 or gy < 0 or gx >= cols or gy >= rows:
                    continue
                ci = gy * cols + gx
                sx = bx + offs[r, 0]
                sy = by + offs[r, 1]
                q = slot[ci]
                if q < 0:
                    q = n_tc
                    slot[ci] = q
                    tc[q] = ci
                    newc[q] = 0
                    incount[q] = 0
                    centre[q] = False
                    n_tc += 1
                incount[q] += 1
                if offs[r, 4] == 1:
                    centre[q] = True
                if not searched[sy, sx]:
                    searched[sy, sx] = True
                    flips[n_flip] = sy * (cols * sub) + sx
                    n_flip += 1
                    bucket[q, newc[q], 0] = sx
                    bucket[q, newc[q], 1] = sy
                    newc[q] += 1
            for q in range(n_tc):
                order[q] = q
                slot[tc[q]] = -1
            _sort_by(tc, order, n_tc)
        # -- cell readings: the rover's cell, or the cells the footprint reads -------------
        n_rc = 0
        if nscr[s] > 0:
            if kind[s] == LOCAL:
                rcells[0] = y * cols + x
                n_rc = 1
            else:
                need = 1.0
                if cov_rule[s] == COV_FRACTION:
                    need = cov_x[s] * sub * sub - 1e-9
                for r in range(n_tc):
                    q = order[r]
                    if (cov_rule[s] == COV_CENTRE and centre[q]) or (cov_rule[s] != COV_CENTRE
                                                                     and incount[q] >= need):
                        rcells[n_rc] = tc[q]
                        n_rc += 1
        for r in range(n_rc):
            ci = rcells[r]
            for m_ in range(nscr[s]):
                if status != CK.OK:
                    break
                rd = scr_ids[s, m_]
                kv = rkv[rd]
                # draw the reading from the predictive (ClusterBelief.sample_readings)
                xs = _draw(bel[ci], kc, rng)
                if rkind[rd] == R_LOCAL:
                    v = _draw(rT[rd, xs, 0], kv, rng)
                else:
                    kid = rkid[rd]
                    par = rpar[rd]
                    nw = zero
                    for j in range(W):
                        if win_idx[kid, ci, j] >= 0:
                            wbuf[nw] = win_w[kid, ci, j]
                            nw += 1
                    j = _draw(wbuf, nw, rng)
                    kk = win_idx[kid, ci, j]
                    if kk == ci:
                        pv = cdec[par, xs]
                    else:
                        for aa in range(rkp[rd]):
                            pbuf[aa] = 0.0
                        for xx in range(kc):
                            pbuf[cdec[par, xx]] += bel[kk, xx]
                        pv = _draw(pbuf, rkp[rd], rng)
                    v = _draw(rT[rd, xs, pv], kv, rng)
                # fold it in (ClusterBelief._fold)
                n_q = 0
                if rkind[rd] == R_LOCAL:
                    mx = 0.0
                    flat = True
                    for xx in range(kc):
                        col[xx] = rT[rd, xx, 0, v]
                        if col[xx] > mx:
                            mx = col[xx]
                        if col[xx] != col[0]:
                            flat = False
                    if flat:
                        continue
                    # (the survey below folds its counts the same way: two inline copies of
                    # journal + fold + rebuild rather than one more call with ~20 arrays)
                    CK.journal_cell(ci, logloc, bel, ent, head, jr, counts)
                    for xx in range(kc):
                        logloc[ci, xx] += math.log(col[xx] / mx) if col[xx] > 0.0 else -np.inf
                    status = _rebuild_cell(ci, logloc, bel, ent, head, enext, ef, eslot, mh, mw, fp, cdec, tidx, ccard,
                                           tmp1, skc3, jr, counts)
                    if status == CK.OK:
                        moved[0] = ci
                        status, _ = CK.local_update(seed1, zero, moved, one, mark, yes, tol, n_ck, fh, fk, fp, fkp, G,
                                                    mh, mw, win_idx, win_w, logloc, head, enext, ef, eslot, cdec, bel,
                                                    ent, tidx, ccard, skc, sw, tmp, changes, jr, counts)
                else:
                    kp = rkp[rd]
                    flat = True
                    for xx in range(kc):
                        for aa in range(kp):
                            Gk[xx, aa] = rT[rd, xx, aa, v]
                            if Gk[xx, aa] != Gk[0, 0]:
                                flat = False
                    if flat:
                        continue
                    kid = rkid[rd]
                    CK.journal_cell(ci, logloc, bel, ent, head, jr, counts)
                    for j in range(W):
                        kk = win_idx[kid, ci, j]
                        if kk >= 0:
                            CK.journal_cell(kk, logloc, bel, ent, head, jr, counts)
                    n_e = _add_factor(ci, kid, rpar[rd], kp, Gk, n_f, n_e, fh, fk, fp, fkp, G, mh, mw, inq, head,
                                      enext, ef, eslot, win_idx)
                    n_f += 1
                    seed1[0] = n_f - 1
                    status, _ = CK.local_update(seed1, one, moved, zero, mark, yes, tol, n_ck, fh, fk, fp, fkp, G, mh,
                                                mw, win_idx, win_w, logloc, head, enext, ef, eslot, cdec, bel, ent,
                                                tidx, ccard, skc, sw, tmp, changes, jr, counts)
        if status != CK.OK:
            break
        # -- instances: the known ones in view, then new ones drawn from the density -------
        if kind[s] != FOOTPRINT or nsir[s] == 0 or n_tc == 0:
            continue
        n_m = 0
        for r in range(n_tc):
            ci = tc[order[r]]
            e = ihead[ci]
            while e >= 0:
                dx = ipos[e, 0] + 0.5 - cx
                dy = ipos[e, 1] + 0.5 - cy
                aa = dx * ux + dy * uy
                bb = dx * vx + dy * vy
                if aa >= a0 - eps and aa <= a1 + eps and abs(bb) <= hw + eps:
                    members[n_m] = irow[e]
                    n_m += 1
                e = inxt[e]
        # how many new instances each cell's new sub-cells hold (sample_instance_counts)
        for r in range(n_tc):
            q = order[r]
            kcount[q] = 0
            if has_dens and newc[q] > 0:
                if dgiven < 0:
                    pr = dens[0]
                else:
                    pr = dens[cdec[dgiven, _draw(bel[tc[q]], kc, rng)]]
                kcount[q] = rng.binomial(newc[q], pr) if pr > 0.0 else 0
        for r in range(n_tc):
            q = order[r]
            n = newc[q]
            if n == 0:
                continue
            ci = tc[q]
            # k distinct sub-cells of the n new ones (Floyd's sampling), read in order
            kk = min(kcount[q], n)
            n_ch = 0
            for jj in range(n - kk, n):
                pick = int(rng.random() * (jj + 1))
                dup = False
                for e2 in range(n_ch):
                    if chosen[e2] == pick:
                        dup = True
                        break
                chosen[n_ch] = jj if dup else pick
                n_ch += 1
            for i1 in range(1, n_ch):
                v1 = chosen[i1]
                j1 = i1 - 1
                while j1 >= 0 and chosen[j1] > v1:
                    chosen[j1 + 1] = chosen[j1]
                    j1 -= 1
                chosen[j1 + 1] = v1
            if n_ch > 0:
                CK.journal_cell(ci, logloc, bel, ent, head, jr, counts)
                for j in range(W):
                    kw = win_idx[pkid, ci, j]
                    if kw >= 0:
                        CK.journal_cell(kw, logloc, bel, ent, head, jr, counts)
            for e2 in range(n_ch):
                # a new instance: a row of lambda, a factor without evidence (flat messages)
                lr = n_lam
                n_lam += 1
                for ii in range(ki):
                    lam[lr, ii] = 0.0
                inst_f[lr] = n_f
                n_e = _add_factor(ci, pkid, ppar, pkp, Gflat, n_f, n_e, fh, fk, fp, fkp, G, mh, mw, inq, head, enext,
                                  ef, eslot, win_idx)
                n_f += 1
                e = n_inst
                n_inst += 1
                ipos[e, 0] = bucket[q, chosen[e2], 0]
                ipos[e, 1] = bucket[q, chosen[e2], 1]
                irow[e] = lr
                heads[n_h, 0] = ci
                heads[n_h, 1] = ihead[ci]
                n_h += 1
                inxt[e] = ihead[ci]
                ihead[ci] = e
                members[n_m] = lr
                n_m += 1
            # the survey: with a density given a cell variable the counts are evidence
            if dgiven >= 0:
                mx = -np.inf
                for xx in range(kc):
                    rho = dens[cdec[dgiven, xx]]
                    t = 0.0
                    if kk > 0:
                        t += kk * math.log(rho) if rho > 0.0 else -np.inf
                    if n - kk > 0:
                        t += (n - kk) * math.log1p(-rho) if rho < 1.0 else -np.inf
                    term[xx] = t
                    if t > mx:
                        mx = t
                flat = True
                for xx in range(kc):
                    if term[xx] != term[0]:
                        flat = False
                if not flat and mx > -np.inf:
                    # (journal + fold + rebuild as for a cell reading above, written out twice)
                    CK.journal_cell(ci, logloc, bel, ent, head, jr, counts)
                    for xx in range(kc):
                        logloc[ci, xx] += term[xx] - mx
                    status = _rebuild_cell(ci, logloc, bel, ent, head, enext, ef, eslot, mh, mw, fp, cdec, tidx, ccard,
                                           tmp1, skc3, jr, counts)
                    if status == CK.OK:
                        moved[0] = ci
                        status, _ = CK.local_update(seed1, zero, moved, one, mark, yes, tol, n_ck, fh, fk, fp, fkp, G,
                                                    mh, mw, win_idx, win_w, logloc, head, enext, ef, eslot, cdec, bel,
                                                    ent, tidx, ccard, skc, sw, tmp, changes, jr, counts)
                    if status != CK.OK:
                        break
        if status != CK.OK:
            break
        # the readings of every instance in view, drawn and folded in one by one
        n_v = zero
        for r in range(n_m):
            lr = members[r]
            f = inst_f[lr]
            direct = _instance_posterior(f, lr, logloc, bel, fh, fp, mh, mw, head, enext, ef, eslot, lam, win_idx,
                                         win_w, cdec,
                                psi, pkid, ppar, pkp, post, cav, qv)
            si = _draw(post, ki, rng)
            if lr < n_old_l and not jl[lr]:
                jl[lr] = True
                jl_ids[n_jl] = lr
                n_jl += 1
                for ii in range(ki):
                    j_lam[lr, ii] = lam[lr, ii]
            changed = False
            for m_ in range(nsir[s]):
                c_ = sir[s, m_]
                v = _draw(ichan[c_, si], ikv[c_], rng)
                if iflat[c_, v]:
                    continue
                changed = True
                for ii in range(ki):
                    lam[lr, ii] += ilog[c_, v, ii]
            if not changed:
                continue
            mx = -np.inf
            for ii in range(ki):
                if lam[lr, ii] > mx:
                    mx = lam[lr, ii]
            if mx == -np.inf:
                status = CK.IMPOSSIBLE
                break
            for ii in range(ki):
                lam[lr, ii] -= mx
            # CK.instance_table(psi, lam[lr], Gi), without its allocation
            mx = -np.inf
            for ii in range(ki):
                if lam[lr, ii] > mx:
                    mx = lam[lr, ii]
            for ii in range(ki):
                lamx[ii] = np.exp(lam[lr, ii] - mx)
            for xx in range(psi.shape[0]):
                for aa in range(psi.shape[1]):
                    gs = 0.0
                    for ii in range(ki):
                        gs += psi[xx, aa, ii] * lamx[ii]
                    Gi[xx, aa] = gs
            gm = 0.0
            for xx in range(kc):
                for aa in range(pkp):
                    if Gi[xx, aa] > gm:
                        gm = Gi[xx, aa]
            if f < jf.shape[0] and not jf[f]:  # CK.journal_factor (f older than the rollout)
                jf[f] = True
                jf_ids[counts[1]] = f
                counts[1] += 1
                for xx in range(kc):
                    j_mh[f, xx] = mh[f, xx]
                    for aa in range(G.shape[2]):
                        j_G[f, xx, aa] = G[f, xx, aa]
                for j in range(W):
                    for aa in range(mw.shape[2]):
                        j_mw[f, j, aa] = mw[f, j, aa]
            for xx in range(kc):
                for aa in range(pkp):
                    G[f, xx, aa] = Gi[xx, aa] / gm
            hst = fh[f]
            solo = ppar < 0  # no kernel parent and no window cell besides the host
            wh = 0.0
            for j in range(W):
                kw = win_idx[pkid, hst, j]
                if kw == hst:
                    wh = win_w[pkid, hst, j]
                elif kw >= 0:
                    solo = False
            if solo:
                # CK.local_update from seed f without spread, written out for this factor (the
                # host's message only; the same arithmetic in the same order, hence the same
                # beliefs bit for bit): one call of local_update per instance read costs
                # a reference count up and down for each of its ~45 arrays
                n1 = 0
                safe = True
                for xx in range(kc):
                    iold[xx] = mh[f, xx]
                    if mh[f, xx] < 1e-280:  # CK._TINY
                        safe = False
                if safe and direct:
                    # bel[hst] and mh[f] have not changed since _instance_posterior: its
                    # cavity is this one, bit for bit (the same divisions, sum and scaling)
                    for xx in range(kc):
                        icav[xx] = cav[xx]
                else:
                    if safe:
                        tot = 0.0
                        for xx in range(kc):
                            icav[xx] = bel[hst, xx] / mh[f, xx]
                            tot += icav[xx]
                    else:
                        tot = CK._product(hst, f, -1, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, icav)
                    if tot > 1e-300:  # as CK.local_update
                        inv = 1.0 / tot
                        for xx in range(kc):
                            icav[xx] *= inv
                    elif tot > 0.0:
                        for xx in range(kc):
                            icav[xx] /= tot
                for xx in range(kc):
                    inew[xx] = wh * G[f, xx, 0]
                C = 0.0  # (CK.local_update's host re-send, written out: see above)
                for xx in range(kc):
                    C += icav[xx] * inew[xx]
                if not (C > 0.0) or not np.isfinite(C):
                    status = CK.IMPOSSIBLE
                    break
                tot = 0.0
                for xx in range(kc):
                    tot += inew[xx]
                d = 0.0
                inv = 1.0 / tot if tot > 1e-300 else 0.0  # as CK.local_update
                for xx in range(kc):
                    v = inew[xx] * inv if inv > 0.0 else inew[xx] / tot
                    if abs(v - mh[f, xx]) > d:
                        d = abs(v - mh[f, xx])
                    mh[f, xx] = v
                if d > tol:
                    CK.journal_cell(hst, logloc, bel, ent, head, jr, counts)
                    safe = True
                    for xx in range(kc):
                        if iold[xx] < 1e-150:
                            safe = False
                            break
                    tot = 0.0
                    if safe:
                        for xx in range(kc):
                            bel[hst, xx] *= mh[f, xx] / iold[xx]
                            tot += bel[hst, xx]
                    if safe and tot > 1e-250 and np.isfinite(tot):
                        inv = 1.0 / tot  # as CK.local_update: one division, then kc products
                        for xx in range(kc):
                            bel[hst, xx] *= inv
                    else:
                        status = CK.recompute(hst, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, bel, ent, tidx,
                                              ccard, tmp1, skc3)
                        if status != CK.OK:
                            break
                    moved[0] = hst
                    n1 = 1
            else:
                seed1[0] = f
                status, n1 = CK.local_update(seed1, one, moved, zero, mark, no, tol, n_ck, fh, fk, fp, fkp, G, mh, mw,
                                             win_idx, win_w, logloc, head, enext, ef, eslot, cdec, bel, ent, tidx,
                                             ccard, skc, sw, tmp, changes, jr, counts)
                if status != CK.OK:
                    break
            for r1 in range(n1):
                c1 = moved[r1]
                if vmark[c1] == 0:
                    vmark[c1] = 1
                    vmoved[n_v] = c1
                    n_v += 1
        # the view's readings spread along the kernels once (ClusterBelief.sample_and_update)
        for r1 in range(n_v):
            moved[r1] = vmoved[r1]
            vmark[vmoved[r1]] = 0
        if status == CK.OK and n_v > 0:
            status, _ = CK.local_update(seed1, zero, moved, n_v, mark, yes, tol, n_ck, fh, fk, fp, fkp, G, mh, mw,
                                        win_idx, win_w, logloc, head, enext, ef, eslot, cdec, bel, ent, tidx, ccard,
                                        skc, sw, tmp, changes, jr, counts)
    # -- the gain, then undo ------------------------------------------------------------
    gain = 0.0
    for r in range(counts[0]):
        c = jc_ids[r]
        gain += j_ent[c] - CK.cluster_entropy(bel[c], tidx, cdec, ccard, tmp[1])
    for r in range(counts[0]):
        c = jc_ids[r]
        for xx in range(kc):
            logloc[c, xx] = j_log[c, xx]
            bel[c, xx] = j_bel[c, xx]
        ent[c] = j_ent[c]
        head[c] = j_head[c]
        jc[c] = False
    n_kf = n_ck * n_cells  # cell kernel factors: their tables never change (CK.local_update)
    for r in range(counts[1]):
        f = jf_ids[r]
        for xx in range(kc):
            mh[f, xx] = j_mh[f, xx]
        if f >= n_kf:
            for xx in range(kc):
                for aa in range(G.shape[2]):
                    G[f, xx, aa] = j_G[f, xx, aa]
        for j in range(W):
            for aa in range(mw.shape[2]):
                mw[f, j, aa] = j_mw[f, j, aa]
        jf[f] = False
    for r in range(n_jl):
        lr = jl_ids[r]
        for ii in range(ki):
            lam[lr, ii] = j_lam[lr, ii]
        jl[lr] = False
    flat_s = searched.reshape(-1)
    for r in range(n_flip):
        flat_s[flips[r]] = False
    for r in range(n_h - 1, -1, -1):
        ihead[heads[r, 0]] = heads[r, 1]
    return gain, steps, n_f - n0_f
