"""Perception accuracy on rendered scenes: rock-pixel IoU, instance recall and precision,
feature-category accuracy, and the UV reading's accuracy.

Run:  python benchmarks/perception_accuracy.py [--seeds 1000-1049] [--pack domains/mars]

Each seed renders one free scene (``geoplan.perception.render_scene``) and one UV image of a
state drawn from the seed; perception reads both with the pack's perception.yaml and a
bare-ground training image rendered with seed 0.  Seeds 1000-1049 are the acceptance set,
never used while the thresholds and cut points were chosen (those came from seeds 1-30).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geoplan.perception import (Perception, load_perception, render_scene, render_uv, score_scene,  # noqa: E402
                                summarise, uv_category)
from geoplan.sources import load_source  # noqa: E402


def seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1000-1049", help="seed range LO-HI (default 1000-1049)")
    ap.add_argument("--pack", default=str(ROOT / "domains" / "mars"))
    args = ap.parse_args(argv)
    model = load_source(args.pack)
    config = load_perception(args.pack, model)
    perception = Perception(config)
    assert config.uv is not None
    scores, uv_ok = [], 0
    t0, c0 = time.perf_counter(), time.process_time()
    todo = seeds(args.seeds)
    for s in todo:
        rng = np.random.default_rng(s)
        scene = render_scene(config, rng)
        result, rocks = perception.perceive(scene.image)
        scores.append(score_scene(scene, result, rocks, config))
        state = int(rng.integers(len(config.uv.states)))
        uv_ok += int(uv_category(render_uv(config, state, rng), config) == state)
    out = summarise(scores)
    out["accuracy_uv"] = uv_ok / len(todo)
    out["wall_seconds"] = time.perf_counter() - t0
    out["cpu_seconds"] = time.process_time() - c0
    print(json.dumps({"seeds": args.seeds, **{k: round(v, 4) for k, v in out.items()}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
