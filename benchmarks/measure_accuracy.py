"""Measure the belief engines against exact inference; print the tables of docs/engine-accuracy.md.

Run:  python benchmarks/measure_accuracy.py [--worlds N] [--sizes 2,3,4] [--models mars,plant,landcover]
      python benchmarks/measure_accuracy.py --part kernel     # the older tables (see below)

1. (``--part worlds``, the default) Worlds drawn from the model: the Mars pack
   (domains/mars) and the two benchmark models of benchmarks/models/ (``plant.yaml``: two
   latent cell variables under the target, each with a radius-1 kernel, plant features
   depending on both; ``landcover.yaml``: a 4-state target, one cell variable with a kernel
   read by a camera, a precise probe of the target).  For every size and world seed,
   ``world_scenario`` (tests/engine_strategies.py) samples the world with
   ``geoplan.world.generate_world(regions=None)``, keeps 1-3 instances per cell, reads each
   instance once with all its readings and takes the cell readings (landcover's probe in a
   quarter of the cells), all drawn through the sensor CPTs; ``world_accuracy`` compares the
   target marginals of the ``ClusterBelief`` a mission holds (exact on grids small enough
   for the exact solver, docs/model.md section 8.7), of loopy BP's converged fixed point
   (``exact=False``; readings folded in instance by instance, each update converged to
   1e-6), of a refine from the prior (all evidence at
   once, tol 1e-9) and of a refine from random messages (``rng=default_rng(seed)``), and on
   Mars of the tree engine's ``Belief.refine()``, with pgmpy's variable elimination on
   ``TiledNetwork.to_pgmpy()``.  Reported per model and size: mean and max of |error| over
   every target state of every cell and world, and the mean over worlds of the per-world
   max; worlds where the two refines end more than 1e-4 apart (two fixed points) are
   counted and listed, their errors reported on their own.
2. (``--part kernel``) The Mars pack with uniform random evidence (``KERNEL_SCENARIO``:
   0-2 rocks per cell, soft and repeated readings): the tree engine's online pass and
   ``refine()`` against variable elimination, per variable L, B, R (bounds of
   tests/test_engine_kernels.py).
4. (``--part bistable``) A constructed case with two fixed points: Mars 2x2, 2n rocks in
   cell (0, 0), half read as typical of one location type and half of another; the fixed
   point loopy BP keeps (``exact=False``, readings folded in one rock at a time), the one
   refines from random messages reach, exact inference, and the error of the belief a
   mission holds on this grid (exact: docs/model.md section 8.7).
3. (``--part bnlearn``) bnlearn networks: generic ``loopy_bp`` against variable
   elimination (bounds of tests/test_engine_loopy_bnlearn.py).

CPU and wall time and the machine load (``os.getloadavg()``) are printed with each part.
tests/test_engine_accuracy.py asserts bounds set from part 1 on other seeds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Callable

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(HERE))
warnings.filterwarnings("ignore")

from _report import clock as _clock, num as _num, timing as _timing  # noqa: E402


def mars_table(seeds: int, max_size: int, generic_max: int) -> list[str]:
    import knowledge
    from engine_strategies import KERNEL_VARIABLES, kernel_accuracy

    model = knowledge.load(ROOT / "domains" / "mars")
    cols = [f"online {v}" for v in KERNEL_VARIABLES] + [f"loopy {v}" for v in KERNEL_VARIABLES]
    lines = ["| grid | seeds | " + " | ".join(cols) + " | refine vs loopy_bp | sweeps | time (s) |",
             "|---|---|" + "---|" * len(cols) + "---|---|---|"]
    overall = {c: 0.0 for c in cols}
    for size in range(2, max_size + 1):
        n = seeds if size < 5 else max(1, seeds // 4)
        worst = {c: 0.0 for c in cols}
        diff, sweeps = 0.0, 0
        t = time.perf_counter()
        for seed in range(n):
            res = kernel_accuracy(model, size, seed, generic=size <= generic_max)
            for c in cols:
                worst[c] = max(worst[c], res[c])
            diff = max(diff, res.get("refine vs loopy_bp", 0.0))
            sweeps = max(sweeps, int(res["sweeps"]))
        for c in cols:
            overall[c] = max(overall[c], worst[c])
        shown = f"{diff:.1e}" if size <= generic_max else "-"
        lines.append(f"| {size}x{size} | {n} | " + " | ".join(f"{worst[c]:.4f}" for c in cols)
                     + f" | {shown} | {sweeps} | {time.perf_counter() - t:.1f} |")
    lines.append("| all | | " + " | ".join(f"**{overall[c]:.4f}**" for c in cols) + " | | | |")
    return lines


def bnlearn_table(seeds: int) -> list[str]:
    import pgmpy.utils

    from engine_strategies import BNLEARN_EVIDENCE, BNLEARN_NETWORKS, bnlearn_evidence, loopy_error, read_bif

    folder = Path(pgmpy.utils.__file__).parent / "example_models"
    lines = ["| network | nodes | " + " | ".join(f"{k} evidence" for k in BNLEARN_EVIDENCE)
             + " | all | converged | time (s) |",
             "|---|---|" + "---|" * len(BNLEARN_EVIDENCE) + "---|---|---|"]
    for name in BNLEARN_NETWORKS:
        net = read_bif(str(folder / f"{name}.bif.gz"))
        t = time.perf_counter()
        by_k = []
        converged = 0
        for k in BNLEARN_EVIDENCE:
            worst = 0.0
            for seed in range(seeds):
                err, ok = loopy_error(net, bnlearn_evidence(net, seed, k))
                worst = max(worst, err)
                converged += ok
            by_k.append(worst)
        lines.append(f"| {name} | {len(net.nodes())} | " + " | ".join(f"{e:.4f}" for e in by_k)
                     + f" | **{max(by_k):.4f}** | {converged}/{seeds * len(BNLEARN_EVIDENCE)} "
                     f"| {time.perf_counter() - t:.1f} |")
    return lines


def world_table(models: list[str], sizes: list[int], worlds: int,
                instances: tuple[int, int] = (1, 3)) -> list[str]:
    """The drawn-world measurement (part 1): one row per model and size."""
    import numpy as np

    import knowledge
    from engine_strategies import WORLD_MODELS, world_accuracy, world_scenario

    lines = ["| model | grid | worlds | cells | engine | mean abs error | max abs error "
             "| mean of per-world max | CPU (s) | wall (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    bistable: list[str] = []
    largest_gap = 0.0
    for name in models:
        path, subgrid, p_cell = WORLD_MODELS[name]
        model = knowledge.load(ROOT / path)
        tree = name == "mars"
        for size in sizes:
            start = _clock()
            errs: dict[str, list[np.ndarray]] = {}
            odd: list[tuple[int, float, dict]] = []
            for k in range(worlds):
                ws = world_scenario(model, size, np.random.default_rng([size, k]), subgrid, p_cell, instances)
                res = world_accuracy(model, ws, seed=k, tree=tree)
                largest_gap = max(largest_gap, res["gap"])
                if res["gap"] > 1e-4:
                    odd.append((k, res["gap"], res))
                    continue
                for eng in ("held", "cluster", "prior", "random", "tree"):
                    if eng in res:
                        errs.setdefault(eng, []).append(res[eng])
            cpu, wall = _clock()
            n_ok = worlds - len(odd)
            held = ("ClusterBelief as missions hold it: exact" if res["exact"] else
                    "ClusterBelief as missions hold it: loopy BP (too large to solve exactly)")
            for eng, label in (("held", held), ("cluster", "ClusterBelief loopy BP (exact=False, tol 1e-6)"),
                               ("prior", "ClusterBelief refine from prior (tol 1e-9)"),
                               ("tree", "Belief.refine() (tree engine)")):
                if eng not in errs:
                    continue
                allv = np.concatenate(errs[eng])
                per_max = np.array([e.max() for e in errs[eng]])
                lines.append(f"| {name} | {size}x{size} | {n_ok} | {size * size} | {label} | {_num(allv.mean(), 5)} "
                             f"| {_num(allv.max(), 4)} | {_num(per_max.mean(), 4)} | {cpu - start[0]:.1f} "
                             f"| {wall - start[1]:.1f} |")
            for k, gap, res in odd:
                bistable.append(f"| {name} | {size}x{size} | {k} | {gap:.4f} | {res['prior'].max():.4f} "
                                f"| {res['random'].max():.4f} | {res['cluster'].max():.4f} |")
            print(f"  {name} {size}x{size}: {worlds} worlds, {len(odd)} with two fixed points; "
                  f"{_timing(start)}", file=sys.stderr, flush=True)
    lines.append("")
    lines.append(f"Worlds where refine from the prior and from random messages end more than 1e-4 apart: "
                 f"{len(bistable)} of {len(models) * len(sizes) * worlds} (largest difference {largest_gap:.1e})")
    if bistable:
        lines += ["", "| model | grid | world | gap | max error (prior) | max error (random) "
                  "| max error (mission belief) |", "|---|---|---|---|---|---|---|"] + bistable
    return lines


#: Feature readings typical of each location type (the most likely reading of each feature).
TYPICAL = {"desert": {"Z_colour": 0, "Z_size": 1, "Z_circularity": 1},
           "riverbed": {"Z_colour": 2, "Z_size": 0, "Z_circularity": 2},
           "crater": {"Z_colour": 1, "Z_size": 2, "Z_circularity": 0}}


def bistable_table(restarts: int) -> list[str]:
    """The constructed two-fixed-point case (part 4): Mars 2x2, 2n rocks in cell (0, 0), half
    read as typical of one location type, half of another; the fixed point the engine holds
    (readings folded in one rock at a time), refine from ``restarts`` random starts, exact."""
    import numpy as np

    import knowledge
    from engine_strategies import Read, Scenario, exact_marginals, expand
    from knowledge import node_name
    from knowledge.inference import ClusterBelief

    model = knowledge.load(ROOT / "domains" / "mars")
    cells = [(r, c) for r in range(2) for c in range(2)]
    lines = ["| rocks | types | exact P(L(0,0)) | loopy BP (kept) | other fixed point | restarts reaching it "
             "| max error kept | max error other | max error as missions hold it (exact) |",
             "|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v: "(" + ", ".join(f"{x:.3f}" for x in v) + ")"  # noqa: E731
    for n in (2, 4, 6, 8, 12, 16):
        for a, b in (("desert", "riverbed"), ("desert", "crater"), ("riverbed", "crater")):
            mix = (TYPICAL[a], TYPICAL[b])
            sc = Scenario(2, 2)
            sc.instances[("rock", (0, 0))] = 2 * n
            for k in range(2 * n):
                sc.events += [Read(z, (0, 0), k, v) for z, v in mix[k % 2].items()]
            ex = expand(model, sc)
            exact = exact_marginals(ex.net, ex.evidence, [node_name("L", c) for c in cells])
            held = ClusterBelief(model, 2, 2, exact=False)  # loopy BP; as missions hold it, 2 x 2 is exact
            mission = ClusterBelief(model, 2, 2)
            for k in range(2 * n):
                for bel in (held, mission):
                    i = bel.add_instance("rock", (0, 0))
                    bel.update_view((0, 0), mix[k % 2], instance=i)
            held.refine(tol=1e-10, max_iter=5000)
            err = lambda bel: max(float(np.abs(bel.marginal("L", c) - exact[node_name("L", c)]).max())  # noqa: E731
                                  for c in cells)
            other, hits = None, 0
            for s in range(restarts):
                alt = held.copy()
                alt.refine(tol=1e-10, max_iter=5000, rng=np.random.default_rng(s))
                if np.abs(alt.marg - held.marg).max() > 1e-4:
                    other, hits = (alt if other is None else other), hits + 1
            lines.append(f"| {2 * n} | {a}/{b} | {fmt(exact[node_name('L', (0, 0))])} "
                         f"| {fmt(held.marginal('L', (0, 0)))} "
                         f"| {fmt(other.marginal('L', (0, 0))) if other is not None else '-'} | {hits}/{restarts} "
                         f"| {err(held):.3f} | {err(other) if other is not None else float('nan'):.3f} "
                         f"| {err(mission):.1e} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=["worlds", "bistable", "kernel", "bnlearn", "all"], default="worlds")
    ap.add_argument("--worlds", type=int, default=20, help="worlds per model and size (part 1)")
    ap.add_argument("--sizes", default="2,3,4", help="grid sides (part 1)")
    ap.add_argument("--models", default="mars,plant,landcover", help="models (part 1)")
    ap.add_argument("--instances", default="1,3",
                    help="instances kept per cell: LO,HI (uniform, capped by what the world holds; part 1)")
    ap.add_argument("--restarts", type=int, default=5, help="random restarts per constructed case (part 4)")
    ap.add_argument("--seeds", type=int, default=12, help="evidence sets per Mars grid, part 2 (a quarter on 5x5)")
    ap.add_argument("--bnlearn-seeds", type=int, default=5, help="evidence sets per bnlearn evidence size")
    ap.add_argument("--max-size", type=int, default=5, help="largest Mars grid side, part 2")
    ap.add_argument("--generic-max", type=int, default=4,
                    help="largest Mars grid side on which the generic loopy_bp is compared too, part 2")
    args = ap.parse_args(argv)
    print(f"load average at start (1/5/15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())}, "
          f"{os.cpu_count()} cores\n")

    def worlds() -> list[str]:
        lo, hi = (int(x) for x in args.instances.split(","))
        return [f"{lo}-{hi} instances per cell (capped by the world)", ""] + world_table(
            args.models.split(","), [int(x) for x in args.sizes.split(",")], args.worlds, (lo, hi))

    # each part: its title, then its table, then the time it took
    parts: list[tuple[str, str, Callable[[], list[str]]]] = [
        ("worlds", "Worlds drawn from the model: target marginals against variable elimination", worlds),
        ("bistable", "Mixed rocks in one cell (Mars 2x2): the fixed point held and the others",
         lambda: bistable_table(args.restarts)),
        ("kernel", "Mars pack with kernels, uniform random evidence: largest absolute marginal error against "
                   "variable elimination", lambda: mars_table(args.seeds, args.max_size, args.generic_max)),
        ("bnlearn", "bnlearn networks: generic loopy_bp against variable elimination",
         lambda: bnlearn_table(args.bnlearn_seeds)),
    ]
    for part, title, table in parts:
        if args.part in (part, "all"):
            start = _clock()
            print(f"{title}\n")
            print("\n".join(table()))
            print(f"\n{_timing(start)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
