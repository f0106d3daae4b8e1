"""Rock segmentation (paper Section VI-C): superpixels compared with bare ground.

1. **Check** the image (:func:`check_image`): an (H, W, 3) RGB array of the camera's size,
   uint8, uint16 or float in [0, 1].
2. **Adaptive normalisation**: the luminance is fitted by a smooth quadratic surface,
   refitted without the pixels that stray from it (rocks, shadows); dividing the image by
   that surface removes the lighting gradient.
3. **SLIC superpixels** of the normalised image (``superpixel_size`` pixels a side).
4. **Per-superpixel statistics**: mean and variance of the intensity, the share of edge
   pixels (Canny), the chromaticity ((R, G) / (R + G + B), unchanged by a shadow, which
   scales the light) and histograms of intensity and of a* and b*; each is turned into a z-distance from
   the same statistics over the superpixels of the bare-ground training image.
5. **Thresholds**: every distance below ``ground_below`` is ground; a chromaticity distance
   above ``rock_above`` is rock; a superpixel with ground chromaticity whose intensity is below
   ``shadow_darker`` of the ground's is shadow; the rest are uncertain.
6. **Vote**: an uncertain superpixel looks at its neighbours whose intensity histograms
   correlate with its own at least ``texture_correlation``; it becomes rock when a share
   ``vote_neighbours`` of them is rock, ground (or shadow, if dark) otherwise; one without
   such neighbours is rock when its chromaticity distance is past the midpoint of the two
   thresholds.
7. **Borders**: within a band around the rock superpixels each pixel is given to bare
   ground or to the nearest rock by its chromaticity (a superpixel straddling a border is
   split).
8. **Instances**: connected rock regions (holes filled, ``min_rock_pixels`` at least).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, cast

import numpy as np
from scipy import ndimage

from knowledge.errors import PerceptionError

from .config import PerceptionConfig

__all__ = ["GROUND", "ROCK", "SHADOW", "UNCERTAIN", "check_image", "luminance", "chromaticity", "normalise_lighting", "GroundModel",
           "SegmentationResult", "RockSegmenter"]

GROUND, ROCK, SHADOW, UNCERTAIN = 0, 1, 2, 3


def check_image(image: object, width: int | None = None, height: int | None = None, what: str = "image") -> np.ndarray:
    """The image as float RGB in [0, 1], shape (H, W, 3); a clear error otherwise.

    >>> check_image(np.zeros((2, 3, 3), dtype=np.uint8)).shape
    (2, 3, 3)
    >>> check_image(np.zeros((2, 3)))
    Traceback (most recent call last):
    ...
    knowledge.errors.PerceptionError: image: expected an RGB image of shape (height, width, 3), found shape (2, 3)
    """
    if not isinstance(image, np.ndarray):
        raise PerceptionError(f"{what}: not an image (found a {type(image).__name__}); give an (H, W, 3) array "
                              "or an image file")
    if image.size == 0:
        raise PerceptionError(f"{what}: the image is empty (shape {image.shape})")
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise PerceptionError(f"{what}: expected an RGB image of shape (height, width, 3), found shape "
                              f"{image.shape}")
    if width is not None and height is not None and image.shape[:2] != (height, width):
        raise PerceptionError(f"{what}: the image is {image.shape[1]}x{image.shape[0]} pixels, the camera's is "
                              f"{width}x{height} (camera.image in perception.yaml); resize it or fix the camera")
    rgb = image[:, :, :3]
    if rgb.dtype == np.uint8:
        return rgb.astype(np.float64) / 255.0
    if rgb.dtype == np.uint16:
        return rgb.astype(np.float64) / 65535.0
    if rgb.dtype.kind == "f":
        if not np.isfinite(rgb).all():
            raise PerceptionError(f"{what}: the image holds NaN or infinite values")
        if rgb.min() < 0.0 or rgb.max() > 1.0:
            raise PerceptionError(f"{what}: a float image must lie in [0, 1], found {rgb.min():.3g}..{rgb.max():.3g}")
        return rgb.astype(np.float64)
    raise PerceptionError(f"{what}: unsupported pixel type {rgb.dtype}; give uint8, uint16 or float in [0, 1]")


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Luminance of an RGB image (Rec. 709 weights), shape (H, W)."""
    return np.asarray(rgb[:, :, 0] * 0.2126 + rgb[:, :, 1] * 0.7152 + rgb[:, :, 2] * 0.0722)


def _quadratic_design(rows: np.ndarray, cols: np.ndarray, h: int, w: int) -> np.ndarray:
    y, x = rows / h - 0.5, cols / w - 0.5
    return np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1)


def normalise_lighting(rgb: np.ndarray, step: int = 4, rounds: int = 3) -> np.ndarray:
    """Divide out a smooth quadratic lighting surface fitted (robustly) to the luminance.

    The surface is fitted to every ``step``-th pixel, then refitted ``rounds`` times without
    the pixels farther from it than 2.5 robust standard deviations (rocks, shadows).
    """
    h, w = rgb.shape[:2]
    lum = luminance(rgb[::step, ::step])
    rr, cc = np.mgrid[0:h:step, 0:w:step]
    a = _quadratic_design(rr.ravel().astype(float), cc.ravel().astype(float), h, w)
    y = lum.ravel()
    keep = np.ones(len(y), dtype=bool)
    coef = np.zeros(6)
    for _ in range(rounds):
        coef, *_ = np.linalg.lstsq(a[keep], y[keep], rcond=None)
        res = y - a @ coef
        mad = np.median(np.abs(res[keep])) + 1e-9
        keep = np.abs(res) < 2.5 * 1.4826 * mad
    yy, xx = np.mgrid[0:h, 0:w]
    surface = _quadratic_design(yy.astype(float), xx.astype(float), h, w) @ coef
    factor = np.clip(surface / max(float(np.mean(surface)), 1e-6), 0.2, 5.0)
    return cast(np.ndarray, np.clip(rgb / factor[:, :, None], 0.0, 1.0))


@dataclass
class _Stats:
    n: int
    mean_l: np.ndarray
    var_l: np.ndarray
    edges: np.ndarray
    chroma: np.ndarray  # (n, 2) rg chromaticity
    hist_l: np.ndarray  # (n, bins) normalised
    hist_a: np.ndarray
    hist_b: np.ndarray


_L_RANGE, _AB_RANGE = (0.0, 100.0), (-20.0, 60.0)


def _hist(labels: np.ndarray, n: int, values: np.ndarray, bins: int, lo: float, hi: float) -> np.ndarray:
    idx = np.clip(((values - lo) / (hi - lo) * bins).astype(np.int64), 0, bins - 1)
    h = np.bincount(labels.ravel() * bins + idx.ravel(), minlength=n * bins).reshape(n, bins).astype(float)
    return cast(np.ndarray, h / np.maximum(h.sum(axis=1, keepdims=True), 1.0))


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """``(R, G) / (R + G + B)`` of each pixel, (H, W, 2): unchanged when the light is scaled."""
    total = np.maximum(rgb.sum(axis=-1, keepdims=True), 1e-6)
    return np.asarray(rgb[:, :, :2] / total)


def _stats(lab: np.ndarray, rgb: np.ndarray, edges: np.ndarray, labels: np.ndarray, bins: int) -> _Stats:
    n = int(labels.max()) + 1
    flat = labels.ravel()
    cnt = np.maximum(np.bincount(flat, minlength=n).astype(float), 1.0)
    L, A, B = lab[:, :, 0], lab[:, :, 1], lab[:, :, 2]
    mean_l = np.bincount(flat, L.ravel(), n) / cnt
    var_l = np.bincount(flat, (L * L).ravel(), n) / cnt - mean_l ** 2
    ed = np.bincount(flat, edges.ravel().astype(float), n) / cnt
    ch = chromaticity(rgb)
    chroma = np.stack([np.bincount(flat, ch[:, :, k].ravel(), n) / cnt for k in (0, 1)], axis=1)
    return _Stats(n, mean_l, np.maximum(var_l, 0.0), ed, chroma,
                  _hist(labels, n, L, bins, *_L_RANGE), _hist(labels, n, A, bins, *_AB_RANGE),
                  _hist(labels, n, B, bins, *_AB_RANGE))


def _bhattacharyya(h: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return cast(np.ndarray, np.sqrt(np.maximum(1.0 - np.sqrt(h * ref[None, :]).sum(axis=1), 0.0)))


@dataclass
class GroundModel:
    """Statistics of bare ground from the training image: the mean and spread of each
    superpixel statistic, and the pooled histograms."""

    mean_l: float
    luminance: float
    spread: dict[str, tuple[float, float]]
    chroma: np.ndarray
    chroma_cov_inv: np.ndarray
    hist_l: np.ndarray
    hist_a: np.ndarray
    hist_b: np.ndarray


@dataclass
class SegmentationResult:
    """What segmentation found.

    ``superpixels`` (H, W) SLIC labels from 0; ``classes`` (n,) GROUND/ROCK/SHADOW of each
    superpixel (``first_classes`` before the vote, UNCERTAIN where the thresholds did not
    decide); ``pixel_class`` (H, W); ``rocks`` (H, W) 0 or the rock instance label 1..k;
    ``luminance`` (H, W) the normalised image's luminance (0.2126 R + 0.7152 G + 0.0722 B).
    """

    superpixels: np.ndarray
    classes: np.ndarray
    first_classes: np.ndarray
    pixel_class: np.ndarray
    rocks: np.ndarray
    n_rocks: int
    luminance: np.ndarray


def _lab_edges(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from skimage.color import rgb2lab
    from skimage.feature import canny

    lab = rgb2lab(rgb)
    return lab, cast("Callable[..., np.ndarray]", canny)(lab[:, :, 0], sigma=1.5)


def _slic(rgb: np.ndarray, size: float, compactness: float) -> np.ndarray:
    from skimage.segmentation import slic

    n = max(1, int(round(rgb.shape[0] * rgb.shape[1] / (size * size))))
    return np.asarray(slic(rgb, n_segments=n, compactness=compactness, start_label=0, channel_axis=-1))


def _neighbours(labels: np.ndarray) -> list[np.ndarray]:
    n = int(labels.max()) + 1
    pairs = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        m = a != b
        pairs.append(np.stack([a[m], b[m]], axis=1))
    p = np.concatenate(pairs)
    p = np.unique(np.concatenate([p, p[:, ::-1]]), axis=0)
    starts = np.searchsorted(p[:, 0], np.arange(n + 1))
    return [p[starts[i]:starts[i + 1], 1] for i in range(n)]


class RockSegmenter:
    """Segments camera images against a bare-ground training image.

    Parameters
    ----------
    config : PerceptionConfig
        The camera and the thresholds.
    ground : ndarray
        The bare-ground training image, (H, W, 3), of the camera's size.
    """

    def __init__(self, config: PerceptionConfig, ground: object) -> None:
        self.config = config
        cam = config.camera
        rgb = normalise_lighting(check_image(ground, cam.width, cam.height, "training image"))
        seg = config.segmentation
        lab, edges = _lab_edges(rgb)
        labels = _slic(rgb, seg.superpixel_size, seg.compactness)
        st = _stats(lab, rgb, edges, labels, seg.histogram_bins)
        hl = st.hist_l.mean(axis=0)
        ha, hb = st.hist_a.mean(axis=0), st.hist_b.mean(axis=0)
        spread: dict[str, tuple[float, float]] = {}
        for name, values in (("l", st.mean_l), ("var", st.var_l), ("edges", st.edges),
                             ("hl", _bhattacharyya(st.hist_l, hl)), ("ha", _bhattacharyya(st.hist_a, ha)),
                             ("hb", _bhattacharyya(st.hist_b, hb))):
            spread[name] = (float(np.median(values)), float(1.4826 * np.median(np.abs(values - np.median(values))) + 1e-6))
        mu = np.median(st.chroma, axis=0)
        cov = np.cov(st.chroma.T) + 1e-8 * np.eye(2)
        self.ground = GroundModel(float(np.median(st.mean_l)), float(luminance(rgb).mean()), spread, mu,
                                  np.linalg.inv(cov), hl, ha, hb)

    def _refine(self, mask: np.ndarray, rgb: np.ndarray) -> np.ndarray:
        """Pixel-level borders: near the border of the rock superpixels each pixel goes to
        whichever is closer in chromaticity, bare ground or the rock next to it."""
        mask = ndimage.binary_fill_holes(mask)
        if not mask.any():
            return mask
        r = max(1, int(round(self.config.segmentation.superpixel_size * 0.6)))
        ball = ndimage.generate_binary_structure(2, 1)
        band = ndimage.binary_dilation(mask, ball, iterations=r) & ~ndimage.binary_erosion(mask, ball, iterations=r)
        ch = chromaticity(rgb)
        chroma = np.stack([ndimage.gaussian_filter(ch[:, :, k], 1.5) for k in (0, 1)], axis=-1)
        core = mask & ~band
        comp, n = ndimage.label(mask)
        # each rock's chromaticity: of its core, or of all of it when it is too small to have one
        in_core = np.bincount(comp[core], minlength=n + 1)
        src = core | (mask & (in_core[comp] == 0))
        den = np.maximum(np.bincount(comp[src], minlength=n + 1), 1)
        ref = np.stack([np.bincount(comp[src], chroma[:, :, k][src], n + 1) / den for k in (0, 1)], axis=1)
        # the rock next to each band pixel: the nearest rock pixel's component
        _, (ri, ci) = ndimage.distance_transform_edt(~mask, return_indices=True)
        near = comp[ri, ci]
        d_rock = np.linalg.norm(chroma - ref[near], axis=-1)
        d_ground = np.linalg.norm(chroma - self.ground.chroma[None, None, :], axis=-1)
        out = mask.copy()
        out[band] = d_rock[band] < d_ground[band]
        out = ndimage.binary_closing(ndimage.binary_opening(out, ball, iterations=2), ball, iterations=2)
        return cast(np.ndarray, ndimage.binary_fill_holes(out))

    def segment(self, image: object) -> SegmentationResult:
        """Segment one image into ground, rock and shadow and find the rock instances."""
        cam, seg, g = self.config.camera, self.config.segmentation, self.ground
        rgb = normalise_lighting(check_image(image, cam.width, cam.height))
        lab, edges = _lab_edges(rgb)
        labels = _slic(rgb, seg.superpixel_size, seg.compactness)
        st = _stats(lab, rgb, edges, labels, seg.histogram_bins)

        def z(name: str, values: np.ndarray) -> np.ndarray:
            m, s = g.spread[name]
            return cast(np.ndarray, (values - m) / s)

        dc = st.chroma - g.chroma[None, :]
        z_colour = np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", dc, g.chroma_cov_inv, dc), 0.0))
        z_l = np.abs(z("l", st.mean_l))
        z_other = np.max(np.stack([z("var", st.var_l), z("edges", st.edges), z("hl", _bhattacharyya(st.hist_l, g.hist_l)),
                                   z("ha", _bhattacharyya(st.hist_a, g.hist_a)),
                                   z("hb", _bhattacharyya(st.hist_b, g.hist_b))]), axis=0)
        ratio = st.mean_l / g.mean_l
        classes = np.full(st.n, UNCERTAIN, dtype=np.int8)
        ground = (z_colour < seg.ground_below) & (z_l < seg.ground_below) & (z_other < 2 * seg.ground_below)
        classes[ground] = GROUND
        classes[(ratio < seg.shadow_darker) & (z_colour < seg.ground_below)] = SHADOW
        classes[z_colour > seg.rock_above] = ROCK
        first = classes.copy()
        nb = _neighbours(labels)
        hist = st.hist_l - st.hist_l.mean(axis=1, keepdims=True)
        norm = np.linalg.norm(hist, axis=1) + 1e-12
        for _round in range(2):
            changed = False
            for i in np.nonzero(classes == UNCERTAIN)[0]:
                js = nb[i]
                js = js[classes[js] != UNCERTAIN]
                if not len(js):
                    continue
                corr = (hist[js] @ hist[i]) / (norm[js] * norm[i])
                voters = js[corr >= seg.texture_correlation]
                if not len(voters):  # no neighbour with a like texture: decided by colour below
                    continue
                share = float(np.mean(classes[voters] == ROCK))
                if share >= seg.vote_neighbours:
                    classes[i] = ROCK
                else:
                    classes[i] = SHADOW if ratio[i] < seg.shadow_darker else GROUND
                changed = True
            if not changed:
                break
        # still undecided (no decided neighbour): by colour alone
        left = classes == UNCERTAIN
        classes[left] = np.where(z_colour[left] > 0.5 * (seg.ground_below + seg.rock_above), ROCK, GROUND)
        pixel_class = classes[labels]
        mask = self._refine(pixel_class == ROCK, rgb)
        pixel_class[mask & (pixel_class != ROCK)] = ROCK
        pixel_class[~mask & (pixel_class == ROCK)] = GROUND
        rocks, n = ndimage.label(mask)
        if n:
            sizes = np.bincount(rocks.ravel(), minlength=n + 1)
            small = sizes < seg.min_rock_pixels
            small[0] = False
            if small.any():
                rocks[small[rocks]] = 0
                rocks, n = ndimage.label(rocks > 0)
        return SegmentationResult(labels, classes, first, pixel_class, rocks.astype(np.int32), int(n),
                                  luminance(rgb))
