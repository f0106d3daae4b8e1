"""From camera images to readings for the belief: rocks placed in the rock grid.

The image covers the camera's footprint (``camera.footprint`` of the perception file, the
rectangle of :mod:`geoplan.footprint`): pixel column ``c`` lies ``offset + (c + 0.5) / pps``
sub-cells along the heading from the centre of the rover's cell, pixel row ``r`` lies
``(r + 0.5) / pps - across / 2`` sub-cells across it (along the footprint's ``v`` axis).
A rock is placed in the sub-cell holding its centroid (the paper: "located in the cell
nearest to their centroid"); a detection whose centroid lies within one sub-cell of a rock
the map already knows is a re-sighting of that rock, read again, never a new rock.

The readings are an :class:`~geoplan.sensors.Observation`, the form the simulated sensors
produce, so :func:`~geoplan.sensors.assimilate` folds them into the belief unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from knowledge import KnowledgeModel
from knowledge.errors import PerceptionError
from knowledge.language import CELL

from ..footprint import Footprint, _frame, footprint_subcells
from ..rover import Pose
from ..sensors import InstanceReading, Observation, RoverMap, SensorSpec, coverage
from ..world import World
from .config import PerceptionConfig, load_perception
from .features import RockFeatures, measure_rocks, uv_category
from .render import Scene, _Placement, render_ground, render_scene, render_uv
from .segment import RockSegmenter, SegmentationResult

__all__ = ["Perception", "pixel_to_subcell", "subcell_to_pixel", "camera_observation", "uv_observation",
           "render_view", "render_observer", "read_image"]


def pixel_to_subcell(rows: np.ndarray, cols: np.ndarray, pose: Pose, config: PerceptionConfig,
                     subgrid: int) -> np.ndarray:
    """Sub-grid coordinates (x, y) (floats, shape (n, 2)) of pixel positions (row, col)."""
    cam = config.camera
    c, u, v = _frame(pose, subgrid)
    a = cam.offset + (np.asarray(cols, dtype=float) + 0.5) / cam.pixels_per_subcell
    s = (np.asarray(rows, dtype=float) + 0.5) / cam.pixels_per_subcell - cam.across / 2.0
    return np.asarray(c[None, :] + a[:, None] * u[None, :] + s[:, None] * v[None, :])


def subcell_to_pixel(points: np.ndarray, pose: Pose, config: PerceptionConfig, subgrid: int) -> np.ndarray:
    """Pixel positions (row, col) (floats, shape (n, 2)) of sub-grid points (x, y)."""
    cam = config.camera
    c, u, v = _frame(pose, subgrid)
    d = np.asarray(points, dtype=float).reshape(-1, 2) - c[None, :]
    a, s = d @ u, d @ v
    cols = (a - cam.offset) * cam.pixels_per_subcell - 0.5
    rows = (s + cam.across / 2.0) * cam.pixels_per_subcell - 0.5
    return np.stack([rows, cols], axis=1)


def read_image(path: str | Path) -> np.ndarray:
    """An image file as an array; a clear error when it is not an image."""
    from skimage.io import imread

    p = Path(path)
    if not p.is_file():
        raise PerceptionError(f"{p}: no such image file")
    import warnings

    try:
        with warnings.catch_warnings():  # imageio announces deprecated plugins while it guesses the format
            warnings.simplefilter("ignore", DeprecationWarning)
            return np.asarray(imread(str(p)))
    except Exception as exc:  # the readers raise many types for a file that is not an image
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise PerceptionError(f"{p}: not an image file that can be read ({first})") from None


class Perception:
    """The perception pipeline of a domain pack: segmentation against a bare-ground
    training image, then features and their categories.

    Parameters
    ----------
    config : PerceptionConfig
        The validated perception file.
    ground : ndarray or None
        The bare-ground training image; None renders one from the scene ranges with
        ``ground_seed`` (for synthetic scenes).
    """

    def __init__(self, config: PerceptionConfig, ground: np.ndarray | None = None, ground_seed: int = 0) -> None:
        self.config = config
        if ground is None:
            ground = render_ground(config, np.random.default_rng(ground_seed))
        self.segmenter = RockSegmenter(config, ground)

    @classmethod
    def from_pack(cls, path: str | Path, model: KnowledgeModel, ground: np.ndarray | None = None) -> "Perception":
        """The pipeline of a perception file (or a pack folder holding ``perception.yaml``)."""
        return cls(load_perception(path, model), ground)

    def perceive(self, image: object) -> tuple[SegmentationResult, list[RockFeatures]]:
        """Segment ``image`` and measure every rock."""
        result = self.segmenter.segment(image)
        return result, measure_rocks(result, self.config, self.segmenter.ground.luminance)

    def readings(self, rock: RockFeatures) -> dict[str, int]:
        """The reading variables of the knowledge file for one rock: each reading that
        measures a feature variable takes that feature's category."""
        out: dict[str, int] = {}
        for f in self.config.features.values():
            for r in f.readings:
                out[r] = rock.categories[f.variable]
        return out


def _match_known(rmap: RoverMap, plate: str, x: float, y: float) -> tuple[int, int] | None:
    """The known rock within one sub-cell of the point (x, y), nearest first."""
    sx, sy = int(np.floor(x)), int(np.floor(y))
    best, dist = None, np.inf
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            key = (plate, sx + dx, sy + dy)
            if key in rmap.known:
                d = float(np.hypot(sx + dx + 0.5 - x, sy + dy + 0.5 - y))
                if d < dist:
                    best, dist = (sx + dx, sy + dy), d
    return best


def camera_observation(perception: Perception, image: object, spec: SensorSpec, pose: Pose,
                       rmap: RoverMap) -> Observation:
    """The readings of one camera image taken from ``pose``.

    Every rock found is placed at the sub-cell of its centroid, or at the known rock within
    one sub-cell of it (a re-sighting); two detections of one rock in one image count once.
    A new rock must lie in a sub-cell of the footprint not searched before (so that the
    density evidence counts it with the sub-cells it was found in); other detections that
    match no known rock are left out.
    """
    config = perception.config
    _, rocks = perception.perceive(image)
    obs = Observation(spec.name, pose.cell)
    cov = coverage(spec, pose, rmap)
    obs.searched = {c: len(s) for c, s in cov.new.items()}
    obs.covered = cov.subcells
    if not rocks:
        return obs
    pts = pixel_to_subcell(np.array([r.centroid[0] for r in rocks]), np.array([r.centroid[1] for r in rocks]),
                           pose, config, rmap.subgrid)
    fresh = {(int(sx), int(sy)) for sx, sy in cov.subcells if not rmap.searched[sy, sx]}
    seen: set[tuple[int, int]] = set()
    for rock, (x, y) in zip(rocks, pts):
        pos = _match_known(rmap, config.plate, float(x), float(y))
        if pos is None:
            pos = (int(np.floor(x)), int(np.floor(y)))
            if any((pos[0] + dx, pos[1] + dy) in seen for dx in (-1, 0, 1) for dy in (-1, 0, 1)):
                continue
            # a new rock lies in a sub-cell this image searches for the first time: one outside
            # the footprint (showing at the edge) or in ground searched before (seen before, its
            # centroid then cut by the border) is not counted as new
            if pos not in fresh:
                continue
        if pos in seen:
            continue
        seen.add(pos)
        cell = (pos[1] // rmap.subgrid, pos[0] // rmap.subgrid)
        obs.instances.append(InstanceReading(config.plate, pos, cell, perception.readings(rock)))
    obs.instances.sort(key=lambda i: (i.pos[1], i.pos[0]))
    return obs


def uv_observation(perception: Perception, image: object, spec: SensorSpec, pose: Pose,
                   model: KnowledgeModel) -> Observation:
    """The local UV reading of the rover's cell from an image under UV light."""
    uv = perception.config.uv
    if uv is None:
        raise PerceptionError(f"{perception.config.source}: the perception file declares no 'uv' section")
    obs = Observation(spec.name, pose.cell)
    cat = uv_category(image, perception.config)
    for r in uv.readings:
        if model.variables[r].plate == CELL and r in model.sensors[spec.reads].readings:
            obs.cell_values[r] = cat
    return obs


def render_view(world: World, pose: Pose, config: PerceptionConfig, rng: np.random.Generator,
                margin: int = 3) -> Scene:
    """The camera image of the world from ``pose``: the world's rocks inside the footprint
    (and those up to ``margin`` sub-cells beyond it, which may show at the edges), drawn
    with their true feature states.  A rock keeps its outline every time it is seen."""
    cam = config.camera
    table = world.instances[config.plate]
    big = Footprint(cam.along + 2 * margin, cam.across + 2 * margin, cam.offset - margin)
    sub = footprint_subcells(pose, big, world.subgrid, world.rows, world.cols)
    placements: list[_Placement] = []
    if len(sub):
        idx = table.at[sub[:, 1], sub[:, 0]]
        idx = idx[idx >= 0]
        if len(idx):
            pix = subcell_to_pixel(table.pos[idx] + 0.5, pose, config, world.subgrid)
            for n, (r, c) in zip(idx, pix):
                placements.append(_Placement((float(r), float(c)), int(table.values[config.size.variable][n]),
                                             int(table.values[config.circularity.variable][n]),
                                             int(table.values[config.colour.variable][n]), key=int(n)))
    return render_scene(config, rng, placements)


def render_observer(perception: Perception) -> Callable[[World, SensorSpec, Pose, RoverMap, np.random.Generator], Observation]:
    """An observer for :func:`geoplan.simulate.run_mission`: the simulated camera renders the
    world and perception reads the image; the UV sensor renders the ground under UV light."""
    config = perception.config

    def observe(world: World, spec: SensorSpec, pose: Pose, rmap: RoverMap, rng: np.random.Generator) -> Observation:
        if spec.kind == "local":
            if config.uv is None:
                raise PerceptionError(f"{config.source}: --camera render needs a 'uv' section for the local sensor")
            state = int(world.cells[config.uv.variable][pose.cell])
            return uv_observation(perception, render_uv(config, state, rng), spec, pose, world.model)
        fp = spec.footprint
        cam = config.camera
        if fp is None or (fp.along, fp.across, fp.offset) != (cam.along, cam.across, cam.offset):
            raise PerceptionError(f"{config.source}: the camera covers {cam.along:g} x {cam.across:g} sub-cells "
                                  f"(offset {cam.offset:g}) but the mission's sensor '{spec.name}' covers "
                                  f"{fp.along if fp else 0:g} x {fp.across if fp else 0:g}; make camera.footprint "
                                  "equal the mission's footprint")
        return camera_observation(perception, render_view(world, pose, config, rng).image, spec, pose, rmap)

    return observe
