"""Experiments: many seeded missions of several policies at several budgets, run and reported.

An experiment file (:func:`load_experiment`, docs/experiments.md) names a domain pack, the
policies, the budgets, the trials and a base seed; :func:`run_experiment` runs its
missions on a local process pool or a Dask cluster into ``OUTDIR/results.jsonl``
(resumably); :func:`write_report` writes the tables, paired tests, rankings and figures.
"""

from .report import write_report
from .results import FIELDS, RESULTS, TIMING_FIELDS, read_results, without_timings
from .runner import RunSummary, default_workers, run_experiment, run_task
from .summary import Summary, load_summary, summarise
from .spec import ExperimentSpec, Policy, Reference, Task, resolve_experiment_path, schema_path
from .spec_file import load_experiment, load_reference, planner_parameters

__all__ = [
    # experiment files
    "ExperimentSpec", "Policy", "Task", "Reference", "load_experiment", "load_reference", "planner_parameters",
    "resolve_experiment_path", "schema_path",
    # running
    "run_experiment", "run_task", "RunSummary", "default_workers",
    # results and reports
    "RESULTS", "FIELDS", "TIMING_FIELDS", "read_results", "without_timings", "Summary", "summarise",
    "load_summary", "write_report",
]
