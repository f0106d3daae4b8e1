"""How the network figures route their links: ``arc3`` curves bent around the nodes, cut at
the node outlines, and the labels placed on them, in inches, without drawing.

A link is matplotlib's ``arc3`` connection, a quadratic Bezier curve; :func:`bend` picks the
bend that crosses the fewest nodes, :func:`_leave` where the curve leaves a node's outline, and
:func:`_place_label` the place on a link where its label meets no node, title or other link.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence, cast

from .network_layout import Box, Shape

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

__all__ = ["bend"]

#: Bends tried for a link, by preference: straight first, then more and more curved.
_BENDS = (0.0, 0.12, -0.12, 0.25, -0.25, 0.4, -0.4, 0.6, -0.6)
#: Largest distance (inches) between the middle of a bent link and the straight line.
_MAX_BOW = 0.8
#: Wider bends, tried only when every bend within ``_MAX_BOW`` runs through a node.
_WIDE_BENDS = (0.12, -0.12, 0.18, -0.18, 0.25, -0.25, 0.32, -0.32, 0.4, -0.4)


def _control(start: tuple[float, float], end: tuple[float, float], rad: float) -> tuple[float, float]:
    """Control point of matplotlib's ``arc3`` connection (a quadratic Bezier curve)."""
    (x1, y1), (x2, y2) = start, end
    return (x1 + x2) / 2 + rad * (y2 - y1), (y1 + y2) / 2 - rad * (x2 - x1)


def _bezier(p0: tuple[float, float], p1: tuple[float, float], p2: tuple[float, float],
            u: float, v: float) -> tuple[float, float]:
    """The blossom b(u, v) of a quadratic Bezier curve: b(t, t) is the point at t, and
    b(t0, t0), b(t0, t1), b(t1, t1) are the control points of the piece between t0 and t1."""
    a, b, c = (1 - u) * (1 - v), (1 - u) * v + u * (1 - v), u * v
    return a * p0[0] + b * p1[0] + c * p2[0], a * p0[1] + b * p1[1] + c * p2[1]


def _arc_points(start: tuple[float, float], end: tuple[float, float], rad: float,
                n: int = 40) -> "np.ndarray":
    """Points along matplotlib's ``arc3`` connection of the given ``rad``, shape (n, 2).

    The arc is the quadratic Bezier curve through ``start`` and ``end`` whose control point
    sits at the midpoint moved by ``rad`` times the segment, turned by -90 degrees.
    """
    import numpy as np

    control = _control(start, end, rad)
    t = np.linspace(0.0, 1.0, n)[:, None]
    p0, p1, p2 = np.array(start), np.array(control), np.array(end)
    return cast(np.ndarray, (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t**2 * p2)


def bend(start: tuple[float, float], end: tuple[float, float], obstacles: Sequence["Shape"],
         ends: Sequence["Shape"] = ()) -> float:
    """The ``arc3`` bend of a link from ``start`` to ``end`` that crosses the fewest obstacles.

    Points of the link inside ``ends`` (the outlines of its own two nodes) do not count; of
    the bends that cross equally few obstacles the straightest wins.  A long link is bent
    at most ``_MAX_BOW`` inches away from the straight line, unless every such bend runs
    through a node: then a wider bend that clears every node is taken if there is one (a
    link drawn through a node would read as a link from that node).
    """
    import numpy as np

    if not obstacles:
        return 0.0
    centre = np.array([o.centre for o in obstacles])
    half = np.array([o.size for o in obstacles]) / 2
    round_ = np.array([o.ellipse for o in obstacles])
    length = math.dist(start, end)

    def hits(rad: float) -> int:
        pts = _arc_points(start, end, rad)
        pts = pts[[not any(e.inside(x, y) for e in ends) for x, y in pts]]
        d = (pts[:, None, :] - centre[None, :, :]) / half[None, :, :]  # (points, obstacles, 2)
        inside = np.where(round_[None, :], (d**2).sum(axis=2) < 1.0, np.abs(d).max(axis=2) < 1.0)
        return int(inside.any(axis=0).sum())

    best, best_hits = 0.0, None
    for rad in _BENDS:
        if abs(rad) * length / 2 > _MAX_BOW:
            continue
        n = hits(rad)
        if best_hits is None or n < best_hits:
            best, best_hits = rad, n
        if n == 0:
            return best
    for rad in _WIDE_BENDS:
        if abs(rad) * length / 2 > _MAX_BOW and hits(rad) == 0:
            return rad
    return best


def _leave(shape: Shape, p0: tuple[float, float], p1: tuple[float, float], p2: tuple[float, float],
           from_start: bool) -> float:
    """The parameter where the curve crosses the outline of ``shape`` (bisection).

    ``shape`` holds the start of the curve (``from_start``) or its end.
    """
    lo, hi = (0.0, 1.0) if from_start else (1.0, 0.0)  # lo inside, hi outside
    for _ in range(30):
        mid = (lo + hi) / 2
        if shape.inside(*_bezier(p0, p1, p2, mid, mid)):
            lo = mid
        else:
            hi = mid
    return hi



def _place_label(points: "np.ndarray", size: tuple[float, float], obstacles: list[Box],
                 lines: Sequence[Box] = ()) -> tuple[float, float]:
    """Where a label of ``size`` goes on the link through ``points``: the point nearest the
    middle whose box meets no obstacle and crosses no other link (``lines``), else the one
    meeting fewest; beside the link (across it) when no point on it is free."""
    import numpy as np

    n = len(points)
    order = sorted(range(int(0.2 * n), int(0.8 * n) + 1), key=lambda i: abs(i - (n - 1) / 2))
    best, best_hits = (float(points[n // 2][0]), float(points[n // 2][1])), None
    for shift in (0.0, 0.6, -0.6, 1.2, -1.2):
        for i in order:
            d = points[min(i + 1, n - 1)] - points[max(i - 1, 0)]
            normal = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-9)
            c = points[i] + shift * size[1] * normal
            box = Box.around((float(c[0]), float(c[1])), size)
            hits = 2 * sum(box.overlaps(o) for o in obstacles) + sum(box.overlaps(b) for b in lines)
            if best_hits is None or hits < best_hits:
                best, best_hits = (float(c[0]), float(c[1])), hits
            if hits == 0:
                return best
    return best
