"""Compiled message rules of the online engine (numba, ``cache=True``; compiled on first use).

Why one module over 400 lines: its functions are one family of ``inline="always"`` helpers
and the sweeps and updates built from them, all on the same three named tuples of arrays; a helper
inlined from another module would tie two cache keys together for no seam in the code, and
a non-inlined call pays a reference count up and down per array argument.

Every function works on plain arrays so that planners can call them from their own compiled
loops.  The arrays travel in three named tuples (:mod:`knowledge.inference.tree_arrays`), read
by field name: the belief's state ``S`` (:class:`StateArrays`: copy_type, copy_cell, lam, msg,
gst, ev, zc, marg, ent), the plan's arrays ``P`` (:class:`PlanArrays`: prior, type_first,
type_size, type_kernel, node_parent, node_card, node_cpt, chan_node, chan_card, chan_cpt,
win_idx, win_w) and scratch ``W`` (:class:`ScratchArrays`: buf, cav, mu, expect, norm, saved,
g, states, liks).  The functions called from Python (``update_one``, ``update_batch``,
``update_node_batch``, ``sweep``, ``sweep_local``, ``sample_one``, ``sample_update_batch``) take
the three as plain tuples in the fields' order (``tuple(S)``) and name them on entry: numba
types a named tuple passed from Python about 12 microseconds slower per call (its dispatcher
has a fast path for plain tuples only), which the single updates would feel.  Shapes (see
:class:`~knowledge.inference.plan.OnlinePlan` and :class:`~knowledge.inference.belief.Belief`):

- ``ev[i, l]``, ``zc[i, l]``: the target's evidence in cell i, as the product of the
  non-zero factors (normalised to a maximum of 1) and the count of zero factors, so that a
  factor can be divided out exactly even when it holds zeros, and nothing underflows.
- ``marg[i, l]``: the target's marginal in cell i, ``prior * ev * [zc == 0]`` normalised.
- ``lam[c, n, x]``: the evidence a unit copy c holds on its node n (readings multiplied in).
- ``msg[c, j, l]``: the message copy c sends to the j-th cell of its window.
- ``g[c, l]``: the copy's likelihood of its own evidence given the target, P(e_c | L = l).
"""

from __future__ import annotations

import numpy as np
from .._jit import njit
from .tree_arrays import PlanArrays, ScratchArrays, StateArrays

__all__ = [
    "OK", "IMPOSSIBLE", "entropy_bits", "unit_likelihood", "adf_message", "update_copy",
    "update_one", "update_core", "update_batch", "update_node_batch", "sample_one", "sample_update_batch", "sweep",
    "marginals_from_evidence", "sample_copy", "refresh_entropy",
]

OK = 0
IMPOSSIBLE = 1

_LOG2E = 1.4426950408889634
#: what a product of non-zero likelihoods that underflowed is kept at (relative to the largest,
#: which is 1): a run of small but consistent readings never turns into a false "impossible"
_FLOOR = 1e-300


@njit(cache=True)
def entropy_bits(p: np.ndarray) -> float:
    """H(p) = -sum_l p_l log2 p_l (terms with p_l = 0 are 0)."""
    h = 0.0
    for l in range(p.shape[0]):
        if p[l] > 0.0:
            h -= p[l] * np.log(p[l])
    return h * _LOG2E


@njit(cache=True, inline="always")
def unit_likelihood(t: int, lam_c: np.ndarray, type_first: np.ndarray, type_size: np.ndarray, node_parent: np.ndarray,
                    node_card: np.ndarray, node_cpt: np.ndarray, K: int, buf: np.ndarray, g: np.ndarray) -> float:
    """Upward pass through unit copy ``lam_c`` of type ``t``: g(l) = P(evidence of the unit | L = l).

    lambda_n(x) = lam_n(x) * prod_{children m} sum_{x'} P(x' | x) lambda_m(x')   (leaves first)
    g(l)        = sum_x P(root = x | L = l) lambda_root(x)

    ``buf`` (nmax, kmax) receives lambda_n of every node.  g is scaled to a maximum of 1;
    the scale is returned (0 means the unit's evidence is impossible).
    """
    f = type_first[t]
    n = type_size[t]
    for i in range(n):
        for x in range(node_card[f + i]):
            buf[i, x] = lam_c[i, x]
    for i in range(n - 1, 0, -1):
        gi = f + i
        p = node_parent[gi] - f
        kc = node_card[gi]
        for y in range(node_card[f + p]):
            s = 0.0
            for x in range(kc):
                s += node_cpt[gi, y, x] * buf[i, x]
            buf[p, y] *= s
    kc = node_card[f]
    m = 0.0
    for y in range(K):
        s = 0.0
        for x in range(kc):
            s += node_cpt[f, y, x] * buf[0, x]
        g[y] = s
        if s > m:
            m = s
    if m > 0.0:
        for y in range(K):
            g[y] /= m
    return m


@njit(cache=True, inline="always")
def _cavity(i: int, c: int, j: int, msg: np.ndarray, ev: np.ndarray, zc: np.ndarray, prior: np.ndarray,
            out: np.ndarray, row: int) -> float:
    """Cavity belief of the target in cell i with message ``msg[c, j]`` divided out, into
    ``out[row, :K]`` (normalised), and the cavity evidence ev / msg into ``out[row, K:2K]``
    (``out`` has room for both); returns the normaliser."""
    tot = 0.0
    K = prior.shape[0]
    for l in range(K):
        old = msg[c, j, l]
        if old == 0.0:
            e = ev[i, l]
            v = prior[l] * e if zc[i, l] == 1 else 0.0
        else:
            e = ev[i, l] / old
            v = prior[l] * e if zc[i, l] == 0 else 0.0
        out[row, K + l] = e
        out[row, l] = v
        tot += v
    if tot > 0.0:
        inv = 1.0 / tot
        for l in range(K):
            out[row, l] *= inv
    return tot


@njit(cache=True, inline="always")
def _window_cavities(c: int, cell: int, kern: int, win_idx: np.ndarray, msg: np.ndarray, ev: np.ndarray,
                     zc: np.ndarray, prior: np.ndarray, cav: np.ndarray) -> int:
    """The cavity of every cell of copy c's window into ``cav`` (see :func:`_cavity`); returns
    the window size, or -1 if a cavity is impossible."""
    nw = 0
    for j in range(win_idx.shape[2]):
        i = win_idx[kern, cell, j]
        if i < 0:
            break
        if _cavity(i, c, j, msg, ev, zc, prior, cav, j) <= 0.0:
            return -1
        nw += 1
    return nw


@njit(cache=True, inline="always")
def _mixture_messages(c: int, g: np.ndarray, cell: int, kern: int, nw: int, win_w: np.ndarray,
                      msg: np.ndarray, damping: float, cav: np.ndarray, mu: np.ndarray, expect: np.ndarray,
                      norm: np.ndarray) -> int:
    """Messages of copy c's mixture factor to its window, given the cavities in ``cav``:

        E_k = sum_l b_k^cav(l) g(l),   mu_j(l) = w_j g(l) + sum_{k != j} w_k E_k

    each mu_j scaled to a maximum of 1, then damped.  Fills ``mu`` and ``norm[j] = sum_l
    cav_j(l) mu_j(l)``; returns ``nw``, or -1 if the result is impossible."""
    K = mu.shape[1]
    for j in range(nw):
        e = 0.0
        for l in range(K):
            e += cav[j, l] * g[l]
        expect[j] = e
    total = 0.0
    for j in range(nw):
        total += win_w[kern, cell, j] * expect[j]
    for j in range(nw):
        w = win_w[kern, cell, j]
        # sum_{k != j} w_k E_k; never negative: every term is, and rounding is monotone
        rest = total - w * expect[j]
        m = 0.0
        for l in range(K):
            v = w * g[l] + rest
            mu[j, l] = v
            if v > m:
                m = v
        if m <= 0.0:
            return -1
        inv = 1.0 / m
        s = 0.0
        if damping > 0.0:
            for l in range(K):
                v = (1.0 - damping) * mu[j, l] * inv + damping * msg[c, j, l]
                mu[j, l] = v
                s += cav[j, l] * v
        else:
            for l in range(K):
                v = mu[j, l] * inv
                mu[j, l] = v
                s += cav[j, l] * v
        if s <= 0.0:
            return -1
        norm[j] = s
    return nw


@njit(cache=True, inline="always")
def adf_message(c: int, g: np.ndarray, cell: int, kern: int, win_idx: np.ndarray, win_w: np.ndarray,
                msg: np.ndarray, ev: np.ndarray, zc: np.ndarray, prior: np.ndarray, damping: float, cav: np.ndarray,
                mu: np.ndarray, expect: np.ndarray, norm: np.ndarray) -> int:
    """New messages of copy c's mixture factor to each cell of its window (not yet applied),
    computed against the cavities b_k (the current belief with this factor's previous message
    divided out) (docs/model.md section 8.3; :func:`_mixture_messages`).  Fills ``cav``, ``mu`` and
    ``norm``; returns the window size, or -1 if the result is impossible.
    """
    nw = _window_cavities(c, cell, kern, win_idx, msg, ev, zc, prior, cav)
    if nw < 0:
        return -1
    return _mixture_messages(c, g, cell, kern, nw, win_w, msg, damping, cav, mu, expect, norm)


@njit(cache=True, inline="always")
def _entropy_row(marg: np.ndarray, i: int) -> float:
    h = 0.0
    for l in range(marg.shape[1]):
        p = marg[i, l]
        if p > 0.0:
            h -= p * np.log(p)
    return h * _LOG2E


@njit(cache=True, inline="always")
def _apply(c: int, cell: int, kern: int, nw: int, win_idx: np.ndarray, msg: np.ndarray, ev: np.ndarray,
           zc: np.ndarray, mu: np.ndarray, cav: np.ndarray, norm: np.ndarray, marg: np.ndarray, ent: np.ndarray,
           track: bool) -> float:
    """Replace copy c's messages by ``mu`` in its window; return the entropy change.

    The new marginal of cell i is its cavity times the new message, cav_j * mu_j / norm_j
    (``norm`` from :func:`adf_message`).  ``ent[i]`` caches the entropy of cell i's
    marginal; it is refreshed (and the change returned) only when ``track``.
    """
    K = mu.shape[1]
    dh = 0.0
    for j in range(nw):
        i = win_idx[kern, cell, j]
        m = 0.0
        inv = 1.0 / norm[j]
        h = 0.0
        for l in range(K):
            old = msg[c, j, l]
            new = mu[j, l]
            e = cav[j, K + l]  # ev / old, from the cavity
            if old == 0.0:
                zc[i, l] -= 1
            if new == 0.0:
                zc[i, l] += 1
            else:
                e *= new
            ev[i, l] = e
            msg[c, j, l] = new
            if zc[i, l] == 0 and e > m:
                m = e
            pl = cav[j, l] * new * inv
            marg[i, l] = pl
            if track and pl > 0.0:
                h -= pl * np.log(pl)
        if m > 0.0:
            inv = 1.0 / m
            for l in range(K):
                ev[i, l] *= inv
        if track:
            h *= _LOG2E
            dh += h - ent[i]
            ent[i] = h
    return dh


@njit(cache=True, inline="always")
def update_copy(c: int, chans: np.ndarray, liks: np.ndarray, node_local: np.ndarray, node_liks: np.ndarray,
                S: StateArrays, P: PlanArrays, W: ScratchArrays,
                track: bool) -> tuple[int, float]:
    """Fold readings into unit copy c and update the targets in its window.

    ``S``, ``P``, ``W``: the belief's state, the plan's arrays and scratch (module docstring).
    ``chans[r]`` / ``liks[r, v]``: channel and likelihood of each reading (one-hot for a hard
    reading); each multiplies sum_v P(v | x) lik(v) into lam of the node it reads.
    ``node_local[r]`` / ``node_liks[r, x]``: likelihoods on unit nodes themselves.
    Returns (status, entropy change of the targets in bits; 0 unless ``track``).  On IMPOSSIBLE
    nothing changes.  Without ``track`` the cached entropies of the window go stale: call
    :func:`refresh_entropy` before reading them.
    """
    copy_type, copy_cell, lam, msg = S.copy_type, S.copy_cell, S.lam, S.msg
    gst, ev, zc, marg = S.gst, S.ev, S.zc, S.marg
    ent = S.ent
    prior, type_first, type_size, type_kernel = P.prior, P.type_first, P.type_size, P.type_kernel
    node_parent, node_card, node_cpt, chan_node = P.node_parent, P.node_card, P.node_cpt, P.chan_node
    chan_card, chan_cpt, win_idx, win_w = P.chan_card, P.chan_cpt, P.win_idx, P.win_w
    buf, cav, mu, expect = W.buf, W.cav, W.mu, W.expect
    norm, saved, g = W.norm, W.saved, W.g
    t = copy_type[c]
    f = type_first[t]
    n = type_size[t]
    K = prior.shape[0]
    for i in range(n):
        for x in range(lam.shape[2]):
            saved[i, x] = lam[c, i, x]
    ok = True
    informative = node_local.shape[0] > 0
    for r in range(chans.shape[0]):  # written out: as a helper call it cost 12% here
        ch = chans[r]
        node = chan_node[ch] - f
        m = 0.0
        first = 0.0
        for x in range(node_card[f + node]):
            s = 0.0
            for v in range(chan_card[ch]):
                s += chan_cpt[ch, x, v] * liks[r, v]
            if x == 0:
                first = s
            elif s != first:
                informative = True
            old = lam[c, node, x]
            lam[c, node, x] *= s
            if lam[c, node, x] == 0.0 and old > 0.0 and s > 0.0:
                lam[c, node, x] = _FLOOR  # an underflow, not an impossibility (docs/engine.md, Numerics)
            if lam[c, node, x] > m:
                m = lam[c, node, x]
        if m <= 0.0:
            ok = False
            break
        inv = 1.0 / m
        for x in range(node_card[f + node]):
            lam[c, node, x] *= inv
    if ok:
        # the fold above again, for likelihoods on the unit's nodes themselves, written out like
        # it (as a helper call the fold cost 12%); keep the underflow floor and rescaling in step
        for r in range(node_local.shape[0]):
            node = node_local[r]
            m = 0.0
            for x in range(node_card[f + node]):
                old = lam[c, node, x]
                lam[c, node, x] *= node_liks[r, x]
                if lam[c, node, x] == 0.0 and old > 0.0 and node_liks[r, x] > 0.0:
                    lam[c, node, x] = _FLOOR
                if lam[c, node, x] > m:
                    m = lam[c, node, x]
            if m <= 0.0:
                ok = False
                break
            inv = 1.0 / m
            for x in range(node_card[f + node]):
                lam[c, node, x] *= inv
    if ok and not informative:  # flat readings: lam is unchanged after its rescaling, nothing to send
        for i in range(n):
            for x in range(lam.shape[2]):
                lam[c, i, x] = saved[i, x]
        return OK, 0.0
    nw = -1
    if ok and unit_likelihood(t, lam[c], type_first, type_size, node_parent, node_card, node_cpt, K,
                              buf, g) > 0.0:
        nw = adf_message(c, g, copy_cell[c], type_kernel[t], win_idx, win_w, msg, ev, zc, prior, 0.0,
                         cav, mu, expect, norm)
    if nw < 0:
        for i in range(n):
            for x in range(lam.shape[2]):
                lam[c, i, x] = saved[i, x]
        return IMPOSSIBLE, 0.0
    for l in range(K):
        gst[c, l] = g[l]
    dh = _apply(c, copy_cell[c], type_kernel[t], nw, win_idx, msg, ev, zc, mu, cav, norm, marg, ent, track)
    return OK, dh


@njit(cache=True)
def update_one(c: int, chans: np.ndarray, liks: np.ndarray, node_local: np.ndarray, node_liks: np.ndarray,
               state: tuple[np.ndarray, ...], plan: tuple[np.ndarray, ...], scratch: tuple[np.ndarray, ...],
               track: bool) -> tuple[int, float]:
    """:func:`update_copy` as a compiled function of its own (for callers outside compiled code)."""
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch)  # named (tree_arrays)
    return update_copy(c, chans, liks, node_local, node_liks, S, P, W, track)


@njit(cache=True)
def update_batch(copies: np.ndarray, chans: np.ndarray, liks: np.ndarray, state: tuple[np.ndarray, ...],
                 plan: tuple[np.ndarray, ...], scratch: tuple[np.ndarray, ...], track: bool) -> tuple[int, float]:
    """Fold ``liks[r]`` (one reading per channel in ``chans``) into copy ``copies[r]`` for each r,
    in order.  Returns (number folded in, total entropy change); stops at the first impossible one.

    With ``track`` the entropy of each cell the batch touched is refreshed once, at the end.
    """
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch)  # named (tree_arrays)
    none = np.zeros(0, dtype=np.int64)
    none_l = np.zeros((0, liks.shape[2]))
    marg, ent = S.marg, S.ent
    dirty = np.zeros(marg.shape[0], dtype=np.bool_)
    done = copies.shape[0]
    # the batch loop of update_node_batch and sample_update_batch too, around a different
    # update_copy call in each (alike in shape); keep the stop and the refresh in step
    for r in range(copies.shape[0]):
        c = copies[r]
        status, _ = update_copy(c, chans, liks[r], none, none_l, S, P, W, False)
        if status != OK:
            done = r
            break
        _mark_window(c, S.copy_type, S.copy_cell, P.type_kernel, P.win_idx, dirty)
    return done, (_refresh_dirty(dirty, marg, ent) if track else 0.0)


@njit(cache=True, inline="always")
def _mark_window(c: int, copy_type: np.ndarray, copy_cell: np.ndarray, type_kernel: np.ndarray, win_idx: np.ndarray,
                 dirty: np.ndarray) -> None:
    # the window walk of geoplan.planners._rollout._save, which also saves each row on its
    # first touch: alike in shape, kept apart (this one only marks)
    kern = type_kernel[copy_type[c]]
    cell = copy_cell[c]
    for j in range(win_idx.shape[2]):
        i = win_idx[kern, cell, j]
        if i < 0:
            break
        dirty[i] = True


@njit(cache=True)
def _refresh_dirty(dirty: np.ndarray, marg: np.ndarray, ent: np.ndarray) -> float:
    """Recompute the cached entropy of the marked cells; return the total change."""
    dh = 0.0
    for i in range(dirty.shape[0]):
        if dirty[i]:
            h = _entropy_row(marg, i)
            dh += h - ent[i]
            ent[i] = h
    return dh


@njit(cache=True)
def update_node_batch(copies: np.ndarray, node: int, liks: np.ndarray, state: tuple[np.ndarray, ...],
                      plan: tuple[np.ndarray, ...], scratch: tuple[np.ndarray, ...], track: bool) -> tuple[int, float]:
    """Like :func:`update_batch` for likelihoods on unit node ``node`` (e.g. bare readings)."""
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch)  # named (tree_arrays)
    none = np.zeros(0, dtype=np.int64)
    none_l = np.zeros((0, liks.shape[1]))
    nodes = np.full(1, node, dtype=np.int64)
    marg, ent = S.marg, S.ent
    dirty = np.zeros(marg.shape[0], dtype=np.bool_)
    done = copies.shape[0]
    # update_batch's loop (see there) for node likelihoods
    for r in range(copies.shape[0]):
        c = copies[r]
        status, _ = update_copy(c, none, none_l, nodes, liks[r:r + 1], S, P, W, False)
        if status != OK:
            done = r
            break
        _mark_window(c, S.copy_type, S.copy_cell, P.type_kernel, P.win_idx, dirty)
    return done, (_refresh_dirty(dirty, marg, ent) if track else 0.0)


@njit(cache=True)
def update_core(i: int, lik: np.ndarray, old: np.ndarray, ev: np.ndarray, zc: np.ndarray, marg: np.ndarray,
                ent: np.ndarray, prior: np.ndarray, tmp: np.ndarray) -> tuple[int, float]:
    """Multiply the factor ``lik`` into the target of cell i, dividing ``old`` out first
    (pass ones for a new factor).  Returns (status, entropy change)."""
    K = prior.shape[0]
    tot = 0.0
    for l in range(K):
        z = zc[i, l] - (1 if old[l] == 0.0 else 0) + (1 if lik[l] == 0.0 else 0)
        e = ev[i, l]
        if old[l] != 0.0:
            e /= old[l]
        if lik[l] != 0.0:
            e *= lik[l]
        tmp[l] = e
        if z == 0:
            tot += prior[l] * e
    if not tot > 0.0:
        return IMPOSSIBLE, 0.0
    m = 0.0
    for l in range(K):
        zc[i, l] += (1 if lik[l] == 0.0 else 0) - (1 if old[l] == 0.0 else 0)
        ev[i, l] = tmp[l]
        if zc[i, l] == 0 and tmp[l] > m:
            m = tmp[l]
    for l in range(K):
        ev[i, l] /= m
    tot = 0.0
    for l in range(K):
        v = prior[l] * ev[i, l] if zc[i, l] == 0 else 0.0
        marg[i, l] = v
        tot += v
    inv = 1.0 / tot
    for l in range(K):
        marg[i, l] *= inv
    h = _entropy_row(marg, i)
    dh = h - ent[i]
    ent[i] = h
    return OK, dh


@njit(cache=True)
def sweep(n_copies: int, damping: float, state: tuple[np.ndarray, ...], plan: tuple[np.ndarray, ...],
          scratch: tuple[np.ndarray, ...]) -> tuple[int, float]:
    """One loopy-BP sweep: every copy re-sends its mixture messages against the current
    cavities (damped), in copy order.  Returns (status, largest message change).

    The messages ``msg`` and the evidence ``ev``/``zc`` are those of :func:`adf_message` then
    :func:`_apply` copy after copy (the same operations in the same order, so the same bits),
    but the targets' marginals and entropies are *not* kept up to date: nothing in a sweep
    reads them, and refreshing them cost a third of each copy's update.  Call
    :func:`marginals_from_evidence` after the last sweep (``Belief.refine`` does).  Written out
    (cavities, expectations, messages and their application in two passes over the window
    rather than the helpers' four), which halves a sweep on the Mars pack (bench_belief.py).
    On IMPOSSIBLE the copies before this one (and the cells of this one's window already
    done) keep their new messages; ``ev`` always matches ``msg``.
    """
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch)  # named (tree_arrays)
    copy_type, copy_cell, msg, gst = S.copy_type, S.copy_cell, S.msg, S.gst
    ev, zc = S.ev, S.zc
    prior, type_kernel, win_idx, win_w = P.prior, P.type_kernel, P.win_idx, P.win_w
    cav, mu, expect = W.cav, W.mu, W.expect
    K = prior.shape[0]
    width = win_idx.shape[2]
    change = 0.0
    for c in range(n_copies):
        kern = type_kernel[copy_type[c]]
        cell = copy_cell[c]
        g = gst[c]
        # pass 1: the cavity of each window cell and g's expectation under it.  Restated from
        # _cavity, _mixture_messages and _apply on purpose: built from those helpers a sweep
        # took twice as long (docstring); tests/test_engine_sweep.py holds the two to the same bits
        nw = 0
        total = 0.0
        for j in range(width):
            i = win_idx[kern, cell, j]
            if i < 0:
                break
            tot = 0.0
            for l in range(K):
                old = msg[c, j, l]
                if old == 0.0:
                    e = ev[i, l]
                    v = prior[l] * e if zc[i, l] == 1 else 0.0
                else:
                    e = ev[i, l] / old
                    v = prior[l] * e if zc[i, l] == 0 else 0.0
                cav[j, K + l] = e
                cav[j, l] = v
                tot += v
            if not tot > 0.0:
                return IMPOSSIBLE, change
            inv = 1.0 / tot
            x = 0.0
            for l in range(K):
                v = cav[j, l] * inv
                cav[j, l] = v
                x += v * g[l]
            expect[j] = x
            nw += 1
        for j in range(nw):
            total += win_w[kern, cell, j] * expect[j]
        # pass 2: each cell's new message (as _mixture_messages), checked, then applied (as _apply)
        for j in range(nw):
            w = win_w[kern, cell, j]
            rest = total - w * expect[j]
            m = 0.0
            for l in range(K):
                v = w * g[l] + rest
                if v > m:
                    m = v
            if m <= 0.0:
                return IMPOSSIBLE, change
            inv = 1.0 / m
            x = 0.0
            for l in range(K):
                if damping > 0.0:
                    v = (1.0 - damping) * (w * g[l] + rest) * inv + damping * msg[c, j, l]
                else:
                    v = (w * g[l] + rest) * inv
                mu[j, l] = v
                x += cav[j, l] * v
            if x <= 0.0:
                return IMPOSSIBLE, change
            i = win_idx[kern, cell, j]
            m = 0.0
            for l in range(K):
                old = msg[c, j, l]
                new = mu[j, l]
                d = abs(new - old)
                if d > change:
                    change = d
                e = cav[j, K + l]
                if old == 0.0:
                    zc[i, l] -= 1
                if new == 0.0:
                    zc[i, l] += 1
                else:
                    e *= new
                ev[i, l] = e
                msg[c, j, l] = new
                if zc[i, l] == 0 and e > m:
                    m = e
            if m > 0.0:
                inv = 1.0 / m
                for l in range(K):
                    ev[i, l] *= inv
    return OK, change


@njit(cache=True)
def marginals_from_evidence(ev: np.ndarray, zc: np.ndarray, prior: np.ndarray, marg: np.ndarray,
                            ent: np.ndarray) -> int:
    """Every cell's marginal ``prior * ev * [zc == 0]`` (normalised) and its entropy, after
    :func:`sweep`.  Returns the number of cells whose evidence is impossible (their rows are
    left as they were)."""
    K = prior.shape[0]
    bad = 0
    for i in range(ev.shape[0]):
        tot = 0.0
        for l in range(K):
            if zc[i, l] == 0:
                tot += prior[l] * ev[i, l]
        if not tot > 0.0:
            bad += 1
            continue
        inv = 1.0 / tot
        for l in range(K):
            marg[i, l] = prior[l] * ev[i, l] * inv if zc[i, l] == 0 else 0.0
        ent[i] = _entropy_row(marg, i)
    return bad


@njit(cache=True)
def refresh_entropy(marg: np.ndarray, ent: np.ndarray) -> float:
    """Recompute the cached entropy of every cell; return their sum (bits)."""
    tot = 0.0
    for i in range(marg.shape[0]):
        ent[i] = _entropy_row(marg, i)
        tot += ent[i]
    return tot


@njit(cache=True, inline="always")
def _draw(p: np.ndarray, n: int, rng: np.random.Generator) -> int:
    """A state drawn from the unnormalised weights p[:n]."""
    # geoplan.planners._rollout_cluster._draw is the general engine's copy: a shared helper would
    # cross the engines' modules.  Keep the draw and its rounding rule in step.
    tot = 0.0
    for x in range(n):
        tot += p[x]
    u = rng.random() * tot
    acc = 0.0
    for x in range(n):
        acc += p[x]
        if u < acc:
            return x
    for x in range(n - 1, -1, -1):  # rounding at the top end
        if p[x] > 0.0:
            return x
    return n - 1


@njit(cache=True, inline="always")
def sample_copy(c: int, chans: np.ndarray, out: np.ndarray, rng: np.random.Generator, S: StateArrays,
                P: PlanArrays, W: ScratchArrays) -> int:
    """Draw one reading of each channel in ``chans`` of copy c from the belief's predictive.

    The unit's root is drawn from
        P(x) ∝ [sum_j w_j sum_l b_j^cav(l) P(x | l)] lambda_root(x),
    each further node from P(x_n | x_parent) lambda_n(x_n), each reading from P(v | x_node).
    ``out[r]`` receives the reading of ``chans[r]``.  Returns the state of the root.  The
    belief does not change.
    """
    copy_type, copy_cell, lam, msg = S.copy_type, S.copy_cell, S.lam, S.msg
    ev, zc = S.ev, S.zc
    prior, type_first, type_size, type_kernel = P.prior, P.type_first, P.type_size, P.type_kernel
    node_parent, node_card, node_cpt, chan_node = P.node_parent, P.node_card, P.node_cpt, P.chan_node
    chan_card, chan_cpt, win_idx, win_w = P.chan_card, P.chan_cpt, P.win_idx, P.win_w
    buf, cav, g, states = W.buf, W.cav, W.g, W.states
    liks = W.liks
    t = copy_type[c]
    f = type_first[t]
    n = type_size[t]
    K = prior.shape[0]
    kern = type_kernel[t]
    cell = copy_cell[c]
    nw = _window_cavities(c, cell, kern, win_idx, msg, ev, zc, prior, cav)
    # written out here and in sample_update_copy: a shared helper taking the tuples cost a
    # fifth of the rollouts' speed (bench_mcts.py)
    unit_likelihood(t, lam[c], type_first, type_size, node_parent, node_card, node_cpt, K, buf, g)
    for l in range(K):
        g[l] = 0.0
    for j in range(nw):
        w = win_w[kern, cell, j]
        for l in range(K):
            g[l] += w * cav[j, l]
    p = liks[0]  # scratch
    kc = node_card[f]
    for x in range(kc):
        s = 0.0
        for l in range(K):
            s += g[l] * node_cpt[f, l, x]
        p[x] = s * buf[0, x]
    states[0] = _draw(p, kc, rng)
    for i in range(1, n):
        gi = f + i
        y = states[node_parent[gi] - f]
        for x in range(node_card[gi]):
            p[x] = node_cpt[gi, y, x] * buf[i, x]
        states[i] = _draw(p, node_card[gi], rng)
    for r in range(chans.shape[0]):
        ch = chans[r]
        x = states[chan_node[ch] - f]
        out[r] = _draw(chan_cpt[ch, x], chan_card[ch], rng)
    root: int = states[0]  # (an element of an int64 array: Any to mypy)
    return root


@njit(cache=True, inline="always")
def sample_update_copy(c: int, chans: np.ndarray, out: np.ndarray, rng: np.random.Generator, S: StateArrays,
                       P: PlanArrays, W: ScratchArrays) -> int:
    """:func:`sample_copy` then :func:`update_copy` of the readings drawn, with the window's
    cavities computed once for both (the planners' rollouts).  Returns the status."""
    copy_type, copy_cell, lam, msg = S.copy_type, S.copy_cell, S.lam, S.msg
    gst, ev, zc, marg = S.gst, S.ev, S.zc, S.marg
    ent = S.ent
    prior, type_first, type_size, type_kernel = P.prior, P.type_first, P.type_size, P.type_kernel
    node_parent, node_card, node_cpt, chan_node = P.node_parent, P.node_card, P.node_cpt, P.chan_node
    chan_card, chan_cpt, win_idx, win_w = P.chan_card, P.chan_cpt, P.win_idx, P.win_w
    buf, cav, mu, expect = W.buf, W.cav, W.mu, W.expect
    norm, g, states, liks = W.norm, W.g, W.states, W.liks
    t = copy_type[c]
    f = type_first[t]
    n = type_size[t]
    K = prior.shape[0]
    kern = type_kernel[t]
    cell = copy_cell[c]
    nw = _window_cavities(c, cell, kern, win_idx, msg, ev, zc, prior, cav)
    if nw < 0:
        return IMPOSSIBLE
    # the draw, written out as in sample_copy (see there: a shared helper cost a fifth of the
    # rollouts' speed); keep the two in step
    unit_likelihood(t, lam[c], type_first, type_size, node_parent, node_card, node_cpt, K, buf, g)
    for l in range(K):
        g[l] = 0.0
    for j in range(nw):
        w = win_w[kern, cell, j]
        for l in range(K):
            g[l] += w * cav[j, l]
    p = liks[0]  # scratch until the readings are written
    kc = node_card[f]
    for x in range(kc):
        s = 0.0
        for l in range(K):
            s += g[l] * node_cpt[f, l, x]
        p[x] = s * buf[0, x]
    states[0] = _draw(p, kc, rng)
    for i in range(1, n):
        gi = f + i
        y = states[node_parent[gi] - f]
        for x in range(node_card[gi]):
            p[x] = node_cpt[gi, y, x] * buf[i, x]
        states[i] = _draw(p, node_card[gi], rng)
    for r in range(chans.shape[0]):
        ch = chans[r]
        x = states[chan_node[ch] - f]
        out[r] = _draw(chan_cpt[ch, x], chan_card[ch], rng)
    # a reading whose likelihood is the same for every state carries nothing: when every
    # reading of the copy is such, nothing is folded in or re-sent (old evidence is not re-counted)
    informative = False
    for r in range(chans.shape[0]):
        ch = chans[r]
        kx = node_card[f + chan_node[ch] - f]
        v = out[r]
        for x in range(1, kx):
            if chan_cpt[ch, x, v] != chan_cpt[ch, 0, v]:
                informative = True
                break
        if informative:
            break
    if not informative:
        return OK
    # fold them in: a reading drawn from this very belief is never impossible
    for r in range(chans.shape[0]):
        ch = chans[r]
        node = chan_node[ch] - f
        v = out[r]
        m = 0.0
        for x in range(node_card[f + node]):
            lam[c, node, x] *= chan_cpt[ch, x, v]
            if lam[c, node, x] > m:
                m = lam[c, node, x]
        inv = 1.0 / m
        for x in range(node_card[f + node]):
            lam[c, node, x] *= inv
    unit_likelihood(t, lam[c], type_first, type_size, node_parent, node_card, node_cpt, K, buf, g)
    _mixture_messages(c, g, cell, kern, nw, win_w, msg, 0.0, cav, mu, expect, norm)
    for l in range(K):
        gst[c, l] = g[l]
    _apply(c, cell, kern, nw, win_idx, msg, ev, zc, mu, cav, norm, marg, ent, False)
    return OK


@njit(cache=True)
def sample_one(c: int, chans: np.ndarray, out: np.ndarray, rng: np.random.Generator, state: tuple[np.ndarray, ...],
               plan: tuple[np.ndarray, ...], scratch: tuple[np.ndarray, ...]) -> int:
    """:func:`sample_copy` as a compiled function of its own (for callers outside compiled code)."""
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch)  # named (tree_arrays)
    return sample_copy(c, chans, out, rng, S, P, W)


@njit(cache=True)
def sample_update_batch(copies: np.ndarray, chans: np.ndarray, out: np.ndarray, rng: np.random.Generator,
                        state: tuple[np.ndarray, ...], plan: tuple[np.ndarray, ...], scratch: tuple[np.ndarray, ...],
                        track: bool) -> tuple[int, float]:
    """For each copy in turn: draw its readings of ``chans`` from the current belief
    (:func:`sample_copy`), then fold them in (:func:`update_copy`), so that each draw sees the
    readings before it (docs/model.md section 12).  ``out[r, k]`` receives the readings.
    Returns (number done, total entropy change)."""
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch)  # named (tree_arrays)
    none = np.zeros(0, dtype=np.int64)
    liks = W.liks
    none_l = np.zeros((0, liks.shape[1]))
    marg, ent = S.marg, S.ent
    dirty = np.zeros(marg.shape[0], dtype=np.bool_)
    done = copies.shape[0]
    # update_batch's loop (see there) with a draw before each update
    for r in range(copies.shape[0]):
        c = copies[r]
        sample_copy(c, chans, out[r], rng, S, P, W)
        for k in range(chans.shape[0]):
            for v in range(liks.shape[1]):
                liks[k, v] = 0.0
            liks[k, out[r, k]] = 1.0
        status, _ = update_copy(c, chans, liks[:chans.shape[0]], none, none_l, S, P, W, False)
        if status != OK:
            done = r
            break
        _mark_window(c, S.copy_type, S.copy_cell, P.type_kernel, P.win_idx, dirty)
    return done, (_refresh_dirty(dirty, marg, ent) if track else 0.0)


@njit(cache=True)
def index_copies(start: int, end: int, copy_type: np.ndarray, copy_cell: np.ndarray, type_kernel: np.ndarray,
                 win_idx: np.ndarray, cell_head: np.ndarray, cell_next: np.ndarray, cell_copy: np.ndarray,
                 n_e: int) -> int:
    """Append copies ``start..end-1`` to the per-cell lists of the copies whose window holds the
    cell (linked lists: ``cell_head[i]``, ``cell_next[e]``, ``cell_copy[e]``); returns the edge count."""
    for c in range(start, end):
        t = copy_type[c]
        kern = type_kernel[t]
        for j in range(win_idx.shape[2]):
            i = win_idx[kern, copy_cell[c], j]
            if i < 0:
                break
            # a linked-list push, alike in shape to the edges of _rollout_cluster._add_factor
            # (factors by cell there, copies by cell here)
            cell_copy[n_e] = c
            cell_next[n_e] = cell_head[i]
            cell_head[i] = n_e
            n_e += 1
    return n_e


@njit(cache=True)
def sweep_local(queue: np.ndarray, n_queue: int, inq: np.ndarray, cell_head: np.ndarray, cell_next: np.ndarray,
                cell_copy: np.ndarray, tol: float, max_updates: int, state: tuple[np.ndarray, ...],
                plan: tuple[np.ndarray, ...], scratch: tuple[np.ndarray, ...]) -> tuple[int, int, bool]:
    """Residual loopy BP: re-send the queued copies; when a copy's message to a cell moves by more
    than ``tol``, queue every other copy whose window holds that cell.  ``queue`` is a ring
    buffer of capacity ``len(inq)`` (one slot per copy).  Returns (status, updates, converged)."""
    S, P, W = StateArrays(*state), PlanArrays(*plan), ScratchArrays(*scratch)  # named (tree_arrays)
    copy_type, copy_cell, msg, gst = S.copy_type, S.copy_cell, S.msg, S.gst
    ev, zc, marg, ent = S.ev, S.zc, S.marg, S.ent
    prior, type_kernel, win_idx, win_w = P.prior, P.type_kernel, P.win_idx, P.win_w
    cav, mu, expect, norm = W.cav, W.mu, W.expect, W.norm
    cap = inq.shape[0]
    start = 0
    count = n_queue
    updates = 0
    K = prior.shape[0]
    while count > 0:
        if updates >= max_updates:  # drain as in cluster_kernels.propagate (see there)
            while count > 0:
                inq[queue[start]] = 0
                start = (start + 1) % cap
                count -= 1
            return OK, updates, False
        c = queue[start]
        start = (start + 1) % cap
        count -= 1
        inq[c] = 0
        t = copy_type[c]
        kern = type_kernel[t]
        cell = copy_cell[c]
        nw = adf_message(c, gst[c], cell, kern, win_idx, win_w, msg, ev, zc, prior, 0.0, cav, mu, expect, norm)
        if nw < 0:
            return IMPOSSIBLE, updates, False
        # which window cells move by more than tol
        for j in range(nw):
            d = 0.0
            for l in range(K):
                x = abs(mu[j, l] - msg[c, j, l])
                if x > d:
                    d = x
            expect[j] = d
        _apply(c, cell, kern, nw, win_idx, msg, ev, zc, mu, cav, norm, marg, ent, False)
        updates += 1
        for j in range(nw):
            if expect[j] <= tol:
                continue
            i = win_idx[kern, cell, j]
            # the same ring-buffer push stands in cluster_kernels.propagate (factors there, unit
            # copies here): a shared helper would cross the engines' modules
            e = cell_head[i]
            while e >= 0:
                o = cell_copy[e]
                if o != c and inq[o] == 0:
                    inq[o] = 1
                    queue[(start + count) % cap] = o
                    count += 1
                e = cell_next[e]
    return OK, updates, True
