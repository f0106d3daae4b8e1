"""``OUTDIR/results.jsonl``: one JSON line per finished mission, appended atomically.

Only the process that runs the experiment writes the file (workers return their rows to
it).  Each row is written by one ``write`` call on a file opened for appending and flushed
to disk before the next mission is counted as done, so a run killed at any moment leaves
whole lines, except at worst a last line cut short, which :func:`read_results` reports
and :func:`repair_results` removes before a resumed run appends to the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Iterable

from knowledge.errors import GeoplanError

__all__ = ["RESULTS", "EXPERIMENT_JSON", "METRICS", "FIELDS", "TIMING_FIELDS", "ResultsFile", "read_results", "repair_results", "row_key",
           "without_timings"]

#: The file name of the results in an experiment's output folder.
RESULTS = "results.jsonl"
#: What a run records of its experiment, in the output folder.
EXPERIMENT_JSON = "experiment.json"
#: The metrics of a row that the report compares, with their titles (the paper's Tables I and II).
METRICS = {"information_gain": "Information gain (bits)", "accuracy": "Accuracy score"}
#: The fields every row has (``error`` is None for a mission that finished).
FIELDS = ("policy", "planner", "options", "budget", "trial", "seed", "start", "information_gain", "accuracy",
          "uniform_accuracy", "steps", "budget_spent", "spent", "readings", "plan_seconds", "mission_seconds",
          "cpu_seconds", "error")
#: The fields that depend on the machine, the executor and the load: everything else in a
#: row is the same for the same mission whatever ran it.
TIMING_FIELDS = ("plan_seconds", "mission_seconds", "cpu_seconds")


def row_key(row: dict[str, Any]) -> tuple[str, float, int]:
    """``(policy, budget, trial)``: what identifies a mission of an experiment."""
    return (str(row["policy"]), float(row["budget"]), int(row["trial"]))


def without_timings(row: dict[str, Any]) -> dict[str, Any]:
    """The row without the fields of :data:`TIMING_FIELDS`."""
    return {k: v for k, v in row.items() if k not in TIMING_FIELDS}


class ResultsFile:
    """Appends rows to ``results.jsonl``, each in one write, each on disk before the next."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as exc:
            raise GeoplanError(f"{self.path}: cannot open the results file ({exc.strerror})") from None

    def append(self, row: dict[str, Any]) -> None:
        data = (json.dumps(row, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")
        view = memoryview(data)
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
            os.fsync(self._fd)
        except OSError as exc:
            raise GeoplanError(f"{self.path}: cannot append a result ({exc.strerror})") from None

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> "ResultsFile":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_results(path: str | Path) -> tuple[list[dict[str, Any]], bool]:
    """The rows of a results file, and whether its last line was cut short (and left out).

    A mission recorded twice (a failed mission run again with ``--retry-failed``) keeps its
    last row.

    Raises
    ------
    GeoplanError
        If a line other than the last is not a JSON object: the file was edited or damaged.
    """
    p = Path(path)
    if not p.exists():
        return [], False
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise GeoplanError(f"{p}: cannot read the results ({exc.strerror})") from None
    lines = data.split(b"\n")
    tail = lines.pop()  # after the last newline: empty unless a write was cut short
    cut = bool(tail.strip())
    rows: dict[tuple[str, float, int], dict[str, Any]] = {}
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            key = row_key(row)
        except (ValueError, KeyError, TypeError):
            raise GeoplanError(f"{p}:{number}: not a result row (a JSON object with policy, budget and trial); "
                               "the file was edited or damaged: remove the line and run again with --resume") \
                from None
        rows.pop(key, None)
        rows[key] = row
    return list(rows.values()), cut


def repair_results(path: str | Path, drop: Iterable[tuple[str, float, int]] = ()) -> int:
    """Remove a last line cut short, and the rows of the missions in ``drop``; return how many rows went.

    The file is rewritten atomically (or only truncated, when nothing but a cut line goes).
    """
    from ..files import atomic_write

    p = Path(path)
    if not p.exists():
        return 0
    data = p.read_bytes()
    end = data.rfind(b"\n") + 1
    drop = set(drop)
    if not drop:
        if end < len(data):
            os.truncate(p, end)
            return 1
        return 0
    kept, gone = [], 0
    for line in data[:end].split(b"\n")[:-1]:
        if line.strip() and row_key(json.loads(line)) in drop:
            gone += 1
        else:
            kept.append(line + b"\n")
    gone += end < len(data)
    atomic_write(p, lambda fh: fh.write(b"".join(kept)), "results file")
    return gone
