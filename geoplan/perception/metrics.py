"""Scores of segmentation and features against a rendered scene's truth.

- rock-pixel IoU: |rock pixels found and true| / |rock pixels found or true|;
- a found rock *matches* a true rock when their regions overlap with IoU >= 0.5 (so at
  most one match each); recall = matched / true rocks, precision = matched / found rocks;
- feature accuracy: the share of (matched rock, feature) pairs whose category is the true
  state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import PerceptionConfig
from .features import RockFeatures
from .render import Scene
from .segment import SegmentationResult

__all__ = ["SceneScore", "score_scene", "summarise"]


@dataclass
class SceneScore:
    """Counts of one scene (summed over scenes by :func:`summarise`)."""

    intersection: int
    union: int
    true_rocks: int
    found_rocks: int
    matched: int
    correct: dict[str, int] = field(default_factory=dict)

    @property
    def iou(self) -> float:
        return self.intersection / self.union if self.union else 1.0


def score_scene(scene: Scene, result: SegmentationResult, rocks: list[RockFeatures],
                config: PerceptionConfig) -> SceneScore:
    """Score one segmentation against its scene."""
    truth, found = scene.labels, result.rocks
    inter = int(((truth > 0) & (found > 0)).sum())
    union = int(((truth > 0) | (found > 0)).sum())
    nt, nf = len(scene.rocks), result.n_rocks
    overlap = np.bincount(truth.ravel().astype(np.int64) * (nf + 1) + found.ravel(),
                          minlength=(nt + 1) * (nf + 1)).reshape(nt + 1, nf + 1)
    area_t, area_f = overlap.sum(axis=1), overlap.sum(axis=0)
    by_label = {r.label: r for r in rocks}
    names = {"circularity": config.circularity.variable, "size": config.size.variable, "colour": config.colour.variable}
    correct = {k: 0 for k in names}
    matched = 0
    for t in range(1, nt + 1):
        for f in np.nonzero(overlap[t, 1:])[0] + 1:
            iou = overlap[t, f] / (area_t[t] + area_f[f] - overlap[t, f])
            if iou >= 0.5 and f in by_label:
                matched += 1
                tr, fr = scene.rocks[t - 1], by_label[int(f)]
                for k, var in names.items():
                    correct[k] += int(fr.categories[var] == getattr(tr, k))
                break
    return SceneScore(inter, union, nt, nf, matched, correct)


def summarise(scores: list[SceneScore]) -> dict[str, float]:
    """Pooled scores of many scenes: IoU (pooled and mean per scene), recall, precision,
    feature accuracy per feature and over all three."""
    inter = sum(s.intersection for s in scores)
    union = sum(s.union for s in scores)
    nt = sum(s.true_rocks for s in scores)
    nf = sum(s.found_rocks for s in scores)
    m = sum(s.matched for s in scores)
    out = {"scenes": float(len(scores)), "iou": inter / union if union else 1.0,
           "mean_scene_iou": float(np.mean([s.iou for s in scores])) if scores else 1.0,
           "recall": m / nt if nt else 1.0, "precision": m / nf if nf else 1.0,
           "true_rocks": float(nt), "found_rocks": float(nf), "matched": float(m)}
    total = 0
    for k in ("circularity", "size", "colour"):
        c = sum(s.correct.get(k, 0) for s in scores)
        total += c
        out[f"accuracy_{k}"] = c / m if m else 1.0
    out["feature_accuracy"] = total / (3 * m) if m else 1.0
    return out
