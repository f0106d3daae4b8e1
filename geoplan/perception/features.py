"""Features of each segmented rock and the UV reading, discretised by the perception file.

- **circularity** ``4 pi A / P^2`` of the rock region's outline smoothed by a Gaussian of
  ``segmentation.outline_smoothing`` pixels (A its pixels, P scikit-image's Crofton
  perimeter): 1 for a disc, lower for angular outlines;
- **size** the area in square sub-cells, ``A / pixels_per_subcell^2``;
- **colour** the rock's mean luminance over bare ground's (both after the lighting is
  normalised);
- **UV** the blue-to-red ratio ``mean(B) / mean(R)`` of the image under UV light.

Each is cut into the states of the knowledge variable the perception file names, with its
cut points (:meth:`FeatureCuts.category`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, cast

import numpy as np

from knowledge.errors import PerceptionError

from .config import PerceptionConfig
from .segment import SegmentationResult, check_image

__all__ = ["RockFeatures", "measure_rocks", "uv_ratio", "uv_category"]


@dataclass(frozen=True)
class RockFeatures:
    """One segmented rock: centroid ``(row, col)`` in pixels, its label in
    :attr:`SegmentationResult.rocks`, the measurements and their categories
    (``categories[variable]`` a state index of the knowledge variable)."""

    label: int
    centroid: tuple[float, float]
    pixels: int
    circularity: float
    size: float
    colour: float
    categories: dict[str, int]
    touches_border: bool = False


def _circularity(region: np.ndarray, sigma: float) -> float:
    """``4 pi A / P^2`` of a region's outline smoothed with a Gaussian of ``sigma`` pixels
    (the segmented border is ragged at the pixel scale, which would lengthen P)."""
    from scipy import ndimage
    from skimage.measure import perimeter_crofton

    pad = int(np.ceil(3 * sigma)) + 1
    m = np.pad(region.astype(float), pad)
    if sigma > 0:
        m = ndimage.gaussian_filter(m, sigma)
    shape = m > 0.5
    area = float(shape.sum())
    perim = float(cast("Callable[[np.ndarray], float]", perimeter_crofton)(shape))
    return float(min(1.0, 4.0 * np.pi * area / perim ** 2)) if perim > 0 else 1.0


def measure_rocks(result: SegmentationResult, config: PerceptionConfig, ground_luminance: float) -> list[RockFeatures]:
    """The features of every rock instance of ``result``, in label order."""
    from skimage.measure import regionprops

    pps = config.camera.pixels_per_subcell
    h, w = result.rocks.shape
    out = []
    from scipy import ndimage

    # the colour is read inside the rock, away from its border pixels
    inner = np.where(ndimage.binary_erosion(result.rocks > 0, iterations=2), result.rocks, 0)
    inner_mean = np.bincount(inner.ravel(), result.luminance.ravel(), result.n_rocks + 1) / np.maximum(
        np.bincount(inner.ravel(), minlength=result.n_rocks + 1), 1)
    for rp in cast("Callable[..., list[Any]]", regionprops)(result.rocks, intensity_image=result.luminance):
        area = float(rp.area)
        circ = _circularity(rp.image, config.segmentation.outline_smoothing)
        size = area / (pps * pps)
        inside = inner_mean[rp.label] if inner_mean[rp.label] > 0 else float(rp.intensity_mean)
        colour = float(inside) / max(ground_luminance, 1e-9)
        r0, c0, r1, c1 = rp.bbox
        cats = {f.variable: f.category(x) for f, x in ((config.circularity, circ), (config.size, size),
                                                        (config.colour, colour))}
        out.append(RockFeatures(int(rp.label), (float(rp.centroid[0]), float(rp.centroid[1])), int(area), circ,
                                size, colour, cats, bool(r0 == 0 or c0 == 0 or r1 == h or c1 == w)))
    return out


def uv_ratio(image: object, config: PerceptionConfig) -> float:
    """The blue-to-red ratio of an image under UV light."""
    cam = config.camera
    rgb = check_image(image, cam.width, cam.height, "UV image")
    red = float(rgb[:, :, 0].mean())
    if red <= 0.0:
        raise PerceptionError("UV image: the red channel is black everywhere, so the blue-to-red ratio is undefined")
    return float(rgb[:, :, 2].mean()) / red


def uv_category(image: object, config: PerceptionConfig) -> int:
    """The UV reading's state index (of the variable ``uv.variable`` of the perception file)."""
    if config.uv is None:
        raise PerceptionError(f"{config.source}: the perception file declares no 'uv' section")
    return config.uv.category(uv_ratio(image, config))
