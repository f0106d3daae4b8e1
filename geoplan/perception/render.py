"""Synthetic scenes with known truth: textured ground, rocks, cast shadows, uneven light.

Every parameter range comes from the ``scene`` section of the perception file
(:class:`~geoplan.perception.config.SceneRanges`, documented in docs/perception.md); the
renderer holds no numbers of its own beyond the shape of the drawing.  A scene is a pure
function of its generator: the same seed gives the same pixels.

Rock shapes: a rock of circularity state with ``vertices`` range (0, 0) is a smooth ellipse
(aspect 1 to 1.15); otherwise a polygon with that many jittered corners.  Every outline is
scaled so that its area is that of a disc of the drawn radius, so that size and outline are
independent.  The shadow is the outline swept away from the light by ``shadow_length``
radii; the light also brightens the lit side of each rock a little.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, cast

import numpy as np
from scipy import ndimage
from skimage.draw import polygon as draw_polygon

from ..errors import PerceptionError
from .config import PerceptionConfig

__all__ = ["RockTruth", "Scene", "render_scene", "render_ground", "render_uv", "place_rocks"]


@dataclass(frozen=True)
class RockTruth:
    """One rendered rock: centre ``(row, col)`` in pixels, its feature states (indices into
    the knowledge file's states) and its label in :attr:`Scene.labels`."""

    centre: tuple[float, float]
    size: int
    circularity: int
    colour: int
    label: int
    key: int = -1


@dataclass
class Scene:
    """A rendered camera image and its truth.

    ``image`` is (H, W, 3) uint8; ``labels[r, c]`` is 0 on ground and ``k`` on rock ``k``;
    ``shadow`` marks shadowed ground.
    """

    image: np.ndarray
    labels: np.ndarray
    shadow: np.ndarray
    rocks: list[RockTruth] = field(default_factory=list)


def _luminance(rgb: np.ndarray) -> float:
    return float(0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2])


def _smooth_noise(shape: tuple[int, int], sigma: float, rng: np.random.Generator) -> np.ndarray:
    n = ndimage.gaussian_filter(rng.standard_normal(shape), sigma, mode="wrap")
    return cast(np.ndarray, n / (n.std() + 1e-12))


def _outline(vertices: int, radius_px: float, rng: np.random.Generator) -> np.ndarray:
    """Outline points (k, 2) as (drow, dcol) around the centre, area = pi radius^2."""
    phase = rng.uniform(0, 2 * np.pi)
    if vertices == 0:
        t = np.linspace(0, 2 * np.pi, 72, endpoint=False)
        aspect = rng.uniform(1.0, 1.15)
        pts = np.stack([np.sin(t) / np.sqrt(aspect), np.cos(t) * np.sqrt(aspect)], axis=1)
        c, s = np.cos(phase), np.sin(phase)
        pts = pts @ np.array([[c, -s], [s, c]])
    else:
        step = 2 * np.pi / vertices
        t = phase + step * np.arange(vertices) + rng.uniform(-0.2, 0.2, vertices) * step
        r = rng.uniform(0.85, 1.15, vertices)
        pts = np.stack([r * np.sin(t), r * np.cos(t)], axis=1)
    x, y = pts[:, 1], pts[:, 0]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))
    return cast(np.ndarray, pts * (radius_px * np.sqrt(np.pi / area)))


@dataclass(frozen=True)
class _Placement:
    centre: tuple[float, float]
    size: int
    circularity: int
    colour: int
    key: int = -1


def place_rocks(config: PerceptionConfig, rng: np.random.Generator, height: int, width: int) -> list[_Placement]:
    """Rocks of a free scene: how many, their states and non-touching centres inside the image."""
    sc = config.scene
    n = int(rng.integers(sc.rocks[0], sc.rocks[1] + 1))
    pps = config.camera.pixels_per_subcell
    out: list[_Placement] = []
    radii: list[float] = []
    for _ in range(n):
        size = int(rng.integers(len(sc.radius)))
        circ = int(rng.integers(len(sc.vertices)))
        col = int(rng.integers(len(sc.lightness)))
        r = sc.radius[size][1] * pps * 1.2
        for _attempt in range(50):
            cy, cx = rng.uniform(r + 2, height - r - 2), rng.uniform(r + 2, width - r - 2)
            if all(np.hypot(cy - p.centre[0], cx - p.centre[1]) > r + q + 1.2 * sc.shadow_length[1] * max(r, q)
                   for p, q in zip(out, radii)):
                out.append(_Placement((float(cy), float(cx)), size, circ, col))
                radii.append(r)
                break
    return out


def _ground(config: PerceptionConfig, rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    sc = config.scene
    tex = sc.ground_texture * (0.7 * _smooth_noise((height, width), 2.0, rng)
                               + 0.5 * rng.standard_normal((height, width)))
    return cast(np.ndarray, np.asarray(sc.ground_rgb)[None, None, :] * (1.0 + tex)[:, :, None])


def _finish(config: PerceptionConfig, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    sc = config.scene
    h, w = img.shape[:2]
    g = rng.uniform(*sc.lighting_gradient)
    ang = rng.uniform(0, 2 * np.pi)
    yy, xx = np.mgrid[0:h, 0:w]
    proj = (np.cos(ang) * (xx / w - 0.5) + np.sin(ang) * (yy / h - 0.5))
    light = 1.0 + g * proj
    img = img * light[:, :, None]
    img = img + rng.uniform(*sc.noise) * rng.standard_normal(img.shape)
    return cast(np.ndarray, np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8))


def render_ground(config: PerceptionConfig, rng: np.random.Generator) -> np.ndarray:
    """A bare-ground training image (no rocks, no shadows), (H, W, 3) uint8."""
    cam = config.camera
    return _finish(config, _ground(config, rng, cam.height, cam.width), rng)


def render_scene(config: PerceptionConfig, rng: np.random.Generator,
                 rocks: list[_Placement] | None = None) -> Scene:
    """Render one camera image; ``rocks`` None draws a free scene with :func:`place_rocks`."""
    cam, sc = config.camera, config.scene
    h, w = cam.height, cam.width
    if rocks is None:
        rocks = place_rocks(config, rng, h, w)
    img = _ground(config, rng, h, w)
    labels = np.zeros((h, w), dtype=np.int32)
    shadow = np.zeros((h, w), dtype=bool)
    light_dir = rng.uniform(0, 2 * np.pi)
    sdir = np.array([np.sin(light_dir), np.cos(light_dir)])  # (drow, dcol) the shadows fall along
    ground_lum = _luminance(np.asarray(sc.ground_rgb))
    rock_rgb = np.asarray(sc.rock_rgb)
    truths: list[RockTruth] = []
    shapes = []
    for k, p in enumerate(rocks, start=1):
        srng = np.random.default_rng(p.key) if p.key >= 0 else rng
        radius = srng.uniform(*sc.radius[p.size]) * cam.pixels_per_subcell
        vertices = int(srng.integers(sc.vertices[p.circularity][0], sc.vertices[p.circularity][1] + 1))
        pts = _outline(vertices, radius, srng) + np.asarray(p.centre)[None, :]
        factor = srng.uniform(*sc.lightness[p.colour])
        length = rng.uniform(*sc.shadow_length) * radius
        shapes.append((k, pts, factor, radius, srng))
        for t in np.linspace(0.0, 1.0, max(2, int(length / 1.5) + 1)):
            rr, cc = cast("Callable[..., tuple[np.ndarray, np.ndarray]]", draw_polygon)(pts[:, 0] + t * length * sdir[0], pts[:, 1] + t * length * sdir[1], (h, w))
            shadow[rr, cc] = True
        truths.append(RockTruth(p.centre, p.size, p.circularity, p.colour, k, p.key))
    dark = rng.uniform(*sc.shadow_darkening)
    img[shadow] *= dark
    for k, pts, factor, radius, srng in shapes:
        rr, cc = cast("Callable[..., tuple[np.ndarray, np.ndarray]]", draw_polygon)(pts[:, 0], pts[:, 1], (h, w))
        labels[rr, cc] = k
        base = rock_rgb * (factor * ground_lum / _luminance(rock_rgb))
        # the lit side is brighter: shading along the direction towards the light
        d = ((rr - pts[:, 0].mean()) * -sdir[0] + (cc - pts[:, 1].mean()) * -sdir[1]) / max(radius, 1.0)
        tex = 1.0 + 0.06 * d + 0.03 * srng.standard_normal(len(rr))
        img[rr, cc] = base[None, :] * tex[:, None]
    shadow &= labels == 0
    return Scene(_finish(config, img, rng), labels, shadow, truths)


def render_uv(config: PerceptionConfig, state: int, rng: np.random.Generator) -> np.ndarray:
    """The image under UV light of ground in UV state ``state``: powder patches cover a share
    drawn from the state's range; (H, W, 3) uint8."""
    sc = config.scene
    if sc.uv_patches is None:
        raise PerceptionError("the perception file declares no UV scene (scene.uv_patches)")
    h, w = config.camera.height, config.camera.width
    share = rng.uniform(*sc.uv_patches[state])
    field_ = _smooth_noise((h, w), 12.0, rng)
    powder = field_ > np.quantile(field_, 1.0 - share) if share > 0 else np.zeros((h, w), dtype=bool)
    img = np.where(powder[:, :, None], np.asarray(sc.uv_powder_rgb)[None, None, :],
                   np.asarray(sc.uv_ground_rgb)[None, None, :])
    img = img * (1.0 + 0.05 * rng.standard_normal((h, w)))[:, :, None]
    return _finish(config, img, rng)
