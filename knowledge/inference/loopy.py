"""Loopy belief propagation (sum-product) on any discrete Bayesian network.

Works on the pgmpy networks the knowledge layer produces or imports (a BIF file, a template,
an expanded tiling).  Each CPD is a factor; evidence clamps its variable.  Messages are
normalised, updated in parallel (flooding schedule) with optional damping, until the largest
change of a factor-to-variable message is at most ``tol``.  On a polytree the result is
exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pgmpy.models import DiscreteBayesianNetwork

from ..errors import InferenceError

__all__ = ["LoopyResult", "loopy_bp"]


@dataclass(frozen=True)
class LoopyResult:
    """Marginals ``{node: {state: probability}}`` and how the iteration went."""

    marginals: dict[str, dict[str, float]]
    iterations: int
    converged: bool
    max_change: float


def _factors(net: DiscreteBayesianNetwork) -> tuple[list[np.ndarray], list[list[str]], dict[str, list[str]]]:
    tables, scopes = [], []
    states: dict[str, list[str]] = {}
    for cpd in net.get_cpds():
        scope = list(cpd.variables)  # [child, *evidence]
        tables.append(np.asarray(cpd.get_values(), dtype=float).reshape([cpd.cardinality[i] for i in range(len(scope))]))
        scopes.append(scope)
        for v in scope:
            states.setdefault(v, [str(s) for s in cpd.state_names[v]])
    return tables, scopes, states


def loopy_bp(net: DiscreteBayesianNetwork, evidence: dict[str, str] | None = None, damping: float = 0.0,
             tol: float = 1e-6, max_iter: int = 500) -> LoopyResult:
    """Run loopy BP on ``net`` given hard ``evidence``; marginals of every node.

    For a factor f over (v, u_1..u_n), with messages m normalised to sum 1:

        m_{f->v}(x_v) = sum_{x_u} f(x_v, x_u) prod_i m_{u_i->f}(x_{u_i})
        m_{v->f}(x_v) = e_v(x_v) prod_{g != f} m_{g->v}(x_v)
        b_v(x_v)      ∝ e_v(x_v) prod_g m_{g->v}(x_v)

    Raises
    ------
    InferenceError
        When a belief becomes zero everywhere (evidence of probability zero).
    """
    if not 0.0 <= damping < 1.0:
        raise ValueError(f"damping must be in [0, 1), got {damping}")
    evidence = dict(evidence or {})
    tables, scopes, states = _factors(net)
    unary = {v: np.ones(len(s)) for v, s in states.items()}
    for v, s in evidence.items():
        if v not in states:
            raise InferenceError(f"unknown node '{v}'")
        if s not in states[v]:
            raise InferenceError(f"'{v}' has no state '{s}' (states: {', '.join(states[v])})")
        unary[v] = np.zeros(len(states[v]))
        unary[v][states[v].index(s)] = 1.0
    f2v = [[np.full(len(states[v]), 1.0 / len(states[v])) for v in scope] for scope in scopes]
    by_var: dict[str, list[tuple[int, int]]] = {v: [] for v in states}
    for fi, scope in enumerate(scopes):
        for a, v in enumerate(scope):
            by_var[v].append((fi, a))
    subs = [list(range(len(scope))) for scope in scopes]
    change = np.inf
    it = 0
    for it in range(1, max_iter + 1):
        # variable -> factor
        v2f: list[list[np.ndarray]] = [[np.empty(0)] * len(scope) for scope in scopes]
        for v, links in by_var.items():
            for fi, a in links:
                m = unary[v].copy()
                for gj, b in links:
                    if gj != fi:
                        m = m * f2v[gj][b]
                s = m.sum()
                if not s > 0:
                    raise InferenceError(f"the evidence has probability zero (at node '{v}')")
                v2f[fi][a] = m / s
        # factor -> variable
        change = 0.0
        new = []
        for fi, scope in enumerate(scopes):
            out = []
            for a in range(len(scope)):
                ops: list[Any] = [tables[fi], subs[fi]]
                for b in range(len(scope)):
                    if b != a:
                        ops += [v2f[fi][b], [b]]
                m = np.einsum(*ops, [a])
                s = m.sum()
                m = m / s if s > 0 else np.full(len(m), 1.0 / len(m))
                if damping:
                    m = (1.0 - damping) * m + damping * f2v[fi][a]
                change = max(change, float(np.abs(m - f2v[fi][a]).max()))
                out.append(m)
            new.append(out)
        f2v = new
        if change <= tol:
            break
    marginals = {}
    for v, links in by_var.items():
        belief = unary[v].copy()
        for fi, a in links:
            belief = belief * f2v[fi][a]
        total = belief.sum()
        if not total > 0:
            raise InferenceError(f"the evidence has probability zero (at node '{v}')")
        marginals[v] = {st: float(p) for st, p in zip(states[v], belief / total)}
    return LoopyResult(marginals, it, change <= tol, float(change))
