"""Camera footprints: which sub-cells a remote sensor sees from a pose.

A footprint is a rectangle in sub-cells: ``along`` sub-cells along the heading, ``across``
sub-cells across it (centred on the heading line), starting ``offset`` sub-cells ahead of
the centre of the rover's cell, turned with the heading.  A sub-cell is seen when its
centre lies inside the turned rectangle (edges included), which also decides the diagonal
headings.  Sub-cells are ``(sx, sy)`` on the sub-grid of ``subgrid`` x ``subgrid`` sub-cells per
cell; sub-cell (sx, sy) lies in cell (sx // subgrid, sy // subgrid).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from .rover import STEPS, Pose

__all__ = ["Footprint", "footprint_subcells", "footprint_corners", "inside_footprint"]


@dataclass(frozen=True)
class Footprint:
    """A rectangular footprint in sub-cells."""

    along: float
    across: float
    offset: float = 0.0


def _frame(pose: Pose, subgrid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    centre = np.array([(pose.x + 0.5) * subgrid, (pose.y + 0.5) * subgrid])
    u = np.array(STEPS[pose.heading], dtype=float)
    u /= np.linalg.norm(u)
    v = np.array([-u[1], u[0]])
    return centre, u, v


def footprint_corners(pose: Pose, fp: Footprint, subgrid: int) -> np.ndarray:
    """The four corners of the turned rectangle in sub-grid coordinates, shape (4, 2)."""
    c, u, v = _frame(pose, subgrid)
    a0, a1, h = fp.offset, fp.offset + fp.along, fp.across / 2.0
    return np.array([c + a0 * u - h * v, c + a1 * u - h * v, c + a1 * u + h * v, c + a0 * u + h * v])


def footprint_subcells(pose: Pose, fp: Footprint, subgrid: int, rows: int, cols: int) -> np.ndarray:
    """Sub-cells seen from ``pose``, clipped to the grid.

    Returns
    -------
    ndarray of int64, shape (n, 2)
        ``(sx, sy)`` of each seen sub-cell, sorted by sy then sx.
    """
    corners = footprint_corners(pose, fp, subgrid)
    lo = np.floor(corners.min(axis=0)).astype(int)
    hi = np.ceil(corners.max(axis=0)).astype(int)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [cols * subgrid, rows * subgrid])
    if np.any(hi <= lo):
        return np.zeros((0, 2), dtype=np.int64)
    sy, sx = np.mgrid[lo[1]:hi[1], lo[0]:hi[0]]
    cand = np.stack([sx.ravel(), sy.ravel()], axis=1).astype(np.int64)
    return cast(np.ndarray, cand[inside_footprint(pose, fp, subgrid, cand)])


def inside_footprint(pose: Pose, fp: Footprint, subgrid: int, subcells: np.ndarray) -> np.ndarray:
    """Whether the centre of each sub-cell ``(sx, sy)`` (shape (n, 2)) lies in the footprint."""
    if len(subcells) == 0:
        return np.zeros(0, dtype=bool)
    c, u, v = _frame(pose, subgrid)
    d = np.asarray(subcells, dtype=float) + 0.5 - c
    a = d @ u
    b = d @ v
    eps = 1e-9
    return cast(np.ndarray, (a >= fp.offset - eps) & (a <= fp.offset + fp.along + eps) & (np.abs(b) <= fp.across / 2.0 + eps))
