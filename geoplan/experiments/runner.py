"""Run an experiment's missions on a local process pool or a Dask cluster, resumably.

Every mission is one call of :func:`run_task` (one seeded :func:`geoplan.simulate.run_mission`),
so its row is the same whatever runs it: in this process (``workers=1``), in a pool of
``workers`` processes, or on the workers of a Dask ``distributed`` scheduler.  A planner's
own parallelism (the options of :data:`~geoplan.experiments.spec.PARALLEL_OPTIONS`) is set
to 1: one mission per core.  A mission that raises is recorded with its error and the run
goes on.  Rows are appended to ``OUTDIR/results.jsonl`` as missions finish; ``resume=True``
runs exactly the missions that have no row yet.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import time
import traceback
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from knowledge.errors import GeoplanError

from ..mission import Mission
from .results import RESULTS, ResultsFile, read_results, repair_results, row_key
from .spec import PARALLEL_OPTIONS, ExperimentSpec, Task, planner_parameters

__all__ = ["run_task", "run_experiment", "RunSummary", "default_workers", "EXPERIMENT_JSON"]

log = logging.getLogger(__name__)

#: What a run records of its experiment, in the output folder.
EXPERIMENT_JSON = "experiment.json"


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _round(x: float) -> float:
    return float(f"{x:.12g}")


def _head(task: Task) -> dict[str, Any]:
    p = task.policy
    return {"policy": p.name, "planner": p.planner, "options": dict(p.options), "budget": float(task.budget),
            "trial": int(task.trial), "seed": int(task.seed)}


def _error_row(task: Task, error: str, trace: str = "") -> dict[str, Any]:
    """The row of a mission that failed: no scores, the error (and the last frames of its traceback)."""
    row = _head(task)
    row.update(start=None, information_gain=None, accuracy=None, uniform_accuracy=None, steps=None,
               budget_spent=None, spent=None, readings=None, plan_seconds=None, mission_seconds=None,
               cpu_seconds=None, error=error, traceback=trace)
    return row


#: The error recorded for a mission whose worker process died while running it alone.
DIED = "WorkerDied: the process running the mission died (killed by a signal, or out of memory)"


def run_task(mission: Mission, task: Task) -> dict[str, Any]:
    """Play one mission of an experiment and return its row (never raises for the mission's sake).

    Returns
    -------
    dict
        The fields of :data:`~geoplan.experiments.results.FIELDS`; for a mission that raised,
        the metrics are None and ``error`` says ``Type: message`` (``traceback`` holds the
        last frames).
    """
    from ..simulate import run_mission

    policy = task.policy
    options = dict(policy.options)
    row = _head(task)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        params = planner_parameters(policy.planner)
        for name in PARALLEL_OPTIONS:
            if params is not None and name in params:
                options[name] = 1
        result = run_mission(mission.with_budget(task.budget), policy.planner, task.seed, options)
        final = result.log["final"]
        spent: dict[str, float] = {s: 0.0 for s in mission.sensors}
        readings: dict[str, int] = {s: 0 for s in mission.sensors}
        for step in result.log["steps"]:
            sensor = step["observation"].get("sensor")
            if sensor is not None:
                spent[sensor] = spent.get(sensor, 0.0) + float(step["cost"])
                readings[sensor] = readings.get(sensor, 0) + 1
        row.update(start=result.log["start"], information_gain=final["information_gain"], accuracy=final["accuracy"],
                   uniform_accuracy=final["uniform_accuracy"], steps=final["steps"],
                   budget_spent=final["budget_spent"], spent={k: _round(v) for k, v in spent.items()},
                   readings=readings, plan_seconds=_round(result.timings["total_plan_seconds"]), error=None)
    except Exception as exc:  # the mission's failure is its result; the experiment goes on
        row = _error_row(task, f"{type(exc).__name__}: {exc}", "".join(traceback.format_exc(limit=-8)))
    row["mission_seconds"] = _round(time.perf_counter() - wall)
    row["cpu_seconds"] = _round(time.process_time() - cpu)
    return row


# -- executors: each yields (task, row or None, why) as missions finish -------------------
_WORKER_MISSION: Mission | None = None


def _pool_init(mission: Mission) -> None:
    global _WORKER_MISSION
    import warnings

    warnings.filterwarnings("ignore", category=FutureWarning, module=r"pgmpy(\.|$)")
    _WORKER_MISSION = mission


def _pool_task(task: Task) -> dict[str, Any]:
    assert _WORKER_MISSION is not None, "the pool worker was not initialised with the mission"
    return run_task(_WORKER_MISSION, task)


Outcome = tuple[Task, "dict[str, Any] | None", str]


def _serial(mission: Mission, tasks: list[Task]) -> Iterator[Outcome]:
    for task in tasks:
        yield task, run_task(mission, task), ""


def _new_pool(mission: Mission, workers: int) -> ProcessPoolExecutor:
    import multiprocessing as mp

    # 'forkserver': workers start clean (no copied locks or threads of this process), forked
    # from a server that has imported geoplan once, rather than importing it each ('spawn')
    ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["geoplan.experiments.runner", "geoplan.simulate", "geoplan.planners.mcts"])
    return ProcessPoolExecutor(workers, mp_context=ctx, initializer=_pool_init, initargs=(mission,))


def _local(mission: Mission, tasks: list[Task], workers: int,
           run: Callable[[Task], dict[str, Any]] = _pool_task) -> Iterator[Outcome]:
    """Run ``tasks`` on a pool of ``workers`` processes.

    If a worker process dies (a signal, the memory exhausted), the pool breaks and every
    unfinished mission with it.  The first unfinished ones (those that may have been
    running) then run one by one, each in a pool of its own: the one whose process dies
    again is recorded as failed (:data:`DIED`), and the rest continue on a new pool.
    """
    pending = list(tasks)  # in submission order
    while pending:
        pool = _new_pool(mission, workers)
        broken = False
        try:
            futures: dict[Future, Task] = {pool.submit(run, t): t for t in pending}
            for fut in as_completed(futures):
                task = futures[fut]
                try:
                    row = fut.result()
                except BrokenProcessPool:
                    broken = True
                    continue
                pending.remove(task)
                yield task, row, ""
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        if not broken:
            return
        suspects, pending = pending[:workers + 1], pending[workers + 1:]
        log.warning("a worker process died; running %d mission(s) one by one to find which", len(suspects))
        for task in suspects:
            alone = _new_pool(mission, 1)
            try:
                row = alone.submit(run, task).result()
            except BrokenProcessPool:
                row = _error_row(task, DIED)
            finally:
                alone.shutdown(wait=True, cancel_futures=True)
            yield task, row, ""


def _dask(mission: Mission, tasks: list[Task], scheduler: Any) -> Iterator[Outcome]:
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise GeoplanError("--scheduler needs Dask's distributed package: pip install 'geoplan[dask]'") from None
    client = scheduler if isinstance(scheduler, Client) else None
    if client is None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise GeoplanError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with "
                               "'dask scheduler' and workers with 'dask worker ADDRESS --nthreads 1'") from None
    try:
        [shared] = client.scatter([mission], broadcast=True)
        futures = {client.submit(run_task, shared, t, pure=False,
                                 key=f"geoplan-{t.policy.name}-{t.budget:g}-{t.trial}-{os.getpid()}-{time.time_ns()}"): t
                   for t in tasks}
        for fut in dask_completed(futures):
            task = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # run_task does not raise: the workers running it died, again and again
                row = _error_row(task, f"WorkerDied: the cluster gave up on the mission ({type(exc).__name__}: "
                                       f"{exc})")
            yield task, row, ""
    finally:
        if client is not scheduler:
            client.close()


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
                if executor == "dask":
                    outcomes = _dask(spec.mission, todo, scheduler)
                elif executor == "local":
                    outcomes = _local(spec.mission, todo, min(n_workers, len(todo)))
                else:
                    outcomes = _serial(spec.mission, todo)
                for task, row, why in outcomes:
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
