"""Figures of a simulated mission: the true world, the final belief, the scores, a GIF.

``geoplan simulate`` writes them through :func:`geoplan.report.write_mission_outputs`:

- :func:`plot_truth`: the true target map beside the map of instances (rocks) coloured by
  their true class (the paper's Fig. 4);
- :func:`plot_belief`: the final belief (colour = most probable class, opacity = certainty),
  the rover's path, the camera footprints and the local readings;
- :func:`plot_metrics`: information gain and accuracy against the budget spent;
- :func:`animate_belief`: a GIF of the belief evolving step by step.

:func:`plot_conventions` draws the axes, headings and footprint conventions of
``docs/mission.md``.

Every map is drawn in cell coordinates: cell ``(x, y)`` covers ``[x, x + 1] x [y, y + 1]``, x
grows east (right) and y grows south (down, as in an image).  Sub-cell positions are divided
by the sub-grid size.  The geometry (:func:`entropy_alpha`, :func:`belief_rgba`,
:func:`camera_footprints`, :func:`local_readings`, :func:`frame_indices`, ...) is computed by
plain functions so that it can be checked without drawing.  matplotlib is imported only
inside the functions that draw, and never through ``pyplot``: nothing global is changed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from knowledge.inference import accuracy_score
from knowledge.language import CELL, KnowledgeModel

from ..footprint import Footprint, footprint_corners, footprint_subcells
from ..rover import HEADING_NAMES, STEPS, Pose

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..mission import Mission
    from ..simulate import MissionResult

__all__ = [
    # figures
    "plot_truth", "plot_belief", "plot_metrics", "animate_belief", "plot_conventions",
    "truth_figure", "belief_figure", "metrics_figure", "conventions_figure",
    # geometry and data behind them
    "PALETTE", "INSTANCE_PALETTE", "MAX_FRAMES", "FOOTPRINT_GID", "class_colours", "entropy_alpha", "belief_rgba",
    "instance_class", "camera_footprints", "local_readings", "frame_indices", "score_curves",
    "heading_vectors", "label_offsets", "class_boundaries", "CameraView", "LocalReading", "ScoreCurves",
]

#: Colours of the target's classes (colour-blind safe, in state order; repeated beyond 8).
PALETTE = ("#E69F00", "#56B4E9", "#009E73", "#CC79A7", "#0072B2", "#D55E00", "#F0E442", "#999999")
#: Colours of the instances' classes (darker, to stand out as dots on a light ground).
INSTANCE_PALETTE = ("#4D4D4D", "#1F78B4", "#D62728", "#6A3D9A", "#33A02C", "#FF7F00", "#B15928", "#E7298A")
#: The gid of the camera footprints' collection in :func:`belief_figure`.
FOOTPRINT_GID = "camera-footprints"
#: Most frames :func:`animate_belief` draws (longer missions are subsampled).
MAX_FRAMES = 60

_DPI = 120
_GIF_DPI = 100
_FONT = 9.0
_PATH_COLOUR = "#222222"
_FOOTPRINT_COLOUR = "#333333"
_LOCAL_COLOUR = "#B2182B"
_XLABEL = "x (cells, east)"
_YLABEL = "y (cells, south)"


# --------------------------------------------------------------------------------------
# geometry and data


def class_colours(k: int, palette: Sequence[str] = PALETTE) -> np.ndarray:
    """RGB colours of ``k`` classes, shape (k, 3), taken from ``palette`` in order.

    >>> class_colours(2)[0].round(3).tolist()
    [0.902, 0.624, 0.0]
    """
    hexes = [palette[i % len(palette)].lstrip("#") for i in range(k)]
    return np.array([[int(h[j:j + 2], 16) / 255.0 for j in (0, 2, 4)] for h in hexes])


def entropy_alpha(marginals: np.ndarray) -> np.ndarray:
    """Opacity of each belief: ``alpha = 1 - H(b) / H_max`` with ``H_max = log2 K``.

    A certain belief is opaque (1), the uniform belief transparent (0).

    Parameters
    ----------
    marginals : ndarray, shape (..., K)
        Distributions over K states (rows summing to 1).

    Returns
    -------
    ndarray, shape (...)
        In [0, 1]; 1 everywhere when K = 1.

    >>> entropy_alpha(np.array([[1.0, 0.0], [0.5, 0.5]])).tolist()
    [1.0, 0.0]
    """
    m = np.asarray(marginals, dtype=float)
    k = m.shape[-1]
    if k < 2:
        return np.ones(m.shape[:-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -np.where(m > 0, m * np.log2(m), 0.0).sum(axis=-1)
    return np.clip(1.0 - h / np.log2(k), 0.0, 1.0)


def belief_rgba(marginals: np.ndarray, rows: int, cols: int, colours: np.ndarray) -> np.ndarray:
    """The belief map as an RGBA image: the colour of the most probable class, the opacity
    of :func:`entropy_alpha`.

    Parameters
    ----------
    marginals : ndarray, shape (rows * cols, K)
        Target marginals in row-major cell order (``[y * cols + x]``).
    colours : ndarray, shape (K, 3)

    Returns
    -------
    ndarray, shape (rows, cols, 4), indexed ``[y, x]``
    """
    m = np.asarray(marginals, dtype=float).reshape(rows, cols, -1)
    rgba = np.empty((rows, cols, 4))
    rgba[..., :3] = colours[m.argmax(axis=-1)]
    rgba[..., 3] = entropy_alpha(m)
    return rgba


def instance_class(model: KnowledgeModel) -> tuple[str, str] | None:
    """The instance plate and variable the truth figure colours the instances by.

    The first instance plate that has one, and on it the first variable that is not an
    observable and has a parent on the cell plate (for Mars: plate ``rock``, variable ``R``).
    None when no plate has such a variable.
    """
    for plate in model.instance_plates:
        for name in model.on_plate(plate):
            v = model.variables[name]
            if v.role != "observable" and any(model.variables[p].plate == CELL for p in v.parents):
                return plate, name
    return None


def heading_vectors(headings: Sequence[int] | np.ndarray) -> np.ndarray:
    """Unit vectors ``(dx, dy)`` of headings on the map (y south), shape (n, 2).

    >>> heading_vectors([0, 2]).tolist()
    [[1.0, 0.0], [0.0, -1.0]]
    """
    v = np.array([STEPS[int(h)] for h in headings], dtype=float).reshape(-1, 2)
    return v / np.linalg.norm(v, axis=1, keepdims=True).clip(min=1e-12)


def class_boundaries(grid: np.ndarray) -> np.ndarray:
    """The cell edges between cells of different classes, as segments in cell coordinates.

    Parameters
    ----------
    grid : ndarray of int, shape (rows, cols)
        Classes indexed ``[y, x]``.

    Returns
    -------
    ndarray, shape (n, 2, 2)
        ``[[x0, y0], [x1, y1]]`` of each unit edge.

    >>> class_boundaries(np.array([[0, 1]])).tolist()
    [[[1.0, 0.0], [1.0, 1.0]]]
    """
    g = np.asarray(grid)
    ys, xs = np.nonzero(g[:, 1:] != g[:, :-1])  # vertical edges at x = xs + 1
    vert = [[[x + 1.0, y + 0.0], [x + 1.0, y + 1.0]] for y, x in zip(ys, xs)]
    ys, xs = np.nonzero(g[1:, :] != g[:-1, :])  # horizontal edges at y = ys + 1
    horiz = [[[x + 0.0, y + 1.0], [x + 1.0, y + 1.0]] for y, x in zip(ys, xs)]
    return np.array(vert + horiz, dtype=float).reshape(-1, 2, 2)


@dataclass(frozen=True)
class CameraView:
    """A footprint reading: the step it was taken at (1-based), the pose and the corners of
    its footprint in cell coordinates, shape (4, 2)."""

    step: int
    pose: Pose
    corners: np.ndarray


@dataclass(frozen=True)
class LocalReading:
    """A local reading: the step, the sensor, the cell centre ``(x, y)`` in cell coordinates
    and the text of the states read (``"U=high"``, readings joined by ``", "``)."""

    step: int
    sensor: str
    xy: tuple[float, float]
    text: str


def camera_footprints(result: "MissionResult", mission: "Mission") -> list[CameraView]:
    """Every footprint reading of the mission, from the pose after its step.

    The corners are those of :func:`geoplan.footprint.footprint_corners` divided by the
    sub-grid size (cell coordinates).
    """
    out = []
    for i, obs in enumerate(result.observations):
        if obs is None or obs.sensor not in mission.sensors:
            continue
        spec = mission.sensors[obs.sensor]
        if spec.kind != "footprint" or spec.footprint is None:
            continue
        pose = result.path[i + 1]
        out.append(CameraView(i + 1, pose, footprint_corners(pose, spec.footprint, mission.subgrid) / mission.subgrid))
    return out


def local_readings(result: "MissionResult", mission: "Mission") -> list[LocalReading]:
    """Every local (cell) reading of the mission with the names of the states read."""
    model = mission.model
    out = []
    for i, obs in enumerate(result.observations):
        if obs is None or not obs.cell_values:
            continue
        row, col = obs.cell
        text = ", ".join(f"{var}={model.variables[var].states[v]}" for var, v in obs.cell_values.items())
        out.append(LocalReading(i + 1, obs.sensor, (col + 0.5, row + 0.5), text))
    return out


def frame_indices(n: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Which of ``n`` belief snapshots to draw: all of them, or ``max_frames`` evenly spaced
    ones that include the first and the last.

    >>> frame_indices(5).tolist()
    [0, 1, 2, 3, 4]
    >>> frame_indices(11, 3).tolist()
    [0, 5, 10]
    """
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    if n <= max_frames:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max(max_frames, 2))).astype(np.int64))


@dataclass(frozen=True)
class ScoreCurves:
    """The scores of a mission after each step, the prior first (all shape (steps + 1,))."""

    spent: np.ndarray
    gain: np.ndarray
    accuracy: np.ndarray
    sensor: list[str | None]


def score_curves(result: "MissionResult") -> ScoreCurves:
    """Budget spent, information gain and accuracy after each step of ``result.log``.

    Step 0 is the prior: nothing spent, no gain, the accuracy of the prior marginals
    (``result.history[0]``) against the true target map.
    """
    log = result.log
    steps = log["steps"]
    truth = result.world.truth(log["target"]).reshape(-1)
    acc0 = accuracy_score(result.history[0], truth) if result.history else float("nan")
    spent = np.array([0.0] + [log["budget"] - s["budget_left"] for s in steps])
    gain = np.array([0.0] + [s["information_gain"] for s in steps])
    acc = np.array([acc0] + [s.get("accuracy", np.nan) for s in steps])
    sensor = [None] + [s["observation"].get("sensor") for s in steps]
    return ScoreCurves(spent, gain, acc, sensor)


# --------------------------------------------------------------------------------------
# drawing helpers


def _figure(width: float, height: float) -> "Figure":
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _map_axes(ax: "Axes", rows: int, cols: int, title: str) -> None:
    """Cell-coordinate axes: origin upper left, y downwards, equal aspect."""
    ax.set_xlim(0, cols)
    ax.set_ylim(rows, 0)
    ax.set_aspect("equal")
    ax.set_xlabel(_XLABEL, fontsize=_FONT)
    ax.set_ylabel(_YLABEL, fontsize=_FONT)
    ax.set_title(title, fontsize=_FONT + 1)
    ax.tick_params(labelsize=_FONT - 1)


def _draw_boundaries(ax: "Axes", grid: np.ndarray, **style: Any) -> Any:
    from matplotlib.collections import LineCollection

    kw: dict[str, Any] = {"colors": "#333333", "linewidths": 0.8, "alpha": 0.7, "zorder": 2}
    kw.update(style)
    lines = LineCollection(list(class_boundaries(grid)), **kw)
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


def _legend_below(ax: "Axes", handles: list[Any], title: str | None = None, ncol: int | None = None) -> None:
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=ncol or len(handles),
              fontsize=_FONT - 0.5, title=title, title_fontsize=_FONT - 0.5, frameon=False, handlelength=1.2,
              columnspacing=1.2)


def _save(fig: "Figure", path: str | Path, dpi: int = _DPI) -> None:
    fig.savefig(str(path), dpi=dpi)


def _target(result: "MissionResult", mission: "Mission") -> str:
    target = result.log.get("target") or mission.model.targets[0]
    return str(target[0] if isinstance(target, list) else target)  # several targets: the maps show the first


# --------------------------------------------------------------------------------------
# the figures


def truth_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_truth`."""
    model = mission.model
    target = _target(result, mission)
    tvar = model.variables[target]
    colours = class_colours(tvar.card)
    rows, cols = mission.rows, mission.cols
    fig = _figure(10.0, 5.6)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.92, bottom=0.2, wspace=0.22)
    ax, bx = fig.subplots(1, 2)
    ax.imshow(colours[result.world.truth(target)], extent=(0, cols, rows, 0), origin="upper", interpolation="nearest")
    _draw_obstacles(ax, mission)
    _map_axes(ax, rows, cols, f"true {target}, {mission.rows} x {mission.cols} cells")
    _legend_below(ax, _class_handles(tvar.states, colours), title=target)
    found = instance_class(model)
    bx.set_facecolor("#F4F4F4")
    if found is None or found[0] not in result.world.instances:
        bx.text(0.5, 0.5, "the model has no instance plate", ha="center", va="center", transform=bx.transAxes)
        _map_axes(bx, rows, cols, "instances")
    else:
        plate, var = found
        table = result.world.instances[plate]
        ivar = model.variables[var]
        icol = class_colours(ivar.card, INSTANCE_PALETTE)
        xy = (table.pos + 0.5) / mission.subgrid
        # dots of about a fifth of a cell, whatever the grid
        size = (0.2 * 4.3 * 72.0 / max(rows, cols)) ** 2
        bx.scatter(xy[:, 0], xy[:, 1], s=size, c=icol[table.values[var]], marker="o", linewidths=0,
                   rasterized=True)
        _draw_boundaries(bx, result.world.truth(target), zorder=3)
        _draw_obstacles(bx, mission)
        _map_axes(bx, rows, cols, f"{len(table.pos)} {plate} instances by true {var}")
        from matplotlib.lines import Line2D

        edge = Line2D([], [], color="#333333", lw=0.8, alpha=0.7, label=f"{target} borders")
        _legend_below(bx, _class_handles(ivar.states, icol, marker=True) + [edge], title=var)
    return fig


def plot_truth(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the true world: the target map (left) and the instances coloured by their true
    class (right), on the same cell axes (the paper's Fig. 4)."""
    _save(truth_figure(result, mission), path)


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


def _certainty_key(ax: "Axes", names: Sequence[str], colours: np.ndarray) -> None:
    """A key of colour (class) against opacity (certainty)."""
    n = 64
    img = np.ones((len(names), n, 4))
    img[..., :3] = colours[:, None, :]
    img[..., 3] = np.linspace(0.0, 1.0, n)[None, :]
    ax.imshow(img, extent=(0, 1, len(names), 0), aspect="auto", interpolation="nearest")
    ax.set_yticks(np.arange(len(names)) + 0.5)
    ax.set_yticklabels(names, fontsize=_FONT - 0.5)
    ax.set_xticks([0, 0.5, 1])
    ax.set_xticklabels(["0", "0.5", "1"], fontsize=_FONT - 1)
    ax.set_xlabel("certainty 1 - H/H$_{max}$", fontsize=_FONT - 0.5)
    ax.set_title("most probable class", fontsize=_FONT)
    ax.tick_params(length=2)


def belief_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_belief`."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    model = mission.model
    target = _target(result, mission)
    tvar = model.variables[target]
    colours = class_colours(tvar.card)
    rows, cols = mission.rows, mission.cols
    marg = result.history[-1] if result.history else result.belief.marg
    fig = _figure(10.0, 6.6)
    ax = fig.add_axes((0.07, 0.08, 0.58, 0.82))
    kx = fig.add_axes((0.8, 0.72, 0.15, 0.14))
    ax.imshow(belief_rgba(marg, rows, cols, colours), extent=(0, cols, rows, 0), origin="upper",
              interpolation="nearest")
    _draw_obstacles(ax, mission)
    _draw_boundaries(ax, result.world.truth(target), linestyles=(0, (2, 2)), colors="#777777", linewidths=0.7)
    views = camera_footprints(result, mission)
    handles: list[Any] = [Line2D([], [], color="#777777", lw=0.7, ls=(0, (2, 2)), label=f"true {target} borders")]
    if views:
        ax.add_collection(_footprint_collection([v.corners for v in views])).set_gid(FOOTPRINT_GID)
        handles.append(Patch(facecolor="none", edgecolor=_FOOTPRINT_COLOUR, alpha=0.6, lw=0.8,
                             label=f"{'/'.join(n for n, sp in mission.sensors.items() if sp.kind == 'footprint')} "
                                   f"footprint ({len(views)})"))
    handles += _draw_path(ax, result.path)
    readings = local_readings(result, mission)
    _map_axes(ax, rows, cols, f"belief of {target} after {result.log['final']['steps']} steps")
    if readings:
        ends = [(result.path[0].x + 0.5, result.path[0].y + 0.5), (result.path[-1].x + 0.5, result.path[-1].y + 0.5)]
        _draw_local(ax, readings, ends)
        for sensor in dict.fromkeys(r.sensor for r in readings):
            mine = [r for r in readings if r.sensor == sensor]
            names = ", ".join(dict.fromkeys(t.split("=")[0] for r in mine for t in r.text.split(", ")))
            handles.append(Line2D([], [], ls="none", marker="D", ms=6, mfc=_LOCAL_COLOUR, mec="white",
                                  label=f"{sensor} reading ({len(mine)}), labelled {names}"))
    log = result.log
    f = log["final"]
    fig.suptitle(f"{log['planner']} planner, seed {log['seed']}: information gain {f['information_gain']:.1f} bits, "
                 f"accuracy {f['accuracy']:.1f} (uniform {f['uniform_accuracy']:.1f})", fontsize=_FONT + 2)
    _certainty_key(kx, tvar.states, colours)
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.69, 0.6), fontsize=_FONT, frameon=False)
    return fig


def plot_belief(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the final belief (colour = most probable class, opacity = 1 - H/H_max) with the
    true target borders, the rover's path and headings, every camera footprint and every
    local reading labelled with the state read."""
    _save(belief_figure(result, mission), path)


def label_offsets(anchors: np.ndarray, sizes: np.ndarray, avoid: np.ndarray, clear: float = 5.0,
                  gap: float = 4.0) -> np.ndarray:
    """Where to put a text box beside each anchor so that the boxes overlap neither each
    other nor the points to ``avoid`` (the first free of six places: right above, right
    below, left above, left below, above, below; the first one when none is free).

    All in points, y upwards (display orientation).

    Parameters
    ----------
    anchors : ndarray, shape (n, 2)
        The labelled points.
    sizes : ndarray, shape (n, 2)
        Width and height of each label.
    avoid : ndarray, shape (m, 2)
        Points (markers) no label may cover, each a square of half-side ``clear``.

    Returns
    -------
    ndarray, shape (n, 2)
        Offset of each label's lower-left corner from its anchor.

    >>> label_offsets(np.array([[0.0, 0.0]]), np.array([[10.0, 5.0]]), np.array([[8.0, 6.0]])).tolist()
    [[4.0, -9.0]]
    """
    boxes: list[np.ndarray] = [np.array([p[0] - clear, p[1] - clear, p[0] + clear, p[1] + clear])
                               for p in np.asarray(avoid, dtype=float).reshape(-1, 2)]
    out = np.zeros((len(anchors), 2))
    for i, ((x, y), (w, h)) in enumerate(zip(np.asarray(anchors, dtype=float), np.asarray(sizes, dtype=float))):
        cands = [(gap, gap), (gap, -gap - h), (-gap - w, gap), (-gap - w, -gap - h), (-w / 2, gap + clear),
                 (-w / 2, -gap - clear - h)]
        choice = cands[0]
        for dx, dy in cands:
            box = np.array([x + dx, y + dy, x + dx + w, y + dy + h])
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in boxes):
                choice = (dx, dy)
                break
        out[i] = choice
        boxes.append(np.array([x + choice[0], y + choice[1], x + choice[0] + w, y + choice[1] + h]))
    return out


def _draw_local(ax: "Axes", readings: Sequence[LocalReading], avoid: Sequence[tuple[float, float]] = ()) -> None:
    """Markers at the cells of local readings, each cell labelled once with every reading
    taken there (in step order), the labels placed clear of each other and of ``avoid``
    (data coordinates)."""
    xy = np.array([r.xy for r in readings])
    ax.plot(xy[:, 0], xy[:, 1], ls="none", marker="D", ms=6, mfc=_LOCAL_COLOUR, mec="white", mew=0.8, zorder=8)
    by_cell: dict[tuple[float, float], list[str]] = {}
    for r in readings:
        by_cell.setdefault(r.xy, []).append(r.text.split("=", 1)[-1] if r.text.count("=") == 1 else r.text)
    texts = [", ".join(t) for t in by_cell.values()]
    font = _FONT - 1.5
    ax.apply_aspect()
    to_pt = 72.0 / ax.figure.dpi
    anchors = ax.transData.transform(np.array(list(by_cell), dtype=float).reshape(-1, 2)) * to_pt
    others = ax.transData.transform(np.vstack([xy, np.asarray(avoid, dtype=float).reshape(-1, 2)])) * to_pt
    sizes = np.array([(0.62 * font * len(t) + 2.0, font * 1.25) for t in texts]).reshape(-1, 2)
    offsets = label_offsets(anchors, sizes, others)
    for (x, y), text, off in zip(by_cell, texts, offsets):
        ax.annotate(text, (x, y), xytext=(float(off[0]), float(off[1])), textcoords="offset points", fontsize=font,
                    color=_LOCAL_COLOUR, zorder=9, fontweight="bold", ha="left", va="bottom",
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))


def metrics_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_metrics`."""
    sc = score_curves(result)
    log = result.log
    names = [n for n in mission.sensors if any(s == n for s in sc.sensor)]
    mcol = {n: c for n, c in zip(names, class_colours(len(names), ("#0072B2", "#B2182B", "#009E73", "#E69F00")))}
    fig = _figure(10.0, 4.6)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.86, bottom=0.14, wspace=0.25)
    ax, bx = fig.subplots(1, 2)
    for a, y, label in ((ax, sc.gain, "information gain (bits)"), (bx, sc.accuracy, "accuracy (sum of P(true class))")):
        a.plot(sc.spent, y, color=_PATH_COLOUR, lw=1.2, zorder=2)
        a.plot(sc.spent[:1], y[:1], ls="none", marker="o", ms=5, mfc="white", mec=_PATH_COLOUR, label="prior",
               clip_on=False, zorder=3)
        for n in names:
            sel = np.array([s == n for s in sc.sensor])
            a.plot(sc.spent[sel], y[sel], ls="none", marker="o", ms=3.5, color=mcol[n], label=f"after a {n} reading",
                   zorder=3)
        a.set_xlabel("budget spent", fontsize=_FONT)
        a.set_ylabel(label, fontsize=_FONT)
        a.set_xlim(0, max(float(log["budget"]), float(sc.spent.max()), 1e-9))
        a.grid(True, lw=0.4, alpha=0.5)
        a.tick_params(labelsize=_FONT - 1)
        a.ticklabel_format(axis="y", useOffset=False, style="plain")  # no offset text above the axes
    uni = log["final"].get("uniform_accuracy")
    if uni is not None:
        bx.axhline(uni, color="#666666", ls="--", lw=1.0, label="uniform belief", zorder=1)
    ax.set_title("information gain", fontsize=_FONT + 1)
    bx.set_title(f"accuracy ({log['grid'][0] * log['grid'][1]} cells)", fontsize=_FONT + 1)
    ax.legend(fontsize=_FONT - 0.5, loc="upper left", frameon=False)
    bx.legend(fontsize=_FONT - 0.5, loc="upper left", frameon=False)
    fig.suptitle(f"{log['mission']}: {log['planner']} planner, seed {log['seed']}, budget {log['budget']:g}",
                 fontsize=_FONT + 2)
    return fig


def plot_metrics(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write information gain (bits) and accuracy against the budget spent, one panel each,
    with the accuracy of the uniform belief dashed."""
    _save(metrics_figure(result, mission), path)


def animate_belief(result: "MissionResult", mission: "Mission", path: str | Path,
                   max_frames: int = MAX_FRAMES, fps: int = 5) -> None:
    """A GIF of the belief after each step (subsampled to ``max_frames``), with the path so
    far, the current pose and the footprints read so far; the last frame is held."""
    from matplotlib.animation import PillowWriter

    target = _target(result, mission)
    tvar = mission.model.variables[target]
    colours = class_colours(tvar.card)
    rows, cols = mission.rows, mission.cols
    frames = frame_indices(len(result.history), max_frames)
    views = camera_footprints(result, mission)
    readings = local_readings(result, mission)
    sc = score_curves(result)
    fig = _figure(5.4, 6.0)
    ax = fig.add_axes((0.12, 0.16, 0.84, 0.76))
    fig.legend(handles=_class_handles(tvar.states, colours), loc="lower center", ncol=tvar.card, frameon=False,
               fontsize=_FONT - 0.5, bbox_to_anchor=(0.54, 0.0), title=f"most probable {target}; faint = uncertain",
               title_fontsize=_FONT - 0.5)
    image = ax.imshow(belief_rgba(result.history[0], rows, cols, colours), extent=(0, cols, rows, 0), origin="upper",
                      interpolation="nearest")
    _draw_obstacles(ax, mission)
    _map_axes(ax, rows, cols, "")
    fps_coll = _footprint_collection([], lw=0.5, alpha=0.35)
    ax.add_collection(fps_coll)
    (current,) = ax.fill([], [], facecolor="#FFFFFF", alpha=0.35, edgecolor="black", lw=1.0, zorder=6)
    (line,) = ax.plot([], [], color=_PATH_COLOUR, lw=1.2, zorder=5)
    (local,) = ax.plot([], [], ls="none", marker="D", ms=4.5, mfc=_LOCAL_COLOUR, mec="white", mew=0.6, zorder=8)
    p0 = result.path[0]
    ax.plot(p0.x + 0.5, p0.y + 0.5, marker="o", ms=6, mfc="white", mec=_PATH_COLOUR, mew=1.4, zorder=7)
    arrow = ax.quiver([p0.x + 0.5], [p0.y + 0.5], [0.0], [0.0], angles="xy", scale_units="xy", scale=1.0,
                      color="black", width=0.008, zorder=9)
    title = ax.set_title("", fontsize=_FONT)
    xy = np.array([(p.x + 0.5, p.y + 0.5) for p in result.path])
    n_steps = len(result.history) - 1
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=_GIF_DPI):
        for k in list(frames) + [int(frames[-1])] * fps:
            k = int(k)
            image.set_data(belief_rgba(result.history[k], rows, cols, colours))
            line.set_data(xy[:k + 1, 0], xy[:k + 1, 1])
            fps_coll.set_verts([v.corners for v in views if v.step <= k])
            last = [v for v in views if v.step == k]
            current.set_xy(last[0].corners if last else np.zeros((0, 2)))
            seen = [r.xy for r in readings if r.step <= k]
            local.set_data([s[0] for s in seen], [s[1] for s in seen])
            pose = result.path[min(k, len(result.path) - 1)]
            arrow.set_offsets([[pose.x + 0.5, pose.y + 0.5]])
            uv = heading_vectors([pose.heading])[0] * 1.2
            arrow.set_UVC([uv[0]], [uv[1]])
            j = min(k, len(sc.spent) - 1)
            title.set_text(f"{result.log['planner']}: step {k}/{n_steps}, budget spent {sc.spent[j]:g}, "
                           f"IG {sc.gain[j]:.1f} bits")
            writer.grab_frame()


# --------------------------------------------------------------------------------------
# the conventions figure of docs/mission.md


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
