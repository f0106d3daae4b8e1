"""Compiled rollouts for MCTS: a whole action sequence simulated against the belief.

Why :func:`_play` stays one long compiled function (this module is over 400 lines for it):
splitting it into helpers (the footprint, the action mask, the instance sampling, the
read-and-fold, the undo) was tried twice, and both times MCTS ran about a fifth slower
(benchmarks/bench_mcts.py), so both splits were reverted.  numba increfs and decrefs every
array argument of a call it does not inline, and those helpers take many arrays and run in
the innermost loops; ``inline="always"`` helpers escape that but are compiled anew at each
call site (compile time), so only the two small ones at the end are.  What guards the
written-out form is tests/test_rollout_exact.py: a Python twin of the whole rollout
(tests/rollout_twin.py), built from the project's own action mask, footprint, map and belief
updates and fed the same random numbers, must agree with it exactly -- the steps, the copies
and instances created, the gain to 1e-12 bits, the generator's state afterwards, and
everything restored.  (A copy that leaves out the footprint's last sub-cell fails 9 of its 17
cases, while the statistical comparisons with the Python rollout still pass.)

One call plays the given actions and then random ones until the budget is spent, drawing
every reading from the belief as updated by the readings before it (docs/model.md section 12),
as :func:`geoplan.planners.mcts.rollout_reward` does in Python (a density given the target
makes each cell's count of new instances evidence, folded in as :meth:`Belief.survey` does),
and undoes every change before returning.  The belief's arrays travel as the kernels' named tuples
``S, P, W`` (:mod:`knowledge.inference.tree_arrays`, from ``Belief.kernel_arrays()``), read by
field name (:func:`rollout` passes them to the compiled code as plain tuples, named on entry);
the rest are plain arrays
prepared by :class:`RolloutArrays`.  What the rollout reads of the belief is
:class:`knowledge.inference.interface.CompiledTreeBelief`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from knowledge._jit import njit
from knowledge.inference import kernels as K
from knowledge.inference.tree_arrays import PlanArrays, ScratchArrays, StateArrays
from knowledge.language import CELL

from ..mission import Mission
from ..rover import STEPS
from ..sensors import RoverMap
from ._coverage import footprint_offsets

if TYPE_CHECKING:  # pragma: no cover
    from knowledge.inference.interface import CompiledTreeBelief, PlannerBelief

    #: what the rollout wrappers accept for their scalars (they convert them with int() / float())
    _Int = int | np.integer[Any]
    _Float = float | np.floating[Any]

__all__ = ["RolloutArrays", "prepare", "rollout"]

_STEPS = np.array(STEPS, dtype=np.int64)

#: sensor kinds
FOOTPRINT, LOCAL = 0, 1
#: how a local reading is folded in: through a channel of a cell unit, or as a bare reading
CHANNEL, BARE = 0, 1


# alike in shape to _rollout_cluster.ClusterRolloutArrays: each engine's rollout takes arrays
# of its own (different belief arrays, sensors and instance rows), so the two are kept apart
@dataclass
class RolloutArrays:
    """Everything a compiled rollout needs besides the belief's tuples."""

    geometry: tuple[Any, ...]      # (rows, cols, subgrid, obstacles)
    actions: tuple[Any, ...]       # (turn, advance, sensor) per action
    sensors: tuple[Any, ...]       # (kind, cost, footprint (n, 3), unit type, channels (n, m), n_channels, local kind,
    #                                 footprint offsets (n, 8, m, 5) and counts (n, 8): _coverage.footprint_offsets,
    #                                 bare: the root node (1,) a bare reading reads, None if no sensor reads bare)
    density: tuple[Any, ...]       # (per-state density (K,), constant?, survey: the likelihood buffer (K,) of the
    #                                 counts as evidence, None if the density is constant)
    inst: tuple[Any, ...]          # (head (cells,), next, pos (n, 2), copy) : recognised instances by cell
    n_inst: int
    cell_unit: np.ndarray  # (types, cells) copy of each cell unit, -1 if none
    #: buffers a rollout reuses (allocated once per decision, not once per rollout)
    scratch: tuple[Any, ...] = ()


def unsupported_reason(mission: Mission, belief: PlannerBelief) -> str | None:
    """Why no compiled rollout plays ``mission`` on ``belief`` like the Python rollout (None
    when one does: :func:`rollout` on the tree engine, :func:`geoplan.planners._rollout_cluster.rollout`
    on the general engine).  The tree rollout charges the sensors' costs only, so motions
    that cost budget go to the Python rollout there."""
    engine = getattr(belief, "engine", "")
    # imperfect detection (misses, clutter: docs/model.md section 10.3) is drawn by the Python rollout only
    if any(s.detection != 1.0 or s.false_detection != 0.0 for s in mission.sensors.values() if s.kind == "footprint"):
        return "a footprint sensor misses instances or sees clutter (drawn by the Python rollout only)"
    if engine == "cluster":
        from . import _rollout_cluster

        return _rollout_cluster.unsupported_reason(mission, belief)
    if engine != "tree":
        return f"no compiled rollout for engine {engine!r}"
    if any(mo.cost != 0.0 for mo in mission.motions):
        return "a motion costs budget (the tree engine's compiled rollout charges sensors only)"
    model = mission.model
    for spec in mission.sensors.values():
        if spec.kind == "footprint" and any(model.variables[r].plate == CELL
                                            for r in model.sensors[spec.reads].readings):
            return (f"sensor '{spec.name}' reads cell variables under its footprint (the tree engine's compiled "
                    "rollout reads instances only)")
    return None


def supported(mission: Mission, belief: PlannerBelief) -> bool:
    """Whether a compiled rollout plays this mission exactly like the Python rollout (see
    :func:`unsupported_reason`)."""
    return unsupported_reason(mission, belief) is None


def prepare(mission: Mission, belief: CompiledTreeBelief, rmap: RoverMap, spare: int = 20000) -> RolloutArrays:
    """Arrays of ``mission`` and ``rmap`` for :func:`rollout`; reserves ``spare`` new copies
    (a rollout that would need more stops early)."""
    p = belief.plan
    model = mission.model
    names = list(mission.sensors)
    # the action arrays as _rollout_cluster.prepare builds them (that one adds each action's
    # cost): three lines kept beside the rest of each engine's prepare; keep them in step
    turn = np.array([a.motion.turn for a in mission.actions], dtype=np.int64)
    adv = np.array([a.motion.advance for a in mission.actions], dtype=np.int64)
    sens = np.array([names.index(a.sensor) if a.sensor else -1 for a in mission.actions], dtype=np.int64)
    n_s = len(names)
    kind = np.zeros(n_s, dtype=np.int64)
    cost = np.zeros(n_s)
    fp = np.zeros((n_s, 3))
    utype = -np.ones(n_s, dtype=np.int64)
    chans = -np.ones((n_s, max(len(p.chan_names), 1)), dtype=np.int64)
    nch = np.zeros(n_s, dtype=np.int64)
    lkind = np.zeros(n_s, dtype=np.int64)
    plate = None
    for s, name in enumerate(names):
        spec = mission.sensors[name]
        cost[s] = spec.cost
        reads = list(model.sensors[spec.reads].readings)
        if spec.kind == "footprint":
            assert spec.footprint is not None
            kind[s] = FOOTPRINT
            fp[s] = (spec.footprint.along, spec.footprint.across, spec.footprint.offset)
            inst_reads = [r for r in reads if model.variables[r].plate != CELL]
            if inst_reads:
                plate = model.variables[inst_reads[0]].plate
                cs = [p.channel_of(r) for r in inst_reads]
                utype[s] = p.type_of_channel(cs[0])
                chans[s, :len(cs)] = cs
                nch[s] = len(cs)
        else:
            kind[s] = LOCAL
            cell_reads = [r for r in reads if model.variables[r].plate == CELL]
            r0 = cell_reads[0]
            if r0 in p.chan_names:
                cs = [p.channel_of(r) for r in cell_reads]
                utype[s] = p.type_of_channel(cs[0])
                chans[s, :len(cs)] = cs
                nch[s] = len(cs)
                lkind[s] = CHANNEL
            else:
                t, _ = p.node_of(r0)
                utype[s] = t
                lkind[s] = BARE
    dens = np.zeros(len(p.prior))
    const = True
    if plate is not None and plate in p.density_target:
        dens = p.density_target[plate].copy()
        const = bool(np.all(dens == dens[0]))
    obstacles = mission.obstacles if mission.obstacles is not None else np.zeros((mission.rows, mission.cols), bool)
    n_cells = mission.rows * mission.cols
    # the recognised instances by cell, listed as _rollout_cluster.prepare lists them (with each
    # instance's root copy here, its lambda row there): keep the two lists' layout in step
    known = [(key, i) for key, i in rmap.known.items() if plate is not None and key[0] == plate]
    cap = len(known) + spare
    head = -np.ones(n_cells, dtype=np.int64)
    nxt = -np.ones(cap, dtype=np.int64)
    pos = np.zeros((cap, 2), dtype=np.int64)
    cop = np.zeros(cap, dtype=np.int64)
    copies, inst_plate = belief.instance_copies, plate or ""  # known is empty when there is no plate
    for k, ((_, sx, sy), i) in enumerate(known):
        cell = (sy // rmap.subgrid) * mission.cols + sx // rmap.subgrid
        pos[k] = (sx, sy)
        cop[k] = copies[(inst_plate, (sy // rmap.subgrid, sx // rmap.subgrid))][i][0]  # the instance's root copy
        nxt[k] = head[cell]
        head[cell] = k
    cell_unit = -np.ones((len(p.type_first), n_cells), dtype=np.int64)
    for (t, (r, c)), cid in belief.cell_units.items():
        cell_unit[t, r * mission.cols + c] = cid
    belief.reserve(belief.n_copies + spare)
    n = belief.n_copies
    reach = max([abs(f[2]) + float(np.hypot(f[0], f[1] / 2.0)) for f in fp] + [0.0])
    span = 2 * int(np.ceil(reach / mission.subgrid)) + 3
    scratch = (
        np.zeros(n, dtype=np.bool_),                               # touched
        np.empty(n, dtype=np.int64),                               # t_ids
        np.empty((n, *belief.lam.shape[1:])),                      # t_lam
        np.empty((n, *belief.msg.shape[1:])),                      # t_msg
        np.empty((n, belief.gst.shape[1])),                        # t_gst
        np.empty(rmap.searched.size, dtype=np.int64),              # flips
        np.empty((cap, 2), dtype=np.int64),                        # heads
        np.empty((cell_unit.size, 2), dtype=np.int64),             # units
        np.empty((min(span * span, n_cells), mission.subgrid ** 2, 2), dtype=np.int64),  # bucket
    )
    fpo, fpn = footprint_offsets(fp, mission.subgrid)
    # the paths a mission cannot take are left out of the compiled rollout: ``bare`` and
    # ``survey`` are None then, and numba prunes the branches on them before typing (one
    # signature per kind of mission; see rollout)
    bare = np.zeros(1, dtype=np.int64) if bool(np.any(lkind == BARE)) else None
    survey = None if const else np.zeros(len(dens))
    return RolloutArrays((mission.rows, mission.cols, mission.subgrid, obstacles), (turn, adv, sens),
                         (kind, cost, fp, utype, chans, nch, lkind, fpo, fpn, bare), (dens, const, survey),
                         (head, nxt, pos, cop), len(known), cell_unit, scratch)


def rollout(seq: np.ndarray | list[int], x: _Int, y: _Int, h: _Int, budget: _Float, rng: np.random.Generator,
            S: StateArrays, P: PlanArrays, W: ScratchArrays, n_copies: _Int, searched: np.ndarray,
            geometry: tuple[Any, ...], actions: tuple[Any, ...], sensors: tuple[Any, ...], density: tuple[Any, ...],
            inst: tuple[Any, ...], n_inst: _Int, cell_unit: np.ndarray, scratch: tuple[Any, ...],
            horizon: _Int = -1) -> tuple[float, int, int]:
    """Play ``seq`` then random actions until no affordable action remains (or ``horizon``
    random actions, when it is not negative); undo everything.

    Returns (information gain in bits, number of actions played, copies created).  The
    scalars are normalised here (``seq`` to int64, the pose, counts and horizon to int, the
    budget to float) so that the compiled rollout has one signature whatever the caller
    passes (each further signature is a compilation of its own).
    """
    # ``bare`` and ``survey`` (set by prepare, None for a path the mission cannot take) are
    # passed on as arguments of their own: numba prunes a branch on a None argument before
    # typing, not one on a tuple's element
    return _play(np.ascontiguousarray(seq, dtype=np.int64), int(x), int(y), int(h), float(budget), rng,
                 tuple(S), tuple(P), tuple(W),
                 int(n_copies), searched, geometry, actions, sensors, density, inst, int(n_inst), cell_unit,
                 scratch, sensors[9], density[2], int(horizon))


@njit(cache=True)
def _play(seq: np.ndarray, x: int, y: int, h: int, budget: float, rng: np.random.Generator,
          state: tuple[Any, ...], plan: tuple[Any, ...], scratch_w: tuple[Any, ...], n_copies: int,
          searched: np.ndarray, geometry: tuple[Any, ...],
          actions: tuple[Any, ...], sensors: tuple[Any, ...], density: tuple[Any, ...], inst: tuple[Any, ...],
          n_inst: int, cell_unit: np.ndarray, scratch: tuple[Any, ...], bare: np.ndarray | None,
          survey: np.ndarray | None, horizon: int) -> tuple[float, int, int]:
    """The compiled :func:`rollout` (all arguments given, with fixed types; the belief's
    arrays as plain tuples, named here: see :mod:`knowledge.inference.kernels`)."""
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch_w)
    copy_type, copy_cell, lam, msg, gst = S.copy_type, S.copy_cell, S.lam, S.msg, S.gst
    ev, zc, marg, ent = S.ev, S.zc, S.marg, S.ent
    prior = P.prior
    rows, cols, sub, obstacles = geometry
    turn, adv, sens = actions
    kind, cost, fp, utype, chans, nch, lkind, fpo, fpn, _ = sensors  # bare: an argument of its own
    dens, const, _ = density  # survey: an argument of its own
    head, nxt, ipos, icopy = inst
    Kc = prior.shape[0]
    n_cells = rows * cols
    # -- the journal --------------------------------------------------------------------
    # rows of the targets' arrays saved when a cell is first touched (``ent`` is never written:
    # the updates run without entropy tracking, and the gain is computed at the end)
    ev0, zc0, marg0 = np.empty_like(ev), np.empty_like(zc), np.empty_like(marg)
    cap = lam.shape[0]
    # buffers sized to their bounds, never grown (an array that may be replaced inside the hot
    # loops keeps the compiler from hoisting its loads); ``touched`` marks the copies that
    # existed before the rollout and have been saved
    touched, t_ids, t_lam, t_msg, t_gst, flips, heads, units, bucket = scratch
    n_t = 0
    n_f = 0
    n_h = 0
    n_u = 0
    n0_copies, n0_inst = n_copies, n_inst
    dirty = np.zeros(n_cells, dtype=np.bool_)
    # the survey evidence of a density given the target (update_core writes ``ent``: saved)
    ent_dirty = np.zeros(n_cells, dtype=np.bool_)
    ent_sv = np.zeros(n_cells)
    s_one = np.ones(prior.shape[0])
    s_tmp = np.zeros(prior.shape[0])
    none = np.zeros(0, dtype=np.int64)
    none_l = np.zeros((0, lam.shape[2]))
    no_track = n_cells < 0  # False, typed as a plain bool
    pend = np.empty(nxt.shape[0], dtype=np.int64)  # copies a view reads, in order
    liks = W.liks
    out = np.zeros(chans.shape[1], dtype=np.int64)
    newc = np.zeros(n_cells, dtype=np.int64)   # by touched-cell slot: new sub-cells in view
    kc = np.zeros(n_cells, dtype=np.int64)     # by slot: new instances they hold
    slot = -np.ones(n_cells, dtype=np.int64)   # by cell: its slot in this view, -1 if untouched
    tc = np.empty(n_cells, dtype=np.int64)
    room_copies = lam.shape[0]
    room_inst = nxt.shape[0]
    most = 1  # the most sub-cells (so new instances) one view can cover
    for q in range(fp.shape[0]):
        most = max(most, int(math.ceil((fp[q, 0] + 2.0) * (fp[q, 1] + 2.0))))
    avail = np.empty(turn.shape[0], dtype=np.int64)
    chosen = np.empty(sub * sub, dtype=np.int64)
    n_chosen = 0
    steps = 0
    k = 0
    # Each kernel has one call site below (a local reading of a cell unit and the instances
    # of a view are gathered and read in one loop): every inlined call site is compiled
    # anew, and the compile time grows with them.  The save-and-read blocks stay written out
    # rather than as a helper over the tuples (a fifth of the speed, bench_mcts.py).
    # _rollout_cluster._play is this loop again on the general engine's arrays, written out for
    # the same reason: the blocks marked "as in _rollout_cluster._play" must be kept in step.
    while True:
        # stop early rather than overrun the reserved room (a view adds at most one copy per
        # sub-cell it covers, a local reading one)
        if n_copies + most + 1 > room_copies or n_inst + most + 1 > room_inst:
            break
        # -- the next action ----------------------------------------------------------
        # (as in _rollout_cluster._play, which checks each action's whole cost, not the sensor's)
        if k < seq.shape[0]:
            a = seq[k]
        elif horizon >= 0 and k - seq.shape[0] >= horizon:
            break
        else:
            n_av = 0
            for b in range(turn.shape[0]):
                s = sens[b]
                if s >= 0 and cost[s] > budget + 1e-12:
                    continue
                hh = (h + turn[b]) % 8
                ok = True
                for st in range(1, adv[b] + 1):
                    xx = x + st * _STEPS[hh, 0]
                    yy = y + st * _STEPS[hh, 1]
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
        s = sens[a]
        steps += 1
        if s < 0:
            continue
        budget -= cost[s]
        cell = y * cols + x
        # the copies this action reads, gathered into ``pend`` and read in one loop below
        # (one inlined call site of the read: each costs compile time)
        n_pend = 0
        n_tc = 0
        cx = cy = ux = uy = vx = vy = a0 = a1 = hw = 0.0
        eps = 1e-9
        if kind[s] == LOCAL:
            t = utype[s]
            if bare is not None and lkind[s] == BARE:
                # a bare reading of a new copy's root (``bare``, [0]): drawn, then folded in on
                # the node.  A new copy is written out here and twice below: as an inlined
                # helper (with the read) it cost a fifth of the speed (bench_mcts.py); keep the
                # three in step
                c = n_copies
                n_copies += 1
                copy_type[c] = t
                copy_cell[c] = cell
                lam[c] = 1.0
                msg[c] = 1.0
                gst[c] = 1.0
                root = K.sample_copy(c, none, out, rng, S, P, W)
                for v in range(liks.shape[1]):
                    liks[0, v] = 0.0
                liks[0, root] = 1.0
                _save(c, copy_type, copy_cell, P.type_kernel, P.win_idx, dirty, ev, zc, marg, ev0, zc0, marg0)
                # the compiled update_one (with the signature Belief.update compiles) rather
                # than an inlined update_copy: one less copy of the update to compile
                K.update_one(c, none, none_l, bare, liks[:1], state, plan, scratch_w, no_track)
                continue
            # the cell unit's channels, read like an instance in view
            c = cell_unit[t, cell]
            if c < 0:
                # a new copy, as for the bare reading above (written out, see there)
                c = n_copies
                n_copies += 1
                copy_type[c] = t
                copy_cell[c] = cell
                lam[c] = 1.0
                msg[c] = 1.0
                gst[c] = 1.0
                cell_unit[t, cell] = c
                units[n_u, 0] = t
                units[n_u, 1] = cell
                n_u += 1
            pend[0] = c
            n_pend = 1
        else:
            # -- a footprint: which sub-cells, which of them new ----------------------------
            # the rectangle (cx .. hw) for the known instances' test below, as in
            # _rollout_cluster._play; the sub-cells in view are the footprint's offsets at this
            # heading (_coverage.footprint_offsets, the same test and order) shifted to this cell
            along, across, off = fp[s, 0], fp[s, 1], fp[s, 2]
            cx = (x + 0.5) * sub
            cy = (y + 0.5) * sub
            ux = float(_STEPS[h, 0])
            uy = float(_STEPS[h, 1])
            nrm = math.sqrt(ux * ux + uy * uy)
            ux /= nrm
            uy /= nrm
            vx, vy = -uy, ux
            a0, a1, hw = off, off + along, across / 2.0
            t = utype[s]
            # one pass over the footprint's sub-cells, row by row: the cells it touches, and the
            # sub-cells not searched before (marked searched now), gathered by cell (as in
            # _rollout_cluster._play, whose pass also counts the sub-cells in view and the centre)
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
                    n_tc += 1
                if not searched[sy, sx]:
                    searched[sy, sx] = True
                    flips[n_f] = sy * (cols * sub) + sx
                    n_f += 1
                    bucket[q, newc[q], 0] = sx
                    bucket[q, newc[q], 1] = sy
                    newc[q] += 1
        touched_cells = tc[:n_tc]
        # Phase -1 reads the cell unit of a local reading, or the instances already known in
        # a footprint's view; phase q >= 0 places the new instances of touched cell q and
        # reads them.  The random draws keep the order of reading them one by one.
        phase = -1
        while phase < n_tc:
            if phase < 0:
                if kind[s] != LOCAL and t >= 0:
                    # the known instances in view, as in _rollout_cluster._play
                    for q in range(n_tc):
                        ci = touched_cells[q]
                        e = head[ci]
                        while e >= 0:
                            dx = ipos[e, 0] + 0.5 - cx
                            dy = ipos[e, 1] + 0.5 - cy
                            aa = dx * ux + dy * uy
                            bb = dx * vx + dy * vy
                            if aa >= a0 - eps and aa <= a1 + eps and abs(bb) <= hw + eps:
                                pend[n_pend] = icopy[e]
                                n_pend += 1
                            e = nxt[e]
            else:
                # the new instances: k distinct sub-cells of the cell's n new ones (Floyd's
                # sampling, drawn as in _rollout_cluster._play, which then sorts them: keep the
                # draws in step)
                q = phase
                n_pend = 0
                ci = touched_cells[q]
                slot[ci] = -1
                n = newc[q]
                kk = min(kc[q], n)
                for jj in range(n - kk, n):
                    pick = int(rng.random() * (jj + 1))
                    dup = False
                    for e2 in range(n_chosen):
                        if chosen[e2] == pick:
                            dup = True
                            break
                    chosen[n_chosen] = jj if dup else pick
                    n_chosen += 1
                for e2 in range(n_chosen):
                    sx = bucket[q, chosen[e2], 0]
                    sy = bucket[q, chosen[e2], 1]
                    # a new copy (written out, see the bare reading above), then the instance
                    # pushed on its cell's list as in _rollout_cluster._play
                    c = n_copies
                    n_copies += 1
                    copy_type[c] = t
                    copy_cell[c] = ci
                    lam[c] = 1.0
                    msg[c] = 1.0
                    gst[c] = 1.0
                    e = n_inst
                    n_inst += 1
                    ipos[e, 0] = sx
                    ipos[e, 1] = sy
                    icopy[e] = c
                    heads[n_h, 0] = ci
                    heads[n_h, 1] = head[ci]
                    n_h += 1
                    nxt[e] = head[ci]
                    head[ci] = e
                    pend[n_pend] = c
                    n_pend += 1
                n_chosen = 0
            for r in range(n_pend):
                c = pend[r]
                if c < touched.shape[0] and not touched[c]:  # only copies older than the rollout
                    touched[c] = True
                    t_ids[n_t] = c
                    _copy_row(lam, t_lam, c, n_t)
                    _copy_row(msg, t_msg, c, n_t)
                    _copy_row(gst, t_gst, c, n_t)
                    n_t += 1
                _save(c, copy_type, copy_cell, P.type_kernel, P.win_idx, dirty, ev, zc, marg, ev0, zc0, marg0)
                K.sample_update_copy(c, chans[s, :nch[s]], out, rng, S, P, W)
            if phase < 0:
                # how many new instances each cell's new sub-cells hold
                for q in range(n_tc):
                    ci = touched_cells[q]
                    n = newc[q]
                    if n > 0 and t >= 0:
                        if const:
                            pr = dens[0]
                        else:
                            u = rng.random()
                            acc = 0.0
                            l = Kc - 1
                            for ll in range(Kc):
                                acc += marg[ci, ll]
                                if u < acc:
                                    l = ll
                                    break
                            pr = dens[l]
                        kc[q] = rng.binomial(n, pr) if pr > 0.0 else 0
                        if survey is not None:  # not const
                            # a density given the target: the counts are evidence on it,
                            # p_l^k (1 - p_l)^(n - k), as Belief.survey folds them in
                            s_lik = survey
                            kq = kc[q]
                            mx = -np.inf
                            for ll in range(Kc):
                                tl = 0.0
                                if kq > 0:
                                    tl += kq * math.log(dens[ll]) if dens[ll] > 0.0 else -np.inf
                                if n - kq > 0:
                                    tl += (n - kq) * math.log1p(-dens[ll]) if dens[ll] < 1.0 else -np.inf
                                s_lik[ll] = tl
                                if tl > mx:
                                    mx = tl
                            for ll in range(Kc):
                                s_lik[ll] = math.exp(s_lik[ll] - mx)
                            if not dirty[ci]:
                                dirty[ci] = True
                                for ll in range(Kc):
                                    ev0[ci, ll] = ev[ci, ll]
                                    zc0[ci, ll] = zc[ci, ll]
                                    marg0[ci, ll] = marg[ci, ll]
                            if not ent_dirty[ci]:
                                ent_dirty[ci] = True
                                ent_sv[ci] = ent[ci]
                            K.update_core(ci, s_lik, s_one, ev, zc, marg, ent, prior, s_tmp)
                    else:
                        kc[q] = 0
            phase += 1
    # -- the gain, then undo ------------------------------------------------------------
    gain = 0.0
    for i in range(n_cells):
        if dirty[i]:
            hn = 0.0
            for l in range(Kc):
                pl = marg[i, l]
                if pl > 0.0:
                    hn -= pl * math.log(pl)
            gain += (ent_sv[i] if ent_dirty[i] else ent[i]) - hn * 1.4426950408889634
            if ent_dirty[i]:
                ent[i] = ent_sv[i]
    created = n_copies - n0_copies
    for i in range(n_cells):
        if dirty[i]:
            _copy_row(ev0, ev, i, i)
            _copy_row(zc0, zc, i, i)
            _copy_row(marg0, marg, i, i)
    for q in range(n_t):
        c = t_ids[q]
        _copy_row(t_lam, lam, q, c)
        _copy_row(t_msg, msg, q, c)
        _copy_row(t_gst, gst, q, c)
        touched[c] = False
    # the map's and the instance lists' undo, as in _rollout_cluster._play
    flat = searched.reshape(-1)  # a view: the map is C-contiguous
    for q in range(n_f):
        flat[flips[q]] = False
    for q in range(n_h - 1, -1, -1):
        head[heads[q, 0]] = heads[q, 1]
    for q in range(n_u):
        cell_unit[units[q, 0], units[q, 1]] = -1
    return gain, steps, created


@njit(cache=True, inline="always")
def _save(c: int, copy_type: np.ndarray, copy_cell: np.ndarray, type_kernel: np.ndarray, win_idx: np.ndarray,
          dirty: np.ndarray, ev: np.ndarray, zc: np.ndarray, marg: np.ndarray, ev0: np.ndarray, zc0: np.ndarray,
          marg0: np.ndarray) -> None:
    """Before copy c's update: save the rows of the cells in its window not saved yet."""
    # the window walk of kernels._mark_window, which only marks: alike in shape, kept apart
    # (this one saves each row on its first touch)
    kern = type_kernel[copy_type[c]]
    cell = copy_cell[c]
    for j in range(win_idx.shape[2]):
        i = win_idx[kern, cell, j]
        if i < 0:
            break
        if not dirty[i]:
            dirty[i] = True
            for l in range(ev.shape[1]):
                ev0[i, l] = ev[i, l]
                zc0[i, l] = zc[i, l]
                marg0[i, l] = marg[i, l]


@njit(cache=True, inline="always")
def _copy_row(src: np.ndarray, dst: np.ndarray, i: int, j: int) -> None:
    """``dst[j] = src[i]`` for C-contiguous arrays, written out (an array assignment compiles
    numba's shape-error formatting, seconds of compile time)."""
    a = src[i].reshape(-1)
    b = dst[j].reshape(-1)
    for k in range(a.shape[0]):
        b[k] = a[k]
