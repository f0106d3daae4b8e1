"""Start-up and refusal times of the command line, beside ``python -c pass``.

Run:  python benchmarks/bench_startup.py [--repeat N]

Each command runs N times (default 5) in a fresh process; the median wall time and the median
CPU time (user + system, of the child process) are printed.  On a busy machine the wall time
grows with the load while the CPU time does not, so both are given, with the load average.

Measured:

* ``python -c pass`` (the floor), ``geoplan --help``, ``geoplan validate mars``: the targets
  are under 0.5 s;
* the refusals, which must come within 2 s and without building anything: an alias bomb
  (``validate``), a 2000 x 2000 query (exact and online engines), ``simulate`` into a folder
  that holds outputs already;
* also the peak resident memory of each (``ru_maxrss`` of the child), in MB.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _alias_bomb(folder: Path) -> Path:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    lines += ["geoplan: 1", 'domain: {name: bomb, version: "1"}', "variables:",
              "  L: {role: target, states: [p, q], parents: *a8}"]
    path = folder / "bomb.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def run(cmd: list[str], repeat: int, expect: int) -> tuple[float, float, float]:
    """Median wall and CPU seconds and the largest peak memory (MB) of ``cmd`` run ``repeat`` times."""
    walls, cpus, peak = [], [], 0.0
    for _ in range(repeat):
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        walls.append(time.perf_counter() - start)
        code = os.waitstatus_to_exitcode(status)
        if code != expect:
            raise SystemExit(f"{' '.join(cmd)} exited {code}, expected {expect}")
        cpus.append(usage.ru_utime + usage.ru_stime)
        peak = max(peak, usage.ru_maxrss / 1024)
    return statistics.median(walls), statistics.median(cpus), peak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    py = sys.executable
    geoplan = [py, "-m", "geoplan"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        bomb = _alias_bomb(folder)
        full = folder / "full"
        full.mkdir()
        (full / "mission.json").write_text("{}", encoding="utf-8")
        cases = [
            ("python -c pass", [py, "-c", "pass"], 0),
            ("geoplan --help", [*geoplan, "--help"], 0),
            ("geoplan validate mars", [*geoplan, "validate", "mars"], 0),
            ("refusal: validate an alias bomb", [*geoplan, "validate", str(bomb)], 1),
            ("refusal: query --grid 2000x2000 (exact)", [*geoplan, "query", "mars", "--grid", "2000x2000",
                                                         "-t", "L[0,0]"], 1),
            ("refusal: query --grid 2000x2000 --engine online", [*geoplan, "query", "mars", "--grid", "2000x2000",
                                                                 "-t", "L[0,0]", "--engine", "online"], 1),
            ("refusal: simulate over existing outputs", [*geoplan, "simulate", "mars", "-o", str(full)], 1),
        ]
        print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; median of {args.repeat} runs")
        print(f"{'command':<50} {'wall s':>8} {'CPU s':>8} {'peak MB':>8}")
        for label, cmd, expect in cases:
            wall, cpu, peak = run(cmd, args.repeat, expect)
            print(f"{label:<50} {wall:>8.3f} {cpu:>8.3f} {peak:>8.0f}", flush=True)


if __name__ == "__main__":
    main()
