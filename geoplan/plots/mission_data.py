"""What the mission figures show, computed from a mission's log, path and belief, without drawing.

The plain functions and records behind :mod:`geoplan.plots.mission`: class colours and the
opacity of a belief, heading vectors, class borders and outlines of cells, the footprints and
local readings of a mission, the frames of the animation, the scores after each step, where
the belief is wrong, the cells some reading looked at and what each sensor took.  All in cell
coordinates (cell ``(x, y)`` covers ``[x, x + 1] x [y, y + 1]``, x east, y south); nothing
here imports matplotlib, so that all of it can be checked without drawing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence, cast

import numpy as np

from knowledge.inference import accuracy_score
from knowledge.language import CELL, KnowledgeModel

from ..footprint import footprint_corners, footprint_subcells
from ..rover import STEPS, Pose

if TYPE_CHECKING:  # pragma: no cover
    from ..mission import Mission
    from ..simulate import MissionResult

__all__ = [
    "PALETTE", "INSTANCE_PALETTE", "MAX_FRAMES", "ALPHA_FLOOR",
    "class_colours", "entropy_alpha", "belief_rgba", "instance_class", "camera_footprints", "local_readings",
    "frame_indices", "score_curves", "heading_vectors", "class_boundaries", "target_names",
    "error_map", "correct_percent", "confusion", "covered_cells", "mask_outline", "explored_window",
    "sensor_usage", "CameraView", "LocalReading", "ScoreCurves", "SensorUsage",
]

#: Colours of the target's classes (colour-blind safe, in state order; repeated beyond 8).
PALETTE = ("#E69F00", "#56B4E9", "#009E73", "#CC79A7", "#0072B2", "#D55E00", "#F0E442", "#999999")
#: Colours of the instances' classes (darker, to stand out as dots on a light ground).
INSTANCE_PALETTE = ("#4D4D4D", "#1F78B4", "#D62728", "#6A3D9A", "#33A02C", "#FF7F00", "#B15928", "#E7298A")
#: Least opacity of a class colour in the belief maps (the uniform belief), so that colours never wash out.
ALPHA_FLOOR = 0.3
#: Most frames :func:`animate_belief` draws (longer missions are subsampled).
MAX_FRAMES = 60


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
    return cast(np.ndarray, np.clip(1.0 - h / np.log2(k), 0.0, 1.0))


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
    return cast(np.ndarray, v / np.linalg.norm(v, axis=1, keepdims=True).clip(min=1e-12))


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
    return cast(np.ndarray, segs - 1.0)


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
