"""Compiled message rules of the general (cluster) engine (numba, ``cache=True``).

Why one module over 400 lines: :func:`local_update` restates :func:`update_factor` and the
cavity helpers in one function body (a call per re-send cost about 40% of a rollout in
reference counts, see its docstring); the two must stay side by side, since they compute
the same messages (to rounding: local_update normalises by one division and Kc products,
which measured faster in rollouts and slower, about 5%, in the residual schedule's
update_factor, so each keeps its own).

Arrays (see :mod:`knowledge.inference.cluster_plan` and
:class:`~knowledge.inference.cluster.ClusterBelief`):

- clusters: ``bel[c, x]`` the normalised belief of cell cluster c over its joint state x,
  ``logloc[c, x]`` its local log factor (prior and local evidence), ``ent[c]`` the entropy
  of its targets' marginals in bits;
- factors: ``fh[f]`` host cell, ``fk[f]`` window, ``fp[f]`` cluster variable of the kernel
  parent (-1: no kernel), ``G[f, x, p]`` the table, ``mh[f, x]`` the message to the host,
  ``mw[f, j, p]`` the message to the j-th window cell (over the parent's states);
- edges (a linked list per cell, newest first): ``head[c]``, ``enext[e]``, ``ef[e]`` the
  factor, ``eslot[e]`` the window position (-1: the host).

The belief of a cell is its local factor times every incoming message:

    b_c(x) ∝ exp(logloc_c(x)) prod_{f: host c} mh_f(x) prod_{(f, j) -> c} mw_fj(p_f(x))

and a mixture factor's messages, computed against the cavities (docs/model.md section 3),

    E_j(x)    = sum_p q_j(p) G(x, p)                      q_j: cavity of window cell j on P
    mh(x)     = w_h G(x, p(x)) + sum_{j != h} w_j E_j(x)
    mw_j(p)   = w_j A(p) + C - w_j B_j,   A(p) = sum_x cav_h(x) G(x, p),
                C = sum_x cav_h(x) mh(x),  B_j = sum_x cav_h(x) E_j(x)

cost O(|N| Kc KP), never O(KP^|N|).  ``propagate`` runs a residual schedule: a factor is
re-sent when the belief of a cell it touches changed by more than ``tol``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from knowledge._jit import njit

if TYPE_CHECKING:
    from typing import TypeAlias

    #: the ``journal`` argument of :func:`local_update`: :class:`JournalArrays` as a plain tuple
    Journal: TypeAlias = tuple[bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                               np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]

__all__ = ["OK", "IMPOSSIBLE", "JournalArrays", "recompute", "propagate", "cluster_entropy", "local_update"]


class JournalArrays(NamedTuple):
    """The undo journal of a trial (the ``journal`` of :func:`local_update`), by field name.

    Callers pass it as a plain tuple in this order (numba types a named tuple passed from
    Python on a slow path, knowledge/inference/tree_arrays.py); the kernels name it on entry
    (``JournalArrays(*journal)``).  Rows are saved on their first change while ``on``.
    """

    #: whether rows are saved (off: the converged belief's own updates)
    on: bool
    #: (cells,) bool: the cell's rows are saved
    cells: np.ndarray
    #: (cells,) int64: the saved cells, in the order first saved (``jcount[0]`` of them)
    cell_ids: np.ndarray
    #: (cells, Kc): saved local evidence (log)
    log: np.ndarray
    #: (cells, Kc): saved beliefs
    bel: np.ndarray
    #: (cells,): saved entropies
    ent: np.ndarray
    #: (cells,) int64: saved heads of the cells' edge lists
    head: np.ndarray
    #: (factors,) bool: the factor's rows are saved (factors older than the journal)
    factors: np.ndarray
    #: (factors,) int64: the saved factors, in order (``jcount[1]`` of them)
    factor_ids: np.ndarray
    #: (factors, Kc): saved host messages
    mh: np.ndarray
    #: (factors, W, KP): saved window messages
    mw: np.ndarray
    #: (factors, Kc, KP): saved tables (instance factors only: a cell kernel factor's never changes)
    G: np.ndarray

OK = 0
IMPOSSIBLE = 1
#: fold_instance: the reading's likelihood is flat over the instance's states; nothing was done
FLAT = 2
_LOG2E = 1.4426950408889634
_TINY = 1e-280


@njit(cache=True, inline="always")
def _marginal_row(arr: np.ndarray, k: int, v: int, ccard: np.ndarray, out: np.ndarray) -> None:
    """``out[:ccard[v]]``: the marginal of cluster variable v in the joint row ``arr[k]``.

    Joint states are mixed-radix, the last variable fastest (cluster_plan._decoder), so the
    states x with cdec[v, x] == a are blocks of ``stride`` consecutive x.  Each sum runs over
    them in increasing x, as the scatter ``out[cdec[v, x]] += arr[k, x]`` does, so the sums
    are the same bit for bit; the running sum stays in a register instead of a store and a
    load per term (the scatter's chain through memory was the slowest loop of a re-send).
    """
    stride = 1
    for u in range(v + 1, ccard.shape[0]):
        stride *= ccard[u]
    card = ccard[v]
    block = stride * card
    for a in range(card):
        t = 0.0
        for hi in range(arr.shape[1] // block):
            base = hi * block + a * stride
            for lo in range(stride):
                t += arr[k, base + lo]
        out[a] = t


@njit(cache=True, inline="always")
def _marginal_vec(b: np.ndarray, v: int, ccard: np.ndarray, out: np.ndarray) -> None:
    """:func:`_marginal_row` of a 1-d joint belief ``b`` (as a one-row view)."""
    _marginal_row(b.reshape(1, b.shape[0]), 0, v, ccard, out)


@njit(cache=True)
def cluster_entropy(b: np.ndarray, tidx: np.ndarray, cdec: np.ndarray, ccard: np.ndarray, tmp: np.ndarray) -> float:
    """Sum over the targets of the entropy (bits) of their marginals in joint belief ``b``."""
    h = 0.0
    for t in range(tidx.shape[0]):
        v = tidx[t]
        k = ccard[v]
        _marginal_vec(b, v, ccard, tmp)
        for s in range(k):
            if tmp[s] > 0.0:
                h -= tmp[s] * np.log(tmp[s])
    return h * _LOG2E


@njit(cache=True)
def _product(c: int, skip_f: int, skip_s: int, logloc: np.ndarray, head: np.ndarray, enext: np.ndarray,
             ef: np.ndarray, eslot: np.ndarray, mh: np.ndarray, mw: np.ndarray, fp: np.ndarray, cdec: np.ndarray,
             out: np.ndarray) -> float:
    """out = exp(logloc_c - max) * every incoming message except (skip_f, skip_s); returns the sum."""
    kc = out.shape[0]
    m = -np.inf
    for x in range(kc):
        if logloc[c, x] > m:
            m = logloc[c, x]
    if m == -np.inf:
        for x in range(kc):
            out[x] = 0.0
        return 0.0
    for x in range(kc):
        out[x] = np.exp(logloc[c, x] - m)
    e = head[c]
    while e >= 0:
        f = ef[e]
        s = eslot[e]
        if not (f == skip_f and s == skip_s):
            if s < 0:
                for x in range(kc):
                    out[x] *= mh[f, x]
            else:
                p = fp[f]
                for x in range(kc):
                    out[x] *= mw[f, s, cdec[p, x]]
            # keep the running product away from underflow
            big = 0.0
            for x in range(kc):
                if out[x] > big:
                    big = out[x]
            if big > 0.0 and big < 1e-100:
                for x in range(kc):
                    out[x] /= big
        e = enext[e]
    tot = 0.0
    for x in range(kc):
        tot += out[x]
    return tot


@njit(cache=True)
def recompute(c: int, logloc: np.ndarray, head: np.ndarray, enext: np.ndarray, ef: np.ndarray, eslot: np.ndarray,
              mh: np.ndarray, mw: np.ndarray, fp: np.ndarray, cdec: np.ndarray, bel: np.ndarray, ent: np.ndarray,
              tidx: np.ndarray, ccard: np.ndarray, tmp: np.ndarray, out: np.ndarray) -> int:
    """Rebuild ``bel[c]`` from its local factor and messages; refresh ``ent[c]``."""
    tot = _product(c, -1, -2, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, out)
    if not (tot > 0.0) or not np.isfinite(tot):
        return IMPOSSIBLE
    for x in range(out.shape[0]):
        bel[c, x] = out[x] / tot
    ent[c] = cluster_entropy(bel[c], tidx, cdec, ccard, tmp)
    return OK


@njit(cache=True)
def _cavity_host(f: int, h: int, logloc: np.ndarray, head: np.ndarray, enext: np.ndarray, ef: np.ndarray,
                 eslot: np.ndarray, mh: np.ndarray, mw: np.ndarray, fp: np.ndarray, cdec: np.ndarray, bel: np.ndarray,
                 out: np.ndarray) -> None:
    """The host's belief without this factor's message (division where it is safe)."""
    kc = out.shape[0]
    safe = True
    for x in range(kc):
        if mh[f, x] < _TINY:
            safe = False
            break
    if safe:
        tot = 0.0
        for x in range(kc):
            out[x] = bel[h, x] / mh[f, x]
            tot += out[x]
    else:
        tot = _product(h, f, -1, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, out)
    if tot > 0.0:
        for x in range(kc):
            out[x] /= tot


@njit(cache=True)
def _cavity_parent(f: int, s: int, k: int, p: int, kp: int, logloc: np.ndarray, head: np.ndarray, enext: np.ndarray,
                   ef: np.ndarray, eslot: np.ndarray, mh: np.ndarray, mw: np.ndarray, fp: np.ndarray,
                   cdec: np.ndarray, ccard: np.ndarray, bel: np.ndarray, full: np.ndarray, q: np.ndarray) -> None:
    """q[:kp]: cavity of window cell k on the parent P (k's belief without message (f, s))."""
    kc = full.shape[0]
    for a in range(kp):
        q[a] = 0.0
    safe = True
    for a in range(kp):
        if mw[f, s, a] < _TINY:
            safe = False
    if safe:
        _marginal_row(bel, k, p, ccard, q)
        for a in range(kp):
            q[a] /= mw[f, s, a]
    else:
        _product(k, f, s, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, full)
        for x in range(kc):
            q[cdec[p, x]] += full[x]
    tot = 0.0
    for a in range(kp):
        tot += q[a]
    if tot > 0.0:
        for a in range(kp):
            q[a] /= tot


@njit(cache=True, inline="always")
def _window_sums(kid: int, h: int, kc: int, kp: int, f: int, win_idx: np.ndarray, win_w: np.ndarray,
                 E: np.ndarray, G: np.ndarray, q: np.ndarray, newh: np.ndarray) -> None:
    """Add the window cells' part of factor f's host message to ``newh``.

    The kernel factor's table mixes the window: P(child = x | window) = sum_j w_j G(x, a_j),
    so the host's message is w_h G(x, p(x)) + sum_j w_j E_j(x) with E_j(x) = sum_a q_j(a)
    G(x, a), q_j the cavity of window cell j on the parent (held in ``E[j, :kp]``).  The sum
    over j is taken first, Q(a) = sum_j w_j q_j(a) (into ``q``), then sum_a Q(a) G(x, a):
    kp products per window cell instead of kc * kp.  Likewise each window message needs
    sum_x cav(x) E_j(x) = sum_a q_j(a) A(a) with A(a) = sum_x cav(x) G(x, a).
    """
    W = win_idx.shape[2]
    for a in range(kp):
        q[a] = 0.0
    for j in range(W):
        k = win_idx[kid, h, j]
        if k < 0 or k == h:
            continue
        wj = win_w[kid, h, j]
        for a in range(kp):
            q[a] += wj * E[j, a]
    for x in range(kc):
        s = 0.0
        for a in range(kp):
            s += q[a] * G[f, x, a]
        newh[x] += s


@njit(cache=True)
def update_factor(f: int, damping: float, fh: np.ndarray, fk: np.ndarray, fp: np.ndarray, fkp: np.ndarray,
                  G: np.ndarray, mh: np.ndarray, mw: np.ndarray, win_idx: np.ndarray, win_w: np.ndarray,
                  logloc: np.ndarray, head: np.ndarray, enext: np.ndarray, ef: np.ndarray, eslot: np.ndarray,
                  cdec: np.ndarray, ccard: np.ndarray, bel: np.ndarray, cav: np.ndarray, full: np.ndarray,
                  q: np.ndarray, E: np.ndarray, newh: np.ndarray, neww: np.ndarray, changes: np.ndarray) -> int:
    """Recompute factor f's messages against the current cavities and store them.

    :func:`local_update` restates this body on purpose (duplicate kept: a call per re-send cost
    about 40% of a rollout in reference counts, docs/mcts.md); an edit here goes there too, and
    tests/test_rollout_cluster_exact.py compares the rollout's inline copy with local_update.

    ``changes[0]`` receives the largest change of the host message and ``changes[1 + j]``
    that of window position j (0 where j is not a neighbour).  Returns IMPOSSIBLE when the
    factor's evidence has probability zero given its cavities (nothing is stored then).
    """
    h = fh[f]
    kid = fk[f]
    p = fp[f]
    kp = fkp[f]
    kc = cav.shape[0]
    W = win_idx.shape[2]
    _cavity_host(f, h, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, bel, cav)
    # w_h G(x, p(x)) and the E_j
    wh = 0.0
    for j in range(W):
        if win_idx[kid, h, j] == h:
            wh = win_w[kid, h, j]
    for x in range(kc):
        newh[x] = wh * G[f, x, cdec[p, x] if p >= 0 else 0]
    for j in range(W):
        k = win_idx[kid, h, j]
        if k < 0 or k == h:
            continue
        _cavity_parent(f, j, k, p, kp, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, ccard, bel, full, q)
        for a in range(kp):
            E[j, a] = q[a]
    # sum_j w_j E_j(x) = sum_a Q(a) G(x, a) with Q = sum_j w_j q_j: kp products per window
    # cell and one pass over G, not kc * kp per window cell (see _window_sums)
    _window_sums(kid, h, kc, kp, f, win_idx, win_w, E, G, q, newh)
    C = 0.0
    for x in range(kc):
        C += cav[x] * newh[x]
    if not (C > 0.0) or not np.isfinite(C):
        return IMPOSSIBLE
    # window messages; A(p) is the same for every window cell (held in q, free by now)
    for j in range(W + 1):
        changes[j] = 0.0
    if p >= 0:
        for a in range(kp):
            A = 0.0
            for x in range(kc):
                A += cav[x] * G[f, x, a]
            q[a] = A
    for j in range(W):
        k = win_idx[kid, h, j]
        if k < 0 or k == h:
            continue
        wj = win_w[kid, h, j]
        B = 0.0  # sum_x cav(x) E_j(x) = sum_a q_j(a) A(a)
        for a in range(kp):
            B += E[j, a] * q[a]
        tot = 0.0
        for a in range(kp):
            v = wj * q[a] + C - wj * B
            if v < 0.0:
                v = 0.0
            neww[j, a] = v
            tot += v
        d = 0.0
        for a in range(kp):
            v = neww[j, a] / tot
            if damping > 0.0:
                v = (1.0 - damping) * v + damping * mw[f, j, a]
            if abs(v - mw[f, j, a]) > d:
                d = abs(v - mw[f, j, a])
            mw[f, j, a] = v
        changes[1 + j] = d
    # host message, normalised
    tot = 0.0
    for x in range(kc):
        tot += newh[x]
    d = 0.0
    for x in range(kc):
        v = newh[x] / tot
        if damping > 0.0:
            v = (1.0 - damping) * v + damping * mh[f, x]
        if abs(v - mh[f, x]) > d:
            d = abs(v - mh[f, x])
        mh[f, x] = v
    changes[0] = d
    return OK


@njit(cache=True)
def propagate(queue: np.ndarray, n_queue: int, inq: np.ndarray, max_updates: int, tol: float, damping: float,
              fh: np.ndarray, fk: np.ndarray, fp: np.ndarray, fkp: np.ndarray, G: np.ndarray, mh: np.ndarray,
              mw: np.ndarray, win_idx: np.ndarray, win_w: np.ndarray, logloc: np.ndarray, head: np.ndarray,
              enext: np.ndarray, ef: np.ndarray, eslot: np.ndarray, cdec: np.ndarray, bel: np.ndarray,
              ent: np.ndarray, tidx: np.ndarray, ccard: np.ndarray, scratch_kc: np.ndarray, scratch_w: np.ndarray,
              tmp: np.ndarray, changes: np.ndarray) -> tuple[int, int, int]:
    """Residual schedule: re-send queued factors until no belief moves by more than ``tol``.

    ``queue`` is a ring buffer of capacity ``len(inq)`` holding ``n_queue`` factors from
    position 0.  Returns (status, updates, factor that failed or -1).
    """
    cap = inq.shape[0]
    cav = scratch_kc[0]
    full = scratch_kc[1]
    newh = scratch_kc[2]
    out = scratch_kc[3]
    E = scratch_w[0]
    neww = scratch_w[1]
    q = tmp[0]
    tmp2 = tmp[1]
    W = win_idx.shape[2]
    start = 0
    count = n_queue
    updates = 0
    while count > 0 and updates < max_updates:
        f = queue[start]
        start = (start + 1) % cap
        count -= 1
        inq[f] = 0
        status = update_factor(f, damping, fh, fk, fp, fkp, G, mh, mw, win_idx, win_w, logloc, head, enext, ef,
                               eslot, cdec, ccard, bel, cav, full, q, E, newh, neww, changes)
        updates += 1
        if status != OK:
            return IMPOSSIBLE, updates, f
        h = fh[f]
        kid = fk[f]
        for j in range(-1, W):
            if j < 0:
                k = h
                d = changes[0]
            else:
                k = win_idx[kid, h, j]
                if k < 0 or k == h:
                    continue
                d = changes[1 + j]
            if d <= tol:
                continue
            st = recompute(k, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, bel, ent, tidx, ccard, tmp2, out)
            if st != OK:
                return IMPOSSIBLE, updates, f
            e = head[k]  # the queue push: kernels.sweep_local pushes unit copies alike (see below)
            while e >= 0:
                g = ef[e]
                if g != f and inq[g] == 0:
                    inq[g] = 1
                    queue[(start + count) % cap] = g
                    count += 1
                e = enext[e]
    # leave the queue empty (a capped run drops what is left; the caller reports it).  The same
    # ring-buffer drain stands in kernels.sweep_local: the two engines' queues hold different
    # items (factors here, unit copies there) and a shared helper would cross the engines' modules
    while count > 0:
        inq[queue[start]] = 0
        start = (start + 1) % cap
        count -= 1
    return OK, updates, -1


@njit(cache=True)
def fold_instance(loglam: np.ndarray, L: np.ndarray, psi: np.ndarray, g: np.ndarray) -> int:
    """Fold one reading's likelihood ``L`` over an instance's states into its log-lambda row and
    rebuild the instance's link table ``g`` (Kc x KP, max 1).

    ``loglam += log(L / max L)``, shifted so that its largest finite entry is 0, then ``g`` is
    :func:`instance_table` divided by its largest entry.  Returns FLAT (nothing done) when ``L``
    is constant, IMPOSSIBLE when no state of the instance is left (``loglam`` is then all -inf;
    the caller's deferred block restores it), OK otherwise.  The same steps as the Python fold of
    ``ClusterBelief`` before it was compiled, in the same order, so the same bits.
    """
    ki = L.shape[0]
    flat = True
    top = L[0]
    for i in range(1, ki):
        if L[i] != L[0]:
            flat = False
        if L[i] > top:
            top = L[i]
    if flat:
        return FLAT
    shift = -np.inf
    for i in range(ki):
        loglam[i] += np.log(L[i] / top)
        if loglam[i] > shift and loglam[i] != np.inf:
            shift = loglam[i]
    if shift == -np.inf:
        return IMPOSSIBLE
    for i in range(ki):
        loglam[i] -= shift
    kc, kp = psi.shape[0], psi.shape[1]
    out = g[:, :kp]
    instance_table(psi, loglam, out)
    m = out[0, 0]
    for x in range(kc):
        for a in range(kp):
            if out[x, a] > m:
                m = out[x, a]
    for x in range(kc):
        for a in range(kp):
            out[x, a] = out[x, a] / m
    return OK


@njit(cache=True)
def instance_table(psi: np.ndarray, loglam: np.ndarray, out: np.ndarray) -> int:
    """G(x, p) = sum_i psi(x, p, i) exp(loglam(i) - max); returns IMPOSSIBLE if lambda is zero."""
    ki = loglam.shape[0]
    m = -np.inf
    for i in range(ki):
        if loglam[i] > m:
            m = loglam[i]
    if m == -np.inf:
        return IMPOSSIBLE
    lam = np.empty(ki)
    for i in range(ki):
        lam[i] = np.exp(loglam[i] - m)
    for x in range(psi.shape[0]):
        for a in range(psi.shape[1]):
            s = 0.0
            for i in range(ki):
                s += psi[x, a, i] * lam[i]
            out[x, a] = s
    return OK


@njit(cache=True, inline="always")
def _journal_cell(c: int, logloc: np.ndarray, bel: np.ndarray, ent: np.ndarray, head: np.ndarray, journal: Journal,
                  jcount: np.ndarray) -> None:
    """Save cell c's rows before their first change (when the journal is on)."""
    J = JournalArrays(*journal)
    jon, jc, jc_ids, j_log, j_bel, j_ent, j_head = J.on, J.cells, J.cell_ids, J.log, J.bel, J.ent, J.head
    if jon and not jc[c]:
        jc[c] = True
        jc_ids[jcount[0]] = c
        jcount[0] += 1
        for x in range(bel.shape[1]):
            j_log[c, x] = logloc[c, x]
            j_bel[c, x] = bel[c, x]
        j_ent[c] = ent[c]
        j_head[c] = head[c]


@njit(cache=True)
def journal_factor(f: int, mh: np.ndarray, mw: np.ndarray, G: np.ndarray, journal: Journal,
                   jcount: np.ndarray) -> None:
    """Save factor f's messages and table before their first change (factors older than the
    journal only: ``jf`` covers them)."""
    J = JournalArrays(*journal)
    jon, jf, jf_ids, j_mh, j_mw, j_G = J.on, J.factors, J.factor_ids, J.mh, J.mw, J.G
    if jon and f < jf.shape[0] and not jf[f]:
        jf[f] = True
        jf_ids[jcount[1]] = f
        jcount[1] += 1
        for x in range(mh.shape[1]):
            j_mh[f, x] = mh[f, x]
            for a in range(G.shape[2]):
                j_G[f, x, a] = G[f, x, a]
        for j in range(mw.shape[1]):
            for a in range(mw.shape[2]):
                j_mw[f, j, a] = mw[f, j, a]


@njit(cache=True, inline="always")
def journal_cell(c: int, logloc: np.ndarray, bel: np.ndarray, ent: np.ndarray, head: np.ndarray, journal: Journal,
                 jcount: np.ndarray) -> None:
    """:func:`_journal_cell` for callers outside this module."""
    _journal_cell(c, logloc, bel, ent, head, journal, jcount)


@njit(cache=True)
def local_update(seeds: np.ndarray, n_seeds: int, moved: np.ndarray, n_moved: int, mark: np.ndarray, spread: bool,
                 tol: float, n_ck: int, fh: np.ndarray, fk: np.ndarray, fp: np.ndarray, fkp: np.ndarray,
                 G: np.ndarray, mh: np.ndarray, mw: np.ndarray, win_idx: np.ndarray, win_w: np.ndarray,
                 logloc: np.ndarray, head: np.ndarray, enext: np.ndarray, ef: np.ndarray, eslot: np.ndarray,
                 cdec: np.ndarray, bel: np.ndarray, ent: np.ndarray, tidx: np.ndarray, ccard: np.ndarray,
                 scratch_kc: np.ndarray, scratch_w: np.ndarray, tmp: np.ndarray, changes: np.ndarray,
                 journal: Journal, jcount: np.ndarray) -> tuple[int, int]:
    """The cheap local update of look-ahead trials (planners' rollouts; docs/engine.md).

    The factors that received evidence (``seeds``) are re-sent once; then (with ``spread``)
    each cell kernel factor (the first ``n_ck`` per cell: ``i * n_cells + c``) hosted at a
    cell whose belief moved (by more than ``tol``, or because its local factor changed: the
    first ``n_moved`` entries of ``moved``, rebuilt already) is re-sent once.  Nothing
    further: the update costs a bounded number of factor updates, and every message it
    changes is driven by the new evidence (a belief at a fixed point re-sends unchanged
    messages).  Without ``spread`` the cells that moved are left in ``moved`` for a later
    spread (a view's readings spread once).  ``mark`` (zeros, one per cell) is left zero.
    ``scratch_kc`` needs 5 rows and ``scratch_w`` 3 (the last of each holds the old messages).
    With the journal on (:class:`JournalArrays`), every row is saved before its first change (see
    :func:`journal_factor`; a cell kernel factor's table never changes and is not saved) and
    ``ent`` is not kept up to date (the caller computes the
    entropies of the journalled cells when it needs them).  Returns (status, number of
    cells in ``moved``).

    A re-send is :func:`update_factor` without damping, then each cell whose message moved
    by more than ``tol`` is updated in place by the ratio of its new message to the old one
    (a full rebuild where the old one is near zero) and appended to ``moved`` (once each, by
    ``mark``).  It is written out here, in one function body, rather than calling
    :func:`update_factor` and the cavity helpers: every call of a compiled function with
    many array arguments costs an atomic reference count up and down per array, which made
    up about 40% of a rollout's time (the arithmetic, and its order, are those of
    :func:`update_factor`, but for the Kc-long normalisations: one division and Kc products
    here, Kc divisions there; the same messages to rounding).  The rollout's inline copies
    of this body (geoplan/planners/_rollout_cluster.py) follow it bit for bit.
    """
    n_cells = bel.shape[0]
    kc = bel.shape[1]
    W = win_idx.shape[2]
    cav = scratch_kc[0]
    full = scratch_kc[1]
    newh = scratch_kc[2]
    out = scratch_kc[3]
    old_h = scratch_kc[4]  # the rows past those update_factor uses
    E = scratch_w[0]
    neww = scratch_w[1]
    old_w = scratch_w[2]
    q = tmp[0]
    tmp1 = tmp[1]
    J = JournalArrays(*journal)
    jon, jc, jc_ids, j_log, j_bel, j_ent, j_head = J.on, J.cells, J.cell_ids, J.log, J.bel, J.ent, J.head
    jf, jf_ids, j_mh, j_mw, j_G = J.factors, J.factor_ids, J.mh, J.mw, J.G
    for r in range(n_moved):
        mark[moved[r]] = 1
    status = OK
    n1 = n_moved
    phase = 0    # 0: the seeds, 1: the spread
    t = 0
    while True:
        if phase == 0:
            if t >= n_seeds:
                n1 = n_moved
                if not spread or n_ck == 0:
                    break
                phase = 1
                t = 0
                continue
            f = seeds[t]
        else:
            if t >= n1 * n_ck:
                break
            f = (t % n_ck) * n_cells + moved[t // n_ck]
        t += 1
        # -- journal the factor (journal_factor) -------------------------------------
        # (a cell kernel factor's table -- f < n_ck * n_cells -- never changes, so only its
        # messages are saved: the rollout's undo restores no table there either)
        if jon and f < jf.shape[0] and not jf[f]:
            jf[f] = True
            jf_ids[jcount[1]] = f
            jcount[1] += 1
            for x in range(mh.shape[1]):
                j_mh[f, x] = mh[f, x]
            if f >= n_ck * n_cells:
                for x in range(mh.shape[1]):
                    for a in range(G.shape[2]):
                        j_G[f, x, a] = G[f, x, a]
            for j in range(mw.shape[1]):
                for a in range(mw.shape[2]):
                    j_mw[f, j, a] = mw[f, j, a]
        h = fh[f]
        kid = fk[f]
        p = fp[f]
        kp = fkp[f]
        for x in range(kc):
            old_h[x] = mh[f, x]
        for j in range(W):
            for a in range(kp):
                old_w[j, a] = mw[f, j, a]
        # -- update_factor(f, damping 0): the host's cavity (_cavity_host) --------------
        # (from here to the window messages this restates update_factor on purpose: a call
        # per re-send cost 40% of a rollout in reference counts; see the docstring)
        safe = True
        for x in range(kc):
            if mh[f, x] < _TINY:
                safe = False
                break
        if safe:
            tot = 0.0
            for x in range(kc):
                cav[x] = bel[h, x] / mh[f, x]
                tot += cav[x]
        else:
            tot = _product(h, f, -1, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, cav)
        if tot > 1e-300:  # one division, then kc products
            inv = 1.0 / tot
            for x in range(kc):
                cav[x] *= inv
        elif tot > 0.0:
            for x in range(kc):
                cav[x] /= tot
        # w_h G(x, p(x)) and the E_j
        wh = 0.0
        for j in range(W):
            if win_idx[kid, h, j] == h:
                wh = win_w[kid, h, j]
        for x in range(kc):
            newh[x] = wh * G[f, x, cdec[p, x] if p >= 0 else 0]
        for j in range(W):
            k = win_idx[kid, h, j]
            if k < 0 or k == h:
                continue
            # the cavity of window cell k on the parent (_cavity_parent)
            for a in range(kp):
                q[a] = 0.0
            safe = True
            for a in range(kp):
                if mw[f, j, a] < _TINY:
                    safe = False
            if safe:
                _marginal_row(bel, k, p, ccard, q)  # q[cdec[p, x]] += bel[k, x], bit for bit
                for a in range(kp):
                    q[a] /= mw[f, j, a]
            else:
                _product(k, f, j, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, full)
                for x in range(kc):
                    q[cdec[p, x]] += full[x]
            tot = 0.0
            for a in range(kp):
                tot += q[a]
            if tot > 0.0:
                for a in range(kp):
                    q[a] /= tot
            for a in range(kp):
                E[j, a] = q[a]
        # _window_sums, written out (see the docstring)
        for a in range(kp):
            q[a] = 0.0
        for j in range(W):
            k = win_idx[kid, h, j]
            if k < 0 or k == h:
                continue
            wj = win_w[kid, h, j]
            for a in range(kp):
                q[a] += wj * E[j, a]
        for x in range(kc):
            s = 0.0
            for a in range(kp):
                s += q[a] * G[f, x, a]
            newh[x] += s
        C = 0.0
        for x in range(kc):
            C += cav[x] * newh[x]
        if not (C > 0.0) or not np.isfinite(C):
            status = IMPOSSIBLE
            break
        # window messages; A(p) is the same for every window cell (held in q, free by now)
        for j in range(W + 1):
            changes[j] = 0.0
        if p >= 0:
            for a in range(kp):
                A = 0.0
                for x in range(kc):
                    A += cav[x] * G[f, x, a]
                q[a] = A
        for j in range(W):
            k = win_idx[kid, h, j]
            if k < 0 or k == h:
                continue
            wj = win_w[kid, h, j]
            B = 0.0  # sum_x cav(x) E_j(x) = sum_a q_j(a) A(a)
            for a in range(kp):
                B += E[j, a] * q[a]
            tot = 0.0
            for a in range(kp):
                v = wj * q[a] + C - wj * B
                if v < 0.0:
                    v = 0.0
                neww[j, a] = v
                tot += v
            d = 0.0
            for a in range(kp):
                v = neww[j, a] / tot
                if abs(v - mw[f, j, a]) > d:
                    d = abs(v - mw[f, j, a])
                mw[f, j, a] = v
            changes[1 + j] = d
        # host message, normalised
        tot = 0.0
        for x in range(kc):
            tot += newh[x]
        d = 0.0
        inv = 1.0 / tot if tot > 1e-300 else 0.0
        for x in range(kc):
            v = newh[x] * inv if inv > 0.0 else newh[x] / tot
            if abs(v - mh[f, x]) > d:
                d = abs(v - mh[f, x])
            mh[f, x] = v
        changes[0] = d
        # -- the cells whose message moved ----------------------------------------------
        for j in range(-1, W):
            if j < 0:
                k = h
                d = changes[0]
            else:
                k = win_idx[kid, h, j]
                if k < 0 or k == h:
                    continue
                d = changes[1 + j]
            if d <= tol:
                continue
            if jon and not jc[k]:  # journal the cell (_journal_cell)
                jc[k] = True
                jc_ids[jcount[0]] = k
                jcount[0] += 1
                for x in range(kc):
                    j_log[k, x] = logloc[k, x]
                    j_bel[k, x] = bel[k, x]
                j_ent[k] = ent[k]
                j_head[k] = head[k]
            safe = True
            tot = 0.0
            if j < 0:
                for x in range(kc):
                    if old_h[x] < 1e-150:
                        safe = False
                        break
                if safe:
                    for x in range(kc):
                        bel[k, x] *= mh[f, x] / old_h[x]
                        tot += bel[k, x]
            else:
                for a in range(kp):
                    if old_w[j, a] < 1e-150:
                        safe = False
                        break
                if safe:
                    for a in range(kp):  # the ratio per parent state (q is free by now)
                        q[a] = mw[f, j, a] / old_w[j, a]
                    for x in range(kc):
                        bel[k, x] *= q[cdec[p, x]]
                        tot += bel[k, x]
            if safe and tot > 1e-250 and np.isfinite(tot):
                inv = 1.0 / tot  # one division, then kc products
                for x in range(kc):
                    bel[k, x] *= inv
                if not jon:  # with the journal on the caller takes the entropies at the end
                    ent[k] = cluster_entropy(bel[k], tidx, cdec, ccard, tmp1)
            else:
                status = recompute(k, logloc, head, enext, ef, eslot, mh, mw, fp, cdec, bel, ent, tidx, ccard, tmp1,
                                   out)
                if status != OK:
                    break
            if mark[k] == 0:
                mark[k] = 1
                moved[n_moved] = k
                n_moved += 1
        if status != OK:
            break
    if phase == 0:
        n1 = n_moved
    for r in range(n_moved):
        mark[moved[r]] = 0
    return status, n1
