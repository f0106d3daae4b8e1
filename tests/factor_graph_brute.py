"""Brute force over a general-engine belief's own factor graph (tests of the exact solver).

The factor graph is the one of knowledge/inference/cluster_state.py: per cell a log local
factor over the cell's joint state, per factor f a host, a window and a table G, worth
sum_j w_j G(x_host, p_j) with p_j the kernel parent's state in window cell j.  Enumerating
every joint state of every cell gives the exact cell beliefs and instance posteriors that
``cluster_exact.ExactSolver`` must reproduce, independently of how it factorises the sum.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

__all__ = ["brute_cells", "brute_instance"]


def _mixture(b: Any, f: int, X: np.ndarray) -> np.ndarray:
    p = b.plan
    h, kid, par, kp = int(b.fh[f]), int(b.fk[f]), int(b.fp[f]), int(b.fkp[f])
    G = b.G[f, :, :kp]
    if par < 0:
        return G[X[:, h], 0]
    A = np.zeros(len(X))
    for j, k in enumerate(p.win_idx[kid, h]):
        if k >= 0:
            A += p.win_w[kid, h, j] * G[X[:, h], p.cdec[par][X[:, k]]]
    return A


def brute_cells(b: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(beliefs (n, Kc), every joint state of the grid (S, n), their probabilities (S,))."""
    p = b.plan
    n, kc = p.n_cells, p.kc
    X = np.array(list(itertools.product(range(kc), repeat=n)))
    logw = np.zeros(len(X))
    for h in range(n):
        logw += b.logloc[h][X[:, h]]
    with np.errstate(divide="ignore"):
        for f in range(b.n_f):
            logw += np.log(_mixture(b, f, X))
    w = np.exp(logw - logw.max())
    w /= w.sum()
    bel = np.stack([np.bincount(X[:, h], weights=w, minlength=kc) for h in range(n)])
    return bel, X, w


def brute_instance(b: Any, plate: str, i: int, X: np.ndarray, w: np.ndarray) -> np.ndarray:
    """P(instance i's joint state | all evidence, the instance is real) by enumeration."""
    p = b.plan
    pp = p.plates[plate]
    f = b.instance_factors(plate)[i]
    h, kid, par = int(b.fh[f]), int(b.fk[f]), int(b.fp[f])
    lam = np.exp(b.instance_lam(plate)[i])
    if par < 0:
        pieces = pp.psi[X[:, h], 0, :] * lam
    else:
        pieces = np.zeros((len(X), pp.ki))
        for j, k in enumerate(p.win_idx[kid, h]):
            if k >= 0:
                pieces += p.win_w[kid, h, j] * pp.psi[X[:, h], p.cdec[par][X[:, k]], :] * lam
    A = _mixture(b, f, X)
    without = np.where(A > 0, w / np.where(A > 0, A, 1.0), 0.0)  # the grid's weight without f
    clutter = b.clutter_weight(plate, i)
    if clutter is not None:  # P(real | the host's state), before the readings
        without = without * clutter[X[:, h]]
    post = (without[:, None] * pieces).sum(axis=0)
    return post / post.sum()
