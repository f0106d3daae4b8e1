"""The general engine's re-send arithmetic, piece by piece (docs/engine.md, Messages).

1. ``_marginal_row`` / ``_marginal_vec`` (the marginal of one cluster variable, summed block
   by block) equal the plain scatter ``out[cdec[v, x]] += row[x]`` bit for bit, for every
   variable of random mixed-radix clusters.
2. ``update_factor`` sends the messages of the mixture's definition: computed here with
   numpy from E_j(x) = sum_p q_j(p) G(x, p) (the form before the window sums were taken
   through the parent), they agree to rounding on random factors, cavities and windows.
"""

from __future__ import annotations

import numpy as np
import pytest

from knowledge.inference import cluster_kernels as CK
from knowledge.inference.cluster_plan import _decoder


@pytest.mark.parametrize("cards", [[3], [2, 3], [3, 3, 3], [4, 1, 2], [2, 2, 2, 2], [5, 3]])
def test_block_marginals_equal_the_scatter_bit_for_bit(cards: list[int]) -> None:
    ccard = np.array(cards, dtype=np.int64)
    cdec = _decoder(cards)
    kc = cdec.shape[1]
    rng = np.random.default_rng(len(cards) * 10 + kc)
    rows = rng.random((4, kc)) ** 3  # spread magnitudes, so that the order of a sum shows
    out = np.zeros(max(cards))
    for v in range(len(cards)):
        for k in range(rows.shape[0]):
            ref = np.zeros(cards[v])
            for x in range(kc):
                ref[cdec[v, x]] += rows[k, x]
            CK._marginal_row(rows, k, v, ccard, out)
            assert out[:cards[v]].tobytes() == ref.tobytes(), (cards, v, k)
            CK._marginal_vec(rows[k].copy(), v, ccard, out)
            assert out[:cards[v]].tobytes() == ref.tobytes(), (cards, v, k)


def _numpy_messages(cav: np.ndarray, qs: dict[int, np.ndarray], G: np.ndarray, w: np.ndarray, h_pos: int,
                    pdec: np.ndarray) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """The host and window messages of one mixture factor, from their definition."""
    kc = cav.shape[0]
    E = {j: G @ q for j, q in qs.items()}                      # E_j(x) = sum_p q_j(p) G(x, p)
    mh = w[h_pos] * G[np.arange(kc), pdec] + sum(w[j] * E[j] for j in qs)
    C = float(cav @ mh)
    A = cav @ G                                                 # A(p) = sum_x cav(x) G(x, p)
    mw = {}
    for j in qs:
        v = np.maximum(w[j] * A + C - w[j] * float(cav @ E[j]), 0.0)
        mw[j] = v / v.sum()
    return mh / mh.sum(), mw


@pytest.mark.parametrize("seed", range(6))
def test_update_factor_sends_the_mixture_messages(seed: int) -> None:
    """One kernel factor on a 3x3 grid (host in the middle, radius-1 window), a cluster of two
    variables (the child's and the parent's), random table and beliefs, flat messages: the
    messages stored by update_factor equal the definition's to 1e-12."""
    rng = np.random.default_rng(seed)
    cards = [3, int(rng.integers(2, 5))]            # cluster variables: child X, parent P
    ccard = np.array(cards, dtype=np.int64)
    cdec = _decoder(cards)
    kc, kp, W = cdec.shape[1], cards[1], 9
    n_cells, host, p = 9, 4, 1
    win_idx = np.arange(n_cells, dtype=np.int64)[None, None, :].repeat(n_cells, axis=1)  # (1, cells, W)
    win_w = np.broadcast_to(rng.dirichlet(np.ones(W)), (1, n_cells, W)).copy()
    G = np.zeros((1, kc, kp))
    G[0] = rng.random((kc, kp)) + 0.05
    bel = rng.dirichlet(np.ones(kc), size=n_cells)
    mh = np.full((1, kc), 1.0 / kc)
    mw = np.full((1, W, kp), 1.0 / kp)
    fh = np.array([host]); fk = np.array([0]); fp = np.array([p]); fkp = np.array([kp])
    logloc = np.zeros((n_cells, kc)); head = -np.ones(n_cells, dtype=np.int64)
    enext = -np.ones(1, dtype=np.int64); ef = np.zeros(1, dtype=np.int64); eslot = np.zeros(1, dtype=np.int64)
    cav, full, newh = np.zeros(kc), np.zeros(kc), np.zeros(kc)
    q = np.zeros(max(kc, kp)); E = np.zeros((W, max(kc, kp))); neww = np.zeros((W, max(kc, kp)))
    changes = np.zeros(W + 1)
    # the definition, against the same cavities (flat messages: the cavity is the belief)
    cav_h = bel[host] / mh[0]
    cav_h /= cav_h.sum()
    qs = {}
    for j in range(W):
        if j == host:
            continue
        qj = np.zeros(kp)
        np.add.at(qj, cdec[p], bel[j])
        qj /= mw[0, j]
        qs[j] = qj / qj.sum()
    want_h, want_w = _numpy_messages(cav_h, qs, G[0], win_w[0, host], host, cdec[p])
    status = CK.update_factor(0, 0.0, fh, fk, fp, fkp, G, mh, mw, win_idx, win_w, logloc, head, enext, ef, eslot,
                              cdec, ccard, bel, cav, full, q, E, newh, neww, changes)
    assert status == CK.OK
    np.testing.assert_allclose(mh[0], want_h, rtol=0, atol=1e-12)
    for j, v in want_w.items():
        np.testing.assert_allclose(mw[0, j, :kp], v, rtol=0, atol=1e-12)


def _numpy_fold(lam: np.ndarray, L: np.ndarray, psi: np.ndarray, g: np.ndarray) -> int:
    """The instance fold as ``ClusterBelief._fold`` wrote it in numpy before it was compiled."""
    if np.all(L == L.flat[0]):
        return CK.FLAT
    top = float(L.max())
    with np.errstate(divide="ignore"):
        lam += np.log(L / top)
    if not np.any(np.isfinite(lam)):
        return CK.IMPOSSIBLE
    lam -= float(lam[np.isfinite(lam)].max())
    out = np.zeros(psi.shape[:2])
    CK.instance_table(psi, lam, out)
    g[:, : psi.shape[1]] = out / out.max()
    return CK.OK


@pytest.mark.parametrize("ki,kc,kp", [(3, 3, 3), (9, 3, 1), (4, 9, 3), (2, 1, 2)])
def test_compiled_instance_fold_equals_the_numpy_fold_bit_for_bit(ki: int, kc: int, kp: int) -> None:
    """``fold_instance`` (one compiled call per instance reading) against the numpy steps it
    replaced: the same status, log-lambda row and link table, bit for bit, over a run of soft,
    hard, zero-holding, flat and finally impossible readings."""
    rng = np.random.default_rng(ki * 100 + kc * 10 + kp)
    psi = rng.random((kc, kp, ki)) ** 2
    lam_a, lam_b = np.zeros(ki), np.zeros(ki)
    g_a, g_b = np.full((kc, kp + 1), 7.0), np.full((kc, kp + 1), 7.0)
    readings = [rng.random(ki) ** 3 for _ in range(6)]
    readings.insert(2, np.full(ki, 0.3))                           # flat: nothing happens
    hard = np.zeros(ki)
    hard[ki - 1] = 1.0
    readings.insert(4, np.where(np.arange(ki) == 0, 0.0, readings[0]))  # rules state 0 out
    readings.append(hard)
    seen = []
    for L in readings:
        a = CK.fold_instance(lam_a, L, psi, g_a)
        b = _numpy_fold(lam_b, L, psi, g_b)
        seen.append(a)
        assert a == b
        assert lam_a.tobytes() == lam_b.tobytes()
        assert g_a.tobytes() == g_b.tobytes()
    assert seen.count(CK.FLAT) == 1 and CK.OK in seen
    if ki > 1:  # state ki-1 only, after state 0 was ruled out: still possible; then rule it out too
        last = np.zeros(ki)
        last[0] = 1.0
        assert CK.fold_instance(lam_a, last, psi, g_a) == CK.IMPOSSIBLE
        assert _numpy_fold(lam_b, last, psi, g_b) == CK.IMPOSSIBLE
        assert np.all(np.isneginf(lam_a)) and np.all(np.isneginf(lam_b))
