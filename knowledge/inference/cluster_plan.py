"""Compile any tiled template into the flat arrays of the general (cluster) engine.

The general engine (:class:`~knowledge.inference.cluster.ClusterBelief`) works on a factor
graph whose variable nodes are *clusters* solved exactly (docs/model.md section 3):

- one **cell cluster** per location cell: the joint state of every latent variable of the
  cell plate (targets, latent variables, observables that have children), ``Kc`` states,
  decoded by ``cdec[v, x]`` (the state of cluster variable v in joint state x);
- one **instance cluster** per instance copy: the joint state of the plate's latent
  variables, ``Ki`` states, decoded by ``idec``.

Every factor between clusters is a **mixture factor** with a *host* cluster h (the cell
that holds the child) and the kernel window N(h) of a parent variable P:

    f(x_h, p_N) = sum_{j in N(h)} w_hj G(x_h, p_j)                 (docs/model.md section 2)

where ``G`` is a table over the host's joint state and P's states.  A cell variable X with a
kernel on P gives ``G(x, p) = P(X(x) | P = p, U(x))``; an instance, once its own cluster is
summed out against its evidence lambda, gives ``G(x, p) = sum_i Psi(x, p, i) lambda(i)``;
a reading with a kernel gives ``G(x, p) = sum_v P(v | p, U(x)) lik(v)``.  Without a kernel
the window is the host alone and ``f = G(x_h, 0)``: exact, no loop.  Readings without a
kernel are local evidence on their cluster (added in log space).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np

from ..errors import KnowledgeError
from ..language import CELL, KnowledgeModel

if TYPE_CHECKING:  # pragma: no cover
    from ..language import Variable

__all__ = ["ClusterPlan", "PlatePlan", "compile_cluster_plan", "cluster_unsupported_reason", "MAX_CLUSTER"]

from ..limits import MAX_CLUSTER, MAX_TABLE
from .grid import compile_refusal


def _is_channel(model: KnowledgeModel, name: str) -> bool:
    """A repeatable reading: an observable leaf (each reading is one more copy of it).  An
    observable of an instance plate with a parent on the cell plate stays inside the
    instance's cluster instead (the validator warns)."""
    v = model.variables[name]
    if v.role != "observable" or model.children[name]:
        return False
    return v.plate == CELL or all(model.variables[q].plate != CELL for q in v.parents)


def _has_kernel(v: Variable) -> bool:
    return v.kernel is not None and v.kernel.radius > 0


@dataclass
class PlatePlan:
    """One instance plate: its cluster, its link table to the host cell and its readings."""

    name: str
    ivars: list[str]
    icard: np.ndarray
    idec: np.ndarray            # (n_ivars, Ki)
    psi: np.ndarray             # (Kc, KP, Ki): prod of the plate's CPTs given the cell joint and P = p
    kid: int                    # window index (the trivial window when the plate has no kernel)
    par: int                    # cluster variable index of the kernel parent, -1 without kernel
    chan: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)  # reading -> (measured, P(v | i) (Ki, Kv))
    density_given: int = -1     # cluster variable index of the density's condition, -1: none
    density: np.ndarray | None = None  # rho per state of the condition (or shape (1,))

    @property
    def ki(self) -> int:
        return int(self.idec.shape[1])

    @property
    def kp(self) -> int:
        return int(self.psi.shape[1])


@dataclass
class ClusterPlan:
    """Flat description of a template tiled over ``rows`` x ``cols`` for the general engine."""

    rows: int
    cols: int
    cvars: list[str]
    ccard: np.ndarray
    cdec: np.ndarray                     # (n_cvars, Kc)
    targets: list[str]
    tidx: np.ndarray                     # cluster variable index of each target
    logprior: np.ndarray                 # (Kc,) log of the product of the non-kernel cell CPTs
    # cell kernel factors: one per kernel variable of the cell plate
    ckern_vars: list[str]
    ckern_G: np.ndarray                  # (n_ckern, Kc, KPmax)
    ckern_kid: np.ndarray
    ckern_par: np.ndarray
    ckern_kp: np.ndarray
    # readings of the cell plate
    cchan: dict[str, np.ndarray]         # reading -> P(v | x) (Kc, Kv) (no kernel)
    ckread: dict[str, tuple[int, int, int, np.ndarray]]  # reading with kernel -> (kid, par, kp, T (Kc, KP, Kv))
    plates: dict[str, PlatePlan]
    win_idx: np.ndarray                  # (n_kernels + 1, n_cells, W); the last window is trivial
    win_w: np.ndarray
    kpmax: int

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    @property
    def kc(self) -> int:
        return int(self.cdec.shape[1])

    def var_index(self, name: str) -> int:
        return self.cvars.index(name)

    def var_marginals(self, bel: np.ndarray, v: int) -> np.ndarray:
        """Marginals of cluster variable ``v`` from cell beliefs ``bel`` (n, Kc): (n, its states)."""
        out = np.zeros((bel.shape[0], int(self.ccard[v])))
        for s in range(out.shape[1]):
            out[:, s] = bel[:, self.cdec[v] == s].sum(axis=1)
        return out


def _decoder(cards: list[int]) -> np.ndarray:
    """States of each variable in each joint state (the last variable varies fastest)."""
    total = int(np.prod(cards)) if cards else 1
    out = np.zeros((len(cards), total), dtype=np.int64)
    idx = np.arange(total)
    for v in range(len(cards) - 1, -1, -1):
        out[v] = idx % cards[v]
        idx = idx // cards[v]
    return out


def _windows(model: KnowledgeModel, kernel_vars: list[str], rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Window cells (flat, -1 padding) and weights of each kernel, plus the trivial window."""
    n = rows * cols
    radius = [model.variables[v].kernel.radius for v in kernel_vars]  # type: ignore[union-attr]
    width = max([min(2 * r + 1, rows) * min(2 * r + 1, cols) for r in radius] + [1])
    idx = -np.ones((len(kernel_vars) + 1, n, width), dtype=np.int64)
    wts = np.zeros((len(kernel_vars) + 1, n, width))
    for k, name in enumerate(kernel_vars):
        kern = model.variables[name].kernel
        assert kern is not None
        for r in range(rows):
            for c in range(cols):
                cells, w = kern.window((r, c), rows, cols)
                i = r * cols + c
                idx[k, i, : len(cells)] = [a * cols + b for a, b in cells]
                wts[k, i, : len(cells)] = w
    idx[-1, :, 0] = np.arange(n)
    wts[-1, :, 0] = 1.0
    return idx, wts


def _cpt_lookup(v: Variable, parent_states: dict[str, np.ndarray], child_states: np.ndarray) -> np.ndarray:
    """P(v = child_states | parents = parent_states), elementwise over broadcast arrays."""
    index = (child_states,) + tuple(parent_states[p] for p in v.parents)
    return cast("np.ndarray", v.table[index])


def cluster_unsupported_reason(model: KnowledgeModel) -> str | None:
    """Why the general engine cannot run ``model`` (None when it can)."""
    return compile_refusal(compile_cluster_plan, model)


def compile_cluster_plan(model: KnowledgeModel, rows: int, cols: int) -> ClusterPlan:
    """Compile ``model`` tiled over ``rows`` x ``cols`` for the general engine.

    Raises
    ------
    KnowledgeError
        When the model needs something the engine does not do (the message says what).
    """
    var = model.variables
    if not model.targets:
        raise KnowledgeError(f"'{model.name}' declares no target variable; give one variable 'role: target'")
    for t in model.targets:
        if var[t].plate != CELL:
            raise KnowledgeError(f"the target '{t}' lives on plate '{var[t].plate}'; targets must live on "
                                 "the cell plate (one copy per location cell)")
    cvars = [n for n, v in var.items() if v.plate == CELL and not _is_channel(model, n)]
    ccard = [var[n].card for n in cvars]
    kc = int(np.prod(ccard))
    if kc > MAX_CLUSTER:
        raise KnowledgeError(f"the latent variables of one cell ({', '.join(cvars)}) have {kc} joint states; "
                             f"the engine solves cells exactly and allows at most {MAX_CLUSTER}: use fewer "
                             "states or fewer latent cell variables")
    cdec = _decoder(ccard)
    cstate = {n: cdec[i] for i, n in enumerate(cvars)}
    kernel_vars: list[str] = []

    def kid_of(name: str) -> int:
        if name not in kernel_vars:
            kernel_vars.append(name)
        return kernel_vars.index(name)

    # cell plate: local prior and kernel factors
    logprior = np.zeros(kc)
    ckern: list[tuple[str, np.ndarray, int, int]] = []
    for n in cvars:
        v = var[n]
        if _has_kernel(v):
            kp_name = v.kernel.parent  # type: ignore[union-attr]
            kp = var[kp_name].card
            G = np.zeros((kc, kp))
            for p in range(kp):
                ps = {q: (np.full(kc, p) if q == kp_name else cstate[q]) for q in v.parents}
                G[:, p] = _cpt_lookup(v, ps, cstate[n])
            ckern.append((n, G, kid_of(n), cvars.index(kp_name)))
        else:
            with np.errstate(divide="ignore"):
                logprior += np.log(_cpt_lookup(v, cstate, cstate[n]))
    cchan: dict[str, np.ndarray] = {}
    ckread: dict[str, tuple[int, int, int, np.ndarray]] = {}
    for n, v in var.items():
        if v.plate != CELL or not _is_channel(model, n):
            continue
        kv = v.card
        states = np.arange(kv)
        if _has_kernel(v):
            kp_name = v.kernel.parent  # type: ignore[union-attr]
            kp = var[kp_name].card
            T = np.zeros((kc, kp, kv))
            for p in range(kp):
                ps = {q: (np.full((kc, kv), p) if q == kp_name else cstate[q][:, None]) for q in v.parents}
                T[:, p, :] = _cpt_lookup(v, ps, states[None, :])
            ckread[n] = (kid_of(n), cvars.index(kp_name), kp, T)
        else:
            ps = {q: cstate[q][:, None] for q in v.parents}
            cchan[n] = _cpt_lookup(v, ps, states[None, :]) if v.parents else np.tile(v.table, (kc, 1))
    plates: dict[str, PlatePlan] = {}
    for plate in model.instance_plates:
        if model.plates[plate].inside not in (None, CELL):
            raise KnowledgeError(f"plate '{plate}' lies inside '{model.plates[plate].inside}'; the engine "
                                 "supports instance plates inside the cell plate only")
        ivars = [n for n in model.on_plate(plate) if not _is_channel(model, n)]
        icard = [var[n].card for n in ivars]
        ki = int(np.prod(icard)) if ivars else 1
        if ki > MAX_CLUSTER:
            raise KnowledgeError(f"the latent variables of one '{plate}' ({', '.join(ivars)}) have {ki} joint "
                                 f"states; the engine allows at most {MAX_CLUSTER}")
        kernels = [n for n in ivars if _has_kernel(var[n])]
        if len(kernels) > 1:
            raise KnowledgeError(f"plate '{plate}' has kernels on {', '.join(kernels)}; the engine allows one "
                                 "kernel per instance plate: keep the kernel on one of them")
        idec = _decoder(icard)
        istate = {n: idec[i] for i, n in enumerate(ivars)}
        if kernels:
            kv_name = kernels[0]
            kp_name = var[kv_name].kernel.parent  # type: ignore[union-attr]
            kp, kid, par = var[kp_name].card, kid_of(kv_name), cvars.index(kp_name)
        else:
            kv_name, kp_name, kp, kid, par = "", "", 1, -1, -1
        if kc * kp * ki > MAX_TABLE:
            raise KnowledgeError(f"plate '{plate}' needs a link table of {kc * kp * ki} entries (cell joint "
                                 f"{kc} x kernel parent {kp} x instance joint {ki}); the engine allows {MAX_TABLE}")
        psi = np.ones((kc, kp, ki))
        for n in ivars:
            v = var[n]
            for p in range(kp):
                ps = {}
                for q in v.parents:
                    if var[q].plate == CELL:
                        ps[q] = (np.full((kc, ki), p) if (n == kv_name and q == kp_name) else cstate[q][:, None])
                    else:
                        ps[q] = istate[q][None, :]
                psi[:, p, :] *= _cpt_lookup(v, ps, istate[n][None, :]) if v.parents else v.table[istate[n]][None, :]
        chan: dict[str, tuple[str, np.ndarray]] = {}
        for n in model.on_plate(plate):
            v = var[n]
            if not _is_channel(model, n):
                continue
            if _has_kernel(v):
                raise KnowledgeError(f"the reading '{n}' of plate '{plate}' has a kernel; readings of an "
                                     "instance cannot have one (put the kernel on a latent variable)")
            states = np.arange(v.card)
            ps = {q: istate[q][:, None] for q in v.parents}
            chan[n] = (v.parents[0] if v.parents else "",
                       _cpt_lookup(v, ps, states[None, :]) if v.parents else np.tile(v.table, (ki, 1)))
        dens = model.plates[plate].density
        dgiven, drho = -1, None
        if dens is not None:
            drho = np.asarray(dens.probability, dtype=float)
            if dens.given is not None:
                if dens.given not in cvars:
                    raise KnowledgeError(f"the density of plate '{plate}' is given '{dens.given}', which is not a "
                                         "latent variable of the cell plate")
                dgiven = cvars.index(dens.given)
        plates[plate] = PlatePlan(plate, ivars, np.array(icard, dtype=np.int64), idec, psi, kid, par, chan,
                                  dgiven, drho)
    win_idx, win_w = _windows(model, kernel_vars, rows, cols)
    trivial = len(kernel_vars)
    for pp in plates.values():
        if pp.kid < 0:
            pp.kid = trivial
    kpmax = max([1] + [G.shape[1] for _, G, _, _ in ckern] + [pp.kp for pp in plates.values()]
                + [t[2] for t in ckread.values()])
    ckG = np.zeros((max(len(ckern), 1), kc, kpmax))
    for i, (_, G, _, _) in enumerate(ckern):
        ckG[i, :, : G.shape[1]] = G
    targets = list(model.targets)
    return ClusterPlan(
        rows=rows, cols=cols, cvars=cvars, ccard=np.array(ccard, dtype=np.int64), cdec=cdec, targets=targets,
        tidx=np.array([cvars.index(t) for t in targets], dtype=np.int64), logprior=logprior,
        ckern_vars=[n for n, _, _, _ in ckern], ckern_G=ckG,
        ckern_kid=np.array([k for _, _, k, _ in ckern], dtype=np.int64),
        ckern_par=np.array([p for _, _, _, p in ckern], dtype=np.int64),
        ckern_kp=np.array([G.shape[1] for _, G, _, _ in ckern], dtype=np.int64),
        cchan=cchan, ckread=ckread, plates=plates, win_idx=win_idx, win_w=win_w, kpmax=kpmax,
    )

