"""Where an experiment's missions run: in this process, on a local process pool, on a Dask cluster.

Every mission is one call of :func:`run_task` (one seeded :func:`geoplan.simulate.run_mission`),
so its row is the same whatever runs it.  A planner's own parallelism (the options of
:data:`~geoplan.experiments.spec.PARALLEL_OPTIONS`) is set to 1: one mission per core.  Each
executor yields ``(task, row or None, why)`` as missions finish (:func:`run_tasks`); a worker
process that dies is recorded against the mission it ran (:data:`DIED`), the others go on.
"""

from __future__ import annotations

import logging
import os
import time
import traceback
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterator, cast

from knowledge.errors import GeoplanError

from ..mission import Mission
from .spec import PARALLEL_OPTIONS, Task
from .spec_file import planner_parameters

__all__ = ["run_task", "run_tasks", "DIED", "Outcome"]

log = logging.getLogger(__name__)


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
        ctx.set_forkserver_preload(["geoplan.experiments.executors", "geoplan.simulate", "geoplan.planners.mcts"])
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
            futures: dict[Future[Any], Task] = {pool.submit(run, t): t for t in pending}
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
    client: Any = scheduler if isinstance(scheduler, Client) else None
    if client is None:
        try:
            client = cast("Callable[..., Any]", Client)(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise GeoplanError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with "
                               "'dask scheduler' and workers with 'dask worker ADDRESS --nthreads 1'") from None
    try:
        [shared] = client.scatter([mission], broadcast=True)
        futures = {client.submit(run_task, shared, t, pure=False,
                                 key=f"geoplan-{t.policy.name}-{t.budget:g}-{t.trial}-{os.getpid()}-{time.time_ns()}"): t
                   for t in tasks}
        for fut in cast("Callable[..., Iterator[Any]]", dask_completed)(futures):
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


def run_tasks(mission: Mission, tasks: list[Task], executor: str, workers: int = 1,
              scheduler: Any = None) -> Iterator[Outcome]:
    """Run ``tasks`` with ``executor``: ``serial`` (this process), ``local`` (a pool of
    ``workers`` processes, at most one per task) or ``dask`` (the cluster of ``scheduler``)."""
    if executor == "dask":
        return _dask(mission, tasks, scheduler)
    if executor == "local":
        return _local(mission, tasks, min(workers, len(tasks)))
    return _serial(mission, tasks)
