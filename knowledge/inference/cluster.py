"""The general belief engine: exact clusters, sum-product messages between cells.

:class:`ClusterBelief` runs on every template the language accepts (docs/model.md
section 3): each cell's latent variables form one cluster solved exactly, each instance
(a rock, a plant) another, summed out into the mixture factor it sends to its cell's
kernel window; only the spatial kernels between cells close loops, and there loopy
sum-product messages run.  Every update is followed by a *residual* schedule: the factors
touching a cell whose belief moved by more than the tolerance are re-sent, and so on
outward, until nothing moves (``tol = 1e-6``, the converged fixed point the mission holds).
A reading with a flat likelihood changes nothing and triggers no propagation.

Its public interface is that of :class:`~knowledge.inference.belief.Belief` (the tree
engine): planners, sensors and the mission loop use either through the same methods, and
:func:`knowledge.inference.new_belief` picks the engine.
"""

from __future__ import annotations

import json
import math
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from ..errors import InferenceError, KnowledgeError
from ..language import CELL, KnowledgeModel
from ..names import node_name
from . import cluster_kernels as _ck
from .belief import BPResult, Reading
from .cluster_plan import ClusterPlan, compile_cluster_plan
from .grid import GridViews, check_rates, real_weight, survey_log_likelihood

__all__ = ["ClusterBelief", "cluster_plan_for"]

Cell = tuple[int, int]
K: Any = _ck
#: format version of :meth:`ClusterBelief.to_arrays`
FORMAT = 1


def cluster_plan_for(model: KnowledgeModel, rows: int, cols: int) -> ClusterPlan:
    """The compiled plan of ``model`` over ``rows`` x ``cols``, compiled once per model and grid
    and kept with the model (plans are read-only)."""
    cache = model.__dict__.setdefault("_cluster_plans", {})
    key = (int(rows), int(cols))
    if key not in cache:
        cache[key] = compile_cluster_plan(model, *key)
    return cache[key]


@dataclass
class _Snapshot:
    n_f: int
    n_e: int
    arrays: dict[str, np.ndarray]
    lam: dict[str, np.ndarray]
    registry: tuple


_PER_FACTOR = ("fh", "fk", "fp", "fkp", "G", "mh", "mw")
_PER_EDGE = ("enext", "ef", "eslot")
_PER_CELL = ("logloc", "bel", "ent", "head")


class ClusterBelief(GridViews):
    """Marginals of a tiled network's latent variables, kept at a converged fixed point.

    Parameters
    ----------
    model : KnowledgeModel
        Any model the validator accepts (see :func:`~knowledge.inference.cluster_plan.cluster_unsupported_reason`).
    rows, cols : int
        The grid.
    capacity : int
        Factors allocated up front (the arrays grow by doubling).
    tol : float
        Convergence tolerance of every update (largest change of a message).
    trial_tol : float
        The tolerance used inside :meth:`trial` (planners' look-ahead: cheaper local updates).

    Examples
    --------
    >>> import knowledge
    >>> from knowledge.inference import ClusterBelief
    >>> b = ClusterBelief(knowledge.load("domains/mars"), 3, 3)
    >>> rock = b.add_instance("rock", (1, 1))
    >>> bool(b.update("Z_colour", (1, 1), "light", instance=rock) < 0)
    True
    >>> b.update("Z_colour", (1, 1), [1.0, 1.0, 1.0], instance=rock)  # flat: nothing moves
    0.0
    """

    engine = "cluster"

    def __init__(self, model: KnowledgeModel, rows: int, cols: int, capacity: int = 256,
                 plan: ClusterPlan | None = None, tol: float = 1e-6, trial_tol: float = 1e-4) -> None:
        self.model = model
        self.plan = plan if plan is not None else cluster_plan_for(model, rows, cols)
        self.tol = float(tol)
        self.trial_tol = float(trial_tol)
        self.max_sweeps = 200
        p = self.plan
        n, kc, W, kp = p.n_cells, p.kc, p.win_idx.shape[2], p.kpmax
        self.logloc = np.tile(p.logprior, (n, 1))
        self.bel = np.zeros((n, kc))
        self.ent = np.zeros(n)
        cap = max(int(capacity), n * max(len(p.ckern_vars), 1) + 16)
        self.fh = np.zeros(cap, dtype=np.int64)
        self.fk = np.zeros(cap, dtype=np.int64)
        self.fp = np.zeros(cap, dtype=np.int64)
        self.fkp = np.ones(cap, dtype=np.int64)
        self.G = np.ones((cap, kc, kp))
        self.mh = np.full((cap, kc), 1.0 / kc)
        self.mw = np.full((cap, W, kp), 1.0)
        self.inq = np.zeros(cap, dtype=np.int64)
        self.queue = np.zeros(cap, dtype=np.int64)
        self.n_f = 0
        ecap = cap * (W + 1)
        self.head = -np.ones(n, dtype=np.int64)
        self.enext = -np.ones(ecap, dtype=np.int64)
        self.ef = np.zeros(ecap, dtype=np.int64)
        self.eslot = np.zeros(ecap, dtype=np.int64)
        self.n_e = 0
        self._pending: list[int] = []
        self._lam: dict[str, np.ndarray] = {pl: np.zeros((16, pp.ki)) for pl, pp in p.plates.items()}
        self._inst_f: dict[str, list[int]] = {pl: [] for pl in p.plates}
        self._instances: dict[tuple[str, Cell], list[int]] = {}
        self._surveys: dict[tuple[str, Cell], tuple[int, int]] = {}
        #: surveys at detection rates other than (1, 0): per (plate, cell), ((d, f, n, k), ...)
        self._rated: dict[tuple[str, Cell], tuple[tuple[float, float, int, int], ...]] = {}
        #: detections that may be clutter, by (plate, instance id): (P(real) per cell state, log of
        #: the readings' probability as clutter, log of the scale taken out of the instance's lam)
        self._clutter: dict[tuple[str, int], tuple[np.ndarray, float, float]] = {}
        self._snap: _Snapshot | None = None
        self._deferred = 0
        self._in_trial = False
        self.last_updates = 0
        self._scratch()
        start = p.__dict__.get("_initial")
        if start is None:  # the converged prior, computed once per plan and copied afterwards
            for i, name in enumerate(p.ckern_vars):
                kp_i = int(p.ckern_kp[i])
                for c in range(n):
                    self._add_factor(c, int(p.ckern_kid[i]), int(p.ckern_par[i]), kp_i, p.ckern_G[i, :, :kp_i])
            self._pending.clear()
            for c in range(n):
                self._recompute(c)
            if p.ckern_vars:
                self._pending.extend(range(self.n_f))
                self._run(self.tol, self.max_sweeps * max(self.n_f, 1))
            nf, ne = self.n_f, self.n_e
            p.__dict__["_initial"] = (nf, ne, {k: getattr(self, k)[: (nf if k in _PER_FACTOR else ne if k in _PER_EDGE
                                                                        else len(getattr(self, k)))].copy()
                                               for k in _PER_FACTOR + _PER_EDGE + _PER_CELL})
        else:
            nf, ne, arrays = start
            for k, v in arrays.items():
                getattr(self, k)[: len(v)] = v
            self.n_f, self.n_e = nf, ne

    def _scratch(self) -> None:
        p = self.plan
        kc, W = p.kc, p.win_idx.shape[2]
        kmax = max([kc, p.kpmax] + [int(x) for x in p.ccard])
        self._skc = np.zeros((4, kc))
        self._sw = np.zeros((2, W, max(kc, p.kpmax)))
        self._tmp = np.zeros((2, kmax))
        self._changes = np.zeros(W + 1)

    # -- views ---------------------------------------------------------------------------
    @property
    def targets(self) -> list[str]:
        return list(self.plan.targets)

    @property
    def target(self) -> str:
        """The first target (see :attr:`targets` for all of them)."""
        return self.plan.targets[0]

    def _var_marg(self, name: str) -> np.ndarray:
        p = self.plan
        v = p.var_index(name)
        k = int(p.ccard[v])
        out = np.zeros((p.n_cells, k))
        for s in range(k):
            out[:, s] = self.bel[:, p.cdec[v] == s].sum(axis=1)
        return out

    @property
    def marg(self) -> np.ndarray:
        """Marginals of the first target, shape (rows * cols, K)."""
        return self._var_marg(self.target)

    def marginals_flat(self, target: str | None = None) -> np.ndarray:
        """Marginals of a target (default: the first), shape (rows * cols, K)."""
        return self._var_marg(target or self.target)

    def target_marginals(self, target: str | None = None) -> np.ndarray:
        """Marginals of a target (default: the first), shape (rows, cols, K)."""
        return self.marginals_flat(target).reshape(self.rows, self.cols, -1)

    def has_density(self, plate: str) -> bool:
        """Whether unseen instances of ``plate`` can be sampled (the plate has a density model)."""
        pp = self.plan.plates.get(plate)
        return pp is not None and pp.density is not None

    def __repr__(self) -> str:
        return (f"<ClusterBelief {self.model.name} {self.rows}x{self.cols}: targets {', '.join(self.targets)}, "
                f"{sum(len(v) for v in self._instances.values())} instances, {self.n_f} factors, "
                f"entropy {self.entropy():.2f} bits>")

    # -- factors -------------------------------------------------------------------------
    def _grow_factors(self, cap: int) -> None:
        for name in ("fh", "fk", "fp", "fkp", "G", "mh", "mw", "inq", "queue"):
            old = getattr(self, name)
            new = np.zeros((cap, *old.shape[1:]), dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)
        W = self.plan.win_idx.shape[2]
        ecap = cap * (W + 1)
        for name in ("enext", "ef", "eslot"):
            old = getattr(self, name)
            new = np.zeros(ecap, dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def _add_factor(self, host: int, kid: int, par: int, kp: int, G: np.ndarray) -> int:
        p = self.plan
        if self.n_f == len(self.fh):
            self._grow_factors(2 * len(self.fh))
        f = self.n_f
        self.n_f += 1
        self.fh[f], self.fk[f], self.fp[f], self.fkp[f] = host, kid, par, kp
        self.G[f] = 0.0
        self.G[f, :, :kp] = G
        self.mh[f] = 1.0 / p.kc
        self.mw[f] = 1.0 / kp
        self.inq[f] = 0
        self._edge(host, f, -1)
        for j, k in enumerate(p.win_idx[kid, host]):
            if k >= 0 and k != host:
                self._edge(int(k), f, j)
        self._pending.append(f)
        return f

    def _edge(self, c: int, f: int, slot: int) -> None:
        e = self.n_e
        self.n_e += 1
        self.ef[e], self.eslot[e] = f, slot
        self.enext[e] = self.head[c]
        self.head[c] = e

    def _recompute(self, c: int) -> int:
        p = self.plan
        return int(K.recompute(c, self.logloc, self.head, self.enext, self.ef, self.eslot, self.mh, self.mw,
                               self.fp, p.cdec, self.bel, self.ent, p.tidx, p.ccard, self._tmp[1], self._skc[3]))

    def _run(self, tol: float, max_updates: int, damping: float = 0.0) -> tuple[int, int]:
        """Propagate from the pending factors (residual schedule); returns (status, updates)."""
        p = self.plan
        pend = [f for f in dict.fromkeys(self._pending)]
        self._pending.clear()
        if not pend:
            return K.OK, 0
        self.queue[: len(pend)] = pend
        self.inq[pend] = 1
        status, updates, _ = K.propagate(
            self.queue, len(pend), self.inq, max_updates, tol, damping, self.fh, self.fk, self.fp, self.fkp, self.G,
            self.mh, self.mw, p.win_idx, p.win_w, self.logloc, self.head, self.enext, self.ef, self.eslot, p.cdec,
            self.bel, self.ent, p.tidx, p.ccard, self._skc, self._sw, self._tmp, self._changes)
        self.last_updates = int(updates)
        return int(status), int(updates)

    def _touch_cell(self, c: int) -> None:
        """Cell c's local factor changed: rebuild its belief and queue every factor touching it."""
        row = self.logloc[c]
        if np.any(np.isfinite(row)):
            row -= row[np.isfinite(row)].max()
        if self._recompute(c) != K.OK:
            raise _Impossible()
        e = self.head[c]
        while e >= 0:
            self._pending.append(int(self.ef[e]))
            e = self.enext[e]

    # -- snapshots (trials and all-or-nothing updates) ------------------------------------
    def _take(self) -> _Snapshot:
        n_f = self.n_f
        arrays = {"bel": self.bel.copy(), "logloc": self.logloc.copy(), "ent": self.ent.copy(),
                  "head": self.head.copy(), "mh": self.mh[:n_f].copy(), "mw": self.mw[:n_f].copy(),
                  "G": self.G[:n_f].copy()}
        reg = ({k: list(v) for k, v in self._instances.items()}, dict(self._surveys),
               {k: list(v) for k, v in self._inst_f.items()}, self._rated, dict(self._clutter))
        return _Snapshot(n_f, self.n_e, arrays, {k: v.copy() for k, v in self._lam.items()}, reg)

    def _restore(self, s: _Snapshot) -> None:
        a = s.arrays
        self.bel[:], self.logloc[:], self.ent[:], self.head[:] = a["bel"], a["logloc"], a["ent"], a["head"]
        n_f = s.n_f
        self.mh[:n_f], self.mw[:n_f], self.G[:n_f] = a["mh"], a["mw"], a["G"]
        self.n_f, self.n_e = n_f, s.n_e
        self._lam = {k: v.copy() for k, v in s.lam.items()}
        inst, surv, inst_f, rated, clutter = s.registry
        self._instances = {k: list(v) for k, v in inst.items()}
        self._surveys = dict(surv)
        self._rated, self._clutter = rated, dict(clutter)
        self._inst_f = {k: list(v) for k, v in inst_f.items()}
        self._pending.clear()

    @contextmanager
    def trial(self) -> Iterator["ClusterBelief"]:
        """Try readings out and undo them afterwards (updates use ``trial_tol`` inside).

        >>> import knowledge
        >>> b = ClusterBelief(knowledge.load("domains/mars"), 2, 2)
        >>> before = b.entropy()
        >>> with b.trial():
        ...     _ = b.update("U", (0, 0), "high")
        >>> b.entropy() == before
        True
        """
        if self._in_trial:
            raise InferenceError("trials do not nest; copy() the belief instead")
        snap = self._take()
        self._in_trial = True
        try:
            yield self
        finally:
            self._in_trial = False
            self._restore(snap)

    @contextmanager
    def deferred(self) -> Iterator["ClusterBelief"]:
        """Fold several readings in and propagate once at the end (all or nothing).

        Inside the block updates return 0.0; read :meth:`entropy` afterwards.
        """
        if self._deferred:
            yield self
            return
        snap = None if self._in_trial else self._take()
        self._deferred = 1
        try:
            yield self
        except BaseException as exc:
            self._deferred = 0
            if snap is not None:
                self._restore(snap)
            if isinstance(exc, _Impossible):
                raise ImpossibleEvidence("the evidence has probability zero given the evidence so far; nothing "
                                         "was changed") from None
            raise
        self._deferred = 0
        status, _ = self._run(self._tol(), self._cap())
        if status != K.OK:
            if snap is not None:
                self._restore(snap)
            raise ImpossibleEvidence("the evidence has probability zero given the evidence so far; nothing was "
                                     "changed")

    def _tol(self) -> float:
        return self.trial_tol if self._in_trial else self.tol

    def _cap(self) -> int:
        return self.max_sweeps * max(self.n_f, 1)

    def copy(self) -> "ClusterBelief":
        """An independent copy (the compiled plan is shared)."""
        new = ClusterBelief.__new__(ClusterBelief)
        new.__dict__.update(self.__dict__)
        for name in ("logloc", "bel", "ent", "fh", "fk", "fp", "fkp", "G", "mh", "mw", "inq", "queue", "head",
                     "enext", "ef", "eslot"):
            setattr(new, name, getattr(self, name).copy())
        new._lam = {k: v.copy() for k, v in self._lam.items()}
        new._inst_f = {k: list(v) for k, v in self._inst_f.items()}
        new._instances = {k: list(v) for k, v in self._instances.items()}
        new._surveys = dict(self._surveys)
        new._rated = dict(self._rated)
        new._clutter = dict(self._clutter)
        new._pending = []
        new._snap, new._deferred, new._in_trial = None, 0, False
        new._scratch()
        return new

    # -- structure -----------------------------------------------------------------------
    def add_instance(self, plate: str, cell: Cell) -> int:
        """Add an instance of ``plate`` in ``cell`` (no evidence yet); return its index in the cell."""
        if plate not in self.plan.plates:
            raise KnowledgeError(f"'{plate}' is not an instance plate of '{self.model.name}'")
        cell = self._cell(cell)
        pp = self.plan.plates[plate]
        lst = self._inst_f[plate]
        lam = self._lam[plate]
        if len(lst) == len(lam):
            grown = np.zeros((2 * len(lam), pp.ki))
            grown[: len(lam)] = lam
            self._lam[plate] = lam = grown
        lam[len(lst)] = 0.0
        G = pp.psi.sum(axis=2)  # no evidence: sum_i Psi = 1
        f = self._add_factor(self._flat(cell), pp.kid, pp.par, pp.kp, G)
        self._pending.pop()  # a factor without evidence sends flat messages
        lst.append(f)
        ids = self._instances.setdefault((plate, cell), [])
        ids.append(len(lst) - 1)
        return len(ids) - 1

    def _instance_id(self, plate: str, cell: Cell, instance: int | None, variable: str) -> int:
        ids = self._instances.get((plate, cell), [])
        if instance is None or not 0 <= int(instance) < len(ids):
            raise InferenceError(f"cell {cell} holds {len(ids)} instance(s) of '{plate}'; {variable} needs an "
                                 f"existing instance index, got {instance}")
        return ids[int(instance)]

    # -- readings --------------------------------------------------------------------------
    def _lik(self, variable: str, value: Reading) -> np.ndarray:
        """The likelihood vector of a reading over the variable's states (max 1)."""
        v = self.model.variables[variable]
        if isinstance(value, str):
            if value not in v.states:
                raise InferenceError(f"'{variable}' has no state '{value}' (states: {', '.join(v.states)})")
            out = np.zeros(v.card)
            out[v.states.index(value)] = 1.0
            return out
        if isinstance(value, (int, np.integer)):
            if not 0 <= int(value) < v.card:
                raise InferenceError(f"state index {value} of '{variable}' is outside 0..{v.card - 1}")
            out = np.zeros(v.card)
            out[int(value)] = 1.0
            return out
        arr = np.asarray(value, dtype=float)
        if arr.shape != (v.card,) or not np.all(np.isfinite(arr)) or np.any(arr < 0) or not arr.max() > 0:
            shown = [float(x) for x in np.ravel(arr)][:8] if arr.size else []
            raise InferenceError(f"a soft reading of '{variable}' must be {v.card} finite, non-negative "
                                 f"likelihoods, not all zero; got {shown}")
        return arr / arr.max()

    @staticmethod
    def _log(x: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log(x)

    @staticmethod
    def _flat_vec(x: np.ndarray) -> bool:
        return bool(np.all(x == x.flat[0]))

    def update(self, variable: str, cell: Cell, value: Reading, instance: int | None = None) -> float:
        """Fold one reading (or evidence on a latent variable) in and propagate to convergence.

        Returns the change of the targets' joint entropy in bits.  A reading with a flat
        likelihood changes nothing.  Evidence of probability zero raises
        :class:`InferenceError` and leaves the belief unchanged.
        """
        return self.update_view(cell, {variable: value}, instance)

    def update_view(self, cell: Cell, readings: Mapping[str, Reading], instance: int | None = None) -> float:
        """Fold several readings of one instance (or one cell) in at once; all or nothing."""
        cell = self._cell(cell)
        h0 = self.entropy()
        try:
            with self.deferred():
                for variable, value in readings.items():
                    self._fold(variable, cell, value, instance)
        except (_Impossible, ImpossibleEvidence):
            raise self._impossible_error(readings, cell, instance) from None
        return self.entropy() - h0

    def _impossible_error(self, readings: Mapping[str, Reading], cell: Cell,
                          instance: int | None) -> "ImpossibleEvidence":
        parts = []
        for v, val in readings.items():
            var = self.model.variables.get(v)
            shown = val if isinstance(val, str) else (
                var.states[int(val)] if var is not None and isinstance(val, (int, np.integer)) else
                [float(x) for x in np.ravel(np.asarray(val, dtype=float))])
            inst = instance if var is not None and var.plate != CELL else None
            parts.append(f"{node_name(v, cell, inst)}={shown}")
        return ImpossibleEvidence(f"the evidence has probability zero: {', '.join(parts)} is impossible given "
                                  "the evidence so far; nothing was changed")

    def _fold(self, variable: str, cell: Cell, value: Reading, instance: int | None) -> None:
        p = self.plan
        if variable not in self.model.variables:
            raise InferenceError(f"unknown variable '{variable}' of '{self.model.name}'")
        var = self.model.variables[variable]
        lik = self._lik(variable, value)
        if self._flat_vec(lik):
            return
        c = self._flat(cell)
        if var.plate == CELL:
            if variable in p.cchan:
                L = p.cchan[variable] @ lik
            elif variable in p.ckread:
                kid, par, kp, T = p.ckread[variable]
                G = T @ lik
                if self._flat_vec(G):
                    return
                self._add_factor(c, kid, par, kp, G)
                return
            else:
                L = lik[p.cdec[p.var_index(variable)]]
            if self._flat_vec(L):
                return
            self.logloc[c] += self._log(L / L.max())
            self._touch_cell(c)
            return
        plate = var.plate
        pp = p.plates[plate]
        i = self._instance_id(plate, cell, instance, variable)
        if variable in pp.chan:
            L = pp.chan[variable][1] @ lik
        else:
            L = lik[pp.idec[pp.ivars.index(variable)]]
        clutter = self._clutter.get((plate, i))
        if self._flat_vec(L) and clutter is None:
            return
        lam = self._lam[plate][i]
        top = float(L.max())
        lam += self._log(L / top)
        if not np.any(np.isfinite(lam)):
            raise _Impossible()
        shift = float(lam[np.isfinite(lam)].max())
        lam -= shift
        f = self._inst_f[plate][i]
        out = np.zeros((p.kc, pp.kp))
        K.instance_table(pp.psi, lam, out)
        if clutter is not None:
            # the mixture w P(readings | instance) + (1 - w) P(readings | clutter), per cell state
            w, log_c, off = clutter
            off += math.log(top) + shift
            log_c += math.log(float(lik.mean()))
            self._clutter[(plate, i)] = (w, log_c, off)
            m = max(off, log_c)
            out = w[:, None] * out * math.exp(off - m) + (1.0 - w[:, None]) * math.exp(log_c - m)
        self.G[f, :, : pp.kp] = out / out.max()
        self._pending.append(f)

    def update_many(self, variable: str, cells: Sequence[Cell] | np.ndarray, values: Sequence[Reading] | np.ndarray,
                    instances: Sequence[int] | np.ndarray | None = None) -> float:
        """Fold many readings of one variable in (state indices, names or likelihood rows) and
        propagate once; all or nothing."""
        vals = list(values)
        cells = list(cells)
        if len(vals) != len(cells):
            raise InferenceError(f"update_many got {len(cells)} cells but {len(vals)} values")
        h0 = self.entropy()
        with self.deferred():
            for k, (cell, v) in enumerate(zip(cells, vals)):
                if isinstance(v, np.ndarray) and v.ndim == 0:
                    v = int(v)
                self._fold(variable, self._cell(cell), v, None if instances is None else int(instances[k]))
        return self.entropy() - h0

    def instance_handles(self, plate: str, members: Sequence[tuple[Cell, int]]) -> np.ndarray:
        """Handles of instances ``(cell, index)`` of ``plate`` for :meth:`update_handles`."""
        return np.array([self._instance_id(plate, self._cell(c), int(i), plate) for c, i in members], dtype=np.int64)

    def update_handles(self, variable: str, handles: np.ndarray, values: np.ndarray) -> float:
        """Fold one reading of ``variable`` into each instance of ``handles`` and propagate once
        (all or nothing)."""
        var = self.model.variables.get(variable)
        if var is None or var.plate == CELL:
            raise InferenceError(f"'{variable}' is not a reading of an instance")
        plate = var.plate
        cells = {}
        for (pl, cell), ids in self._instances.items():
            if pl == plate:
                for k, i in enumerate(ids):
                    cells[i] = (cell, k)
        vals = np.asarray(values)
        h0 = self.entropy()
        with self.deferred():
            for k, hnd in enumerate(np.asarray(handles, dtype=np.int64)):
                if int(hnd) not in cells:
                    raise InferenceError(f"handle {int(hnd)} is not an instance of plate '{plate}'")
                cell, idx = cells[int(hnd)]
                v = vals[k]
                self._fold(variable, cell, int(v) if vals.ndim == 1 else v, idx)
        return self.entropy() - h0

    def survey(self, plate: str, cell: Cell, subcells: int, found: int | None = None,
               detection: float = 1.0, false_detection: float = 0.0) -> float:
        """Record that ``subcells`` more sub-cells of ``cell`` were searched and ``found``
        detections made in them (default: the instances added since the last survey), by a
        sensor of detection rate ``detection`` and false-detection rate ``false_detection``.
        With a density given a cell variable the counts are evidence: q^k (1 - q)^(n - k),
        q = rho d + (1 - rho) f (docs/model.md sections 6 and 10.3)."""
        d, f = check_rates(detection, false_detection)
        cell, n, k, found = self._survey_counts(plate, cell, subcells, found)
        rated_before = self._rated
        if (d, f) != (1.0, 0.0):
            rated = dict(self._rated)
            entries = {(e[0], e[1]): (e[2], e[3]) for e in rated.get((plate, cell), ())}
            n0, k0 = entries.get((d, f), (0, 0))
            entries[(d, f)] = (n0 + int(subcells), k0 + int(found))
            rated[(plate, cell)] = tuple((a, b, m, j) for (a, b), (m, j) in entries.items())
            self._rated = rated
        self._surveys[(plate, cell)] = (n + int(subcells), k + int(found))
        pp = self.plan.plates[plate]
        if pp.density is None or pp.density_given < 0 or self._flat_vec(pp.density):
            return 0.0
        rho = pp.density[self.plan.cdec[pp.density_given]]
        term = survey_log_likelihood(rho, int(subcells), int(found), d, f)
        term = np.asarray(term, dtype=float) + np.zeros(self.plan.kc)
        if self._flat_vec(term):
            return 0.0
        h0 = self.entropy()
        c = self._flat(cell)
        try:
            with self.deferred():
                self.logloc[c] += term - term[np.isfinite(term)].max() if np.any(np.isfinite(term)) else term
                self._touch_cell(c)
        except (_Impossible, ImpossibleEvidence):
            self._surveys[(plate, cell)] = (n, k)
            self._rated = rated_before
            raise InferenceError(f"the evidence has probability zero: finding {k + found} instance(s) of '{plate}' "
                                 f"in {n + subcells} searched sub-cells of cell {cell} is impossible given the "
                                 "evidence so far; nothing was changed") from None
        return self.entropy() - h0

    # -- loopy BP ----------------------------------------------------------------------------
    def refine(self, damping: float = 0.0, tol: float = 1e-6, max_iter: int = 200,
               rng: np.random.Generator | None = None) -> BPResult:
        """Re-send every factor until no message changes by more than ``tol``.

        ``rng`` starts from random messages instead of the current ones (to find a second
        fixed point where there is one).  ``iterations`` counts factor updates per factor.
        """
        if not 0.0 <= damping < 1.0:
            raise ValueError(f"damping must be in [0, 1), got {damping}")
        p = self.plan
        if rng is not None:
            for f in range(self.n_f):
                self.mh[f] = rng.random(p.kc) + 1e-3
                self.mh[f] /= self.mh[f].sum()
                kp = int(self.fkp[f])
                self.mw[f, :, :kp] = rng.random((self.mw.shape[1], kp)) + 1e-3
                self.mw[f, :, :kp] /= self.mw[f, :, :kp].sum(axis=1, keepdims=True)
            for c in range(p.n_cells):
                if self._recompute(c) != K.OK:
                    raise InferenceError("loopy belief propagation met evidence of probability zero")
        self._pending.extend(range(self.n_f))
        nf = max(self.n_f, 1)
        status, updates = self._run(tol, max_iter * nf, float(damping))
        if status != K.OK:
            raise InferenceError("loopy belief propagation met evidence of probability zero")
        converged = updates < max_iter * nf
        return BPResult(int(math.ceil(updates / nf)), bool(converged), 0.0 if converged else float("nan"))

    def converge(self, tol: float = 1e-6) -> BPResult:
        """The belief is at its converged fixed point after every update; re-run the residual
        schedule only where a looser tolerance was used (inside trials)."""
        if tol >= self.tol:
            return BPResult(0, True, 0.0)
        return self.refine(tol=tol)

    # -- marginals -------------------------------------------------------------------------
    def _instance_posterior(self, plate: str, i: int) -> np.ndarray:
        """P(instance joint state | all evidence), shape (Ki,)."""
        p = self.plan
        pp = p.plates[plate]
        f = self._inst_f[plate][i]
        h = int(self.fh[f])
        cav = self.bel[h] / np.where(self.mh[f] > 0, self.mh[f], 1.0)
        cav = np.where(self.mh[f] > 0, cav, 0.0)
        if not cav.sum() > 0:  # a zero in the message: rebuild without it
            cav = self._cavity_product(h, f, -1)
        cav = cav / cav.sum()
        kid = pp.kid
        pred = np.zeros(pp.ki)
        if pp.par < 0:
            pred = cav @ pp.psi[:, 0, :]
        else:
            pstate = p.cdec[pp.par]
            for j, k in enumerate(p.win_idx[kid, h]):
                if k < 0:
                    continue
                w = p.win_w[kid, h, j]
                if k == h:
                    pred += w * np.einsum("x,xi->i", cav, pp.psi[np.arange(p.kc), pstate, :])
                else:
                    q: np.ndarray = np.bincount(pstate, weights=self.bel[k], minlength=pp.kp)[: pp.kp].astype(float)
                    q = q / np.where(self.mw[f, j, : pp.kp] > 0, self.mw[f, j, : pp.kp], 1.0)
                    q = q / q.sum()
                    pred += w * np.einsum("x,p,xpi->i", cav, q, pp.psi)
        post = pred * np.exp(self._lam[plate][i])
        return post / post.sum()

    def _cavity_product(self, c: int, f: int, slot: int) -> np.ndarray:
        p = self.plan
        out = np.zeros(p.kc)
        K._product(c, f, slot, self.logloc, self.head, self.enext, self.ef, self.eslot, self.mh, self.mw,
                   self.fp, p.cdec, out)
        return out

    def marginal(self, variable: str, cell: Cell, instance: int | None = None) -> np.ndarray:
        """Marginal of any latent variable copy, shape (K,)."""
        cell = self._cell(cell)
        p = self.plan
        if variable in p.cvars:
            v = p.var_index(variable)
            return np.bincount(p.cdec[v], weights=self.bel[self._flat(cell)], minlength=int(p.ccard[v]))
        var = self.model.variables.get(variable)
        if var is None:
            raise InferenceError(f"unknown variable '{variable}' of '{self.model.name}'")
        if var.plate != CELL and variable in p.plates[var.plate].ivars:
            pp = p.plates[var.plate]
            i = self._instance_id(var.plate, cell, instance, variable)
            post = self._instance_posterior(var.plate, i)
            v = pp.ivars.index(variable)
            return np.bincount(pp.idec[v], weights=post, minlength=int(pp.icard[v]))
        raise InferenceError(f"'{variable}' has no marginal in the belief (it is a reading; ask for the "
                             "variable it measures)")

    # -- sampling --------------------------------------------------------------------------
    @staticmethod
    def _draw(prob: np.ndarray, rng: np.random.Generator) -> int:
        cum = np.cumsum(prob)
        return int(min(np.searchsorted(cum, rng.random() * cum[-1], side="right"), len(prob) - 1))

    def sample_readings(self, cell: Cell, variables: Sequence[str], rng: np.random.Generator,
                        instance: int | None = None) -> dict[str, int]:
        """Draw one reading of each of ``variables`` (readings of one instance or one cell)
        from the predictive; the belief does not change."""
        cell = self._cell(cell)
        p = self.plan
        if not variables:
            return {}
        var0 = self.model.variables[variables[0]]
        if var0.plate == CELL:
            c = self._flat(cell)
            x = self._draw(self.bel[c], rng)
            out = {}
            for v in variables:
                if v in p.cchan:
                    out[v] = self._draw(p.cchan[v][x], rng)
                elif v in p.ckread:
                    kid, par, kp, T = p.ckread[v]
                    j = self._draw(p.win_w[kid, c][p.win_idx[kid, c] >= 0], rng)
                    k = int(p.win_idx[kid, c, j])
                    pv = int(p.cdec[par, x]) if k == c else self._draw(
                        np.bincount(p.cdec[par], weights=self.bel[k], minlength=kp), rng)
                    out[v] = self._draw(T[x, pv], rng)
                else:
                    raise InferenceError(f"cannot sample '{v}': it is not a reading of the cell plate")
            return out
        plate = var0.plate
        pp = p.plates[plate]
        i = self._instance_id(plate, cell, instance, variables[0])
        s = self._draw(self._instance_posterior(plate, i), rng)
        out = {}
        for v in variables:
            if v not in pp.chan:
                raise InferenceError(f"cannot sample '{v}': it is not a reading of plate '{plate}'")
            out[v] = self._draw(pp.chan[v][1][s], rng)
        return out

    def sample_and_update(self, plate: str, members: Sequence[tuple[Cell, int]], variables: Sequence[str],
                          rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Draw readings of ``variables`` for each instance in turn, folding each instance's
        readings in before the next is drawn.  Returns (values (n, len(variables)), dh)."""
        out = np.zeros((len(members), len(variables)), dtype=np.int64)
        h0 = self.entropy()
        for k, (cell, i) in enumerate(members):
            vals = self.sample_readings(cell, variables, rng, instance=i)
            out[k] = [vals[v] for v in variables]
            self.update_view(cell, vals, instance=i)
        return out, self.entropy() - h0

    def sample_instance_counts(self, plate: str, cells: Sequence[Cell], subcells: Sequence[int],
                               rng: np.random.Generator) -> np.ndarray:
        """How many instances unsearched sub-cells hold: d ~ b (the density's condition), k ~ Bin(n, rho_d)."""
        pp = self.plan.plates.get(plate)
        if pp is None or pp.density is None:
            raise InferenceError(f"plate '{plate}' has no density model, so unseen instances cannot be sampled")
        n = np.asarray(subcells, dtype=np.int64)
        if pp.density_given < 0 or self._flat_vec(pp.density):
            return rng.binomial(n, float(pp.density[0]))
        flat = np.array([self._flat(c) for c in cells], dtype=np.int64)
        d = self.plan.cdec[pp.density_given]
        rho = np.array([pp.density[d[self._draw(self.bel[c], rng)]] for c in flat])
        return rng.binomial(n, rho)

    def sample_instance_count(self, plate: str, cell: Cell, subcells: int, rng: np.random.Generator) -> int:
        return int(self.sample_instance_counts(plate, [cell], [subcells], rng)[0])

    def _draw_density(self, plate: str, cells: Sequence[Cell], rng: np.random.Generator) -> np.ndarray:
        """The density of ``plate`` in each cell, its condition drawn from the belief."""
        pp = self.plan.plates.get(plate)
        if pp is None or pp.density is None:
            raise InferenceError(f"plate '{plate}' has no density model, so unseen instances cannot be sampled")
        if pp.density_given < 0 or self._flat_vec(pp.density):
            return np.full(len(cells), float(pp.density[0]))
        d = self.plan.cdec[pp.density_given]
        return np.array([pp.density[d[self._draw(self.bel[self._flat(c)], rng)]] for c in cells], dtype=float)

    def _count_condition(self, plate: str, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
        """The belief of the cell's joint state and the density in each."""
        pp = self.plan.plates[plate]
        if pp.density is None:
            raise InferenceError(f"plate '{plate}' has no density, so its instance count has no model")
        rho = np.full(self.plan.kc, float(pp.density[0])) if pp.density_given < 0 else \
            np.asarray(pp.density[self.plan.cdec[pp.density_given]], dtype=float)
        return np.asarray(self.bel[self._flat(cell)], dtype=float), rho

    def _detection_reality(self, plate: str, cell: Cell) -> np.ndarray:
        """P(real | cell joint state, readings) of each detection of the cell that may be clutter."""
        pp = self.plan.plates[plate]
        rows = []
        for i in self._instances.get((plate, cell), []):
            entry = self._clutter.get((plate, i))
            if entry is None:
                continue
            if pp.par >= 0:
                raise InferenceError(f"the instance count of '{plate}' is not kept where its instances have a "
                                     "kernel parent")
            w, log_c, off = entry
            lam = self._lam[plate][i]
            m = max(off, log_c)
            real = w * (pp.psi[:, 0, :] @ np.exp(lam)) * math.exp(off - m)
            rows.append(real / (real + (1.0 - w) * math.exp(log_c - m)))
        return np.array(rows).reshape(len(rows), self.plan.kc)

    # -- detections that may be clutter (docs/model.md section 10.3) ---------------------------
    def may_be_clutter(self, plate: str, cell: Cell, instance: int, detection: float, false_detection: float) -> None:
        """Declare instance ``instance`` of ``plate`` in ``cell`` a detection by a sensor of these
        rates, so possibly clutter: its readings are then evidence through the mixture
        w P(readings | instance) + (1 - w) P(readings | clutter), clutter readings uniform over
        their states, w = rho d / (rho d + (1 - rho) f) for the density rho of each cell state.
        Call it before its readings are folded in.  Nothing to do when ``false_detection`` is 0."""
        d, f = check_rates(detection, false_detection)
        cell = self._cell(cell)
        if f == 0.0:
            return
        pp = self.plan.plates[plate]
        if pp.density is None:
            raise InferenceError(f"a detection of '{plate}' may be clutter only where the plate has a density "
                                 "(the odds of a real instance against clutter need it); give the plate a density")
        i = self._instance_id(plate, cell, instance, plate)
        if pp.density_given < 0:
            rho = np.full(self.plan.kc, float(pp.density[0]))
        else:
            rho = np.asarray(pp.density[self.plan.cdec[pp.density_given]], dtype=float)
        self._clutter[(plate, i)] = (np.asarray(real_weight(rho, d, f), dtype=float), 0.0, 0.0)

    # -- saving ------------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The whole state as named arrays (for ``numpy.savez``); see :meth:`from_arrays`."""
        n_f, n_e = self.n_f, self.n_e
        reg = {"format": FORMAT, "engine": self.engine, "grid": [self.rows, self.cols],
               "instances": [[pl, list(c), v] for (pl, c), v in self._instances.items()],
               "surveys": [[pl, list(c), list(v)] for (pl, c), v in self._surveys.items()],
               "inst_f": self._inst_f, "n_f": n_f, "n_e": n_e}
        if self._rated:
            reg["rated"] = [[pl, list(c), [list(e) for e in v]] for (pl, c), v in self._rated.items()]
        if self._clutter:
            reg["clutter"] = [[pl, i, w.tolist(), lc, off] for (pl, i), (w, lc, off) in self._clutter.items()]
        out = {"logloc": self.logloc, "bel": self.bel, "ent": self.ent, "fh": self.fh[:n_f], "fk": self.fk[:n_f],
               "fp": self.fp[:n_f], "fkp": self.fkp[:n_f], "G": self.G[:n_f], "mh": self.mh[:n_f],
               "mw": self.mw[:n_f], "head": self.head, "enext": self.enext[:n_e], "ef": self.ef[:n_e],
               "eslot": self.eslot[:n_e], "registry": np.array(json.dumps(reg))}
        for pl, lam in self._lam.items():
            out[f"lam_{pl}"] = lam[: len(self._inst_f[pl])]
        return {k: np.array(v, copy=True) for k, v in out.items()}

    @classmethod
    def from_arrays(cls, model: KnowledgeModel, arrays: Mapping[str, np.ndarray]) -> "ClusterBelief":
        """Rebuild a belief saved with :meth:`to_arrays` for the same ``model``."""
        reg = json.loads(str(arrays["registry"]))
        if reg.get("engine") != cls.engine or reg.get("format") != FORMAT:
            raise InferenceError(f"the saved belief is of engine {reg.get('engine')!r} format {reg.get('format')!r}; "
                                 f"this version reads engine 'cluster' format {FORMAT}")
        rows, cols = reg["grid"]
        b = cls(model, rows, cols, capacity=max(int(reg["n_f"]) * 2, 16))
        if arrays["bel"].shape != b.bel.shape:
            raise InferenceError("the saved belief does not match this knowledge model (different variables or "
                                 "grid); was it saved for another domain?")
        n_f, n_e = int(reg["n_f"]), int(reg["n_e"])
        if n_f > len(b.fh):
            b._grow_factors(n_f)
        b.logloc[:], b.bel[:], b.ent[:], b.head[:] = arrays["logloc"], arrays["bel"], arrays["ent"], arrays["head"]
        for name in ("fh", "fk", "fp", "fkp", "G", "mh", "mw"):
            getattr(b, name)[:n_f] = arrays[name]
        for name in ("enext", "ef", "eslot"):
            getattr(b, name)[:n_e] = arrays[name]
        b.n_f, b.n_e = n_f, n_e
        b._inst_f = {k: list(v) for k, v in reg["inst_f"].items()}
        for pl in b._lam:
            lam = np.asarray(arrays[f"lam_{pl}"])
            b._lam[pl] = np.zeros((max(2 * len(lam), 16), b.plan.plates[pl].ki))
            b._lam[pl][: len(lam)] = lam
        b._instances = {(pl, tuple(c)): list(v) for pl, c, v in reg["instances"]}
        b._surveys = {(pl, tuple(c)): (int(v[0]), int(v[1])) for pl, c, v in reg["surveys"]}
        b._rated = {(pl, tuple(c)): tuple((float(e[0]), float(e[1]), int(e[2]), int(e[3])) for e in v)
                    for pl, c, v in reg.get("rated", [])}
        b._clutter = {(pl, int(i)): (np.array(w, dtype=float), float(lc), float(off))
                      for pl, i, w, lc, off in reg.get("clutter", [])}
        return b


class _Impossible(Exception):
    """Raised inside an update when a cell's evidence became impossible (caught and reported)."""


class ImpossibleEvidence(InferenceError):
    """Evidence of probability zero met while propagating (the belief is left as it was)."""
