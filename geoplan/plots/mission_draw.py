"""The drawing shared by the mission figures: their style, map axes, legends and marks.

The figures themselves are in :mod:`geoplan.plots.mission_maps` (truth, belief, errors, the
animation), :mod:`geoplan.plots.mission_scores` (metrics, sensors) and
:mod:`geoplan.plots.conventions`; this module holds what they have in common: the figure on an
Agg canvas (never ``pyplot``: nothing global is changed), cell-coordinate map axes, obstacles,
class borders and the explored cells' outline, the rover's path, footprints, legends that fit
the figure's width, and the labels of local readings (:func:`label_offsets` places them clear
of each other and of the markers, in display points).  matplotlib is imported only inside the
functions that draw.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..rover import Pose
from .mission_data import (LocalReading, class_boundaries, class_colours, heading_vectors, mask_outline,
                           target_names)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..mission import Mission
    from ..simulate import MissionResult

__all__ = ["FOOTPRINT_GID", "EXPLORED_GID", "ERROR_GID", "label_offsets"]

#: The gid of the last footprint drawn in :func:`belief_figure` (one per footprint sensor).
FOOTPRINT_GID = "last-footprint"
#: The gid of the outline of the explored cells in :func:`belief_figure` and :func:`errors_figure`.
EXPLORED_GID = "explored-outline"
#: The gid of the error image of :func:`errors_figure` (one per target).
ERROR_GID = "error-map"

_DPI = 120
_GIF_DPI = 100
_FONT = 9.0
_PATH_COLOUR = "#222222"
_FOOTPRINT_COLOUR = "#333333"
_LOCAL_COLOUR = "#B2182B"
_EXPLORED_COLOUR = "#111111"
_WRONG_COLOUR = "#C0392B"
_RIGHT_COLOUR = "#E8E8E8"
_SENSOR_PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9")
_XLABEL = "x (cells, east)"
_YLABEL = "y (cells, south)"


def _figure(width: float, height: float, constrained: bool = False) -> "Figure":
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained" if constrained else None)
    FigureCanvasAgg(fig)
    if constrained:
        fig.get_layout_engine().set(w_pad=0.06, h_pad=0.06, wspace=0.04, hspace=0.06)  # type: ignore[union-attr, call-arg]
    return fig


def _map_axes(ax: "Axes", rows: int, cols: int, title: str,
              window: tuple[int, int, int, int] | None = None) -> None:
    """Cell-coordinate axes: origin upper left, y downwards, equal aspect; ``window``
    ``(x0, x1, y0, y1)`` shows only those cells."""
    x0, x1, y0, y1 = window if window is not None else (0, cols, 0, rows)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y1, y0)
    ax.set_aspect("equal")
    ax.set_xlabel(_XLABEL, fontsize=_FONT)
    ax.set_ylabel(_YLABEL, fontsize=_FONT)
    ax.set_title(title, fontsize=_FONT + 1)
    ax.tick_params(labelsize=_FONT - 1)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(nbins=8, integer=True))  # cells are whole numbers
    ax.yaxis.set_major_locator(MaxNLocator(nbins=8, integer=True))


def _draw_boundaries(ax: "Axes", grid: np.ndarray, **style: Any) -> Any:
    return _draw_segments(ax, class_boundaries(grid), **style)


def _draw_segments(ax: "Axes", segments: np.ndarray, **style: Any) -> Any:
    from matplotlib.collections import LineCollection

    kw: dict[str, Any] = {"colors": "#333333", "linewidths": 0.8, "alpha": 0.7, "zorder": 2}
    kw.update(style)
    lines = LineCollection(list(segments), **kw)
    ax.add_collection(lines)
    return lines


def _draw_obstacles(ax: "Axes", mission: "Mission") -> None:
    if mission.obstacles is None or not mission.obstacles.any():
        return
    from matplotlib.patches import Rectangle

    for y, x in zip(*np.nonzero(mission.obstacles)):
        ax.add_patch(Rectangle((x, y), 1, 1, facecolor="#555555", edgecolor="black", hatch="xx", lw=0.5, zorder=3))


def _class_handles(names: Sequence[str], colours: np.ndarray, marker: bool = False) -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if marker:
        return [Line2D([], [], ls="none", marker="o", ms=5, color=c, label=n) for n, c in zip(names, colours)]
    return [Patch(facecolor=c, edgecolor="none", label=n) for n, c in zip(names, colours)]


def _wrap(text: str, width: int = 48) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width)) if len(text) > width else text


def _fit_legend(owner: Any, handles: list[Any], fig: "Figure", title: str | None = None, share: float = 0.96,
                **kw: Any) -> Any:
    """A legend of ``handles`` on ``owner`` (a figure or axes) in as many columns as fit in
    ``share`` of the figure's width (labels and title wrapped when one alone is too wide)."""
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    for h in handles:
        h.set_label(_wrap(str(h.get_label())))
    style = dict(fontsize=_FONT - 0.5, title=_wrap(title, 70) if title else None, title_fontsize=_FONT - 0.5,
                 frameon=False, handlelength=1.3, columnspacing=1.2)
    ncol = int(kw.pop("ncol", len(handles)))
    style.update(kw)
    while True:
        legend = owner.legend(handles=handles, ncol=max(ncol, 1), **style)
        if ncol <= 1 or legend.get_window_extent(renderer).width <= share * fig.bbox.width:
            return legend
        legend.remove()
        ncol -= 1


def _save(fig: "Figure", path: str | Path, dpi: int = _DPI) -> None:
    fig.savefig(str(path), dpi=dpi)


def _target(result: "MissionResult", mission: "Mission") -> str:
    return target_names(result)[0]


def _which(targets: Sequence[str], t: str) -> str:
    """How a panel names its target: nothing more when there is one."""
    return f" ({t}, target {list(targets).index(t) + 1} of {len(targets)})" if len(targets) > 1 else ""


def _draw_path(ax: "Axes", path: Sequence[Pose], arrows: bool = True, lw: float = 1.4) -> list[Any]:
    """The rover's path through cell centres, start and end marked, a heading arrow at each
    distinct pose; returns the legend handles."""
    from matplotlib.lines import Line2D

    xy = np.array([(p.x + 0.5, p.y + 0.5) for p in path])
    ax.plot(xy[:, 0], xy[:, 1], color=_PATH_COLOUR, lw=lw, zorder=5, solid_capstyle="round")
    handles = [Line2D([], [], color=_PATH_COLOUR, lw=lw, label="path")]
    if arrows:
        poses = list(dict.fromkeys(path))
        pxy = np.array([(p.x + 0.5, p.y + 0.5) for p in poses])
        uv = heading_vectors([p.heading for p in poses]) * 0.55
        ax.quiver(pxy[:, 0], pxy[:, 1], uv[:, 0], uv[:, 1], angles="xy", scale_units="xy", scale=1.0,
                  color=_PATH_COLOUR, width=0.0035, headwidth=4.0, headlength=4.0, headaxislength=3.5, zorder=6)
        handles.append(Line2D([], [], ls="none", marker=r"$\rightarrow$", ms=9, color=_PATH_COLOUR, label="heading"))
    ax.plot(*xy[0], marker="o", ms=8, mfc="white", mec=_PATH_COLOUR, mew=1.6, zorder=10, ls="none")
    ax.plot(*xy[-1], marker="s", ms=8, mfc=_PATH_COLOUR, mec="white", mew=1.0, zorder=10, ls="none")
    handles += [Line2D([], [], ls="none", marker="o", ms=7, mfc="white", mec=_PATH_COLOUR, mew=1.6, label="start"),
                Line2D([], [], ls="none", marker="s", ms=7, mfc=_PATH_COLOUR, mec="white", label="end")]
    return handles


def _footprint_collection(corners: Sequence[np.ndarray], lw: float = 0.6, alpha: float = 0.45) -> Any:
    from matplotlib.collections import PolyCollection

    return PolyCollection([c for c in corners], closed=True, facecolors="none", edgecolors=_FOOTPRINT_COLOUR,
                          linewidths=lw, alpha=alpha, zorder=4)


def _explored_handle() -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], color=_EXPLORED_COLOUR, lw=1.6, label="explored cells (outline)")


def _draw_explored(ax: "Axes", mask: np.ndarray) -> None:
    if mask.any():
        _draw_segments(ax, mask_outline(mask), colors=_EXPLORED_COLOUR, linewidths=1.6, alpha=0.95,
                       zorder=4).set_gid(EXPLORED_GID)


def _bottom_legend(fig: "Figure", handles: list[Any]) -> None:
    """A figure legend in the space below the axes, the axes raised to make room (the layout
    is fixed: call after it has been drawn once)."""
    legend = _fit_legend(fig, handles, fig, loc="lower center", bbox_to_anchor=(0.5, 0.005))
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    height = (legend.get_window_extent(renderer).height + 12.0) / fig.bbox.height + 0.01
    # what the axes (with their labels and legends) take from the bottom of the canvas
    boxes = [a.get_tightbbox(renderer) for a in fig.axes]
    low = min(b.y0 for b in boxes if b is not None) / fig.bbox.height
    lift = height - low
    if lift > 0:
        w, h = fig.get_size_inches()
        fig.set_size_inches(w, h * (1 + lift))
        for a in fig.axes:
            p = a.get_position()
            a.set_position((p.x0, (p.y0 + lift) / (1 + lift), p.width, p.height / (1 + lift)))
        for t in fig.texts:
            if t is getattr(fig, "_suptitle", None):
                x, y = t.get_position()
                t.set_position((x, 1 - (1 - y) / (1 + lift)))


def label_offsets(anchors: np.ndarray, sizes: np.ndarray, avoid: np.ndarray, clear: float = 5.0,
                  gap: float = 4.0, bounds: tuple[float, float, float, float] | None = None) -> np.ndarray:
    """Where to put a text box beside each anchor so that the boxes overlap neither each
    other nor the points to ``avoid`` nor leave ``bounds``: the first free place of six near
    ones (right above, right below, left above, left below, above, below), then of rings
    farther out; NaN when none is free (the label is left out).

    All in points, y upwards (display orientation).

    Parameters
    ----------
    anchors : ndarray, shape (n, 2)
        The labelled points.
    sizes : ndarray, shape (n, 2)
        Width and height of each label.
    avoid : ndarray, shape (m, 2)
        Points (markers) no label may cover, each a square of half-side ``clear``.
    bounds : (x0, y0, x1, y1), optional
        The box every label must stay inside.

    Returns
    -------
    ndarray, shape (n, 2)
        Offset of each label's lower-left corner from its anchor (NaN: no room).

    >>> label_offsets(np.array([[0.0, 0.0]]), np.array([[10.0, 5.0]]), np.array([[8.0, 6.0]])).tolist()
    [[4.0, -9.0]]
    """
    boxes: list[np.ndarray] = [np.array([p[0] - clear, p[1] - clear, p[0] + clear, p[1] + clear])
                               for p in np.asarray(avoid, dtype=float).reshape(-1, 2)]
    out = np.full((len(anchors), 2), np.nan)
    for i, ((x, y), (w, h)) in enumerate(zip(np.asarray(anchors, dtype=float), np.asarray(sizes, dtype=float))):
        cands = [(gap, gap), (gap, -gap - h), (-gap - w, gap), (-gap - w, -gap - h), (-w / 2, gap + clear),
                 (-w / 2, -gap - clear - h)]
        for r in (2.0, 3.5, 5.0):
            d = gap * r
            cands += [(d, -h / 2), (-d - w, -h / 2), (-w / 2, d + clear), (-w / 2, -d - clear - h),
                      (d, d), (d, -d - h), (-d - w, d), (-d - w, -d - h)]
        for dx, dy in cands:
            box = np.array([x + dx, y + dy, x + dx + w, y + dy + h])
            if bounds is not None and not (box[0] >= bounds[0] and box[1] >= bounds[1] and box[2] <= bounds[2]
                                           and box[3] <= bounds[3]):
                continue
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in boxes):
                out[i] = (dx, dy)
                boxes.append(box)
                break
    return out


def _draw_local(ax: "Axes", readings: Sequence[LocalReading], avoid: Sequence[tuple[float, float]] = ()) -> int:
    """Markers at the cells of local readings, each cell labelled once with every reading
    taken there (in step order), the labels placed clear of each other, of the markers and of
    ``avoid`` (data coordinates), inside the axes; returns how many labels found no room.

    The sizes of the labels are measured with the renderer (the layout must be fixed)."""
    from matplotlib.text import Text

    xy = np.array([r.xy for r in readings])
    ax.plot(xy[:, 0], xy[:, 1], ls="none", marker="D", ms=6, mfc=_LOCAL_COLOUR, mec="white", mew=0.8, zorder=8)
    x0, x1 = sorted(ax.get_xlim())
    y0, y1 = sorted(ax.get_ylim())
    by_cell: dict[tuple[float, float], list[str]] = {}
    for r in readings:
        if x0 <= r.xy[0] <= x1 and y0 <= r.xy[1] <= y1:
            by_cell.setdefault(r.xy, []).append(r.text.split("=", 1)[-1] if r.text.count("=") == 1 else r.text)
    if not by_cell:
        return 0
    texts = [", ".join(t) for t in by_cell.values()]
    font = _FONT - 1.5
    fig = ax.figure
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    to_pt = 72.0 / fig.dpi
    pad = 2.0  # points around each label (its white box)
    sizes = []
    for t in texts:
        probe = Text(0, 0, t, fontsize=font, fontweight="bold", figure=fig)
        e = probe.get_window_extent(renderer)
        sizes.append((e.width * to_pt + 2 * pad, e.height * to_pt + 2 * pad))
    anchors = ax.transData.transform(np.array(list(by_cell), dtype=float).reshape(-1, 2)) * to_pt
    others = ax.transData.transform(np.vstack([xy, np.asarray(avoid, dtype=float).reshape(-1, 2)])) * to_pt
    box = ax.get_window_extent(renderer)
    bounds = (box.x0 * to_pt + 1, box.y0 * to_pt + 1, box.x1 * to_pt - 1, box.y1 * to_pt - 1)
    offsets = label_offsets(anchors, np.array(sizes).reshape(-1, 2), others, bounds=bounds)
    omitted = 0
    for (x, y), text, off in zip(by_cell, texts, offsets):
        if np.isnan(off).any():
            omitted += 1
            continue
        note = ax.annotate(text, (x, y), xytext=(float(off[0]) + pad, float(off[1]) + pad),
                           textcoords="offset points", fontsize=font, color=_LOCAL_COLOUR, zorder=9,
                           fontweight="bold", ha="left", va="bottom",
                           bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))
        note.set_in_layout(False)
    return omitted


def _sensor_colours(names: Sequence[str]) -> dict[str, np.ndarray]:
    return dict(zip(names, class_colours(len(names), _SENSOR_PALETTE)))
