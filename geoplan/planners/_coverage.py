"""Compiled footprint geometry: the coverage look-ahead of the ``lookahead`` planner, and the
sub-cells of each footprint at each heading for the compiled rollouts (:func:`footprint_offsets`).

A footprint view's value is estimated from geometry alone: the sum, over the sub-cells in
view that no view has searched yet (the rover's map, then the views before it on the same
path), of a weight per location cell (the cell's current target entropy, normalised).  The
search tries every sequence of up to ``depth`` footprint actions from a pose and returns the
best discounted sum; sub-cells marked along a sequence are unmarked when it backs up.  Only
geometry and one array of weights are read: no belief update, so it costs microseconds per
view.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from knowledge._jit import njit

from ..rover import STEPS

__all__ = ["view_value", "best_continuation", "footprint_offsets"]

_STEPS = np.array(STEPS, dtype=np.int64)


#: the columns of a row of :func:`footprint_offsets`: the sub-cell's column and row counted from
#: the rover cell's first sub-cell, its cell's column and row counted from the rover's cell, and
#: 1 if it is the centre sub-cell (``sub // 2``, ``sub // 2``) of its cell
OFF_SX, OFF_SY, OFF_CX, OFF_CY, OFF_MID = 0, 1, 2, 3, 4


@njit(cache=True)
def _offsets(along: float, across: float, off: float, sub: int, h: int, out: np.ndarray) -> int:
    """The sub-cells of the footprint ``(along, across, off)`` from cell (0, 0) at heading h, in
    the order the rollouts visit them (rows of sub-cells from the top, each from the left), into
    ``out`` (rows of OFF_* columns); returns their number, or -1 if ``out`` is too short.

    The test is the rollouts' (geoplan.footprint's eps).  Its dx and dy are half-integers,
    exact in floating point wherever the rover is, so the footprint of a rover in cell (x, y)
    is this one shifted by (x sub, y sub) sub-cells, sub-cell for sub-cell."""
    cx = 0.5 * sub
    cy = 0.5 * sub
    ux = float(_STEPS[h, 0])
    uy = float(_STEPS[h, 1])
    nrm = math.sqrt(ux * ux + uy * uy)
    ux /= nrm
    uy /= nrm
    vx, vy = -uy, ux
    a0, a1, hw = off, off + along, across / 2.0
    eps = 1e-9
    x0 = cx + a0 * ux - hw * vx
    x1 = cx + a1 * ux - hw * vx
    x2 = cx + a1 * ux + hw * vx
    x3 = cx + a0 * ux + hw * vx
    y0 = cy + a0 * uy - hw * vy
    y1 = cy + a1 * uy - hw * vy
    y2 = cy + a1 * uy + hw * vy
    y3 = cy + a0 * uy + hw * vy
    # the rectangle's bounding box, one sub-cell wider on every side (the test decides)
    lo_x = int(math.floor(min(min(x0, x1), min(x2, x3)))) - 1
    hi_x = int(math.ceil(max(max(x0, x1), max(x2, x3)))) + 1
    lo_y = int(math.floor(min(min(y0, y1), min(y2, y3)))) - 1
    hi_y = int(math.ceil(max(max(y0, y1), max(y2, y3)))) + 1
    mid = sub // 2
    n = 0
    for sy in range(lo_y, hi_y):
        dy = sy + 0.5 - cy
        for sx in range(lo_x, hi_x):
            dx = sx + 0.5 - cx
            aa = dx * ux + dy * uy
            bb = dx * vx + dy * vy
            if aa >= a0 - eps and aa <= a1 + eps and abs(bb) <= hw + eps:
                if n == out.shape[0]:
                    return -1
                out[n, OFF_SX] = sx
                out[n, OFF_SY] = sy
                out[n, OFF_CX] = sx // sub
                out[n, OFF_CY] = sy // sub
                out[n, OFF_MID] = 1 if sx % sub == mid and sy % sub == mid else 0
                n += 1
    return n


@functools.lru_cache(maxsize=32)
def _offsets_cached(fp: tuple[tuple[float, float, float], ...], sub: int) -> tuple[np.ndarray, np.ndarray]:
    cap = max([int(math.ceil((a + 2.0) * (c + 2.0))) + 8 for a, c, _ in fp] + [1])
    offs = np.zeros((len(fp), 8, cap, 5), dtype=np.int64)
    counts = np.zeros((len(fp), 8), dtype=np.int64)
    for s, (along, across, off) in enumerate(fp):
        if along <= 0.0 or across <= 0.0:  # not a footprint sensor
            continue
        for h in range(8):
            n = _offsets(along, across, off, sub, h, offs[s, h])
            if n < 0:  # more lattice points than a convex rectangle can hold: never
                raise AssertionError(f"footprint {fp[s]} holds more than {cap} sub-cells")
            counts[s, h] = n
    offs.setflags(write=False)
    counts.setflags(write=False)
    return offs, counts


def footprint_offsets(fp: np.ndarray, sub: int) -> tuple[np.ndarray, np.ndarray]:
    """Each footprint's sub-cells at each heading, relative to the rover's cell (see
    :func:`_offsets`): ``offs`` (sensors, 8, n_max, 5) and ``counts`` (sensors, 8), for the rows
    ``(along, across, offset)`` of ``fp`` (rows of zeros: not a footprint sensor, count 0).
    Computed once per footprint and subgrid (cached); the arrays are read-only."""
    key = tuple((float(a), float(c), float(o)) for a, c, o in np.asarray(fp, dtype=float).reshape(-1, 3))
    return _offsets_cached(key, int(sub))


@njit(cache=True)
def _view(x: int, y: int, h: int, fp: np.ndarray, searched: np.ndarray, weight: np.ndarray, sub: int, rows: int,
          cols: int, mark: bool, flips: np.ndarray, n_f: int) -> tuple[float, int]:
    """Value of the footprint ``fp = (along, across, offset)`` from pose (x, y, h): the summed
    weight of its unsearched sub-cells.  With ``mark`` they are marked searched and appended
    to ``flips`` (flat indices) from ``n_f``; returns (value, new n_f)."""
    # the rectangle and its test as _offsets writes them (the rollouts read the offsets, shifted
    # to the rover's cell); this one sums weights over the bounding box instead.  Both keep
    # geoplan.footprint's eps (tests/test_planners_plus.py checks this one).
    along, across, off = fp[0], fp[1], fp[2]
    cx = (x + 0.5) * sub
    cy = (y + 0.5) * sub
    ux = float(_STEPS[h, 0])
    uy = float(_STEPS[h, 1])
    nrm = math.sqrt(ux * ux + uy * uy)
    ux /= nrm
    uy /= nrm
    vx, vy = -uy, ux
    a0, a1, hw = off, off + along, across / 2.0
    eps = 1e-9
    x0 = cx + a0 * ux - hw * vx
    x1 = cx + a1 * ux - hw * vx
    x2 = cx + a1 * ux + hw * vx
    x3 = cx + a0 * ux + hw * vx
    y0 = cy + a0 * uy - hw * vy
    y1 = cy + a1 * uy - hw * vy
    y2 = cy + a1 * uy + hw * vy
    y3 = cy + a0 * uy + hw * vy
    lo_x = max(int(math.floor(min(min(x0, x1), min(x2, x3)))), 0)
    hi_x = min(int(math.ceil(max(max(x0, x1), max(x2, x3)))), cols * sub)
    lo_y = max(int(math.floor(min(min(y0, y1), min(y2, y3)))), 0)
    hi_y = min(int(math.ceil(max(max(y0, y1), max(y2, y3)))), rows * sub)
    width = cols * sub
    total = 0.0
    for sy in range(lo_y, hi_y):
        dy = sy + 0.5 - cy
        ady = dy * uy
        bdy = dy * vy
        wrow = sy // sub
        for sx in range(lo_x, hi_x):
            if searched[sy, sx]:
                continue
            dx = sx + 0.5 - cx
            aa = dx * ux + ady
            bb = dx * vx + bdy
            if aa >= a0 - eps and aa <= a1 + eps and abs(bb) <= hw + eps:
                total += weight[wrow, sx // sub]
                if mark:
                    searched[sy, sx] = True
                    flips[n_f] = sy * width + sx
                    n_f += 1
    return total, n_f


@njit(cache=True)
def view_value(x: int, y: int, h: int, fp: np.ndarray, searched: np.ndarray, weight: np.ndarray, sub: int) -> float:
    """The value of one view (nothing marked)."""
    rows = searched.shape[0] // sub
    cols = searched.shape[1] // sub
    flips = np.empty(0, dtype=np.int64)
    v, _ = _view(x, y, h, fp, searched, weight, sub, rows, cols, False, flips, 0)
    return v


@njit(cache=True)
def _rate(gain: float, cost: float) -> float:
    """gain / cost, as :func:`geoplan.planners.greedy_plus.gain_rate`."""
    if cost > 0.0:
        return gain / cost
    return math.inf if gain > 0.0 else 0.0


@njit(cache=True)
def best_continuation(x: int, y: int, h: int, depth: int, discount: float, searched: np.ndarray, weight: np.ndarray,
                      sub: int, obstacles: np.ndarray, turn: np.ndarray, adv: np.ndarray, fps: np.ndarray,
                      use: np.ndarray, acost: np.ndarray, left: float, g0: float, c0: float, rate: float,
                      pad: float) -> tuple[float, float]:
    """The continuation of up to ``depth`` footprint actions from pose (x, y, h) with the best
    information rate ``(g0 + rate * V) / (c0 + C)``: ``V`` is the path's discounted sum of view
    values, ``C`` its cost (``acost`` per action), padded by ``pad`` per step short of
    ``depth`` (a path blocked early is charged as a full one).  Actions are those with
    ``use[b]`` (motion ``turn[b]``, ``adv[b]``, footprint ``fps[b]``) whose running cost stays
    within ``left``.  Among paths of equal rate the larger ``V`` wins, so with one cost per
    action the search returns the best ``V`` and ``C = depth * pad``.  ``searched`` is
    changed during the search and restored before returning.  Returns (V, C): (0,
    depth * pad) when no path exists or ``depth`` is 0."""
    best_v = 0.0
    best_c = depth * pad
    if depth <= 0:
        return best_v, best_c
    best_s = _rate(g0, c0 + best_c)
    rows = searched.shape[0] // sub
    cols = searched.shape[1] // sub
    n_a = turn.shape[0]
    # the most sub-cells one view marks, times depth: the undo journal
    most = 0
    for b in range(n_a):
        if use[b]:
            most = max(most, int(math.ceil((fps[b, 0] + 2.0) * (fps[b, 1] + 2.0))))
    flips = np.empty(most * depth + 1, dtype=np.int64)
    # explicit stack: per level, the pose, the next action to try, the value and cost so far
    # and the journal position before the level's view
    px = np.empty(depth + 1, dtype=np.int64)
    py = np.empty(depth + 1, dtype=np.int64)
    ph = np.empty(depth + 1, dtype=np.int64)
    nxt = np.zeros(depth + 1, dtype=np.int64)
    val = np.zeros(depth + 1)
    cst = np.zeros(depth + 1)
    mark = np.zeros(depth + 1, dtype=np.int64)
    px[0], py[0], ph[0] = x, y, h
    lev = 0
    n_f = 0
    flat = searched.reshape(-1)
    while lev >= 0:
        b = nxt[lev]
        if b >= n_a:
            # level exhausted: back up, undoing the view that led here
            lev -= 1
            if lev >= 0:
                start = mark[lev + 1]
                for q in range(start, n_f):
                    flat[flips[q]] = False
                n_f = start
            continue
        nxt[lev] = b + 1
        if not use[b]:
            continue
        c_path = cst[lev] + acost[b]
        if c_path > left + 1e-9:
            continue
        hh = (ph[lev] + turn[b]) % 8
        xx = px[lev]
        yy = py[lev]
        ok = True
        for st in range(adv[b]):
            xx += _STEPS[hh, 0]
            yy += _STEPS[hh, 1]
            if xx < 0 or yy < 0 or xx >= cols or yy >= rows or obstacles[yy, xx]:
                ok = False
                break
        if not ok:
            continue
        start = n_f
        v, n_f = _view(xx, yy, hh, fps[b], searched, weight, sub, rows, cols, lev + 1 < depth, flips, n_f)
        total = val[lev] + v * discount ** lev
        charged = c_path + (depth - lev - 1) * pad
        score = _rate(g0 + rate * total, c0 + charged)
        if score > best_s or (score == best_s and total > best_v):
            best_s, best_v, best_c = score, total, charged
        if lev + 1 < depth:
            lev += 1
            px[lev], py[lev], ph[lev] = xx, yy, hh
            nxt[lev] = 0
            val[lev] = total
            cst[lev] = c_path
            mark[lev] = start
    for q in range(n_f):
        flat[flips[q]] = False
    return best_v, best_c
