"""The overlay of a segmentation: superpixel borders, rocks tinted red, shadows blue."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, cast

import numpy as np

from knowledge.errors import GeoplanError

from .features import RockFeatures
from .segment import ROCK, SHADOW, SegmentationResult, check_image

__all__ = ["overlay", "write_overlay"]


def overlay(image: np.ndarray, result: SegmentationResult, rocks: list[RockFeatures]) -> np.ndarray:
    """The overlay as (H, W, 3) uint8: superpixel borders in yellow, rock pixels tinted
    red with their outlines in white, shadow tinted blue, a cross at each centroid."""
    from skimage.segmentation import find_boundaries, mark_boundaries

    rgb = check_image(image)
    out = cast("Callable[..., np.ndarray]", mark_boundaries)(rgb, result.superpixels, color=(1.0, 1.0, 0.0))
    tint = {ROCK: np.array([1.0, 0.1, 0.1]), SHADOW: np.array([0.1, 0.3, 1.0])}
    for cls, colour in tint.items():
        m = result.pixel_class == cls
        out[m] = 0.55 * out[m] + 0.45 * colour
    out[cast("Callable[..., np.ndarray]", find_boundaries)(result.rocks, mode="inner")] = 1.0
    h, w = result.rocks.shape
    for r in rocks:
        y, x = int(round(r.centroid[0])), int(round(r.centroid[1]))
        out[max(0, y - 3):min(h, y + 4), min(max(0, x), w - 1)] = (0.0, 1.0, 0.0)
        out[min(max(0, y), h - 1), max(0, x - 3):min(w, x + 4)] = (0.0, 1.0, 0.0)
    return cast(np.ndarray, np.clip(np.rint(out * 255), 0, 255).astype(np.uint8))


def write_overlay(image: np.ndarray, result: SegmentationResult, rocks: list[RockFeatures], path: str | Path) -> None:
    """Write :func:`overlay` to an image file (the suffix picks the format)."""
    from skimage.io import imsave

    try:
        imsave(str(path), overlay(image, result, rocks), check_contrast=False)
    except (OSError, ValueError) as exc:
        raise GeoplanError(f"{path}: cannot write the overlay ({exc})") from None
