"""``Belief.refine``'s written-out sweep against the sweep built from the message helpers.

:func:`knowledge.inference.kernels.sweep` restates :func:`~knowledge.inference.kernels.adf_message`
and :func:`~knowledge.inference.kernels._apply` in one loop and leaves the targets' marginals to
the end (:func:`~knowledge.inference.kernels.marginals_from_evidence`).  The reference below is
the sweep as it was before (the helpers, copy after copy, the marginals kept up to date): on
seeded Mars worlds, with and without damping, with exact zeros in the targets' evidence and
when ``max_iter`` stops the sweeps early, both must take the same number of sweeps and end
with bit-identical messages and evidence, and marginals and entropies equal to rounding.
"""

from __future__ import annotations

import numpy as np
import pytest

import knowledge
from knowledge._jit import njit
from knowledge.inference import Belief
from knowledge.inference import kernels as K
from knowledge.inference.tree_arrays import PlanArrays, ScratchArrays, StateArrays

FEATURES = ["Z_circularity", "Z_size", "Z_colour"]


@njit
def _reference_sweep(n_copies: int, damping: float, S: StateArrays, P: PlanArrays,
                     W: ScratchArrays) -> tuple[int, float]:
    """The sweep made of the helpers (as kernels.sweep was written before it was fused)."""
    change = 0.0
    for c in range(n_copies):
        t = S.copy_type[c]
        kern = P.type_kernel[t]
        cell = S.copy_cell[c]
        nw = K.adf_message(c, S.gst[c], cell, kern, P.win_idx, P.win_w, S.msg, S.ev, S.zc, P.prior, damping,
                           W.cav, W.mu, W.expect, W.norm)
        if nw < 0:
            return K.IMPOSSIBLE, change
        # _apply without entropy tracking, watching the largest change as the old sweep did
        Kc = W.mu.shape[1]
        for j in range(nw):
            i = P.win_idx[kern, cell, j]
            m = 0.0
            inv = 1.0 / W.norm[j]
            for l in range(Kc):
                old = S.msg[c, j, l]
                new = W.mu[j, l]
                d = abs(new - old)
                if d > change:
                    change = d
                e = W.cav[j, Kc + l]
                if old == 0.0:
                    S.zc[i, l] -= 1
                if new == 0.0:
                    S.zc[i, l] += 1
                else:
                    e *= new
                S.ev[i, l] = e
                S.msg[c, j, l] = new
                if S.zc[i, l] == 0 and e > m:
                    m = e
                S.marg[i, l] = W.cav[j, l] * new * inv
            if m > 0.0:
                inv = 1.0 / m
                for l in range(Kc):
                    S.ev[i, l] *= inv
    K.refresh_entropy(S.marg, S.ent)
    return K.OK, change


def _reference_refine(b: Belief, damping: float, tol: float, max_iter: int) -> tuple[int, bool]:
    S, P, W = b.kernel_arrays()
    for it in range(1, max_iter + 1):
        status, change = _reference_sweep(b.n_copies, damping, S, P, W)
        assert status == K.OK
        if change <= tol:
            return it, True
    return max_iter, False


@pytest.fixture(scope="module")
def mars() -> knowledge.KnowledgeModel:
    return knowledge.load("domains/mars")


def _world(model: knowledge.KnowledgeModel, side: int, rocks: int, seed: int, zeros: bool) -> Belief:
    """Rocks with readings drawn from the predictive, a UV reading per cell, and (``zeros``)
    soft readings of the target that rule a state out in some cells."""
    rng = np.random.default_rng(seed)
    b = Belief(model, side, side)
    for r in range(side):
        for c in range(side):
            for _ in range(int(rng.integers(0, rocks + 1))):
                i = b.add_instance("rock", (r, c))
                b.update_view((r, c), b.sample_readings((r, c), FEATURES, rng, instance=i), instance=i)
            b.update_view((r, c), b.sample_readings((r, c), ["U"], rng))
            if zeros and rng.random() < 0.3:
                lik = np.ones(len(b.plan.prior))
                lik[int(rng.integers(0, len(lik)))] = 0.0
                b.update(b.target, (r, c), lik)
    return b


@pytest.mark.parametrize("side, rocks, seed, zeros, damping, max_iter", [
    (6, 3, 0, False, 0.0, 200),
    (7, 4, 1, True, 0.0, 200),
    (5, 2, 2, True, 0.4, 200),
    (8, 3, 3, False, 0.0, 2),   # stopped before convergence
])
def test_refine_matches_the_sweep_of_the_helpers(mars: knowledge.KnowledgeModel, side: int, rocks: int, seed: int,
                                                 zeros: bool, damping: float, max_iter: int) -> None:
    world = _world(mars, side, rocks, seed, zeros)
    assert not zeros or np.any(world.zc > 0)  # the zero branches are exercised
    a, b = world.copy(), world.copy()
    its, converged = _reference_refine(a, damping, 1e-6, max_iter)
    res = b.refine(damping=damping, tol=1e-6, max_iter=max_iter)
    assert (res.iterations, res.converged) == (its, converged)
    assert converged == (max_iter == 200)
    n = world.n_copies
    for name in ("msg", "lam", "gst"):  # per copy
        assert np.array_equal(getattr(a, name)[:n], getattr(b, name)[:n]), name
    for name in ("ev", "zc"):  # per cell
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(b.msg[:n], world.msg[:n])  # the sweeps did something
    np.testing.assert_allclose(b.marg, a.marg, rtol=0, atol=1e-14)
    np.testing.assert_allclose(b.ent, a.ent, rtol=0, atol=1e-12)
    assert abs(b.entropy() - a.entropy()) < 1e-10
    # the marginals are those of the evidence (and sum to one)
    ok = b.zc == 0
    expect = np.where(ok, b.plan.prior * b.ev, 0.0)
    np.testing.assert_allclose(b.marg, expect / expect.sum(axis=1, keepdims=True), rtol=0, atol=1e-15)


def test_online_updates_after_refine_see_the_refined_marginals(mars: knowledge.KnowledgeModel) -> None:
    """A reading after refine starts from the refined state, whichever sweep produced it."""
    world = _world(mars, 5, 3, 4, False)
    a, b = world.copy(), world.copy()
    _reference_refine(a, 0.0, 1e-6, 200)
    b.refine()
    i = a.add_instance("rock", (2, 2))
    assert b.add_instance("rock", (2, 2)) == i
    da = a.update_view((2, 2), {"Z_colour": "dark", "Z_size": 1}, instance=i)
    db = b.update_view((2, 2), {"Z_colour": "dark", "Z_size": 1}, instance=i)
    assert abs(da - db) < 1e-10
    np.testing.assert_allclose(b.marg, a.marg, rtol=0, atol=1e-14)
