"""The acceptance figures of docs/planners.md from an experiment's results.

Run:  python benchmarks/planner_acceptance.py out/planners [--best Lookahead] [--baselines Greedy GreedyPlus]

For each budget and baseline: the trials both finished, the means, the ratio best / baseline
of the mean information gain, the mean paired difference with its standard error, the wins
of the best out of N, the one-sided paired Wilcoxon signed-rank p (best > baseline; zero
differences dropped), the same for accuracy, and the mean CPU seconds per mission of each
policy (the runner's ``cpu_seconds``: the worker process's CPU time for the mission).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("outdir")
    ap.add_argument("--best", default="Lookahead")
    ap.add_argument("--baselines", nargs="+", default=["Greedy", "GreedyPlus"])
    args = ap.parse_args()
    rows = [json.loads(line) for line in (Path(args.outdir) / "results.jsonl").read_text().splitlines() if line]
    by: dict[tuple[str, float], dict[int, dict]] = defaultdict(dict)
    for r in rows:
        if r.get("error") is None:
            by[(r["policy"], float(r["budget"]))][int(r["trial"])] = r
    budgets = sorted({b for _, b in by})
    print("| budget | baseline | N | best mean | baseline mean | ratio | gain diff +/- se | wins | p (one-sided) "
          "| accuracy diff +/- se | p acc | CPU s best | CPU s baseline |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for b in budgets:
        best = by.get((args.best, b), {})
        for base_name in args.baselines:
            base = by.get((base_name, b), {})
            trials = sorted(set(best) & set(base))
            if len(trials) < 2:
                continue
            cells = []
            for metric in ("information_gain", "accuracy"):
                x = np.array([best[t][metric] for t in trials])
                y = np.array([base[t][metric] for t in trials])
                d = x - y
                se = d.std(ddof=1) / np.sqrt(len(d))
                p = wilcoxon(x, y, alternative="greater").pvalue if np.any(d != 0) else 1.0
                cells.append((x.mean(), y.mean(), d.mean(), se, int((d > 0).sum()), p))
            (xm, ym, dm, se, wins, p), (_, _, da, sea, _, pa) = cells
            cpu_best = np.mean([best[t]["cpu_seconds"] for t in trials])
            cpu_base = np.mean([base[t]["cpu_seconds"] for t in trials])
            print(f"| {b:g} | {base_name} | {len(trials)} | {xm:.2f} | {ym:.2f} | {xm / ym:.3f} | {dm:+.2f} +/- {se:.2f} "
                  f"| {wins}/{len(trials)} | {p:.2g} | {da:+.2f} +/- {sea:.2f} | {pa:.2g} | {cpu_best:.2f} | {cpu_base:.2f} |")
    print()
    print("| policy | budget | N | information gain mean (sd) | accuracy mean (sd) | CPU s / mission | plan wall ms / decision "
          "| budget share by sensor |")
    print("|---|---|---|---|---|---|---|---|")
    for (name, b), done in sorted(by.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        rs = list(done.values())
        g = np.array([r["information_gain"] for r in rs])
        a = np.array([r["accuracy"] for r in rs])
        cpu = np.mean([r["cpu_seconds"] for r in rs])
        ms = 1000 * sum(r["plan_seconds"] for r in rs) / sum(r["steps"] for r in rs)
        spent: dict[str, float] = defaultdict(float)
        for r in rs:
            for sensor, v in r["spent"].items():
                spent[sensor] += v
        total = sum(spent.values()) or 1.0
        share = ", ".join(f"{k} {v / total:.0%}" for k, v in sorted(spent.items()))
        print(f"| {name} | {b:g} | {len(g)} | {g.mean():.2f} ({g.std(ddof=1) if len(g) > 1 else 0:.2f}) "
              f"| {a.mean():.2f} ({a.std(ddof=1) if len(a) > 1 else 0:.2f}) | {cpu:.2f} | {ms:.1f} | {share} |")


if __name__ == "__main__":
    main()
