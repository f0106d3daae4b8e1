"""Run an experiment's missions, resumably: :func:`run_experiment`.

Every mission is one call of :func:`~geoplan.experiments.executors.run_task` (one seeded
:func:`geoplan.simulate.run_mission`), so its row is the same whatever runs it: in this
process (``workers=1``), in a pool of ``workers`` processes, or on the workers of a Dask
``distributed`` scheduler (the executors of :mod:`geoplan.experiments.executors`).  A mission
that raises is recorded with its error and the run goes on.  Rows are appended to
``OUTDIR/results.jsonl`` as missions finish; ``resume=True`` runs exactly the missions that
have no row yet, after checking that the folder's results come from the same experiment.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from knowledge.errors import GeoplanError

from .executors import DIED, run_task, run_tasks  # noqa: F401 - DIED re-exported
from .results import EXPERIMENT_JSON, RESULTS, ResultsFile, read_results, repair_results, row_key
from .spec import ExperimentSpec

__all__ = ["run_task", "run_experiment", "RunSummary", "default_workers", "EXPERIMENT_JSON"]

log = logging.getLogger(__name__)


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


# -- the run ---------------------------------------------------------------------------
@dataclass
class RunSummary:
    """What one call of :func:`run_experiment` did."""

    outdir: Path
    planned: int
    already_done: int
    ran: int = 0
    failures: int = 0
    missing: int = 0
    wall_seconds: float = 0.0
    executor: str = "local"
    workers: int = 1
    notes: list[str] = field(default_factory=list)


def _check_resumable(spec: ExperimentSpec, recorded: dict[str, Any], outdir: Path) -> None:
    old = recorded.get("experiment", {})
    how = (f"run the original experiment with --resume, or write into a new folder instead of {outdir}")
    if old.get("fingerprint") != spec.fingerprint:
        raise GeoplanError(f"{outdir}: its results come from other mission or knowledge files than "
                           f"{spec.mission.source} (they were changed since); {how}")
    if old.get("seed") != spec.seed:
        raise GeoplanError(f"{outdir}: its results use base seed {old.get('seed')}, the experiment says "
                           f"{spec.seed}; {how}")
    before = {p["name"]: p for p in old.get("policies", [])}
    for p in spec.policies:
        q = before.get(p.name)
        if q is not None and (q["planner"], q["options"]) != (p.planner, p.options):
            raise GeoplanError(f"{outdir}: policy '{p.name}' was {q['planner']} with options {q['options']}, "
                               f"now {p.planner} with {p.options}; rename the changed policy, or {how}")


def _check_rows(spec: ExperimentSpec, rows: list[dict[str, Any]], path: Path) -> None:
    """The rows to complete must be those this experiment would write (even without experiment.json)."""
    how = "run the original experiment with --resume, or write into a new folder"
    for r in rows:
        try:
            p = spec.policy(r["policy"])
        except KeyError:
            continue  # a policy left out of this run (--policies): its rows stay as they are
        if (r.get("planner"), r.get("options")) != (p.planner, p.options):
            raise GeoplanError(f"{path}: policy '{p.name}' was {r.get('planner')} with options {r.get('options')}, "
                               f"now {p.planner} with {p.options}; rename the changed policy, or {how}")
        if r.get("seed") != spec.seed + int(r["trial"]):
            raise GeoplanError(f"{path}: trial {r['trial']} was played with seed {r.get('seed')}, this experiment "
                               f"gives it {spec.seed + int(r['trial'])} (base seed {spec.seed}); {how}")


def _merged(old: dict[str, Any] | None, spec: ExperimentSpec) -> dict[str, Any]:
    """The experiment as recorded: this run's, with the policies and budgets of earlier runs kept."""
    new = spec.to_json()
    if old:
        names = {p["name"] for p in new["policies"]}
        new["policies"] += [p for p in old.get("policies", []) if p["name"] not in names]
        new["budgets"] = sorted(set(new["budgets"]) | set(old.get("budgets", [])))
        new["trials"] = max(new["trials"], old.get("trials", 0))
    return new


def run_experiment(spec: ExperimentSpec, outdir: str | Path, workers: int | None = None, scheduler: Any = None,
                   resume: bool = False, retry_failed: bool = False, progress: bool = True,
                   report: bool = True, on_row: Callable[[dict[str, Any]], None] | None = None) -> RunSummary:
    """Run the missions of ``spec`` that ``outdir`` does not hold yet; append their rows.

    Parameters
    ----------
    spec
        The experiment (overrides applied).
    outdir
        The output folder: ``results.jsonl``, ``experiment.json`` and, unless ``report`` is
        False, the report (:func:`geoplan.experiments.report.write_report`).
    workers
        Processes of the local pool (default: the cores available); 1 runs in this process.
        Ignored with ``scheduler`` (the cluster's workers run the missions).
    scheduler
        A Dask scheduler address (``tcp://host:port``) or a ``distributed.Client``: run the
        missions on that cluster instead of the local pool.
    resume
        Complete the results already in ``outdir`` (they must come from the same mission
        files, seed and policy definitions).  Without it, ``outdir`` must hold no results.
    retry_failed
        With ``resume``, run again the missions recorded with an error.
    progress
        Show a progress bar on standard error (missions done, failures, time left).

    Raises
    ------
    GeoplanError
        If ``outdir`` holds results and ``resume`` is False, or holds results of another
        experiment, or cannot be written.
    """
    from ..report import write_json

    out = Path(outdir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GeoplanError(f"{out}: cannot create the output folder ({exc.strerror})") from None
    results = out / RESULTS
    meta_path = out / EXPERIMENT_JSON
    recorded: dict[str, Any] | None = None
    if meta_path.exists():
        try:
            recorded = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise GeoplanError(f"{meta_path}: cannot read the record of the experiment ({exc})") from None
    if results.exists() and results.stat().st_size > 0 and not resume:
        raise GeoplanError(f"{out} already holds results; add --resume to complete them, or choose another "
                           "output folder")
    if resume and recorded is not None:
        _check_resumable(spec, recorded, out)
    rows, cut = read_results(results)
    if resume:
        _check_rows(spec, rows, results)
    notes = []
    failed = {row_key(r) for r in rows if r.get("error")}
    if cut or (retry_failed and failed):
        gone = repair_results(results, failed if retry_failed else ())
        if cut:
            notes.append("removed a last line cut short by an interrupted run")
        if retry_failed and failed:
            notes.append(f"running again {len(failed)} failed mission(s)")
        rows, _ = read_results(results)
        log.info("removed %d row(s) from %s", gone, results)
    done = {row_key(r) for r in rows}
    tasks = spec.tasks()
    todo = [t for t in tasks if t.key not in done]
    n_workers = 0 if scheduler is not None else (workers or default_workers())  # 0: the cluster's
    executor = "dask" if scheduler is not None else ("local" if n_workers > 1 else "serial")
    summary = RunSummary(out, len(tasks), len(tasks) - len(todo), executor=executor, workers=n_workers, notes=notes)
    runs: list[dict[str, Any]] = list(recorded.get("runs", [])) if recorded else []
    meta = {"format": 1, "experiment": _merged(recorded.get("experiment") if recorded else None, spec), "runs": runs}
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    run_record: dict[str, Any] = {"started": started, "executor": executor, "workers": n_workers,
                  "scheduler": None if scheduler is None else scheduler if isinstance(scheduler, str) else
                  str(getattr(getattr(scheduler, "scheduler", None), "address", scheduler)),
                  "planned": len(tasks), "already_done": summary.already_done, "ran": 0, "failures": 0,
                  "wall_seconds": None, "finished": False}
    runs.append(run_record)
    write_json(meta, meta_path)

    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="mission", desc=spec.name, dynamic_ncols=True,
                   postfix={"failures": 0}, mininterval=0.5)
    try:
        if todo:
            with ResultsFile(results) as sink:
                for task, row, why in run_tasks(spec.mission, todo, executor, n_workers, scheduler):
                    if row is None:
                        summary.missing += 1
                        notes.append(f"{task.policy.name} budget {task.budget:g} trial {task.trial}: {why}")
                    else:
                        sink.append(row)
                        summary.ran += 1
                        if row["error"]:
                            summary.failures += 1
                            log.warning("%s budget %g trial %d failed: %s", task.policy.name, task.budget,
                                        task.trial, row["error"])
                        if on_row is not None:
                            on_row(row)
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(failures=summary.failures, refresh=False)
    finally:
        if bar is not None:
            bar.close()
        summary.wall_seconds = time.perf_counter() - t0
        run_record.update(ran=summary.ran, failures=summary.failures, wall_seconds=round(summary.wall_seconds, 3),
                          finished=summary.missing == 0 and summary.ran == len(todo))
        write_json(meta, meta_path)
    if report:
        from .report import write_report

        write_report(out)
    return summary
