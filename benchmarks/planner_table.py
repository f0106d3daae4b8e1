"""Compare planners over seeded missions (paper Tables I and II): a thin wrapper of ``geoplan experiment``.

Run:  python benchmarks/planner_table.py [--trials 50] [--budgets 100] [--planners random fixed greedy] [--jobs 2]
                                         [-o OUTDIR]

It writes an experiment file for the planners given (``NAME`` or ``NAME:KEY=VALUE,...``,
e.g. ``mcts:iterations=50``) into OUTDIR (default: a temporary folder), runs it with
:func:`geoplan.experiments.run_experiment` (trial i = seed i for every planner and budget)
and prints the report's tables: mean (standard deviation) beside the paper's figures, the
rankings and the paired comparisons (mean difference, its standard error, wins, Wilcoxon p).
The experiment files of ``domains/*/experiments/`` do the same with ``geoplan experiment``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
warnings.filterwarnings("ignore")

#: The paper's names of the planners, so that its numbers stand beside ours.
PAPER_NAMES = {"random": "Random", "fixed": "Fixed", "greedy": "Greedy", "mcts:iterations=50": "MCTS-50",
               "mcts:iterations=100": "MCTS-100"}


def _policy(text: str) -> tuple[str, dict]:
    name, _, opts = text.partition(":")
    options = {}
    for pair in filter(None, opts.split(",")):
        key, _, value = pair.partition("=")
        try:
            options[key] = json.loads(value)
        except json.JSONDecodeError:
            options[key] = value
    return name, options


def main(argv: list[str] | None = None) -> None:
    from geoplan.experiments import load_experiment, run_experiment

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pack", default=str(ROOT / "domains" / "mars"))
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--budgets", type=float, nargs="+", default=[100])
    ap.add_argument("--planners", nargs="+", default=["random", "fixed", "greedy"],
                    help="planner names, with options as NAME:KEY=VALUE,..., e.g. mcts:iterations=50")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("-o", "--output", help="output folder (default: a temporary one)")
    args = ap.parse_args(argv)
    out = Path(args.output or tempfile.mkdtemp(prefix="planner_table-"))
    out.mkdir(parents=True, exist_ok=True)
    policies = {}
    for text in args.planners:
        planner, options = _policy(text)
        policies[PAPER_NAMES.get(text, text.replace(":", "-").replace("=", "").replace(",", "-"))] = \
            {"planner": planner, "options": options}
    spec = {"geoplan-experiment": 1, "name": "planner-table", "pack": str(Path(args.pack).resolve()),
            "policies": policies, "budgets": args.budgets, "trials": args.trials, "seed": 0}
    paper = ROOT / "domains" / "mars" / "experiments" / "paper_results.yaml"
    if Path(args.pack).resolve() == (ROOT / "domains" / "mars").resolve():
        spec["reference"] = str(paper)
    path = out / "spec.yaml"
    path.write_text(json.dumps(spec, indent=1) + "\n", encoding="utf-8")  # JSON is YAML
    run_experiment(load_experiment(path), out, workers=args.jobs, resume=True)
    print((out / "report.md").read_text(encoding="utf-8").split("## Budget spent per sensor")[0])
    print(f"results and figures in {out}")


if __name__ == "__main__":
    main()
