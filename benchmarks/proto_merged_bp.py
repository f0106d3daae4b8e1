"""Prototype (research, not engine code): better local approximations than plain loopy BP on Mars.

Why one file over 400 lines: every method is compared against the same exact answer on the
same replayed evidence in one run, so the methods, the enumeration and the driver stay together.

Run:  python benchmarks/proto_merged_bp.py [--seeds 20] [--sizes 2,3] [--planners random,greedy]
                                           [--worlds4 5] [--check-pgmpy 6] [--cache FILE]

Question (issue 8): on 2x2 and 3x3 Mars missions each step's change of the logged gain must
match exact inference within 0.01 bits; plain loopy BP misses it on a few missions
(benchmarks/step_gain_accuracy.py).  This script replays the same missions (``run_mission``,
the tree engine, the missions of step_gain_accuracy.py), extracts every step's evidence with
tests/consistency.py's ``tiled_evidence`` and sums every cell's own subtree (rocks, features,
readings, B, U) out exactly given L, so that the model becomes a pairwise-free Markov network
over the L variables alone:

    P(L, evidence) = prod_i prior(L_i) * prod_units ( sum_{j in N(c_u)} w_uj g_u(L_j) )

(a unit is a rock with readings, kernel sigma 1.0, or a cell's B with UV readings, sigma 0.3;
g_u(l) is the unit's likelihood of its own evidence given L = l).  On it, it compares with
brute-force enumeration (checked against pgmpy's variable elimination on the expanded network,
``exact_target_marginals``, on a few steps):

* ``plain``   loopy BP with one mixture factor per unit (the engine's fixed point; its step
  gains are also compared with the logged ones, as a check of the prototype);
* ``merged``  loopy BP with one factor per cell, F_c(L_N(c)) = prod of the cell's units,
  as a full table over the window (at most 3^9 entries); the exact message of F_c to each
  window cell given the cavities of the others.  The same messages without the table, by a
  dynamic programme over the units' assignments to window positions (subset convolution,
  O(|N| (3^n + 2^n K)) for n units), are checked against the table on every update of a few
  steps (``--check-dp``);
* ``maxscope`` ``merged`` with every F_c whose scope is inside another one's multiplied into
  that one (border cells into the interior windows; at 2x2 and 3x3 this is one factor: exact);
* ``gbp``     generalised BP (cluster-graph BP with the maximal windows as clusters,
  separators = the overlaps, a running-intersection spanning tree per variable), a
  Kikuchi-type approximation that is exact at 2x2/3x3 too (one maximal window), so it is
  only informative on 4x4 worlds;
* ``kikuchi`` parent-to-child generalised BP on the region graph of the maximal windows and all
  their intersections (exact here on 4x4 worlds, but about 300 times the CPU of ``gbp``);
* ``block2``  (small clusters) loopy BP whose variables are 2x2 blocks of cells (81 states,
  ``BlockBP``): priors per block, each unit's own mixture factor over the blocks its window
  touches (four in the interior), its messages exact in closed form since the mixture is a
  sum over the blocks; ``block2s`` the same blocks shifted by one cell, ``block2merged`` the
  same blocks with one factor per host cell (the product of its units) whose messages come
  from a subset-convolution DP (``block_product_messages``, checked against brute force);
  ``block2m`` a diagnostic (odd sides' remainder merged into 2x3 and 3x3 blocks);
* ``pairs``   (not in the default list) ``kikuchi``'s parent-to-child GBP on the maximal
  windows (the ``maxscope`` tables), all 8-adjacent pairs and all cells, without the
  windows' intersections: a valid region graph (counting numbers 1, -1/-3, +2/+10 for the
  cells) but its messages run off (to -300 in log after two sweeps on the first step of the
  first 4x4 world; damped 0.5 they settle on a degenerate fixed point with zero message
  entries and marginals off by 0.66), so ``run_method`` raises.  Its large regions are the
  3^9 windows anyway: it would only have made the separators small.

Every approximation is run from the previous step's messages (as the engine's ``converge``)
to a largest message change of 1e-10.  Prints, per method: steps compared, the largest step
difference (bits) and where, steps beyond 0.01 bits, and the absolute errors (mean, max) of
the final target marginals; then the same on random 4x4 worlds drawn from the model (1-3
rocks per cell with three readings each, a UV reading in half of the cells, evidence
revealed cell by cell).

Measured 2026-12-25 (``python benchmarks/proto_merged_bp.py --seeds 20 --worlds4 3``, 2 cores,
load 0.8-1.1, 202 s CPU): on the 80 missions (2x2 and 3x3, Random and Greedy, 520 steps) plain
BP has 5 steps beyond 0.01 bits (max 0.0181, as the engine's log), merged 1 (0.0177),
maxscope, gbp and kikuchi none (exact there: one window covers the grid).  On three random
4x4 worlds (48 steps): plain 11 steps beyond 0.01 (max 0.0355), merged 7 (0.0258), maxscope
0 (0.0062), gbp 0 (0.0009, 5.4 sweeps on average), kikuchi 0 (0.0000, 156 s CPU).  This is
research for the engine, not engine code: docs/engine-accuracy.md says what it means for it.

Measured 2026-12-25, the small-cluster question (``python benchmarks/proto_merged_bp.py
--methods plain,gbp,block2,block2s,block2merged --seeds 20 --worlds4 5 --world-sizes 4,5``:
CPU 64.5 s, wall 65.5 s, load average 1.74 at the start, 1.91/1.83/1.52 at the end; then
``--no-missions --methods plain,gbp,block2,block2merged --worlds4 20 --world-sizes 4,5``:
CPU 137.3 s, wall 135.7 s, load 1.91 at the start, 1.19/1.64/1.50 at the end).  Steps beyond
0.01 bits (max step difference, mean; final-marginal error mean/max; sweeps mean):

    run                   plain               gbp                 block2              block2merged
    80 missions (520)     5 (.0181, .00031)   0 (.0000)           1 (.0110, .00012)   1 (.0113, .00009)
    5 4x4 worlds (80)     14 (.0355, .00514)  0 (.0009, .00009)   0 (.0096, .00097)   0 (.0087, .00074)
    5 5x5 worlds (125)    13 (.0618, .00421)  0 (.0066, .00030)   3 (.0481, .00240)   2 (.0269, .00171)
    20 4x4 worlds (320)   65 (.0438, .00587)  0 (.0049, .00016)   1 (.0147, .00142)   1 (.0133, .00100)
      final marg.         .00146/.0155, 7.8   .00004/.0011, 5.2   .00034/.0040, 6.0   .00026/.0034, 5.3
    20 5x5 worlds (500)   61 (.0618, .00417)  0 (.0073, .00027)   19 (.0481, .00237)  8 (.0269, .00170)
      final marg.         .00115/.0113, 7.5   .00009/.0019, 7.2   .00066/.0082, 6.7   .00048/.0054, 6.0

(block2s, the shifted blocks: 4x4 11 steps beyond (.0349), 5x5 3 (.0138), the missions 2.)
2x2 blocks cut plain BP's mean step difference by a factor 1.8-6 but do not keep every step
within 0.01 bits: no small-cluster method tried here is enough; the 3^9 windows of gbp are.  CPU of the
20-world run: plain 2.1 / 4.0 s, gbp 3.3 / 16.0 s, block2 2.6 / 7.4 s, block2merged 2.1 / 6.2 s
(4x4 / 5x5).  Tables on a 40x40 grid: block2 400 blocks x 81 doubles (259 KB) plus, per unit,
four messages of 81 (2.6 KB; one number each would do); block2merged the same beliefs plus
four 81-state messages per host cell (1600 cells: 4.1 MB); gbp 1444 windows x 3^9 doubles
(227 MB of potentials).
"""

from __future__ import annotations

import argparse
import itertools
import os
import pickle
import re
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(HERE))
warnings.filterwarnings("ignore")

K = 3
NAME = re.compile(r"^(\w+)\[(\d+),(\d+)(?:,#(\d+))?\](?:@(\d+))?$")


# ------------------------------------------------------------------ the model summed out given L
class Units:
    """Every unit (rock with readings, or B with UV readings) of one evidence set, summed out given L."""

    def __init__(self, rows: int, cols: int, prior: np.ndarray, units: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]):
        self.rows, self.cols, self.n = rows, cols, rows * cols
        self.prior = prior
        self.units = units  # (host cell, window flat indices (ascending), weights, g over L)

    def by_cell(self) -> dict[int, list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]]:
        out: dict[int, list] = {}
        for u in self.units:
            out.setdefault(u[0], []).append(u)
        return out


def model_tables(model):
    v = model.variables
    # a variable's table is stored (child state, parent state); here T[name][parent, child]
    return {n: np.asarray(v[n].table, dtype=float).T for n in v}


def units_from_evidence(model, tiled, evidence: dict[str, str]) -> Units:
    """Sum every cell's subtree out given L (Mars shape: L -> B -> U, L -> R -> F_* -> Z_*)."""
    rows, cols = tiled.rows, tiled.cols
    T = model_tables(model)
    V = model.variables
    # reading likelihoods over the measured variable, per measured copy
    lam: dict[tuple[str, tuple[int, int], int | None], np.ndarray] = {}
    for name, state in evidence.items():
        m = NAME.match(name)
        if m is None:
            raise ValueError(f"cannot parse node name {name!r}")
        var, r, c, inst = m.group(1), int(m.group(2)), int(m.group(3)), m.group(4)
        inst_i = None if inst is None else int(inst)
        (measured,) = V[var].parents
        s = list(V[var].states).index(state)
        key = (measured, (r, c), inst_i)
        lam[key] = lam.get(key, np.ones(K)) * T[var][:, s]
    units = []
    # rocks: lambda(R) = prod_F sum_f P(f|R) lam_F(f); g(l) = sum_R A(R|l) lambda(R)
    rocks: dict[tuple[tuple[int, int], int | None], np.ndarray] = {}
    cellB: dict[tuple[int, int], np.ndarray] = {}
    for (measured, cell, inst), lk in lam.items():
        if V[measured].plate == "cell":
            (p,) = V[measured].parents  # B -> L
            assert p == "L"
            cellB[cell] = cellB.get(cell, np.ones(K)) * lk
        else:
            (p,) = V[measured].parents  # F -> R
            rocks[(cell, inst)] = rocks.get((cell, inst), np.ones(K)) * (T[measured] @ lk)
    for (cell, inst), lr in sorted(rocks.items()):
        g = T["R"] @ lr
        idx, w = tiled.window("R", cell)
        units.append(_unit(cell, cols, idx, w, g))
    for cell, lb in sorted(cellB.items()):
        g = T["B"] @ lb
        idx, w = tiled.window("B", cell)
        units.append(_unit(cell, cols, idx, w, g))
    return Units(rows, cols, T["L"], units)


def _unit(cell, cols, idx, w, g):
    flat = np.array([r * cols + c for r, c in idx])
    order = np.argsort(flat)
    return (cell[0] * cols + cell[1], flat[order], np.asarray(w)[order], g / g.max())


def unit_log_table(idx: np.ndarray, w: np.ndarray, g: np.ndarray) -> np.ndarray:
    """log sum_j w_j g(L_j) as a table over the window (axes in the order of idx)."""
    m = len(idx)
    t = np.zeros((K,) * m)
    for a in range(m):
        shape = [1] * m
        shape[a] = K
        t = t + w[a] * g.reshape(shape)
    return np.log(t)


def cell_tables(U: Units) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """F_c per cell as a log table over the union of its units' windows (all the same window here)."""
    out = {}
    for c, us in U.by_cell().items():
        scope = np.unique(np.concatenate([u[1] for u in us]))
        t = np.zeros((K,) * len(scope))
        for _, idx, w, g in us:
            t = t + expand(unit_log_table(idx, w, g), idx, scope)
        out[c] = (scope, t)
    return out


def expand(t: np.ndarray, idx: np.ndarray, scope: np.ndarray) -> np.ndarray:
    """A table over idx (ascending, a subset of scope) broadcast over scope's axes."""
    shape = [K if s in set(idx.tolist()) else 1 for s in scope]
    return t.reshape(shape)


# ------------------------------------------------------------------ exact: brute force
def exact_marginals(U: Units, tables: list[tuple[np.ndarray, np.ndarray]] | None = None) -> np.ndarray:
    """P(L_i | evidence) by enumeration of the L configurations (chunked above 13 cells)."""
    n = U.n
    if tables is None:
        tables = list(cell_tables(U).values())
    lead = max(0, n - 13)
    rest = n - lead
    acc = np.zeros((n, K))
    shift = None
    logp = np.log(U.prior)
    for fixed in itertools.product(range(K), repeat=lead):
        lj = np.zeros((K,) * rest)
        base = float(sum(logp[s] for s in fixed))
        for i in range(rest):
            shape = [1] * rest
            shape[i] = K
            lj = lj + logp.reshape(shape)
        for scope, t in tables:
            sl = []
            keep = []
            for a, s in enumerate(scope):
                if s < lead:
                    sl.append(fixed[s])
                else:
                    sl.append(slice(None))
                    keep.append(s - lead)
            tt = t[tuple(sl)]
            shape = [1] * rest
            for s in keep:
                shape[s] = K
            lj = lj + tt.reshape(shape)
        lj = lj + base
        mx = float(lj.max())
        if shift is None:
            shift = mx
        elif mx > shift:
            acc *= np.exp(shift - mx)
            shift = mx
        p = np.exp(lj - shift)
        tot = p.sum()
        for i, s in enumerate(fixed):
            acc[i, s] += tot
        for i in range(rest):
            ax = tuple(a for a in range(rest) if a != i)
            acc[lead + i] += p.sum(axis=ax)
    return acc / acc.sum(axis=1, keepdims=True)


def exact_marginals_contract(U: Units) -> np.ndarray:
    """P(L_i | evidence) by variable elimination (opt_einsum's greedy contraction order), for
    grids beyond brute force: one contraction per grid row, its output the joint of the row's
    cells.  Checked against :func:`exact_marginals` on 4x4 worlds."""
    import opt_einsum

    letters = opt_einsum.get_symbol
    ops, subs = [], []
    for i in range(U.n):
        ops.append(U.prior)
        subs.append(letters(i))
    for scope, t in cell_tables(U).values():
        ops.append(np.exp(t - t.max()))
        subs.append("".join(letters(int(v)) for v in scope))
    out = np.zeros((U.n, K))
    for r in range(U.rows):
        cells = list(range(r * U.cols, (r + 1) * U.cols))
        expr = ",".join(subs) + "->" + "".join(letters(i) for i in cells)
        path, _ = opt_einsum.contract_path(expr, *ops, optimize="greedy")
        joint = opt_einsum.contract(expr, *ops, optimize=path)
        for a, i in enumerate(cells):
            m = joint.sum(axis=tuple(b for b in range(len(cells)) if b != a))
            out[i] = m / m.sum()
    return out


def entropy_bits(p: np.ndarray) -> float:
    p = np.clip(p, 1e-300, 1.0)
    return float(-(p * np.log2(p)).sum())


# ------------------------------------------------------------------ factor-graph loopy BP
class MixtureFactor:
    """One unit: f(L_N) = sum_j w_j g(L_j); exact sum-product messages in O(|N| K)."""

    key: Any = None

    def __init__(self, idx, w, g):
        self.scope, self.w, self.g = idx, w, g

    def messages(self, cav: np.ndarray) -> np.ndarray:  # cav (m, K) normalised
        E = cav @ self.g  # (m,)
        tot = float((self.w * E).sum())
        msg = self.w[:, None] * self.g[None, :] + (tot - self.w * E)[:, None]
        return msg / msg.sum(axis=1, keepdims=True)


class TableFactor:
    """A factor given as a full (log) table over its scope; exact messages by marginalisation."""

    key: Any = None
    units: Any = None

    def __init__(self, scope, logt):
        self.scope = scope
        self.t = np.exp(logt - logt.max())

    def messages(self, cav: np.ndarray) -> np.ndarray:
        m = len(self.scope)
        p = self.t
        for a in range(m):
            shape = [1] * m
            shape[a] = K
            p = p * cav[a].reshape(shape)
        out = np.empty((m, K))
        for a in range(m):
            ax = tuple(b for b in range(m) if b != a)
            out[a] = p.sum(axis=ax) / cav[a]
        return out / out.sum(axis=1, keepdims=True)


def _leave_one_out(h: list[np.ndarray] | np.ndarray, n: int) -> list[np.ndarray]:
    """For each position i, the subset convolution of every h_k but h_i (functions on the
    subsets of n units, as arrays of length 2^n): prefix and suffix products, O(m 3^n)."""
    pairs_S, pairs_T = [], []
    for S in range(1 << n):  # the pairs (S, T subset of S)
        T = S
        while True:
            pairs_S.append(S)
            pairs_T.append(T)
            if T == 0:
                break
            T = (T - 1) & S
    pS, pT = np.array(pairs_S), np.array(pairs_T)

    def conv(f: np.ndarray, g: np.ndarray) -> np.ndarray:
        return np.bincount(pS, weights=f[pT] * g[pS ^ pT], minlength=1 << n)

    m = len(h)
    unit = np.zeros(1 << n)
    unit[0] = 1.0
    pre = [unit]
    for k in range(m):
        pre.append(conv(pre[-1], h[k]))
    suf = [unit]
    for k in range(m - 1, -1, -1):
        suf.append(conv(suf[-1], h[k]))
    suf = suf[::-1]  # suf[k] = conv of h_k .. h_{m-1}; suf[m] = unit
    return [conv(pre[i], suf[i + 1]) for i in range(m)]


def dp_messages(units: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]], scope: np.ndarray,
                cav: np.ndarray) -> np.ndarray:
    """The messages of F_c = prod_u sum_j w_uj g_u(L_j) to each window cell, without its table.

    Expanding the product, F_c = sum over assignments a: units -> window positions of
    prod_u w_{u a_u} g_u(L_{a_u}).  Given cavities q_k, position k contributes the set function
    h_k(T) = E_{q_k}[prod_{u in T} w_uk g_u(L_k)] of the set T of units assigned to it, and the
    message to position i is  m_i(l) = sum_T [prod_{u in T} w_ui g_u(l)] * (*_{k != i} h_k)(U \\ T)
    with * the subset convolution (disjoint union).  Prefix and suffix convolutions give every
    i at once: O(|N| 3^n) for n units, plus O(|N| 2^n K) for the h_k.
    """
    n = len(units)
    m = len(scope)
    full = (1 << n) - 1
    pos = {s: a for a, s in enumerate(scope.tolist())}
    W = np.zeros((n, m))
    G = np.zeros((n, K))
    for u, (_, idx, w, g) in enumerate(units):
        for s, wj in zip(idx.tolist(), w.tolist()):
            W[u, pos[s]] = wj
        G[u] = g
    # P[k][T] (K,) = prod_{u in T} w_uk g_u(l)
    P = np.ones((m, 1 << n, K))
    for T in range(1, 1 << n):
        low = (T & -T).bit_length() - 1
        P[:, T, :] = P[:, T & (T - 1), :] * (W[low][:, None] * G[low][None, :])
    h = np.einsum("mtk,mk->mt", P, cav)  # (m, 2^n)
    out = np.empty((m, K))
    for i, rest in enumerate(_leave_one_out(h, n)):  # rest: the convolution of every position but i
        # m_i(l) = sum_T P[i][T](l) * rest(full \ T)
        out[i] = (P[i] * rest[full ^ np.arange(1 << n)][:, None]).sum(axis=0)
    return out / out.sum(axis=1, keepdims=True)


class BP:
    """Sequential loopy BP over the L variables with the given factors (each with .scope, .messages)."""

    def __init__(self, n: int, prior: np.ndarray, factors: list, init: dict | None = None):
        self.n, self.prior, self.factors = n, prior, factors
        self.msg = []
        for f in factors:
            key = getattr(f, "key", None)
            if init is not None and key is not None and key in init and init[key].shape == (len(f.scope), K):
                self.msg.append(init[key].copy())
            else:
                self.msg.append(np.full((len(f.scope), K), 1.0 / K))
        self.logb = np.tile(np.log(prior), (n, 1))
        for f, m in zip(factors, self.msg):
            self.logb[f.scope] += np.log(m)

    def run(self, tol: float = 1e-10, max_iter: int = 2000, damping: float = 0.0, check=None):
        for it in range(1, max_iter + 1):
            change = 0.0
            for a, f in enumerate(self.factors):
                old = self.msg[a]
                cav = self.logb[f.scope] - np.log(old)
                cav = np.exp(cav - cav.max(axis=1, keepdims=True))
                cav /= cav.sum(axis=1, keepdims=True)
                new = f.messages(cav)
                if check is not None:
                    check(f, cav, new)
                if damping:
                    new = np.exp((1 - damping) * np.log(new) + damping * np.log(old))
                    new /= new.sum(axis=1, keepdims=True)
                change = max(change, float(np.abs(new - old).max()))
                self.logb[f.scope] += np.log(new) - np.log(old)
                self.msg[a] = new
            if change <= tol:
                return it, True
        return max_iter, False

    def marginals(self) -> np.ndarray:
        b = np.exp(self.logb - self.logb.max(axis=1, keepdims=True))
        return b / b.sum(axis=1, keepdims=True)

    def state(self) -> dict:
        return {f.key: m for f, m in zip(self.factors, self.msg) if getattr(f, "key", None) is not None}


# ------------------------------------------------------------------ the methods
def plain_factors(U: Units) -> list:
    out = []
    count: dict[tuple[int, float], int] = {}  # per host cell and kind
    for c, idx, w, g in U.units:
        f = MixtureFactor(idx, w, g)
        kind = (c, round(float(w.max()), 6))  # a rock's window weights differ from B's
        k = count.get(kind, 0)
        count[kind] = k + 1
        f.key = ("u", kind, k)
        out.append(f)
    return out


def merged_factors(U: Units) -> list:
    out = []
    for c, (scope, t) in sorted(cell_tables(U).items()):
        f = TableFactor(scope, t)
        f.key = ("c", c)
        f.units = U.by_cell()[c]
        out.append(f)
    return out


def maxscope_factors(U: Units) -> list:
    """merged, then every table whose scope lies inside another's multiplied into that one."""
    tabs = sorted(cell_tables(U).items())
    scopes = {c: set(s.tolist()) for c, (s, _) in tabs}
    # candidate hosts: every cell's full window (also of cells without evidence), largest first
    rows, cols = U.rows, U.cols
    windows = {}
    for r in range(rows):
        for c in range(cols):
            win = [rr * cols + cc for rr in range(max(0, r - 1), min(rows, r + 2))
                   for cc in range(max(0, c - 1), min(cols, c + 2))]
            windows[r * cols + c] = frozenset(win)
    maximal = [w for w in set(windows.values()) if not any(w < o for o in windows.values())]
    maximal.sort(key=lambda w: sorted(w))
    acc: dict[frozenset, np.ndarray] = {}
    for c, (scope, t) in tabs:
        host = next(w for w in maximal if scopes[c] <= w)
        hs = np.array(sorted(host))
        acc[host] = acc.get(host, 0.0) + expand(t, scope, hs)
    out = []
    for host, t in acc.items():
        hs = np.array(sorted(host))
        t = np.array(np.broadcast_to(t, (K,) * len(hs)))  # a writable copy
        f = TableFactor(hs, t)
        f.key = ("m", tuple(hs.tolist()))
        out.append(f)
    return out


class ClusterGraphBP:
    """Generalised BP on a cluster graph: clusters = maximal windows (each cell's F_c assigned to
    one holding it), an edge between two clusters for every variable they share, chosen so that
    for each variable the edges carrying it form a spanning tree of the clusters holding it
    (running intersection).  Messages over the separators; beliefs of a cell from any cluster
    holding it (all agree at the fixed point)."""

    def __init__(self, U: Units, init: dict | None = None):
        rows, cols = U.rows, U.cols
        self.U = U
        windows = set()
        for r in range(rows):
            for c in range(cols):
                windows.add(frozenset(rr * cols + cc for rr in range(max(0, r - 1), min(rows, r + 2))
                                      for cc in range(max(0, c - 1), min(cols, c + 2))))
        maximal = sorted((w for w in windows if not any(w < o for o in windows)), key=lambda w: sorted(w))
        self.clusters = [np.array(sorted(w)) for w in maximal]
        nC = len(self.clusters)
        logpot = [np.zeros((K,) * len(s)) for s in self.clusters]
        # each cell's prior goes to the first cluster holding it, each F_c to the first holding its scope
        for i in range(U.n):
            a = next(a for a, s in enumerate(self.clusters) if i in s)
            s = self.clusters[a]
            shape = [K if x == i else 1 for x in s]
            logpot[a] = logpot[a] + np.log(U.prior).reshape(shape)
        for c, (scope, t) in cell_tables(U).items():
            a = next(a for a, s in enumerate(self.clusters) if set(scope.tolist()) <= set(s.tolist()))
            logpot[a] = logpot[a] + expand(t, scope, self.clusters[a])
        self.pot = [np.exp(p - p.max()) for p in logpot]
        # separators: per variable a spanning tree (a chain in cluster order, by BFS over overlaps)
        sep: dict[tuple[int, int], set] = {}
        for i in range(U.n):
            holders = [a for a in range(nC) if i in self.clusters[a]]
            # BFS tree over holders, adjacency = clusters sharing i (all of them do); prefer big overlaps
            done = [holders[0]]
            left = holders[1:]
            while left:
                best: tuple[int, int, int] | None = None
                for b in left:
                    for a in done:
                        ov = len(set(self.clusters[a].tolist()) & set(self.clusters[b].tolist()))
                        if best is None or ov > best[0]:
                            best = (ov, a, b)
                assert best is not None
                _, a, b = best
                sep.setdefault((min(a, b), max(a, b)), set()).add(i)
                done.append(b)
                left.remove(b)
        self.edges = []
        for (a, b), vs in sorted(sep.items()):
            self.edges.append((a, b, np.array(sorted(vs))))
        # messages: for each directed edge, a table over the separator
        self.msg = {}
        for a, b, s in self.edges:
            for x, y in ((a, b), (b, a)):
                key = (tuple(self.clusters[x].tolist()), tuple(self.clusters[y].tolist()))
                if init is not None and key in init and init[key].shape == (K,) * len(s):
                    self.msg[(x, y)] = init[key].copy()
                else:
                    self.msg[(x, y)] = np.full((K,) * len(s), 1.0 / K ** len(s))
        self.sepof = {}
        for a, b, s in self.edges:
            self.sepof[(a, b)] = s
            self.sepof[(b, a)] = s

    def _incoming(self, a: int, skip: int | None) -> np.ndarray:
        s = self.clusters[a]
        p = self.pot[a]
        for (x, y), m in self.msg.items():
            if y == a and x != skip:
                p = p * expand(m, self.sepof[(x, y)], s)
        return p

    def run(self, tol: float = 1e-10, max_iter: int = 2000):
        for it in range(1, max_iter + 1):
            change = 0.0
            for a, b, _ in self.edges:
                for x, y in ((a, b), (b, a)):
                    s = self.clusters[x]
                    sp = self.sepof[(x, y)]
                    p = self._incoming(x, skip=y)
                    ax = tuple(k for k, v in enumerate(s.tolist()) if v not in set(sp.tolist()))
                    new = p.sum(axis=ax)
                    new = new / new.sum()
                    change = max(change, float(np.abs(new - self.msg[(x, y)]).max()))
                    self.msg[(x, y)] = new
            if change <= tol:
                return it, True
        return max_iter, False

    def marginals(self) -> np.ndarray:
        out = np.zeros((self.U.n, K))
        got = np.zeros(self.U.n, dtype=bool)
        for a, s in enumerate(self.clusters):
            p = self._incoming(a, skip=None)
            p = p / p.sum()
            for k, v in enumerate(s.tolist()):
                if not got[v]:
                    out[v] = p.sum(axis=tuple(j for j in range(len(s)) if j != k))
                    got[v] = True
        return out

    def state(self) -> dict:
        return {(tuple(self.clusters[x].tolist()), tuple(self.clusters[y].tolist())): m for (x, y), m in self.msg.items()}


def block_segments(n: int, layout: str) -> list[list[int]]:
    """One axis of a block partition: ``block2`` {0,1}, {2,3}, ... (a last single row on an odd
    side), ``block2s`` the same shifted by one ({0}, {1,2}, {3,4}, ...), ``block2m`` as block2
    with an odd side's last row merged into the block before it ({..., {n-3, n-2, n-1}})."""
    if layout == "block2s":
        return [[0]] + [list(range(a, min(n, a + 2))) for a in range(1, n, 2)]
    segs = [list(range(a, min(n, a + 2))) for a in range(0, n, 2)]
    if layout == "block2m" and len(segs) > 1 and len(segs[-1]) == 1:
        last = segs.pop()
        segs[-1] = segs[-1] + last
    return segs


def block_product_messages(G: list[list[np.ndarray]], qs: list[np.ndarray]) -> list[np.ndarray]:
    """Messages of F = prod_u sum_B G_uB(x_B) to each block B given the cavities q of the others
    (unnormalised), by the subset convolution of :func:`dp_messages` with blocks as positions:
    h_B(T) = E_{q_B}[prod_{u in T} G_uB], m_B(x) = sum_T prod_{u in T} G_uB(x) (*_{C != B} h_C)(U \\ T).
    O(|B| 3^n + 2^n sum_B |X_B|) for n units."""
    n, m = len(G), len(qs)
    full = (1 << n) - 1
    P = []
    for a in range(m):
        t = np.ones((1 << n, len(qs[a])))
        for T in range(1, 1 << n):
            low = (T & -T).bit_length() - 1
            t[T] = t[T & (T - 1)] * G[low][a]
        P.append(t)
    h = [P[a] @ qs[a] for a in range(m)]
    out = []
    for a, rest in enumerate(_leave_one_out(h, n)):
        out.append((P[a] * rest[full ^ np.arange(1 << n)][:, None]).sum(axis=0))
    return out


class BlockBP:
    """Loopy BP over 2x2 block super-variables (``block2``).

    The grid's cells are partitioned into the blocks {2a, 2a+1} x {2b, 2b+1} (clipped at the
    border, so an odd side gives 2x1, 1x2 and 1x1 blocks); a block's variable X_B is the joint
    state of its cells' L (3^4 = 81 states).  The factor graph: one unary potential per block
    (the product of its cells' priors) and, for each unit u, its own mixture factor exactly as
    in ``plain``, f_u(L_N) = sum_j w_j g_u(L_j), now a factor of the blocks its window touches
    (four at most, as a 3x3 window meets two block rows and two block columns).  Being a sum,
    f_u splits over blocks, f_u(X) = sum_B G_uB(X_B) with G_uB(x_B) = sum_{j in N & B} w_j
    g_u(x_j), so its sum-product message to block B given the cavities q_C of the others is
    exact and cheap, without any table over the window:

        m_{u->B}(x_B) ∝ G_uB(x_B) + sum_{C != B} E_{q_C}[G_uC]          O(|blocks of u| 3^4).

    Everything inside one block is then exact (the short loops between the cells of a block
    and two units that both touch it are absorbed into X_B); loops remain between blocks.
    Sequential schedule, from the previous step's messages (keyed as ``plain``'s), to a
    largest change of a normalised message of 1e-10; marginals of a cell from its block's
    belief.  Memory: a belief of 3^4 per block and a message of 3^4 per (unit, block touched)
    here, though each such message is G_uB plus a constant, so one number per (unit, block)
    and the unit's (w, g) would do.

    ``merge=True`` (``block2merged``): one factor per host cell, F_c = prod of its units'
    mixtures (the ``merged`` factor), whose messages to its blocks are exact by
    :func:`block_product_messages` (a message of 3^4 per (cell, block), no longer one number).
    ``layout`` chooses the partition (:func:`block_segments`): ``block2``, ``block2s`` (shifted
    by one cell) or ``block2m`` (an odd side's last row and column merged into the blocks
    before them, so 5x5 gets 2x3 and 3x3 blocks: a diagnostic, not a small method).
    """

    def __init__(self, U: Units, init: dict | None = None, layout: str = "block2", merge: bool = False):
        self.U = U
        rows, cols = U.rows, U.cols
        blocks: list[list[int]] = []
        for rs in block_segments(rows, layout):
            for cs in block_segments(cols, layout):
                blocks.append([r * cols + c for r in rs for c in cs])
        self.blocks = blocks
        self.bid = np.empty(U.n, dtype=int)
        self.pos = np.empty(U.n, dtype=int)
        for b, cells in enumerate(blocks):
            for p, i in enumerate(cells):
                self.bid[i], self.pos[i] = b, p
        # the cell states of every block state (K^m, m), first cell the slowest
        self.states = [np.array(list(itertools.product(range(K), repeat=len(cells)))) for cells in blocks]
        logp = np.log(U.prior)
        self.unary = [logp[S].sum(axis=1) for S in self.states]
        # per factor (a unit, or with ``merge`` all the units of one host cell): the blocks it
        # touches and, per unit, G_uB over each of those blocks' states
        self.factors: list[tuple[Any, list[int], list[list[np.ndarray]]]] = []
        count: dict[tuple[int, float], int] = {}
        groups: dict[Any, list] = {}
        for c, idx, w, g in U.units:
            if merge:
                key: Any = ("c", c)
            else:
                kind = (c, round(float(w.max()), 6))
                k = count.get(kind, 0)
                count[kind] = k + 1
                key = ("u", kind, k)
            groups.setdefault(key, []).append((idx, w, g))
        for key, us in groups.items():
            bs = sorted({int(self.bid[j]) for idx, _, _ in us for j in idx.tolist()})
            G = []
            for idx, w, g in us:
                per = []
                for b in bs:
                    t = np.zeros(len(self.states[b]))
                    for j, wj in zip(idx.tolist(), w.tolist()):
                        if self.bid[j] == b:
                            t = t + wj * g[self.states[b][:, self.pos[j]]]
                    per.append(t)
                G.append(per)
            self.factors.append((key, bs, G))
        self.msg: list[list[np.ndarray]] = []
        for key, bs, G in self.factors:
            prev = None if init is None else init.get(key)
            if prev is not None and len(prev) == len(bs) and all(
                    len(p) == len(self.states[b]) for p, b in zip(prev, bs)):
                self.msg.append([p.copy() for p in prev])
            else:
                self.msg.append([np.full(len(self.states[b]), 1.0 / len(self.states[b])) for b in bs])
        self.logb = [u.copy() for u in self.unary]
        for (_, bs, _), ms in zip(self.factors, self.msg):
            for b, m in zip(bs, ms):
                self.logb[b] += np.log(m)

    def run(self, tol: float = 1e-10, max_iter: int = 2000, damping: float = 0.0):
        for it in range(1, max_iter + 1):
            change = 0.0
            for (_, bs, G), ms in zip(self.factors, self.msg):
                qs = []
                for a, b in enumerate(bs):
                    cav = self.logb[b] - np.log(ms[a])
                    q = np.exp(cav - cav.max())
                    qs.append(q / q.sum())
                if len(G) == 1:  # one unit: m_B = G_B + sum_{C != B} E_qC[G_C]
                    E = np.array([float(q @ t) for q, t in zip(qs, G[0])])
                    tot = float(E.sum())
                    news = [t + (tot - e) for t, e in zip(G[0], E)]
                else:
                    news = block_product_messages(G, qs)
                for a, b in enumerate(bs):
                    new = news[a] / news[a].sum()
                    old = ms[a]
                    if damping:
                        new = np.exp((1 - damping) * np.log(new) + damping * np.log(old))
                        new /= new.sum()
                    change = max(change, float(np.abs(new - old).max()))
                    self.logb[b] += np.log(new) - np.log(old)
                    ms[a] = new
            if change <= tol:
                return it, True
        return max_iter, False

    def marginals(self) -> np.ndarray:
        out = np.zeros((self.U.n, K))
        for b, cells in enumerate(self.blocks):
            p = np.exp(self.logb[b] - self.logb[b].max())
            p /= p.sum()
            S = self.states[b]
            for a, i in enumerate(cells):
                out[i] = np.bincount(S[:, a], weights=p, minlength=K)
        return out

    def state(self) -> dict:
        return {key: [m.copy() for m in ms] for (key, _, _), ms in zip(self.factors, self.msg)}


def grid_windows(rows: int, cols: int) -> list[frozenset]:
    """The maximal radius-1 windows of a grid (those inside no other window)."""
    windows = set()
    for r in range(rows):
        for c in range(cols):
            windows.add(frozenset(rr * cols + cc for rr in range(max(0, r - 1), min(rows, r + 2))
                                  for cc in range(max(0, c - 1), min(cols, c + 2))))
    return sorted((w for w in windows if not any(w < o for o in windows)), key=lambda w: sorted(w))


def pair_regions(rows: int, cols: int) -> set[frozenset]:
    """Every pair of 8-adjacent cells (sides and diagonals) of a grid."""
    out = set()
    for r in range(rows):
        for c in range(cols):
            for dr, dc in ((0, 1), (1, -1), (1, 0), (1, 1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < rows and 0 <= cc < cols:
                    out.add(frozenset((r * cols + c, rr * cols + cc)))
    return out


def _marg(t: np.ndarray, scope: tuple, sub: tuple) -> np.ndarray:
    keep = set(sub)
    return t.sum(axis=tuple(a for a, v in enumerate(scope) if v not in keep))


class KikuchiGBP:
    """Parent-to-child generalised BP (Yedidia, Freeman & Weiss 2005) on the cluster-variation
    region graph whose largest regions are the maximal windows: every non-empty intersection of
    regions is a region, counting numbers c_R = 1 - sum of c_S over the regions S containing R,
    an edge from each region to each largest region inside it.  Each region holds every factor
    (prior of a cell, F_c) whose scope lies in it.  Messages m_{P->C}(x_C) in the log domain,
    damped (0.5) when undamped ones do not settle."""

    def __init__(self, U: Units, init: dict | None = None, damping: float = 0.0, drop_zero: bool = True,
                 pairs: bool = False, close: bool = False):
        self.U, self.damping = U, damping
        regs = set(grid_windows(U.rows, U.cols))
        # ``pairs``: the maximal windows, every pair of 8-adjacent cells, every cell (``close``
        # also adds the windows' intersections, as ``kikuchi``: a check of the pair regions)
        if pairs:
            regs |= pair_regions(U.rows, U.cols) | {frozenset([i]) for i in range(U.n)}
        while not pairs or close:
            new = {a & b for a in regs for b in regs if a != b and a & b} - regs
            if not new:
                break
            regs |= new
        self.regions = sorted(regs, key=lambda r: (-len(r), sorted(r)))
        self.count: dict[frozenset, int] = {}
        for R in self.regions:
            self.count[R] = 1 - sum(self.count[S] for S in self.regions if R < S and S in self.count)
        if drop_zero:  # regions of counting number 0 add nothing to the free energy
            self.regions = [R for R in self.regions if self.count[R] != 0]
        self.children = {R: [C for C in self.regions if C < R and not any(C < Q < R for Q in self.regions)]
                         for R in self.regions}
        self.edges = [(P, C) for P in self.regions for C in self.children[P]]
        self.desc = {R: {S for S in self.regions if S < R} for R in self.regions}
        E = {R: self.desc[R] | {R} for R in self.regions}
        self.E = E
        factors = [((i,), np.log(U.prior)) for i in range(U.n)]
        if pairs:  # each F_c into one maximal window (maxscope): no region below a window holds one
            for f in maxscope_factors(U):
                factors.append((tuple(f.scope.tolist()), np.log(f.t)))
        else:
            for c, (scope, t) in cell_tables(U).items():
                factors.append((tuple(scope.tolist()), t))
        self.factors = factors
        self.scope = {R: tuple(sorted(R)) for R in self.regions}
        self.logpsi = {}
        for R in self.regions:
            sc = self.scope[R]
            t = np.zeros((K,) * len(sc))
            for fs, ft in factors:
                if set(fs) <= R:
                    t = t + expand(ft, np.array(fs), np.array(sc))
            self.logpsi[R] = np.array(np.broadcast_to(t, (K,) * len(sc)))  # a writable copy
        # per edge: the messages multiplied in (N) and divided out (D) in its update
        self.N, self.D = {}, {}
        for P, C in self.edges:
            EP, EC = E[P], E[C]
            self.N[(P, C)] = [(I, J) for I, J in self.edges if J in EP - EC and I not in EP]
            self.D[(P, C)] = [(I, J) for I, J in self.edges if I in EP - EC and J in EC and (I, J) != (P, C)]
        self.msg = {}
        for P, C in self.edges:
            key = (self.scope[P], self.scope[C])
            if init is not None and key in init:
                self.msg[(P, C)] = init[key].copy()
            else:
                self.msg[(P, C)] = np.zeros((K,) * len(C))

    def _ex(self, m: np.ndarray, C, R) -> np.ndarray:
        return expand(m, np.array(self.scope[C]), np.array(self.scope[R]))

    def run(self, tol: float = 1e-10, max_iter: int = 3000):
        for it in range(1, max_iter + 1):
            change = 0.0
            for P, C in self.edges:
                sP, sC = self.scope[P], self.scope[C]
                t = self.logpsi[P] - self._ex(self.logpsi[C], C, P)
                for I, J in self.N[(P, C)]:
                    t = t + self._ex(self.msg[(I, J)], J, P)
                mx = t.max()
                new = np.log(_marg(np.exp(t - mx), sP, sC))
                for I, J in self.D[(P, C)]:
                    new = new - self._ex(self.msg[(I, J)], J, C)
                new = new - new.max()
                old = self.msg[(P, C)]
                if self.damping:
                    new = (1 - self.damping) * new + self.damping * old
                    new = new - new.max()
                pn, po = np.exp(new), np.exp(old)
                d = float(np.abs(pn / pn.sum() - po / po.sum()).max())
                if not np.isfinite(d):
                    return it, False
                change = max(change, d)
                self.msg[(P, C)] = new
            if change <= tol:
                return it, True
        return max_iter, False

    def belief(self, R) -> np.ndarray:
        t = self.logpsi[R].copy()
        for I, J in self.edges:
            if J in self.E[R] and I not in self.E[R]:
                t = t + self._ex(self.msg[(I, J)], J, R)
        p = np.exp(t - t.max())
        return p / p.sum()

    def marginals(self) -> np.ndarray:
        out = np.zeros((self.U.n, K))
        for i in range(self.U.n):
            R = min((R for R in self.regions if i in R), key=len)
            out[i] = _marg(self.belief(R), self.scope[R], (i,))
        return out

    def state(self) -> dict:
        return {(self.scope[P], self.scope[C]): m for (P, C), m in self.msg.items()}


def run_method(method: str, U: Units, init: dict | None, check=None):
    """Converged marginals of one method, from the previous step's messages; (marginals, state, sweeps)."""
    if method in ("kikuchi", "pairs"):
        g = KikuchiGBP(U, init, pairs=method == "pairs")
        it, ok = g.run()
        if not ok:
            g = KikuchiGBP(U, init, damping=0.5, pairs=method == "pairs")
            it, ok = g.run()
            if not ok:
                raise RuntimeError(f"parent-to-child GBP ({method}) did not converge")
        return g.marginals(), g.state(), it
    if method in ("block2", "block2s", "block2m", "block2merged"):
        layout, merge = ("block2", True) if method == "block2merged" else (method, False)
        bb = BlockBP(U, init, layout=layout, merge=merge)
        it, ok = bb.run()
        if not ok:
            bb = BlockBP(U, init, layout=layout, merge=merge)
            it, ok = bb.run(damping=0.5, max_iter=5000)
            if not ok:
                raise RuntimeError("block BP did not converge")
        return bb.marginals(), bb.state(), it
    if method == "gbp":
        cg = ClusterGraphBP(U, init)
        it, ok = cg.run()
        if not ok:
            raise RuntimeError("cluster-graph BP did not converge")
        return cg.marginals(), cg.state(), it
    factors = {"plain": plain_factors, "merged": merged_factors, "maxscope": maxscope_factors}[method](U)
    bp = BP(U.n, U.prior, factors, init)
    it, ok = bp.run(check=check if method == "merged" else None)
    if not ok:
        bp2 = BP(U.n, U.prior, factors, init)
        it, ok = bp2.run(damping=0.5, max_iter=5000)
        if not ok:
            raise RuntimeError(f"{method} BP did not converge")
        bp = bp2
    return bp.marginals(), bp.state(), it


METHODS = ("plain", "merged", "maxscope", "block2", "block2merged", "gbp", "kikuchi")


# ------------------------------------------------------------------ missions
def collect_missions(seeds: int, sizes: list[int], planners: list[str]) -> list[dict]:
    """Replay every mission of step_gain_accuracy.py; per step with an observation, its Units and logged change."""
    from step_gain_accuracy import BUDGETS, grid_mission

    from consistency import tiled_evidence
    from geoplan.simulate import run_mission

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            mission = grid_mission(Path(tmp), n, BUDGETS.get(n, 14.0))
            for planner in planners:
                for seed in range(seeds):
                    options = {"samples": 3} if planner == "greedy" else None
                    result = run_mission(mission, planner, seed=seed, options=options)
                    steps = []
                    logged_prev = 0.0
                    for i, step in enumerate(result.log["steps"]):
                        logged = step["information_gain"]
                        if result.observations[i] is None:
                            continue
                        tiled, ev = tiled_evidence(mission.model, n, n, result.observations[: i + 1])
                        steps.append({"step": i + 1, "action": step["action"], "logged": logged - logged_prev,
                                      "units": units_from_evidence(mission.model, tiled, ev),
                                      "obs": i + 1})
                        logged_prev = logged
                    out.append({"n": n, "planner": planner, "seed": seed, "steps": steps,
                                "h0": result.log["initial_entropy"], "observations": result.observations,
                                "model": None})
                    print(f"  collected {n}x{n} {planner} seed {seed}: {len(steps)} steps", file=sys.stderr, flush=True)
    return out


def random_world(model, n: int, rng: np.random.Generator):
    """A world drawn from the model on an n x n grid; evidence revealed cell by cell (list of Units)."""
    T = model_tables(model)
    tiled = model.tile(n, n)
    L = rng.choice(K, size=n * n, p=T["L"])
    per_cell = []
    for r in range(n):
        for c in range(n):
            items = []
            idx, w = tiled.window("R", (r, c))
            for _ in range(int(rng.integers(1, 4))):
                j = idx[rng.choice(len(idx), p=w)]
                R = rng.choice(K, p=T["R"][L[j[0] * n + j[1]]])
                lr = np.ones(K)
                for F, Z in (("F_circularity", "Z_circularity"), ("F_size", "Z_size"), ("F_colour", "Z_colour")):
                    f = rng.choice(K, p=T[F][R])
                    z = rng.choice(K, p=T[Z][f])
                    lr = lr * (T[F] @ T[Z][:, z])
                items.append(_unit((r, c), n, idx, w, T["R"] @ lr))
            if rng.random() < 0.5:
                idb, wb = tiled.window("B", (r, c))
                j = idb[rng.choice(len(idb), p=wb)]
                b = rng.choice(K, p=T["B"][L[j[0] * n + j[1]]])
                u = rng.choice(K, p=T["U"][b])
                items.append(_unit((r, c), n, idb, wb, T["B"] @ T["U"][:, u]))
            per_cell.append(items)
    order = rng.permutation(n * n)
    steps = []
    acc: list = []
    for k in order:
        acc = acc + per_cell[k]
        steps.append(Units(n, n, T["L"], list(acc)))
    return steps


# ------------------------------------------------------------------ evaluation
def evaluate(missions: list[dict], methods, threshold: float, label: str, check_dp: int, truth_logged: bool):
    stats: dict[str, dict[str, Any]] = {
        m: {"diffs": [], "worst": (0.0, "-"), "beyond": [], "final_err": [], "sweeps": [], "time": 0.0} for m in methods}
    if truth_logged:
        stats["engine log"] = {"diffs": [], "worst": (0.0, "-"), "beyond": [], "final_err": [], "sweeps": [], "time": 0.0}
    dp_checked = [0, 0.0]

    def check(f, cav, new):
        if dp_checked[0] >= check_dp * 50:
            return
        got = dp_messages(f.units, f.scope, cav)
        dp_checked[1] = max(dp_checked[1], float(np.abs(got - new).max()))
        dp_checked[0] += 1

    t_exact = 0.0
    for ms in missions:
        where = f"{ms['n']}x{ms['n']} {ms['planner']} seed {ms['seed']}"
        n2 = ms["n"] ** 2
        h_prev: dict[str, float | None] = {m: None for m in methods}
        init: dict[str, Any] = {m: None for m in methods}
        h0 = 0.0
        ex_prev: float | None = None
        for si, st in enumerate(ms["steps"]):
            record = not (si == 0 and ms.get("skip_first"))
            U = st["units"]
            t0 = time.process_time()
            ex = exact_marginals(U) if U.n <= 9 else exact_marginals_contract(U)
            t_exact += time.process_time() - t0
            h_ex = sum(entropy_bits(p) for p in ex)
            if ex_prev is None:
                h0 = ms.get("h0") or n2 * entropy_bits(U.prior)
                ex_prev = h0
            d_exact = ex_prev - h_ex
            for m in methods:
                t0 = time.process_time()
                marg, init[m], it = run_method(m, U, init[m], check=check)
                stats[m]["time"] += time.process_time() - t0
                stats[m]["sweeps"].append(it)
                h = sum(entropy_bits(p) for p in marg)
                prev = h_prev[m]
                hp = h0 if prev is None else prev
                d = abs((hp - h) - d_exact)
                if record:
                    _record(stats[m], d, f"{where} step {st['step']}", threshold, hp - h, d_exact)
                h_prev[m] = h
                st.setdefault("marg", {})[m] = marg
            if truth_logged:
                d = abs(st["logged"] - d_exact)
                _record(stats["engine log"], d, f"{where} step {st['step']}", threshold, st["logged"], d_exact)
            ex_prev = h_ex
            st["exact"] = ex
        if ms["steps"]:
            last = ms["steps"][-1]
            for m in methods:
                stats[m]["final_err"].append(np.abs(last["marg"][m] - last["exact"]).ravel())
    print(f"\n## {label}\n")
    print("| method | steps | max step difference (bits) | at | steps beyond | mean step diff "
          "| final marginal error mean | max | sweeps mean/max | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for m, s in stats.items():
        diffs = np.array(s["diffs"])
        fe = np.concatenate(s["final_err"]) if s["final_err"] else np.array([np.nan])
        sw = np.array(s["sweeps"]) if s["sweeps"] else np.array([0])
        print(f"| {m} | {len(diffs)} | {diffs.max():.4f} | {s['worst'][1]} | {len(s['beyond'])} | {diffs.mean():.5f} "
              f"| {np.nanmean(fe):.5f} | {np.nanmax(fe):.4f} | {sw.mean():.1f}/{sw.max()} | {s['time']:.1f} |")
    for m, s in stats.items():
        for line in s["beyond"]:
            print(f"  {m}: {line}")
    if dp_checked[0]:
        print(f"\nDP messages of F_c checked against the full table on {dp_checked[0]} factor updates: "
              f"largest difference {dp_checked[1]:.2e}")
    print(f"exact enumeration: CPU {t_exact:.1f} s")
    return stats


def _record(s, d, where, threshold, got, exact):
    s["diffs"].append(d)
    if d > s["worst"][0]:
        s["worst"] = (d, where)
    if d > threshold:
        s["beyond"].append(f"{where}: {got:+.4f} against exact {exact:+.4f} (difference {d:.4f})")


def check_against_pgmpy(missions: list[dict], count: int) -> None:
    """The brute-force marginals against pgmpy's variable elimination on the expanded network."""
    from consistency import exact_target_marginals, tiled_evidence
    import knowledge

    model = knowledge.load(str(ROOT / "domains" / "mars"))
    worst, done = 0.0, 0
    rng = np.random.default_rng(0)
    cand = [(ms, st) for ms in missions for st in ms["steps"]]
    for k in rng.choice(len(cand), size=min(count, len(cand)), replace=False):
        ms, st = cand[int(k)]
        tiled, ev = tiled_evidence(model, ms["n"], ms["n"], ms["observations"][: st["obs"]])
        ref = exact_target_marginals(tiled, ev)["L"]
        worst = max(worst, float(np.abs(ref - exact_marginals(st["units"])).max()))
        done += 1
    print(f"brute force against pgmpy variable elimination on {done} mission steps: largest difference {worst:.2e}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--sizes", default="2,3")
    ap.add_argument("--planners", default="random,greedy")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--threshold", type=float, default=0.01)
    ap.add_argument("--worlds4", type=int, default=5, help="random 4x4 worlds (0: none)")
    ap.add_argument("--world-sizes", default="4", help="grid sides of the random worlds (exact by contraction)")
    ap.add_argument("--world-methods", default=None, help="methods on the random worlds (default: --methods)")
    ap.add_argument("--check-pgmpy", type=int, default=6, help="mission steps checked against pgmpy")
    ap.add_argument("--check-dp", type=int, default=20, help="merged factor updates checked against the DP (x50)")
    ap.add_argument("--cache", default=None, help="pickle of the collected missions (written if missing)")
    ap.add_argument("--no-missions", action="store_true")
    ap.add_argument("--pair-steps", default=None,
                    help="on the random worlds, compare only these steps (each with the step before it), e.g. 18,36")
    args = ap.parse_args(argv)
    print(f"load average at start (1/5/15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} cores")
    cpu0, wall0 = time.process_time(), time.perf_counter()
    methods = args.methods.split(",")
    if not args.no_missions:
        if args.cache and Path(args.cache).exists():
            missions = pickle.loads(Path(args.cache).read_bytes())
        else:
            missions = collect_missions(args.seeds, [int(x) for x in args.sizes.split(",")], args.planners.split(","))
            if args.cache:
                Path(args.cache).write_bytes(pickle.dumps(missions))
        print(f"missions collected: CPU {time.process_time() - cpu0:.1f} s, wall {time.perf_counter() - wall0:.1f} s")
        if args.check_pgmpy:
            check_against_pgmpy(missions, args.check_pgmpy)
        for n in sorted({ms["n"] for ms in missions}):
            for planner in args.planners.split(","):
                sub = [ms for ms in missions if ms["n"] == n and ms["planner"] == planner]
                if sub:
                    evaluate(sub, methods, args.threshold, f"{n}x{n} {planner}, {len(sub)} missions",
                             args.check_dp, truth_logged=True)
        evaluate(missions, methods, args.threshold, f"all {len(missions)} missions", 0, truth_logged=True)
    if args.worlds4:
        import knowledge

        model = knowledge.load(str(ROOT / "domains" / "mars"))
        for size in (int(x) for x in args.world_sizes.split(",")):
            rng = np.random.default_rng(4 if size == 4 else 1000 + size)
            worlds = []
            for w in range(args.worlds4):
                steps = random_world(model, size, rng)
                if args.pair_steps:
                    for k in (int(x) for x in args.pair_steps.split(",")):
                        worlds.append({"n": size, "planner": "world", "seed": w, "h0": None, "skip_first": True,
                                       "steps": [{"step": j, "units": steps[j - 1], "logged": 0.0} for j in (k - 1, k)]})
                    continue
                worlds.append({"n": size, "planner": "world", "seed": w, "h0": None,
                               "steps": [{"step": k + 1, "units": u, "logged": 0.0} for k, u in enumerate(steps)]})
            evaluate(worlds, (args.world_methods or args.methods).split(","), args.threshold,
                     f"random {size}x{size} worlds drawn from the model ({args.worlds4}, evidence revealed cell by cell)",
                     0, truth_logged=False)
    from _report import timing

    print(f"\n{timing((cpu0, wall0))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
