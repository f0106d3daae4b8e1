"""Exact inference over a general-engine belief's factor graph, where the grid is small enough.

Loopy belief propagation is an approximation wherever kernels close loops between cells
(docs/model.md section 8.6).  On a grid small enough, this module computes the exact
marginals of the same factor graph instead: the belief :class:`~knowledge.inference.cluster.ClusterBelief`
holds and reports (docs/model.md section 8.7).

The factor graph (:mod:`.cluster_state`) is, per cell h, a local factor over the cell's
joint state x_h and, per factor f hosted at h, a mixture over its kernel window

    A_f(x_h, p_N) = w_hh G_f(x_h, P(x_h)) + sum over j in N(h), j != h, of  w_hj G_f(x_h, p_j)

where p_j is the state of the kernel parent P in window cell j.  Only the *link* variables
(the parents some kernel reads in another cell) tie cells together.  With l_j the joint
state of cell j's link variables (``KL`` states):

- per cell, ``H_h(x_h, l_U)``: the local factor times every factor hosted at h, a dense
  table over the host's joint state and the link states of the cells its windows reach
  (``U(h)``); kept between calls and rebuilt only for cells whose factors changed;
- ``Z_h(l_h, l_U)``: H_h summed over the host states of each link state;
- the joint of every cell's link state, ``J = prod_h Z_h`` (``KL ** n_cells`` entries, in
  log space), and its marginal on each cell's window, ``M_h``;
- the exact joint of a host and its window, ``H_h(x_h, l_U) M_h(l(x_h), l_U) / Z_h(l(x_h), l_U)``,
  summed to the cell's belief; an instance's posterior from the same joint with its own
  factor divided out (where that factor is 0, so is the instance's weight: nothing to add).

It applies when the joint and every ``H_h`` have at most :data:`MAX_ENTRIES` entries
(:func:`exact_fits`): Mars (3-state target) up to 12 cells (3 x 3, 3 x 4, 2 x 6), a model
with two 3-state kernel parents up to 6 cells.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InferenceError
from ..language import KnowledgeModel
from .cluster_plan import ClusterPlan
from .metrics import entropy_bits

__all__ = ["ExactViews", "MAX_ENTRIES", "ExactLayout", "exact_layout", "exact_fits", "joint_entries", "ExactSolver"]

#: the largest joint of link states, and the largest table of one cell, solved exactly
MAX_ENTRIES = 1 << 20


@dataclass(frozen=True)
class ExactLayout:
    """The shape of the exact computation over one plan (read-only, kept with the plan)."""

    link_vars: tuple[int, ...]     # cluster variable indices of the link variables
    kl: int                        # joint states of one cell's link variables
    lmap: np.ndarray               # (Kc,): the link state of each joint state of a cell
    onehot: np.ndarray             # (KL, Kc): lmap as a 0/1 matrix
    pmap: dict[int, np.ndarray]    # link variable -> (KL,): its state in each link state
    reach: tuple[tuple[int, ...], ...]  # per cell h, U(h): the other cells its windows reach, increasing
    entries: int                   # the largest table (joint or H_h)


def _kernel_windows(plan: ClusterPlan) -> list[tuple[int, int]]:
    """(window index, parent variable) of every kind of factor whose window spans cells."""
    kinds = [(int(plan.ckern_kid[i]), int(plan.ckern_par[i])) for i in range(len(plan.ckern_vars))]
    kinds += [(pp.kid, pp.par) for pp in plan.plates.values() if pp.par >= 0]
    kinds += [(kid, par) for kid, par, _, _ in plan.ckread.values()]
    out = []
    for kid, par in kinds:
        if par >= 0 and int((plan.win_idx[kid] >= 0).sum(axis=1).max()) > 1:
            out.append((kid, par))
    return out


def exact_layout(plan: ClusterPlan) -> ExactLayout:
    """The layout of exact inference over ``plan`` (cached on the plan)."""
    cached = plan.__dict__.get("_exact_layout")
    if cached is not None:
        return cached  # type: ignore[no-any-return]
    kinds = _kernel_windows(plan)
    link = tuple(sorted({par for _, par in kinds}))
    cards = [int(plan.ccard[v]) for v in link]
    kl = int(math.prod(cards)) if link else 1
    lmap = np.zeros(plan.kc, dtype=np.int64)
    pmap: dict[int, np.ndarray] = {}
    stride = 1
    for v, k in zip(reversed(link), reversed(cards)):
        lmap += np.asarray(plan.cdec[v], dtype=np.int64) * stride
        pmap[v] = (np.arange(kl) // stride) % k
        stride *= k
    onehot = np.zeros((kl, plan.kc))
    onehot[lmap, np.arange(plan.kc)] = 1.0
    n = plan.n_cells
    reach = []
    for h in range(n):
        cells = {int(k) for kid, _ in kinds for k in plan.win_idx[kid, h] if k >= 0 and k != h}
        reach.append(tuple(sorted(cells)))
    biggest = max([plan.kc * kl ** len(r) for r in reach] + [1])
    joint = kl ** n if link else 1
    layout = ExactLayout(link, kl, lmap, onehot, pmap, tuple(reach), int(max(biggest, joint)))
    plan.__dict__["_exact_layout"] = layout
    return layout


def joint_entries(plan: ClusterPlan, n_cells: int) -> int:
    """The joint of link states over ``n_cells`` cells of ``plan``'s model, had every kernel a
    window beyond its cell (a bound computed without compiling the larger grid's plan)."""
    kinds = [(int(plan.ckern_kid[i]), int(plan.ckern_par[i])) for i in range(len(plan.ckern_vars))]
    kinds += [(pp.kid, pp.par) for pp in plan.plates.values() if pp.par >= 0]
    kinds += [(kid, par) for kid, par, _, _ in plan.ckread.values()]
    link = {par for _, par in kinds if par >= 0}
    return int(math.prod(int(plan.ccard[v]) for v in link)) ** int(n_cells) if link else 1


def exact_fits(plan: ClusterPlan) -> bool:
    """Whether the exact computation fits :data:`MAX_ENTRIES` (always, without kernels)."""
    lay = exact_layout(plan)
    return not lay.link_vars or lay.entries <= MAX_ENTRIES


_VERSIONS = itertools.count()


@dataclass
class _CellTable:
    """H_h of one cell and what it was built from (to rebuild it only when that changed)."""

    key: tuple[int, ...]
    inputs: np.ndarray
    H: np.ndarray
    Z: np.ndarray
    version: int = field(default_factory=lambda: next(_VERSIONS))


@dataclass
class ExactSolver:
    """The exact marginals of a belief's factor graph; call :meth:`solve` after each change."""

    layout: ExactLayout
    tables: dict[int, _CellTable] = field(default_factory=dict)
    R: dict[int, np.ndarray] = field(default_factory=dict)
    last: tuple[tuple[int, ...], tuple[np.ndarray, np.ndarray]] | None = None

    # -- the tables -----------------------------------------------------------------------
    def _factors_at(self, s: "ExactViews", h: int) -> list[int]:
        out = []
        e = int(s.head[h])
        while e >= 0:
            if int(s.eslot[e]) == -1:
                out.append(int(s.ef[e]))
            e = int(s.enext[e])
        return sorted(out)

    def mixture(self, s: "ExactViews", f: int, h: int) -> np.ndarray:
        """A_f over (x_h, l_U(h)), broadcastable against H_h."""
        p, lay = s.plan, self.layout
        reach = lay.reach[h]
        kid, par, kp = int(s.fk[f]), int(s.fp[f]), int(s.fkp[f])
        G = s.G[f, :, :kp]
        shape = (p.kc,) + (1,) * len(reach)
        if par < 0:
            return G[:, 0].reshape(shape)
        A = np.zeros(shape)
        for j, k in enumerate(p.win_idx[kid, h]):
            if k < 0:
                continue
            w = float(p.win_w[kid, h, j])
            if k == h:
                A = A + (w * G[np.arange(p.kc), p.cdec[par]]).reshape(shape)
            else:
                axis = reach.index(int(k))
                term_shape = [p.kc] + [1] * len(reach)
                term_shape[axis + 1] = lay.kl
                A = A + (w * G[:, lay.pmap[par]]).reshape(term_shape)
        return A

    def _table(self, s: "ExactViews", h: int) -> _CellTable:
        p, lay = s.plan, self.layout
        # a factor whose table is constant (an instance without evidence) changes nothing
        fs = [f for f in self._factors_at(s, h) if np.ptp(s.G[f, :, : int(s.fkp[f])]) > 0]
        key = tuple(fs)
        inputs = np.concatenate([s.logloc[h]] + [s.G[f].ravel() for f in fs]
                                + [np.array([s.fk[f], s.fp[f], s.fkp[f]], dtype=float) for f in fs])
        old = self.tables.get(h)
        if old is not None and old.key == key and np.array_equal(old.inputs, inputs):
            return old
        loc = s.logloc[h]
        top = loc[np.isfinite(loc)].max() if np.any(np.isfinite(loc)) else 0.0
        H = np.exp(loc - top).reshape((p.kc,) + (1,) * len(lay.reach[h]))
        H = np.broadcast_to(H, (p.kc,) + (lay.kl,) * len(lay.reach[h])).copy()
        for f in fs:  # the scale of a cell cancels in the joint: rescaled after each factor
            H *= self.mixture(s, f, h)
            m = H.max()
            if m > 0:
                H /= m
        Z = (lay.onehot @ H.reshape(p.kc, -1)).reshape((lay.kl,) * (1 + len(lay.reach[h])))
        return _CellTable(key, inputs, H, Z)

    # -- the joint ------------------------------------------------------------------------
    def solve(self, s: "ExactViews") -> tuple[np.ndarray, np.ndarray] | None:
        """The exact belief of every cell (n, Kc) and the targets' entropy per cell (n,);
        None when the evidence has probability zero."""
        p, lay = s.plan, self.layout
        n = p.n_cells
        tabs = [self._table(s, h) for h in range(n)]
        ids = tuple(t.version for t in tabs)
        if self.last is not None and self.last[0] == ids:  # no cell's table changed
            return self.last[1]
        # the tables are kept only once the joint is possible (a rejected update leaves the
        # solver as it was)
        logJ = np.zeros((lay.kl,) * n)
        for h, t in enumerate(tabs):
            axes = (h,) + lay.reach[h]
            order = np.argsort(axes)
            Zs = np.transpose(t.Z, order)
            shape = [1] * n
            for a in axes:
                shape[a] = lay.kl
            with np.errstate(divide="ignore"):
                logJ = logJ + np.log(Zs).reshape(shape)
        top = logJ.max()
        if not np.isfinite(top):
            return None
        self.tables = dict(enumerate(tabs))
        J = np.exp(logJ - top)
        bel = np.zeros((n, p.kc))
        self.R.clear()
        for h, t in enumerate(tabs):
            axes = (h,) + lay.reach[h]
            other = tuple(a for a in range(n) if a not in axes)
            M = J.sum(axis=other) if other else J
            M = np.transpose(M, np.argsort(np.argsort(axes)))  # back to the order (h, U(h))
            R = np.where(t.Z > 0, M / np.where(t.Z > 0, t.Z, 1.0), 0.0)
            self.R[h] = R
            joint = t.H * R[lay.lmap]  # (Kc, l_U): the exact joint of the host and its window
            b = joint.reshape(p.kc, -1).sum(axis=1)
            bel[h] = b / b.sum()
        ent = sum((entropy_bits(p.var_marginals(bel, int(v))) for v in p.tidx), np.zeros(n))
        self.last = (ids, (bel, ent))
        return bel, ent

    def instance_posterior(self, s: "ExactViews", f: int, psi: np.ndarray, par: int, lam: np.ndarray,
                           real: np.ndarray | None = None) -> np.ndarray:
        """P(instance joint state | all evidence) of the instance whose factor is ``f`` (after
        :meth:`solve`); for an instance that may be clutter, given that it is real (``real``:
        P(real | the host's joint state))."""
        p, lay = s.plan, self.layout
        h = int(s.fh[f])
        t = self.tables[h]
        A = self.mixture(s, f, h)
        # the joint without this factor; where the factor is 0 every state of the instance has
        # weight 0 there too (the factor is the sum of those weights), so those entries add nothing
        Q = np.where(A > 0, t.H / np.where(A > 0, A, 1.0), 0.0)
        Q = Q * self.R[h][lay.lmap]
        if real is not None:
            Q = Q * real.reshape((p.kc,) + (1,) * (Q.ndim - 1))
        Q = Q / Q.sum()
        reach = lay.reach[h]
        kid = int(s.fk[f])
        if par < 0:
            pred = Q.reshape(p.kc, -1).sum(axis=1) @ psi[:, 0, :]
        else:
            pred = np.zeros(psi.shape[2])
            kp = psi.shape[1]
            for j, k in enumerate(p.win_idx[kid, h]):
                if k < 0:
                    continue
                w = float(p.win_w[kid, h, j])
                if k == h:
                    qx = Q.reshape(p.kc, -1).sum(axis=1)
                    pred += w * np.einsum("x,xi->i", qx, psi[np.arange(p.kc), p.cdec[par], :])
                else:
                    axis = reach.index(int(k)) + 1
                    other = tuple(a for a in range(1, Q.ndim) if a != axis)
                    qxl = Q.sum(axis=other) if other else Q  # (Kc, KL)
                    qxp = np.zeros((p.kc, kp))
                    np.add.at(qxp.T, lay.pmap[par], qxl.T)
                    pred += w * np.einsum("xp,xpi->i", qxp, psi)
        post: np.ndarray = pred * np.exp(lam)
        return np.asarray(post / post.sum())


class ExactViews:
    """What a general-engine belief reports where it solves exactly (a part of
    :class:`~knowledge.inference.cluster.ClusterBelief`): the cells' beliefs and the entropy,
    exact outside trials, and the entropy inside a trial anchored at the exact one."""

    plan: ClusterPlan
    model: KnowledgeModel
    n_f: int
    logloc: np.ndarray
    G: np.ndarray
    fh: np.ndarray
    fk: np.ndarray
    fp: np.ndarray
    fkp: np.ndarray
    head: np.ndarray
    enext: np.ndarray
    ef: np.ndarray
    eslot: np.ndarray
    bel: np.ndarray
    ent: np.ndarray
    _in_trial: bool
    _deferred: int

    def _exact_init(self, exact: bool | None) -> None:
        self._xsolver = self._exact_solver(exact)
        self._xkey: bytes | None = None
        self._xres: tuple[np.ndarray, np.ndarray] | None = None
        self._anchor = (0.0, 0.0)

    def _exact_solver(self, exact: bool | None) -> ExactSolver | None:
        """The exact solver of docs/model.md section 8.7, or None (loopy BP's fixed point)."""
        if exact is False:
            return None
        lay = exact_layout(self.plan)
        if not exact_fits(self.plan):
            if exact:
                raise InferenceError(
                    f"exact inference does not fit a {self.plan.rows} x {self.plan.cols} grid of '{self.model.name}' "
                    f"(its largest table would hold {lay.entries:,} entries, the limit is "
                    f"{MAX_ENTRIES:,}); leave exact=None to take loopy belief propagation there")
            return None
        if not lay.link_vars:  # no kernels: the loopy belief is exact already (a forest)
            return None
        return ExactSolver(lay)

    @property
    def is_exact(self) -> bool:
        """Whether the belief the engine reports is exact inference (docs/model.md section 8.7):
        on a grid small enough for the exact solver, or on a model without kernels."""
        return self._xsolver is not None or not exact_layout(self.plan).link_vars

    def _exact_now(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The exact beliefs and target entropies of the current evidence (None: loopy BP's)."""
        if self._xsolver is None:
            return None
        n_f = self.n_f
        key = hashlib.blake2b(b"".join(a.tobytes() for a in (
            self.logloc, self.G[:n_f], self.fh[:n_f], self.fk[:n_f], self.fp[:n_f], self.fkp[:n_f])),
            digest_size=16).digest()
        if key != self._xkey:
            res = self._xsolver.solve(self)
            if res is None:  # the updates check first (exact_possible), so this is never reached there
                raise InferenceError("exact inference met evidence of probability zero")
            self._xres, self._xkey = res, key
        return self._xres

    def _exact_possible(self) -> bool:
        """Whether exact inference finds the evidence possible (always True without the solver):
        evidence that loopy BP accepts can still have probability zero as a whole."""
        if self._xsolver is None:
            return True
        try:
            self._exact_now()
        except InferenceError:
            return False
        return True

    def _bel_view(self) -> np.ndarray:
        """The cells' beliefs as reported: exact outside trials where the solver runs (inside a
        deferred block, the last exact ones: the block propagates once, at its end)."""
        if self._in_trial:
            return self.bel
        x = self._xres if self._deferred and self._xres is not None else self._exact_now()
        return self.bel if x is None else x[0]

    def entropy(self) -> float:
        """Joint entropy of the targets in bits (the sum of the marginal entropies).

        Where the belief is exact, inside a trial this is the exact entropy at the trial's start
        plus the change of the engine's own (local or loopy) belief since: a planner's look-ahead
        measures gains as changes of the approximate belief, so old evidence never counts again."""
        if self._xsolver is None:
            return float(self.ent.sum())
        if self._in_trial:
            return self._anchor[0] + (float(self.ent.sum()) - self._anchor[1])
        if self._deferred and self._xres is not None:  # updates inside a deferred block return 0
            return float(self._xres[1].sum())
        x = self._exact_now()
        assert x is not None
        return float(x[1].sum())

