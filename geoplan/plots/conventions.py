"""The conventions figure of ``docs/mission.md``: axes, headings and camera footprints.

:func:`plot_conventions` (and :func:`conventions_figure`) draw, in sub-cells, the eight
headings from a cell, the camera footprint for heading 0 and for the diagonal heading 1 with
the sub-cells it sees, from the same functions the simulation uses
(:func:`geoplan.footprint.footprint_corners`, :func:`geoplan.footprint.footprint_subcells`).
It is drawn for the docs only (``benchmarks/docs_figures.py``), never by a mission.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..footprint import Footprint, footprint_corners, footprint_subcells
from ..rover import HEADING_NAMES, STEPS, Pose
from .mission_data import class_colours, heading_vectors
from .mission_draw import _FONT, _figure, _save

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_conventions", "conventions_figure"]


def _subcell_grid(ax: "Axes", x0: float, x1: float, y0: float, y1: float, subgrid: int) -> None:
    """Faint sub-cell lines every 5 sub-cells and cell lines every ``subgrid``."""
    minor = max(1, subgrid // 4)
    for v in np.arange(np.ceil(x0), x1 + 1e-9):
        if v % minor == 0:
            ax.axvline(v, color="#BBBBBB" if v % subgrid else "#666666", lw=0.3 if v % subgrid else 0.9, zorder=0)
    for v in np.arange(np.ceil(y0), y1 + 1e-9):
        if v % minor == 0:
            ax.axhline(v, color="#BBBBBB" if v % subgrid else "#666666", lw=0.3 if v % subgrid else 0.9, zorder=0)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y1, y0)
    ax.set_aspect("equal")


def _arrow(ax: "Axes", start: np.ndarray, end: np.ndarray, props: dict[str, Any], zorder: float) -> None:
    """An arrow from ``start`` to ``end`` (data coordinates)."""
    ax.annotate("", (float(end[0]), float(end[1])), (float(start[0]), float(start[1])), arrowprops=props,
                zorder=zorder)


def _dimension(ax: "Axes", p: np.ndarray, q: np.ndarray, text: str, normal: np.ndarray, gap: float) -> None:
    """A dimension line from ``p`` to ``q`` drawn ``gap`` along ``normal``, labelled ``text``."""
    a, b = p + gap * normal, q + gap * normal
    _arrow(ax, b, a, dict(arrowstyle="<|-|>", color="#B2182B", lw=1.0, shrinkA=0, shrinkB=0,
                            mutation_scale=8), zorder=8)
    for e in (p, q):
        ax.plot([e[0], e[0] + gap * 1.15 * normal[0]], [e[1], e[1] + gap * 1.15 * normal[1]], color="#B2182B",
                lw=0.6, zorder=8)
    mid = (a + b) / 2 + normal * 4.5
    ax.text(mid[0], mid[1], text, color="#B2182B", fontsize=_FONT, ha="center", va="center", zorder=9,
            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))


def _draw_footprint_case(ax: "Axes", pose: Pose, fp: Footprint, subgrid: int, rows: int, cols: int,
                         show_seen: bool) -> None:
    from matplotlib.patches import Polygon, Rectangle

    corners = footprint_corners(pose, fp, subgrid)
    if show_seen:
        seen = footprint_subcells(pose, fp, subgrid, rows, cols)
        mask = np.zeros((rows * subgrid, cols * subgrid, 4))
        mask[seen[:, 1], seen[:, 0]] = (*class_colours(1, ("#56B4E9",))[0], 0.55)
        ax.imshow(mask, extent=(0, cols * subgrid, rows * subgrid, 0), origin="upper", interpolation="nearest",
                  zorder=1)
        ax.text(0.97, 0.02, f"blue: the {len(seen)} sub-cells seen", transform=ax.transAxes, fontsize=_FONT - 1,
                color="#0072B2", va="bottom", ha="right")
        ax.add_patch(Polygon(corners, closed=True, facecolor="none", edgecolor="#D55E00", lw=1.6, zorder=3))
    else:
        ax.add_patch(Polygon(corners, closed=True, facecolor="#E69F00", alpha=0.35, edgecolor="none", zorder=3))
        ax.add_patch(Polygon(corners, closed=True, facecolor="none", edgecolor="#D55E00", lw=1.6, zorder=3))
    c = np.array([(pose.x + 0.5) * subgrid, (pose.y + 0.5) * subgrid])
    u = heading_vectors([pose.heading])[0]
    v = np.array([-u[1], u[0]])
    ax.add_patch(Rectangle((pose.x * subgrid, pose.y * subgrid), subgrid, subgrid, facecolor="#DDDDDD",
                           edgecolor="#333333", lw=1.0, zorder=2, alpha=0.8))
    ax.plot(*c, marker="o", color="black", ms=4, zorder=6)
    _arrow(ax, c, c + u * subgrid * 0.45, dict(arrowstyle="-|>", color="black", lw=1.4), zorder=7)
    ax.plot(*np.array([c, c + u * (fp.offset + fp.along)]).T, color="black", lw=0.6, ls=":", zorder=5)
    h = fp.across / 2.0
    _dimension(ax, c + fp.offset * u + h * v, c + (fp.offset + fp.along) * u + h * v, f"along {fp.along:g}", v, 6.0)
    _dimension(ax, c + (fp.offset + fp.along) * u - h * v, c + (fp.offset + fp.along) * u + h * v,
               f"across {fp.across:g}", u, 6.0)
    _dimension(ax, c, c + fp.offset * u, f"offset {fp.offset:g}", v, h + 6.0)


def plot_conventions(path: str | Path, footprint: Footprint = Footprint(50, 40, 10), subgrid: int = 20) -> None:
    """Write the conventions figure of ``docs/mission.md``: the axes and the eight headings
    (left), the camera footprint for heading 0 (middle) and for the diagonal heading 1 with
    the sub-cells it sees (right), in sub-cells (defaults: the Mars mission's 50 x 40
    footprint, offset 10, 20 sub-cells per cell)."""
    _save(conventions_figure(footprint, subgrid), path)


def conventions_figure(footprint: Footprint = Footprint(50, 40, 10), subgrid: int = 20) -> "Figure":
    """The figure of :func:`plot_conventions`."""
    rows, cols = 6, 6
    pose0, pose1 = Pose(0, 1, 0), Pose(0, 3, 1)
    ext0, ext1 = _extent([pose0], footprint, subgrid), _extent([pose1], footprint, subgrid)
    ratio = [1.0] + [float((hi[0] - lo[0]) / (hi[1] - lo[1])) for lo, hi in (ext0, ext1)]
    fig = _figure(14.0, 5.4)
    fig.subplots_adjust(left=0.04, right=0.99, top=0.84, bottom=0.1, wspace=0.16)
    ax, bx, cx = fig.subplots(1, 3, gridspec_kw={"width_ratios": ratio})
    _draw_headings(ax)
    for a, pose, (lo, hi), seen in ((bx, pose0, ext0, False), (cx, pose1, ext1, True)):
        _draw_footprint_case(a, pose, footprint, subgrid, rows, cols, show_seen=seen)
        _subcell_grid(a, lo[0], hi[0], lo[1], hi[1], subgrid)
        a.set_xlabel(f"sx (sub-cells, east; {subgrid} per cell)", fontsize=_FONT)
        a.set_ylabel(f"sy (sub-cells, south; {subgrid} per cell)", fontsize=_FONT)
        a.tick_params(labelsize=_FONT - 1)
        a.set_xticks(np.arange(lo[0], hi[0] + 1, subgrid))
        a.set_yticks(np.arange(lo[1], hi[1] + 1, subgrid))
    bx.set_title(f"camera footprint, heading 0 (E)\nrover in cell ({pose0.x}, {pose0.y})", fontsize=_FONT + 1)
    cx.set_title(f"camera footprint, heading 1 (NE)\nrover in cell ({pose1.x}, {pose1.y})", fontsize=_FONT + 1)
    _zoom_corner(cx, pose1, footprint, subgrid, rows, cols)
    return fig


def _draw_headings(ax: "Axes") -> None:
    """A 5 x 5 block of cells with the eight headings from the middle one."""
    from matplotlib.patches import Rectangle

    ax.set_xlim(-0.2, 5.2)
    ax.set_ylim(5.2, -0.2)
    ax.set_aspect("equal")
    for k in range(6):
        ax.axhline(k, color="#CCCCCC", lw=0.6, zorder=0)
        ax.axvline(k, color="#CCCCCC", lw=0.6, zorder=0)
    ax.set_xticks(range(6))
    ax.set_yticks(range(6))
    ax.xaxis.tick_top()
    ax.xaxis.set_label_position("top")
    ax.set_xlabel("x (cells, east) \u2192", fontsize=_FONT + 1)
    ax.set_ylabel("\u2190 y (cells, south)", fontsize=_FONT + 1)
    ax.tick_params(labelsize=_FONT - 1)
    centre = np.array([2.5, 2.5])
    ax.add_patch(Rectangle((2, 2), 1, 1, facecolor="#DDDDDD", edgecolor="#333333", lw=1.0, zorder=1))
    vec = heading_vectors(range(8))
    for h in range(8):
        d = np.array(STEPS[h], dtype=float)
        _arrow(ax, centre, centre + d * 0.92, dict(arrowstyle="-|>", color="#0072B2", lw=1.5), zorder=3)
        lab = centre + d * 0.92 + vec[h] * 0.42
        ax.text(lab[0], lab[1], f"{h} {HEADING_NAMES[h]}\n({STEPS[h][0]:+d}, {STEPS[h][1]:+d})", ha="center",
                va="center", fontsize=_FONT - 0.5, color="#0072B2", zorder=4,
                bbox=dict(boxstyle="round,pad=0.12", fc="white", ec="none", alpha=0.85))
    note = "heading: number, name, (dx, dy) of one step;\ncounter-clockwise from east, +1 turn = 45\u00b0 left"
    ax.text(2.5, 4.6, note, ha="center", va="center", fontsize=_FONT - 1)
    ax.text(0.08, 0.3, "cell (0, 0)", fontsize=_FONT - 1.5, color="#555555")
    ax.set_title("axes and headings", fontsize=_FONT + 1, pad=22)


def _zoom_corner(ax: "Axes", pose: Pose, fp: Footprint, subgrid: int, rows: int, cols: int,
                 half: float = 5.0) -> None:
    """An inset of the footprint's westmost corner, sub-cell by sub-cell: a sub-cell is seen
    when its centre (dot) lies inside the rectangle."""
    from matplotlib.patches import Polygon, Rectangle

    corners = footprint_corners(pose, fp, subgrid)
    corner = corners[int(np.argmin(corners[:, 0]))]
    x0, y0 = np.floor(corner - half)
    x1, y1 = x0 + 2 * half + 1, y0 + 2 * half + 1
    ins = ax.inset_axes((0.02, 0.69, 0.28, 0.28))
    seen = {(int(a), int(b)) for a, b in footprint_subcells(pose, fp, subgrid, rows, cols)}
    for sx in range(int(x0), int(x1)):
        for sy in range(int(y0), int(y1)):
            inside = (sx, sy) in seen
            ins.add_patch(Rectangle((sx, sy), 1, 1, facecolor="#56B4E9" if inside else "white", edgecolor="#AAAAAA",
                                    lw=0.4, alpha=0.8 if inside else 1.0, zorder=1))
            ins.plot(sx + 0.5, sy + 0.5, marker="o", ms=1.8, color="#0072B2" if inside else "#999999", zorder=3)
    ins.add_patch(Polygon(corners, closed=True, facecolor="none", edgecolor="#D55E00", lw=1.4, zorder=2))
    ins.set_xlim(x0, x1)
    ins.set_ylim(y1, y0)
    ins.set_aspect("equal")
    ins.set_xticks([])
    ins.set_yticks([])
    ins.set_title("one sub-cell per square", fontsize=_FONT - 1.5, pad=2)
    ax.indicate_inset_zoom(ins, edgecolor="#333333", lw=0.8)


def _extent(poses: Sequence[Pose], fp: Footprint, subgrid: int, margin: float = 12.0) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (sub-cells) showing the rover's cell and its footprint from each pose, on cell lines."""
    pts = [footprint_corners(p, fp, subgrid) for p in poses]
    pts += [np.array([[p.x * subgrid, p.y * subgrid], [(p.x + 1) * subgrid, (p.y + 1) * subgrid]]) for p in poses]
    allp = np.vstack(pts)
    lo = np.floor((allp.min(axis=0) - margin) / subgrid) * subgrid
    hi = np.ceil((allp.max(axis=0) + margin) / subgrid) * subgrid
    return np.maximum(lo, 0.0), hi
