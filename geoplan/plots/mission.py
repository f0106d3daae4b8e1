"""Figures of a simulated mission: the true world, the final belief, the scores, a GIF.

``geoplan simulate`` writes them through :func:`geoplan.report.write_mission_outputs`:

- :func:`plot_truth`: the true target map beside the map of instances (rocks) coloured by
  their true class (the paper's Fig. 4);
- :func:`plot_belief`: the final belief of each target (colour = most probable class, with
  an opacity floor) beside its certainty, the rover's path, the outline of the explored
  cells, the last footprint and the local readings;
- :func:`plot_errors`: where the most probable class is wrong, and the confusion counts;
- :func:`plot_metrics`: information gain, entropy left, the paper's accuracy and the share of
  cells right against the budget spent;
- :func:`plot_sensors`: readings per sensor and the share of the budget each took;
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
    "plot_truth", "plot_belief", "plot_errors", "plot_metrics", "plot_sensors", "animate_belief",
    "plot_conventions", "truth_figure", "belief_figure", "errors_figure", "metrics_figure", "sensors_figure",
    "conventions_figure",
    # geometry and data behind them
    "PALETTE", "INSTANCE_PALETTE", "MAX_FRAMES", "FOOTPRINT_GID", "EXPLORED_GID", "ERROR_GID", "ALPHA_FLOOR",
    "class_colours", "entropy_alpha", "belief_rgba", "instance_class", "camera_footprints", "local_readings",
    "frame_indices", "score_curves", "heading_vectors", "label_offsets", "class_boundaries", "target_names",
    "error_map", "correct_percent", "confusion", "covered_cells", "mask_outline", "explored_window",
    "sensor_usage", "CameraView", "LocalReading", "ScoreCurves", "SensorUsage",
]

#: Colours of the target's classes (colour-blind safe, in state order; repeated beyond 8).
PALETTE = ("#E69F00", "#56B4E9", "#009E73", "#CC79A7", "#0072B2", "#D55E00", "#F0E442", "#999999")
#: Colours of the instances' classes (darker, to stand out as dots on a light ground).
INSTANCE_PALETTE = ("#4D4D4D", "#1F78B4", "#D62728", "#6A3D9A", "#33A02C", "#FF7F00", "#B15928", "#E7298A")
#: The gid of the last footprint drawn in :func:`belief_figure` (one per footprint sensor).
FOOTPRINT_GID = "last-footprint"
#: The gid of the outline of the explored cells in :func:`belief_figure` and :func:`errors_figure`.
EXPLORED_GID = "explored-outline"
#: The gid of the error image of :func:`errors_figure` (one per target).
ERROR_GID = "error-map"
#: Least opacity of a class colour in the belief maps (the uniform belief), so that colours never wash out.
ALPHA_FLOOR = 0.3
#: Most frames :func:`animate_belief` draws (longer missions are subsampled).
MAX_FRAMES = 60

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


def belief_rgba(marginals: np.ndarray, rows: int, cols: int, colours: np.ndarray,
                floor: float = 0.0) -> np.ndarray:
    """The belief map as an RGBA image: the colour of the most probable class, the opacity
    ``floor + (1 - floor) * certainty`` with the certainty of :func:`entropy_alpha` (a floor
    keeps the class colour readable where the belief is uncertain).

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
    rgba[..., 3] = floor + (1.0 - floor) * entropy_alpha(m)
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
    #: the entropy left, in % of the initial entropy (all targets)
    entropy_left: np.ndarray
    #: % of the cells whose most probable class is the true one (the first target: the
    #: mission's history keeps that target's marginals)
    correct: np.ndarray


def score_curves(result: "MissionResult") -> ScoreCurves:
    """Budget spent, information gain and accuracy after each step of ``result.log``.

    Step 0 is the prior: nothing spent, no gain, the accuracy of the prior marginals
    (``result.history[0]``) against the true target map (NaN with several targets: the
    history keeps the first target's marginals only).  The entropy left is
    ``100 (H0 - gain) / H0``; the share of cells right is :func:`correct_percent` of each
    snapshot of ``result.history`` (the first target's marginals).
    """
    log = result.log
    steps = log["steps"]
    targets = target_names(result)
    # the logged accuracy sums over every target; the history keeps the first target's
    # marginals only, so the prior's accuracy is known for one target alone
    truth = result.world.truth(targets[0]).reshape(-1)
    acc0 = accuracy_score(result.history[0], truth) if result.history and len(targets) == 1 else float("nan")
    spent = np.array([0.0] + [log["budget"] - s["budget_left"] for s in steps])
    gain = np.array([0.0] + [s["information_gain"] for s in steps])
    acc = np.array([acc0] + [s.get("accuracy", np.nan) for s in steps])
    sensor = [None] + [s["observation"].get("sensor") for s in steps]
    h0 = float(log.get("initial_entropy", 0.0))
    left = 100.0 * (h0 - gain) / h0 if h0 > 0 else np.full(len(gain), np.nan)
    truth0 = result.world.truth(targets[0])
    correct = np.array([correct_percent(m, truth0) for m in result.history]) if result.history else np.full(1, np.nan)
    return ScoreCurves(spent, gain, acc, sensor, left, correct)


def target_names(result: "MissionResult") -> list[str]:
    """The targets of the mission's belief, in the model's order (the log names one or a list)."""
    target = result.log.get("target")
    if target is None:
        return list(result.belief.targets)
    return [str(t) for t in target] if isinstance(target, list) else [str(target)]


def error_map(marginals: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Where the most probable class is not the true one.

    Parameters
    ----------
    marginals : ndarray, shape (rows * cols, K)
        Target marginals in row-major cell order.
    truth : ndarray of int, shape (rows, cols)
        The true class of each cell, indexed ``[y, x]``.

    Returns
    -------
    ndarray of bool, shape (rows, cols)

    >>> error_map(np.array([[0.8, 0.2], [0.3, 0.7]]), np.array([[0, 0]])).tolist()
    [[False, True]]
    """
    t = np.asarray(truth)
    m = np.asarray(marginals, dtype=float).reshape(*t.shape, -1)
    return np.asarray(m.argmax(axis=-1) != t)


def correct_percent(marginals: np.ndarray, truth: np.ndarray) -> float:
    """The % of cells whose most probable class is the true one (ties: the first state).

    >>> correct_percent(np.array([[0.8, 0.2], [0.3, 0.7]]), np.array([[0, 0]]))
    50.0
    """
    wrong = error_map(marginals, truth)
    return float(100.0 * (1.0 - wrong.mean())) if wrong.size else float("nan")


def confusion(marginals: np.ndarray, truth: np.ndarray, k: int) -> np.ndarray:
    """Counts of cells by true class (rows) and most probable class (columns), shape (k, k)."""
    t = np.asarray(truth).reshape(-1)
    guess = np.asarray(marginals, dtype=float).reshape(t.size, -1).argmax(axis=-1)
    out = np.zeros((k, k), dtype=np.int64)
    np.add.at(out, (t, guess), 1)
    return out


def covered_cells(result: "MissionResult", mission: "Mission") -> np.ndarray:
    """The cells some reading looked at, shape (rows, cols) indexed ``[y, x]``: every cell
    with a sub-cell inside a footprint (:func:`geoplan.footprint.footprint_subcells` from the
    pose after the step), every cell a footprint read a cell variable of, and the cell of
    every local reading."""
    mask = np.zeros((mission.rows, mission.cols), dtype=bool)
    for i, obs in enumerate(result.observations):
        if obs is None or obs.sensor not in mission.sensors:
            continue
        spec = mission.sensors[obs.sensor]
        if spec.kind == "footprint" and spec.footprint is not None:
            sub = footprint_subcells(result.path[i + 1], spec.footprint, mission.subgrid, mission.rows, mission.cols)
            mask[sub[:, 1] // mission.subgrid, sub[:, 0] // mission.subgrid] = True
        for (row, col), _var, _state in obs.cell_readings:
            mask[row, col] = True
        if obs.cell_values:
            mask[obs.cell] = True
    return mask


def mask_outline(mask: np.ndarray) -> np.ndarray:
    """The outline of the cells in ``mask`` (one line around their union, holes included),
    as unit segments in cell coordinates, shape (n, 2, 2).

    >>> len(mask_outline(np.array([[True, True], [False, False]])))
    6
    """
    m = np.asarray(mask, dtype=bool)
    padded = np.pad(m, 1).astype(np.int8)
    segs = class_boundaries(padded)
    return segs - 1.0


def explored_window(mask: np.ndarray, path: Sequence[Pose], margin: int = 2,
                    largest: float = 0.5) -> tuple[int, int, int, int] | None:
    """The cells ``(x0, x1, y0, y1)`` (ends excluded) around the explored cells and the path,
    ``margin`` cells wider, when that window is at most ``largest`` of the map; None when the
    whole map should be shown.

    >>> m = np.zeros((10, 10), dtype=bool); m[6:8, 6:9] = True
    >>> explored_window(m, [Pose(7, 7, 0)])
    (4, 10, 4, 10)
    """
    rows, cols = mask.shape
    ys, xs = np.nonzero(mask)
    xs = np.r_[xs, [p.x for p in path]].astype(int)
    ys = np.r_[ys, [p.y for p in path]].astype(int)
    if xs.size == 0:
        return None
    x0, x1 = max(0, int(xs.min()) - margin), min(cols, int(xs.max()) + 1 + margin)
    y0, y1 = max(0, int(ys.min()) - margin), min(rows, int(ys.max()) + 1 + margin)
    if (x1 - x0) * (y1 - y0) > largest * rows * cols:
        return None
    return x0, x1, y0, y1


@dataclass(frozen=True)
class SensorUsage:
    """How a mission spent its budget: per sensor (in the mission's order, those used) the
    readings taken and the budget they cost; the budget the motions cost on their own."""

    sensors: list[str]
    readings: list[int]
    spent: list[float]
    motion: float
    budget: float


def sensor_usage(result: "MissionResult", mission: "Mission") -> SensorUsage:
    """Readings per sensor and the budget each took, from the mission log: a step's cost is
    its sensor's cost (``mission.sensors[name].cost``) plus its motion's (the rest)."""
    count: dict[str, int] = {}
    spent: dict[str, float] = {}
    motion = 0.0
    for step in result.log["steps"]:
        name = step["observation"].get("sensor")
        cost = float(step["cost"])
        if name is None:
            motion += cost
            continue
        part = float(mission.sensors[name].cost) if name in mission.sensors else cost
        count[name] = count.get(name, 0) + 1
        spent[name] = spent.get(name, 0.0) + part
        motion += cost - part
    names = [n for n in mission.sensors if n in count] + [n for n in count if n not in mission.sensors]
    return SensorUsage(names, [count[n] for n in names], [spent[n] for n in names], motion,
                       float(result.log["budget"]))


# --------------------------------------------------------------------------------------
# drawing helpers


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


# --------------------------------------------------------------------------------------
# the figures


def truth_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_truth`: one panel per target, then the instances."""
    from matplotlib.lines import Line2D

    model = mission.model
    targets = target_names(result)
    rows, cols = mission.rows, mission.cols
    found = instance_class(model)
    has_instances = found is not None and found[0] in result.world.instances
    n = len(targets) + 1
    fig = _figure(10.0 if n <= 2 else 4.6 * n, 5.6, constrained=True)
    subs = list(np.atleast_1d(fig.subfigures(1, n)))  # type: ignore[arg-type]
    axes = [sub.subplots() for sub in subs]
    for sub, ax, target in zip(subs, axes, targets):
        tvar = model.variables[target]
        colours = class_colours(tvar.card)
        ax.imshow(colours[result.world.truth(target)], extent=(0, cols, rows, 0), origin="upper",
                  interpolation="nearest")
        _draw_obstacles(ax, mission)
        _map_axes(ax, rows, cols, f"true {target}, {rows} x {cols} cells")
        _fit_legend(sub, _class_handles(tvar.states, colours), fig, title=target, share=0.9 / n,
                    loc="outside lower center")
    bx = axes[-1]
    bx.set_facecolor("#F4F4F4")
    if not has_instances:
        bx.text(0.5, 0.5, "the model has no instance plate", ha="center", va="center", transform=bx.transAxes,
                fontsize=_FONT)
        _map_axes(bx, rows, cols, "instances")
    else:
        assert found is not None
        plate, var = found
        table = result.world.instances[plate]
        ivar = model.variables[var]
        icol = class_colours(ivar.card, INSTANCE_PALETTE)
        xy = (table.pos + 0.5) / mission.subgrid
        # dots of about a fifth of a cell, whatever the grid
        size = (0.2 * 4.3 * 72.0 / max(rows, cols)) ** 2
        bx.scatter(xy[:, 0], xy[:, 1], s=size, c=icol[table.values[var]], marker="o", linewidths=0,
                   rasterized=True)
        _draw_boundaries(bx, result.world.truth(targets[0]), zorder=3)
        _draw_obstacles(bx, mission)
        _map_axes(bx, rows, cols, f"{len(table.pos)} {plate} instances by true {var}")
        edge = Line2D([], [], color="#333333", lw=0.8, alpha=0.7, label=f"{targets[0]} borders")
        _fit_legend(subs[-1], _class_handles(ivar.states, icol, marker=True) + [edge], fig, title=var,
                    share=0.9 / n, loc="outside lower center")
    return fig


def plot_truth(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the true world: the target map (one per target) and the instances coloured by
    their true class, on the same cell axes (the paper's Fig. 4)."""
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


def _explored_handle() -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], color=_EXPLORED_COLOUR, lw=1.6, label="explored cells (outline)")


def _draw_explored(ax: "Axes", mask: np.ndarray) -> None:
    if mask.any():
        _draw_segments(ax, mask_outline(mask), colors=_EXPLORED_COLOUR, linewidths=1.6, alpha=0.95,
                       zorder=4).set_gid(EXPLORED_GID)


def belief_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_belief`: per target, the most probable class (left) and the
    certainty (right); the path, the explored cells' outline and the last footprint."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    model = mission.model
    targets = target_names(result)
    rows, cols = mission.rows, mission.cols
    mask = covered_cells(result, mission)
    window = explored_window(mask, result.path)
    # an on-board state (geoplan.onboard.state_result) has no truth: NaN accuracy, no borders
    truth_known = bool(np.isfinite(float(result.log["final"].get("accuracy", np.nan))))
    views = camera_footprints(result, mission)
    readings = local_readings(result, mission)
    wx, wy = (window[1] - window[0], window[3] - window[2]) if window is not None else (cols, rows)
    # two maps of about 4 inches side by side; their height by the window's shape, plus the
    # titles, labels and the class legend of each row
    row_height = float(np.clip(3.4 * wy / wx, 1.6, 6.0)) + 1.3
    fig = _figure(10.0, 0.6 + row_height * len(targets), constrained=True)
    grid = np.array(fig.subplots(len(targets), 2, squeeze=False))
    where = "" if window is None else (f", cells x {window[0]}-{window[1] - 1}, y {window[2]}-{window[3] - 1} "
                                       f"of {rows} x {cols}")
    handles: list[Any] = []
    for i, target in enumerate(targets):
        ax, cx = grid[i]
        tvar = model.variables[target]
        colours = class_colours(tvar.card)
        marg = result.belief.marginals_flat(target)
        ax.imshow(belief_rgba(marg, rows, cols, colours, ALPHA_FLOOR), extent=(0, cols, rows, 0), origin="upper",
                  interpolation="nearest")
        cert = entropy_alpha(np.asarray(marg, dtype=float).reshape(rows, cols, -1))
        image = cx.imshow(cert, extent=(0, cols, rows, 0), origin="upper", interpolation="nearest", cmap="viridis",
                          vmin=0.0, vmax=1.0)
        for a in (ax, cx):
            _draw_obstacles(a, mission)
            _draw_boundaries(a, result.world.truth(target), linestyles=(0, (2, 2)), colors="#555555",
                             linewidths=0.7)
            _draw_explored(a, mask)
        bar = fig.colorbar(image, cax=cx.inset_axes((1.04, 0.0, 0.045, 1.0)))
        bar.set_label("certainty 1 - H/H$_{max}$ (0 uniform, 1 sure)", fontsize=_FONT - 0.5)
        bar.ax.tick_params(labelsize=_FONT - 1)
        _map_axes(ax, rows, cols, f"most probable {target}{where}", window)
        _map_axes(cx, rows, cols, f"certainty of {target}", window)
        fade = f"faded where uncertain: opacity {ALPHA_FLOOR:g} + {1 - ALPHA_FLOOR:g} x certainty"
        legend = ax.legend(handles=_class_handles(tvar.states, colours),
                           title=_wrap(f"most probable {target} ({fade})", 20), loc="upper left",
                           bbox_to_anchor=(1.02, 1.0), fontsize=_FONT - 0.5, title_fontsize=_FONT - 1,
                           frameon=False, handlelength=1.2, alignment="left")
        for text in legend.get_texts():
            text.set_text(_wrap(text.get_text(), 18))
        if i == 0:
            if truth_known:
                handles.append(Line2D([], [], color="#555555", lw=0.7, ls=(0, (2, 2)),
                                      label=f"true {target} borders"))
            handles.append(_explored_handle())
            last = {}
            for v in views:
                last[result.observations[v.step - 1].sensor] = v  # type: ignore[union-attr]
            if last:
                coll = _footprint_collection([v.corners for v in last.values()], lw=1.2, alpha=0.9)
                coll.set_facecolor((1.0, 1.0, 1.0, 0.25))
                coll.set_gid(FOOTPRINT_GID)
                ax.add_collection(coll)
                handles.append(Patch(facecolor=(1.0, 1.0, 1.0, 0.25), edgecolor=_FOOTPRINT_COLOUR, lw=1.2,
                                     label=f"last {'/'.join(last)} footprint (of {len(views)})"))
            handles += _draw_path(ax, result.path)
        else:
            _draw_path(ax, result.path, arrows=False)
        xy = np.array([(p.x + 0.5, p.y + 0.5) for p in result.path])
        cx.plot(xy[:, 0], xy[:, 1], color="white", lw=0.9, alpha=0.8, zorder=5)
    fig.canvas.draw()  # settle the layout: the local labels are placed in display space
    fig.set_layout_engine("none")
    ax0 = grid[0][0]
    if readings:
        ends = [(result.path[0].x + 0.5, result.path[0].y + 0.5), (result.path[-1].x + 0.5, result.path[-1].y + 0.5)]
        omitted = _draw_local(ax0, readings, ends)
        for sensor in dict.fromkeys(r.sensor for r in readings):
            mine = [r for r in readings if r.sensor == sensor]
            names = ", ".join(dict.fromkeys(t.split("=")[0] for r in mine for t in r.text.split(", ")))
            note = f"; {omitted} label{'s' if omitted > 1 else ''} left out for room" if omitted else ""
            handles.append(Line2D([], [], ls="none", marker="D", ms=6, mfc=_LOCAL_COLOUR, mec="white",
                                  label=f"{sensor} reading ({len(mine)}), labelled {names}{note}"))
    log = result.log
    f = log["final"]
    score = (f"accuracy {f['accuracy']:.1f} (uniform {f['uniform_accuracy']:.1f})" if truth_known
             else "the truth is unknown on board")
    fig.suptitle(f"{log['planner']} planner, seed {log['seed']}, {f['steps']} steps: information gain "
                 f"{f['information_gain']:.1f} bits, {score}", fontsize=_FONT + 2)
    _bottom_legend(fig, handles)
    return fig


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


def plot_belief(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the final belief of each target: colour = most probable class (opacity
    ``ALPHA_FLOOR + (1 - ALPHA_FLOOR) x certainty``) beside the certainty ``1 - H/H_max``
    with a colour bar, both zoomed to the explored cells when they are a small part of the
    map; the true borders, the explored cells' outline, the last footprint, the path and
    headings, and the local readings labelled with the states read."""
    _save(belief_figure(result, mission), path)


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


def errors_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_errors`: per target, the cells whose most probable class is
    wrong (left, the whole map) and the counts of true against most probable class (right)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    model = mission.model
    targets = target_names(result)
    rows, cols = mission.rows, mission.cols
    mask = covered_cells(result, mission)
    fig = _figure(10.0, 0.4 + 5.6 * len(targets), constrained=True)
    subs = list(np.atleast_1d(fig.subfigures(len(targets), 1)))  # type: ignore[arg-type]
    for i, target in enumerate(targets):
        sub = subs[i]
        ax, cx = sub.subplots(1, 2, gridspec_kw={"width_ratios": [1.35, 1.0]})
        tvar = model.variables[target]
        marg = result.belief.marginals_flat(target)
        truth = result.world.truth(target)
        wrong = error_map(marg, truth)
        n_wrong = int(wrong.sum())
        cmap = ListedColormap([_RIGHT_COLOUR, _WRONG_COLOUR])
        ax.imshow(wrong.astype(int), extent=(0, cols, rows, 0), origin="upper", interpolation="nearest", cmap=cmap,
                  vmin=0, vmax=1).set_gid(ERROR_GID)
        _draw_obstacles(ax, mission)
        _draw_explored(ax, mask)
        _draw_boundaries(ax, truth, linestyles=(0, (2, 2)), colors="#555555", linewidths=0.7)
        inside = int((wrong & mask).sum())
        _map_axes(ax, rows, cols, f"where the most probable {target} is wrong{_which(targets, target)}")
        share = 100.0 * n_wrong / max(wrong.size, 1)
        handles = [Patch(facecolor=_WRONG_COLOUR, label=f"wrong: {n_wrong} of {wrong.size} cells ({share:.1f}%), "
                                                        f"{inside} of them explored"),
                   Patch(facecolor=_RIGHT_COLOUR, edgecolor="#999999", lw=0.5, label="right"),
                   _explored_handle()]
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="#555555", lw=0.7, ls=(0, (2, 2)), label=f"true {target} borders"))
        _fit_legend(sub, handles, fig, ncol=2, loc="outside lower center")
        counts = confusion(marg, truth, tvar.card)
        top = max(int(counts.max()), 1) * 1.6
        cx.imshow(counts, cmap="Greys", interpolation="nearest", vmin=0, vmax=top)
        for (r, c), v in np.ndenumerate(counts):
            dark = v > 0.45 * top  # white text on the darker cells
            colour = "white" if dark else (_WRONG_COLOUR if r != c and v else "black")
            cx.text(c, r, str(v), ha="center", va="center", fontsize=_FONT - (0 if tvar.card <= 5 else 2),
                    color=colour, fontweight="bold" if r == c else "normal")
        cx.set_xticks(range(tvar.card))
        cx.set_yticks(range(tvar.card))
        names = [_wrap(n, 12) for n in tvar.states]
        longest = max(len(line) for n in names for line in n.split("\n"))
        cx.set_xticklabels(names, fontsize=_FONT - 1, rotation=0 if longest * tvar.card <= 40 else 90)
        cx.set_yticklabels(names, fontsize=_FONT - 1)
        cx.set_xlabel(f"most probable {target}", fontsize=_FONT)
        cx.set_ylabel(f"true {target}", fontsize=_FONT)
        cx.set_title(f"cells by true and most probable {target}\n{100 - share:.1f}% right", fontsize=_FONT + 1)
        cx.tick_params(length=2)
    log = result.log
    fig.suptitle(f"{log['planner']} planner, seed {log['seed']}, {log['final']['steps']} steps: errors of the "
                 f"final belief", fontsize=_FONT + 2)
    return fig


def plot_errors(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write where the most probable class of the final belief is wrong (each target), with
    the outline of the explored cells, beside the counts of cells by true and most probable class."""
    _save(errors_figure(result, mission), path)


def _sensor_colours(names: Sequence[str]) -> dict[str, np.ndarray]:
    return dict(zip(names, class_colours(len(names), _SENSOR_PALETTE)))


def metrics_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_metrics`."""
    from matplotlib.lines import Line2D

    sc = score_curves(result)
    log = result.log
    targets = target_names(result)
    names = [n for n in mission.sensors if any(s == n for s in sc.sensor)]
    mcol = _sensor_colours(names)
    fig = _figure(10.0, 7.4, constrained=True)
    panels = np.array(fig.subplots(2, 2)).reshape(-1)
    n_cells = log["grid"][0] * log["grid"][1]
    h0 = float(log.get("initial_entropy", 0.0))
    first = targets[0] if len(targets) > 1 else ""
    series = (
        (sc.gain, "information gain (bits)", "information gain"),
        (sc.entropy_left, "entropy left (% of the initial)", f"entropy left (initial {h0:.0f} bits = 100%)"),
        (sc.accuracy, "sum over cells of P(true class)", f"accuracy, the paper's score ({n_cells * len(targets)} "
                                                         "cells)"),
        (sc.correct, f"cells whose most probable {targets[0]} is right (%)",
         f"cells right{' (' + first + ', the first target)' if first else ''}"),
    )
    for a, (y, label, title) in zip(panels, series):
        a.plot(sc.spent[:len(y)], y, color=_PATH_COLOUR, lw=1.2, zorder=2)
        a.plot(sc.spent[:1], y[:1], ls="none", marker="o", ms=5, mfc="white", mec=_PATH_COLOUR, clip_on=False,
               zorder=3)
        for n in names:
            sel = np.array([s == n for s in sc.sensor])[:len(y)]
            a.plot(sc.spent[:len(y)][sel], y[sel], ls="none", marker="o", ms=3.5, color=mcol[n], zorder=3)
        a.set_xlabel("budget spent", fontsize=_FONT)
        a.set_ylabel(label, fontsize=_FONT)
        a.set_title(title, fontsize=_FONT + 1)
        a.set_xlim(0, max(float(log["budget"]), float(sc.spent.max()), 1e-9))
        a.grid(True, lw=0.4, alpha=0.5)
        a.tick_params(labelsize=_FONT - 1)
        a.ticklabel_format(axis="y", useOffset=False, style="plain")  # no offset text above the axes
    uni = log["final"].get("uniform_accuracy")
    handles = [Line2D([], [], ls="none", marker="o", ms=5, mfc="white", mec=_PATH_COLOUR, label="prior")]
    handles += [Line2D([], [], ls="none", marker="o", ms=4, color=tuple(mcol[n]), label=f"after a {n} reading")
                for n in names]
    if uni is not None:
        panels[2].axhline(uni, color="#666666", ls="--", lw=1.0, zorder=1)
        handles.append(Line2D([], [], color="#666666", ls="--", lw=1.0, label="uniform belief (accuracy)"))
    fig.suptitle(f"{log['mission']}: {log['planner']} planner, seed {log['seed']}, budget {log['budget']:g}",
                 fontsize=_FONT + 2)
    fig.canvas.draw()
    fig.set_layout_engine("none")
    _bottom_legend(fig, handles)
    return fig


def plot_metrics(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write information gain (bits), entropy left (% of the initial), the paper's accuracy
    (sum of P(true class), the uniform belief's dashed) and the % of cells whose most
    probable class is right, against the budget spent; the legend below the panels."""
    _save(metrics_figure(result, mission), path)


def sensors_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_sensors`."""
    use = sensor_usage(result, mission)
    log = result.log
    fig = _figure(10.0, 4.2, constrained=True)
    ax, bx = fig.subplots(1, 2)
    colours = _sensor_colours(use.sensors)
    if not use.sensors:
        ax.text(0.5, 0.5, "no readings", ha="center", va="center", transform=ax.transAxes, fontsize=_FONT)
    ax.bar(range(len(use.sensors)), use.readings, color=[colours[n] for n in use.sensors], width=0.6)
    for k, v in enumerate(use.readings):
        ax.text(k, v, f"{v}", ha="center", va="bottom", fontsize=_FONT)
    ax.set_xticks(range(len(use.sensors)))
    ax.set_xticklabels(use.sensors, fontsize=_FONT)
    ax.set_ylim(0, max(use.readings, default=1) * 1.18 + 0.5)
    ax.set_xlim(-0.6, max(len(use.sensors), 1) - 0.4)
    ax.set_ylabel("readings", fontsize=_FONT)
    ax.set_title(f"readings per sensor ({sum(use.readings)} in {len(log['steps'])} steps)", fontsize=_FONT + 1)
    ax.tick_params(labelsize=_FONT - 1)
    labels = [*use.sensors, "motions"]
    spent = [*use.spent, use.motion]
    bar_colours = [colours[n] for n in use.sensors] + [np.array([0.6, 0.6, 0.6])]
    total = max(use.budget, 1e-12)
    if use.motion <= 0:  # the motions cost nothing: no bar of them
        labels, spent, bar_colours = labels[:-1], spent[:-1], bar_colours[:-1]
    if not labels:
        bx.text(0.5, 0.5, "nothing spent", ha="center", va="center", transform=bx.transAxes, fontsize=_FONT)
    shares = [100.0 * s / total for s in spent]
    bx.barh(range(len(labels)), shares, color=bar_colours, height=0.6)
    top = max(shares, default=0.0)
    for k, (s, p) in enumerate(zip(spent, shares)):
        bx.text(p + top * 0.02 + 0.5, k, f"{s:g} ({p:.0f}%)", va="center", ha="left", fontsize=_FONT)
    bx.set_yticks(range(len(labels)))
    bx.set_yticklabels(labels, fontsize=_FONT)
    bx.set_ylim(max(len(labels), 1) - 0.4, -0.6)
    bx.set_xlim(0, max(top * 1.45, 10.0))
    bx.set_xlabel(f"% of the budget ({use.budget:g})", fontsize=_FONT)
    left = use.budget - sum(spent)
    bx.set_title(f"share of the budget: spent {sum(spent):g}, left {left:g}", fontsize=_FONT + 1)
    bx.tick_params(labelsize=_FONT - 1)
    fig.suptitle(f"{log['mission']}: {log['planner']} planner, seed {log['seed']}: what each sensor took",
                 fontsize=_FONT + 2)
    return fig


def plot_sensors(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the readings each sensor took and the share of the budget each took (its own
    cost per reading; the motions' cost apart)."""
    _save(sensors_figure(result, mission), path)


def animate_belief(result: "MissionResult", mission: "Mission", path: str | Path,
                   max_frames: int = MAX_FRAMES, fps: int = 5) -> None:
    """A GIF of the belief after each step (subsampled to ``max_frames``), with the path so
    far, the current pose and the last three footprints read; the last frame is held."""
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
               fontsize=_FONT - 0.5, bbox_to_anchor=(0.54, 0.0), title=f"most probable {target}; faded = uncertain",
               title_fontsize=_FONT - 0.5)
    image = ax.imshow(belief_rgba(result.history[0], rows, cols, colours, ALPHA_FLOOR), extent=(0, cols, rows, 0), origin="upper",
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
            image.set_data(belief_rgba(result.history[k], rows, cols, colours, ALPHA_FLOOR))
            line.set_data(xy[:k + 1, 0], xy[:k + 1, 1])
            fps_coll.set_verts([v.corners for v in views if v.step <= k][-3:])  # the last three read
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
