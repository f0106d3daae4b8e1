"""The state of a general-engine belief: its factor graph, its instances and the views of them.

:class:`ClusterState` is the base of :class:`~knowledge.inference.cluster.ClusterBelief`; the
other parts of the engine build on it: updates, loopy BP and marginals (:mod:`.cluster`),
surveys and clutter (:mod:`.cluster_surveys`), draws from the predictive
(:mod:`.cluster_sampling`), trials, copies and saving (:mod:`.cluster_journal`).

The state (docs/model.md section 3):

- per cell, the log of its local factor ``logloc`` over the joint state of the cell's latent
  variables, its belief ``bel`` and the targets' entropy ``ent``;
- per factor ``f < n_f`` (a cell kernel variable's mixture over its window, an instance summed
  out, a reading through a kernel): its host cell ``fh``, window ``fk``, kernel parent ``fp``
  and its states ``fkp``, the table ``G`` over (host state, parent state), and the messages to
  the host ``mh`` and to each window cell ``mw``;
- the edges from each cell to the factors touching it (``head``, ``enext``, ``ef``, ``eslot``);
- per instance plate, each instance's log-likelihood row ``_lam`` and factor ``_inst_f``, and
  the registry of instances per cell, surveys and detections that may be clutter.

Updates propagate by the residual schedule of :mod:`knowledge.inference.cluster_kernels`.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Mapping, cast

import numpy as np

from ..errors import InferenceError, KnowledgeError
from ..language import KnowledgeModel
from . import cluster_kernels as _ck
from .cluster_exact import ExactViews
from .cluster_plan import ClusterPlan, compile_cluster_plan
from .grid import GridViews
from .interface import Cell, Reading

if TYPE_CHECKING:  # pragma: no cover
    from .cluster_journal import _Snapshot
    from .cluster_kernels import Journal

__all__ = ["ClusterState", "cluster_plan_for", "ImpossibleEvidence"]

K: Any = _ck


def cluster_plan_for(model: KnowledgeModel, rows: int, cols: int) -> ClusterPlan:
    """The compiled plan of ``model`` over ``rows`` x ``cols``, compiled once per model and grid
    and kept with the model (plans are read-only)."""
    cache: dict[tuple[int, int], ClusterPlan] = model.__dict__.setdefault("_cluster_plans", {})
    key = (int(rows), int(cols))
    if key not in cache:
        cache[key] = compile_cluster_plan(model, *key)
    return cache[key]


_PER_FACTOR = ("fh", "fk", "fp", "fkp", "G", "mh", "mw")
_PER_EDGE = ("enext", "ef", "eslot")
_PER_CELL = ("logloc", "bel", "ent", "head")


def _no_journal(kc: int, W: int, kp: int) -> Journal:
    """The journal argument of cluster_kernels.local_update, switched off."""
    return (False, np.zeros(0, dtype=np.bool_), np.zeros(0, dtype=np.int64), np.zeros((0, kc)), np.zeros((0, kc)),
            np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.bool_), np.zeros(0, dtype=np.int64),
            np.zeros((0, kc)), np.zeros((0, W, kp)), np.zeros((0, kc, kp)))


class _Impossible(Exception):
    """Raised inside an update when a cell's evidence became impossible (caught and reported)."""


class ImpossibleEvidence(InferenceError):
    """Evidence of probability zero met while propagating (the belief is left as it was)."""


class ClusterState(ExactViews, GridViews):
    """The factor graph and registry of a general-engine belief, and the views of them (see the
    module docstring; the parameters are those of :class:`~knowledge.inference.cluster.ClusterBelief`)."""

    engine = "cluster"

    def __init__(self, model: KnowledgeModel, rows: int, cols: int, capacity: int = 256,
                 plan: ClusterPlan | None = None, tol: float = 1e-6, trial_tol: float = 1e-4,
                 exact: bool | None = None) -> None:
        self.model = model
        self.plan = plan if plan is not None else cluster_plan_for(model, rows, cols)
        self._exact_init(exact)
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
        self._local = False
        self._moved: list[int] = []
        self._view: list[int] | None = None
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
        self._skc = np.zeros((5, kc))  # rows 0-3: update_factor and recompute; 4: local_update
        self._sw = np.zeros((3, W, max(kc, p.kpmax)))
        self._tmp = np.zeros((2, kmax))
        self._changes = np.zeros(W + 1)
        n = p.n_cells
        self._mark = np.zeros(n, dtype=np.int64)
        self._moved_buf = np.zeros(n, dtype=np.int64)
        self._jcount = np.zeros(2, dtype=np.int64)
        self._nojournal = _no_journal(kc, W, p.kpmax)

    # -- views ---------------------------------------------------------------------------
    @property
    def targets(self) -> list[str]:
        return list(self.plan.targets)

    @property
    def target(self) -> str:
        """The first target (see :attr:`targets` for all of them)."""
        return str(self.plan.targets[0])

    def _var_marg(self, name: str) -> np.ndarray:
        return self.plan.var_marginals(self._bel_view(), self.plan.var_index(name))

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
        if self._local and self._in_trial:
            moved = list(dict.fromkeys(self._moved))
            self._moved.clear()
            if not pend and not moved:
                return K.OK, 0
            self._moved_buf[: len(moved)] = moved
            view = self._view
            spread = view is None
            status, n_moved = K.local_update(
                np.array(pend, dtype=np.int64), len(pend), self._moved_buf, len(moved), self._mark, spread, tol,
                len(p.ckern_vars), self.fh, self.fk, self.fp, self.fkp, self.G, self.mh, self.mw, p.win_idx, p.win_w,
                self.logloc, self.head, self.enext, self.ef, self.eslot, p.cdec, self.bel, self.ent, p.tidx, p.ccard,
                self._skc, self._sw, self._tmp, self._changes, self._nojournal, self._jcount)
            if view is not None:  # a view's readings: spread once at its end (sample_and_update)
                view.extend(int(c) for c in self._moved_buf[:n_moved])
            return int(status), 0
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
        if self._local and self._in_trial:  # the local update starts from the cell (see trial)
            self._moved.append(c)
            return
        e = self.head[c]
        while e >= 0:
            self._pending.append(int(self.ef[e]))
            e = self.enext[e]

    # -- room for compiled callers (geoplan.planners._rollout_cluster) -----------------------
    def reserve(self, capacity: int) -> None:
        """Make room for ``capacity`` factors without reallocating (compiled callers add factors)."""
        if capacity > len(self.fh):
            self._grow_factors(capacity)

    def reserve_instances(self, plate: str, capacity: int) -> None:
        """Make room for ``capacity`` instances of ``plate`` in :meth:`instance_lam` without
        reallocating (compiled callers add instances)."""
        lam = self._lam[plate]
        if capacity > len(lam):
            grown = np.zeros((capacity, lam.shape[1]))
            grown[: len(lam)] = lam
            self._lam[plate] = grown

    def instance_lam(self, plate: str) -> np.ndarray:
        """The log-likelihood row over the joint state of each instance of ``plate``, by instance
        id; rows past the instances are spare.  The live array (compiled callers write into it
        and restore it); it is replaced when it grows."""
        return self._lam[plate]

    @property
    def instance_ids(self) -> Mapping[tuple[str, Cell], list[int]]:
        """Per (plate, cell), the id of each instance it holds (its row in :meth:`instance_lam`
        and :meth:`instance_factors`; a read-only view, the lists are the belief's own: do not
        change them)."""
        return MappingProxyType(self._instances)

    def instance_factors(self, plate: str) -> np.ndarray:
        """The factor of each instance of ``plate``, by instance id (a copy, int64)."""
        return np.array(self._inst_f[plate], dtype=np.int64)

    def _tol(self) -> float:
        return self.trial_tol if self._in_trial else self.tol

    def _cap(self) -> int:
        return self.max_sweeps * max(self.n_f, 1)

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
        return cast("np.ndarray", arr / arr.max())

    @staticmethod
    def _log(x: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return cast("np.ndarray", np.log(x))

    @staticmethod
    def _flat_vec(x: np.ndarray) -> bool:
        return bool(np.all(x == x.flat[0]))
