"""Arithmetic on the paper's published Tables I and II: what they imply, and where they cannot hold.

Run:  python benchmarks/paper_consistency.py

Reads ``domains/mars/experiments/paper_results.yaml`` (the published means and standard
deviations, 50 trials each) and prints the numbers quoted in ``docs/reproduction.md``:

1. Table II against the accuracy of a uniform belief: ``1600 / K`` for K classes per cell;
   how many standard errors each entry lies from it, the number of classes it would need,
   and the number of cells it would need with 3 classes.
2. Table I's Random / Greedy ratio against the information a 3-state UV reading can carry
   (at most log2 3 bits): the share of Random's budget that goes to the UV sensor, the
   bits per camera view Random's total then needs, and, in a two-rate model, the bits per
   UV reading the ratio and the scale imply together.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "domains" / "mars" / "experiments" / "paper_results.yaml"

CELLS = 40 * 40          # the location grid of Section V
CLASSES = 3              # "all nodes have three categories"
COSTS = {"camera": 1.0, "uv": 8.0}
MOTIONS = 5              # 5 motions x 2 sensors = the paper's 10 actions


def main() -> None:
    ref = yaml.safe_load(REFERENCE.read_text(encoding="utf-8"))
    n = int(ref["trials"])
    acc, ig = ref["metrics"]["accuracy"], ref["metrics"]["information_gain"]
    budgets = sorted({int(b) for v in acc.values() for b in v})
    out = sys.stdout.write

    out("# 1. Table II (accuracy score) against a uniform belief\n\n")
    for k in (3, 4, 5):
        out(f"uniform belief over {k} classes scores {CELLS / k:.1f} on {CELLS} cells\n")
    values = [(p, b, m, sd) for p, by_b in acc.items() for b, (m, sd) in by_b.items()]
    lo, hi = min(v[2] for v in values), max(v[2] for v in values)
    out(f"the paper's {len(values)} entries lie between {lo:.2f} and {hi:.2f} "
        f"({lo / CELLS:.4f} to {hi / CELLS:.4f} per cell)\n")
    out(f"classes needed for every entry to be at least uniform: K >= {CELLS / lo:.3f}, i.e. "
        f"{math.ceil(CELLS / lo)}\n")
    out(f"cells needed with {CLASSES} classes (uniform = cells / 3 <= lowest entry): at most "
        f"{CLASSES * lo:.0f} of {CELLS} ({CLASSES * lo / CELLS:.1%})\n\n")
    out("entry                 mean (sd)        z vs 1600/3   z vs 1600/4   z vs 1600/5\n")
    for p, b, m, sd in sorted(values, key=lambda v: (v[1], v[2])):
        se = sd / math.sqrt(n)
        zs = "".join(f"{(m - CELLS / k) / se:14.2f}" for k in (3, 4, 5))
        out(f"{p:<9} budget {b:<4} {m:8.2f} ({sd:5.2f}){zs}\n")

    out("\n# 2. Table I (information gain): Random / Greedy against what a UV reading carries\n\n")
    cap = math.log2(3)
    mean_cost = (COSTS["camera"] + COSTS["uv"]) / 2
    uv_share = (COSTS["uv"] / 2) / mean_cost
    out(f"a uniform choice over the {2 * MOTIONS} actions (half with each sensor) costs {mean_cost:g} per action "
        f"on average and spends {uv_share:.1%} of its budget on UV\n")
    out(f"a 3-state reading carries at most log2(3) = {cap:.3f} bits; UV costs {COSTS['uv']:g}: at most "
        f"{cap / COSTS['uv']:.3f} bits per unit of budget\n\n")
    out("budget  Random  Greedy  ratio  Random's UV readings  their bits at most  "
        "bits per Random camera view  bits per Greedy unit of budget\n")
    for b in budgets:
        r, g = ig["Random"][b][0], ig["Greedy"][b][0]
        actions = b / mean_cost
        uv_bits = actions / 2 * cap
        per_view = (r - uv_bits) / (actions / 2)
        out(f"{b:6d} {r:7.2f} {g:7.2f} {r / g:6.3f} {actions / 2:20.1f} {uv_bits:19.1f} {per_view:28.1f} "
            f"{g / b:31.2f}\n")
    out("\ntwo-rate model: g_c bits per camera view (cost 1), g_u bits per UV reading (cost 8), constant over the\n"
        "mission.  Random gains B (g_c + g_u) / 9; Greedy takes the better rate, B max(g_c, g_u / 8).  With the\n"
        "camera the better (the only case where Random / Greedy can be below 8/9): ratio = (1 + g_u / g_c) / 9.\n\n")
    out("budget  ratio  g_u / g_c  g_c from Greedy's scale  implied g_u  (cap)   "
        "with g_u = cap: Greedy at most  Random at most\n")
    for b in budgets:
        r, g = ig["Random"][b][0], ig["Greedy"][b][0]
        ratio = r / g
        k = 9 * ratio - 1
        g_c = g / b
        out(f"{b:6d} {ratio:6.3f} {k:10.2f} {g_c:24.2f} {k * g_c:12.2f} ({cap:.3f}) {b * cap / k:31.1f} "
            f"{ratio * b * cap / k:14.1f}\n")


if __name__ == "__main__":
    main()
