"""What the accuracy benchmarks print alike: the run's CPU and wall time with the machine's
load, and small numbers that would round to zero (measure_accuracy.py, step_gain_accuracy.py,
proto_merged_bp.py)."""

from __future__ import annotations

import os
import time

__all__ = ["clock", "timing", "num"]


def clock() -> tuple[float, float]:
    """(CPU, wall) now, to pass to :func:`timing` later."""
    return time.process_time(), time.perf_counter()


def timing(start: tuple[float, float]) -> str:
    """CPU and wall time since ``start`` and the load average (1/5/15 min)."""
    cpu, wall = clock()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"CPU {cpu - start[0]:.1f} s, wall {wall - start[1]:.1f} s, load average (1/5/15 min) {load}"


def num(x: float, digits: int = 4) -> str:
    """``digits`` decimals, or two significant digits where that would show 0 (exact inference's rounding)."""
    return f"{x:.{digits}f}" if x >= 10.0 ** -digits or x == 0 else f"{x:.1e}"
