"""Perception speed: frames per second on a 640 x 480 image, beside plain SLIC.

Run:  python benchmarks/bench_perception.py [--repeats 10]

The Mars pack's perception file is used with its camera re-declared for a 640 x 480 image
(16 pixels per sub-cell over a 40 x 30 sub-cell footprint; every threshold and cut point
unchanged).  One rendered scene (seed 7) is read ``repeats`` times by the whole pipeline
(normalisation, SLIC, statistics, thresholds, vote, borders, instances, features), and in
the same run scikit-image's ``slic`` alone segments the same image with the same number of
superpixels and compactness.  Wall and CPU time per frame are printed for both.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geoplan.perception import Camera, Perception, load_perception, render_scene  # noqa: E402
from geoplan.sources import load_source  # noqa: E402


def timed(fn, repeats: int) -> tuple[float, float]:
    fn()  # warm up
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - w0) / repeats, (time.process_time() - c0) / repeats


def main(argv: list[str] | None = None) -> int:
    from skimage.segmentation import slic

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args(argv)
    pack = ROOT / "domains" / "mars"
    config = load_perception(pack, load_source(pack))
    config = dataclasses.replace(config, camera=Camera(640, 480, 16.0, 40.0, 30.0, config.camera.offset))
    image = render_scene(config, np.random.default_rng(7)).image
    perception = Perception(config)
    seg = config.segmentation
    n = int(round(640 * 480 / seg.superpixel_size ** 2))
    rgb = image.astype(np.float64) / 255.0
    w_full, c_full = timed(lambda: perception.perceive(image), args.repeats)
    w_slic, c_slic = timed(lambda: slic(rgb, n_segments=n, compactness=seg.compactness, start_label=0), args.repeats)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; image 640x480, "
          f"{n} superpixels, {args.repeats} repeats")
    print(f"plain skimage SLIC : {1 / w_slic:6.2f} frames/s  (wall {w_slic * 1000:7.1f} ms, cpu {c_slic * 1000:7.1f} ms)")
    print(f"geoplan perception : {1 / w_full:6.2f} frames/s  (wall {w_full * 1000:7.1f} ms, cpu {c_full * 1000:7.1f} ms)")
    print(f"perception / SLIC time: {w_full / w_slic:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
