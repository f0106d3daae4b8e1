"""The commands of experiments: ``experiment`` (run seeded missions, resumably) and ``report``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from geoplan.errors import GeoplanError

from ._args import Add, _budget

__all__ = ["add_commands"]


def cmd_experiment(args: argparse.Namespace) -> int:
    from geoplan.experiments import load_experiment, run_experiment

    if args.workers is not None and args.workers < 1:
        raise GeoplanError(f"--workers {args.workers}: give at least 1 worker process")
    if args.retry_failed and not args.resume:
        raise GeoplanError("--retry-failed completes an earlier run: add --resume")
    spec = load_experiment(args.spec).with_overrides(args.trials, args.budgets, args.policies)
    try:
        summary = run_experiment(spec, args.output, workers=args.workers, scheduler=args.scheduler,
                                 resume=args.resume, retry_failed=args.retry_failed, progress=not args.quiet,
                                 report=not args.no_report)
    except KeyboardInterrupt:
        print(f"interrupted: the finished missions are in {Path(args.output) / 'results.jsonl'}; run the same "
              "command with --resume to complete them", file=sys.stderr)
        return 130
    for note in summary.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"{spec.name}: {summary.ran} mission(s) run ({summary.failures} failed), {summary.already_done} already "
          f"done, {summary.missing} missing, of {summary.planned}; {summary.wall_seconds:.1f} s wall "
          f"({summary.executor}" + (f", {summary.workers} worker(s))" if summary.workers else ")"))
    print(f"wrote {Path(args.output) / 'results.jsonl'}")
    if not args.no_report:
        print(f"wrote {Path(args.output) / 'report.md'}")
    if summary.missing:
        print(f"{summary.missing} mission(s) did not run: complete them with --resume", file=sys.stderr)
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from geoplan.experiments import write_report

    for path in write_report(args.outdir, figures=not args.no_figures):
        print(f"wrote {path}")
    return 0


def add_commands(add: Add) -> None:
    """The sub-commands of this module, in the order ``geoplan --help`` lists them."""
    sp = add("experiment", cmd_experiment, "run an experiment file's seeded missions (resumable) and report them")
    sp.add_argument("spec", metavar="SPEC", help="experiment file, or PACK:NAME for a built-in pack's "
                    "(e.g. mars:paper_tables)")
    sp.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                    help="folder for results.jsonl, experiment.json and the report")
    sp.add_argument("--workers", "-j", type=int, metavar="N", help="local worker processes (default: the cores "
                    "available; 1 runs in this process)")
    sp.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://host:8786 "
                    "(needs geoplan[dask])")
    sp.add_argument("--resume", action="store_true", help="run only the missions OUTDIR has no result for")
    sp.add_argument("--retry-failed", action="store_true", help="with --resume: run failed missions again")
    sp.add_argument("--trials", type=int, metavar="N", help="override the number of trials")
    sp.add_argument("--budgets", type=_budget, nargs="+", metavar="B", help="override the budgets")
    sp.add_argument("--policies", nargs="+", metavar="NAME", help="run only these policies of the file")
    sp.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    sp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")

    sp = add("report", cmd_report, "write the report of an experiment's results (tables, tests, figures)")
    sp.add_argument("outdir", metavar="OUTDIR", help="the output folder of 'geoplan experiment'")
    sp.add_argument("--no-figures", action="store_true", help="tables only")
